#pragma once
// The hybrid position/force controller of the paper (Fig. 2), as one pure step object shared by
// `vsfc simulate` and the hardware runner. It sees only what a real arm gives: joint encoders,
// joint rates and the sensor-frame force. No I/O, no clock (time is its own tick count), no
// allocation in step().
//
// Frames: base W; task K (z into the surface, from the case's surface normal); sensor S = tool T.
// Force loop (force period T_F), per force-controlled task axis j:
//   f_e = f_d - f,  h = T_s f_e' + f_e - K_s w,  z = law(h),
//   T w' + w = z,  X_f' = K_i w        (exact zero-order-hold solutions between force ticks)
// Position loop (position period T_P = T_F / divider): resolved acceleration in the task frame,
//   a* = X_r'' + K_v (X_r' - X') + K_p (X_r - X), X_r = X_c + X_f on force axes,
//   q''* = J^-1 (a* - J' q') (damped least squares near singularities); with n > 6 joints
//   q''* = q''_0 + J^#(a* - J' q' - J q''_0), J^# = D^-1 J^T (J D^-1 J^T)^-1 the dynamically
//   consistent inverse, q''_0 = K_pn (q_n - q) - K_vn q' the null-space posture task,
//   tau = D^ q''* + C^ q' + G^ + J^T f_m (nominal model, computed by RNEA), saturated.
// Joint-position interface (Interface::kJointPosition, for arms that take only set-points):
//   the same X_r, X_r' become joint set-points by differential IK at T_P, in the task frame with
//   the start orientation held: v* = X_r' + K (X_r - X), w* = K_R e_R; q'_d = J^-1 [v*; w*]
//   (damped least squares near singularities); with n > 6 joints q'_d = q'_0 + J^+ ([v*; w*] -
//   J q'_0), J^+ = J^T (J J^T)^-1, q'_0 = (K_pn / K_vn)(q_n - q) the posture task at rate level;
//   q_d integrates q'_d (q_d,0 = q at reset(), q_d,k+1 = q_d,k + T_P q'_d,k). No torque then.
#include <array>
#include <string>

#include "vsfc/dynamics/dynamics.hpp"

namespace vsfc {

using Vec3 = Eigen::Vector3d;

/// What the arm delivers at a position tick.
struct ControllerInput {
  VecN q;                       ///< encoder angles, rad
  VecN qd;                      ///< joint rates, rad/s
  bool force_sample = false;    ///< a new force sample arrived at this tick
  Vec3 force_S = Vec3::Zero();  ///< force the tool exerts on the environment, sensor frame, N
};

/// Internal signals after a step, for logging and analysis.
struct ControllerSnapshot {
  long tick = 0;
  double t_s = 0;                  ///< tick * T_P
  bool force_tick = false;         ///< the force loop ran at this tick
  bool approach = false;           ///< still in the position-controlled approach
  Vec3 f_d = Vec3::Zero();         ///< desired force, task frame, N
  Vec3 f_m = Vec3::Zero();         ///< latest force sample, task frame, N
  Vec3 f = Vec3::Zero();           ///< filtered force, task frame, N
  Vec3 h = Vec3::Zero();           ///< switching function (at the last force tick), N
  Vec3 z = Vec3::Zero();           ///< switching law output (held), N
  Vec3 w = Vec3::Zero();           ///< second filter state at this tick, N
  Vec3 X_f = Vec3::Zero();         ///< integrator output at this tick, m (task frame)
  double V = 0;                    ///< 1/2 h^T h at the last force tick, N^2
  double dV = 0;                   ///< V_k - V_{k-1} over the last force period, N^2
  Vec6 task_error = Vec6::Zero();  ///< X_r - X (m) and rotation error (rad), task frame
  bool dls = false;                ///< damped least squares was used
  int saturated_joints = 0;        ///< joints whose torque was clipped at this tick
  double posture_error = 0;        ///< max_i |q_n,i - q_i|, rad (n > 6 joints; else 0)
};

/// Parameters derived from a case. Gains are per task axis.
struct ControllerParams {
  double T_F = 0.0106;  ///< force period, s
  int divider = 6;      ///< T_P = T_F / divider
  /// What the arm takes: joint torques (step() returns them), or joint set-points (step()
  /// returns zero torques; q_setpoint() and qd_setpoint() hold the command).
  enum class Interface { kTorque, kJointPosition } interface = Interface::kTorque;
  /// Differential-IK gain K per task axis (x y z, rx ry rz), 1/s (kJointPosition only).
  Vec6 K_ik = Vec6::Constant(10.0);
  enum class Law { kSign, kCont, kSat, kSuperTwisting } law = Law::kSign;
  std::array<bool, 3> force_axis{true, true, true};
  Vec6 Kp, Kv;
  double dls_manipulability = 1e-3, dls_damping = 0.02;
  // Null-space posture task, used with more than 6 joints: target q_n (rad; empty: the pose at
  // reset()), stiffness K_pn (1/s^2) and damping K_vn (1/s), the same for every joint.
  VecN posture;
  double posture_Kp = 25.0, posture_Kv = 10.0;
  bool force_feedforward = true;
  Vec3 T_s, K_s, K_i, T, u0, delta, phi, k1, k2;
  Eigen::Matrix3d R_K = Eigen::Matrix3d::Identity();  ///< task frame in W
  // Force reference: f_initial, then each segment (start time s, target N, ramp s) in order.
  Vec3 f_initial;
  struct Segment {
    double start, ramp;
    Vec3 force;
  };
  std::array<Segment, 16> segments{};
  int num_segments = 0;
  // Force measurement filter W_f.
  bool analog_filter = false;
  double T_f = 0.02;
  int sample_every = 1;  ///< force samples arrive every this many position ticks
  // Approach phase: descend along task z at approach_speed (m/s) until the filtered normal force
  // reaches contact_threshold (N), then switch to force control.
  bool approach = false;
  double approach_speed = 0.002, contact_threshold = 0.5;
  double T_P() const { return T_F / divider; }
  /// "" if these parameters make a controller, else what is wrong (a case's keys are checked,
  /// with their names and lines, where the case is assembled: case/assemble.hpp).
  std::string invalid() const;
};

/// What the position loop reports besides the torque.
struct PositionLoopSignals {
  Vec6 task_error = Vec6::Zero();  ///< X_r - X (m) and rotation error (rad), task frame
  bool dls = false;                ///< damped least squares was used
  int saturated_joints = 0;        ///< joints whose torque was clipped at tau_max
  double posture_error = 0;        ///< max_i |q_n,i - q_i|, rad (n > 6 joints; else 0)
};

class HybridController {
 public:
  HybridController(const RobotModel& nominal, const ControllerParams& p);

  /// Starts at the current pose: it becomes the contact reference X_c; filters take the first
  /// force sample; integrator and second filter start at zero.
  void reset(const ControllerInput& first);
  /// One position tick; returns the joint torques (N m) to hold until the next tick (zero with
  /// the joint-position interface: the command is then q_setpoint(), qd_setpoint()).
  const VecN& step(const ControllerInput& in);
  /// The joint-position interface's set-points of the last step(): q_d (rad) and q'_d (rad/s),
  /// dof() entries each, meant as q_d(t) = q_d + q'_d (t - t_k) over the tick; q_d at the
  /// measured angles and q'_d zero after reset(). Unused (q at reset, zero) with torques.
  const VecN& q_setpoint() const { return q_set_; }
  const VecN& qd_setpoint() const { return qd_set_; }
  bool joint_position() const {
    return p_.interface == ControllerParams::Interface::kJointPosition;
  }
  const ControllerSnapshot& snapshot() const { return snap_; }
  /// The torque of the last step() (N m; zero with the joint-position interface).
  const VecN& torque() const { return tau_; }
  const ControllerParams& params() const { return p_; }

  /// Desired force at controller time t (s), task frame, and its slope (N/s).
  void reference(double t, Vec3& f_d, Vec3& f_d_dot) const;

  /// The position loop alone (resolved acceleration + computed torque + saturation) for a given
  /// task-frame reference X_r (m), X_r' (m/s), X_r'' (m/s^2) and feed-forward force (N, task
  /// frame). `step` uses it; so does the continuous-time analysis model, inside its right-hand
  /// side: it changes no controller state (only scratch), and reports into `out`. The returned
  /// reference is the buffer step() returns: copy the held torque before calling this.
  const VecN& position_torque(const VecN& q, const VecN& qd, const Vec3& Xr, const Vec3& Xr_d,
                              const Vec3& Xr_dd, const Vec3& f_ff_K, PositionLoopSignals& out);
  /// The switching law z(h) of axis j (N) for force error fe (N), a pure function. `st_v` is the
  /// super-twisting law's integral state (N; the other laws ignore it), which step() advances.
  double law(int j, double h, double fe, double st_v = 0.0) const;

  /// The stop sequence's unloading: from the next tick the desired force ramps linearly from
  /// its present value to zero over ramp_s (s; 0: at once) and stays there.
  void begin_unload(double ramp_s);
  bool unloading() const { return unload_t0_ < 1e300; }

 private:
  /// x = J^-1 r for a 6-joint arm (rates or accelerations, rad/s or rad/s^2), damped least
  /// squares J^T (J J^T + lambda^2 I)^-1 r below the manipulability threshold; returns whether
  /// it damped. The one solve of both interfaces.
  bool solve_six(const Mat6N& J, const Vec6& r, VecN& x) const;
  /// q''* of an arm with more than 6 joints (into qdd_): the task acceleration `acc` (W, after
  /// J' q') through the dynamically consistent inverse, plus the projected posture task.
  void redundant_acceleration(const VecN& q, const VecN& qd, const Mat6N& J, const Vec6& acc,
                              PositionLoopSignals& out);
  /// The joint-position interface's position loop: differential IK of the task reference X_r
  /// (m), X_r' (m/s) into q_set_, qd_set_, and advances the set-point integral. No torque.
  void position_setpoint(const VecN& q, const Vec3& Xr, const Vec3& Xr_d, PositionLoopSignals& out);
  /// The position loop of this tick in the arm's interface (torque or set-points).
  void position_command(const VecN& q, const VecN& qd, const Vec3& Xr, const Vec3& Xr_d,
                        const Vec3& Xr_dd, const Vec3& f_ff_K);
  /// Records the signals of this tick in the snapshot and advances the tick counter.
  const VecN& finish_step(const Vec3& f_d);

  const RobotModel& model_;
  RobotData data_;
  ControllerParams p_;
  ControllerSnapshot snap_;
  long tick_ = 0;
  Vec3 p0_ = Vec3::Zero();
  Eigen::Matrix3d R0_ = Eigen::Matrix3d::Identity();
  Vec3 f_ = Vec3::Zero(), f_m_ = Vec3::Zero(), f_prev_sample_ = Vec3::Zero();
  Vec3 w_k_ = Vec3::Zero(), Xf_k_ = Vec3::Zero(), z_ = Vec3::Zero(), st_v_ = Vec3::Zero();
  long force_tick_start_ = 0;
  bool approaching_ = false;
  Vec3 Xc_ = Vec3::Zero();  ///< contact reference in the task frame (0 when starting in contact)
  double V_prev_ = 0;
  VecN tau_, qdd_;
  // Redundancy (n > 6): posture target, and scratch of the dynamically consistent inverse.
  VecN q_post_, qdd0_;
  MatN L_;                                      ///< Cholesky factor of the nominal D (n > 6)
  Mat6N W_;                                     ///< J L^-T (D = L L^T), 6 x n
  double unload_t0_ = 1e301, unload_ramp_ = 0;  ///< s
  Vec3 unload_from_ = Vec3::Zero();             ///< N
  PositionLoopSignals loop_;                    ///< of this tick's position loop
  VecN q_set_, qd_set_, q_next_;  ///< set-points (rad, rad/s) and q_d of the next tick (rad)
};

}  // namespace vsfc
