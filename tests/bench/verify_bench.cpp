// A verify sweep of the paper's Fig. 4 case with 1 and 2 threads (Release build): the scaling in
// --jobs. Issue 14's target: 1000 samples in at most 15 s on this 2-core machine (15 ms a sample
// with 2 threads; `vsfc verify --samples 1000` is measured in docs/performance.md).
#include <benchmark/benchmark.h>

#include "vsfc/io/case.hpp"
#include "vsfc/verify/certificate.hpp"
#include "vsfc/verify/verify.hpp"

namespace {

void BM_Sweep(benchmark::State& s) {
  const vsfc::Case c = vsfc::load_case(VSFC_SOURCE_DIR "/cases/paper-fig4-sign.toml");
  vsfc::SweepOptions o;
  o.samples = 16;
  o.method = "lhs";
  o.seed = 1;
  o.jobs = static_cast<int>(s.range(0));
  o.progress = false;
  for (auto _ : s) {
    const vsfc::SweepReport r = vsfc::run_sweep(c, o);
    benchmark::DoNotOptimize(r.passed);
  }
  s.counters["samples_per_s"] = benchmark::Counter(static_cast<double>(o.samples),
                                                   benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_Sweep)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);

}  // namespace

namespace {

// What the spec and the certificate add to one sample of a sweep, against the sample itself:
// one sample's simulation and verdict (evaluate_sample, at the spec's duration, checked against
// the certificate), and the new work alone on its trajectory: the spec's metrics, the reduced
// loop's band for Sarpturk, and the check against every certified bound. Issue 10's target: the
// spec adds at most 10 % to a sweep.
const vsfc::Case& fig4() {
  static const vsfc::Case c = vsfc::load_case(VSFC_SOURCE_DIR "/cases/paper-fig4-sign.toml");
  return c;
}

void BM_OneSample(benchmark::State& s) {
  const vsfc::Certificate cert = vsfc::certify(fig4());
  for (auto _ : s) {
    const vsfc::SampleResult r = vsfc::evaluate_sample(fig4(), 0, {}, 0.036, &cert);
    benchmark::DoNotOptimize(r.pass);
  }
}
BENCHMARK(BM_OneSample)->Unit(benchmark::kMillisecond);

void BM_SpecAndCertificateChecksOfOneSample(benchmark::State& s) {
  const vsfc::Certificate cert = vsfc::certify(fig4());
  vsfc::Case c = fig4();
  c.simulate.duration_s = vsfc::spec_duration_s(c);
  const vsfc::SimulationResult sim = vsfc::simulate(c);
  for (auto _ : s) {
    const vsfc::Summary m = vsfc::metrics(c, sim.rows);
    const auto items = vsfc::evaluate_spec(c, m);
    const double band = vsfc::reduced_band_N(c);
    const auto bad = vsfc::certificate_contradictions(cert, c, sim.rows);
    benchmark::DoNotOptimize(items[0].pass);
    benchmark::DoNotOptimize(band);
    benchmark::DoNotOptimize(bad.size());
  }
}
BENCHMARK(BM_SpecAndCertificateChecksOfOneSample)->Unit(benchmark::kMillisecond);

void BM_Certify(benchmark::State& s) {
  for (auto _ : s) benchmark::DoNotOptimize(vsfc::certify(fig4()).certified);
}
BENCHMARK(BM_Certify)->Unit(benchmark::kMillisecond);

}  // namespace
