#pragma once
// The certificate of the sampled-data loop that runs (docs/verification.md, "The certificate").
//
// On the contact (task z) axis, with a rigid sensor, an exact nominal model and a linear contact
// law, the loop as simulated is linear between its switching decisions: the second filter and the
// integrator advance by their exact zero-order-hold solutions over the force period T_F, the
// computed torque is held over each position period T_P with the force feed-forward from the
// latest sensor sample, and the arm on the contact spring-damper moves as m X'' = m a_j -
// (f(t) - f(t_sample)) within each hold (m: the task-space inertia 1 / (J D^-1 J^T)_zz at the
// start pose). Per environment (K_e, D_e) that gives an exact force-period map in the switching
// function h and three internal states eta = (w, e, X'):
//   eta_(k+1) = F eta_k + q z_k,   h_(k+1) = h_k + alpha^T eta_k - beta z_k  (+ a reference step)
// with no feedback of h into eta (the feed-forward cancels the force level). Under the sign law
// (|z| = u0) this proves, per environment: reaching (|h| falls by at least r per period outside
// the band), invariance of the band |h| < J, a reaching-time bound, an ultimate bound on the
// force error at every position tick (from the equivalent-control dynamics F + q alpha^T / beta),
// hence bounds on settling, steady error, ripple, overshoot and the contact force. The
// statements are exact at every point of a grid over the K_e x D_e box; the certificate says
// so and reports how much a finer grid changed them.
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "vsfc/case/assemble.hpp"
#include "vsfc/sim/simulator.hpp"

namespace vsfc {

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// One certified statement: a bound (worst over the grid), the spec limit it is compared with
/// (NaN: none), and whether it holds.
struct CertStatement {
  std::string name;  ///< reaching, band, reaching_time, settling, steady_error, ...
  std::string unit;
  double bound = 0;             ///< the certified bound (worst over the grid), unit
  double limit = kNaN;          ///< the spec limit (NaN: none)
  bool proven = false;          ///< the statement holds at every grid point
  double at_Ke = 0, at_De = 0;  ///< where the bound is worst, N/m and N s/m
  std::string text;
};

/// Bounds for one reference step (worst over the grid), used to check trajectories.
struct CertStepBounds {
  double t_step_s = 0;          ///< end of the step's ramp (a step: its start), s
  double t_next_s = kInf;       ///< the next step's start, s
  double size_N = 0;            ///< |step|, N
  double target_N = 0;          ///< desired force after the step, N
  double band_N = 0;            ///< the spec's settling band, N
  double reaching_s = kInf;     ///< |h| < band_h from t_step + reaching_s on, s
  double steady_from_s = kInf;  ///< |f - f_d| <= steady_bound_N from t_step + steady_from_s on
  double steady_bound_N = kInf;
  double settling_s = kInf;  ///< the spec's settling time is at most this, s
  double overshoot_pct = kInf;
  double min_force_N = -kInf;  ///< the contact force stays above this while the step lasts, N
};

struct Certificate {
  bool applies = false;                     ///< the case satisfies every assumption below
  std::vector<std::string> not_applicable;  ///< the assumptions the case breaks
  std::vector<std::string> assumptions;     ///< what the statements rest on
  bool certified = false;                   ///< applies and every statement proven
  int grid = 0;                             ///< grid points per box dimension (K_e and D_e)
  double refinement_change = 0;  ///< largest relative change of a bound from the coarser grid
  double band_h_N = 0;           ///< |h| < band_h_N after reaching (N)
  double force_error_N = 0;      ///< ultimate bound on |f - f_d| at every position tick (N)
  double w_bound_N = 0;          ///< |w| <= u0 (N)
  double task_mass_kg = 0;       ///< 1 / (J D^-1 J^T)_zz at the start pose
  std::vector<CertStatement> statements;
  std::vector<CertStepBounds> steps;
  std::string summary() const;  ///< one line: certified or not, and why
  /// The full text: why it does not apply, or every statement (bound and spec limit in the
  /// statement's unit, proven or not, the worst K_e in N/m and D_e in N s/m) and the assumptions.
  std::string text() const;
};

/// The duration verify simulates so that the spec can be decided: at least the last step plus
/// max(deadline / 0.9, deadline + window). Throws InputError if a step comes before the previous
/// one's deadline or the deadline is not finite.
double spec_duration_s(const Case& c);

/// The certificate of the case's sampled loop over its [verify] box. Never throws for a case it
/// does not cover: `applies` is false and `not_applicable` says why. `jobs`: threads for the
/// grid (0: all cores); the certificate does not depend on it.
Certificate certify(const Case& c, int jobs = 0);

/// What certify(c) would list in `not_applicable` (empty: it applies), without computing it.
std::vector<std::string> certificate_not_applicable(const Case& c);

/// The band |h| < J of the reduced loop at the case's own environment (N), when the certificate
/// applies to the case; NaN otherwise.
double reduced_band_N(const Case& c);
/// The same with the controller's nominal model of c (nominal_description(c)) already built.
double reduced_band_N(const Case& c, const RobotModel& nominal);

/// How far the certificate is from proven, for an optimizer: the largest normalised violation
/// over its statements (<= 0: certified), NaN when it does not apply.
double certificate_violation(const Certificate& cert);

/// The certified bounds that a trajectory of a sample in the box contradicts (empty: none). The
/// sample's environment is its case's; rows at every position tick.
std::vector<std::string> certificate_contradictions(const Certificate& cert, const Case& sample,
                                                    const std::vector<TrajectoryRow>& rows);

/// The reduced loop of one environment (exposed for tests): h at the force ticks and the contact
/// force at the position ticks of the exact linear model under the sign law, from equilibrium at
/// the case's initial force, for `periods` force periods; steps as in the case.
struct ReducedTrajectory {
  std::vector<double> t_s, force_N;  ///< every position tick
  std::vector<double> h_N, w_N;      ///< every force tick
};
ReducedTrajectory simulate_reduced(const Case& c, double Ke, double De, long periods);

}  // namespace vsfc
