// The accuracy guard of the sampled integrator (issue 14): every shipped case, at its own
// tolerances, against a reference that is both 100x tighter and another method with a forced
// sub-step: Dormand-Prince 5(4) at rtol / 100 and atol / 100 with at most T_P / 4 per step.
// The reference itself agrees with CVODE's BDF at rtol 1e-11 to 6e-6 N on the paper cases
// (docs/performance.md), so the bound below measures the default run's own error.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "vsfc/io/case.hpp"
#include "vsfc/sim/simulator.hpp"
#include "vsfc/util/errors.hpp"

namespace vsfc {
namespace {

std::vector<std::string> shipped_cases() {
  std::vector<std::string> out;
  for (const auto& e : std::filesystem::directory_iterator(std::string(VSFC_SOURCE_DIR) + "/cases"))
    if (e.path().extension() == ".toml") out.push_back(e.path().string());
  out.push_back(std::string(VSFC_SOURCE_DIR) + "/tests/bench/cases/rigid-paper.toml");
  std::sort(out.begin(), out.end());
  return out;
}

std::vector<std::string> reference_overrides(const Case& c) {
  const double TP = controller_params(c).T_P();
  const SimulateConfig& s = c.simulate;
  return {"simulate.integrator=\"dopri5\"",
          fmt::format("simulate.max_step_s={:.17g}", TP / 4),
          fmt::format("simulate.rtol={:.17g}", s.rtol / 100),
          fmt::format("simulate.atol_q_rad={:.17g}", s.atol_q_rad / 100),
          fmt::format("simulate.atol_qd_rad_s={:.17g}", s.atol_qd_rad_s / 100),
          fmt::format("simulate.atol_deflection_m={:.17g}", s.atol_deflection_m / 100),
          fmt::format("simulate.atol_force_N={:.17g}", s.atol_force_N / 100)};
}

TEST(Accuracy, EveryShippedCaseIsWithinAMillinewtonOfATighterSubsteppedReference) {
  int checked = 0;
  for (const std::string& file : shipped_cases()) {
    const Case c = load_case(file);
    if (c.simulate.mode != "sampled") continue;
    SimulationResult run;
    try {
      run = simulate(c);
    } catch (const InputError&) {
      continue;  // the model-only cases (a 2-joint arm, an unreachable pedestal pose)
    }
    const SimulationResult ref = simulate(load_case(file, reference_overrides(c)));
    ASSERT_EQ(run.rows.size(), ref.rows.size()) << file;
    double worst = 0;
    for (size_t i = 0; i < run.rows.size(); ++i)
      worst = std::max(worst, (run.rows[i].f_true - ref.rows[i].f_true).cwiseAbs().maxCoeff());
    EXPECT_LE(worst, 1e-3) << file;
    // The reference does the work its step bound forces: at least 4 steps a tick.
    EXPECT_GE(ref.summary.cvode.steps, 4 * static_cast<long>(run.rows.size() - 1)) << file;
    std::printf("  %-60s max |f - f_ref| = %.3g N\n",
                std::filesystem::path(file).filename().c_str(), worst);
    ++checked;
  }
  EXPECT_GE(checked, 10);
}

TEST(Accuracy, TheDefaultPaperRunMatchesBdfAtRoundOffTolerances) {
  // An independent method at its tightest useful tolerances: CVODE's BDF at rtol 1e-11.
  const std::string file = std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig4-sign.toml";
  const SimulationResult run = simulate(load_case(file));
  const SimulationResult bdf =
      simulate(load_case(file, {"simulate.integrator=\"bdf\"", "simulate.rtol=1e-11",
                                "simulate.atol_q_rad=1e-13", "simulate.atol_qd_rad_s=1e-11"}));
  ASSERT_EQ(run.rows.size(), bdf.rows.size());
  double worst = 0;
  for (size_t i = 0; i < run.rows.size(); ++i)
    worst = std::max(worst, (run.rows[i].f_true - bdf.rows[i].f_true).cwiseAbs().maxCoeff());
  EXPECT_LE(worst, 1e-4);  // measured 1.8e-6 N
  EXPECT_EQ(std::string(run.summary.cvode.method), "bs3");
  // One step per tick and no restart cost: 3 right-hand sides a step, the first stage after a
  // torque change from the last one (q'' moves by D^-1 dtau), a full one only at the start.
  EXPECT_EQ(run.summary.cvode.steps, static_cast<long>(run.rows.size() - 1));
  EXPECT_EQ(run.summary.cvode.rhs_evals, 3 * run.summary.cvode.steps + 1);
}

TEST(Accuracy, AStiffPlantIsHandedToBdfAndTheSwitchIsReported) {
  // A contact 1e5 times stiffer than the paper's: rho(J) T_P far beyond the explicit methods'
  // stability, so the automatic choice starts with BDF, where forced explicit steps need several
  // steps a tick (and are not to be trusted: docs/performance.md).
  const std::string file = std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig4-sign.toml";
  const std::vector<std::string> stiff = {"environment.stiffness_N_per_m=5e9",
                                          "simulate.duration_s=0.2"};
  const SimulationResult a = simulate(load_case(file, stiff));
  EXPECT_EQ(std::string(a.summary.cvode.method), "bdf");
  // Just past BS3's stability boundary (rho T_P ~ 2.7 at 5e7 N/m), where a forced BS3 wanders by
  // newtons: auto is on BDF there too.
  const SimulationResult edge =
      simulate(load_case(file, {"environment.stiffness_N_per_m=5e7", "simulate.duration_s=0.05"}));
  EXPECT_EQ(std::string(edge.summary.cvode.method), "bdf");
  EXPECT_TRUE(std::isnan(a.summary.cvode.switched_at_s));
  std::vector<std::string> forced = stiff;
  forced.push_back("simulate.integrator=\"bs3\"");
  const SimulationResult b = simulate(load_case(file, forced));
  EXPECT_GT(b.summary.cvode.steps + b.summary.cvode.rejected, 5 * static_cast<long>(b.rows.size()));
  // From above: free flight is not stiff, the contact is; the switch comes at the tick of contact.
  const SimulationResult c =
      simulate(load_case(file, {"environment.stiffness_N_per_m=5e9", "simulate.start=\"approach\"",
                                "simulate.approach_height_m=0.0005", "simulate.duration_s=0.6"}));
  EXPECT_EQ(std::string(c.summary.cvode.method), "bs3+bdf");
  double first_contact = NAN;
  for (const TrajectoryRow& r : c.rows)
    if (r.contact) {
      first_contact = r.t;
      break;
    }
  ASSERT_TRUE(std::isfinite(first_contact));
  const double TP = controller_params(load_case(file)).T_P();
  EXPECT_GE(c.summary.cvode.switched_at_s, first_contact - TP);
  EXPECT_LE(c.summary.cvode.switched_at_s, first_contact + 1e-9);
}

}  // namespace
}  // namespace vsfc
