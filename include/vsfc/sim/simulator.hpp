#pragma once
// Closed-loop simulation in sampled mode: the controller acts at its position ticks, its torque is
// held between them, and CVODE (BDF, dense) is restarted at every tick and contact event.
#include <cmath>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "vsfc/case/assemble.hpp"
#include "vsfc/control/controller.hpp"
#include "vsfc/plant/plant.hpp"
#include "vsfc/plant/start_pose.hpp"

namespace vsfc {

/// One trajectory row (one position tick, or one output period). Units in the CSV header.
/// What an ideal arm reports at plant state y: exact encoders, joint rates, and a force sample
/// (the compensated sensor signal, sensor frame). For starting controllers and for analyses.
ControllerInput ideal_input(Plant& plant, const double* y);

struct TrajectoryRow {
  double t;
  VecN q, qd, tau;
  Vec3 p_tool;  ///< tool contact point, base frame, m
  Vec3 f_true;  ///< contact force the tool exerts, task frame, N
  Vec3 f_meas;  ///< latest force sample, task frame, N
  Vec3 f_filt;  ///< filtered force, task frame, N
  Vec3 f_d;     ///< desired force, task frame, N
  Vec3 h, z, w, X_f;
  double V, dV;  ///< V = 1/2 h^T h (N^2); dV_k over the last force period (sampled mode)
  double V_dot;  ///< h^T h' from the model (N^2/s; continuous mode, NaN in sampled mode)
  bool contact;
  bool saturated;  ///< the sensor range clipped this sample
  /// Task-frame tracking error rates of the position loop just after the last force-loop update,
  /// e = X_r - X: m/s and m/s^2, from the plant's right-hand side (sampled mode; NaN otherwise).
  Vec3 e_dot = Vec3::Constant(std::nan("")), e_ddot = Vec3::Constant(std::nan(""));
  /// The plant's full state at this row (sampled mode), for analyses at recorded states.
  Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 2 * kMaxDof + 9, 1> y;
  bool force_tick = false;  ///< the force loop ran at this row's tick
  bool dls = false;         ///< damped least squares was used (near a singularity)
  int tau_saturated = 0;    ///< joints whose torque was clipped at their limit
  /// Joints outside [q_min, q_max] at this row (no margin; modulo a turn for a range narrower
  /// than one, as the safety monitor reads them: joints_outside_limits, plant/start_pose.hpp).
  int joint_limit = 0;
  double posture_error = 0;  ///< null-space posture error max_i |q_n,i - q_i|, rad (n > 6)
};

/// The integrator's work over a run. `method`: "bs3" (Bogacki-Shampine 3(2)), "dopri5"
/// (Dormand-Prince 5(4)), "bdf" (CVODE), or "bs3+bdf" when the automatic choice handed a stiff
/// plant to BDF at `switched_at_s` (s; NaN if it did not).
struct CvodeCounters {
  long steps = 0, rhs_evals = 0, jac_evals = 0, reinits = 0, events = 0, rejected = 0;
  const char* method = "bdf";
  double switched_at_s = std::nan("");
};

struct Summary {
  /// The slowest settling over the reference steps (end of each ramp to the last exit from the
  /// spec band of the filtered true force); nullopt if some step never settles.
  std::optional<double> settling_time_s;
  std::vector<std::optional<double>> step_settling_s;  ///< per reference step, s
  double overshoot_pct = 0;                            ///< largest over the steps, % of each step
  /// Mean offset f_d - f over the steady window (the last spec.window_s of the run), N.
  double steady_state_error_N = 0;
  /// Peak-to-peak of f - f_d over the steady window (the steady ripple), N.
  double steady_ripple_pp_N = 0;
  /// Quasi-sliding band measured: max |h| on the step axis at force ticks after reaching, N.
  double sliding_band_N = 0;
  double final_error_N = 0;  ///< |f_d - filtered force| at the last row, N
  std::optional<double> reaching_time_s;
  double final_force_N = 0;
  double rtf = 0;
  CvodeCounters cvode;
  // Also reported in text, not in the JSON keys:
  int step_axis = 2;
  double band_N = 0;  ///< the spec's settling band of the first step, N
  /// The band of the last step that changes the force: the steady window belongs to it, N.
  double steady_band_N = 0;
  std::vector<double> step_overshoot_pct;  ///< per reference step, %
  /// Integral after the step of the filtered true force's error outside the settling band, per
  /// unit step: int max(0, |y - f_d| / |step| - band) dt, s. Continuous in the gains where the
  /// settling time jumps; `vsfc optimize` uses it as a tie-breaker.
  double band_excess_s = 0;
  long torque_saturated_ticks = 0, dls_ticks = 0, sensor_saturated_samples = 0;
  long contact_lost_rows = 0;  ///< rows out of contact after the first contact
  long joint_limit_rows =
      0;  ///< rows with some joint outside its range (TrajectoryRow::joint_limit)
  /// Largest null-space posture error max_i |q_n,i - q_i| over the rows, rad (0 for 6 joints).
  double posture_error_max_rad = 0;
  long switching_events = 0;  ///< continuous mode: events of the sign law (h = 0, sliding exit)
  double wall_s = 0;
};

struct SimulationResult {
  std::vector<TrajectoryRow> rows;
  Summary summary;
};

/// A trajectory row with the plant's columns (time, joints, torque, tool point, true contact
/// force in the task frame R_K, contact flag) filled in; the caller adds the controller's.
TrajectoryRow plant_row(double t, Plant& plant, const double* y, const VecN& q, const VecN& qd,
                        const VecN& tau);
/// The same columns written into r, a value-initialised row (simulate() builds its rows in place:
/// a row is 944 bytes).
void plant_row_into(TrajectoryRow& r, double t, Plant& plant, const double* y, const VecN& q,
                    const VecN& qd, const VecN& tau);

/// Copies the force loop's signals (f_m, f, f_d, h, z, w, X_f) of a controller snapshot or of
/// the continuous model's signals into a row.
template <class Signals>
void set_force_loop_columns(TrajectoryRow& r, const Signals& s) {
  r.f_meas = s.f_m;
  r.f_filt = s.f;
  r.f_d = s.f_d;
  r.h = s.h;
  r.z = s.z;
  r.w = s.w;
  r.X_f = s.X_f;
}

/// The simulated arm as a sampled-data device, the one `simulate`, the runner's sim backend and
/// `vsfc plant` all use: at position tick k (t_k = k T_P, s) it measures (encoders, rates, and
/// at sensor ticks a force sample through the measurement chain: bias, noise, quantisation,
/// saturation, delay) and then holds the applied torque (N m) until tick k + 1.
class SampledPlant {
 public:
  /// Starts at the case's initial state (in contact at equilibrium, or above the surface).
  /// Throws InputError for inconsistent input.
  explicit SampledPlant(const Case& c);
  ~SampledPlant();
  SampledPlant(const SampledPlant&) = delete;
  SampledPlant& operator=(const SampledPlant&) = delete;
  /// The measurement at tick k; call once per tick (a force sample advances the chain).
  const ControllerInput& measure(long k, bool& sensor_saturated);
  /// The joint torques (N m) to hold from now until the next tick (an arm that takes torques;
  /// InputError for one that takes set-points).
  void apply(const VecN& tau);
  /// The joint servo's set-point sent at this tick: q_d (rad) and q'_d (rad/s), dof() entries,
  /// followed as q_d + q'_d (t - t_j) over the tick j = k + delay at which it takes effect
  /// (robot.servo_delay_s); until then the previous one (at first: the start pose at rest).
  /// InputError for an arm that takes torques.
  void apply_setpoint(const VecN& q_d, const VecN& qd_d);
  /// The controller's command of this tick, in the arm's interface.
  void apply(const HybridController& controller);
  /// f(y) at the current state under the torque applied since the last advance(), where the
  /// explicit method's last stage gives it without a right-hand side (a torque arm whose q''
  /// alone depends on the torque, Plant::derivative_after_torque_change); nullptr otherwise.
  /// Valid until the next call on this object.
  const double* derivative_under_new_torque();
  /// True when the arm takes joint set-points (robot.interface = "joint_position").
  bool joint_position() const;
  /// The torques (N m) the arm's drives apply now: the held torque, or the servo's at t().
  VecN applied_torque();
  /// Integrates from t_k to t_(k+1) under the held torque (contact events inside). Throws
  /// RuntimeFailure with the time, CVODE's flag and the state on an integrator failure.
  void advance(long k);
  /// Moves the contact surface away by d_m (m) now, leaving contact if it no longer presses.
  void move_surface(double d_m);
  Plant& plant();
  const double* y() const;  ///< the plant state at the current time
  double t() const;         ///< s
  const ControllerParams& params() const;
  long sensor_saturated_samples() const;
  CvodeCounters counters();

 private:
  void advance_rk(double t_next);
  bool stiff_plant();  ///< auto: true when BDF should take over from Dormand-Prince
  void advance_bdf(long k, double t_next);
  struct Impl;
  std::unique_ptr<Impl> m_;
};

/// Runs the case. Throws InputError for inconsistent input (exit 2) and RuntimeFailure with the
/// time, CVODE's flag name and the state for an integrator failure (exit 3).
SimulationResult simulate(const Case& c);

/// The spec's settling band (N) for a step of step_N (N): spec.band_N, or band_pct of the step.
double spec_band_N(const Case& c, double step_N);
/// Computes the summary metrics of a trajectory (settling on the true force through W_f).
Summary metrics(const Case& c, const std::vector<TrajectoryRow>& rows);

/// The trajectory CSV's header line (no newline) and one row (appended, no newline). Numbers are
/// written in the shortest form that reads back to the same double.
std::string trajectory_csv_header(int joints);

/// Builds what simulate(c) builds before its first tick (the arm, its start pose, the sensor
/// chain, the controller) and throws its InputError, if any. verify, optimize and check call it
/// first, so that a case that cannot run is refused with its cause instead of failing every
/// sample of a sweep.
void check_runnable(const Case& c);
void append_trajectory_row(std::string& out, const TrajectoryRow& r);
/// Writes the trajectory CSV (header with units) to `path` through a temporary file.
void write_trajectory_csv(const std::string& path, const std::vector<TrajectoryRow>& rows);
/// Summary JSON with exactly the documented keys.
std::string summary_json(const Summary& s);

}  // namespace vsfc
