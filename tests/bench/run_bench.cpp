// The runner's loop against the in-process plant as fast as possible (sim:max), Release build:
// the cost of one cycle (state, limits, controller step, command, log record) plus the plant's
// integration over one position tick. Issue 6's jitter figures are wall-clock measurements of
// `vsfc run` against `vsfc plant` (docs/runner.md), not this.
#include <benchmark/benchmark.h>

#include "vsfc/io/case.hpp"
#include "vsfc/run/runner.hpp"

namespace {

void BM_RunSimMax(benchmark::State& s) {
  const vsfc::Case c =
      vsfc::load_case(VSFC_SOURCE_DIR "/cases/paper-fig4-sign.toml", {"simulate.duration_s=1.0"});
  vsfc::RunOptions o;
  o.robot = "sim:max";
  o.rt = "off";
  o.monitor_s = 0.0;
  long cycles = 0;
  for (auto _ : s) {
    const vsfc::RunReport r = vsfc::run_robot(c, o);
    cycles = r.cycles;
    benchmark::DoNotOptimize(r.cycles);
  }
  s.counters["cycles"] = static_cast<double>(cycles);
  s.counters["us_per_cycle"] = benchmark::Counter(
      static_cast<double>(cycles),
      benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_RunSimMax)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(5);

}  // namespace
