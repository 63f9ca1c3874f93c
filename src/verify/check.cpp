// `vsfc check`: the [expect] section of a case.
#include "vsfc/verify/check.hpp"

#include <fmt/format.h>

#include <cmath>
#include <filesystem>

#include "vsfc/verify/certificate.hpp"
#include "vsfc/verify/verify.hpp"

namespace vsfc {

std::string ExpectationVerdict::text(const std::string& case_name) const {
  return fmt::format("{:<34} {:<28} {:>14} {:>14}  {}", case_name, what, limit, measured,
                     pass ? "pass" : "FAIL");
}

std::string check_header_text() {
  return fmt::format("{:<34} {:<28} {:>14} {:>14}  {}", "case", "expectation", "limit", "measured",
                     "result");
}

std::string check_verdict_text(bool all_pass) {
  return all_pass ? "all expectations hold" : "some expectations FAIL";
}

bool CheckResult::pass() const {
  for (const auto& v : verdicts)
    if (!v.pass) return false;
  return true;
}

std::string CheckResult::text() const {
  std::string out = check_header_text();
  out += '\n';
  for (const auto& v : verdicts) {
    out += v.text(case_name);
    out += '\n';
  }
  out += check_verdict_text(pass());
  out += '\n';
  return out;
}

namespace {

/// Collects the verdicts of one case in table order, reporting each as it is decided.
class Verdicts {
 public:
  Verdicts(CheckResult& r, const CheckOptions& o) : r_(r), o_(o) {}
  void operator()(const std::string& key, const std::string& what, const std::string& limit,
                  const std::string& measured, bool pass) {
    r_.verdicts.push_back({key, what, limit, measured, pass});
    if (o_.on_verdict) o_.on_verdict(r_.verdicts.back());
  }

 private:
  CheckResult& r_;
  const CheckOptions& o_;
};

/// The expectations on one simulation of the case, long enough to decide the spec.
void check_simulation(const Case& c, Verdicts& row) {
  const ExpectConfig& e = c.expect;
  const bool needs_sim = std::isfinite(e.settling_time_s_max) ||
                         std::isfinite(e.overshoot_pct_max) || std::isfinite(e.ripple_pp_N_max) ||
                         std::isfinite(e.steady_state_error_N_max) ||
                         std::isfinite(e.posture_error_rad_max);
  if (!needs_sim) return;
  Case cs = c;
  cs.simulate.duration_s = spec_duration_s(c);
  const Summary s = simulate(cs).summary;
  if (std::isfinite(e.settling_time_s_max))
    row("expect.settling_time_s_max",
        "settling_time_s <=", fmt::format("{} s", e.settling_time_s_max),
        s.settling_time_s ? fmt::format("{:.3f} s", *s.settling_time_s) : "never",
        s.settling_time_s && *s.settling_time_s <= e.settling_time_s_max);
  if (std::isfinite(e.overshoot_pct_max))
    row("expect.overshoot_pct_max", "overshoot_pct <=", fmt::format("{} %", e.overshoot_pct_max),
        fmt::format("{:.2f} %", s.overshoot_pct), s.overshoot_pct <= e.overshoot_pct_max);
  if (std::isfinite(e.ripple_pp_N_max))
    row("expect.ripple_pp_N_max", "steady_ripple_pp_N <=", fmt::format("{} N", e.ripple_pp_N_max),
        fmt::format("{:.4f} N", s.steady_ripple_pp_N), s.steady_ripple_pp_N <= e.ripple_pp_N_max);
  if (std::isfinite(e.steady_state_error_N_max))
    row("expect.steady_state_error_N_max",
        "|steady_state_error_N| <=", fmt::format("{} N", e.steady_state_error_N_max),
        fmt::format("{:.4f} N", std::abs(s.steady_state_error_N)),
        std::abs(s.steady_state_error_N) <= e.steady_state_error_N_max);
  if (std::isfinite(e.posture_error_rad_max))
    row("expect.posture_error_rad_max",
        "posture_error_max_rad <=", fmt::format("{} rad", e.posture_error_rad_max),
        fmt::format("{:.4g} rad", s.posture_error_max_rad),
        s.posture_error_max_rad <= e.posture_error_rad_max);
}

SweepReport check_sweep(const Case& c, const CheckOptions& o, const std::string& method,
                        long samples, long seed) {
  SweepOptions so;
  so.samples = samples;
  so.method = method;
  so.seed = static_cast<uint64_t>(seed);
  so.jobs = o.jobs;
  so.progress = false;
  return run_sweep(c, so);
}

/// The expectations on a sweep of expect.sweep_samples ([verify] method and seed).
void check_sweep_expectations(const Case& c, const SweepReport& r, Verdicts& row) {
  const ExpectConfig& e = c.expect;
  const char* key = "expect.sweep_samples";
  const double frac =
      r.samples ? static_cast<double>(r.passed) / static_cast<double>(r.samples) : 0.0;
  row("expect.pass_fraction_min", "sweep pass fraction >=", fmt::format("{}", e.pass_fraction_min),
      fmt::format("{}/{}", r.passed, r.samples), frac >= e.pass_fraction_min && r.samples > 0);
  if (r.contradicted)
    row(key, "no certified bound contradicted", "0", fmt::format("{}", r.contradicted), false);
  if (std::isfinite(e.sweep_settling_time_s_max))
    row("expect.sweep_settling_time_s_max",
        "sweep worst settling <=", fmt::format("{} s", e.sweep_settling_time_s_max),
        r.worst_settling_s ? fmt::format("{:.3f} s", *r.worst_settling_s) : "never",
        r.worst_settling_s && *r.worst_settling_s <= e.sweep_settling_time_s_max);
  if (std::isfinite(e.sweep_overshoot_pct_max))
    row("expect.sweep_overshoot_pct_max",
        "sweep worst overshoot <=", fmt::format("{} %", e.sweep_overshoot_pct_max),
        fmt::format("{:.2f} %", r.worst_overshoot_pct),
        r.worst_overshoot_pct <= e.sweep_overshoot_pct_max);
  for (int i = 0; i < kSpecItems; ++i) {
    const ItemStats& st = r.spec_stats[static_cast<size_t>(i)];
    if (st.failed)
      row(key, fmt::format("spec {} fails at", kSpecNames[i]), "0 samples",
          fmt::format("{} samples", st.failed), false);
  }
}

/// The hold-out: points no optimizer round used, a scrambled Sobol set with the case's seed.
void check_holdout(const Case& c, const SweepReport& r, Verdicts& row) {
  const ExpectConfig& e = c.expect;
  row("expect.holdout_samples", fmt::format("hold-out (sobol seed {}) passes", e.holdout_seed),
      "all", fmt::format("{}/{}", r.passed, r.samples),
      r.samples > 0 && r.passed == r.samples && r.contradicted == 0);
  if (std::isfinite(e.sweep_settling_time_s_max))
    row("expect.sweep_settling_time_s_max",
        "hold-out worst settling <=", fmt::format("{} s", e.sweep_settling_time_s_max),
        r.worst_settling_s ? fmt::format("{:.3f} s", *r.worst_settling_s) : "never",
        r.worst_settling_s && *r.worst_settling_s <= e.sweep_settling_time_s_max);
}

}  // namespace

CheckResult check_expectations(const Case& c, const CheckOptions& o) {
  CheckResult result;
  result.case_name = std::filesystem::path(c.file).filename().string();
  Verdicts row(result, o);
  const ExpectConfig& e = c.expect;
  // A case that cannot run is bad input, not a row of failures (or a certificate that "does not
  // apply"): refused here with its cause, before any expectation.
  const bool any = std::isfinite(e.settling_time_s_max) || std::isfinite(e.overshoot_pct_max) ||
                   std::isfinite(e.ripple_pp_N_max) || std::isfinite(e.steady_state_error_N_max) ||
                   std::isfinite(e.posture_error_rad_max) || e.certified.has_value() ||
                   e.sweep_samples > 0 || e.holdout_samples > 0;
  if (!any) return result;  // listed as unchecked by the caller
  check_runnable(c);
  check_simulation(c, row);
  if (e.certified) {
    const Certificate cert = certify(c, o.jobs);
    row("expect.certified", "certified ==", *e.certified ? "true" : "false",
        cert.applies ? (cert.certified ? "true" : "false") : "not applicable",
        cert.certified == *e.certified);
  }
  if (e.sweep_samples > 0)
    check_sweep_expectations(c, check_sweep(c, o, c.verify.method, e.sweep_samples, c.verify.seed),
                             row);
  if (e.holdout_samples > 0)
    check_holdout(c, check_sweep(c, o, "sobol", e.holdout_samples, e.holdout_seed), row);
  return result;
}

}  // namespace vsfc
