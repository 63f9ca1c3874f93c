// The hybrid controller on its own: built from ControllerParams filled by hand and the built-in
// PUMA 560 as its nominal model, driven with hand-made encoder and force inputs (no plant).
// Tolerances: 1e-12 relative for closed forms the code evaluates with a few flops (the same
// formula up to round-off), 1e-9 relative for quantities that go through RNEA / a 6x6 solve
// (~1e3 flops on O(10) N m numbers), and exact equality where the code must be deterministic.
#include "vsfc/control/controller.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "common/alloc_counter.hpp"
#include "vsfc/dynamics/dynamics.hpp"
#include "vsfc/model/builtin.hpp"
#include "vsfc/plant/plant.hpp"

namespace vsfc {
namespace {

/// The paper's Fig. 4 gains (cases/paper-fig4-sign.toml), typed by hand, with per-axis values
/// made distinct where a test must catch an axis mix-up.
ControllerParams paper_params() {
  ControllerParams p;
  p.T_F = 0.0106;
  p.divider = 6;
  p.law = ControllerParams::Law::kSign;
  p.Kp = Vec6::Constant(400.0);
  p.Kv = Vec6::Constant(40.0);
  p.T_s = Vec3::Constant(0.02);
  p.K_s = Vec3::Constant(0.036);
  p.K_i = Vec3::Constant(3e-5);
  p.T = Vec3::Constant(0.025);
  p.u0 = Vec3::Constant(1.0);
  p.delta = Vec3::Constant(0.1);
  p.phi = Vec3::Constant(1.0);
  p.k1 = Vec3::Constant(1.0);
  p.k2 = Vec3::Constant(1.0);
  p.f_initial = Vec3(0, 0, 3);
  p.num_segments = 0;
  p.analog_filter = false;
  p.T_f = 0.02;
  p.sample_every = 1;
  return p;
}

/// Position control on every task axis (no force axis, no feed-forward) in a tilted task frame:
/// the tests set distinct gains per axis, to catch axis and transpose mix-ups.
ControllerParams position_only_params() {
  ControllerParams p = paper_params();
  p.force_axis = {false, false, false};
  p.force_feedforward = false;
  p.R_K = task_frame_from_normal(Vec3(0.2, 0.3, 1.0));
  return p;
}

/// PUMA 560 "nominal" pose qn (the cases' q_guess): away from the wrist and elbow singularities.
VecN qn() {
  return puma_pose("qn");
}

ControllerInput at_rest(const VecN& q, const Vec3& force_S = Vec3::Zero(), bool sample = true) {
  ControllerInput in;
  in.q = q;
  in.qd = VecN::Zero(q.size());
  in.force_sample = sample;
  in.force_S = force_S;
  return in;
}

double rel_tol(double want, double rel) {
  return rel * std::abs(want) + 1e-300;
}

class ControllerTest : public ::testing::Test {
 protected:
  RobotModel model_{puma560_description()};
};

// --- The switching laws as pure functions ---------------------------------------------------

TEST_F(ControllerTest, SignLawIsU0TimesSignOfHWithSignOfZeroZero) {
  ControllerParams p = paper_params();
  p.u0 = Vec3(1.0, 2.0, 3.0);
  const HybridController c(model_, p);
  for (int j = 0; j < 3; ++j) {
    EXPECT_EQ(c.law(j, 0.7, 5.0), p.u0[j]) << j;
    EXPECT_EQ(c.law(j, -1e-9, 5.0), -p.u0[j]) << j;
    EXPECT_EQ(c.law(j, 0.0, 5.0), 0.0) << j;  // sign(0) = 0: no push when on the surface
    EXPECT_EQ(c.law(j, 0.7, 5.0, 123.0), p.u0[j]) << "sign ignores st_v";
  }
}

TEST_F(ControllerTest, ContLawIsAbsErrorTimesHOverAbsHPlusDelta) {
  ControllerParams p = paper_params();
  p.law = ControllerParams::Law::kCont;
  p.delta = Vec3(0.1, 0.2, 0.5);
  const HybridController c(model_, p);
  for (int j = 0; j < 3; ++j) {
    for (double h : {-3.0, -0.05, 0.0, 0.05, 3.0}) {
      for (double fe : {-2.0, 0.0, 1.5}) {
        const double want = std::abs(fe) * h / (std::abs(h) + p.delta[j]);  // eqs. 24, 25
        EXPECT_NEAR(c.law(j, h, fe), want, rel_tol(want, 1e-15)) << j << " " << h << " " << fe;
      }
    }
  }
  // The output takes h's sign, never fe's (|f_e| is the gain).
  EXPECT_LT(c.law(0, -1.0, 2.0), 0.0);
  EXPECT_GT(c.law(0, 1.0, -2.0), 0.0);
}

TEST_F(ControllerTest, SatLawIsU0TimesClampedHOverPhi) {
  ControllerParams p = paper_params();
  p.law = ControllerParams::Law::kSat;
  p.u0 = Vec3(1.0, 2.0, 3.0);
  p.phi = Vec3(0.5, 1.0, 4.0);
  const HybridController c(model_, p);
  for (int j = 0; j < 3; ++j) {
    EXPECT_NEAR(c.law(j, 0.25 * p.phi[j], 0.0), 0.25 * p.u0[j], 1e-15) << j;  // linear band
    EXPECT_NEAR(c.law(j, -0.5 * p.phi[j], 0.0), -0.5 * p.u0[j], 1e-15) << j;
    EXPECT_EQ(c.law(j, 10.0 * p.phi[j], 0.0), p.u0[j]) << j;  // saturated
    EXPECT_EQ(c.law(j, -10.0 * p.phi[j], 0.0), -p.u0[j]) << j;
    EXPECT_EQ(c.law(j, 0.0, 0.0), 0.0) << j;
  }
}

TEST_F(ControllerTest, SuperTwistingLawIsK1SqrtAbsHSignHPlusIntegral) {
  ControllerParams p = paper_params();
  p.law = ControllerParams::Law::kSuperTwisting;
  p.k1 = Vec3(1.0, 2.0, 3.0);
  const HybridController c(model_, p);
  for (int j = 0; j < 3; ++j) {
    EXPECT_NEAR(c.law(j, 4.0, 0.0), 2.0 * p.k1[j], 1e-15) << j;
    EXPECT_NEAR(c.law(j, -4.0, 0.0), -2.0 * p.k1[j], 1e-15) << j;
    EXPECT_NEAR(c.law(j, 4.0, 0.0, 0.5), 2.0 * p.k1[j] + 0.5, 1e-15) << j;
    EXPECT_EQ(c.law(j, 0.0, 0.0, -0.25), -0.25) << j;  // on the surface only v remains
  }
}

TEST_F(ControllerTest, LawIsPureSameArgumentsSameValueAfterSteps) {
  // law() is const and reads no state that step() changes (super-twisting's v is an argument).
  for (auto law : {ControllerParams::Law::kSign, ControllerParams::Law::kCont,
                   ControllerParams::Law::kSat, ControllerParams::Law::kSuperTwisting}) {
    ControllerParams p = paper_params();
    p.law = law;
    HybridController c(model_, p);
    const double a = c.law(2, 0.3, 1.2, 0.1), b = c.law(2, 0.3, 1.2, 0.1);
    EXPECT_EQ(a, b);
    c.reset(at_rest(qn()));
    for (int k = 0; k < 13; ++k) c.step(at_rest(qn(), Vec3(0, 0, 0.1 * k)));
    EXPECT_EQ(c.law(2, 0.3, 1.2, 0.1), a) << static_cast<int>(law);
  }
}

// --- Multirate schedule ---------------------------------------------------------------------

TEST_F(ControllerTest, ForceLoopRunsEveryDividerTicksAndHoldsHAndZBetween) {
  ControllerParams p = paper_params();
  p.law = ControllerParams::Law::kSat;  // z follows h (|h| < phi), so z changes with h
  p.phi = Vec3::Constant(100.0);
  HybridController c(model_, p);
  EXPECT_DOUBLE_EQ(c.params().T_P(), p.T_F / 6);
  c.reset(at_rest(qn()));
  Vec3 h_prev = Vec3::Constant(NAN), z_prev = Vec3::Constant(NAN);
  for (long k = 0; k < 40; ++k) {
    c.step(at_rest(qn()));
    const ControllerSnapshot& s = c.snapshot();
    EXPECT_EQ(s.tick, k);
    EXPECT_NEAR(s.t_s, static_cast<double>(k) * p.T_F / 6, 1e-15);
    EXPECT_EQ(s.force_tick, k % 6 == 0) << k;
    if (k % 6 != 0) {
      EXPECT_EQ(s.h, h_prev) << "h changed between force ticks at " << k;
      EXPECT_EQ(s.z, z_prev) << "z changed between force ticks at " << k;
    } else if (k > 0) {
      // h = f_e - K_s w on axis z (f_e = 3 N, w grows): it must move at every force tick.
      EXPECT_NE(s.h.z(), h_prev.z()) << k;
      EXPECT_NE(s.z.z(), z_prev.z()) << k;
    }
    h_prev = s.h;
    z_prev = s.z;
  }
}

TEST_F(ControllerTest, SecondFilterAndIntegratorFollowExactZohSolution) {
  // A constant force error of fixed sign holds z = u0 sign(f_e) for good (|K_s w| < |f_e|), so
  // T w' + w = z, X_f' = K_i w from rest have the closed forms
  //   w = z (1 - e^{-t/T}),  X_f = K_i z (t - T (1 - e^{-t/T})),
  // which the code must reproduce at every tick, force tick or not, to round-off (1e-12 rel).
  ControllerParams p = paper_params();
  p.u0 = Vec3(0.5, 1.0, 2.0);
  p.K_i = Vec3(1e-5, 2e-5, 3e-5);
  p.T = Vec3(0.01, 0.025, 0.05);
  p.f_initial = Vec3(1.0, -2.0, 3.0);  // measured force stays 0: f_e = f_d
  HybridController c(model_, p);
  c.reset(at_rest(qn()));
  const Vec3 z(p.u0[0], -p.u0[1], p.u0[2]);
  for (long k = 0; k <= 6 * 20; ++k) {
    c.step(at_rest(qn()));
    const ControllerSnapshot& s = c.snapshot();
    const double t = static_cast<double>(k) * p.T_P();
    for (int j = 0; j < 3; ++j) {
      ASSERT_EQ(s.z[j], z[j]) << "the sign of h flipped; the closed form does not apply";
      const double w = -z[j] * std::expm1(-t / p.T[j]);
      const double Xf = p.K_i[j] * z[j] * (t + p.T[j] * std::expm1(-t / p.T[j]));
      EXPECT_NEAR(s.w[j], w, rel_tol(w, 1e-12)) << "tick " << k << " axis " << j;
      EXPECT_NEAR(s.X_f[j], Xf, rel_tol(Xf, 1e-12)) << "tick " << k << " axis " << j;
    }
  }
}

TEST_F(ControllerTest, NonForceAxisKeepsZeroSwitchingAndIntegrator) {
  ControllerParams p = paper_params();
  p.force_axis = {true, false, true};
  p.f_initial = Vec3(1.0, 1.0, 1.0);
  HybridController c(model_, p);
  c.reset(at_rest(qn()));
  for (int k = 0; k < 25; ++k) c.step(at_rest(qn()));
  const ControllerSnapshot& s = c.snapshot();
  EXPECT_EQ(s.h.y(), 0.0);
  EXPECT_EQ(s.z.y(), 0.0);
  EXPECT_EQ(s.w.y(), 0.0);
  EXPECT_EQ(s.X_f.y(), 0.0);
  EXPECT_GT(s.X_f.x(), 0.0);  // the force axes do integrate
  EXPECT_GT(s.X_f.z(), 0.0);
}

// --- Reference profile ----------------------------------------------------------------------

TEST_F(ControllerTest, ReferenceStepsAndRampsAtTheirTimes) {
  ControllerParams p = paper_params();
  p.f_initial = Vec3(0, 0, 3);
  p.segments[0] = {1.0, 0.0, Vec3(0, 0, 6)};  // step at 1 s
  p.segments[1] = {2.0, 0.5, Vec3(1, 0, 4)};  // ramp from 2 s to 2.5 s
  p.num_segments = 2;
  const HybridController c(model_, p);
  Vec3 f, fd;
  auto ref = [&](double t) { c.reference(t, f, fd); };
  ref(0.0);
  EXPECT_EQ(f, Vec3(0, 0, 3));
  EXPECT_EQ(fd, Vec3::Zero());
  ref(std::nextafter(1.0, 0.0));
  EXPECT_EQ(f, Vec3(0, 0, 3)) << "the step came early";
  ref(1.0);
  EXPECT_EQ(f, Vec3(0, 0, 6)) << "a step takes effect at its start time";
  EXPECT_EQ(fd, Vec3::Zero()) << "a step enters through f_d alone";
  ref(2.0);
  EXPECT_EQ(f, Vec3(0, 0, 6));
  ref(2.25);  // half way: (6 + 4) / 2 on z, (0 + 1) / 2 on x; slope (target - start) / ramp
  EXPECT_NEAR((f - Vec3(0.5, 0, 5)).norm(), 0.0, 1e-14);
  EXPECT_NEAR((fd - Vec3(2, 0, -4)).norm(), 0.0, 1e-14);
  ref(2.5);
  EXPECT_EQ(f, Vec3(1, 0, 4));
  EXPECT_EQ(fd, Vec3::Zero());
  ref(100.0);
  EXPECT_EQ(f, Vec3(1, 0, 4));
}

TEST_F(ControllerTest, UnloadRampsFromPresentDesiredForceToZero) {
  ControllerParams p = paper_params();
  p.f_initial = Vec3(1, -2, 4);
  HybridController c(model_, p);
  c.reset(at_rest(qn()));
  for (int k = 0; k < 10; ++k) c.step(at_rest(qn()));
  EXPECT_FALSE(c.unloading());
  const double t0 = 10 * p.T_P(), ramp = 0.2;
  c.begin_unload(ramp);
  EXPECT_TRUE(c.unloading());
  Vec3 f, fd;
  c.reference(t0 - 1e-9, f, fd);
  EXPECT_EQ(f, p.f_initial) << "the past is unchanged";
  c.reference(t0, f, fd);
  EXPECT_NEAR((f - p.f_initial).norm(), 0.0, 1e-14);
  c.reference(t0 + 0.25 * ramp, f, fd);
  EXPECT_NEAR((f - 0.75 * p.f_initial).norm(), 0.0, 1e-12);  // t0 round-off in (t - t0) / ramp
  EXPECT_NEAR((fd + p.f_initial / ramp).norm(), 0.0, 1e-12);
  c.reference(t0 + ramp + 1e-9, f, fd);
  EXPECT_EQ(f, Vec3::Zero());
  EXPECT_EQ(fd, Vec3::Zero());
  // And the step() that follows uses it: its f_d is the present value at t0.
  c.step(at_rest(qn()));
  EXPECT_NEAR((c.snapshot().f_d - p.f_initial).norm(), 0.0, 1e-14);
  // Unloading at once: zero from the next tick.
  c.begin_unload(0.0);
  c.step(at_rest(qn()));
  EXPECT_EQ(c.snapshot().f_d, Vec3::Zero());
}

// --- Force measurement ----------------------------------------------------------------------

TEST_F(ControllerTest, SensorForceIsRotatedIntoTaskFrame) {
  // f_m = R_K^T R f_S with R the tool orientation from the nominal model at the encoders, and
  // a tilted task frame, so that a missing or transposed rotation shows (1e-12: two 3x3 products).
  ControllerParams p = paper_params();
  p.R_K = task_frame_from_normal(Vec3(0.3, -0.2, 1.0));
  HybridController c(model_, p);
  VecN q = qn();
  q[3] = 0.4;
  q[5] = -0.7;
  c.reset(at_rest(q));
  RobotData d(model_);
  forward_kinematics(model_, d, q);
  const Vec3 f_S(1.0, -2.0, 3.5);
  c.step(at_rest(q, f_S));
  const Vec3 want = p.R_K.transpose() * (d.T_tool.linear() * f_S);
  EXPECT_NEAR((c.snapshot().f_m - want).norm(), 0.0, 1e-12 * want.norm());
  // The digital filter W_f takes one step toward it: f = (1 - b) f_m from f = 0.
  const double b = std::exp(-p.T_P() / p.T_f);
  EXPECT_NEAR((c.snapshot().f - (1 - b) * want).norm(), 0.0, 1e-12 * want.norm());
  // Without a new sample the measurement is held.
  c.step(at_rest(q, Vec3(100, 100, 100), false));
  EXPECT_NEAR((c.snapshot().f_m - want).norm(), 0.0, 1e-12 * want.norm());
}

// --- Position loop --------------------------------------------------------------------------

TEST_F(ControllerTest, AtRestWithNoErrorTorqueIsGravity) {
  // Zero desired and measured force, at the reset pose, at rest: h = 0, z = 0, a* = 0, so the
  // computed torque is G(q) (1e-9 relative: RNEA vs gravity(), both O(1e2) flops).
  ControllerParams p = paper_params();
  p.f_initial = Vec3::Zero();
  HybridController c(model_, p);
  RobotData d(model_);
  for (const VecN& q : {qn(), VecN(puma_pose("qr")), VecN(puma_pose("qz"))}) {
    c.reset(at_rest(q));
    for (int k = 0; k < 7; ++k) {
      const VecN tau = c.step(at_rest(q));
      const VecN G = gravity(model_, d, q);
      EXPECT_NEAR((tau - G).norm(), 0.0, 1e-9 * std::max(1.0, G.norm())) << "tick " << k;
      EXPECT_EQ(c.snapshot().saturated_joints, 0);
    }
  }
}

TEST_F(ControllerTest, ForceFeedforwardAddsJacobianTransposeOfMeasuredForce) {
  // No force axis (no force loop reference), a constant sensor force at the reset pose:
  // tau = G + J^T (R f_S, 0) with feed-forward, tau = G without.
  ControllerParams p = paper_params();
  p.force_axis = {false, false, false};
  p.R_K = task_frame_from_normal(Vec3(0.0, 0.2, 1.0));
  const VecN q = qn();
  const Vec3 f_S(2.0, -1.0, 5.0);
  RobotData d(model_);
  const VecN G = gravity(model_, d, q);
  const Mat6N J = jacobian(model_, d, q);
  Vec6 w = Vec6::Zero();
  w.head<3>() = d.T_tool.linear() * f_S;
  const VecN want = G + J.transpose() * w;
  for (bool ff : {true, false}) {
    p.force_feedforward = ff;
    HybridController c(model_, p);
    c.reset(at_rest(q, f_S));
    const VecN tau = c.step(at_rest(q, f_S));
    const VecN& ref = ff ? want : G;
    EXPECT_NEAR((tau - ref).norm(), 0.0, 1e-9 * ref.norm()) << "feed-forward " << ff;
  }
}

TEST_F(ControllerTest, ResolvedAccelerationIsPdLawInTaskFrame) {
  // No force axes: X_r = 0. (a) The tool translated by dp (same orientation, by IK) at rest:
  // J q'' = (-R_K diag(Kp) R_K^T dp, 0). (b) At the reset pose with a tool velocity (v, 0):
  // J q'' + J' q' = (-R_K diag(Kv) R_K^T v, 0). q'' is recovered from the torque through the
  // nominal model: q'' = D^-1 (tau - rnea(q, q', 0)). Distinct gains per axis and a tilted task
  // frame catch axis and transpose mix-ups. Tolerance: IK leaves 1e-10 m / rad, times Kp.
  ControllerParams p = position_only_params();
  p.Kp << 100, 400, 900, 400, 400, 400;
  p.Kv << 10, 20, 30, 40, 40, 40;
  HybridController c(model_, p);
  RobotData d(model_);
  DynamicsOptions nominal;
  nominal.friction = false;
  const VecN q0 = qn();
  auto joint_acc = [&](const VecN& q, const VecN& qd, const VecN& tau) {
    const VecN bias = rnea(model_, d, q, qd, VecN::Zero(6), nominal);
    const MatN D = crba(model_, d, q, nominal);
    return VecN(D.ldlt().solve(tau - bias));
  };
  // (a) position error
  c.reset(at_rest(q0));
  forward_kinematics(model_, d, q0);
  const Eigen::Matrix3d R0 = d.T_tool.linear();
  const Vec3 p0 = d.T_tool.translation(), dp(1e-3, -2e-3, 1.5e-3);
  VecN q = q0;
  ASSERT_TRUE(inverse_kinematics(model_, d, p0 + dp, R0, q));
  const VecN tau = c.step(at_rest(q));
  const Vec3 dpK = p.R_K.transpose() * dp;
  Vec6 want = Vec6::Zero();
  want.head<3>() = p.R_K * (-p.Kp.head<3>().cwiseProduct(dpK));
  const Mat6N J = jacobian(model_, d, q);
  const Vec6 got = J * joint_acc(q, VecN::Zero(6), tau);
  EXPECT_NEAR((got - want).norm(), 0.0, 1e-6) << got.transpose() << "\n" << want.transpose();
  EXPECT_NEAR((c.snapshot().task_error.head<3>() + dpK).norm(), 0.0, 1e-9);
  EXPECT_LT(c.snapshot().task_error.tail<3>().norm(), 1e-9);
  EXPECT_FALSE(c.snapshot().dls);
  // (b) velocity error
  c.reset(at_rest(q0));
  const Mat6N J0 = jacobian(model_, d, q0);
  Vec6 twist = Vec6::Zero();
  twist.head<3>() = Vec3(0.01, 0.02, -0.03);
  const VecN qd = Eigen::Matrix<double, 6, 6>(J0).partialPivLu().solve(twist);
  ControllerInput in = at_rest(q0);
  in.qd = qd;
  const VecN tau_b = c.step(in);
  const Vec6 jdqd = jdot_qdot(model_, d, q0, qd);
  const Vec6 got_b = J0 * joint_acc(q0, qd, tau_b) + jdqd;
  Vec6 want_b = Vec6::Zero();
  want_b.head<3>() = p.R_K * (-p.Kv.head<3>().cwiseProduct(p.R_K.transpose() * twist.head<3>()));
  // Tolerance: a 6x6 solve of an O(1) system, 1e-9 relative to |J'q'| ~ 1e-3.
  EXPECT_NEAR((got_b - want_b).norm(), 0.0, 1e-9) << got_b.transpose() << "\n"
                                                  << want_b.transpose();
}

TEST_F(ControllerTest, SingularPoseUsesDampedLeastSquares) {
  // qz has q5 = 0 (wrist singularity, det J = 0); qn does not.
  HybridController c(model_, paper_params());
  c.reset(at_rest(puma_pose("qz")));
  c.step(at_rest(puma_pose("qz")));
  EXPECT_TRUE(c.snapshot().dls);
  EXPECT_TRUE(c.step(at_rest(puma_pose("qz"))).allFinite());
  c.reset(at_rest(qn()));
  c.step(at_rest(qn()));
  EXPECT_FALSE(c.snapshot().dls);
}

TEST_F(ControllerTest, TorqueSaturatesAtTauMaxAndCountsJoints) {
  // Gravity at qn loads joints 2 and 3 by tens of N m; limits of 5 N m clip exactly those two,
  // to +-tau_max with the sign of the unclipped torque; the others are untouched.
  RobotDescription desc = puma560_description();
  const RobotModel free_model(desc);
  RobotData d(free_model);
  const VecN G = gravity(free_model, d, qn());
  ASSERT_GT(std::abs(G[1]), 5.0);
  ASSERT_GT(std::abs(G[2]), 5.0);
  desc.joints[1].tau_max_N_m = 5.0;
  desc.joints[2].tau_max_N_m = 5.0;
  desc.joints[0].tau_max_N_m = 1e3;  // finite but not reached
  const RobotModel limited(desc);
  ControllerParams p = paper_params();
  p.f_initial = Vec3::Zero();
  HybridController c(limited, p);
  c.reset(at_rest(qn()));
  const VecN tau = c.step(at_rest(qn()));
  EXPECT_EQ(c.snapshot().saturated_joints, 2);
  EXPECT_EQ(tau[1], std::copysign(5.0, G[1]));
  EXPECT_EQ(tau[2], std::copysign(5.0, G[2]));
  for (int i : {0, 3, 4, 5}) EXPECT_NEAR(tau[i], G[i], 1e-9 * std::max(1.0, G.norm())) << i;
}

TEST_F(ControllerTest, PositionTorqueReportsToCallerAndChangesNoState) {
  // Twin controllers: B calls position_torque between two steps with unrelated arguments; its
  // snapshot and all its later outputs must equal A's bit for bit.
  ControllerParams p = paper_params();
  p.law = ControllerParams::Law::kSuperTwisting;
  HybridController a(model_, p), b(model_, p);
  a.reset(at_rest(qn()));
  b.reset(at_rest(qn()));
  auto input = [](int k) {
    ControllerInput in = at_rest(qn(), Vec3(0.1 * k, -0.05 * k, 2.0 + 0.2 * k), k % 2 == 0);
    in.q[0] += 1e-4 * k;
    in.qd[1] = 1e-3 * k;
    return in;
  };
  for (int k = 0; k < 8; ++k) {
    a.step(input(k));
    b.step(input(k));
  }
  const ControllerSnapshot before = b.snapshot();
  PositionLoopSignals sig;
  VecN q = qn();
  q[1] += 0.05;
  const VecN qd = VecN::Constant(6, 0.1);
  const VecN tau_pt = b.position_torque(q, qd, Vec3(0.01, 0, 0), Vec3(0, 0.1, 0), Vec3(0, 0, 1),
                                        Vec3(0, 0, 7), sig);
  EXPECT_TRUE(tau_pt.allFinite());
  EXPECT_GT(sig.task_error.norm(), 0.0);  // it reported into the caller's struct
  const ControllerSnapshot& after = b.snapshot();
  EXPECT_EQ(after.task_error, before.task_error);
  EXPECT_EQ(after.saturated_joints, before.saturated_joints);
  EXPECT_EQ(after.X_f, before.X_f);
  EXPECT_EQ(after.tick, before.tick);
  for (int k = 8; k < 30; ++k) {
    const VecN ta = a.step(input(k)), tb = b.step(input(k));
    ASSERT_EQ(ta, tb) << "tick " << k;
    ASSERT_EQ(a.snapshot().task_error, b.snapshot().task_error) << k;
    ASSERT_EQ(a.snapshot().h, b.snapshot().h) << k;
  }
}

// --- Determinism, validation, allocation -----------------------------------------------------

TEST_F(ControllerTest, ResetMakesRunsRepeatBitForBit) {
  // A used controller (stepped, super-twisting integral advanced, unloading begun) after reset()
  // behaves exactly like a fresh one.
  ControllerParams p = paper_params();
  p.law = ControllerParams::Law::kSuperTwisting;
  p.segments[0] = {0.05, 0.02, Vec3(0.5, 0, 5)};
  p.num_segments = 1;
  auto input = [](int k) {
    ControllerInput in = at_rest(qn(), Vec3(0.3 * std::sin(k), 0.1, 3.0 + 0.01 * k), true);
    in.q[2] += 1e-4 * std::cos(k);
    in.qd[4] = 1e-3 * k;
    return in;
  };
  HybridController used(model_, p);
  used.reset(input(0));
  for (int k = 0; k < 50; ++k) used.step(input(k + 3));
  used.begin_unload(0.1);
  used.step(input(1));
  HybridController fresh(model_, p);
  fresh.reset(input(0));
  used.reset(input(0));
  EXPECT_FALSE(used.unloading());
  for (int k = 0; k < 60; ++k) {
    const VecN ta = fresh.step(input(k)), tb = used.step(input(k));
    ASSERT_EQ(ta, tb) << "tick " << k;
    ASSERT_EQ(fresh.snapshot().z, used.snapshot().z) << k;
    ASSERT_EQ(fresh.snapshot().X_f, used.snapshot().X_f) << k;
  }
}

TEST_F(ControllerTest, InvalidParametersAreNamedAndRefused) {
  EXPECT_EQ(paper_params().invalid(), "");
  struct Bad {
    void (*edit)(ControllerParams&);
    const char* names;
  };
  const std::vector<Bad> bad = {
      {[](ControllerParams& p) { p.divider = 0; }, "divider"},
      {[](ControllerParams& p) { p.T_F = 0; }, "T_F"},
      {[](ControllerParams& p) { p.T_F = NAN; }, "T_F"},
      {[](ControllerParams& p) { p.T_F = INFINITY; }, "T_F"},
      {[](ControllerParams& p) { p.T[1] = 0; }, "T[1]"},
      {[](ControllerParams& p) { p.sample_every = 0; }, "sample_every"},
      {[](ControllerParams& p) { p.num_segments = 17; }, "num_segments"},
      {[](ControllerParams& p) { p.T_f = 0; }, "T_f"},
  };
  for (const Bad& b : bad) {
    ControllerParams p = paper_params();
    b.edit(p);
    EXPECT_NE(p.invalid().find(b.names), std::string::npos) << p.invalid();
    try {
      HybridController c(model_, p);
      ADD_FAILURE() << "accepted: " << b.names;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(b.names), std::string::npos) << e.what();
    }
  }
  // What is not used is not checked: T of a position axis, T_f with the analog filter.
  ControllerParams p = paper_params();
  p.force_axis = {true, false, true};
  p.T[1] = 0;
  EXPECT_EQ(p.invalid(), "");
  p = paper_params();
  p.analog_filter = true;
  p.T_f = 0;
  EXPECT_EQ(p.invalid(), "");
}

TEST_F(ControllerTest, ZeroBoundaryLayerOrDeltaIsRefusedForTheLawThatDividesByIt) {
  // sat divides h by phi, cont by |h| + delta: zero would give 0/0 = NaN on the surface h = 0.
  // The case schema refuses them too; typed parameters built by hand must be refused as well.
  ControllerParams p = paper_params();
  p.law = ControllerParams::Law::kSat;
  p.phi = Vec3(0.2, 0.0, 0.2);
  EXPECT_NE(p.invalid().find("phi[1]"), std::string::npos) << p.invalid();
  EXPECT_THROW(HybridController(model_, p), InputError);
  p.law = ControllerParams::Law::kSign;  // phi is not used by the sign law
  EXPECT_EQ(p.invalid(), "");
  p.law = ControllerParams::Law::kCont;
  p.phi = Vec3::Constant(0.2);
  p.delta = Vec3(0.5, 0.5, 0.0);
  EXPECT_NE(p.invalid().find("delta[2]"), std::string::npos) << p.invalid();
  EXPECT_THROW(HybridController(model_, p), InputError);
  p.force_axis = {true, true, false};  // delta of a position-controlled axis is not used
  EXPECT_EQ(p.invalid(), "");
}

TEST_F(ControllerTest, RefusesArmWithFewerThanSixJointsNamingRobotAndWhy) {
  RobotDescription d = puma560_description();
  d.joints.pop_back();
  const RobotModel five(d);
  try {
    HybridController c(five, paper_params());
    FAIL() << "a 5-joint arm was accepted";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("'puma560' has 5 joints"), std::string::npos) << m;
    EXPECT_NE(m.find("at least 6 joints"), std::string::npos) << m;
  }
}

// --- Redundant arms (7 joints): the dynamically consistent inverse and the posture task ------

/// A 7-joint arm with the iiwa's standard DH layout (offsets 0.36, 0.42, 0.4, 0.126 m) and
/// made-up, distinct link masses: enough for the identities below, which hold for any arm.
/// With n > 7, joints 8..n follow as short links (0.05 m) twisted by -+90 deg in turn: the
/// run-time-size paths of the redundant controller (8 to 12 joints).
RobotDescription seven_joint_arm(int n = 7) {
  RobotDescription d;
  d.name = "dh" + std::to_string(n);
  const double h = 1.5707963267948966;
  const double dd[7] = {0.36, 0, 0.42, 0, 0.4, 0, 0.126};
  const double al[7] = {-h, h, h, -h, -h, h, 0};
  for (int i = 0; i < n; ++i) {
    JointSpec j;
    j.name = "j";
    j.name += std::to_string(i + 1);
    const DhRow row =
        i < 7 ? DhRow{dd[i], 0.0, al[i], 0.0} : DhRow{0.05, 0.0, i % 2 == 0 ? -h : h, 0.0};
    set_dh_kinematics(j, row, DhConvention::kStandard);
    j.link.mass_kg = i < 7 ? 4.0 - 0.4 * i : 0.5;
    j.link.com_m = Vec3(0.01 * i, -0.02, 0.03);
    j.link.inertia_kg_m2 = Eigen::Vector3d(0.02, 0.03, 0.015).asDiagonal();
    j.rotor_inertia_kg_m2 = 1e-4;
    j.gear_ratio = 100.0;
    d.joints.push_back(j);
  }
  return d;
}

VecN seven_pose(int n = 7) {
  VecN q(n);
  const double q7[7] = {0.1, 0.7, -0.2, -1.3, 0.3, 0.9, 0.4};
  for (int i = 0; i < n; ++i) q[i] = i < 7 ? q7[i] : 0.2 * (i % 3) - 0.25;
  return q;
}

/// q'' = D^-1 (tau - rnea(q, q', 0) - J^T w) of the nominal model (no friction).
VecN joint_acceleration(const RobotModel& m, RobotData& d, const VecN& q, const VecN& qd,
                        const VecN& tau, const Vec6& wrench = Vec6::Zero()) {
  DynamicsOptions nominal;
  nominal.friction = false;
  const VecN bias = rnea(m, d, q, qd, VecN::Zero(q.size()), nominal, wrench);
  const MatN D = crba(m, d, q, nominal);
  return VecN(D.ldlt().solve(tau - bias));
}

TEST_F(ControllerTest, SevenJointsTaskAccelerationIsThePdLawAndPostureDoesNotDisturbIt) {
  // The position loop of a 7-joint arm gives J q'' + J' q' = a* (the resolved acceleration), as
  // with 6 joints, whatever the posture target: the posture task lives in J's null space.
  // Tolerance 1e-9: two n x n / 6x6 solves on O(10) numbers. 8 and 12 joints take the run-time
  // sizes of the Cholesky loops and of J J^T, W W^T (7 has compile-time ones).
  for (const int n : {7, 8, 12}) {
    SCOPED_TRACE(std::to_string(n) + " joints");
    const RobotModel m(seven_joint_arm(n));
    RobotData d(m);
    ControllerParams p = position_only_params();
    p.Kp << 100, 400, 900, 300, 500, 700;
    p.Kv << 10, 20, 30, 40, 50, 60;
    const VecN q0 = seven_pose(n);
    VecN q = q0, qd(n);
    q[1] += 0.01, q[3] -= 0.02, q[6] += 0.03;
    const double qd7[7] = {0.05, -0.1, 0.02, 0.07, -0.03, 0.04, 0.2};
    for (int i = 0; i < n; ++i) qd[i] = i < 7 ? qd7[i] : 0.03 * (i - 8);
    ControllerInput in = at_rest(q);
    in.qd = qd;
    forward_kinematics(m, d, q0);
    const Vec3 p0 = d.T_tool.translation();
    const Eigen::Matrix3d R0 = d.T_tool.linear();
    // a* from the definition, independently of the controller's code.
    const Mat6N J = jacobian(m, d, q);
    const Vec6 v = J * qd;
    const Eigen::Matrix3d RKt = p.R_K.transpose();
    const Vec3 X = RKt * (d.T_tool.translation() - p0), Xd = RKt * v.head<3>();
    const Vec3 eR = RKt * rotation_vector(R0 * d.T_tool.linear().transpose());
    const Vec3 wK = RKt * v.tail<3>();
    Vec6 want;
    want.head<3>() = p.R_K * (-p.Kv.head<3>().cwiseProduct(Xd) - p.Kp.head<3>().cwiseProduct(X));
    want.tail<3>() = p.R_K * (-p.Kv.tail<3>().cwiseProduct(wK) + p.Kp.tail<3>().cwiseProduct(eR));
    const Vec6 jdqd = jdot_qdot(m, d, q, qd);
    std::vector<VecN> qdds;
    for (double shift : {0.0, 0.3, -0.5}) {
      ControllerParams pp = p;
      pp.posture = q0;
      pp.posture[2] += shift;  // a posture the task cannot reach: the elbow is pulled aside
      HybridController c(m, pp);
      c.reset(at_rest(q0));
      const VecN tau = c.step(in);
      const VecN qdd = joint_acceleration(m, d, q, qd, tau);
      const Vec6 got = jacobian(m, d, q) * qdd + jdqd;
      EXPECT_NEAR((got - want).norm(), 0.0, 1e-9 * want.norm()) << "shift " << shift;
      EXPECT_FALSE(c.snapshot().dls);
      EXPECT_NEAR(c.snapshot().posture_error, std::max(0.03, std::abs(shift)), 1e-15);
      qdds.push_back(qdd);
    }
    // ... while the joint accelerations differ: the posture task does act, in the null space.
    EXPECT_GT((qdds[1] - qdds[0]).norm(), 1e-2);
  }
}

TEST_F(ControllerTest, SevenJointsNullSpaceTorqueExertsNoTaskAccelerationDynamically) {
  // Dynamic consistency: the torque difference made by the posture task alone,
  // dtau = tau(posture A) - tau(posture B), gives no tool acceleration: J D^-1 dtau = 0. And at
  // rest on target, the acceleration is the D-weighted least-norm one, D^-1 J^T (J D^-1 J^T)^-1 a.
  const RobotModel m(seven_joint_arm());
  RobotData d(m);
  ControllerParams p = paper_params();
  p.force_axis = {false, false, false};
  const VecN q0 = seven_pose();
  VecN q = q0;
  q[0] += 0.02;
  ControllerParams pa = p, pb = p;
  pa.posture = q0;
  pb.posture = q0 + VecN::Constant(7, 0.2);
  HybridController ca(m, pa), cb(m, pb);
  ca.reset(at_rest(q0));
  cb.reset(at_rest(q0));
  const VecN dtau = VecN(ca.step(at_rest(q))) - VecN(cb.step(at_rest(q)));
  DynamicsOptions nominal;
  nominal.friction = false;
  const MatN D = crba(m, d, q, nominal);
  const Mat6N J = jacobian(m, d, q);
  EXPECT_GT(dtau.norm(), 1.0);  // the posture task does produce torque
  const VecN ddq = D.ldlt().solve(dtau);
  EXPECT_GT(ddq.norm(), 1e-2);
  EXPECT_LT((J * ddq).norm(), 1e-9 * J.norm() * ddq.norm());
  // Least D-norm: with the posture error and rates zero, q'' = D^-1 J^T (J D^-1 J^T)^-1 (a - J'q').
  ControllerParams pc = p;
  pc.posture = q;  // on target at q
  HybridController cc(m, pc);
  cc.reset(at_rest(q0));
  const VecN qdd = joint_acceleration(m, d, q, VecN::Zero(7), cc.step(at_rest(q)));
  const Eigen::MatrixXd Y = D.ldlt().solve(Eigen::MatrixXd(J.transpose()));
  const Vec6 a = J * qdd;  // what the task asked for (checked in the test above)
  const VecN want = Y * (Eigen::Matrix<double, 6, 6>(J * Y)).ldlt().solve(a);
  EXPECT_NEAR((qdd - want).norm(), 0.0, 1e-9 * want.norm());
}

TEST_F(ControllerTest, SevenJointsPostureOfWrongLengthOrNegativeGainIsRefused) {
  const RobotModel m(seven_joint_arm());
  ControllerParams p = paper_params();
  p.posture = VecN::Zero(6);
  EXPECT_THROW(HybridController(m, p), InputError);
  p.posture = VecN();
  p.posture_Kp = -1;
  EXPECT_THROW(HybridController(m, p), InputError);
  p.posture_Kp = 25;
  p.posture_Kv = std::nan("");
  EXPECT_THROW(HybridController(m, p), InputError);
}

TEST_F(ControllerTest, SevenJointsStepDoesNotAllocate) {
  const RobotModel m(seven_joint_arm());
  for (bool singular : {false, true}) {
    ControllerParams p = paper_params();
    if (singular) p.dls_manipulability = 1e9;  // forces the damped branch
    HybridController c(m, p);
    ControllerInput in = at_rest(seven_pose(), Vec3(0.1, 0.2, 1.0));
    in.qd = VecN::Constant(7, 0.05);
    c.reset(in);
    c.step(in);
    long n;
    {
      test::AllocationGuard guard;
      for (int k = 0; k < 13; ++k) c.step(in);
      n = test::allocations_counted();
    }
    EXPECT_EQ(n, 0) << "singular " << singular;
    EXPECT_EQ(c.snapshot().dls, singular);
  }
}

TEST_F(ControllerTest, StepDoesNotAllocate) {
  // Every law, the regular and the damped (singular qz) solve, the approach phase.
  for (auto law : {ControllerParams::Law::kSign, ControllerParams::Law::kCont,
                   ControllerParams::Law::kSat, ControllerParams::Law::kSuperTwisting}) {
    for (const char* pose : {"qn", "qz"}) {
      for (bool approach : {false, true}) {
        ControllerParams p = paper_params();
        p.law = law;
        p.approach = approach;
        HybridController c(model_, p);
        const ControllerInput in = at_rest(puma_pose(pose), Vec3(0.1, 0.2, 1.0));
        c.reset(in);
        c.step(in);  // warm-up
        long n;
        {
          test::AllocationGuard guard;
          for (int k = 0; k < 13; ++k) c.step(in);
          n = test::allocations_counted();
        }
        EXPECT_EQ(n, 0) << static_cast<int>(law) << " " << pose << " approach " << approach;
      }
    }
  }
}

// --- Joint-position interface ------------------------------------------------------------------

/// The v* = [X_r' + K (X_r - X); K_R e_R] (W) that the controller's IK must realise, from the
/// definition, for a controller reset at q0 with no force loop (X_r = 0, X_r' = 0).
Vec6 ik_target(const RobotModel& m, const ControllerParams& p, const VecN& q0, const VecN& q) {
  RobotData d(m);
  forward_kinematics(m, d, q0);
  const Vec3 p0 = d.T_tool.translation();
  const Eigen::Matrix3d R0 = d.T_tool.linear();
  forward_kinematics(m, d, q);
  const Eigen::Matrix3d RKt = p.R_K.transpose();
  const Vec3 X = RKt * (d.T_tool.translation() - p0);
  const Vec3 eR = RKt * rotation_vector(R0 * d.T_tool.linear().transpose());
  Vec6 v;
  v.head<3>() = p.R_K * (-p.K_ik.head<3>().cwiseProduct(X));
  v.tail<3>() = p.R_K * p.K_ik.tail<3>().cwiseProduct(eR);
  return v;
}

ControllerParams joint_position_params() {
  ControllerParams p = paper_params();
  p.interface = ControllerParams::Interface::kJointPosition;
  p.force_axis = {false, false, false};
  p.K_ik << 5, 10, 15, 20, 25, 30;  // distinct: an axis mix-up shows
  p.R_K = task_frame_from_normal(Vec3(0.2, 0.3, 1.0));
  return p;
}

TEST_F(ControllerTest, JointPositionRateRealisesTheIkTargetAndCommandsNoTorque) {
  // J q'_d = v*: the set-point rate is the exact inverse (6 joints, away from singularities) of
  // the task-frame law. Tolerance 1e-9 relative: one 6x6 solve on O(1) numbers.
  const ControllerParams p = joint_position_params();
  HybridController c(model_, p);
  const VecN q0 = qn();
  c.reset(at_rest(q0));
  VecN q = q0;
  q[0] += 0.01, q[2] -= 0.02, q[4] += 0.015;
  const VecN& tau = c.step(at_rest(q));
  EXPECT_EQ(tau, VecN::Zero(6));
  EXPECT_EQ(c.snapshot().saturated_joints, 0);
  EXPECT_FALSE(c.snapshot().dls);
  RobotData d(model_);
  const Vec6 want = ik_target(model_, p, q0, q);
  const Vec6 got = jacobian(model_, d, q) * c.qd_setpoint();
  EXPECT_GT(want.norm(), 1e-3);
  EXPECT_NEAR((got - want).norm(), 0.0, 1e-9 * want.norm());
  // The first set-point is the pose at reset: the integral starts at the measured q.
  EXPECT_EQ(c.q_setpoint(), q0);
}

TEST_F(ControllerTest, JointPositionSetpointIntegratesTheRate) {
  // q_d,k+1 = q_d,k + T_P q'_d,k, exactly as the one addition the code does.
  ControllerParams p = joint_position_params();
  p.force_axis = {false, false, true};  // the force loop moves X_r along z
  HybridController c(model_, p);
  const VecN q0 = qn();
  c.reset(at_rest(q0, Vec3(0, 0, 2.0)));
  VecN q = q0;
  VecN prev_q, prev_qd;
  for (int k = 0; k < 40; ++k) {
    q[1] += 1e-4;  // the arm moves: the rate changes every tick
    c.step(at_rest(q, Vec3(0, 0, 2.0)));
    if (k > 0) {
      EXPECT_EQ(c.q_setpoint(), VecN(prev_q + p.T_P() * prev_qd)) << k;
    }
    prev_q = c.q_setpoint();
    prev_qd = c.qd_setpoint();
  }
  EXPECT_GT(prev_qd.norm(), 1e-4);
}

TEST_F(ControllerTest, SevenJointsPositionRateRealisesTheIkTargetAndPostureStaysInNullSpace) {
  // n > 6: J q'_d = v* whatever the posture target (the posture rate is projected through J^+),
  // and the posture does change q'_d. Tolerance 1e-9: a 6x6 solve.
  const RobotModel m(seven_joint_arm());
  RobotData d(m);
  const VecN q0 = seven_pose();
  VecN q = q0;
  q[1] += 0.01, q[3] -= 0.02, q[6] += 0.03;
  std::vector<VecN> rates;
  for (double shift : {0.0, 0.4}) {
    ControllerParams p = joint_position_params();
    p.posture = q0;
    p.posture[2] += shift;
    HybridController c(m, p);
    c.reset(at_rest(q0));
    c.step(at_rest(q));
    const Vec6 want = ik_target(m, p, q0, q);
    const Vec6 got = jacobian(m, d, q) * c.qd_setpoint();
    EXPECT_NEAR((got - want).norm(), 0.0, 1e-9 * want.norm()) << shift;
    rates.push_back(c.qd_setpoint());
  }
  EXPECT_GT((rates[1] - rates[0]).norm(), 1e-2);
}

TEST_F(ControllerTest, JointPositionIkGainAboveOneOverTpIsRefused) {
  ControllerParams p = joint_position_params();
  p.K_ik[4] = 1.01 / p.T_P();
  try {
    HybridController c(model_, p);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("K_ik[4]"), std::string::npos) << e.what();
  }
}

TEST_F(ControllerTest, JointPositionStepDoesNotAllocate) {
  // 6 and 7 joints, the regular and the damped solve, the approach phase.
  const RobotModel seven(seven_joint_arm());
  for (const RobotModel* m : {static_cast<const RobotModel*>(&model_), &seven}) {
    for (bool singular : {false, true}) {
      for (bool approach : {false, true}) {
        ControllerParams p = joint_position_params();
        p.force_axis = {true, true, true};
        p.approach = approach;
        if (singular) p.dls_manipulability = 1e9;
        HybridController c(*m, p);
        ControllerInput in = at_rest(m->dof() == 6 ? qn() : seven_pose(), Vec3(0.1, 0.2, 1.0));
        in.qd = VecN::Constant(m->dof(), 0.05);
        c.reset(in);
        c.step(in);
        long n;
        {
          test::AllocationGuard guard;
          for (int k = 0; k < 13; ++k) c.step(in);
          n = test::allocations_counted();
        }
        EXPECT_EQ(n, 0) << m->dof() << " joints, singular " << singular << " approach " << approach;
        EXPECT_EQ(c.snapshot().dls, singular);
      }
    }
  }
}

}  // namespace
}  // namespace vsfc
