// `vsfc optimize CASE`: robust gain tuning (docs/optimize.md).
#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>

#include "commands.hpp"
#include "default_case.hpp"
#include "vsfc/io/case.hpp"
#include "vsfc/io/flags.hpp"
#include "vsfc/optimize/tune.hpp"
#include "vsfc/util/errors.hpp"
#include "vsfc/util/interrupt.hpp"
#include "vsfc/util/output.hpp"

namespace vsfc::cli {

namespace {

struct OptimizeOptions {
  std::string file, algorithm, local, out, history, plot;
  FlagText max_evals, seed, max_time, jobs;
  bool quiet = false;
  std::vector<std::string> sets;
};

int run_optimize(const OptimizeOptions& o) {
  Case c = o.file.empty() ? load_case_text(kDefaultCaseText, kDefaultCaseName, o.sets)
                          : load_case(o.file, o.sets);
  if (!o.algorithm.empty()) c.optimize.algorithm = o.algorithm;
  if (!o.local.empty()) c.optimize.local = o.local;
  auto check_choice = [](const std::string& opt, const std::string& v,
                         std::initializer_list<const char*> allowed) {
    for (const char* a : allowed)
      if (v == a) return;
    throw InputError(fmt::format("{} {}: allowed: {}", opt, v, fmt::join(allowed, ", ")));
  };
  check_choice("--algorithm", c.optimize.algorithm, {"direct_l", "crs2", "isres", "none"});
  check_choice("--local", c.optimize.local, {"sbplx", "neldermead", "cobyla", "bobyqa", "none"});
  // Every flag obeys the range of the [optimize] key it overrides.
  if (o.max_evals.given)
    c.optimize.max_evals = flag_integer("--max-evals", o.max_evals.text, "optimize.max_evals");
  if (o.seed.given) c.optimize.seed = flag_integer("--seed", o.seed.text, "optimize.seed");
  if (o.max_time.given)
    c.optimize.max_time_s = flag_number("--max-time", o.max_time.text, "optimize.max_time_s");
  if (c.optimize.algorithm == "none" && c.optimize.local == "none")
    throw InputError("--algorithm none with --local none: nothing to run");
  TuneOptions to;
  to.jobs = jobs_flag(o.jobs);
  check_distinct_paths(
      {{"CASE", o.file}, {"robot.urdf", c.robot.urdf}},
      {{"-o", o.out},
       {"-o (interrupted)",
        o.out.empty()
            ? ""
            : std::filesystem::path(o.out).replace_extension(".interrupted.toml").string()},
       {"--history", o.history},
       {"--plot", o.plot.empty() ? "" : o.plot + "-convergence.svg"},
       {"--plot", o.plot.empty() ? "" : o.plot + "-transients.svg"},
       {"--plot", o.plot.empty() ? "" : o.plot + "-tradeoff.svg"}});
  TuningRun run = plan_tuning(c);
  StopOnSignal signals;
  to.stop = [] { return StopOnSignal::requested(); };
  to.log = [](const std::string& text) { fmt::print("{}", text); };
  if (!o.quiet) {
    const bool tty = ::isatty(2);
    to.progress = [tty](const Evaluation& e, const Evaluation* best, long b) {
      const std::string bs =
          best ? fmt::format("best feasible {:.4f} s", best->objective) : "no feasible point yet";
      if (tty)
        fmt::print(stderr, "\r  optimize: {:>4}/{} [{:<6}] this {:.4f} s{}; {}    ", e.index + 1, b,
                   e.stage, e.objective, e.feasible ? "" : ", infeasible", bs);
      else if ((e.index + 1) % std::max(1L, b / 10) == 0 || e.index + 1 == b)
        fmt::print(stderr, "  optimize: {}/{} evaluations ({}); {}\n", e.index + 1, b, e.stage, bs);
    };
    if (tty) to.round_done = [] { fmt::print(stderr, "\n"); };
  }
  tune_case(c, run, to);
  const TuningFiles files{o.out, o.history, o.plot};
  if (run.interrupted()) {
    finish_interrupted_tuning(c, run, files, StopOnSignal::signal_name(), to.log);
    return StopOnSignal::exit_status();
  }
  return finish_tuning(c, run, files, to.log) ? kExitOk : kExitCheckFailed;
}

}  // namespace

void setup_optimize(CLI::App& app, Runner& run) {
  auto o = std::make_shared<OptimizeOptions>();
  CLI::App* s = app.add_subcommand(
      "optimize",
      "Tune the [optimize] variables for the fastest worst-case settling over the environment "
      "box while staying verified (NLopt)");
  s->add_option("CASE", o->file, "Case file (.toml); default: the embedded paper Fig. 4 case");
  s->add_option("--algorithm", o->algorithm,
                "Global stage: direct_l | crs2 | isres | none (default: optimize.algorithm)");
  s->add_option("--local", o->local,
                "Local polish: sbplx | neldermead | cobyla | bobyqa | none (default: "
                "optimize.local)");
  add_flag_text(*s, "--max-evals", o->max_evals,
                "Candidate evaluations in all, 1 to 1e6 (default: optimize.max_evals)");
  add_flag_text(*s, "--max-time", o->max_time,
                "Wall-time limit, s, >= 0, 0: none (default: optimize.max_time_s)");
  add_flag_text(*s, "--seed", o->seed,
                "Seed of the scenarios and of crs2/isres, >= 0 (default: optimize.seed)");
  add_flag_text(*s, "--jobs", o->jobs,
                "Threads for a candidate's scenarios, 0 to 1024 (default 0: all cores)");
  s->add_option("-o,--output", o->out, "The tuned case (TOML)");
  s->add_option("--history", o->history, "Every evaluation as CSV");
  s->add_option("--plot", o->plot, "PREFIX-convergence.svg and PREFIX-transients.svg");
  s->add_flag("-q,--quiet", o->quiet, "No progress on stderr");
  add_set_option(*s, o->sets);
  s->callback([&run, o] { run = [o] { return run_optimize(*o); }; });
}

}  // namespace vsfc::cli
