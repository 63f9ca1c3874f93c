// The text and the map of a sweep: what `vsfc verify` prints and draws.
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <sstream>

#include "vsfc/util/output.hpp"
#include "vsfc/util/svg.hpp"
#include "vsfc/verify/verify.hpp"

namespace vsfc {

namespace {

std::string value_text(double v, const char* unit) {
  if (std::isinf(v)) return v > 0 ? "never" : "-inf";
  if (std::isnan(v)) return "-";
  return fmt::format("{:.4g} {}", v, unit);
}

template <class... Args>
void add(std::string& out, fmt::format_string<Args...> f, Args&&... args) {
  fmt::format_to(std::back_inserter(out), f, std::forward<Args>(args)...);
}

}  // namespace

std::string Certificate::text() const {
  std::string out;
  if (!applies) {
    out +=
        "certificate: DOES NOT APPLY to this case (nothing is proven; the sweep is the "
        "evidence):\n";
    for (const auto& w : not_applicable) add(out, "  - {}\n", w);
    return out;
  }
  add(out, "certificate of the sampled loop: {}\n",
      certified ? "CERTIFIED (every statement proven)" : "NOT CERTIFIED");
  add(out, "  {:<26} {:>16} {:>14}  {:<10} {}\n", "statement", "bound", "spec limit", "proven",
      "worst at (K_e N/m, D_e N s/m)");
  for (const auto& st : statements)
    add(out, "  {:<26} {:>16} {:>14}  {:<10} ({:.6g}, {:.6g})  {}\n", st.name,
        value_text(st.bound, st.unit.c_str()), value_text(st.limit, st.unit.c_str()),
        st.proven ? "yes" : "NO", st.at_Ke, st.at_De, st.text);
  add(out, "  task-space mass along the normal {:.4g} kg; |w| <= u0 = {:.4g} N\n", task_mass_kg,
      w_bound_N);
  out += "  assumed:\n";
  for (const auto& a : assumptions) add(out, "  - {}\n", a);
  return out;
}

std::string SweepReport::brief() const {
  return fmt::format("{} samples, {} passed, {} failed", samples, passed, failed);
}

std::string SweepReport::text() const {
  const char* names[4] = {"(22) under (18)*", "generalised (22')**", "Filippov existence**",
                          "Sarpturk (sampled)"};
  const char* units[4] = {"N/s", "N/s", "N", "N"};
  std::string out;
  // What was sampled, then per condition and per spec item: failures, worst value, replay.
  add(out, "sampled: {} samples ({} method, seed {}); {} passed, {} failed\n", samples, method,
      seed, passed, failed);
  add(out, "  {:<24} {:>8} {:>22} {:>10}  {}\n", "condition", "failed", "smallest margin",
      "at sample", "replay of that sample");
  for (int i = 0; i < 4; ++i) {
    const auto& st = condition_stats[static_cast<size_t>(i)];
    if (i == 2 && !filippov_evaluated) {
      add(out, "  {:<24} {:>8} {:>22}\n", names[i], "-", "not evaluated");
      continue;
    }
    add(out, "  {:<24} {:>8} {:>22} {:>10}  {}\n", names[i], st.failed,
        value_text(st.worst, units[i]), st.worst_index,
        st.worst_index == -1 ? "" : replay(st.worst_values));
  }
  add(out, "  {:<24} {:>8} {:>22} {:>10}\n", "spec item", "failed", "worst (limit)", "at sample");
  for (int i = 0; i < kSpecItems; ++i) {
    const auto& st = spec_stats[static_cast<size_t>(i)];
    add(out, "  {:<24} {:>8} {:>22} {:>10}  {}\n", kSpecNames[i], st.failed,
        fmt::format("{} ({})", value_text(st.worst, kSpecUnits[i]),
                    value_text(spec_limits[static_cast<size_t>(i)], kSpecUnits[i])),
        st.worst_index, st.failed && st.worst_index != -1 ? replay(st.worst_values) : "");
  }
  add(out,
      "  * the paper's own design (K_s from (18) for the nominal environment): reported, it does "
      "not decide pass or fail; (22) in the paper's convention (u0_paper = K_i K_v u0): smallest "
      "margin {:.4g} m/s^2; the K_s that (18) implies: {:.4g}\n",
      paper_margin_paper_units, Ks18);
  add(out,
      "  ** (22), (22') and Filippov's existence test are continuous-time conditions (an ideal "
      "sliding mode, which a sampled loop does not have), evaluated at the sampled trajectory's "
      "states; reported, they do not decide; (18), (22) and (22') use {}{}\n",
      stiffness_seen,
      !filippov_evaluated
          ? "; Filippov's test needs the torque loop's analysis model and is not evaluated for a "
            "joint-position interface"
          : "");
  // The evidence against the verdict: contradictions, the worst sample, the search's point.
  if (contradicted)
    add(out, "  CONTRADICTION: {} sample(s) violate a certified bound; first: {}\n", contradicted,
        first_contradiction);
  if (worst) {
    std::string p;
    for (size_t j = 0; j < box_names.size(); ++j)
      add(p, "{}{} = {:.6g}", j ? ", " : "", box_names[j], worst->values[j]);
    add(out, "  worst sample #{}: {} (normalised margin {:.4g})\n  replay: {}\n", worst->index, p,
        normalised_margin(*worst), worst_command);
  }
  if (search_best)
    add(out, "  worst-case search ({} simulations; {}): normalised margin {:.4g} at [{}]{}\n",
        search_evaluations, search_result, normalised_margin(*search_best),
        fmt::join(search_best->values, ", "),
        search_failed ? fmt::format(" -- FAILS (counted as a failure)\n  replay: {}",
                                    replay(search_best->values))
                      : "");
  if (certificate) out += certificate->text();
  add(out, "verdict: {}\n", ok() ? "PASS" : "FAIL");
  return out;
}

bool write_sweep_map(const std::string& prefix, const std::string& csv) {
  // Pass/fail over K_e x D_e and the normalised margin against K_e, read back from the sample CSV
  // by column name.
  std::ifstream in(csv);
  std::string line;
  while (std::getline(in, line) && line.rfind("#", 0) == 0) {
  }  // comment lines; `line` now holds the column header
  std::vector<std::string> cols;
  {
    std::stringstream hs(line);
    std::string c;
    while (std::getline(hs, c, ',')) cols.push_back(c);
  }
  auto col = [&](const std::string& name) {
    return static_cast<size_t>(std::find(cols.begin(), cols.end(), name) - cols.begin());
  };
  const size_t iKe = col("environment.stiffness_N_per_m"),
               iDe = col("environment.damping_N_s_per_m"), iPass = col("pass"),
               iNorm = col("normalised_margin");
  if (iKe >= cols.size() || iDe >= cols.size()) return false;  // no K_e x D_e plane in the box
  svg::Series pass{"pass", {}, {}, "#2ca02c"}, fail{"fail", {}, {}, "#d62728"};
  svg::Series mpass{"pass", {}, {}, "#2ca02c"}, mfail{"fail", {}, {}, "#d62728"};
  pass.points = fail.points = mpass.points = mfail.points = true;
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    std::string v;
    while (std::getline(ss, v, ',')) f.push_back(v);
    if (f.size() < cols.size() - 1) continue;
    const double Ke = std::strtod(f[iKe].c_str(), nullptr),
                 De = std::strtod(f[iDe].c_str(), nullptr);
    const double m = std::strtod(f[iNorm].c_str(), nullptr);
    const bool ok = f[iPass] == "1";
    (ok ? pass : fail).x.push_back(Ke);
    (ok ? pass : fail).y.push_back(De);
    (ok ? mpass : mfail).x.push_back(Ke);
    (ok ? mpass : mfail).y.push_back(m);
  }
  svg::Chart c;
  c.title = "vsfc verify: pass/fail over the environment box (sampled, not proven)";
  c.x_label = "normal stiffness K_e [N/m]";
  c.y_label = "normal damping D_e [N s/m]";
  c.series = {pass, fail};
  svg::Chart mc;
  mc.title = "Smallest normalised margin of condition 4 and the spec (< 0: the sample fails)";
  mc.x_label = "normal stiffness K_e [N/m]";
  mc.y_label = "normalised margin [1]";
  mc.series = {mpass, mfail};
  mc.band = std::make_pair(-1e-12, 1e-12);
  mc.band_label = "zero";
  write_file_atomic(prefix + "-map.svg", svg::render({c, mc}, 960, 440));
  return true;
}

}  // namespace vsfc
