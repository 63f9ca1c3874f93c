// The closed loop against what the theory predicts, and its contracts (events, determinism,
// metrics, bad input). Cases are the paper's, changed with --set-style overrides.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "common/files.hpp"
#include "vsfc/control/controller.hpp"
#include "vsfc/io/case.hpp"
#include "vsfc/plant/plant.hpp"
#include "vsfc/sim/simulator.hpp"

namespace vsfc {
namespace {

const std::string kFig4 = std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig4-sign.toml";
const std::string kFig5 = std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig5-cont.toml";
const std::string kFig4c = std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig4-compliant.toml";

/// The Fig. 4 case text without its reference segments (so a test can add its own).
std::string fig4_without_segments() {
  std::string s = test::read_file(kFig4);
  return s.substr(0, s.find("[[reference.segment]]"));
}

std::string input_error(const std::string& text, const std::vector<std::string>& sets) {
  try {
    simulate(load_case_text(text, "test.toml", sets));
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

// The force-tick analysis (V', e', e'') takes f(y) under the torque just applied from the
// integrator's first stage: it must be the plant's right-hand side under that torque, not under
// the torque of the tick before, and nullptr where the shortcut does not apply.
TEST(Simulate, TheDerivativeUnderTheNewTorqueIsTheRightHandSide) {
  for (const char* file : {"paper-fig4-sign.toml", "paper-fig4-compliant.toml"}) {
    const Case c = load_case(std::string(VSFC_SOURCE_DIR) + "/cases/" + file);
    SampledPlant sp(c);
    const RobotModel nominal(nominal_description(c));
    HybridController ctl(nominal, sp.params());
    Plant& plant = sp.plant();
    Eigen::VectorXd f(plant.state_size()), f_old(plant.state_size());
    bool sat = false;
    long given = 0;
    for (long k = 0; k < 200; ++k) {
      const ControllerInput& in = sp.measure(k, sat);
      if (k == 0) ctl.reset(in);
      const VecN tau_old = plant.held_torque();
      ctl.step(in);
      sp.apply(ctl);
      const double* d = sp.derivative_under_new_torque();
      if (d) {
        ++given;
        const Eigen::Map<const Eigen::VectorXd> dv(d, plant.state_size());
        ASSERT_EQ(plant.rhs(sp.y(), f.data()), 0);
        EXPECT_LE((dv - f).norm(), 1e-9 * (1 + f.norm())) << file << " tick " << k;
        const VecN tau_new = plant.held_torque();
        plant.set_torque(tau_old);
        ASSERT_EQ(plant.rhs(sp.y(), f_old.data()), 0);
        plant.set_torque(tau_new);
        if ((tau_new - tau_old).norm() > 1e-3) {  // the old torque's derivative is another one
          EXPECT_GT((dv - f_old).norm(), 1e3 * (dv - f).norm() + 1e-12) << file << " tick " << k;
        }
      }
      sp.advance(k);
    }
    // The rigid sensor with its digital filter takes the shortcut after the first tick; the
    // compliant sensor's state depends on the torque through the arm, so it never does.
    EXPECT_EQ(given, std::string(file) == "paper-fig4-sign.toml" ? 199 : 0) << file;
  }
}

// Moving the surface (the runner's "contact lost" fault) changes f(y) at the same state: the
// derivative the explicit method kept from the end of its last step no longer holds, and what the
// force-tick analysis takes must be the right-hand side with the surface where it is now. The
// small move keeps contact and is the one that needs the explicit renewal (touch()); the large
// one also changes the contact mode, which renews it by itself, and is checked to stay right.
TEST(Simulate, AMovedSurfaceRenewsTheDerivativeAtTheStepStart) {
  const Case c = load_case(std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig4-sign.toml");
  // 2e-5 m at K_e 5e4 N/m: 1 N less, still in contact; 0.02 m: contact lost.
  for (const double d_m : {2e-5, 0.02}) {
    SampledPlant sp(c);
    const RobotModel nominal(nominal_description(c));
    HybridController ctl(nominal, sp.params());
    Plant& plant = sp.plant();
    Eigen::VectorXd f(plant.state_size());
    bool sat = false;
    long checked_after_move = 0;
    for (long k = 0; k < 400; ++k) {
      const ControllerInput& in = sp.measure(k, sat);
      if (k == 0) ctl.reset(in);
      if (k == 300) {
        ASSERT_TRUE(plant.in_contact());
        sp.move_surface(d_m);
        EXPECT_EQ(plant.in_contact(), d_m < 1e-3) << d_m;
      }
      ctl.step(in);
      sp.apply(ctl);
      if (const double* d = sp.derivative_under_new_torque()) {
        const Eigen::Map<const Eigen::VectorXd> dv(d, plant.state_size());
        ASSERT_EQ(plant.rhs(sp.y(), f.data()), 0);
        ASSERT_LE((dv - f).norm(), 1e-9 * (1 + f.norm())) << "d = " << d_m << " m, tick " << k;
        if (k >= 300) ++checked_after_move;
      }
      sp.advance(k);
    }
    // The rigid sensor takes the shortcut at every tick: the move's own and the 99 after it.
    EXPECT_GE(checked_after_move, 99) << "d = " << d_m << " m";
  }
}

TEST(Simulate, EquilibriumStartIsAnEquilibrium) {
  // No step, exact model, no friction: the loop must not move. The cont law is used because the
  // sign law never rests (it switches at every force tick by design).
  for (const char* sensor : {"rigid", "compliant"}) {
    const Case c = load_case_text(fig4_without_segments() + "segment = []\n", "eq.toml",
                                  {"controller.law=cont", std::string("tool.sensor=") + sensor,
                                   "plant.friction=false", "simulate.duration_s=1.0"});
    const SimulationResult r = simulate(c);
    double worst = 0;
    for (const auto& row : r.rows) worst = std::max(worst, (row.f_true - Vec3(0, 0, 3)).norm());
    EXPECT_LT(worst, 1e-4) << sensor << ": contact force drifted by " << worst << " N";
    EXPECT_EQ(r.summary.cvode.events, 0) << sensor;
  }
}

TEST(Simulate, SignLawReachingRampsAtTheTheoreticalRate) {
  // While |h| > 0 the sign law holds z = u0, w -> u0 and X_f' = K_i u0, so the contact force
  // grows at K_eff K_i u0 with K_eff the series stiffness of sensor and environment.
  const Case c = load_case(kFig4);
  const SimulationResult r = simulate(c);
  const double K_eff =
      c.tool.sensor == "rigid"
          ? c.environment.stiffness_N_per_m
          : 1.0 / (1.0 / c.tool.sensor_stiffness_N_per_m + 1.0 / c.environment.stiffness_N_per_m);
  const double want =
      K_eff * c.controller.integrator_gain_m_per_N_s[2] * c.controller.switching_gain_N[2];
  double t4 = 0, t5 = 0;
  for (size_t i = 1; i < r.rows.size(); ++i) {
    if (!t4 && r.rows[i].f_true.z() >= 4.0) t4 = r.rows[i].t;
    if (!t5 && r.rows[i].f_true.z() >= 5.0) t5 = r.rows[i].t;
  }
  ASSERT_GT(t5, t4);
  const double got = 1.0 / (t5 - t4);
  // The damping term D_e X'' and the position loop's lag change the rate by well under 2%.
  EXPECT_NEAR(got, want, 0.02 * want) << "ramp " << got << " N/s, theory " << want << " N/s";
}

TEST(Simulate, SampledLoopConvergesAsPeriodsShrink) {
  // Halving both periods (divider fixed at 6) should shrink the difference between successive
  // trajectories roughly by half: first-order convergence to the continuous-time limit. The step
  // sits on the tick grid of every period (96 x 10.6 ms); otherwise each period sees it after a
  // different delay, which shifts the responses by up to a force period.
  std::vector<std::vector<double>> f;
  for (double TF : {0.0106, 0.0053, 0.00265, 0.001325}) {
    const Case c =
        load_case(kFig5, {fmt::format("controller.force_period_s={}", TF),
                          fmt::format("controller.position_period_s={}", TF / 6),
                          "simulate.duration_s=2.5", "reference.segment[1].start_s=1.0176"});
    const SimulationResult r = simulate(c);
    // Sample on a common 10.6 ms grid.
    std::vector<double> g;
    const size_t stride = static_cast<size_t>(std::lround(0.0106 / (TF / 6)));
    for (size_t i = 0; i < r.rows.size(); i += stride) g.push_back(r.rows[i].f_true.z());
    f.push_back(g);
  }
  std::vector<double> d;
  for (size_t k = 0; k + 1 < f.size(); ++k) {
    double m = 0;
    for (size_t i = 0; i < std::min(f[k].size(), f[k + 1].size()); ++i)
      m = std::max(m, std::abs(f[k][i] - f[k + 1][i]));
    d.push_back(m);
  }
  for (size_t k = 0; k + 1 < d.size(); ++k)
    EXPECT_LT(d[k + 1], 0.75 * d[k]) << "differences " << d[0] << ", " << d[1] << ", " << d[2];
}

TEST(Simulate, LiftOffAndLandingAreEvents) {
  // Pull (f_d < 0) until the tool leaves the surface, then ask for 3 N again: contact breaks and
  // is made again, each time at a root of the contact function.
  const std::string text = fig4_without_segments() +
                           "[[reference.segment]]\nstart_s = 0.5\nforce_N = [0.0, 0.0, -1.0]\n"
                           "[[reference.segment]]\nstart_s = 1.0\nforce_N = [0.0, 0.0, 3.0]\n";
  const Case c = load_case_text(text, "liftoff.toml",
                                {"controller.integrator_gain_m_per_N_s=[1e-3,1e-3,1e-3]",
                                 "controller.law=sat", "simulate.duration_s=3.0"});
  const SimulationResult r = simulate(c);
  bool left = false, back = false;
  for (const auto& row : r.rows) {
    if (!row.contact) {
      left = true;
      EXPECT_EQ(row.f_true.norm(), 0.0) << "no force out of contact, t = " << row.t;
    }
    if (left && row.contact) back = true;
  }
  EXPECT_TRUE(left);
  EXPECT_TRUE(back);
  EXPECT_GE(r.summary.cvode.events, 2);
  EXPECT_NEAR(r.rows.back().f_true.z(), 3.0, 0.1);
}

TEST(Simulate, ApproachThenForceControl) {
  // From 2 mm above the surface at 2 mm/s: out of contact until about 1 s (plus the position
  // loop's lag behind the ramp, which starts from rest: under 0.1 s with K_p = 1600, K_v = 40),
  // one contact event, then force control brings the impact overshoot back to the desired force
  // at the sign law's rate (1.5 N/s).
  const Case c = load_case_text(fig4_without_segments() + "segment = []\n", "approach.toml",
                                {"simulate.start=approach", "simulate.duration_s=8.0"});
  const SimulationResult r = simulate(c);
  double t_contact = -1;
  for (const auto& row : r.rows)
    if (row.contact) {
      t_contact = row.t;
      break;
    }
  const double t_nominal = c.simulate.approach_height_m / c.controller.approach_speed_m_s;
  EXPECT_GE(t_contact, t_nominal);
  EXPECT_LT(t_contact, t_nominal + 0.1);
  EXPECT_EQ(r.summary.cvode.events, 1);
  EXPECT_FALSE(r.rows.front().contact);
  EXPECT_EQ(r.rows.front().f_true.norm(), 0.0);
  EXPECT_NEAR(r.rows.back().f_true.z(), 3.0, 0.1);
}

TEST(Simulate, LyapunovDecreasesAfterEveryUpdateWhileReaching) {
  // Sampled mode: V' = h^T h' just after each force-loop update, from the plant's right-hand
  // side, is negative throughout the reaching phase (the reaching condition holds), and V_k falls.
  const SimulationResult r = simulate(load_case(kFig4));
  int checked = 0;
  double V_prev = 1e300;
  for (const auto& row : r.rows) {
    if (row.t < 1.05 || row.h.z() < 0.2) continue;  // after the step, before the surface
    EXPECT_LT(row.V_dot, 0.0) << "t = " << row.t;
    EXPECT_LE(row.V, V_prev + 1e-12) << "t = " << row.t;
    V_prev = row.V;
    ++checked;
  }
  EXPECT_GT(checked, 500);
}

TEST(Simulate, PayloadInertiaReachesThePlantOnly) {
  const Case c = load_case(
      kFig4c, {"plant.payload_mass_kg=0.5", "plant.payload_inertia_kg_m2=[0.01,0.02,0.03,0,0,0]"});
  const RobotDescription with = plant_description(c),
                         without = plant_description(load_case(kFig4c)),
                         nominal = nominal_description(c);
  EXPECT_NEAR(with.joints.back().link.mass_kg - without.joints.back().link.mass_kg, 0.5, 1e-12);
  // Tool axes equal the last link axes for the bare PUMA, so the trace grows by at least 0.06.
  EXPECT_GT(with.joints.back().link.inertia_kg_m2.trace() -
                without.joints.back().link.inertia_kg_m2.trace(),
            0.06 - 1e-12);
  // The controller's model knows the tool (compliant sensor: 0.2 kg), not the payload.
  EXPECT_NEAR(nominal.joints.back().link.mass_kg - without.joints.back().link.mass_kg,
              c.tool.mass_kg, 1e-12);
}

TEST(Simulate, SameSeedSameNumbers) {
  const std::vector<std::string> noisy = {"measurement.noise_std_N=0.05",
                                          "measurement.noise_seed=7", "simulate.duration_s=1.5"};
  const SimulationResult a = simulate(load_case(kFig4, noisy));
  const SimulationResult b = simulate(load_case(kFig4, noisy));
  auto other = noisy;
  other[1] = "measurement.noise_seed=8";
  const SimulationResult c = simulate(load_case(kFig4, other));
  ASSERT_EQ(a.rows.size(), b.rows.size());
  double diff_ab = 0, diff_ac = 0;
  for (size_t i = 0; i < a.rows.size(); ++i) {
    diff_ab = std::max(diff_ab, (a.rows[i].f_true - b.rows[i].f_true).norm());
    diff_ac = std::max(diff_ac, (a.rows[i].f_true - c.rows[i].f_true).norm());
  }
  EXPECT_EQ(diff_ab, 0.0);
  EXPECT_GT(diff_ac, 1e-4);
}

TEST(Simulate, RunsOnSeparateThreadsAreIndependent) {
  // Each run owns its CVODE context, solver memory, plant and controller.
  const Case a = load_case(kFig4, {"simulate.duration_s=1.5"});
  const Case b = load_case(kFig5, {"simulate.duration_s=1.5"});
  const SimulationResult ra = simulate(a), rb = simulate(b);
  SimulationResult pa, pb;
  std::thread ta([&] { pa = simulate(a); });
  std::thread tb([&] { pb = simulate(b); });
  ta.join();
  tb.join();
  ASSERT_EQ(pa.rows.size(), ra.rows.size());
  for (size_t i = 0; i < ra.rows.size(); ++i) {
    EXPECT_EQ(pa.rows[i].f_true, ra.rows[i].f_true);
    EXPECT_EQ(pb.rows[i].f_true, rb.rows[i].f_true);
  }
}

TEST(Simulate, PaperCasesSettleToSixNewtonsWithTheDocumentedSummary) {
  for (const auto& p : {kFig4, kFig5}) {
    const SimulationResult r = simulate(load_case(p));
    const Summary& s = r.summary;
    ASSERT_TRUE(s.settling_time_s.has_value()) << p;
    EXPECT_NEAR(s.final_force_N, 6.0, 0.06) << p;
    EXPECT_LT(s.overshoot_pct, 10.0) << p;
    const auto j = nlohmann::json::parse(summary_json(s));
    std::vector<std::string> keys;
    for (auto it = j.begin(); it != j.end(); ++it) keys.push_back(it.key());
    EXPECT_EQ(keys, (std::vector<std::string>{
                        "contact_lost_rows", "final_error_N", "final_force_N", "integrator",
                        "joint_limit_rows", "overshoot_pct", "posture_error_max_rad",
                        "reaching_time_s", "rtf", "settling_time_s", "sliding_band_N",
                        "steady_ripple_pp_N", "steady_state_error_N", "torque_saturated_ticks"}));
    for (const char* k : {"method", "switched_at_s", "steps", "rejected_steps", "rhs_evals",
                          "jac_evals", "reinits", "events"})
      EXPECT_TRUE(j["integrator"].contains(k)) << k;
  }
  // The continuous law's z has no jumps of 2 u0 between force ticks after reaching; the sign
  // law's does (the paper's Fig. 5 against Fig. 4).
  auto largest_jump = [](const SimulationResult& r) {
    double prev = 0, jump = 0;
    bool first = true;
    for (const auto& row : r.rows) {
      if (!row.force_tick || row.t < 1.5) continue;
      if (!first) jump = std::max(jump, std::abs(row.z[2] - prev));
      prev = row.z[2], first = false;
    }
    return jump;
  };
  const Case f4 = load_case(kFig4);
  EXPECT_NEAR(largest_jump(simulate(f4)), 2 * f4.controller.switching_gain_N[2], 1e-12);
  EXPECT_LT(largest_jump(simulate(load_case(kFig5))), 0.1 * f4.controller.switching_gain_N[2]);
}

TEST(Simulate, BadInputNamesTheKey) {
  const std::string text = test::read_file(kFig4);
  EXPECT_NE(input_error(text, {"controller.position_period_s=0.004"})
                .find("allowed: a whole number from 1 to"),
            std::string::npos);
  EXPECT_NE(input_error(text, {"controller.force_period_s=0"})
                .find("controller.force_period_s = 0.0 is out of range"),
            std::string::npos);
  EXPECT_NE(
      input_error(text, {"environment.stiffness_N_per_m=-5"}).find("environment.stiffness_N_per_m"),
      std::string::npos);
  EXPECT_NE(
      input_error(text, {"measurement.filter_time_constant_s=0"}).find("filter_time_constant_s"),
      std::string::npos);
  EXPECT_NE(input_error(text, {"controller.dls_manipulability=10"}).find("singular"),
            std::string::npos);
  EXPECT_NE(input_error(text, {"environment.surface_point_m=[3,0,0]"}).find("not reachable"),
            std::string::npos);
  EXPECT_NE(input_error(text, {"measurement.delay_s=0.001"}).find("whole multiple"),
            std::string::npos);
  EXPECT_NE(input_error(text, {"controller.force_axes=\"xq\""}).find("force_axes"),
            std::string::npos);
}

}  // namespace
}  // namespace vsfc
