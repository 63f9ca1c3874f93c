// `vsfc verify CASE`, `vsfc merge`, `vsfc check CASE...`.
#include <fmt/format.h>
#include <fmt/ranges.h>
#include <sys/stat.h>

#include <filesystem>

#include "commands.hpp"
#include "default_case.hpp"
#include "vsfc/io/case.hpp"
#include "vsfc/io/flags.hpp"
#include "vsfc/util/interrupt.hpp"
#include "vsfc/util/output.hpp"
#include "vsfc/verify/check.hpp"
#include "vsfc/verify/verify.hpp"

namespace vsfc::cli {

namespace {

struct VerifyOptions {
  std::string file;
  FlagText samples, seed, jobs, shard, search_evals;
  std::string method;
  std::string csv, report, plot, resume;
  bool certify = false;
  std::vector<std::string> sets;
};

std::string replay_prefix(const Case& c, const std::vector<std::string>& sets) {
  std::string cmd = "vsfc simulate " + (c.file.empty() ? std::string() : c.file);
  for (const auto& s : sets) cmd += " --set '" + s + "'";
  return cmd;
}

/// Where an interrupted sweep keeps its completed rows: next to -o (a file), else in the working
/// directory, named after the configuration (and the shard).
std::string partial_path(const VerifyOptions& o, const std::string& config, long k, long n) {
  if (!o.csv.empty()) {
    struct stat st {};
    if (::stat(o.csv.c_str(), &st) != 0 || S_ISREG(st.st_mode)) return o.csv + ".partial";
  }
  return fmt::format("vsfc-verify-{}{}.partial.csv", config.substr(0, 12),
                     n > 1 ? fmt::format("-shard-{}-of-{}", k, n) : "");
}

int run_verify(const VerifyOptions& o) {
  const Case c = o.file.empty() ? load_case_text(kDefaultCaseText, kDefaultCaseName, o.sets)
                                : load_case(o.file, o.sets);
  // Every flag obeys the range of the case key it overrides.
  SweepOptions so;
  so.samples = o.samples.given ? flag_integer("--samples", o.samples.text, "verify.samples")
                               : c.verify.samples;
  so.method = o.method.empty() ? c.verify.method : o.method;
  if (const std::string why = so.invalid(); !why.empty()) throw InputError(why);
  so.seed = static_cast<uint64_t>(o.seed.given ? flag_integer("--seed", o.seed.text, "verify.seed")
                                               : c.verify.seed);
  so.jobs = jobs_flag(o.jobs);
  if (o.shard.given)
    parse_shard(o.shard.text, static_cast<long>(case_key_range("verify.samples").max), so.shard_k,
                so.shard_n);
  // The search's budget obeys optimize.search_evals, the range of the same search in a re-check.
  so.search_evals = o.search_evals.given
                        ? static_cast<int>(flag_integer("--search-evals", o.search_evals.text,
                                                        "optimize.search_evals"))
                        : (so.shard_n > 1 ? 0 : 30);
  if (!o.plot.empty() && o.csv.empty())
    throw InputError(
        fmt::format("--plot {}: the map is drawn from the sample CSV; give -o too", o.plot));
  check_distinct_paths(
      {{"CASE", o.file}, {"--resume", o.resume}, {"robot.urdf", c.robot.urdf}},
      {{"-o", o.csv},
       // A resume reads and rewrites its own partial file.
       {"-o (kept if interrupted)", o.csv.empty() || !o.resume.empty() ? "" : o.csv + ".partial"},
       {"--report", o.report},
       {"--plot", o.plot.empty() ? "" : o.plot + "-map.svg"}});
  so.csv_path = o.csv;
  so.certify = o.certify;
  so.replay_prefix = replay_prefix(c, o.sets);
  so.resume_path = o.resume;
  const std::string config = sweep_config_hash(c, so.method, so.seed, so.samples, so.certify);
  so.partial_path = partial_path(o, config, so.shard_k, so.shard_n);
  StopOnSignal signals;
  so.stop = [] { return StopOnSignal::requested(); };
  SweepReport r = run_sweep(c, so);
  if (r.interrupted) {
    // Nothing is written as if complete: -o and --report keep their previous content.
    fmt::print(
        "vsfc verify: stopped by {}: {} of {} samples done{}; kept in {}\n"
        "  -o and --report were not written. To finish (it skips the samples in that file and "
        "gives the CSV and report of an uninterrupted run):\n  {}\n",
        StopOnSignal::signal_name(), r.completed, r.planned,
        r.search_interrupted ? " (the worst-case search did not finish)" : "", r.partial_path,
        invocation_with("--resume", r.partial_path));
    return StopOnSignal::exit_status();
  }
  if (r.resumed > 0)
    fmt::print("resumed: {} of the {} samples from {}\n", r.resumed, r.planned, o.resume);
  fmt::print("{}", r.text());
  if (!o.report.empty()) write_file_atomic(o.report, report_json(r));
  if (!o.plot.empty() && write_sweep_map(o.plot, o.csv)) fmt::print("wrote {}-map.svg\n", o.plot);
  // 4: the certificate was asked for and does not apply (the sweep itself passed).
  if (r.samples > 0 && r.failed == 0 && !r.search_failed && r.contradicted == 0 && r.certificate &&
      !r.certificate->applies)
    return kExitNotApplicable;
  return r.ok() ? 0 : 1;
}

struct MergeOptions {
  std::vector<std::string> shards;
  std::string csv, report;
};

struct CheckFlags {
  std::vector<std::string> files;
  FlagText jobs;
  std::vector<std::string> sets;
};

int run_check(const CheckFlags& f) {
  CheckOptions o;
  o.jobs = jobs_flag(f.jobs);
  bool all = true;
  std::vector<std::string> refused;  // cases whose input is bad: named, the others still run
  size_t unchecked = 0;
  fmt::print("{}\n", check_header_text());
  for (const auto& file : f.files) {
    const std::string name = std::filesystem::path(file).filename().string();
    try {
      const Case c = load_case(file, f.sets);
      if (!std::filesystem::is_regular_file(file))
        throw InputError(fmt::format("{}: not a regular file", file));
      o.on_verdict = [&](const ExpectationVerdict& v) { fmt::print("{}\n", v.text(name)); };
      const CheckResult r = check_expectations(c, o);
      all = r.pass() && all;
      // Said, not silently passed: a case without expectations gates nothing.
      if (r.verdicts.empty()) {
        fmt::print("{}  no [expect] section: nothing checked\n", name);
        ++unchecked;
      }
    } catch (const InputError& e) {
      const std::string what = e.what();
      // Every message names the case; one that came from deeper code gets the file in front.
      fmt::print("{}  ERROR  {}\n", name,
                 what.rfind(file, 0) == 0 ? what : fmt::format("{}: {}", file, what));
      refused.push_back(file);
    }
  }
  // The last line: the verdict of the cases checked, what was not checked and why.
  std::string last = check_verdict_text(all);
  if (unchecked)
    last += fmt::format(" ({} of {} cases have no [expect] section)", unchecked, f.files.size());
  if (!refused.empty())
    last += fmt::format("; {} could not be checked (ERROR above)", refused.size());
  fmt::print("{}\n", last);
  if (!refused.empty())
    throw InputError(fmt::format(
        "check: {} of {} case{} could not be checked (bad input, listed "
        "above with the cause): {}",
        refused.size(), f.files.size(), f.files.size() == 1 ? "" : "s", fmt::join(refused, ", ")));
  return all ? 0 : 1;
}

}  // namespace

void setup_verify(CLI::App& app, Runner& run) {
  auto o = std::make_shared<VerifyOptions>();
  CLI::App* v = app.add_subcommand(
      "verify",
      "Sweep the environment box: the spec, condition (22) under (18), (22'), Filippov "
      "existence, Sarpturk; --certify proves the sampled loop over the box");
  v->add_option("CASE", o->file, "Case file (.toml); default: the embedded paper Fig. 4 case");
  add_flag_text(*v, "--samples", o->samples,
                "Number of samples, 1 to 1e7 (the range of verify.samples; default: "
                "verify.samples)");
  v->add_option("--method", o->method,
                "grid | lhs | sobol | corners | random (default: verify.method)");
  add_flag_text(*v, "--seed", o->seed,
                "Seed of lhs, random and sobol, >= 0 (default: verify.seed)");
  add_flag_text(*v, "--jobs", o->jobs, "Threads, 0 to 1024 (default 0: all cores)");
  add_flag_text(*v, "--shard", o->shard,
                "K/N, 1 <= K <= N: compute only the samples with index % N == K - 1");
  v->add_option("-o,--samples-csv", o->csv,
                "Per-sample CSV (streamed; written when the sweep is complete)");
  v->add_option("--report", o->report, "Report JSON");
  v->add_option("--plot", o->plot, "PREFIX-map.svg: pass/fail over K_e x D_e (needs -o)");
  v->add_flag("--certify", o->certify,
              "Certify the sampled loop over the box (exit 4 if the case breaks its assumptions)");
  add_flag_text(*v, "--search-evals", o->search_evals,
                "Simulations of the NLopt worst-case search after the sweep, 0 to 100000 "
                "(default 30; 0 with --shard)");
  v->add_option("--resume", o->resume,
                "FILE: the partial file of an interrupted run (SIGINT/SIGTERM stop a sweep with "
                "exit status 130/143 and name it), or a finished CSV of the same configuration: "
                "its samples are not run again, the result is the uninterrupted run's");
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
      if (m->csv.empty()) throw InputError("-o '': the merged CSV needs a file name");
      std::vector<NamedPath> in;
      for (const auto& s : m->shards) in.push_back({"SHARDS", s});
      check_distinct_paths(in, {{"-o", m->csv}, {"--report", m->report}});
      const SweepReport r = merge_shards(m->shards, m->csv);
      if (!m->report.empty()) write_file_atomic(m->report, report_json(r));
      fmt::print("merged {} shard files: {}\n", m->shards.size(), r.brief());
      return r.ok() ? 0 : 1;
    };
  });

  auto k = std::make_shared<CheckFlags>();
  CLI::App* ck = app.add_subcommand(
      "check",
      "Check each case's [expect] section; exit 1 if any fails, 2 if a case cannot run (the others "
      "are still checked); cases without [expect] are listed as unchecked");
  ck->add_option("CASES", k->files, "Case files")->required();
  add_flag_text(*ck, "--jobs", k->jobs, "Threads for sweeps, 0 to 1024 (default 0: all cores)");
  add_set_option(*ck, k->sets);
  ck->callback([&run, k] { run = [k] { return run_check(*k); }; });
}

}  // namespace vsfc::cli
