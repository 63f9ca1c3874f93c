// Plant::contact_force_rate against difference quotients of contact_force along the same
// direction, for every normal law, tangential law and sensor, on the trajectory (ydot = rhs(y))
// and off it (a q part other than y's q'). The reference is Richardson's extrapolation of central
// differences, g'(0) = (4 D(h/2) - D(h)) / 3 + O(h^4), with D(h) = (g(h) - g(-h)) / (2h) and
// g(s) = contact_force(y + s ydot). Its error is bounded from the data: the truncation error of the
// estimate at h/2 is |R(h) - R(h/2)| / 15 for a smooth g, and round-off adds 6 sigma / h with sigma
// the round-off of g itself (measured); the test allows ten times their sum, and checks that this
// bound is small (1e-6 of the rate), so that it sees a missing term (leaving out any one of the
// Hessian, tanh, Hunt-Crossley exponent or deflection-rate terms fails it).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "common/plant_fixture.hpp"
#include "vsfc/plant/plant.hpp"

namespace vsfc {
namespace {

using Eigen::Vector3d;
using Eigen::VectorXd;
using Normal = ContactParams::Normal;
using Sensor = ToolSensorParams::Sensor;
using Tangential = ContactParams::Tangential;

constexpr int kN = 6;

PlantParams params(Sensor sensor, Normal normal, Tangential tangential) {
  PlantParams p = test::fig4_plant_params(sensor, normal);
  p.contact.surface_normal_W = Vector3d(0.1, -0.15, 1).normalized();  // every component in play
  p.contact.tangential = tangential;
  p.contact.tangential_stiffness_N_per_m = {4e4, 6e4};
  p.contact.tangential_damping_N_s_per_m = {30.0, 70.0};
  p.contact.friction_coefficient = 0.3;
  p.contact.friction_smoothing_m_s = 1e-3;
  return p;
}
const auto arm = test::plant_arm;

struct Reference {
  Vector3d rate, bound;
};

/// g'(0) by Richardson-extrapolated central differences with its error bound (see the top).
Reference richardson(Plant& plant, const VectorXd& y, const VectorXd& ydot, double h) {
  VectorXd ys(y.size());
  auto g = [&](double s) {
    ys = y + s * ydot;
    return Vector3d(plant.contact_force(ys.data()));
  };
  // Round-off of g: its spread when every state component moves by a few ulp (the rounding of
  // y + s ydot and of the arithmetic inside g are of that size).
  const Vector3d g0 = g(0);
  Vector3d noise = Vector3d::Zero();
  for (int k = 1; k <= 8; ++k) {
    for (int i = 0; i < y.size(); ++i)
      ys[i] = y[i] * (1 + ((i * 7 + k * 3) % 9 - 4) * std::numeric_limits<double>::epsilon());
    noise = noise.cwiseMax((plant.contact_force(ys.data()) - g0).cwiseAbs());
  }
  auto D = [&](double k) { return Vector3d((g(k) - g(-k)) / (2 * k)); };
  const Vector3d D1 = D(h), D2 = D(h / 2), D4 = D(h / 4);
  const Vector3d R1 = (4 * D2 - D1) / 3, R2 = (4 * D4 - D2) / 3;
  Reference r;
  r.rate = R2;
  // Round-off in R2: 4/3 of D(h/4)'s noise / (h/4) plus 1/3 of D(h/2)'s / (h/2), i.e. 6 noise / h.
  r.bound = 10 * ((R1 - R2).cwiseAbs() / 15 + 6 * noise / h);
  return r;
}

std::string label(Sensor s, Normal n, Tangential t) {
  const char* tn[] = {"frictionless", "spring_damper", "coulomb"};
  return std::string(s == Sensor::kRigid ? "rigid" : "compliant") + "/" +
         (n == Normal::kLinear ? "linear" : "hunt_crossley") + "/" + tn[static_cast<int>(t)];
}

TEST(ContactForceRate, MatchesRichardsonDifferencesForEveryLawAndSensor) {
  int checked = 0;
  for (Sensor s : {Sensor::kRigid, Sensor::kCompliant}) {
    for (Normal n : {Normal::kLinear, Normal::kHuntCrossley}) {
      for (Tangential t :
           {Tangential::kFrictionless, Tangential::kSpringDamper, Tangential::kCoulomb}) {
        const PlantParams p = params(s, n, t);
        Plant plant(arm(p), p);
        VectorXd y0 = plant.equilibrium_state(20.0, puma_pose("qn"));  // anchor at y0
        const std::string what = label(s, n, t);
        // Two motions: a slow one (tangential speed inside Coulomb's tanh band, ~1e-4 m/s) and
        // a fast one (outside it, ~1e-2 m/s); the arm moved off the anchor and the pose.
        for (double speed : {3e-3, 0.3}) {
          VectorXd y = y0;
          const double dq[kN] = {2e-4, -1e-4, 1.5e-4, 3e-3, -2e-3, 1e-3};
          const double qd[kN] = {0.02, -0.03, 0.025, 0.1, -0.07, 0.05};
          for (int i = 0; i < kN; ++i) {
            y[i] += dq[i] * 0.1;
            y[kN + i] = qd[i] * speed;
          }
          if (plant.compliant()) {
            y.segment<3>(2 * kN) += Vector3d(2e-6, -1e-6, 1e-6);
            y.segment<3>(2 * kN + 3) = speed * Vector3d(1e-3, -2e-3, 5e-4);
          }
          ASSERT_GT(plant.task_frame().col(2).dot(plant.contact_force(y.data())), 5.0) << what;
          // On the trajectory: ydot from the right-hand side with a torque that moves the arm.
          VectorXd ydot(y.size());
          VecN tau(kN);
          tau << 0.0, 30.0, 5.0, 0.1, 0.05, 0.02;
          plant.set_torque(tau);
          ASSERT_EQ(plant.rhs(y.data(), ydot.data()), 0);
          // Off it: a q part that is not y's q' (the Hessian term is bilinear then).
          VectorXd ydot_off = ydot;
          for (int i = 0; i < kN; ++i) ydot_off[i] = speed * (0.05 - 0.02 * i);
          for (const VectorXd* d : {&ydot, &ydot_off}) {
            const Vector3d rate = plant.contact_force_rate(y.data(), d->data());
            // h from 1e-1 down to 1e-6 of the direction's unit: the one with the smallest bound
            // (large h: the O(h^4) term of a fast tanh; small h: round-off).
            Reference ref = richardson(plant, y, *d, 1e-1);
            for (double h = 1e-2; h > 1e-7; h /= 10) {
              const Reference r = richardson(plant, y, *d, h);
              if (r.bound.maxCoeff() < ref.bound.maxCoeff()) ref = r;
            }
            const std::string where = what + (d == &ydot ? " on" : " off") +
                                      " the trajectory, speed " + std::to_string(speed);
            for (int k = 0; k < 3; ++k)
              EXPECT_NEAR(rate[k], ref.rate[k], ref.bound[k])
                  << where << ", component " << k << ", rate " << rate.transpose();
            EXPECT_LT(ref.bound.maxCoeff(), 1e-6 * rate.norm() + 1e-9) << where;
            ++checked;
          }
        }
      }
    }
  }
  EXPECT_EQ(checked, 2 * 2 * 3 * 2 * 2);
}

TEST(ContactForceRate, IsZeroOutOfContact) {
  const PlantParams p = params(Sensor::kRigid, Normal::kLinear, Tangential::kSpringDamper);
  Plant plant(arm(p), p);
  VectorXd y = plant.approach_state(2e-3, puma_pose("qn"));
  VectorXd ydot = VectorXd::Ones(y.size());
  EXPECT_EQ(plant.contact_force_rate(y.data(), ydot.data()).norm(), 0.0);
}

}  // namespace
}  // namespace vsfc
