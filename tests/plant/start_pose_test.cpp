// The start-pose solve within joint limits (plant/start_pose.hpp) on the public UR5 and on a
// planar arm whose tool cannot tilt, and the plant's start-pose messages built from it.
#include "vsfc/plant/start_pose.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>

#include "vsfc/dynamics/kinematics.hpp"
#include "vsfc/model/urdf.hpp"
#include "vsfc/plant/plant.hpp"

namespace vsfc {
namespace {

const std::string kRobots = std::string(VSFC_SOURCE_DIR) + "/cases/robots/";

RobotDescription ur5() {
  return load_urdf(kRobots + "ur5.urdf", "world", "tool0");
}

/// A pose (p, R) that q reaches.
void pose_of(const RobotModel& m, const VecN& q, Eigen::Vector3d& p, Eigen::Matrix3d& R) {
  RobotData d(m);
  forward_kinematics(m, d, q);
  p = d.T_tool.translation();
  R = d.T_tool.linear();
}

VecN ur5_q() {
  VecN q(6);
  q << 0.3, -1.2, 1.5, -1.9, -1.57, 0.2;
  return q;
}

TEST(StartPose, Ur5FromZeroSeedLandsInsideItsLimits) {
  const RobotModel m(ur5());
  RobotData d(m);
  // Tool down onto a table point in front of the arm, the task frame of a +z normal.
  const Eigen::Vector3d p(0.4, 0.1, 0.2);
  const Eigen::Matrix3d R = task_frame_from_normal(Eigen::Vector3d::UnitZ());
  const VecN zero = VecN::Zero(6);
  const PoseSolution s = solve_start_pose(m, d, p, R, zero);
  ASSERT_TRUE(s.ok()) << pose_failure_text(m.description(), s);
  EXPECT_TRUE(within_limits(m.description(), s.q)) << s.q.transpose();
  for (int i = 0; i < 6; ++i) {
    EXPECT_GE(s.q[i], m.description().joints[static_cast<size_t>(i)].q_min_rad) << i;
    EXPECT_LE(s.q[i], m.description().joints[static_cast<size_t>(i)].q_max_rad) << i;
  }
  EXPECT_LT(s.position_error_m, 1e-9);
  EXPECT_LT(s.orientation_error_rad, 1e-9);
  // The same request solved twice gives the same pose (seeded starts, no random device).
  EXPECT_EQ(solve_start_pose(m, d, p, R, zero).q, s.q);
}

TEST(StartPose, AnInRangePlainSolutionIsKeptUnchanged) {
  const RobotModel m(ur5());
  RobotData d(m);
  Eigen::Vector3d p;
  Eigen::Matrix3d R;
  pose_of(m, ur5_q(), p, R);
  VecN seed = ur5_q();
  seed.array() += 0.05;
  VecN plain = seed;
  ASSERT_TRUE(inverse_kinematics(m, d, p, R, plain));
  const PoseSolution s = solve_start_pose(m, d, p, R, seed);
  ASSERT_TRUE(s.ok());
  EXPECT_EQ(s.q, plain);  // bit for bit: shipped start poses do not move
}

TEST(StartPose, WholeTurnsBringAJointIntoRange) {
  RobotDescription desc = ur5();
  const RobotModel m(desc);
  VecN q = ur5_q();
  q[1] += 10 * 2 * M_PI;  // the plain solve wandering off by turns (a UR5 from a zero seed)
  EXPECT_FALSE(within_limits(desc, q));
  EXPECT_TRUE(wrap_joints(desc, VecN::Zero(6), q));
  EXPECT_TRUE(within_limits(desc, q));
  EXPECT_NEAR(q[1], ur5_q()[1], 1e-9);
}

const Eigen::Vector3d kTable(0.4, 0.1, 0.2);  // a table point in front of the UR5, m

Eigen::Matrix3d table_frame() {
  return task_frame_from_normal(Eigen::Vector3d::UnitZ());
}

/// An in-range UR5 pose with the tool down on kTable in the task frame of a +z normal.
VecN ur5_table_q() {
  const RobotModel m(ur5());
  RobotData d(m);
  return solve_start_pose(m, d, kTable, table_frame(), VecN::Zero(6)).q;
}

/// The UR5 with every joint held to +-0.1 rad around ur5_table_q() except the elbow, whose
/// range leaves out its value there: the pose's only nearby branch needs the elbow outside it.
RobotDescription ur5_tight(const VecN& q) {
  RobotDescription desc = ur5();
  for (int i = 0; i < 6; ++i) {
    desc.joints[static_cast<size_t>(i)].q_min_rad = q[i] - 0.1;
    desc.joints[static_cast<size_t>(i)].q_max_rad = q[i] + 0.1;
  }
  desc.joints[2].q_min_rad = q[2] + 0.3;
  desc.joints[2].q_max_rad = q[2] + 0.5;
  return desc;
}

std::string elbow_range(const VecN& q) {
  return fmt::format("outside its range [{}, {}] rad", format_number(q[2] + 0.3),
                     format_number(q[2] + 0.5));
}

// Solves are remembered (a sweep asks for the same start hundreds of times): a repeat is
// answered without touching the arm's data and with the same doubles, and a request that
// differs only in a joint range, the tool or the seed is solved afresh.
TEST(StartPose, TheMemoAnswersOnlyTheVerySameRequest) {
  const RobotModel m(ur5());
  const VecN zero = VecN::Zero(6);
  // No other test asks for this pose, nor an earlier round of this one (--gtest_repeat): the
  // memo lives as long as the process.
  static int round = 0;
  const Eigen::Vector3d p(0.35, -0.05, 0.25 + 1e-3 * round++);
  RobotData d1(m);
  const PoseSolution s = solve_start_pose(m, d1, p, table_frame(), zero);
  ASSERT_TRUE(s.ok());
  EXPECT_TRUE(d1.fk_valid);  // solved
  RobotData d2(m);
  const PoseSolution again = solve_start_pose(m, d2, p, table_frame(), zero);
  EXPECT_FALSE(d2.fk_valid);  // remembered: no kinematics ran
  EXPECT_EQ(again.q, s.q);
  EXPECT_EQ(again.position_error_m, s.position_error_m);
  EXPECT_EQ(again.orientation_error_rad, s.orientation_error_rad);
  // Only the ranges differ: the remembered pose is outside them, so it must not come back.
  const RobotModel tight(ur5_tight(s.q));
  RobotData d3(tight);
  EXPECT_FALSE(solve_start_pose(tight, d3, p, table_frame(), zero).ok());
  EXPECT_TRUE(d3.fk_valid);
  // Only the tool differs: another pose.
  RobotDescription longer = ur5();
  longer.tool.translation().z() += 0.05;
  const RobotModel ml(longer);
  RobotData d4(ml);
  const PoseSolution sl = solve_start_pose(ml, d4, p, table_frame(), zero);
  EXPECT_TRUE(d4.fk_valid);
  ASSERT_TRUE(sl.ok());
  EXPECT_GT((sl.q - s.q).norm(), 1e-3);
  // Only the orientation differs (a tilt of 0.1 rad): solved again, and it reaches the new one.
  const Eigen::Matrix3d R_tilt =
      table_frame() * Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitX()).toRotationMatrix();
  RobotData d6(m);
  const PoseSolution st = solve_start_pose(m, d6, p, R_tilt, zero);
  EXPECT_TRUE(d6.fk_valid);
  ASSERT_TRUE(st.ok());
  EXPECT_LT(st.orientation_error_rad, 1e-9);
  // Only the preferred pose `near` differs: solved again.
  PoseSolveOptions near;
  near.near = s.q;
  RobotData d7(m);
  (void)solve_start_pose(m, d7, p, table_frame(), zero, near);
  EXPECT_TRUE(d7.fk_valid);
  // Only the seed differs (by less than any branch change): solved again.
  RobotData d5(m);
  VecN seed = zero;
  seed[0] = 1e-9;
  (void)solve_start_pose(m, d5, p, table_frame(), seed);
  EXPECT_TRUE(d5.fk_valid);
}

TEST(StartPose, APoseWhoseOnlyBranchViolatesALimitIsRefusedNamingTheJoint) {
  const VecN q = ur5_table_q();
  const RobotModel m(ur5_tight(q));
  RobotData d(m);
  const PoseSolution s = solve_start_pose(m, d, kTable, table_frame(), q);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.failure, PoseFailure::kLimits);
  EXPECT_EQ(s.limit_joint, 2);
  EXPECT_NEAR(s.limit_value_rad, q[2], 1e-6);
  EXPECT_TRUE(s.limits_active);
  const std::string t = pose_failure_text(m.description(), s);
  EXPECT_NE(t.find("joint limits are the cause"), std::string::npos) << t;
  EXPECT_NE(t.find(fmt::format("'elbow_joint' (joint 3) at {:.6g} rad", q[2])), std::string::npos)
      << t;
  EXPECT_NE(t.find(elbow_range(q)), std::string::npos) << t;
  // Nothing in range: the best in-range point misses the pose.
  EXPECT_GT(s.position_error_m + s.orientation_error_rad, 1e-6);
}

TEST(StartPose, ThePlantRefusesTheStartPoseNamingTheJointValueAndRange) {
  const VecN q = ur5_table_q();
  const RobotDescription desc = ur5_tight(q);
  PlantParams pp;
  pp.tool.sensor = ToolSensorParams::Sensor::kRigid;
  pp.contact.surface_point_W_m = kTable;
  pp.contact.surface_normal_W = Eigen::Vector3d::UnitZ();
  pp.origins.file = "ur5-tight.toml";
  pp.origins.key_origin["environment.surface_point_m"] = "ur5-tight.toml:7";
  Plant plant(desc, pp);
  try {
    plant.equilibrium_state(0.0, q);
    FAIL() << "accepted a start pose outside the elbow's range";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.rfind("ur5-tight.toml:7: ", 0), 0u) << msg;
    EXPECT_NE(msg.find("'elbow_joint'"), std::string::npos) << msg;
    EXPECT_NE(msg.find(elbow_range(q)), std::string::npos) << msg;
  }
  // The untouched UR5 starts there.
  Plant free(ur5(), pp);
  EXPECT_NO_THROW(free.equilibrium_state(0.0, q));
}

/// Six parallel z joints: a planar arm whose tool z is always the base z.
RobotDescription planar6() {
  RobotDescription d;
  d.name = "planar6";
  for (int i = 0; i < 6; ++i) {
    JointSpec j;
    j.name = fmt::format("j{}", i + 1);
    set_dh_kinematics(j, DhRow{.d_m = 0, .a_m = 0.2, .alpha_rad = 0, .offset_rad = 0},
                      DhConvention::kStandard);
    j.link.mass_kg = 1.0;
    j.link.inertia_kg_m2 = 0.01 * Eigen::Matrix3d::Identity();
    d.joints.push_back(j);
  }
  return d;
}

TEST(StartPose, AnOrientationTheArmCannotTakeIsNamedAsTheCause) {
  const RobotModel m(planar6());
  RobotData d(m);
  // The point is in the arm's plane and reach; tool z along -z is not (it is +z everywhere).
  const Eigen::Matrix3d R = task_frame_from_normal(Eigen::Vector3d::UnitZ());
  const PoseSolution s = solve_start_pose(m, d, Eigen::Vector3d(0.5, 0.3, 0.0), R, VecN::Zero(6));
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.failure, PoseFailure::kOrientation);
  EXPECT_GT(s.orientation_error_rad, 1.0);
  const std::string t = pose_failure_text(m.description(), s);
  EXPECT_NE(t.find("the orientation is the cause"), std::string::npos) << t;
  // The same arm, tool z up (a surface facing down), reaches the point.
  const Eigen::Matrix3d up = task_frame_from_normal(-Eigen::Vector3d::UnitZ());
  const PoseSolution u =
      solve_start_pose(m, d, Eigen::Vector3d(0.5, 0.3, 0.0), up, VecN::Constant(6, 0.3));
  EXPECT_TRUE(u.ok()) << pose_failure_text(m.description(), u);
}

TEST(StartPose, APositionOutOfReachIsNamedAsTheCause) {
  const RobotModel m(ur5());
  RobotData d(m);
  const Eigen::Matrix3d R = task_frame_from_normal(Eigen::Vector3d::UnitZ());
  const PoseSolution s = solve_start_pose(m, d, Eigen::Vector3d(3.0, 0, 0.2), R, VecN::Zero(6));
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.failure, PoseFailure::kPosition);
  EXPECT_GT(s.position_error_m, 1.0);
  const std::string t = pose_failure_text(m.description(), s);
  EXPECT_NE(t.find("the position is the cause"), std::string::npos) << t;
}

TEST(StartPose, TheSearchRanksInRangePosesAndIsReproducible) {
  const RobotModel m(ur5());
  RobotData d(m);
  const Eigen::Vector3d p(0.4, 0.1, 0.2);
  const Eigen::Matrix3d R = task_frame_from_normal(Eigen::Vector3d::UnitZ());
  const PoseSearchResult a = find_start_pose(m, d, p, R, VecN::Zero(6));
  ASSERT_TRUE(a.solution.ok()) << pose_failure_text(m.description(), a.solution);
  EXPECT_GT(a.distinct_solutions, 1);  // several IK branches
  EXPECT_TRUE(within_limits(m.description(), a.solution.q));
  EXPECT_LT(a.solution.position_error_m, 1e-9);
  EXPECT_LT(a.solution.orientation_error_rad, 1e-9);
  const PoseScore s = score_pose(m, d, a.solution.q, 0.2);
  EXPECT_DOUBLE_EQ(s.score_m3, a.score.score_m3);
  EXPECT_GT(a.score.manipulability_m3, 1e-3);
  EXPECT_EQ(find_start_pose(m, d, p, R, VecN::Zero(6)).solution.q, a.solution.q);
  // Near a given posture: the nearest of the poses that score at least half the best.
  PoseSearchOptions o;
  o.near = a.solution.q;
  o.near[0] += 0.01;
  const PoseSearchResult b = find_start_pose(m, d, p, R, VecN::Zero(6), o);
  ASSERT_TRUE(b.solution.ok());
  EXPECT_LT((b.solution.q - a.solution.q).norm(), 1e-6);
}

}  // namespace
}  // namespace vsfc
