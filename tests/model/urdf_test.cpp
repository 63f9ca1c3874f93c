// URDF loading through urdfdom: the PUMA 560 URDF in tests/data gives the built-in model's
// dynamics, and every unsupported structure is refused with a message naming the file and joint.
#include "vsfc/model/urdf.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "common/random.hpp"
#include "vsfc/dynamics/dynamics.hpp"
#include "vsfc/model/builtin.hpp"
#include "vsfc/util/errors.hpp"

namespace vsfc {
namespace {

const std::string kPumaUrdf = std::string(VSFC_SOURCE_DIR) + "/tests/data/puma560.urdf";

TEST(Urdf, Puma560MatchesBuiltinDynamics) {
  const RobotModel builtin(puma560_description());
  const RobotModel urdf(load_urdf(kPumaUrdf, "base_link", "tool0"));
  ASSERT_EQ(urdf.dof(), 6);
  RobotData a(builtin), b(urdf);
  const DynamicsOptions rigid{.rotor_inertia = false, .friction = false};
  test::Rng rng(31);
  for (int trial = 0; trial < 100; ++trial) {
    const VecN q = rng.vector(6, -3, 3), qd = rng.vector(6, -2, 2), qdd = rng.vector(6, -4, 4);
    const Vec6 w = rng.wrench(10);
    EXPECT_LT((crba(builtin, a, q, rigid) - crba(urdf, b, q, rigid)).norm(), 1e-12);
    EXPECT_LT((gravity(builtin, a, q) - gravity(urdf, b, q)).norm(), 1e-12);
    EXPECT_LT((rnea(builtin, a, q, qd, qdd, rigid, w, Frame::kTool) -
               rnea(urdf, b, q, qd, qdd, rigid, w, Frame::kTool))
                  .norm(),
              1e-11);
    EXPECT_LT((a.T_tool.matrix() - b.T_tool.matrix()).norm(), 1e-12);
    EXPECT_LT((jacobian(builtin, a, q) - jacobian(urdf, b, q)).norm(), 1e-12);
  }
  // Limits come through <limit>; effort and velocity 0 mean "not given".
  EXPECT_NEAR(urdf.description().joints[1].q_max_rad, 225 * M_PI / 180, 1e-12);
  EXPECT_TRUE(std::isinf(urdf.description().joints[0].tau_max_N_m));
}

TEST(Urdf, DefaultBaseAndTipAreRootAndSingleLeaf) {
  // cable_mount is a second leaf, so the default tip is ambiguous from link3 on.
  try {
    load_urdf(kPumaUrdf);
    FAIL() << "expected an error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("link3"), std::string::npos) << e.what();
  }
  // A tip inside the arm leaves joints 5 and 6 hanging off it: they move, so they are refused
  // rather than dropped with their links' masses; locked, they join link 4's body.
  try {
    load_urdf(kPumaUrdf, "", "link4");
    FAIL() << "expected an error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("joint 'joint5'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("robot.locked_joints"), std::string::npos) << e.what();
  }
  UrdfOptions o;
  o.tip_link = "link4";
  o.locked = {{"joint5", 0.0, "joint5", "joint5"}, {"joint6", 0.0, "joint6", "joint6"}};
  const RobotDescription to_link4 = load_urdf(kPumaUrdf, o);
  EXPECT_EQ(to_link4.joints.size(), 4u);
  EXPECT_NEAR(to_link4.joints[3].link.mass_kg, 0.82 + 0.34 + 0.09, 1e-12);
}

class UrdfFile : public ::testing::Test {
 protected:
  std::string write(const std::string& body) {
    path_ = std::filesystem::temp_directory_path() /
            ("vsfc_urdf_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
             "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name() + ".urdf");
    std::ofstream(path_) << "<?xml version=\"1.0\"?>\n<robot name=\"t\">" << body << "</robot>\n";
    return path_.string();
  }
  void TearDown() override { std::filesystem::remove(path_); }
  static std::string link(const std::string& name, double mass = 0,
                          const std::string& xyz = "0 0 0") {
    return "<link name=\"" + name + "\"><inertial><origin xyz=\"" + xyz + "\"/><mass value=\"" +
           std::to_string(mass) +
           "\"/><inertia ixx=\"0.01\" iyy=\"0.01\" izz=\"0.01\" ixy=\"0\" ixz=\"0\" iyz=\"0\"/>"
           "</inertial></link>";
  }
  static std::string joint(const std::string& name, const std::string& type,
                           const std::string& parent, const std::string& child,
                           const std::string& xyz = "0 0 0", const std::string& axis = "0 1 0") {
    return "<joint name=\"" + name + "\" type=\"" + type + "\"><parent link=\"" + parent +
           "\"/><child link=\"" + child + "\"/><origin xyz=\"" + xyz + "\"/><axis xyz=\"" + axis +
           "\"/><limit lower=\"-1\" upper=\"1\" effort=\"10\" velocity=\"2\"/>"
           "<dynamics damping=\"0.5\" friction=\"0.2\"/></joint>";
  }
  std::filesystem::path path_;
};

TEST_F(UrdfFile, FixedMassesMergeIntoTheMovingBody) {
  // A pendulum about y: a 2 kg bob 0.5 m down on a fixed joint, plus 1 kg at the pivot.
  const std::string f = write(link("base") + link("arm", 1.0) + link("bob", 2.0) +
                              joint("pivot", "continuous", "base", "arm") +
                              joint("weld", "fixed", "arm", "bob", "0 0 -0.5"));
  const RobotModel m(load_urdf(f, "base", "bob"));
  ASSERT_EQ(m.dof(), 1);
  RobotData d(m);
  VecN q(1);
  q << 0.3;
  // Holding torque about +y for a mass 0.5 m below the pivot, tilted by q about y.
  EXPECT_NEAR(gravity(m, d, q)[0], 2.0 * 9.81 * 0.5 * std::sin(0.3), 1e-12);
  EXPECT_NEAR(crba(m, d, q)(0, 0), 0.01 + 0.01 + 2.0 * 0.25, 1e-12);
  // The tip link's frame is the tool frame.
  EXPECT_NEAR(d.T_tool.translation().z(), -0.5 * std::cos(0.3), 1e-12);
  const JointSpec& j = m.description().joints[0];
  EXPECT_DOUBLE_EQ(j.viscous_motor_N_m_s_per_rad, 0.5);
  EXPECT_DOUBLE_EQ(j.coulomb_neg_motor_N_m, -0.2);
  EXPECT_TRUE(std::isinf(j.q_max_rad)) << "continuous joints have no position limit";
}

void expect_error(const std::string& path, const std::string& base, const std::string& tip,
                  const std::string& needle) {
  try {
    load_urdf(path, base, tip);
    ADD_FAILURE() << "expected InputError containing '" << needle << "'";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(needle), std::string::npos) << msg;
    EXPECT_NE(msg.find(path), std::string::npos) << "message names the file: " << msg;
  }
}

TEST_F(UrdfFile, PrismaticJointIsRefused) {
  const std::string f = write(link("a") + link("b") + joint("slide", "prismatic", "a", "b"));
  expect_error(f, "a", "b", "slide");
}

TEST_F(UrdfFile, MovingSideBranchIsRefused) {
  const std::string f =
      write(link("a") + link("b") + link("c") + link("d") + joint("j1", "revolute", "a", "b") +
            joint("j2", "revolute", "b", "d") + joint("finger", "revolute", "b", "c"));
  expect_error(f, "a", "d", "finger");
}

TEST_F(UrdfFile, UnknownLinksAreNamed) {
  const std::string f = write(link("a") + link("b") + joint("j1", "revolute", "a", "b"));
  expect_error(f, "a", "nope", "nope");
  expect_error(f, "zz", "b", "zz");
}

TEST_F(UrdfFile, MalformedXmlIsRefused) {
  const std::string f = write("<link name=\"a\"><joint");
  expect_error(f, "", "", "malformed");
}

TEST_F(UrdfFile, NonFiniteNumbersAreRefusedNotDropped) {
  // urdfdom drops an inertial whose mass it cannot read (the link would become massless) and
  // reads 1e400 as inf; both are refused with the element and the link named.
  auto bad_mass = [&](const std::string& value) {
    std::string arm = link("arm", 1.0);
    arm.replace(arm.find("value=\"") + 7, 8, value);
    return write(link("base") + arm + joint("pivot", "revolute", "base", "arm"));
  };
  // Also what urdfdom refuses but strtod would read: a space, hex floats, two numbers.
  for (const char* v : {"nan", "1e400", "-inf", "1kg", "", "1.00000 ", "0x1.1p4", "1.0000 0"}) {
    SCOPED_TRACE(v);
    expect_error(bad_mass(v), "base", "arm", "link 'arm'");
  }
  expect_error(bad_mass("-1.00000"), "base", "arm", "must be a number >= 0");
  expect_error(
      write(link("base") + link("arm", 1.0) + joint("pivot", "revolute", "base", "arm", "0 nan 0")),
      "base", "arm", "joint 'pivot'");
  expect_error(write(link("base") + link("arm", 1.0) +
                     joint("pivot", "revolute", "base", "arm", "0 0 0", "0 1e999 0")),
               "base", "arm", "axis");
  // A huge but finite axis is a direction: it is normalised without overflow.
  const RobotDescription d =
      load_urdf(write(link("base") + link("arm", 1.0) +
                      joint("pivot", "revolute", "base", "arm", "0 0 0", "0 1e308 1e308")),
                "base", "arm");
  EXPECT_NEAR(d.joints[0].axis.y(), std::sqrt(0.5), 1e-15);
}

TEST(UrdfMissing, MissingFileIsNamed) {
  expect_error("/nonexistent/robot.urdf", "", "", "cannot open");
}

}  // namespace
}  // namespace vsfc
