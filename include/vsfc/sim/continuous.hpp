#pragma once
// The continuous-time analysis model of the paper's section 3 (simulate.mode = "continuous"):
// the measurement filter W_f, the second filter W and the integrator W_i become ODE states and the
// position loop acts continuously, through the same HybridController::position_torque as the
// sampled controller. The measurement is the ideal compensated sensor (no bias, noise,
// quantisation or delay): the feed-forward uses it directly, the force loop through an analog
// W_f. It is the limit of the sampled loop (digital W_f, sensor read every position tick) as
// both periods go to zero.
//
// The sign law is simulated exactly, never by a chattering integrator: each force axis is either
// switched (z = +u0 or -u0, with a root on h = 0) or sliding (z = z_eq, Filippov's equivalent
// control solving h_S' = 0 for all sliding axes at once, with a root on u0 - |z_eq| for the exit).
// At h = 0 the axis slides when Filippov's existence test h'(+u0) < 0 < h'(-u0) holds, and crosses
// otherwise. h' comes from the model's right-hand side; it is affine in z.
//
// State x: plant state | w (3, N) | X_f (3, m) | filtered force f (3, N), task frame.
#include "vsfc/sim/simulator.hpp"

namespace vsfc {

class ContinuousModel {
 public:
  ContinuousModel(Plant& plant, HybridController& controller);

  int size() const { return np_ + 9; }
  int plant_size() const { return np_; }
  static constexpr int kNumRoots = Plant::kNumRoots + 3;
  enum Mode : int { kNegative = -1, kPositive = 1, kSliding = 2 };

  /// xdot = F(t, x) in the current modes. 0 on success, 1 if the plant failed (recoverable).
  int rhs(double t, const double* x, double* xdot);
  /// The forward-difference Jacobian d rhs / dx at (t, x) with fx = rhs(t, x), column-major into
  /// J (size() x size()); x_tmp and f_tmp are scratch of size(). 0 on success.
  int jacobian(double t, const double* x, const double* fx, double* J, double* x_tmp,
               double* f_tmp);
  /// Right-hand side evaluations jacobian() made so far.
  long jacobian_rhs_evals() const { return jacobian_rhs_evals_; }
  /// [0]: contact; [1 + j]: h_j (switched axis j) or u0 - |z_eq,j| (sliding axis j).
  void roots(double t, const double* x, double* g);

  /// Signals at (t, x): measured and filtered force, h, h', z (N; N/s), torque (N m).
  struct Signals {
    Vec3 f_m, f, w, X_f, h, h_dot, z, f_d;
    VecN tau;
  };
  void signals(double t, const double* x, Signals& s);
  /// What the position loop reported at the latest right-hand side evaluation.
  const PositionLoopSignals& last_position_loop() const { return last_loop_; }

  /// Sets the modes of the sign law at (t, x): axes with |h| <= tol slide if Filippov's test
  /// holds, the others switch by the sign of h. Returns how many axes changed mode.
  int reset_modes(double t, const double* x, double tol);
  /// Handles a root of axis j at (t, x) (an arrival at h = 0, or the exit from sliding).
  void on_axis_root(int j, double t, const double* x);

  /// Filippov's test at (t, x) with every force axis treated as sliding: the equivalent control
  /// z_eq solving h' = 0 for all force axes at once, and h'_j with z_j = +u0_j and -u0_j (the
  /// other axes at z_eq). Sliding exists on axis j where h'(+u0) < 0 < h'(-u0) and |z_eq| < u0.
  void existence(double t, const double* x, Vec3& z_eq, Vec3& hdot_plus, Vec3& hdot_minus);

  bool sign_law() const { return sign_law_; }
  const std::array<int, 3>& modes() const { return mode_; }

 private:
  // f_m(x): the ideal compensated sensor force, task frame.
  Vec3 measured(const double* x);
  // Full derivative for a given z; fills scratch_xdot_ when xdot is null.
  void derivative(double t, const double* x, const Vec3& z, double* xdot);
  // h and h'(z) of all axes given x, its derivative xdot for that z, and z.
  void h_and_hdot(double t, const double* x, const double* xdot, const Vec3& z, Vec3& h, Vec3& hd);
  // Filippov's test on axis j at h_j = 0 with the other axes as they are: kSliding, or the side
  // both fields point to; `otherwise` when they point apart.
  int filippov(int j, double t, const double* x, int otherwise);
  // h at (t, x) (no derivative needed).
  Vec3 h_of(double t, const double* x);
  // The change of h' when x' changes by dxdot (plant part) and z by dz.
  Vec3 hdot_change(const double* x, const double* dxdot, const Vec3& dz);
  // z for the current modes (equivalent control on sliding axes); with hdot_out also h' at z,
  // and last_tau_, last_loop_ those of z.
  Vec3 control(double t, const double* x, Vec3* h_out = nullptr, Vec3* hdot_out = nullptr);

  Plant& plant_;
  HybridController& ctl_;
  ControllerParams p_;
  int np_, n_ = 6;  ///< plant states, joints
  bool sign_law_;
  std::array<bool, 3> axis_;
  std::array<int, 3> mode_{kSliding, kSliding, kSliding};
  Eigen::VectorXd xdot_a_, xdot_b_;
  Eigen::MatrixXd dxdot_;  ///< change of x' per unit z of each sliding axis
  Eigen::Matrix<double, Eigen::Dynamic, 3, 0, kMaxDof, 3> dtau_;  ///< the same of the torque
  VecN tau_a_;
  Eigen::VectorXd jac_scale_;  ///< magnitudes the Jacobian's increments are relative to
  long jacobian_rhs_evals_ = 0;
  VecN q_, qd_, last_tau_;
  PositionLoopSignals last_loop_;
  /// The affine parts of h' = a + G z_S from the latest equivalent control (sliding axes S[0..ns),
  /// G's column k for axis S[k]); clipped: a torque limit made it not affine.
  struct Affine {
    Vec3 a = Vec3::Zero();
    Eigen::Matrix3d G = Eigen::Matrix3d::Zero();
    std::array<int, 3> S{0, 0, 0};
    int ns = 0;
    bool clipped = true;
  } affine_;  ///< of the latest right-hand side (dls, saturation)
};

/// Runs simulate.mode = "continuous".
SimulationResult simulate_continuous(const Case& c);

}  // namespace vsfc
