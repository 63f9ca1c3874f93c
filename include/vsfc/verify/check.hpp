#pragma once
// `vsfc check`: a case's [expect] section, each expectation decided by a simulation, the
// certificate or a sweep of the case (docs/case-file.md, [expect]).
#include <functional>
#include <string>
#include <vector>

#include "vsfc/case/case.hpp"

namespace vsfc {

/// One expectation's verdict, as a row of the check table.
struct ExpectationVerdict {
  std::string key;       ///< the [expect] key that asks for it, e.g. expect.settling_time_s_max
  std::string what;      ///< e.g. "settling_time_s <="
  std::string limit;     ///< the expected value with its unit, e.g. "0.3 s"
  std::string measured;  ///< what the case gives, with its unit ("never": it does not settle)
  bool pass = false;
  /// The table row (no line end), the case named by `case_name`.
  std::string text(const std::string& case_name) const;
};

struct CheckOptions {
  int jobs = 0;  ///< threads of the sweeps; 0: all cores
  /// Called with each verdict as soon as it is decided (a sweep takes a while); may be empty.
  std::function<void(const ExpectationVerdict&)> on_verdict;
};

struct CheckResult {
  std::string case_name;                     ///< the case file's name without its folder
  std::vector<ExpectationVerdict> verdicts;  ///< in table order
  bool pass() const;                         ///< every expectation holds
  /// The table of this case: the header, a row per expectation, then "all expectations hold" or
  /// "some expectations FAIL".
  std::string text() const;
};

/// The check table's column header (no line end).
std::string check_header_text();
/// The last line of a check (no line end): "all expectations hold" or "some expectations FAIL".
std::string check_verdict_text(bool all_pass);

/// Decides every expectation of the case's [expect] section, in table order: the simulate
/// expectations (one simulation long enough for the spec), the certificate, the sweep
/// (expect.sweep_samples, the case's [verify] method and seed) and the hold-out sweep (Sobol,
/// expect.holdout_seed). Throws InputError for a case verify cannot judge.
CheckResult check_expectations(const Case& c, const CheckOptions& o = {});

}  // namespace vsfc
