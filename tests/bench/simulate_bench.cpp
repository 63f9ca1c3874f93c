// One 5 s simulation of the paper's Fig. 4 and Fig. 5 cases (Release build), and the pieces
// that dominate it: the plant right-hand side and the controller step.
// Target from issue 3: the 5 s paper case in at most 50 ms wall on one core.
#include <benchmark/benchmark.h>

#include "vsfc/control/controller.hpp"
#include "vsfc/io/case.hpp"
#include "vsfc/plant/plant.hpp"
#include "vsfc/sim/simulator.hpp"

namespace {

using namespace vsfc;

const std::string kDir = VSFC_SOURCE_DIR "/cases/";

void BM_SimulatePaperCase(benchmark::State& s, const char* file, const char* mode) {
  const Case c = load_case(kDir + file, {std::string("simulate.mode=") + mode});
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
}
BENCHMARK_CAPTURE(BM_SimulatePaperCase, fig4_sign_sampled, "paper-fig4-sign.toml", "sampled")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SimulatePaperCase, fig5_cont_sampled, "paper-fig5-cont.toml", "sampled")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_SimulatePaperCase, fig4_sign_continuous, "paper-fig4-sign.toml", "continuous")
    ->Unit(benchmark::kMillisecond);

struct Loop {
  Case c = load_case(kDir + "paper-fig4-sign.toml");
  Plant plant{plant_description(c), plant_params(c)};
  RobotModel nominal{nominal_description(c)};
  HybridController ctl{nominal, controller_params(c)};
  Eigen::VectorXd y, ydot;
  ControllerInput in;
  Loop() {
    const VecN g = start_seed(c, plant.model().description());
    y = plant.equilibrium_state(3.0, g);
    ydot.resize(y.size());
    in = ideal_input(plant, y.data());
    ctl.reset(in);
  }
};

void BM_PlantRhs(benchmark::State& s) {
  Loop l;
  for (auto _ : s) {
    l.plant.rhs(l.y.data(), l.ydot.data());
    benchmark::DoNotOptimize(l.ydot.data());
  }
}
BENCHMARK(BM_PlantRhs);

void BM_ControllerStep(benchmark::State& s) {
  Loop l;
  for (auto _ : s) benchmark::DoNotOptimize(l.ctl.step(l.in).data());
}
BENCHMARK(BM_ControllerStep);

}  // namespace
