// `vsfc optimize` over a whole case: the laws and force periods, the adaptive rounds, the
// hold-out, the choice, and its report and files.
#include "vsfc/optimize/tune.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <thread>

#include "vsfc/io/case.hpp"
#include "vsfc/util/errors.hpp"
#include "vsfc/util/output.hpp"
#include "vsfc/verify/certificate.hpp"

namespace vsfc {

namespace {

template <class... Args>
void say(const TuneLog& log, fmt::format_string<Args...> f, Args&&... args) {
  if (log) log(fmt::format(f, std::forward<Args>(args)...));
}

std::string settling_text(double s) {
  return std::isfinite(s) ? fmt::format("{:.3f} s", s) : std::string("does not settle");
}

}  // namespace

std::vector<std::string> laws_to_tune(const Case& c) {
  const OptimizeConfig& oc = c.optimize;
  std::vector<std::string> laws;
  std::string l = oc.laws.empty() ? c.controller.law : oc.laws;
  size_t pos = 0;
  while (pos <= l.size()) {
    const size_t q = l.find(',', pos);
    std::string w = l.substr(pos, q == std::string::npos ? std::string::npos : q - pos);
    w.erase(0, w.find_first_not_of(' '));
    w.erase(w.find_last_not_of(' ') + 1);
    if (w != "sign" && w != "sat")
      throw InputError(
          fmt::format("{}: optimize.laws = \"{}\": allowed sign, sat (the laws "
                      "vsfc verify can judge)",
                      c.where("optimize.laws"), l));
    laws.push_back(w);
    if (q == std::string::npos) break;
    pos = q + 1;
  }
  return laws;
}

std::vector<double> periods_to_tune(const Case& c) {
  const OptimizeConfig& oc = c.optimize;
  std::vector<double> multiples = oc.force_period_multiples;
  const double ratio0 = c.controller.force_period_s / c.controller.position_period_s;
  if (multiples.empty()) multiples.push_back(std::round(ratio0));
  for (double m : multiples)
    if (!(m >= 1) || m != std::round(m) || m > 100)
      throw InputError(
          fmt::format("{}: optimize.force_period_multiples: {} is not a whole "
                      "number in 1..100",
                      c.where("optimize.force_period_multiples"), m));
  return multiples;
}

TuningRun plan_tuning(const Case& c) {
  const OptimizeConfig& oc = c.optimize;
  if (oc.variable.empty())
    throw InputError(fmt::format("{}: [optimize] has no [[optimize.variable]] (key, min, max)",
                                 c.file.empty() ? "(case)" : c.file));
  // The law and the force period may be chosen too: one tuning per combination, then the best
  // whose hold-out passes.
  TuningRun run;
  run.laws = laws_to_tune(c);
  run.multiples = periods_to_tune(c);
  auto is_recheck_seed = [&](long s) {
    return s >= oc.recheck_seed && s <= oc.recheck_seed + oc.adaptive_rounds;
  };
  if (is_recheck_seed(oc.holdout_seed) || is_recheck_seed(oc.holdout_seed + 1000))
    throw InputError(
        fmt::format("{}: optimize.holdout_seed = {} (or the tuned case's check seed, +1000) is "
                    "one of the re-check seeds {}..{}: the hold-out must be points the "
                    "optimizer never saw",
                    c.where("optimize.holdout_seed"), oc.holdout_seed, oc.recheck_seed,
                    oc.recheck_seed + oc.adaptive_rounds));
  run.name = c.file.empty() ? "(embedded paper Fig. 4 case)" : c.file;
  run.combos = static_cast<long>(run.laws.size() * run.multiples.size());
  run.budget = std::max(1L, oc.max_evals / run.combos);
  return run;
}

namespace {

/// The driver's options of one combination, from the [optimize] section.
OptimizerOptions driver_options(const OptimizeConfig& oc, const CaseProblem& problem,
                                const TuneOptions& o) {
  OptimizerOptions opt;
  opt.stop = o.stop;
  opt.global = oc.algorithm;
  opt.local = oc.local;
  opt.max_time_s = oc.max_time_s;
  opt.local_share = oc.local_share;
  opt.seed = static_cast<uint64_t>(oc.seed);
  opt.penalty = oc.penalty_s;
  opt.start = problem.start();
  opt.progress = o.progress;
  return opt;
}

/// One round's driver run from x; its evaluations are appended to out.result, numbered and
/// staged ("rN:stage") within the whole tuning.
OptimizerResult run_round(TuningOutcome& out, const OptimizerOptions& opt, long round, long evals,
                          const std::vector<double>& x, const TuneOptions& o) {
  OptimizerOptions oo = opt;
  oo.max_evals = evals;
  oo.start = x;
  if (round > 0) oo.global = "none", oo.local = opt.local == "none" ? "sbplx" : opt.local;
  OptimizerResult r = run_optimizer(*out.problem, out.problem->variables(), oo);
  if (o.round_done) o.round_done();
  const long offset = static_cast<long>(out.result.history.size());
  for (auto& e : r.history) {
    e.index += offset;
    e.stage = fmt::format("r{}:{}", round, e.stage);
    out.result.history.push_back(e);
  }
  out.result.wall_s += r.wall_s;
  for (auto [all, one] : {std::pair{&out.result.global_result, &r.global_result},
                          std::pair{&out.result.local_result, &r.local_result}})
    if (!one->empty()) *all += fmt::format("{}round {} {}", all->empty() ? "" : "; ", round, *one);
  return r;
}

/// The re-check of a round's point xr on points no scenario is: Sobol (seed recheck_seed +
/// round), the corners, and the worst-case search from the worst of them.
CaseProblem::Check recheck(const CaseProblem& problem, const std::vector<double>& xr,
                           const OptimizeConfig& oc, long round,
                           const std::function<bool()>& stop) {
  CaseProblem::Check chk = problem.check(xr, "sobol", oc.recheck_samples,
                                         static_cast<uint64_t>(oc.recheck_seed + round));
  const CaseProblem::Check cor = problem.check(xr, "corners", 0, 0);
  chk.points += cor.points, chk.failed += cor.failed;
  for (const auto& v : cor.violators) chk.violators.push_back(v);
  if (chk.first_failure.empty()) chk.first_failure = cor.first_failure;
  if (oc.search_evals > 0) {
    SweepReport rep;
    const Case t = problem.scenario_case(0, xr);
    const std::vector<double> from =
        chk.violators.empty() ? chk.worst_values : chk.violators.front().second;
    if (!from.empty()) {
      search_worst_case(t, from, static_cast<int>(oc.search_evals), rep, stop, nullptr,
                        problem.jobs());
      chk.interrupted = chk.interrupted || rep.search_interrupted;
      ++chk.points;
      if (rep.search_failed && rep.search_best) {
        ++chk.failed;
        chk.violators.push_back({normalised_margin(*rep.search_best), rep.search_best->values});
        if (chk.first_failure.empty())
          chk.first_failure = fmt::format("the worst-case search at [{:.6g}]",
                                          fmt::join(rep.search_best->values, ", "));
      }
    }
  }
  chk.interrupted = chk.interrupted || cor.interrupted;
  std::sort(chk.violators.begin(), chk.violators.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  return chk;
}

/// The hold-out of the chosen point: Sobol points (holdout_seed) that no round used.
void run_holdout(TuningOutcome& out, const OptimizeConfig& oc, const TuneLog& log) {
  out.feasible = true;
  out.holdout = out.problem->check(out.result.history[out.best].x, "sobol", oc.holdout_samples,
                                   static_cast<uint64_t>(oc.holdout_seed));
  if (out.holdout.interrupted) {
    out.interrupted = true;
    return;
  }
  out.holdout_ok = out.holdout.failed == 0 && out.holdout.points > 0;
  out.claim_s = out.holdout.worst_settling_s;
  out.ripple = out.holdout.worst_ripple_pp_N;
  out.overshoot = out.holdout.worst_overshoot_pct;
  say(log,
      "  hold-out: {} Sobol points (seed {}), {} fail{}{}; worst settling {}, worst "
      "overshoot {:.3g} %, worst steady ripple {:.4g} N\n",
      out.holdout.points, oc.holdout_seed, out.holdout.failed, out.holdout.failed ? ", e.g. " : "",
      out.holdout.first_failure, out.claim_s ? settling_text(*out.claim_s) : "does not settle",
      out.overshoot, out.ripple);
}

/// One law and force period: the adaptive rounds, then the hold-out. Round 0 gets two thirds of
/// the budget, the later rounds share the rest: each polishes from the best point so far over
/// the scenarios found so far. The result is the best point of the last round whose re-check
/// passed.
TuningOutcome tune_one(const Case& c, const std::string& law, double mult, long budget,
                       bool announce, const TuneOptions& o) {
  const OptimizeConfig& oc = c.optimize;
  TuningOutcome out;
  out.law = law, out.multiple = mult;
  Case cc = c;
  cc.controller.law = law;
  cc.controller.force_period_s = mult * c.controller.position_period_s;
  if (announce)
    say(o.log, "== law {}, force period {} x T_P = {:.4g} ms\n", law, mult,
        1e3 * cc.controller.force_period_s);
  out.problem = std::make_unique<CaseProblem>(cc, o.jobs);
  CaseProblem& problem = *out.problem;
  problem.set_stop(o.stop);
  const OptimizerOptions opt = driver_options(oc, problem, o);
  const long rounds = oc.adaptive_rounds;
  const long first = rounds > 0 ? std::max(1L, budget * 2 / 3) : budget;
  const long later = rounds > 0 ? std::max(1L, (budget - first) / rounds) : 0;
  std::vector<double> x = opt.start;
  bool have = false;
  for (long round = 0; round <= rounds; ++round) {
    const long offset = static_cast<long>(out.result.history.size());
    const OptimizerResult r = run_round(out, opt, round, round == 0 ? first : later, x, o);
    if (r.interrupted) {
      out.interrupted = true;
      if (r.best) out.unchecked = static_cast<size_t>(offset) + *r.best;
      break;
    }
    if (!r.best) {
      say(o.log, "  round {}: NO FEASIBLE POINT over its {} scenarios ({} evaluations)\n", round,
          problem.scenarios(), r.history.size());
      break;
    }
    const std::vector<double> xr = r.history[*r.best].x;
    x = xr;
    const double ts = r.history[*r.best].info[0];
    // A round that ends on the point the previous one checked (and passed) needs no new check.
    if (have && xr == out.result.history[out.best].x) {
      say(o.log,
          "  round {}: {} scenarios, {} evaluations, no better point (worst settling {}); its "
          "re-check stands\n",
          round, problem.scenarios(), r.history.size(), settling_text(ts));
      continue;
    }
    const CaseProblem::Check chk = recheck(problem, xr, oc, round, o.stop);
    if (chk.interrupted) {
      out.interrupted = true;
      out.unchecked = static_cast<size_t>(offset) + *r.best;
      break;
    }
    say(o.log,
        "  round {}: {} scenarios, {} evaluations, worst settling over them {}; re-check on "
        "{} unseen points: {} fail{}{}\n",
        round, problem.scenarios(), r.history.size(), settling_text(ts), chk.points, chk.failed,
        chk.failed ? ", e.g. " : "", chk.first_failure);
    if (chk.failed == 0) {
      have = out.rechecked = true;
      out.best = static_cast<size_t>(offset) + *r.best;
      out.tuned = problem.tuned(xr);
    }
    for (long k = 0; k < oc.added_per_round && k < static_cast<long>(chk.violators.size()); ++k)
      problem.add_scenario(chk.violators[static_cast<size_t>(k)].second,
                           fmt::format("added r{}.{}", round + 1, k + 1));
  }
  if (out.interrupted) return out;
  if (!have) say(o.log, "  no round's result passed its re-check: the budget ended first\n");
  if (have) run_holdout(out, oc, o.log);
  return out;
}

}  // namespace

void tune_case(const Case& c, TuningRun& run, const TuneOptions& o) {
  check_runnable(c);  // a case that cannot run is an input error, not "no feasible point"
  const OptimizeConfig& oc = c.optimize;
  const int jobs = o.jobs > 0 ? o.jobs : static_cast<int>(std::thread::hardware_concurrency());
  say(o.log, "vsfc optimize: {}; {} law(s) x {} force period(s), {} evaluations each; {} threads\n",
      run.name, run.laws.size(), run.multiples.size(), run.budget, jobs);
  say(o.log,
      "  objective: the worst over the scenarios of J = settling time (spec band, last exit, "
      "interpolated) + {:g} x (integral of the error outside the band per unit step), s\n"
      "  constraints per scenario: settles within spec.settling_deadline_s = {:g} s; the rest of "
      "the spec{}{}\n",
      oc.regularisation, c.spec.settling_deadline_s,
      oc.require_verified ? " and condition 4 (Sarpturk) of vsfc verify" : "",
      oc.require_verified ? "; the sampled-loop certificate where it applies" : "");
  say(o.log,
      "  adaptive: after each solve, a re-check on {} Sobol points (seed {} + round), the "
      "corners and a {}-simulation worst-case search; up to {} violators become scenarios, up "
      "to {} rounds; then a hold-out of {} Sobol points (seed {}) that no round used\n",
      oc.recheck_samples, oc.recheck_seed, oc.search_evals, oc.added_per_round, oc.adaptive_rounds,
      oc.holdout_samples, oc.holdout_seed);
  for (const std::string& law : run.laws)
    for (double mult : run.multiples)
      if (run.outcomes.empty() || !run.outcomes.back().interrupted)
        run.outcomes.push_back(tune_one(c, law, mult, run.budget, run.combos > 1, o));
  if (run.interrupted()) return;
  for (size_t i = 0; i < run.outcomes.size(); ++i) {
    const TuningOutcome& oc2 = run.outcomes[i];
    if (oc2.holdout_ok && oc2.claim_s &&
        (!run.pick || *oc2.claim_s < *run.outcomes[*run.pick].claim_s))
      run.pick = i;
  }
}

namespace {

/// The trade-off table: per law and force period, feasibility and the hold-out's worst values.
std::string tradeoff_table_text(const TuningRun& run, double T_P) {
  std::string out =
      fmt::format("  {:<6} {:>10} {:>12} {:>22} {:>18}  {}\n", "law", "T_F (ms)", "feasible",
                  "hold-out worst settling", "worst ripple (N)", "hold-out");
  for (const auto& oc2 : run.outcomes)
    out += fmt::format("  {:<6} {:>10.4g} {:>12} {:>22} {:>18.4g}  {}\n", oc2.law,
                       1e3 * oc2.multiple * T_P, oc2.feasible ? "yes" : "no",
                       oc2.claim_s ? settling_text(*oc2.claim_s) : "-", oc2.ripple,
                       oc2.holdout_ok ? "passes" : "FAILS");
  return out;
}

/// The constraints closest to active at `best` (normalised slack, 0 = active), each with what
/// limits its scenario; re-evaluates best.x for the scenarios' detail.
std::string limits_text(CaseProblem& problem, const Evaluation& best) {
  std::vector<std::pair<double, std::string>> close;
  const auto names = problem.constraint_names();
  for (size_t i = 0; i < best.g.size() && i < names.size(); ++i)
    close.push_back({-best.g[i], names[i]});
  std::sort(close.begin(), close.end());
  Evaluation again = best;
  problem.evaluate(best.x, again);
  std::string lim;
  for (size_t i = 0; i < std::min<size_t>(3, close.size()); ++i) {
    std::string why;
    for (size_t j = 0; j < problem.scenarios(); ++j)
      if (close[i].second == "verified[" + problem.label(j) + "]" ||
          close[i].second == "spec[" + problem.label(j) + "]")
        why = "; " + problem.last_detail()[j].limiting;
    lim +=
        fmt::format("{}{} (slack {:.3g}{})", i ? ", " : "", close[i].second, close[i].first, why);
  }
  return lim;
}

/// The chosen combination: NLopt's results, each variable start and tuned against its bounds,
/// the worst settling, what limits it, the variables at a bound and the certificate.
std::string chosen_text(const Case& c, const TuningOutcome& pick) {
  CaseProblem& problem = *pick.problem;
  const OptimizerResult& r = pick.result;
  const Evaluation& best = r.history[pick.best];
  const Evaluation& start = r.history.front();
  std::string out = fmt::format(
      "  chosen: law {}, force period {:.4g} ms; NLopt: {}; {}; {} evaluations in {:.1f} s\n",
      pick.law, 1e3 * pick.multiple * c.controller.position_period_s, r.global_result,
      r.local_result, r.history.size(), r.wall_s);
  out += fmt::format("  {:<40} {:>12} {:>12}   {}\n", "variable", "start", "tuned", "bounds");
  const auto& vars = problem.variables();
  std::vector<std::string> at_bound;
  for (size_t i = 0; i < vars.size(); ++i) {
    const double u = vars[i].unit(best.x[i]);
    if (u < 0.01 || u > 0.99)
      at_bound.push_back(fmt::format("{} at its {} {:.4g}", vars[i].name, u < 0.5 ? "min" : "max",
                                     u < 0.5 ? vars[i].lo : vars[i].hi));
    out += fmt::format("  {:<40} {:>12.5g} {:>12.5g}   [{:g}, {:g}]{}\n", vars[i].name, start.x[i],
                       best.x[i], vars[i].lo, vars[i].hi, vars[i].log ? " log" : "");
  }
  out += fmt::format("  worst settling over the {} scenarios: start {}, tuned {} (evaluation {})\n",
                     problem.scenarios(), settling_text(start.info[0]), settling_text(best.info[0]),
                     best.index);
  out += fmt::format("  what limits it: closest constraints {} (normalised slack, 0 = active)\n",
                     limits_text(problem, best));
  if (!at_bound.empty())
    out += fmt::format("  variables at a bound: {}\n", fmt::join(at_bound, "; "));
  if (problem.certificate_applies()) {
    const Certificate cert = certify(pick.tuned, problem.jobs());
    out += fmt::format("  sampled-loop certificate of the tuned case: {}\n", cert.summary());
  }
  return out;
}

/// The tuned case file: a comment head with the claim, and the case with the [expect] claims
/// that `vsfc check` re-checks (a hold-out sweep on a seed no round used, with a 5 % margin on
/// the measured worst settling, and the certificate). The input's own expectations were about
/// the input's gains: they go.
std::string tuned_case_text(const Case& c, const TuningRun& run, const TuningOutcome& pick) {
  const OptimizeConfig& oc = c.optimize;
  const double claim = *pick.claim_s;
  Case tuned = pick.tuned;
  tuned.expect = ExpectConfig{};
  if (const Certificate cert = certify(tuned, pick.problem->jobs()); cert.applies)
    tuned.expect.certified = cert.certified;
  tuned.expect.holdout_samples = 100;
  tuned.expect.holdout_seed = oc.holdout_seed + 1000;
  tuned.expect.sweep_settling_time_s_max = std::ceil(claim * 1.05 * 100) / 100;
  const std::string head = fmt::format(
      "# Tuned by vsfc optimize from {} (algorithm {} then {}, seed {}, {} evaluations, {} "
      "scenarios after the adaptive rounds).\n"
      "# Hold-out of {} Sobol points (seed {}), none of them a scenario: every point passes; "
      "worst settling {:.3f} s, worst overshoot {:.3g} %, worst steady ripple {:.4g} N.\n"
      "# [expect] re-checks {} other points (seed {}) against {:.2f} s.\n",
      run.name, oc.algorithm, oc.local, oc.seed, pick.result.history.size(),
      pick.problem->scenarios(), pick.holdout.points, oc.holdout_seed, claim, pick.overshoot,
      pick.ripple, tuned.expect.holdout_samples, tuned.expect.holdout_seed,
      tuned.expect.sweep_settling_time_s_max);
  return head + dump_case(tuned);
}

}  // namespace

bool finish_tuning(const Case& c, TuningRun& run, const TuningFiles& files, const TuneLog& log) {
  const OptimizeConfig& oc = c.optimize;
  const double T_P = c.controller.position_period_s;
  if (run.combos > 1) say(log, "{}", tradeoff_table_text(run, T_P));
  if (run.combos > 1 && !files.plot.empty()) {
    write_tradeoff_plot(files.plot, run.laws, run.outcomes, T_P);
    say(log, "  wrote {}-tradeoff.svg\n", files.plot);
  }
  if (!run.pick) {
    for (auto& oc2 : run.outcomes)
      if (oc2.feasible && !files.history.empty() && &oc2 == &run.outcomes.front())
        write_file_atomic(files.history,
                          history_csv(c, *oc2.problem, oc2.result, OptimizerOptions{}));
    say(log,
        "  NO TUNED CASE: no combination is feasible with a passing hold-out; nothing written "
        "but the history; widen the bounds, relax the spec or shrink the box\n");
    return false;
  }
  const TuningOutcome& pick = run.outcomes[*run.pick];
  OptimizerOptions hopt;
  hopt.global = oc.algorithm, hopt.local = oc.local, hopt.seed = static_cast<uint64_t>(oc.seed);
  hopt.max_evals = run.budget;
  if (!files.history.empty())
    write_file_atomic(files.history, history_csv(c, *pick.problem, pick.result, hopt));
  say(log, "{}", chosen_text(c, pick));
  if (!files.out.empty()) {
    write_file_atomic(files.out, tuned_case_text(c, run, pick));
    say(log, "  wrote {}\n", files.out);
  }
  if (!files.history.empty()) say(log, "  wrote {}\n", files.history);
  if (!files.plot.empty()) {
    write_optimize_plots(files.plot, *pick.problem, pick.result, pick.result.history[pick.best]);
    say(log, "  wrote {}-convergence.svg, {}-transients.svg\n", files.plot, files.plot);
  }
  return true;
}

namespace {

/// The best point so far of an interrupted tuning, by what it passed: 3 the hold-out (a
/// finished law and period), 2 its round's re-check, 1 only the scenarios it was evaluated on.
struct BestSoFar {
  const TuningOutcome* outcome = nullptr;  ///< nullptr: no feasible point so far
  size_t at = 0;                           ///< in outcome->result.history
  int rank = 0;
  long evaluations = 0;  ///< of every combination
};

BestSoFar best_so_far(const TuningRun& run) {
  BestSoFar b;
  double value = kInf;
  for (const auto& oc2 : run.outcomes) {
    b.evaluations += static_cast<long>(oc2.result.history.size());
    int rk = 0;
    size_t i = 0;
    if (oc2.holdout_ok)
      rk = 3, i = oc2.best;
    else if (oc2.rechecked)
      rk = 2, i = oc2.best;
    else if (oc2.unchecked)
      rk = 1, i = *oc2.unchecked;
    else
      continue;
    const double v = oc2.result.history[i].objective;
    if (rk > b.rank || (rk == b.rank && v < value))
      b.outcome = &oc2, b.at = i, b.rank = rk, value = v;
  }
  return b;
}

/// The history so far of the combination the best point is from (else the last one), with a
/// line that says the run was interrupted.
std::string interrupted_history(const Case& c, const TuningRun& run, const TuningOutcome& hist,
                                const std::string& signal) {
  OptimizerOptions hopt;
  hopt.global = c.optimize.algorithm, hopt.local = c.optimize.local;
  hopt.seed = static_cast<uint64_t>(c.optimize.seed), hopt.max_evals = run.budget;
  std::string h = history_csv(c, *hist.problem, hist.result, hopt);
  h.insert(h.find('\n') + 1,
           fmt::format("# interrupted: stopped by {} after {} evaluations of law {}, force "
                       "period {} x T_P; the run did not finish\n",
                       signal, hist.result.history.size(), hist.law, hist.multiple));
  return h;
}

/// OUT.interrupted.toml: the best point so far, marked, with no [expect] claims.
std::string interrupted_case_text(const Case& c, const BestSoFar& b, const std::string& signal,
                                  const std::string& what) {
  const TuningOutcome& pick = *b.outcome;
  const Evaluation& best = pick.result.history[b.at];
  Case point = pick.problem->tuned(best.x);
  point.controller.law = pick.law;
  point.controller.force_period_s = pick.multiple * c.controller.position_period_s;
  point.expect = ExpectConfig{};  // no claim: nothing was verified as a whole
  const std::string head = fmt::format(
      "# INTERRUPTED vsfc optimize run ({}): NOT a tuned case. The best gains found before it "
      "stopped\n# (evaluation {}, worst settling {} over the {} scenarios it was evaluated "
      "on): {}.\n# Do not use them before vsfc optimize finishes, or vsfc verify and vsfc "
      "check pass them.\n",
      signal, best.index, settling_text(best.info[0]), best.J.size(), what);
  return head + dump_case(point);
}

}  // namespace

void finish_interrupted_tuning(const Case& c, const TuningRun& run, const TuningFiles& files,
                               const std::string& signal, const TuneLog& log) {
  const BestSoFar b = best_so_far(run);
  const std::string what =
      b.rank == 3   ? "its hold-out passed, but the other laws or force periods were not all tuned"
      : b.rank == 2 ? "feasible over its scenarios and its round's re-check passed; NOT "
                      "hold-out-verified"
                    : "feasible over the scenarios it was evaluated on; NOT re-checked and NOT "
                      "hold-out-verified";
  say(log, "vsfc optimize: stopped by {} after {} evaluations; -o was not written\n", signal,
      b.evaluations);
  const TuningOutcome& hist = b.outcome ? *b.outcome : run.outcomes.back();
  if (!files.history.empty() && hist.problem) {
    write_file_atomic(files.history, interrupted_history(c, run, hist, signal));
    say(log, "  wrote {} (the evaluations so far, marked interrupted)\n", files.history);
  }
  if (!b.outcome) {
    say(log, "  no feasible point so far\n");
    return;
  }
  const Evaluation& best = b.outcome->result.history[b.at];
  const auto& vars = b.outcome->problem->variables();
  say(log, "  best point so far (law {}, evaluation {}; {}):\n", b.outcome->law, best.index, what);
  for (size_t i = 0; i < vars.size(); ++i)
    say(log, "    {:<40} {:>12.5g}\n", vars[i].name, best.x[i]);
  say(log, "    worst settling over its {} scenarios: {}\n", best.J.size(),
      settling_text(best.info[0]));
  if (!files.out.empty()) {
    std::filesystem::path file = files.out;
    file.replace_extension(".interrupted.toml");
    write_file_atomic(file.string(), interrupted_case_text(c, b, signal, what));
    say(log,
        "  wrote {} (marked INTERRUPTED, no [expect] claims); {} keeps its previous "
        "content\n",
        file.string(), files.out);
  }
  say(log,
      "  the run does not resume: run the same command again to finish (the same seed and budget "
      "retrace the same evaluations)\n");
}

}  // namespace vsfc
