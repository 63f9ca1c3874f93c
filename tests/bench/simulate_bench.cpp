// One 5 s simulation of the paper's Fig. 4 and Fig. 5 cases (Release build), and the pieces
// that dominate it: the plant right-hand side and the controller step.
// Issue 14's targets: Fig. 4 and Fig. 5 at most 15 ms per 5-s run (continuous mode 50 ms); the
// rigid-sensor paper configuration at most half a MuJoCo RK4 loop's time (scripts/mujoco/); a
// 7-joint arm within 1.3x of the same arm with 6 joints (iiwa14_7_joints against
// iiwa14_6_joints: joint 3 locked, same controller, contact and ticks). The integrator captures
// give the three methods on the same case. docs/performance.md has the measured table.
#include <benchmark/benchmark.h>

#include "vsfc/control/controller.hpp"
#include "vsfc/io/case.hpp"
#include "vsfc/plant/plant.hpp"
#include "vsfc/sim/simulator.hpp"

namespace {

using namespace vsfc;

const std::string kDir = VSFC_SOURCE_DIR "/cases/";

/// Simulates c once per iteration; the counters: the integrator's work of the last run.
Summary simulate_counted(benchmark::State& s, const Case& c) {
  Summary last;
  for (auto _ : s) {
    SimulationResult r = simulate(c);
    last = r.summary;
    benchmark::DoNotOptimize(r.rows.data());
  }
  s.counters["steps"] = static_cast<double>(last.cvode.steps);
  s.counters["rhs_evals"] = static_cast<double>(last.cvode.rhs_evals);
  s.counters["jac_evals"] = static_cast<double>(last.cvode.jac_evals);
  s.counters["rhs_per_tick"] =
      static_cast<double>(last.cvode.rhs_evals) / static_cast<double>(last.cvode.reinits);
  return last;
}

void BM_SimulatePaperCase(benchmark::State& s, const char* file, const char* mode) {
  simulate_counted(s, load_case(kDir + file, {std::string("simulate.mode=") + mode}));
}
BENCHMARK_CAPTURE(BM_SimulatePaperCase, fig4_sign_sampled, "paper-fig4-sign.toml", "sampled")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SimulatePaperCase, fig5_cont_sampled, "paper-fig5-cont.toml", "sampled")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SimulatePaperCase, ur5_6_joints, "ur5-table.toml", "sampled")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SimulatePaperCase, iiwa14_7_joints, "iiwa14-table.toml", "sampled")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SimulatePaperCase, panda_7_joints, "panda-table.toml", "sampled")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SimulatePaperCase, fig4_sign_continuous, "paper-fig4-sign.toml", "continuous")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SimulatePaperCase, rigid_paper, "../tests/bench/cases/rigid-paper.toml",
                  "sampled")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SimulatePaperCase, iiwa14_6_joints,
                  "../tests/bench/cases/iiwa14-6-joints.toml", "sampled")
    ->Unit(benchmark::kMillisecond);

void BM_Fig4Integrator(benchmark::State& s, const char* method) {
  simulate_counted(s, load_case(kDir + "paper-fig4-sign.toml",
                                {std::string("simulate.integrator=\"") + method + "\""}));
}
BENCHMARK_CAPTURE(BM_Fig4Integrator, bs3, "bs3")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Fig4Integrator, dopri5, "dopri5")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Fig4Integrator, bdf, "bdf")->Unit(benchmark::kMillisecond);

struct Loop {
  Case c;
  Plant plant{plant_description(c), plant_params(c)};
  RobotModel nominal{nominal_description(c)};
  HybridController ctl{nominal, controller_params(c)};
  Eigen::VectorXd y, ydot;
  ControllerInput in;
  explicit Loop(const char* file) : c(load_case(kDir + file)) {
    const VecN g = start_seed(c, plant.model().description());
    y = plant.equilibrium_state(3.0, g);
    ydot.resize(y.size());
    in = ideal_input(plant, y.data());
    ctl.reset(in);
  }
};

void BM_PlantRhs(benchmark::State& s, const char* file) {
  Loop l(file);
  for (auto _ : s) {
    l.plant.rhs(l.y.data(), l.ydot.data());
    benchmark::DoNotOptimize(l.ydot.data());
  }
}
BENCHMARK_CAPTURE(BM_PlantRhs, puma560, "paper-fig4-sign.toml");
BENCHMARK_CAPTURE(BM_PlantRhs, ur5_6_joints, "ur5-table.toml");
BENCHMARK_CAPTURE(BM_PlantRhs, iiwa14_7_joints, "iiwa14-table.toml");

void BM_ControllerStep(benchmark::State& s, const char* file) {
  Loop l(file);
  for (auto _ : s) benchmark::DoNotOptimize(l.ctl.step(l.in).data());
}
BENCHMARK_CAPTURE(BM_ControllerStep, puma560, "paper-fig4-sign.toml");
BENCHMARK_CAPTURE(BM_ControllerStep, ur5_6_joints, "ur5-table.toml");
BENCHMARK_CAPTURE(BM_ControllerStep, iiwa14_7_joints, "iiwa14-table.toml");

}  // namespace

// Issue 14, continuous mode: work against tolerance on the rigid-sensor configuration with the
// sign law on x, y and z (rtol 1e-6 to 1e-11, every absolute tolerance scaled with it from its
// default; the work should grow like rtol^(-1/q)), and the Fig. 5 case in continuous mode.
namespace {

void BM_ContinuousSignThreeAxesRtol(benchmark::State& s) {
  // rtol = 1e-n; the defaults' exponents (atol_q_rad 1e-8 at rtol 1e-6, ...) shifted alike.
  const long n = s.range(0);
  std::vector<std::string> sets = {"controller.law=\"sign\"", "simulate.mode=continuous"};
  const std::pair<const char*, long> tol[] = {{"rtol", 0},
                                              {"atol_q_rad", 2},
                                              {"atol_qd_rad_s", 0},
                                              {"atol_deflection_m", 3},
                                              {"atol_force_N", 0}};
  for (const auto& [key, shift] : tol)
    sets.push_back(std::string("simulate.") + key + "=1e-" + std::to_string(n + shift));
  const Summary last =
      simulate_counted(s, load_case(VSFC_SOURCE_DIR "/tests/bench/cases/rigid-paper.toml", sets));
  s.counters["events"] = static_cast<double>(last.cvode.events);
  s.counters["final_N"] = last.final_force_N;
}
BENCHMARK(BM_ContinuousSignThreeAxesRtol)
    ->ArgName("neg_log10_rtol")
    ->DenseRange(6, 11)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SimulatePaperCase, fig5_cont_continuous, "paper-fig5-cont.toml", "continuous")
    ->Unit(benchmark::kMillisecond);

}  // namespace
