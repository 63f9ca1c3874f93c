// The per-cycle limits as a pure function: each trips just above its limit and not just below,
// with the value and the limit in its reason (docs/runner.md, "Limits (trips)").
#include "vsfc/run/safety.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "vsfc/io/case.hpp"

namespace vsfc {
namespace {

SafetyLimits limits(int joints = 6) {
  SafetyLimits l;
  l.force_limit_N = 30;
  l.workspace_half_size_m = {0.05, 0.05, 0.05};
  l.tracking_error_max_m = 0.01;
  l.check_joint_limits = true;
  l.q_min_rad = VecN::Constant(joints, -2), l.q_max_rad = VecN::Constant(joints, 2);
  l.qd_max_rad_s = VecN::Constant(joints, 1);
  l.stale_ticks = 18;
  l.stale_sensor_periods = 3;
  l.command_valid_ticks = 10;
  l.period_s = 0.0106 / 6;
  l.profile = "strict";
  return l;
}

// A healthy cycle: an enabled arm at rest in range, a fresh sample, the controller within every
// limit. Each test moves one quantity to either side of its limit.
struct Cycle {
  RobotState s;
  Vec3 force_S = Vec3::Zero();
  VecN tau;
  Vec3 p = Vec3::Zero();
  long since_sample = 0;
  ControllerSnapshot snap;
  SafetyLimits lim;
  explicit Cycle(int joints = 6) : tau(VecN::Zero(joints)), lim(limits(joints)) {
    s.q = VecN::Zero(joints), s.qd = VecN::Zero(joints);
    s.status = proto::kEnabled;
  }
  SafetyVerdict check() const {
    return check_safety({s, force_S, tau, p, since_sample}, snap, lim);
  }
};

void expect_trip(const SafetyVerdict& v, Trip t, const std::string& reason) {
  EXPECT_EQ(v.trip, t) << trip_name(v.trip) << ": " << v.reason;
  EXPECT_EQ(v.reason, reason);
}
void expect_none(const SafetyVerdict& v) {
  EXPECT_EQ(v.trip, Trip::kNone) << trip_name(v.trip) << ": " << v.reason;
  EXPECT_TRUE(v.reason.empty());
}

TEST(Safety, AHealthyCycleDoesNotTrip) {
  expect_none(Cycle().check());
}

TEST(Safety, NonFiniteStateFieldOrTorqueTrips) {
  const double inf = std::numeric_limits<double>::infinity();
  Cycle c;
  c.force_S = Vec3(1e300, 0, 0);  // finite, however large (the force limit reads the snapshot)
  expect_none(c.check());
  c.force_S.x() = inf;
  expect_trip(c.check(), Trip::kNonFinite, "NaN or Inf in the robot state (q, q' or the wrench)");
  Cycle f;
  f.s.non_finite_field = "tau_applied", f.s.non_finite_index = 3, f.s.non_finite_value = -inf;
  expect_trip(f.check(), Trip::kNonFinite,
              "NaN or Inf in the robot's STATE: tau_applied[3] = -inf");
  EXPECT_FALSE(state_finite(f.s, f.force_S));
  Cycle q;
  q.s.qd[4] = std::nan("");
  EXPECT_EQ(q.check().trip, Trip::kNonFinite);
  Cycle t;
  t.tau[5] = std::nan("");
  EXPECT_TRUE(state_finite(t.s, t.force_S));
  expect_trip(t.check(), Trip::kNonFinite, "NaN or Inf in the commanded torque");
}

TEST(Safety, StaleSensorTripsAfterItsTicks) {
  Cycle c;
  c.since_sample = 18;
  expect_none(c.check());
  c.since_sample = 19;
  expect_trip(c.check(), Trip::kStaleSensor,
              "no new force sample for 19 position ticks (run.stale_sensor_periods = 3)");
}

TEST(Safety, SensorSaturatedTripsOnItsStatusNamingTheWrench) {
  Cycle c;
  c.s.wrench = {12.5, -3, 140, 0, 0, 0};
  expect_none(c.check());
  c.s.status |= proto::kFtSaturated;
  expect_trip(c.check(), Trip::kSensorSaturated,
              "the sensor reports saturation: wrench [12.5, -3, 140] N");
}

TEST(Safety, PeerFaultNamesTheWatchdogOrTheRejectedCommand) {
  Cycle c;
  c.s.status |= proto::kWatchdog | proto::kHolding;
  SafetyVerdict v = c.check();
  expect_trip(v, Trip::kPeerFault,
              "the robot holds or disabled itself (status 0x16): its watchdog tripped (no valid "
              "command for 10 ticks, 17.7 ms, the strict profile's command validity)");
  EXPECT_TRUE(v.watchdog);
  Cycle b;
  b.s.status |= proto::kHolding | proto::kDisabled;
  b.s.fault_reason = static_cast<uint32_t>(proto::FaultReason::kBadCommand);
  v = b.check();
  expect_trip(v, Trip::kPeerFault,
              "the robot holds or disabled itself (status 0xe): it rejected a command (FAULT 2)");
  EXPECT_FALSE(v.watchdog);
}

TEST(Safety, ForceLimitTripsOnAnyTaskAxis) {
  Cycle c;
  c.snap.f_m = Vec3(0, 0, 29.99);
  expect_none(c.check());
  c.snap.f_m = Vec3(0, 0, 30.01);
  expect_trip(c.check(), Trip::kForceLimit, "|f_z| = 30.01 N > run.force_limit_N = 30 N");
  c.snap.f_m = Vec3(-30.01, 0, 0);
  expect_trip(c.check(), Trip::kForceLimit, "|f_x| = -30.01 N > run.force_limit_N = 30 N");
}

TEST(Safety, WorkspaceTripsOutsideTheBox) {
  Cycle c;
  c.p = Vec3(0, -0.0499, 0);
  expect_none(c.check());
  c.p = Vec3(0, -0.0501, 0);
  expect_trip(c.check(), Trip::kWorkspace,
              "tool -0.0501 m from its start along task y (run.workspace_half_size_m = 0.05 m)");
}

TEST(Safety, JointLimitTripsOutsideTheRangeReadModuloATurn) {
  Cycle c;
  c.s.q[3] = 1.999;
  expect_none(c.check());
  c.s.q[3] = 2.001;
  expect_trip(c.check(), Trip::kJointLimit, "q4 = 2.001 rad outside [-2, 2] rad");
  c.s.q[3] = -2.001;
  expect_trip(c.check(), Trip::kJointLimit, "q4 = -2.001 rad outside [-2, 2] rad");
  c.s.q[3] = 1.999 - 2 * M_PI;  // another turn of the encoder: the same angle
  expect_none(c.check());
  c.lim.check_joint_limits = false;  // run.check_joint_limits = false
  c.s.q[3] = 2.001;
  expect_none(c.check());
}

// A 7-joint arm: the seventh joint is checked like the others (range, rate), and the limits
// have one entry per joint.
TEST(Safety, TheSeventhJointOfASevenJointArmIsChecked) {
  Cycle c(7);
  expect_none(c.check());
  c.s.q[6] = 2.001;
  expect_trip(c.check(), Trip::kJointLimit, "q7 = 2.001 rad outside [-2, 2] rad");
  c.s.q[6] = 0;
  c.s.qd[6] = 1.001;
  expect_trip(c.check(), Trip::kJointVelocity, "|q7'| = 1.001 rad/s > 1 rad/s");
  c.s.qd[6] = 0.999;
  c.lim.q_max_rad[6] = 0.5;  // each joint has its own limit
  c.s.q[6] = 0.501;
  expect_trip(c.check(), Trip::kJointLimit, "q7 = 0.501 rad outside [-2, 0.5] rad");
  c.s.q[6] = 0.499;
  c.s.q[5] = 0.501;  // the sixth keeps its own
  expect_none(c.check());
  Cycle t(7);
  t.tau[6] = std::nan("");
  expect_trip(t.check(), Trip::kNonFinite, "NaN or Inf in the commanded torque");
  Cycle q(7);
  q.s.q[6] = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(state_finite(q.s, q.force_S));
  EXPECT_EQ(q.check().trip, Trip::kNonFinite);
}

TEST(Safety, JointVelocityTripsAboveTheScaledLimit) {
  Cycle c;
  c.s.qd[1] = -0.999;
  expect_none(c.check());
  c.s.qd[1] = -1.001;
  expect_trip(c.check(), Trip::kJointVelocity, "|q2'| = 1.001 rad/s > 1 rad/s");
}

TEST(Safety, TorqueLimitTripsWhenAJointIsClipped) {
  Cycle c;
  c.snap.saturated_joints = 0;
  expect_none(c.check());
  c.snap.saturated_joints = 1;
  expect_trip(c.check(), Trip::kTorqueLimit, "1 joint torques at their limit");
}

TEST(Safety, TrackingErrorTripsOnATranslationAxisOnly) {
  Cycle c;
  c.snap.task_error << 0, 0.0099, 0, 1, 1, 1;  // rotation errors (rad) are not this limit
  expect_none(c.check());
  c.snap.task_error[1] = 0.0101;
  expect_trip(c.check(), Trip::kTrackingError,
              "|X_r - X| along task y = 0.0101 m > run.tracking_error_max_m = 0.01 m");
}

TEST(Safety, TheFirstLimitInTheDocumentedOrderIsReported) {
  Cycle c;
  c.snap.task_error[0] = 1;
  c.snap.saturated_joints = 2;
  c.s.qd[0] = 5;
  c.s.q[0] = 3;
  c.p.x() = 1;
  c.snap.f_m.x() = 100;
  const Trip order[] = {Trip::kForceLimit,    Trip::kWorkspace,   Trip::kJointLimit,
                        Trip::kJointVelocity, Trip::kTorqueLimit, Trip::kTrackingError};
  c.since_sample = 100;
  EXPECT_EQ(c.check().trip, Trip::kStaleSensor);
  c.since_sample = 0;
  for (const Trip t : order) {
    EXPECT_EQ(c.check().trip, t);
    switch (t) {  // clear this one: the next in order shows
      case Trip::kForceLimit:
        c.snap.f_m.x() = 0;
        break;
      case Trip::kWorkspace:
        c.p.x() = 0;
        break;
      case Trip::kJointLimit:
        c.s.q[0] = 0;
        break;
      case Trip::kJointVelocity:
        c.s.qd[0] = 0;
        break;
      case Trip::kTorqueLimit:
        c.snap.saturated_joints = 0;
        break;
      default:
        c.snap.task_error[0] = 0;
    }
  }
  expect_none(c.check());
}

TEST(Safety, LimitsAreBuiltFromTheCaseAndTheArm) {
  const Case c = load_case(VSFC_SOURCE_DIR "/cases/paper-fig4-sign.toml",
                           {"run.joint_velocity_scale=0.5", "run.force_limit_N=25"});
  const RobotModel arm(nominal_description(c));
  const ControllerParams p = controller_params(c);
  const SafetyLimits l = safety_limits(c, arm, p, "soft");
  EXPECT_EQ(l.force_limit_N, 25);
  EXPECT_EQ(l.stale_ticks, c.run.stale_sensor_periods * p.divider);
  EXPECT_EQ(l.period_s, p.T_P());
  EXPECT_EQ(l.profile, "soft");
  ASSERT_EQ(l.q_min_rad.size(), 6);
  ASSERT_EQ(l.q_max_rad.size(), 6);
  ASSERT_EQ(l.qd_max_rad_s.size(), 6);
  for (int i = 0; i < 6; ++i) {
    const JointSpec& j = arm.description().joints[static_cast<size_t>(i)];
    EXPECT_EQ(l.qd_max_rad_s[i], 0.5 * j.qd_max_rad_s);
    EXPECT_EQ(l.q_min_rad[i], j.q_min_rad);
    EXPECT_EQ(l.q_max_rad[i], j.q_max_rad);
  }
  for (size_t a = 0; a < 3; ++a)
    EXPECT_EQ(l.workspace_half_size_m[a], c.run.workspace_half_size_m[a]);
}

// The KUKA iiwa 14 (7 joints, cases/robots/iiwa14.urdf): a limit for each of its joints, the
// URDF's values (joint 7: +-3.054 rad, 2.356 rad/s).
TEST(Safety, LimitsOfASevenJointArmAreBuiltFromItsUrdf) {
  const Case c = load_case(VSFC_SOURCE_DIR "/tests/run/data/iiwa14-contact.toml",
                           {"run.joint_velocity_scale=0.5"});
  const RobotModel arm(nominal_description(c));
  ASSERT_EQ(arm.dof(), 7);
  const SafetyLimits l = safety_limits(c, arm, controller_params(c), "strict");
  ASSERT_EQ(l.q_min_rad.size(), 7);
  ASSERT_EQ(l.q_max_rad.size(), 7);
  ASSERT_EQ(l.qd_max_rad_s.size(), 7);
  EXPECT_EQ(l.q_min_rad[6], -3.05432619099);
  EXPECT_EQ(l.q_max_rad[6], 3.05432619099);
  EXPECT_EQ(l.qd_max_rad_s[6], 0.5 * 2.356194490192345);
  EXPECT_EQ(l.q_max_rad[3], 2.09439510239);
  // A state of the arm beyond joint 7's range trips, naming it.
  RobotState s;
  s.q = VecN::Zero(7), s.qd = VecN::Zero(7);
  s.q[6] = 3.06;
  s.status = proto::kEnabled;
  const Vec3 zero = Vec3::Zero();
  const VecN tau = VecN::Zero(7);
  const SafetyVerdict v = check_safety({s, zero, tau, zero, 0}, ControllerSnapshot{}, l);
  EXPECT_EQ(v.trip, Trip::kJointLimit) << v.reason;
  EXPECT_EQ(v.reason, "q7 = 3.06 rad outside [-3.054, 3.054] rad");
}

// The joint-position interface: the set-points are the command, checked in place of the torque
// (finite, within the joint range, their rate within the speed limit), each at its edge.
TEST(Safety, JointSetpointsAreCheckedAtTheirLimits) {
  Cycle c;
  VecN q_d = VecN::Zero(6), qd_d = VecN::Zero(6);
  auto check = [&] {
    return check_safety({c.s, c.force_S, c.tau, c.p, c.since_sample, &q_d, &qd_d}, c.snap, c.lim);
  };
  c.tau[0] = std::nan("");  // a set-point arm commands no torque: not checked
  expect_none(check());
  q_d[2] = 2.0, qd_d[4] = -1.0;  // at the limits
  expect_none(check());
  q_d[2] = 2.01;
  expect_trip(check(), Trip::kJointLimit, "set-point q_d3 = 2.01 rad outside [-2, 2] rad");
  q_d[2] = 0;
  qd_d[4] = -1.01;
  expect_trip(check(), Trip::kJointVelocity, "set-point rate |q_d5'| = 1.01 rad/s > 1 rad/s");
  qd_d[4] = std::numeric_limits<double>::infinity();
  expect_trip(check(), Trip::kNonFinite, "NaN or Inf in the commanded joint set-points");
}

}  // namespace
}  // namespace vsfc
