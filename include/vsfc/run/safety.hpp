#pragma once
// The limits `vsfc run` checks every cycle (docs/runner.md, "Limits (trips)"): a pure function
// of what the robot reported, what the controller computed and the limits, so that each limit can
// be tested at its edge without a robot, a link or a clock.
#include <array>
#include <string>

#include "vsfc/case/case.hpp"
#include "vsfc/control/controller.hpp"
#include "vsfc/model/robot_model.hpp"
#include "vsfc/run/port.hpp"

namespace vsfc {

/// Why the loop stopped (also the order in which the limits are checked each cycle).
enum class Trip : int {
  kNone = 0,
  kNonFinite = 1,        ///< NaN or Inf in the state or the command
  kStaleSensor = 2,      ///< no new force sample for run.stale_sensor_periods force periods
  kSensorSaturated = 3,  ///< the sensor reports its range
  kForceLimit = 4,       ///< |f| above run.force_limit_N
  kWorkspace = 5,        ///< the tool left the run.workspace_half_size_m box
  kJointLimit = 6,       ///< q outside the arm's joint limits
  kJointVelocity = 7,    ///< |q'| above run.joint_velocity_scale x qd_max
  kTorqueLimit = 8,      ///< the controller asked for more than tau_max
  kTrackingError = 9,    ///< |X_r - X| above run.tracking_error_max_m
  kLinkLost = 10,        ///< no STATE for run.state_timeout_ticks ticks
  kPeerFault = 11,       ///< the robot reports a fault, holds or disabled itself
  kOperator = 12,        ///< Ctrl-C / SIGTERM
  kReplayMismatch = 13,  ///< replay: a command differs from the logged one
};
const char* trip_name(Trip t);

/// The limits of one run, plain numbers (built once from the case and the arm by safety_limits).
struct SafetyLimits {
  double force_limit_N = 0;  ///< |f_m| on any task axis (the controller's force sample), N
  std::array<double, 3> workspace_half_size_m{};  ///< box around the tool's start, task frame
  double tracking_error_max_m = 0;                ///< |X_r - X| on any task axis, m
  bool check_joint_limits = true;
  /// Per joint, the arm's dof() entries each (RobotState::q and qd have as many): the joint
  /// range (rad) and the arm's qd_max x run.joint_velocity_scale (rad/s). Empty: no joint checks.
  VecN q_min_rad, q_max_rad, qd_max_rad_s;
  /// Position ticks without a new force sample that are still fine (more trip):
  /// run.stale_sensor_periods force periods.
  long stale_ticks = 0;
  // For the reasons only: the case's names of the limits above.
  long stale_sensor_periods = 0;  ///< run.stale_sensor_periods
  long command_valid_ticks = 0;   ///< the bridge's watchdog, position ticks
  double period_s = 0;            ///< T_P, s
  std::string profile;            ///< the real-time profile that set command_valid_ticks
};

/// The limits of a run of case c (its profile already applied) on arm (any dof()), whose
/// controller runs with params.
SafetyLimits safety_limits(const Case& c, const RobotModel& arm, const ControllerParams& params,
                           const std::string& profile);

/// What the loop measured this cycle, by reference (nothing is copied in the cycle).
struct SafetyInput {
  const RobotState& state;  ///< as delivered: q (rad), q' (rad/s), status bits, wrench (N)
  const Vec3& force_S;      ///< the controller's force input (bias and tool load removed), N
  const VecN& tau;          ///< the command the controller computed, N m
  const Vec3& p_task_m;     ///< the tool point's displacement from its start, task frame, m
  long ticks_since_sample;  ///< position ticks since the last new force sample
  /// The joint-position interface's command (rad, rad/s; the arm's dof() entries each), checked
  /// in place of the torque; nullptr when the arm takes torques.
  const VecN* q_d = nullptr;
  const VecN* qd_d = nullptr;
};

struct SafetyVerdict {
  Trip trip = Trip::kNone;
  std::string reason;     ///< the value and the limit in words; empty with kNone
  bool watchdog = false;  ///< kPeerFault: it is the robot's watchdog that tripped
};

/// True when the state's q, q', every field of its STATE and the force input are finite (the
/// controller is stepped only then).
bool state_finite(const RobotState& s, const Vec3& force_S);

/// The first limit that fails, in the documented order: the robot's report (non_finite,
/// stale_sensor, sensor_saturated, peer_fault), then the command and the controller's signals in
/// snap (non_finite torque, force_limit, workspace, joint_limit, joint_velocity, torque_limit,
/// tracking_error). Allocates only for a trip's reason.
SafetyVerdict check_safety(const SafetyInput& in, const ControllerSnapshot& snap,
                           const SafetyLimits& lim);

}  // namespace vsfc
