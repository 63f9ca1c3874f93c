// Identities between the algorithms, at seeded random states, for both built-in arms and a
// PUMA 560 with base and tool transforms. Tolerances: 1e-9 relative for exact identities (round-off
// of ~100 flops on O(1..10) numbers), finite-difference checks at the truncation error of a
// central difference (h^2 times third derivatives ~ 1e-8 at h = 1e-5 with O(1) slopes).
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>

#include "common/random.hpp"
#include "vsfc/dynamics/dynamics.hpp"
#include "vsfc/model/builtin.hpp"

namespace vsfc {
namespace {

RobotDescription puma_on_pedestal_with_tool() {
  RobotDescription d = puma560_description();
  d.base.translation() = Eigen::Vector3d(0.1, -0.2, 0.67183);
  d.base.linear() =
      Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  d.tool.translation() = Eigen::Vector3d(0.01, 0.02, 0.1);
  d.tool.linear() =
      Eigen::AngleAxisd(-0.7, Eigen::Vector3d(0, 1, 1).normalized()).toRotationMatrix();
  d.gravity_m_s2 = Eigen::Vector3d(0.3, 0.0, -9.8);
  return d;
}

class Identities : public ::testing::TestWithParam<int> {
 protected:
  void SetUp() override {
    switch (GetParam()) {
      case 0:
        model_ = std::make_unique<RobotModel>(puma560_description());
        break;
      case 1:
        model_ = std::make_unique<RobotModel>(puma260_description());
        break;
      default:
        model_ = std::make_unique<RobotModel>(puma_on_pedestal_with_tool());
        break;
    }
    data_ = std::make_unique<RobotData>(*model_);
  }
  const RobotModel& model() const { return *model_; }
  RobotData& data() { return *data_; }
  int n() const { return model_->dof(); }

  std::unique_ptr<RobotModel> model_;
  std::unique_ptr<RobotData> data_;
};

DynamicsOptions rigid() {
  DynamicsOptions o;
  o.friction = false;
  return o;
}

TEST_P(Identities, InertiaColumnsMatchRnea) {
  test::Rng rng(11);
  for (int trial = 0; trial < 50; ++trial) {
    const VecN q = rng.vector(n(), -3, 3);
    const MatN D = crba(model(), data(), q);
    const VecN g = gravity(model(), data(), q);
    for (int j = 0; j < n(); ++j) {
      VecN e = VecN::Zero(n());
      e[j] = 1.0;
      const VecN col = rnea(model(), data(), q, VecN::Zero(n()), e, rigid()) - g;
      EXPECT_LT((col - D.col(j)).norm(), 1e-10 * (1 + D.norm())) << "column " << j;
    }
  }
}

TEST_P(Identities, InertiaSymmetricPositiveDefinite) {
  test::Rng rng(12);
  for (int trial = 0; trial < 100; ++trial) {
    const VecN q = rng.vector(n(), -3, 3);
    for (bool rotor : {true, false}) {
      DynamicsOptions o;
      o.rotor_inertia = rotor;
      const MatN D = crba(model(), data(), q, o);
      EXPECT_LT((D - D.transpose()).norm(), 1e-14 * D.norm());
      const Eigen::VectorXd ev = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(D).eigenvalues();
      EXPECT_GT(ev.minCoeff(), 0.0) << "rotor " << rotor;
    }
  }
}

TEST_P(Identities, ForwardInvertsInverseDynamics) {
  test::Rng rng(13);
  for (int trial = 0; trial < 100; ++trial) {
    const VecN q = rng.vector(n(), -3, 3), qd = rng.vector(n(), -2, 2),
               qdd = rng.vector(n(), -5, 5);
    const Vec6 w = rng.wrench(20);
    for (Frame f : {Frame::kBase, Frame::kTool}) {
      DynamicsOptions o;  // rotor and friction on
      const VecN tau = rnea(model(), data(), q, qd, qdd, o, w, f);
      ASSERT_TRUE(forward_dynamics(model(), data(), q, qd, tau, o, w, f));
      EXPECT_LT((data().qdd - qdd).norm(), 1e-9 * (1 + qdd.norm()));
    }
  }
}

TEST_P(Identities, CoriolisTimesVelocityIsRneaVelocityTerm) {
  test::Rng rng(14);
  for (int trial = 0; trial < 50; ++trial) {
    const VecN q = rng.vector(n(), -3, 3), qd = rng.vector(n(), -2, 2);
    const VecN g = gravity(model(), data(), q);
    const VecN h = rnea(model(), data(), q, qd, VecN::Zero(n()), rigid()) - g;
    const VecN Cqd = coriolis_matrix(model(), data(), q, qd) * qd;
    EXPECT_LT((Cqd - h).norm(), 1e-10 * (1 + h.norm()));
  }
}

TEST_P(Identities, DdotMinusTwoCIsSkewSymmetric) {
  test::Rng rng(15);
  const double h = 1e-5;
  for (int trial = 0; trial < 30; ++trial) {
    const VecN q = rng.vector(n(), -3, 3), qd = rng.vector(n(), -2, 2);
    const MatN Dp = crba(model(), data(), q + h * qd);
    const MatN Dm = crba(model(), data(), q - h * qd);
    const MatN Ddot = (Dp - Dm) / (2 * h);
    const MatN N = Ddot - 2 * coriolis_matrix(model(), data(), q, qd);
    EXPECT_LT((N + N.transpose()).norm(), 1e-7 * (1 + Ddot.norm()));
  }
}

TEST_P(Identities, StaticWrenchMapsThroughJacobianTranspose) {
  test::Rng rng(16);
  for (int trial = 0; trial < 50; ++trial) {
    const VecN q = rng.vector(n(), -3, 3);
    const Vec6 w = rng.wrench(50);
    const VecN g = gravity(model(), data(), q);
    for (Frame f : {Frame::kBase, Frame::kTool}) {
      const VecN tau = rnea(model(), data(), q, VecN::Zero(n()), VecN::Zero(n()), {}, w, f);
      const Mat6N J = jacobian(model(), data(), q, f);
      EXPECT_LT((tau - g - J.transpose() * w).norm(), 1e-10 * (1 + tau.norm()));
    }
  }
}

// Angular velocity from two rotations a small step apart: vee(log(R+ R-^T)) / (2h).
Eigen::Vector3d angular_rate(const Eigen::Matrix3d& Rp, const Eigen::Matrix3d& Rm, double h) {
  const Eigen::AngleAxisd aa(Rp * Rm.transpose());
  return aa.axis() * aa.angle() / (2 * h);
}

TEST_P(Identities, JacobianMatchesFiniteDifferences) {
  test::Rng rng(17);
  const double h = 1e-6;
  for (int trial = 0; trial < 30; ++trial) {
    const VecN q = rng.vector(n(), -3, 3);
    const Mat6N J = jacobian(model(), data(), q, Frame::kBase);
    const Eigen::Matrix3d R0 = data().T_tool.linear();
    for (int j = 0; j < n(); ++j) {
      VecN dq = VecN::Zero(n());
      dq[j] = h;
      forward_kinematics(model(), data(), q + dq);
      const Eigen::Isometry3d Tp = data().T_tool;
      forward_kinematics(model(), data(), q - dq);
      const Eigen::Isometry3d Tm = data().T_tool;
      const Eigen::Vector3d v = (Tp.translation() - Tm.translation()) / (2 * h);
      const Eigen::Vector3d w = angular_rate(Tp.linear(), Tm.linear(), h);
      EXPECT_LT((v - J.block<3, 1>(0, j)).norm(), 1e-8) << "joint " << j;
      EXPECT_LT((w - J.block<3, 1>(3, j)).norm(), 1e-8) << "joint " << j;
    }
    const Eigen::MatrixXd Jt = jacobian(model(), data(), q, Frame::kTool), Jb = J;
    const Eigen::MatrixXd Rt = R0.transpose();
    EXPECT_LT((Jt.topRows(3) - Rt * Jb.topRows(3)).norm(), 1e-12);
    EXPECT_LT((Jt.bottomRows(3) - Rt * Jb.bottomRows(3)).norm(), 1e-12);
  }
}

TEST_P(Identities, JdotQdotMatchesFiniteDifferences) {
  test::Rng rng(18);
  const double h = 1e-6;
  for (int trial = 0; trial < 30; ++trial) {
    const VecN q = rng.vector(n(), -3, 3), qd = rng.vector(n(), -2, 2);
    for (Frame f : {Frame::kBase, Frame::kTool}) {
      // d/dt (J q') at fixed q' along q(t) = q + t q'. In the tool frame the axes rotate, so the
      // reference is R^T times the base-frame derivative, not the derivative of J_tool q'.
      const Mat6N Jp = jacobian(model(), data(), q + h * qd, Frame::kBase);
      const Mat6N Jm = jacobian(model(), data(), q - h * qd, Frame::kBase);
      Vec6 want = (Jp - Jm) * qd / (2 * h);
      forward_kinematics(model(), data(), q);
      if (f == Frame::kTool) {
        const Eigen::Matrix3d Rt = data().T_tool.linear().transpose();
        want.head<3>() = Rt * want.head<3>().eval();
        want.tail<3>() = Rt * want.tail<3>().eval();
      }
      const Vec6 got = jdot_qdot(model(), data(), q, qd, f);
      EXPECT_LT((got - want).norm(), 1e-7 * (1 + want.norm()));
    }
  }
}

// Total energy: kinetic 1/2 q'^T D q' (rotors included) plus gravitational potential.
double energy(const RobotModel& m, RobotData& d, const VecN& q, const VecN& qd) {
  const double T = 0.5 * qd.dot(crba(m, d, q) * qd);
  forward_kinematics(m, d, q);
  double U = 0;
  for (int i = 0; i < m.dof(); ++i) U -= m.body(i).mass_kg * m.gravity().dot(d.c[i]);
  return T + U;
}

TEST_P(Identities, EnergyConservedInFreeMotion) {
  // No torque, no friction: RK4 at 0.1 ms over 2 s keeps the truncation error near 1e-10.
  const DynamicsOptions o = rigid();
  VecN q = puma_pose("qn") + VecN::Constant(6, 0.1), qd(6);
  qd << 0.8, -0.6, 1.0, 1.5, -1.2, 2.0;
  const VecN tau = VecN::Zero(6);
  auto f = [&](const VecN& x, const VecN& v) {
    EXPECT_TRUE(forward_dynamics(model(), data(), x, v, tau, o));
    return VecN(data().qdd);
  };
  const double E0 = energy(model(), data(), q, qd);
  double max_kinetic = 0, max_drift = 0;
  const double dt = 1e-4;
  for (int k = 0; k < 20000; ++k) {
    const VecN a1 = f(q, qd);
    const VecN v2 = qd + 0.5 * dt * a1, a2 = f(q + 0.5 * dt * qd, v2);
    const VecN v3 = qd + 0.5 * dt * a2, a3 = f(q + 0.5 * dt * v2, v3);
    const VecN v4 = qd + dt * a3, a4 = f(q + dt * v3, v4);
    q += dt / 6 * (qd + 2 * v2 + 2 * v3 + v4);
    qd += dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4);
    if (k % 100 == 99) {
      max_drift = std::max(max_drift, std::abs(energy(model(), data(), q, qd) - E0));
      max_kinetic = std::max(max_kinetic, 0.5 * qd.dot(crba(model(), data(), q) * qd));
    }
  }
  // Relative to the energy that sloshes between kinetic and potential.
  EXPECT_GT(max_kinetic, 1e-3);
  EXPECT_LT(max_drift / max_kinetic, 1e-6) << "drift " << max_drift << " J";
}

INSTANTIATE_TEST_SUITE_P(Arms, Identities, ::testing::Values(0, 1, 2), [](const auto& info) {
  return std::string(info.param == 0   ? "puma560"
                     : info.param == 1 ? "puma260"
                                       : "puma560_base_tool");
});

// jacobian() keeps the base-axes J of the current frames (RobotData::j_base_valid): whatever
// was asked before on the same RobotData (tool axes at the same q, another q, the same q again),
// the answer must be bit for bit that of a fresh RobotData.
TEST(JacobianCache, EveryAnswerEqualsAFreshComputation) {
  const RobotModel model(puma_on_pedestal_with_tool());  // a tool rotation: tool axes differ
  test::Rng rng(17);
  RobotData data(model);
  for (int trial = 0; trial < 50; ++trial) {
    const VecN q = rng.vector(6, -2.5, 2.5), q2 = rng.vector(6, -2.5, 2.5);
    const auto fresh = [&](const VecN& at, Frame f) {
      RobotData d(model);
      return Mat6N(jacobian(model, d, at, f));
    };
    const Mat6N base = fresh(q, Frame::kBase), tool = fresh(q, Frame::kTool);
    ASSERT_GT((base - tool).norm(), 1e-3);  // the two frames do differ here
    // base, base again, tool, base, another q, back: each against a fresh computation
    EXPECT_EQ(jacobian(model, data, q, Frame::kBase), base);
    EXPECT_EQ(jacobian(model, data, q, Frame::kBase), base);
    EXPECT_EQ(jacobian(model, data, q, Frame::kTool), tool);
    EXPECT_EQ(jacobian(model, data, q, Frame::kBase), base);
    EXPECT_EQ(jacobian(model, data, q2, Frame::kBase), fresh(q2, Frame::kBase));
    EXPECT_EQ(jacobian(model, data, q, Frame::kTool), tool);
    EXPECT_EQ(jacobian(model, data, q, Frame::kTool), tool);
  }
}

}  // namespace
}  // namespace vsfc
