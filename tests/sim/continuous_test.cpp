// The continuous-time analysis model against the paper's section 3, derived in docs/theory.md:
// computed torque with an exact model makes the task error obey e'' + K_v e' + K_p e = 0; with the
// rigid sensor h' = -b z + (b - K_i K_e) w + D_e e'' + K_e e'; under the matching condition (18)
// V' = -u0 b |h| + (D_e e'' + K_e e') h (eq. 23). The sign law takes O(1) events per sliding
// episode, and the sampled loop converges to this model as its periods shrink.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>

#include "vsfc/io/case.hpp"
#include "vsfc/sim/simulator.hpp"

namespace vsfc {
namespace {

const std::string kFig4 = std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig4-sign.toml";
const std::string kFig5 = std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig5-cont.toml";

// Rigid sensor, massless tool, exact model, no friction, no noise: the analysis setting.
std::vector<std::string> analysis(std::vector<std::string> more = {}) {
  std::vector<std::string> s = {"simulate.mode=continuous", "tool.sensor=rigid", "tool.mass_kg=0",
                                "plant.friction=false", "simulate.duration_s=2.0"};
  s.insert(s.end(), more.begin(), more.end());
  return s;
}

TEST(Continuous, ComputedTorqueKeepsTheTaskErrorAtZero) {
  // e(0) = e'(0) = 0, so the solution of e'' + K_v e' + K_p e = 0 is e = 0 while X_r moves by
  // 75 um; any model or sign error in the position loop would show up at once.
  const Case c = load_case(kFig4, analysis());
  const SimulationResult r = simulate(c);
  const Vec3 p0 = r.rows.front().p_tool;
  double worst = 0, travel = 0;
  for (const auto& row : r.rows) {
    const double X = -(row.p_tool - p0).z();  // task z points down, into the surface
    worst = std::max(worst, std::abs(row.X_f.z() - X));
    travel = std::max(travel, std::abs(row.X_f.z()));
  }
  EXPECT_GT(travel, 2e-5);
  EXPECT_LT(worst, 1e-8 + 1e-4 * travel) << "task error " << worst << " m";
}

TEST(Continuous, SwitchingFunctionDerivativeMatchesTheClosedForm) {
  const Case c = load_case(kFig4, analysis());
  const SimulationResult r = simulate(c);
  const auto& k = c.controller;
  const double Ki = k.integrator_gain_m_per_N_s[2], Ks = k.surface_gain[2],
               T = k.filter2_time_constant_s[2];
  const double De = c.environment.damping_N_s_per_m, Ke = c.environment.stiffness_N_per_m;
  const double b = (Ki * De + Ks) / T;
  int checked = 0;
  for (const auto& row : r.rows) {
    if (row.t < 1.01 || row.t > 1.9) continue;  // reaching: z = u0, e = 0 (previous test)
    // h = V'/h on the one active axis (x and y hold h = 0).
    const double hdot = row.V_dot / row.h.z();
    const double want = -b * row.z.z() + (b - Ki * Ke) * row.w.z();
    EXPECT_NEAR(hdot, want, 1e-4 * std::abs(b)) << "t = " << row.t;
    ++checked;
  }
  EXPECT_GT(checked, 100);
}

TEST(Continuous, LyapunovDerivativeIsEquation23UnderTheMatchingCondition) {
  // Choose K_s from (18): K_e = (D_e + K_s / K_i) / T, so K_s = K_i (K_e T - D_e).
  const Case base = load_case(kFig4);
  const double Ki = base.controller.integrator_gain_m_per_N_s[2],
               T = base.controller.filter2_time_constant_s[2];
  const double De = base.environment.damping_N_s_per_m, Ke = base.environment.stiffness_N_per_m;
  const double Ks = Ki * (Ke * T - De);
  const Case c =
      load_case(kFig4, analysis({fmt::format("controller.surface_gain=[{0},{0},{0}]", Ks)}));
  const SimulationResult r = simulate(c);
  const double u0 = c.controller.switching_gain_N[2], b = (Ki * De + Ks) / T;
  int checked = 0;
  for (const auto& row : r.rows) {
    if (row.t < 1.01 || std::abs(row.h.z()) < 0.05) continue;  // off the surface only
    // The tracking term (D_e e'' + K_e e') h is left out: e' is integration error only
    // (nm/s at rtol 1e-6), i.e. K_e e' ~ 1e-4 of u0 b here; 1e-3 bounds it with margin.
    EXPECT_NEAR(row.V_dot, -u0 * b * std::abs(row.h.z()), 1e-3 * u0 * b * std::abs(row.h.z()))
        << "t = " << row.t << " h " << row.h.z() << " z " << row.z.z() << " w " << row.w.z();
    EXPECT_LE(row.V_dot, 0.0);
    ++checked;
  }
  EXPECT_GT(checked, 10);
}

TEST(Continuous, SignLawNeedsOneEventPerSlidingEpisode) {
  // Reaching after the step, then sliding on h = 0 with the equivalent control until the end:
  // one event, where a time-stepping simulation of sign(h) would switch thousands of times.
  // The rigid-sensor case needs a tight velocity tolerance (docs/theory.md, tolerances).
  const SimulationResult r =
      simulate(load_case(kFig4, {"simulate.mode=continuous", "simulate.atol_qd_rad_s=1e-9"}));
  EXPECT_GE(r.summary.switching_events, 1);
  EXPECT_LE(r.summary.switching_events, 3);
  ASSERT_TRUE(r.summary.settling_time_s.has_value());
  EXPECT_NEAR(r.summary.final_force_N, 6.0, 0.01);
  // In sliding h stays on the surface (to integration accuracy).
  double worst = 0;
  for (const auto& row : r.rows)
    if (row.t > 3.2) worst = std::max(worst, std::abs(row.h.z()));
  EXPECT_LT(worst, 1e-3);
}

TEST(Continuous, SignLawOnThreeAxesAtRtol1e10StaysWithinAStepBudget) {
  // Issue 14's rigid-sensor configuration with x, y and z under the sign law, every tolerance
  // 1e-4 of its default. The finite-difference f_m' and CVODE's own Jacobian made this cost
  // 18092 steps and 59643 right-hand sides for 1.5 s (the steps grew sevenfold per decade of
  // tolerance); the exact model takes 473 and 765.
  const SimulationResult r = simulate(
      load_case(std::string(VSFC_SOURCE_DIR) + "/tests/bench/cases/rigid-paper.toml",
                {"controller.law=\"sign\"", "simulate.mode=continuous", "simulate.duration_s=1.5",
                 "simulate.rtol=1e-10", "simulate.atol_q_rad=1e-12", "simulate.atol_qd_rad_s=1e-10",
                 "simulate.atol_deflection_m=1e-13", "simulate.atol_force_N=1e-10"}));
  EXPECT_LE(r.summary.cvode.steps, 2000);
  EXPECT_LE(r.summary.cvode.rhs_evals, 4000);
  EXPECT_EQ(r.summary.switching_events, 1);  // the arrival on h_z = 0, then sliding
  double worst = 0;
  for (const auto& row : r.rows)
    if (row.t > 1.4) worst = std::max(worst, row.h.cwiseAbs().maxCoeff());
  EXPECT_LT(worst, 1e-8) << "sliding: h stays on the surface to integration accuracy";
}

TEST(Continuous, AnArrivalOnOneAxisLeavesTheOtherAxesModes) {
  // Steps on x and z at once, with tangential stiffness so that x has a force to control: x
  // reaches its surface first, while z is still switched with h_z = 2 N. The existence test at
  // that arrival used to run on every axis and put z into sliding off its surface (z held 4 N).
  const SimulationResult r = simulate(
      load_case(kFig4, {"simulate.mode=continuous", "environment.tangential=\"spring_damper\"",
                        "reference.segment=[{start_s = 1.0, force_N = [1.0, 0.0, 6.0]}]"}));
  EXPECT_EQ(r.summary.switching_events, 2);
  const auto& last = r.rows.back();
  EXPECT_NEAR(last.f_filt.x(), 1.0, 1e-6);
  EXPECT_NEAR(last.f_filt.z(), 6.0, 1e-6);
}

TEST(Continuous, SampledLoopConvergesToIt) {
  // Sampled runs with shrinking periods (divider 6, digital W_f, sensor read every position tick)
  // approach the continuous model; the step sits on every tick grid.
  const std::vector<std::string> common = {"simulate.duration_s=2.5",
                                           "reference.segment[1].start_s=1.0176",
                                           "measurement.rate=\"position\""};
  auto sets = common;
  sets.push_back("simulate.mode=continuous");
  sets.push_back("simulate.output_period_s=0.0106");
  const SimulationResult cont = simulate(load_case(kFig5, sets));
  std::vector<double> d;
  for (double TF : {0.0106, 0.0053, 0.00265, 0.001325}) {
    auto s = common;
    s.push_back(fmt::format("controller.force_period_s={}", TF));
    s.push_back(fmt::format("controller.position_period_s={}", TF / 6));
    const SimulationResult r = simulate(load_case(kFig5, s));
    const size_t stride = static_cast<size_t>(std::lround(0.0106 / (TF / 6)));
    double m = 0;
    for (size_t i = 0, k = 0; i < r.rows.size() && k < cont.rows.size(); i += stride, ++k)
      m = std::max(m, std::abs(r.rows[i].f_true.z() - cont.rows[k].f_true.z()));
    d.push_back(m);
  }
  for (size_t k = 0; k + 1 < d.size(); ++k)
    EXPECT_LT(d[k + 1], 0.75 * d[k]) << d[0] << ", " << d[1] << ", " << d[2] << ", " << d[3];
  EXPECT_LT(d.back(), 0.01);
}

TEST(Continuous, SuperTwistingIsRefused) {
  try {
    simulate(load_case(kFig4, {"simulate.mode=continuous", "controller.law=super_twisting"}));
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("super_twisting"), std::string::npos);
  }
}

}  // namespace
}  // namespace vsfc
