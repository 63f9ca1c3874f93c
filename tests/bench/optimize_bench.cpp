// One candidate evaluation of `vsfc optimize` on the paper's Fig. 4 case (its 9 scenarios, each
// simulated and verified, and the candidate's certificate) with 1 and 2 threads, Release build.
// Issue 14's target: a 300-evaluation optimize in at most 45 s on this 2-core machine, re-checks
// and hold-out included (docs/performance.md has the whole command's time).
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
