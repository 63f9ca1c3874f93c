// Validation of robot descriptions and the built-in models' data.
#include <gtest/gtest.h>

#include "vsfc/model/builtin.hpp"
#include "vsfc/util/errors.hpp"

namespace vsfc {
namespace {

void expect_rejected(RobotDescription d, const std::string& needle) {
  try {
    RobotModel m(std::move(d));
    ADD_FAILURE() << "expected rejection mentioning " << needle;
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(RobotModel, RejectsBadLinkData) {
  RobotDescription d = puma560_description();
  d.joints[2].link.mass_kg = -1;
  expect_rejected(d, "joint 3");
  d = puma560_description();
  d.joints[1].link.inertia_kg_m2(0, 0) = -0.5;
  expect_rejected(d, "positive semidefinite");
  d = puma560_description();
  d.joints[0].gear_ratio = 0;
  expect_rejected(d, "gear_ratio");
  d = puma560_description();
  d.joints[4].q_min_rad = 2;
  d.joints[4].q_max_rad = 1;
  expect_rejected(d, "q_min_rad");
  d = puma560_description();
  d.joints[3].link.com_m.x() = std::nan("");
  expect_rejected(d, "com_m");
  d = puma560_description();
  d.joints.clear();
  expect_rejected(d, "0 joints");
  d = puma560_description();
  d.joints[0].axis = Eigen::Vector3d(1, 1, 0);
  expect_rejected(d, "unit vector");
}

TEST(RobotModel, BuiltinsAreBareArmsAndLabelled) {
  for (const auto& name : builtin_names()) {
    const RobotDescription d = builtin_description(name);
    EXPECT_TRUE(d.base.isApprox(Eigen::Isometry3d::Identity())) << name;
    EXPECT_TRUE(d.tool.isApprox(Eigen::Isometry3d::Identity())) << name;
    EXPECT_EQ(d.joints.size(), 6u);
  }
  EXPECT_FALSE(puma560_description().estimated);
  const RobotDescription p260 = puma260_description();
  EXPECT_TRUE(p260.estimated);
  EXPECT_NE(p260.source.find("ESTIMATE"), std::string::npos);
  EXPECT_THROW(builtin_description("kuka"), InputError);
}

TEST(RobotModel, Puma560ReflectedRotorAndFriction) {
  // Joint-side values of the toolbox convention: Jm G^2, B G^2, |G| Tc.
  const RobotModel m(puma560_description());
  EXPECT_NEAR(m.body(0).rotor_joint_kg_m2, 200e-6 * 62.6111 * 62.6111, 1e-12);
  EXPECT_NEAR(m.body(0).viscous_joint, 1.48e-3 * 62.6111 * 62.6111, 1e-12);
  EXPECT_NEAR(m.body(0).coulomb_pos_joint, 0.395 * 62.6111, 1e-12);
  EXPECT_NEAR(m.body(0).coulomb_neg_joint, -0.435 * 62.6111, 1e-12);
}

}  // namespace
}  // namespace vsfc
