// One candidate evaluation of `vsfc optimize` on the paper's Fig. 4 case (its 9 scenarios, each
// simulated and verified) with 1 and 2 threads, Release build. Issue 5's target: 300 evaluations
// in at most 5 minutes on this 2-core machine, i.e. at most 1 s per evaluation.
#include <benchmark/benchmark.h>

#include "vsfc/io/case.hpp"
#include "vsfc/optimize/optimize.hpp"

namespace {

void BM_CandidateEvaluation(benchmark::State& s) {
  const vsfc::Case c = vsfc::load_case(VSFC_SOURCE_DIR "/cases/paper-fig4-sign.toml");
  vsfc::CaseProblem p(c, static_cast<int>(s.range(0)));
  const std::vector<double> x = p.start();
  vsfc::Evaluation e;
  e.J.resize(p.scenarios());
  for (auto _ : s) {
    p.evaluate(x, e);
    benchmark::DoNotOptimize(e.J.data());
  }
  s.counters["scenarios"] = static_cast<double>(p.scenarios());
}
BENCHMARK(BM_CandidateEvaluation)
    ->Arg(1)
    ->Arg(2)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(5);

}  // namespace
