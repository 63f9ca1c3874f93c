// The three public arms in cases/robots (iiwa14, Panda, UR5) and locked joints: every link that
// moves with the chain keeps its mass (the chain's mass equals the file's masses below the first
// moving joint, summed by hand from the <mass> elements), locked fingers sit where their value
// puts them, and bad locks are refused with the key, the joint and what is allowed.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <numeric>

#include "common/random.hpp"
#include "vsfc/case/assemble.hpp"
#include "vsfc/dynamics/dynamics.hpp"
#include "vsfc/dynamics/kinematics.hpp"
#include "vsfc/io/case.hpp"
#include "vsfc/model/urdf.hpp"
#include "vsfc/util/errors.hpp"

namespace vsfc {
namespace {

const std::string kRobots = std::string(VSFC_SOURCE_DIR) + "/cases/robots/";

LockedJoint lock(const std::string& name, double value) {
  return {name, value, "lock " + name + " name", "lock " + name + " value"};
}

RobotDescription load(const std::string& file, const std::string& base, const std::string& tip,
                      std::vector<LockedJoint> locked = {}) {
  UrdfOptions o;
  o.base_link = base;
  o.tip_link = tip;
  o.locked = std::move(locked);
  return load_urdf(kRobots + file, o);
}

double chain_mass(const RobotDescription& d) {
  return std::accumulate(d.joints.begin(), d.joints.end(), 0.0,
                         [](double m, const JointSpec& j) { return m + j.link.mass_kg; });
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected an InputError";
  return "";
}

// The <mass> values of the links below each arm's first moving joint, as the files give them.
// Links fixed to the base before it (iiwa_link_0 5 kg, UR5 base_link 4 kg, panda_link0) do not
// move and are not part of the chain.
constexpr double kIiwaMovingMass = 5.76 + 6.35 + 3.5 + 3.5 + 3.5 + 1.8 + 1.2;    // 25.61
constexpr double kUr5MovingMass = 3.7 + 8.393 + 2.275 + 1.219 + 1.219 + 0.1879;  // 16.9939
constexpr double kPandaArmMass =
    4.970684 + 0.646926 + 3.228604 + 3.587895 + 1.225946 + 1.666555 + 0.735522;  // links 1..7
constexpr double kPandaHandMass = 0.73, kPandaFingerMass = 0.015;

TEST(UrdfArms, Iiwa14) {
  const RobotDescription d = load("iiwa14.urdf", "base", "iiwa_link_ee");
  ASSERT_EQ(d.joints.size(), 7u);
  EXPECT_EQ(d.joints[0].name, "iiwa_joint_1");
  EXPECT_EQ(d.joints[6].name, "iiwa_joint_7");
  EXPECT_NEAR(chain_mass(d), kIiwaMovingMass, 1e-12);
  EXPECT_DOUBLE_EQ(d.joints[0].viscous_motor_N_m_s_per_rad, 0.5);  // the file's damping
  EXPECT_DOUBLE_EQ(d.joints[3].q_max_rad, 2.09439510239);
  // iiwa_link_ee: 0.045 m along link 7's z, turned -pi/2 about y.
  EXPECT_NEAR((d.tool.translation() - Eigen::Vector3d(0, 0, 0.045)).norm(), 0, 1e-15);
  EXPECT_NEAR((d.tool.linear() * Eigen::Vector3d::UnitX() - Eigen::Vector3d(0, 0, 1)).norm(), 0,
              1e-15);
  EXPECT_NO_THROW(RobotModel{d});
}

TEST(UrdfArms, Ur5) {
  const RobotDescription d = load("ur5.urdf", "world", "tool0");
  ASSERT_EQ(d.joints.size(), 6u);
  EXPECT_EQ(d.joints[0].name, "shoulder_pan_joint");
  EXPECT_EQ(d.joints[5].name, "wrist_3_joint");
  EXPECT_NEAR(chain_mass(d), kUr5MovingMass, 1e-12);
  EXPECT_NO_THROW(RobotModel{d});
}

TEST(UrdfArms, PandaToHandNeedsItsFingersLocked) {
  // The fingers hang below the hand on prismatic joints: refused, not dropped.
  const std::string msg = error_of([] { load("panda.urdf", "panda_link0", "panda_hand"); });
  EXPECT_NE(msg.find("joint 'panda_finger_joint"), std::string::npos) << msg;
  EXPECT_NE(msg.find("robot.locked_joints"), std::string::npos) << msg;
  EXPECT_NE(msg.find("[0, 0.04] m"), std::string::npos) << msg;
  // The second finger mimics the first; locking only the first names the second.
  const std::string mimic = error_of(
      [] { load("panda.urdf", "panda_link0", "panda_hand", {lock("panda_finger_joint1", 0.02)}); });
  EXPECT_NE(mimic.find("joint 'panda_finger_joint2'"), std::string::npos) << mimic;
  EXPECT_NE(mimic.find("mimics 'panda_finger_joint1'"), std::string::npos) << mimic;

  const RobotDescription d =
      load("panda.urdf", "panda_link0", "panda_hand",
           {lock("panda_finger_joint1", 0.02), lock("panda_finger_joint2", 0.02)});
  ASSERT_EQ(d.joints.size(), 7u);
  EXPECT_NEAR(chain_mass(d), kPandaArmMass + kPandaHandMass + 2 * kPandaFingerMass, 1e-12);
  EXPECT_NEAR(d.joints[6].link.mass_kg, 0.735522 + kPandaHandMass + 2 * kPandaFingerMass, 1e-12);
}

TEST(UrdfArms, PandaTcpWithLockedFingers) {
  auto tcp = [](double q1, double q2) {
    return load("panda.urdf", "panda_link0", "panda_hand_tcp",
                {lock("panda_finger_joint1", q1), lock("panda_finger_joint2", q2)});
  };
  const RobotDescription closed = tcp(0.0, 0.0), open = tcp(0.04, 0.04), one = tcp(0.04, 0.0);
  ASSERT_EQ(closed.joints.size(), 7u);
  for (const RobotDescription* d : {&closed, &open, &one})
    EXPECT_NEAR(chain_mass(*d), kPandaArmMass + kPandaHandMass + 2 * kPandaFingerMass, 1e-12);

  // The hand's y axis in link 7: panda_hand_joint turns it by -pi/4 about z. Finger 1 slides
  // along +y, finger 2 along -y, each carrying 0.015 kg with its com at the finger frame origin.
  const Eigen::Vector3d y_hand(std::cos(-M_PI / 4 + M_PI / 2), std::sin(-M_PI / 4 + M_PI / 2), 0);
  const LinkInertia &c = closed.joints[6].link, &o = open.joints[6].link, &s = one.joints[6].link;
  const double m7 = c.mass_kg;
  // Opened alike, the fingers keep the com where it was (they are mirror images) and spread the
  // inertia by 2 m q^2 about the axes across y.
  EXPECT_NEAR((o.com_m - c.com_m).norm(), 0, 1e-15);
  const Eigen::Matrix3d spread = 2 * kPandaFingerMass * 0.04 * 0.04 *
                                 (Eigen::Matrix3d::Identity() - y_hand * y_hand.transpose());
  EXPECT_NEAR((o.inertia_kg_m2 - c.inertia_kg_m2 - spread).norm(), 0, 1e-15);
  EXPECT_GT((o.inertia_kg_m2 - c.inertia_kg_m2).norm(), 1e-5);
  // One finger open moves the com by m q / m7 along y.
  EXPECT_NEAR((s.com_m - c.com_m - kPandaFingerMass * 0.04 / m7 * y_hand).norm(), 0, 1e-15);
  EXPECT_GT((s.com_m - c.com_m).norm(), 1e-4);

  // The tcp: 0.1034 m along the hand's z, which is link 8's z, 0.107 m beyond link 7.
  EXPECT_NEAR((closed.tool.translation() - Eigen::Vector3d(0, 0, 0.107 + 0.1034)).norm(), 0, 1e-15);
}

/// The Panda's flange (panda_link8) by hand from the file's joint origins: each joint is
/// origin(xyz, rpy) * Rz(q); all seven axes are z.
Eigen::Isometry3d panda_hand_by_hand(const VecN& q) {
  struct Origin {
    double x, y, z, roll;
  };
  const double h = M_PI / 2;
  const Origin o[7] = {{0, 0, 0.333, 0},        {0, 0, 0, -h}, {0, -0.316, 0, h}, {0.0825, 0, 0, h},
                       {-0.0825, 0.384, 0, -h}, {0, 0, 0, h},  {0.088, 0, 0, h}};
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int i = 0; i < 7; ++i) {
    Eigen::Isometry3d J = Eigen::Isometry3d::Identity();
    J.translation() = Eigen::Vector3d(o[i].x, o[i].y, o[i].z);
    J.linear() = Eigen::AngleAxisd(o[i].roll, Eigen::Vector3d::UnitX()).toRotationMatrix();
    T = T * J * Eigen::AngleAxisd(q[i], Eigen::Vector3d::UnitZ());
  }
  // panda_joint8 (0.107 m along z), then panda_hand_joint (-pi/4 about z).
  return T * Eigen::Translation3d(0, 0, 0.107) *
         Eigen::AngleAxisd(-M_PI / 4, Eigen::Vector3d::UnitZ());
}

TEST(UrdfArms, PandaTcpForwardKinematicsIsHandTimesTcpOffset) {
  const std::vector<LockedJoint> fingers = {lock("panda_finger_joint1", 0.01),
                                            lock("panda_finger_joint2", 0.01)};
  const RobotModel hand(load("panda.urdf", "panda_link0", "panda_hand", fingers));
  const RobotModel tcp(load("panda.urdf", "panda_link0", "panda_hand_tcp", fingers));
  RobotData dh(hand), dt(tcp);
  test::Rng rng(7);
  for (int trial = 0; trial < 50; ++trial) {
    const VecN q = rng.vector(7, -2.5, 2.5);
    forward_kinematics(hand, dh, q);
    forward_kinematics(tcp, dt, q);
    const Eigen::Isometry3d by_hand = panda_hand_by_hand(q);
    EXPECT_LT((dh.T_tool.matrix() - by_hand.matrix()).norm(), 1e-12);
    // panda_hand_tcp_joint: 0.1034 m along the hand's z, no rotation.
    EXPECT_LT((dt.T_tool.matrix() - (by_hand * Eigen::Translation3d(0, 0, 0.1034)).matrix()).norm(),
              1e-12);
  }
}

TEST(UrdfArms, LockedJointOnTheChainRemovesOneMovingJoint) {
  const std::vector<LockedJoint> fingers = {lock("panda_finger_joint1", 0.0),
                                            lock("panda_finger_joint2", 0.0)};
  std::vector<LockedJoint> with_elbow = fingers;
  with_elbow.push_back(lock("panda_joint4", -1.2));
  const RobotModel full(load("panda.urdf", "panda_link0", "panda_hand_tcp", fingers));
  const RobotModel six(load("panda.urdf", "panda_link0", "panda_hand_tcp", with_elbow));
  ASSERT_EQ(six.dof(), 6);
  EXPECT_EQ(six.description().joints[3].name, "panda_joint5");
  RobotData a(full), b(six);
  test::Rng rng(11);
  for (int trial = 0; trial < 20; ++trial) {
    VecN q7 = rng.vector(7, -2, 2);
    q7[3] = -1.2;
    VecN q6(6);
    q6 << q7[0], q7[1], q7[2], q7[4], q7[5], q7[6];
    forward_kinematics(full, a, q7);
    forward_kinematics(six, b, q6);
    EXPECT_LT((a.T_tool.matrix() - b.T_tool.matrix()).norm(), 1e-12);
    // Gravity on the joints that still move is the same arm's.
    const VecN g7 = gravity(full, a, q7), g6 = gravity(six, b, q6);
    EXPECT_LT((g6 - VecN((VecN(6) << g7[0], g7[1], g7[2], g7[4], g7[5], g7[6]).finished())).norm(),
              1e-10);
  }
}

TEST(UrdfArms, BadLocksAreRefusedWithKeyJointAndRange) {
  const std::string outside = error_of([] {
    load("panda.urdf", "panda_link0", "panda_hand_tcp",
         {lock("panda_finger_joint1", 0.05), lock("panda_finger_joint2", 0.0)});
  });
  EXPECT_NE(outside.find("lock panda_finger_joint1 value = 0.05 is outside the limits of "
                         "prismatic joint 'panda_finger_joint1'"),
            std::string::npos)
      << outside;
  EXPECT_NE(outside.find("allowed: [0, 0.04] m"), std::string::npos) << outside;
  const std::string revolute = error_of(
      [] { load("panda.urdf", "panda_link0", "panda_link7", {lock("panda_joint4", 0.0)}); });
  EXPECT_NE(revolute.find("allowed: [-3.0718, -0.0698] rad"), std::string::npos) << revolute;

  const std::string unknown = error_of([] {
    load("panda.urdf", "panda_link0", "panda_hand_tcp", {lock("panda_finger_joint3", 0.0)});
  });
  EXPECT_NE(unknown.find("lock panda_finger_joint3 name = \"panda_finger_joint3\" is not a joint "
                         "of " +
                         kRobots + "panda.urdf"),
            std::string::npos)
      << unknown;
  EXPECT_NE(unknown.find("allowed: panda_joint1, panda_joint2"), std::string::npos) << unknown;
  EXPECT_NE(unknown.find("panda_finger_joint2"), std::string::npos) << unknown;

  const std::string fixed = error_of(
      [] { load("panda.urdf", "panda_link0", "panda_link7", {lock("panda_joint8", 0.0)}); });
  EXPECT_NE(fixed.find("is a fixed joint"), std::string::npos) << fixed;
  const std::string twice = error_of([] {
    load("panda.urdf", "panda_link0", "panda_link7",
         {lock("panda_joint7", 0.0), lock("panda_joint7", 0.1)});
  });
  EXPECT_NE(twice.find("a second time"), std::string::npos) << twice;
  // Prismatic on the chain: refused, and the message says how to lock it (the other finger is
  // locked, or it would be refused first as a moving branch).
  const std::string slide = error_of([] {
    load("panda.urdf", "panda_link0", "panda_leftfinger", {lock("panda_finger_joint2", 0.0)});
  });
  EXPECT_NE(slide.find("joint 'panda_finger_joint1' is prismatic"), std::string::npos) << slide;
  EXPECT_NE(slide.find("robot.locked_joints"), std::string::npos) << slide;
  // Locked, the finger itself can be the tip.
  const RobotDescription finger =
      load("panda.urdf", "panda_link0", "panda_leftfinger",
           {lock("panda_finger_joint1", 0.03), lock("panda_finger_joint2", 0.03)});
  EXPECT_NEAR(finger.tool.translation().z(), 0.107 + 0.0584, 1e-15);
}

// The case key: [[robot.locked_joints]] name / value, with the case file's lines in the messages.
std::string panda_case(const std::string& locks) {
  return "[robot]\nmodel = \"urdf\"\nurdf = \"" + kRobots +
         "panda.urdf\"\nbase_link = \"panda_link0\"\ntip_link = \"panda_hand_tcp\"\n" + locks;
}

TEST(UrdfArms, CaseKeyLocksJoints) {
  const std::string both =
      "[[robot.locked_joints]]\nname = \"panda_finger_joint1\"\nvalue = 0.04\n"
      "[[robot.locked_joints]]\nname = \"panda_finger_joint2\"\nvalue = 0.04\n";
  const Case c = load_case_text(panda_case(both), "panda.toml");
  ASSERT_EQ(c.robot.locked_joints.size(), 2u);
  const RobotDescription d = robot_description(c);
  ASSERT_EQ(d.joints.size(), 7u);
  EXPECT_NEAR(chain_mass(d), kPandaArmMass + kPandaHandMass + 2 * kPandaFingerMass, 1e-12);
  // The document round-trips through `case show` and --set reaches an entry.
  EXPECT_EQ(load_case_text(dump_case(c), "shown.toml").robot, c.robot);
  const Case set =
      load_case_text(panda_case(both), "panda.toml", {"robot.locked_joints[2].value=0.01"});
  EXPECT_DOUBLE_EQ(set.robot.locked_joints[1].value, 0.01);

  // Lines 6..8 and 9..11 hold the two entries.
  const std::string outside = error_of([&] {
    load_case_text(panda_case("[[robot.locked_joints]]\nname = \"panda_finger_joint1\"\n"
                              "value = 0.0\n[[robot.locked_joints]]\nname = "
                              "\"panda_finger_joint2\"\nvalue = -0.01\n"),
                   "panda.toml");
  });
  EXPECT_EQ(outside.rfind("panda.toml:11: robot.locked_joints[2].value = -0.01 is outside the "
                          "limits of prismatic joint 'panda_finger_joint2'",
                          0),
            0u)
      << outside;
  EXPECT_NE(outside.find("allowed: [0, 0.04] m"), std::string::npos) << outside;
  const std::string unknown = error_of([&] {
    load_case_text(panda_case("[[robot.locked_joints]]\nname = \"finger\"\nvalue = 0.0\n"),
                   "panda.toml");
  });
  EXPECT_EQ(unknown.rfind("panda.toml:7: robot.locked_joints[1].name = \"finger\" is not a joint "
                          "of " +
                              kRobots + "panda.urdf; allowed: panda_joint1,",
                          0),
            0u)
      << unknown;
  const std::string no_value = error_of([&] {
    load_case_text(panda_case("[[robot.locked_joints]]\nname = \"panda_finger_joint1\"\n"),
                   "panda.toml");
  });
  EXPECT_NE(no_value.find("robot.locked_joints[1] (joint \"panda_finger_joint1\") needs a value"),
            std::string::npos)
      << no_value;
  // Unlocked fingers through the case: the URDF error, with the key that fixes it.
  const std::string unlocked = error_of([&] { load_case_text(panda_case(""), "panda.toml"); });
  EXPECT_NE(unlocked.find("panda.toml:3: robot.urdf: "), std::string::npos) << unlocked;
  EXPECT_NE(unlocked.find("is not locked"), std::string::npos) << unlocked;
  EXPECT_NE(unlocked.find("lock it with robot.locked_joints"), std::string::npos) << unlocked;
  const std::string not_urdf = error_of(
      [] { load_case_text("[[robot.locked_joints]]\nname = \"j\"\nvalue = 0.0\n", "puma.toml"); });
  EXPECT_NE(not_urdf.find("robot.locked_joints is only used with robot.model = \"urdf\""),
            std::string::npos)
      << not_urdf;
}

}  // namespace
}  // namespace vsfc
