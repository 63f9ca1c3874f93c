// `vsfc verify CASE`, `vsfc merge`, `vsfc check CASE...`.
#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "commands.hpp"
#include "default_case.hpp"
#include "vsfc/io/case.hpp"
#include "vsfc/io/output.hpp"
#include "vsfc/io/svg.hpp"
#include "vsfc/verify/verify.hpp"

namespace vsfc::cli {

namespace {

struct VerifyOptions {
  std::string file;
  long samples = -1;
  std::string method;
  long seed = -1;
  int jobs = 0;
  std::string shard;
  std::string csv, report, plot;
  bool certify = false;
  int search_evals = -1;
  std::vector<std::string> sets;
};

void parse_shard(const std::string& s, long& k, long& n) {
  const size_t slash = s.find('/');
  try {
    if (slash == std::string::npos) throw std::invalid_argument("no slash");
    k = std::stol(s.substr(0, slash));
    n = std::stol(s.substr(slash + 1));
  } catch (const std::exception&) {
    throw InputError(fmt::format("--shard {}: expected K/N, e.g. 2/8", s));
  }
  if (n < 1 || k < 1 || k > n)
    throw InputError(fmt::format("--shard {}: K must be in 1..N and N >= 1", s));
}

std::string replay_prefix(const Case& c, const std::vector<std::string>& sets) {
  std::string cmd = "vsfc simulate " + (c.file.empty() ? std::string() : c.file);
  for (const auto& s : sets) cmd += " --set '" + s + "'";
  return cmd;
}

void print_report(const SweepReport& r, const VerifyBox& box) {
  const char* names[4] = {"(22) under (18)*", "generalised (22')", "Filippov existence",
                          "Sarpturk (sampled)"};
  const char* units[4] = {"N/s", "N/s", "N", "N"};
  fmt::print("sampled: {} samples ({} method, seed {}); {} passed, {} failed\n", r.samples,
             r.method, r.seed, r.passed, r.failed);
  for (int i = 0; i < 4; ++i) {
    const auto& k = r.conditions[static_cast<size_t>(i)];
    fmt::print("  {:<22} {:<34} smallest margin {:.4g} {}\n", names[i],
               k.holds ? "holds at every sample" : "FAILS at some sample", k.min_margin, units[i]);
  }
  fmt::print(
      "  * the paper's own design (K_s from (18) for the nominal environment): reported, it does "
      "not decide pass or fail\n");
  fmt::print(
      "  (22) in the paper's convention (u0_paper = K_i K_v u0): smallest margin {:.4g} m/s^2; "
      "the K_s that (18) implies for the nominal environment: {:.4g}\n",
      r.paper_margin_paper_units, r.Ks18);
  if (r.worst) {
    std::string p;
    for (int j = 0; j < box.dims(); ++j)
      p += fmt::format("{}{} = {:.6g}", j ? ", " : "", box.names[static_cast<size_t>(j)],
                       r.worst->values[static_cast<size_t>(j)]);
    fmt::print("  worst sample #{}: {} (normalised margin {:.4g})\n  replay: {}\n", r.worst->index,
               p, normalised_margin(*r.worst), r.worst_command);
  }
  if (r.search_best)
    fmt::print("  worst-case search ({} simulations; {}): normalised margin {:.4g} at [{}]\n",
               r.search_evaluations, r.search_result, normalised_margin(*r.search_best),
               fmt::join(r.search_best->values, ", "));
  if (r.certificate) {
    const Certificate& c = *r.certificate;
    if (c.certified)
      fmt::print(
          "proven: condition (22') holds over the whole box (certified; smallest margin {:.4g} N/s "
          "at D_e = {} N s/m, K_e = {} N/m)\n  {}\n",
          c.min_margin, c.worst_De, c.worst_Ke, c.assumptions);
    else {
      fmt::print(
          "NOT certified: condition (22') fails at D_e = {} N s/m, K_e = {} N/m (margin {:.4g} "
          "N/s)\n",
          c.worst_De, c.worst_Ke, c.min_margin);
      if (c.counterexample)
        fmt::print(
            "  counterexample box: D_e in [{:.6g}, {:.6g}] N s/m, K_e in [{:.6g}, {:.6g}] N/m "
            "fails "
            "everywhere\n",
            (*c.counterexample)[0], (*c.counterexample)[1], (*c.counterexample)[2],
            (*c.counterexample)[3]);
      fmt::print("  {}\n", c.assumptions);
    }
  }
}

void write_map(const std::string& prefix, const std::string& csv) {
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
               iSNs = col("scale_N_s"), iSN = col("scale_N"), iBand = col("band_predicted_N");
  const size_t iM[4] = {col("paper_22_under_18_min_margin"), col("generalised_22_min_margin"),
                        col("filippov_existence_min_margin"), col("sarpturk_sampled_min_margin")};
  if (iKe >= cols.size() || iDe >= cols.size()) return;  // the box has no K_e x D_e plane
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
    const double scale[4] = {std::strtod(f[iSNs].c_str(), nullptr),
                             std::strtod(f[iSNs].c_str(), nullptr),
                             std::strtod(f[iSN].c_str(), nullptr),
                             std::max(1e-9, std::strtod(f[iBand].c_str(), nullptr))};
    double m = 1e300;
    for (int k = 0; k < 4; ++k) m = std::min(m, std::strtod(f[iM[k]].c_str(), nullptr) / scale[k]);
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
  mc.title = "Smallest normalised margin of the four conditions (< 0: a condition fails)";
  mc.x_label = "normal stiffness K_e [N/m]";
  mc.y_label = "normalised margin [1]";
  mc.series = {mpass, mfail};
  mc.band = std::make_pair(-1e-12, 1e-12);
  mc.band_label = "zero";
  write_file_atomic(prefix + "-map.svg", svg::render({c, mc}, 960, 440));
  fmt::print("wrote {}-map.svg\n", prefix);
}

int run_verify(const VerifyOptions& o) {
  const Case c = o.file.empty() ? load_case_text(kDefaultCaseText, kDefaultCaseName, o.sets)
                                : load_case(o.file, o.sets);
  SweepOptions so;
  so.samples = o.samples > 0 ? o.samples : c.verify.samples;
  if (o.samples == 0) throw InputError("--samples 0: at least one sample is needed");
  so.method = o.method.empty() ? c.verify.method : o.method;
  const std::vector<std::string> methods = {"grid", "lhs", "sobol", "corners", "random"};
  if (std::find(methods.begin(), methods.end(), so.method) == methods.end())
    throw InputError(
        fmt::format("--method {}: allowed grid, lhs, sobol, corners, random", so.method));
  so.seed = static_cast<uint64_t>(o.seed >= 0 ? o.seed : c.verify.seed);
  so.jobs = o.jobs;
  if (!o.shard.empty()) parse_shard(o.shard, so.shard_k, so.shard_n);
  so.csv_path = o.csv;
  so.certify = o.certify;
  so.replay_prefix = replay_prefix(c, o.sets);
  const VerifyBox box = verify_box(c);
  SweepReport r = run_sweep(c, so);
  const int evals = o.search_evals >= 0 ? o.search_evals : (so.shard_n > 1 ? 0 : 30);
  if (evals > 0 && r.worst) search_worst_case(c, r.worst->values, evals, r);
  print_report(r, box);
  if (!o.report.empty()) write_file_atomic(o.report, report_json(r));
  if (!o.plot.empty() && !o.csv.empty()) write_map(o.plot, o.csv);
  const bool ok = r.failed == 0 && (!r.certificate || r.certificate->certified);
  return ok ? 0 : 1;
}

struct MergeOptions {
  std::vector<std::string> shards;
  std::string csv, report;
};

struct CheckOptions {
  std::vector<std::string> files;
  int jobs = 0;
  std::vector<std::string> sets;
};

int run_check(const CheckOptions& o) {
  bool all = true;
  fmt::print("{:<34} {:<28} {:>14} {:>14}  {}\n", "case", "expectation", "limit", "measured",
             "result");
  for (const auto& file : o.files) {
    const Case c = load_case(file, o.sets);
    const ExpectConfig& e = c.expect;
    auto row = [&](const char* what, const std::string& limit, const std::string& measured,
                   bool pass) {
      fmt::print("{:<34} {:<28} {:>14} {:>14}  {}\n",
                 std::filesystem::path(file).filename().string(), what, limit, measured,
                 pass ? "pass" : "FAIL");
      all = all && pass;
    };
    const bool needs_sim =
        std::isfinite(e.settling_time_s_max) || std::isfinite(e.overshoot_pct_max) ||
        std::isfinite(e.chatter_pp_N_max) || std::isfinite(e.steady_state_error_N_max);
    if (needs_sim) {
      const Summary s = simulate(c).summary;
      if (std::isfinite(e.settling_time_s_max))
        row("settling_time_s <=", fmt::format("{} s", e.settling_time_s_max),
            s.settling_time_s ? fmt::format("{:.3f} s", *s.settling_time_s) : "never",
            s.settling_time_s && *s.settling_time_s <= e.settling_time_s_max);
      if (std::isfinite(e.overshoot_pct_max))
        row("overshoot_pct <=", fmt::format("{} %", e.overshoot_pct_max),
            fmt::format("{:.2f} %", s.overshoot_pct), s.overshoot_pct <= e.overshoot_pct_max);
      if (std::isfinite(e.chatter_pp_N_max))
        row("chatter_pp_N <=", fmt::format("{} N", e.chatter_pp_N_max),
            fmt::format("{:.4f} N", s.chatter_pp_N), s.chatter_pp_N <= e.chatter_pp_N_max);
      if (std::isfinite(e.steady_state_error_N_max))
        row("|steady_state_error_N| <=", fmt::format("{} N", e.steady_state_error_N_max),
            fmt::format("{:.4f} N", std::abs(s.steady_state_error_N)),
            std::abs(s.steady_state_error_N) <= e.steady_state_error_N_max);
    }
    if (e.certified) {
      const Certificate cert = certify(c);
      row("certified ==", *e.certified ? "true" : "false", cert.certified ? "true" : "false",
          cert.certified == *e.certified);
    }
    if (e.sweep_samples > 0) {
      SweepOptions so;
      so.samples = e.sweep_samples;
      so.method = c.verify.method;
      so.seed = static_cast<uint64_t>(c.verify.seed);
      so.jobs = o.jobs;
      so.progress = false;
      const SweepReport r = run_sweep(c, so);
      const double frac =
          r.samples ? static_cast<double>(r.passed) / static_cast<double>(r.samples) : 0.0;
      row("sweep pass fraction >=", fmt::format("{}", e.pass_fraction_min),
          fmt::format("{}/{}", r.passed, r.samples), frac >= e.pass_fraction_min);
      if (std::isfinite(e.sweep_settling_time_s_max))
        row("sweep worst settling <=", fmt::format("{} s", e.sweep_settling_time_s_max),
            r.worst_settling_s ? fmt::format("{:.3f} s", *r.worst_settling_s) : "never",
            r.worst_settling_s && *r.worst_settling_s <= e.sweep_settling_time_s_max);
      if (std::isfinite(e.sweep_overshoot_pct_max))
        row("sweep worst overshoot <=", fmt::format("{} %", e.sweep_overshoot_pct_max),
            fmt::format("{:.2f} %", r.worst_overshoot_pct),
            r.worst_overshoot_pct <= e.sweep_overshoot_pct_max);
    }
  }
  fmt::print("{}\n", all ? "all expectations hold" : "some expectations FAIL");
  return all ? 0 : 1;
}

}  // namespace

void setup_verify(CLI::App& app, Runner& run) {
  auto o = std::make_shared<VerifyOptions>();
  CLI::App* v = app.add_subcommand(
      "verify",
      "Sweep the environment box: condition (22) under (18), (22'), Filippov existence, "
      "Sarpturk; --certify proves (22') over the box");
  v->add_option("CASE", o->file, "Case file (.toml); default: the embedded paper Fig. 4 case");
  v->add_option("--samples", o->samples, "Number of samples (default: verify.samples)");
  v->add_option("--method", o->method,
                "grid | lhs | sobol | corners | random (default: verify.method)");
  v->add_option("--seed", o->seed, "Seed of lhs and random (default: verify.seed)");
  v->add_option("--jobs", o->jobs, "Threads (default: all cores)");
  v->add_option("--shard", o->shard, "K/N: compute only the samples with index % N == K - 1");
  v->add_option("-o,--samples-csv", o->csv, "Per-sample CSV (streamed)");
  v->add_option("--report", o->report, "Report JSON");
  v->add_option("--plot", o->plot, "PREFIX-map.svg: pass/fail over K_e x D_e (needs -o)");
  v->add_flag("--certify", o->certify, "Prove condition (22') over the whole box");
  v->add_option(
      "--search-evals", o->search_evals,
      "Simulations of the NLopt worst-case search after the sweep (default 30; 0 with --shard)");
  add_set_option(*v, o->sets);
  v->callback([&run, o] { run = [o] { return run_verify(*o); }; });

  auto m = std::make_shared<MergeOptions>();
  CLI::App* mg =
      app.add_subcommand("merge", "Join the CSVs of sharded verify runs into one CSV and report");
  mg->add_option("SHARDS", m->shards, "Shard CSVs written by vsfc verify --shard K/N -o ...")
      ->required();
  mg->add_option("-o,--samples-csv", m->csv, "Merged CSV")->required();
  mg->add_option("--report", m->report, "Merged report JSON");
  mg->callback([&run, m] {
    run = [m] {
      const SweepReport r = merge_shards(m->shards, m->csv);
      if (!m->report.empty()) write_file_atomic(m->report, report_json(r));
      fmt::print("merged {} shard files: {} samples, {} passed, {} failed\n", m->shards.size(),
                 r.samples, r.passed, r.failed);
      return r.failed == 0 ? 0 : 1;
    };
  });

  auto k = std::make_shared<CheckOptions>();
  CLI::App* ck =
      app.add_subcommand("check", "Check each case's [expect] section; exit 1 if any fails");
  ck->add_option("CASES", k->files, "Case files")->required();
  ck->add_option("--jobs", k->jobs, "Threads for sweeps (default: all cores)");
  add_set_option(*ck, k->sets);
  ck->callback([&run, k] { run = [k] { return run_check(*k); }; });
}

}  // namespace vsfc::cli
