// The simulated plant on its own: built from a RobotDescription (the built-in PUMA 560) and
// PlantParams filled by hand; states made by equilibrium_state() / approach_state() and then
// edited. Tolerances: contact forces to 1e-6 N (the start pose comes from IK, converged to
// 1e-10 m, times K_e = 5e4 N/m gives at most 5e-6 N, in practice round-off); identities that the
// code evaluates in a few flops to 1e-9 relative; accelerations at rest to 1e-9 (a Cholesky
// solve of the 6x6 inertia on O(10) N m torques).
#include "vsfc/plant/plant.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "common/alloc_counter.hpp"
#include "common/plant_fixture.hpp"
#include "vsfc/dynamics/dynamics.hpp"
#include "vsfc/model/builtin.hpp"

namespace vsfc {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;
using Eigen::VectorXd;
using Sensor = ToolSensorParams::Sensor;

constexpr int kN = 6;

PlantParams params(Sensor sensor, ContactParams::Normal normal = ContactParams::Normal::kLinear) {
  return test::fig4_plant_params(sensor, normal);
}
const auto arm = test::plant_arm;

VecN q_guess() {
  return puma_pose("qn");  // the cases' simulate.q_guess_rad
}

std::string name(Sensor s) {
  return s == Sensor::kRigid ? "rigid" : "compliant";
}

/// Contact force (tool on environment) in the task frame: x, y tangential, z into the surface.
Vector3d force_K(Plant& plant, const VectorXd& y) {
  return plant.task_frame().transpose() * plant.contact_force(y.data());
}

// --- Task frame -----------------------------------------------------------------------------

TEST(TaskFrame, IsOrthonormalRightHandedWithZIntoSurface) {
  const std::vector<Vector3d> normals = {{0, 0, 1}, {0, 0, -1},     {1, 0, 0}, {-1, 0, 0},
                                         {0, 1, 0}, {0.3, -0.2, 1}, {5, 5, 5}, {1e-3, 0, 1}};
  for (const Vector3d& n : normals) {
    const Matrix3d R = task_frame_from_normal(n);
    EXPECT_NEAR((R.transpose() * R - Matrix3d::Identity()).norm(), 0.0, 1e-12) << n.transpose();
    EXPECT_NEAR(R.determinant(), 1.0, 1e-12) << n.transpose();
    EXPECT_NEAR((R.col(2) + n.normalized()).norm(), 0.0, 1e-12) << n.transpose();
    // x is the base x axis projected onto the plane (base y when the normal is along x).
    const Vector3d z = R.col(2);
    Vector3d proj = Vector3d::UnitX() - z.x() * z;
    if (proj.norm() < 1e-6) proj = Vector3d::UnitY() - z.y() * z;
    EXPECT_NEAR((R.col(0) - proj.normalized()).norm(), 0.0, 1e-12) << n.transpose();
  }
}

// --- Contact laws ---------------------------------------------------------------------------

TEST(ContactLaw, PenetrationAtInvertsTheNormalLawAtRest) {
  ContactParams c;
  c.normal = ContactParams::Normal::kLinear;
  c.stiffness_N_per_m = 5e4;
  for (double f : {0.0, 0.5, 3.0, 50.0})
    EXPECT_NEAR(c.stiffness_N_per_m * c.penetration_at(f), f, 1e-12 * f) << f;
  c.normal = ContactParams::Normal::kHuntCrossley;
  c.stiffness_N_per_m = 2e6;
  c.hc_exponent = 1.5;
  for (double f : {0.0, 0.5, 3.0, 50.0})
    EXPECT_NEAR(c.stiffness_N_per_m * std::pow(c.penetration_at(f), 1.5), f, 1e-12 * f) << f;
}

TEST(Equilibrium, ToolOnSurfacePressingWithRequestedForceAtRest) {
  for (Sensor s : {Sensor::kRigid, Sensor::kCompliant}) {
    for (auto law : {ContactParams::Normal::kLinear, ContactParams::Normal::kHuntCrossley}) {
      for (const Vector3d& n : {Vector3d(0, 0, 1), Vector3d(0.1, -0.15, 1).normalized()}) {
        PlantParams p = params(s, law);
        p.contact.surface_normal_W = n;
        Plant plant(arm(p), p);
        const double f = 3.0;
        const VectorXd y = plant.equilibrium_state(f, q_guess());
        const std::string what = name(s) + (law == ContactParams::Normal::kLinear ? " lin" : " hc");
        EXPECT_TRUE(plant.in_contact()) << what;
        ASSERT_EQ(y.size(), plant.state_size());
        EXPECT_EQ(y.segment(kN, kN).norm(), 0.0) << what << ": joint rates";
        if (plant.compliant()) {
          EXPECT_EQ(y.segment<3>(2 * kN + 3).norm(), 0.0) << what;
        }
        // Tool z along -normal (IK to 1e-10 rad).
        RobotData d(plant.model());
        forward_kinematics(plant.model(), d, y.head(kN));
        EXPECT_NEAR((d.T_tool.linear().col(2) + n).norm(), 0.0, 1e-9) << what;
        EXPECT_NEAR((plant.task_frame().col(2) + n).norm(), 0.0, 1e-12) << what;
        // The contact point sits penetration_at(f) below the surface.
        const double pen = n.dot(p.contact.surface_point_W_m - plant.contact_point(y.data()));
        EXPECT_NEAR(pen, p.contact.penetration_at(f), 1e-10) << what;
        const Vector3d fK = force_K(plant, y);
        EXPECT_NEAR(fK.z(), f, 1e-6) << what;
        EXPECT_NEAR(fK.head<2>().norm(), 0.0, 1e-9) << what << ": frictionless";
      }
    }
  }
}

TEST(Equilibrium, HoldingTorqueFromRneaGivesZeroAcceleration) {
  // At rest, the torque that RNEA gives for gravity plus the wrench the arm's tool point exerts
  // (the sensor spring on the tool, or the contact force through a rigid sensor) makes q'' = 0;
  // the compliant tool's acceleration is then the residual force over its mass.
  for (Sensor s : {Sensor::kRigid, Sensor::kCompliant}) {
    PlantParams p = params(s);
    Plant plant(arm(p), p);
    const VectorXd y = plant.equilibrium_state(3.0, q_guess());
    Vec6 w = Vec6::Zero();
    if (plant.compliant())
      w.head<3>() = -p.tool.stiffness_N_per_m * y.segment<3>(2 * kN);  // spring, arm on tool
    else
      w.head<3>() = plant.contact_force(y.data());  // tool on environment
    RobotData d(plant.model());
    const VecN zero = VecN::Zero(kN);
    const VecN tau = rnea(plant.model(), d, y.head(kN), zero, zero, p.dynamics, w);
    plant.set_torque(tau);
    VectorXd ydot(plant.state_size());
    ASSERT_EQ(plant.rhs(y.data(), ydot.data()), 0);
    EXPECT_EQ(ydot.head(kN).norm(), 0.0) << name(s);
    EXPECT_NEAR(ydot.segment(kN, kN).norm(), 0.0, 1e-9) << name(s);
    if (plant.compliant()) {
      EXPECT_EQ(ydot.segment<3>(2 * kN).norm(), 0.0);
      // The tool's acceleration: (contact force error) / m; the error is what IK left.
      const double force_error = std::abs(force_K(plant, y).z() - 3.0);
      EXPECT_LE(ydot.segment<3>(2 * kN + 3).norm(), force_error / p.tool.tool_mass_kg + 1e-9);
    }
    // Gravity alone does not hold it: the contact wrench matters (the test can fail).
    plant.set_torque(gravity(plant.model(), d, y.head(kN)));
    plant.rhs(y.data(), ydot.data());
    EXPECT_GT(ydot.segment(kN, kN).norm(), 1e-3) << name(s);
  }
}

TEST(Equilibrium, RefusesNegativeForceNamingTheKey) {
  PlantParams p = params(Sensor::kCompliant);
  p.origins.file = "case.toml";
  p.origins.key_origin["reference.initial_N"] = "case.toml:40";
  Plant plant(arm(p), p);
  try {
    plant.equilibrium_state(-1.0, q_guess());
    FAIL() << "accepted a negative force";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("case.toml:40"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("reference.initial_N"), std::string::npos) << e.what();
  }
}

TEST(ContactLaw, LinearNormalForceIsStiffnessTimesDepthPlusDampingTimesRate) {
  // Compliant sensor: the tool's own velocity d' moves the contact point, so the penetration
  // rate is set exactly without touching the arm.
  PlantParams p = params(Sensor::kCompliant);
  Plant plant(arm(p), p);
  VectorXd y = plant.equilibrium_state(3.0, q_guess());
  for (double rate : {0.01, -0.02}) {
    y.segment<3>(2 * kN + 3) = -rate * p.contact.surface_normal_W;  // into the surface: rate > 0
    const double want = 3.0 + p.contact.damping_N_s_per_m * rate;   // K_e d + D_e d'
    EXPECT_NEAR(force_K(plant, y).z(), want, 1e-6) << rate;
    double g;
    plant.roots(y.data(), &g);
    EXPECT_NEAR(g, want, 1e-6) << "in contact the root is the unclamped normal force";
  }
  // Pulling off fast: the unclamped force goes negative, the root's sign says "separating".
  y.segment<3>(2 * kN + 3) = 0.1 * p.contact.surface_normal_W;
  double g;
  plant.roots(y.data(), &g);
  EXPECT_NEAR(g, 3.0 - 5.0, 1e-6);
  EXPECT_LT(g, 0.0);
}

TEST(ContactLaw, HuntCrossleyForceIsKDepthPowNTimesOnePlusCRate) {
  PlantParams p = params(Sensor::kCompliant, ContactParams::Normal::kHuntCrossley);
  Plant plant(arm(p), p);
  VectorXd y = plant.equilibrium_state(3.0, q_guess());
  const double d0 = p.contact.penetration_at(3.0);
  EXPECT_NEAR(p.contact.stiffness_N_per_m * std::pow(d0, 1.5), 3.0, 1e-12);
  for (double rate : {0.1, -0.3}) {
    y.segment<3>(2 * kN + 3) = -rate * p.contact.surface_normal_W;
    EXPECT_NEAR(force_K(plant, y).z(), 3.0 * (1.0 + p.contact.hc_damping_s_per_m * rate), 1e-6);
  }
  // Deeper by one d0 at rest: K (2 d0)^n = 2^1.5 f (a linear law would give 2 f).
  y.segment<3>(2 * kN + 3).setZero();
  y.segment<3>(2 * kN) -= d0 * p.contact.surface_normal_W;
  EXPECT_NEAR(force_K(plant, y).z(), 3.0 * std::pow(2.0, 1.5), 1e-5);
}

TEST(ContactLaw, TangentialSpringDamperPullsBackToTheAnchor) {
  // The anchor is where contact was made; the tool displaced by (dx, dy) along the task frame's
  // x, y and moving at (vx, vy): the tool pushes the environment by k d + b v along the motion.
  PlantParams p = params(Sensor::kCompliant);
  p.contact.tangential = ContactParams::Tangential::kSpringDamper;
  p.contact.tangential_stiffness_N_per_m = {5e4, 2e4};
  p.contact.tangential_damping_N_s_per_m = {50.0, 20.0};
  Plant plant(arm(p), p);
  VectorXd y = plant.equilibrium_state(3.0, q_guess());
  EXPECT_NEAR(force_K(plant, y).head<2>().norm(), 0.0, 1e-6) << "at the anchor";
  const Matrix3d& RK = plant.task_frame();
  const double dx = 1e-4, dy = -2e-4, vx = 0.01, vy = 0.03;
  y.segment<3>(2 * kN) += dx * RK.col(0) + dy * RK.col(1);
  y.segment<3>(2 * kN + 3) = vx * RK.col(0) + vy * RK.col(1);
  const Vector3d fK = force_K(plant, y);
  EXPECT_NEAR(fK.x(), 5e4 * dx + 50.0 * vx, 1e-6);
  EXPECT_NEAR(fK.y(), 2e4 * dy + 20.0 * vy, 1e-6);
  EXPECT_NEAR(fK.z(), 3.0, 1e-6) << "sliding in the plane keeps the normal force";
}

TEST(ContactLaw, CoulombFrictionIsMuNormalForceTanhOfSlidingSpeedPerAxis) {
  PlantParams p = params(Sensor::kCompliant);
  p.contact.tangential = ContactParams::Tangential::kCoulomb;
  p.contact.friction_coefficient = 0.3;
  p.contact.friction_smoothing_m_s = 1e-3;
  Plant plant(arm(p), p);
  VectorXd y = plant.equilibrium_state(3.0, q_guess());
  const Matrix3d& RK = plant.task_frame();
  EXPECT_NEAR(force_K(plant, y).head<2>().norm(), 0.0, 1e-9) << "no sliding, no friction";
  // Position in the plane does not matter (no anchor spring), only the sliding velocity.
  y.segment<3>(2 * kN) += 1e-3 * RK.col(0);
  const double vx = 2e-3, vy = -0.5e-3, mu_fn = 0.3 * 3.0;
  y.segment<3>(2 * kN + 3) = vx * RK.col(0) + vy * RK.col(1);
  Vector3d fK = force_K(plant, y);
  EXPECT_NEAR(fK.x(), mu_fn * std::tanh(vx / 1e-3), 1e-6);  // along the motion (tool on env)
  EXPECT_NEAR(fK.y(), mu_fn * std::tanh(vy / 1e-3), 1e-6);
  // Fast sliding along x: the magnitude tends to mu f_n.
  y.segment<3>(2 * kN + 3) = 0.1 * RK.col(0);
  fK = force_K(plant, y);
  EXPECT_NEAR(fK.head<2>().norm(), mu_fn, 1e-6);
  // KNOWN ISSUE (asserts today's behaviour): the regularisation is per task axis,
  // mu f_n (tanh(v_x / eps), tanh(v_y / eps)), not isotropic mu f_n tanh(|v| / eps) v / |v|.
  // Sliding fast at (1, 0.1) m/s gives mu f_n (1, 1): sqrt(2) mu f_n (outside the friction
  // cone) and 39 degrees off the direction of motion. Isotropic Coulomb would give mu f_n along
  // (1, 0.1) / |(1, 0.1)|. Update this test when the law is made isotropic.
  y.segment<3>(2 * kN + 3) = 1.0 * RK.col(0) + 0.1 * RK.col(1);
  fK = force_K(plant, y);
  EXPECT_NEAR(fK.x(), mu_fn, 1e-6);
  EXPECT_NEAR(fK.y(), mu_fn, 1e-6);
  EXPECT_NEAR(fK.head<2>().norm(), std::sqrt(2.0) * mu_fn, 1e-6);
  // No adhesion: friction uses max(f_n, 0).
  y.segment<3>(2 * kN + 3) = 0.1 * RK.col(0) + 0.2 * p.contact.surface_normal_W;  // f_n < 0
  EXPECT_NEAR(force_K(plant, y).x(), 0.0, 1e-12);
}

TEST(ContactLaw, NoForceOutOfContactMode) {
  // The mode lives in the plant: out of contact there is no contact force even where the
  // state penetrates (the root function, not the RHS, decides when contact starts).
  PlantParams p = params(Sensor::kCompliant);
  p.contact.tangential = ContactParams::Tangential::kSpringDamper;
  Plant plant(arm(p), p);
  const VectorXd y = plant.equilibrium_state(3.0, q_guess());
  plant.set_contact(false, y);
  EXPECT_FALSE(plant.in_contact());
  EXPECT_EQ(plant.contact_force(y.data()), Vector3d::Zero());
  double g;
  plant.roots(y.data(), &g);
  // Out of contact the root is the penetration in mm (positive inside the surface).
  EXPECT_NEAR(g, 1e3 * p.contact.penetration_at(3.0), 1e-6);
  EXPECT_GT(g, 0.0);
}

TEST(Roots, ApproachStateIsAboveTheSurfaceWithNegativePenetration) {
  for (Sensor s : {Sensor::kRigid, Sensor::kCompliant}) {
    PlantParams p = params(s);
    Plant plant(arm(p), p);
    const double h = 0.01;
    const VectorXd y = plant.approach_state(h, q_guess());
    EXPECT_FALSE(plant.in_contact()) << name(s);
    EXPECT_EQ(plant.contact_force(y.data()), Vector3d::Zero()) << name(s);
    double g;
    plant.roots(y.data(), &g);
    EXPECT_NEAR(g, -1e3 * h, 1e-6) << name(s) << ": -h in mm (IK to 1e-10 m)";
    // Moving the surface up to the tool (by -h) brings the root to zero.
    plant.move_surface(-h);
    plant.roots(y.data(), &g);
    EXPECT_NEAR(g, 0.0, 1e-6) << name(s);
  }
}

TEST(Roots, MovingTheSurfaceAwayDropsTheNormalForce) {
  PlantParams p = params(Sensor::kRigid);
  Plant plant(arm(p), p);
  const VectorXd y = plant.equilibrium_state(3.0, q_guess());
  plant.move_surface(1e-4);  // gives way by 0.1 mm: K_e 1e-4 = 5 N less
  double g;
  plant.roots(y.data(), &g);
  EXPECT_NEAR(g, 3.0 - 5.0, 1e-6);
}

// --- Sensor ---------------------------------------------------------------------------------

TEST(Sensor, BothSensorsReadTheContactForceInSensorFrameAtEquilibrium) {
  // Tool z = -normal: the force the tool presses with is +f along the sensor's z.
  for (Sensor s : {Sensor::kRigid, Sensor::kCompliant}) {
    PlantParams p = params(s);
    Plant plant(arm(p), p);
    const VectorXd y = plant.equilibrium_state(3.0, q_guess());
    const Vector3d f_S = plant.sensor(y.data()).force_S;
    EXPECT_NEAR((f_S - Vector3d(0, 0, 3)).norm(), 0.0, 1e-6) << name(s);
  }
}

TEST(Sensor, FullCompensationLeavesExactlyTheContactForceInMotion) {
  // With gravity and inertia compensation the reading is R^T (tool on environment) at any
  // state, also while the arm accelerates (zero torque: it falls) and slides: the tool's weight
  // and m a cancel. 1e-9 relative to the O(10 N) forces involved.
  for (Sensor s : {Sensor::kRigid, Sensor::kCompliant}) {
    PlantParams p = params(s);
    p.contact.tangential = ContactParams::Tangential::kSpringDamper;
    Plant plant(arm(p), p);
    VectorXd y = plant.equilibrium_state(3.0, q_guess());
    for (int i = 0; i < kN; ++i) y[kN + i] = 0.01 * (i + 1) * (i % 2 ? -1 : 1);
    if (plant.compliant()) y.segment<3>(2 * kN + 3) = Vector3d(0.01, -0.02, 0.005);
    plant.set_torque(VecN::Zero(kN));
    RobotData d(plant.model());
    forward_kinematics(plant.model(), d, y.head(kN));
    const Vector3d want = d.T_tool.linear().transpose() * plant.contact_force(y.data());
    const Vector3d got = plant.sensor(y.data()).force_S;
    EXPECT_NEAR((got - want).norm(), 0.0, 1e-9 * std::max(1.0, want.norm())) << name(s);
  }
}

TEST(Sensor, GravityCompensationRemovesToolWeightInSensorFrame) {
  // Off minus on = -m R^T g: the tool's weight helps press, so uncompensated the sensor reads
  // f - m |g| along its z (tool z pointing down). Exact up to round-off.
  for (Sensor s : {Sensor::kRigid, Sensor::kCompliant}) {
    PlantParams on = params(s), off = params(s);
    off.tool.compensate_tool_gravity = false;
    Plant a(arm(on), on), b(arm(off), off);
    const VectorXd y = a.equilibrium_state(3.0, q_guess());
    b.equilibrium_state(3.0, q_guess());
    RobotData d(a.model());
    forward_kinematics(a.model(), d, y.head(kN));
    const Vector3d want = -0.2 * d.T_tool.linear().transpose() * a.model().gravity();
    const Vector3d diff = b.sensor(y.data()).force_S - a.sensor(y.data()).force_S;
    EXPECT_NEAR((diff - want).norm(), 0.0, 1e-9) << name(s);
    EXPECT_NEAR(diff.z(), -0.2 * 9.81, 1e-6) << name(s);
  }
}

TEST(Sensor, InertiaCompensationRemovesToolMassTimesAcceleration) {
  // Rigid sensor, arm falling under zero torque: off minus on = m R^T a_T, with a_T = J q'' +
  // J' q' the tool point's acceleration from the plant's own q''.
  PlantParams on = params(Sensor::kRigid), off = params(Sensor::kRigid);
  off.tool.compensate_tool_inertia = false;
  Plant a(arm(on), on), b(arm(off), off);
  VectorXd y = a.equilibrium_state(3.0, q_guess());
  b.equilibrium_state(3.0, q_guess());
  y[kN + 1] = 0.2;
  a.set_torque(VecN::Zero(kN));
  b.set_torque(VecN::Zero(kN));
  VectorXd ydot(a.state_size());
  a.rhs(y.data(), ydot.data());
  RobotData d(a.model());
  const VecN q = y.head(kN), qd = y.segment(kN, kN), qdd = ydot.segment(kN, kN);
  const Vector3d a_T =
      (jacobian(a.model(), d, q) * qdd).head<3>() + jdot_qdot(a.model(), d, q, qd).head<3>();
  ASSERT_GT(a_T.norm(), 1.0);  // it does accelerate
  const Vector3d want = 0.2 * d.T_tool.linear().transpose() * a_T;
  const Vector3d diff = b.sensor(y.data()).force_S - a.sensor(y.data()).force_S;
  EXPECT_NEAR((diff - want).norm(), 0.0, 1e-9 * want.norm());
}

TEST(Sensor, AnalogFilterStartsSettledOnTheReading) {
  PlantParams p = params(Sensor::kCompliant);
  p.tool.analog_filter = true;
  Plant plant(arm(p), p);
  ASSERT_EQ(plant.state_size(), 2 * kN + 6 + 3);
  const VectorXd y = plant.equilibrium_state(3.0, q_guess());
  EXPECT_NEAR((y.tail<3>() - plant.sensor(y.data()).force_S).norm(), 0.0, 1e-12);
  VectorXd ydot(plant.state_size());
  plant.rhs(y.data(), ydot.data());
  EXPECT_NEAR(ydot.tail<3>().norm(), 0.0, 1e-9) << "(s - y_f) / T_f";
}

// --- Validation and allocation --------------------------------------------------------------

TEST(Validate, RefusesCompliantSensorWithoutToolMassNamingKeyAndLine) {
  PlantParams p = params(Sensor::kCompliant);
  p.origins.file = "case.toml";
  p.origins.key_origin["tool.mass_kg"] = "case.toml:12";
  p.tool.tool_mass_kg = 0.0;
  try {
    p.validate();
    FAIL() << "accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("case.toml:12"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("tool.mass_kg"), std::string::npos) << e.what();
  }
  EXPECT_THROW(Plant(arm(p), p), InputError);
  p.tool.sensor = Sensor::kRigid;  // a rigid sensor needs no tool mass
  EXPECT_NO_THROW(p.validate());
}

TEST(Validate, RefusesZeroOrNonFiniteNormalNamingKeyAndLine) {
  for (const Vector3d& n :
       {Vector3d(Vector3d::Zero()), Vector3d(NAN, 0, 1), Vector3d(INFINITY, 0, 0)}) {
    PlantParams p = params(Sensor::kCompliant);
    p.origins.file = "case.toml";
    p.origins.key_origin["environment.surface_normal"] = "case.toml:7";
    p.contact.surface_normal_W = n;
    try {
      p.validate();
      ADD_FAILURE() << "accepted " << n.transpose();
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("case.toml:7"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("environment.surface_normal"), std::string::npos);
    }
  }
  // A key without a recorded line names the file.
  PlantParams p = params(Sensor::kCompliant);
  p.origins.file = "other.toml";
  p.contact.surface_normal_W.setZero();
  try {
    p.validate();
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("other.toml"), std::string::npos) << e.what();
  }
}

TEST(NoAlloc, RhsRootsAndSensorDoNotAllocate) {
  for (Sensor s : {Sensor::kRigid, Sensor::kCompliant}) {
    for (bool analog : {false, true}) {
      for (auto tan :
           {ContactParams::Tangential::kFrictionless, ContactParams::Tangential::kSpringDamper,
            ContactParams::Tangential::kCoulomb}) {
        PlantParams p = params(s);
        p.tool.analog_filter = analog;
        p.contact.tangential = tan;
        Plant plant(arm(p), p);
        VectorXd y = plant.equilibrium_state(3.0, q_guess()), ydot(plant.state_size());
        y[kN] = 0.01;
        plant.set_torque(VecN::Constant(kN, 1.0));
        double g;
        plant.sensor(y.data());  // warm-up (sizes its scratch once)
        long n;
        {
          test::AllocationGuard guard;
          for (bool contact : {true, false}) {
            plant.set_contact(contact, y);
            for (int k = 0; k < 5; ++k) {
              plant.rhs(y.data(), ydot.data());
              plant.roots(y.data(), &g);
              plant.sensor(y.data(), ydot.data());
              plant.sensor(y.data());
              plant.contact_force(y.data());
            }
          }
          n = test::allocations_counted();
        }
        EXPECT_EQ(n, 0) << name(s) << " analog " << analog << " tangential "
                        << static_cast<int>(tan);
      }
    }
  }
}

}  // namespace
}  // namespace vsfc
