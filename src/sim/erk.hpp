#pragma once
// Explicit embedded Runge-Kutta integrators for the sampled plant between control ticks: the
// Bogacki-Shampine 3(2) pair (1989; 4 stages, FSAL, cubic Hermite dense output) and the
// Dormand-Prince 5(4) pair (1980; Hairer, Norsett and Wanner, Solving ODEs I, section II.5; 7
// stages, FSAL, 4th-order dense output), with PI step-size control and root location on the
// dense output. Private to src/sim.
//
// Why a one-step method: the held torque changes at every tick, so a multistep method (CVODE's
// BDF) restarts at order 1 with a fresh Newton matrix every 1.77 ms; a one-step method loses
// nothing at a restart and, where the plant is not stiff (every shipped case), takes one step
// per tick: 4 right-hand sides with Bogacki-Shampine, within 2e-6 N of CVODE at rtol 1e-11 on
// the paper case (docs/performance.md). The caller detects a stiff plant and hands it to CVODE.
// (Hairer's own stiffness test, h |k7 - k6| / |y1 - y_sti|, estimates a norm of the Jacobian, not
// its spectral radius: on the arm's first-order form, where contact stiffness couples q into q''
// with K_e / m ~ 1e4 1/s^2, it reports 4 on the paper case whose spectral radius times T_P is
// 0.09.)
//
// Sizes: n states (at most kMaxStates), at most kMaxRoots root functions. Nothing allocates after
// construction; advance() does no I/O.
#include <Eigen/Core>
#include <array>
#include <cstddef>

namespace vsfc {

class ExplicitRk {
 public:
  static constexpr int kMaxStates = 48;
  static constexpr int kMaxRoots = 4;
  /// ydot = f(t, y); returns 0, or nonzero for a recoverable failure (the step is retried
  /// smaller).
  using Rhs = int (*)(double t, const double* y, double* ydot, void* user);
  /// g(t, y), nroots values; a root is a sign change of one of them.
  using Roots = void (*)(double t, const double* y, double* g, void* user);

  struct Counters {
    long steps = 0, rejected = 0, rhs_evals = 0, root_evals = 0;
  };

  /// Dormand-Prince 5(4), 7 stages (6 new per step, FSAL), or Bogacki-Shampine 3(2), 4 stages
  /// (3 new per step, FSAL, cubic Hermite dense output).
  enum class Method { kDormandPrince, kBogackiShampine };
  /// y0 the initial state; atol per state (same units as y), rtol relative; max_steps per
  /// advance() call before it gives up.
  ExplicitRk(const Eigen::VectorXd& y0, const Eigen::VectorXd& atol, double rtol, int nroots, Rhs f,
             Roots g, void* user, long max_steps, Method method = Method::kDormandPrince);

  double* y() { return y_.data(); }
  const double* y() const { return y_.data(); }
  int size() const { return n_; }

  enum class Stop { kReached, kRoot };
  /// Integrates from t to t_end with the right-hand side as it is now (it may have changed at t:
  /// the first stage is evaluated afresh). Returns at t_end, or at the first root with t set to
  /// it (the right end of the final bracket, where the sign has changed) and root_dir[i] = +1 /
  /// -1 for a root of g_i rising / falling (0: none). Throws RuntimeFailure when the step size
  /// underflows, when max_steps are used up, or when the right-hand side keeps failing.
  Stop advance(double& t, double t_end, int* root_dir);

  /// f(t, y) at the end of the last completed step (the right-hand side before any change made
  /// since); nullptr if the state was moved since (an event, set_state()).
  const double* end_derivative() const { return fsal_valid_ ? k_[6].data() : nullptr; }
  /// f(t, y) for the next advance() under the right-hand side as it will be then (the caller
  /// knows it without evaluating it: a changed torque moves q'' only); used once.
  void provide_first_stage(const double* k1) {
    for (int i = 0; i < n_; ++i) k1_given_[i] = k1[i];
    first_given_ = true;
  }
  /// Largest step, s (0: none).
  void set_max_step(double h_max) { h_max_ = h_max; }
  /// Replaces the state (after a change the integrator cannot see, e.g. a moved surface).
  void touch() { fsal_valid_ = false; }

  double last_step() const { return h_last_; }
  const Counters& counters() const { return counters_; }

 private:
  using Vec = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxStates, 1>;
  double error_norm(const Vec& err) const;
  bool stage(double t, const Vec& y, Vec& k);
  /// y at t0 + theta h of the last step (0 <= theta <= 1), into out.
  void dense(double theta, Vec& out) const;
  void eval_roots(double t, const double* y, double* g);

  Method method_;
  double expo1_;  ///< step-size exponent 1/q - 0.75 beta, q the order of the error estimate + 1
  int n_, nroots_;
  Rhs f_;
  Roots g_;
  void* user_;
  long max_steps_;
  double rtol_;
  Vec y_, y1_, ytmp_, err_, atol_;
  std::array<Vec, 7> k_;
  std::array<double, kMaxRoots> g0_{}, g1_{}, gm_{};
  // The last step, for the dense output: t0_, h_, y0_ = state at its start.
  Vec y0_;
  double t0_ = 0, h_ = 0;
  double h_next_ = 0;  ///< the step the controller proposes next (0: none yet)
  double h_last_ = 0;
  double h_max_ = 0;
  Vec k1_given_;
  bool first_given_ = false;
  double facold_ = 1e-4;
  bool fsal_valid_ = false;
  Counters counters_;
};

}  // namespace vsfc
