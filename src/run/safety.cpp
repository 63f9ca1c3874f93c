// The per-cycle limits of `vsfc run` (include/vsfc/run/safety.hpp).
#include "vsfc/run/safety.hpp"

#include <fmt/format.h>

#include <cmath>

#include "vsfc/util/errors.hpp"

namespace vsfc {

namespace {
const char* kAx[3] = {"x", "y", "z"};
}  // namespace

const char* trip_name(Trip t) {
  switch (t) {
    case Trip::kNone:
      return "none";
    case Trip::kNonFinite:
      return "non_finite";
    case Trip::kStaleSensor:
      return "stale_sensor";
    case Trip::kSensorSaturated:
      return "sensor_saturated";
    case Trip::kForceLimit:
      return "force_limit";
    case Trip::kWorkspace:
      return "workspace";
    case Trip::kJointLimit:
      return "joint_limit";
    case Trip::kJointVelocity:
      return "joint_velocity";
    case Trip::kTorqueLimit:
      return "torque_limit";
    case Trip::kTrackingError:
      return "tracking_error";
    case Trip::kLinkLost:
      return "link_lost";
    case Trip::kPeerFault:
      return "peer_fault";
    case Trip::kOperator:
      return "operator_stop";
    case Trip::kReplayMismatch:
      return "replay_mismatch";
  }
  return "?";
}

SafetyLimits safety_limits(const Case& c, const RobotModel& arm, const ControllerParams& params,
                           const std::string& profile) {
  const RunConfig& rc = c.run;
  SafetyLimits lim;
  lim.force_limit_N = rc.force_limit_N;
  for (size_t a = 0; a < 3; ++a) lim.workspace_half_size_m[a] = rc.workspace_half_size_m[a];
  lim.tracking_error_max_m = rc.tracking_error_max_m;
  lim.check_joint_limits = rc.check_joint_limits;
  const int n = arm.dof();
  lim.q_min_rad = VecN(n), lim.q_max_rad = VecN(n), lim.qd_max_rad_s = VecN(n);
  for (int i = 0; i < n; ++i) {
    const JointSpec& j = arm.description().joints[static_cast<size_t>(i)];
    lim.q_min_rad[i] = j.q_min_rad, lim.q_max_rad[i] = j.q_max_rad;
    lim.qd_max_rad_s[i] = j.qd_max_rad_s * rc.joint_velocity_scale;
  }
  lim.stale_ticks = rc.stale_sensor_periods * params.divider;
  lim.stale_sensor_periods = rc.stale_sensor_periods;
  lim.command_valid_ticks = rc.command_valid_ticks;
  lim.period_s = params.T_P();
  lim.profile = profile;
  return lim;
}

bool state_finite(const RobotState& s, const Vec3& force_S) {
  return s.q.allFinite() && s.qd.allFinite() && force_S.allFinite() && !s.non_finite_field;
}

namespace {

// What the robot reports: its STATE's fields, the sensor, its own state.
SafetyVerdict check_report(const SafetyInput& in, const SafetyLimits& lim) {
  const RobotState& s = in.state;
  if (!state_finite(s, in.force_S))
    return {Trip::kNonFinite,
            s.non_finite_field
                ? fmt::format("NaN or Inf in the robot's STATE: {}[{}] = {}", s.non_finite_field,
                              s.non_finite_index, format_number(s.non_finite_value))
                : "NaN or Inf in the robot state (q, q' or the wrench)"};
  if (in.ticks_since_sample > lim.stale_ticks)
    return {Trip::kStaleSensor,
            fmt::format("no new force sample for {} position ticks (run.stale_sensor_periods = {})",
                        in.ticks_since_sample, lim.stale_sensor_periods)};
  if (s.status & proto::kFtSaturated)
    return {Trip::kSensorSaturated,
            fmt::format("the sensor reports saturation: wrench [{:.4g}, {:.4g}, {:.4g}] N",
                        s.wrench[0], s.wrench[1], s.wrench[2])};
  if (s.status & (proto::kHolding | proto::kDisabled | proto::kWatchdog | proto::kPeerFault)) {
    const bool watchdog = (s.status & proto::kWatchdog) ||
                          s.fault_reason == static_cast<uint32_t>(proto::FaultReason::kWatchdog);
    return {
        Trip::kPeerFault,
        fmt::format(
            "the robot holds or disabled itself (status {:#x}){}", s.status,
            watchdog ? fmt::format(": its watchdog tripped (no valid command for {} ticks, {:.1f} "
                                   "ms, the {} profile's command validity)",
                                   lim.command_valid_ticks,
                                   lim.command_valid_ticks * lim.period_s * 1e3, lim.profile)
            : s.fault_reason == static_cast<uint32_t>(proto::FaultReason::kBadCommand)
                ? ": it rejected a command (FAULT 2)"
            : s.fault_reason != 0 ? fmt::format(": FAULT {}", s.fault_reason)
                                  : std::string()),
        watchdog};
  }
  return {};
}

// A revolute joint's encoder may count from another turn than the model's limits (Corke's PUMA
// 560 nominal pose has q3 = pi, outside [-225, 45] deg unless read as -pi): angles are compared
// modulo 2 pi when the range is narrower than a turn.
bool outside_joint_range(double q, double q_min, double q_max) {
  const double span = q_max - q_min;
  if (std::isfinite(span) && span < 2 * M_PI)
    q = q_min + std::fmod(std::fmod(q - q_min, 2 * M_PI) + 2 * M_PI, 2 * M_PI);
  return q < q_min || q > q_max;
}

// What the controller computed and where the arm is.
SafetyVerdict check_motion(const SafetyInput& in, const ControllerSnapshot& snap,
                           const SafetyLimits& lim) {
  const RobotState& s = in.state;
  const Vec3& p = in.p_task_m;
  int j = 0;
  const bool setpoints = in.q_d && in.qd_d;
  if (!setpoints && !in.tau.allFinite())
    return {Trip::kNonFinite, "NaN or Inf in the commanded torque"};
  if (setpoints && !(in.q_d->allFinite() && in.qd_d->allFinite()))
    return {Trip::kNonFinite, "NaN or Inf in the commanded joint set-points"};
  if (snap.f_m.cwiseAbs().maxCoeff(&j) > lim.force_limit_N)
    return {Trip::kForceLimit, fmt::format("|f_{}| = {:.4g} N > run.force_limit_N = {} N", kAx[j],
                                           snap.f_m[j], lim.force_limit_N)};
  if ((p.cwiseAbs() - Vec3(lim.workspace_half_size_m.data())).maxCoeff(&j) > 0)
    return {Trip::kWorkspace,
            fmt::format("tool {:.4g} m from its start along task {} (run.workspace_half_size_m "
                        "= {} m)",
                        p[j], kAx[j], lim.workspace_half_size_m[static_cast<size_t>(j)])};
  // The limits have the arm's joint count, and so has every state a port delivers.
  const int n = static_cast<int>(lim.q_min_rad.size());
  for (int i = 0; i < n && lim.check_joint_limits; ++i)
    if (outside_joint_range(s.q[i], lim.q_min_rad[i], lim.q_max_rad[i]))
      return {Trip::kJointLimit, fmt::format("q{} = {:.4g} rad outside [{:.4g}, {:.4g}] rad", i + 1,
                                             s.q[i], lim.q_min_rad[i], lim.q_max_rad[i])};
  // A set-point is a command: beyond the joint range it would drive the arm into its stops.
  for (int i = 0; setpoints && i < n && lim.check_joint_limits; ++i)
    if (outside_joint_range((*in.q_d)[i], lim.q_min_rad[i], lim.q_max_rad[i]))
      return {Trip::kJointLimit,
              fmt::format("set-point q_d{} = {:.4g} rad outside [{:.4g}, {:.4g}] rad", i + 1,
                          (*in.q_d)[i], lim.q_min_rad[i], lim.q_max_rad[i])};
  for (int i = 0; i < static_cast<int>(lim.qd_max_rad_s.size()); ++i)
    if (std::abs(s.qd[i]) > lim.qd_max_rad_s[i])
      return {Trip::kJointVelocity, fmt::format("|q{}'| = {:.4g} rad/s > {:.4g} rad/s", i + 1,
                                                std::abs(s.qd[i]), lim.qd_max_rad_s[i])};
  // The set-point rate, the position interface's counterpart of the torque limit below: the
  // servo follows it, so a rate beyond the speed limit is a joint_velocity trip before it moves.
  for (int i = 0; setpoints && i < static_cast<int>(lim.qd_max_rad_s.size()); ++i)
    if (std::abs((*in.qd_d)[i]) > lim.qd_max_rad_s[i])
      return {Trip::kJointVelocity,
              fmt::format("set-point rate |q_d{}'| = {:.4g} rad/s > {:.4g} rad/s", i + 1,
                          std::abs((*in.qd_d)[i]), lim.qd_max_rad_s[i])};
  if (snap.saturated_joints > 0)
    return {Trip::kTorqueLimit,
            fmt::format("{} joint torques at their limit", snap.saturated_joints)};
  if (snap.task_error.head<3>().cwiseAbs().maxCoeff(&j) > lim.tracking_error_max_m)
    return {Trip::kTrackingError,
            fmt::format("|X_r - X| along task {} = {:.4g} m > run.tracking_error_max_m = {} m",
                        kAx[j], snap.task_error[j], lim.tracking_error_max_m)};
  return {};
}

}  // namespace

SafetyVerdict check_safety(const SafetyInput& in, const ControllerSnapshot& snap,
                           const SafetyLimits& lim) {
  SafetyVerdict v = check_report(in, lim);
  if (v.trip == Trip::kNone) v = check_motion(in, snap, lim);
  return v;
}

}  // namespace vsfc
