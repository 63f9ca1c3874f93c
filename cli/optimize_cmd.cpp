// `vsfc optimize CASE`: robust gain tuning (docs/optimize.md).
#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <functional>
#include <memory>
#include <thread>

#include "commands.hpp"
#include "default_case.hpp"
#include "vsfc/io/case.hpp"
#include "vsfc/util/errors.hpp"
#include "vsfc/io/flags.hpp"
#include "vsfc/util/interrupt.hpp"
#include "vsfc/util/output.hpp"
#include "vsfc/util/svg.hpp"
#include "vsfc/optimize/optimize.hpp"
#include "vsfc/verify/certificate.hpp"

namespace vsfc::cli {

namespace {

struct OptimizeOptions {
  std::string file, algorithm, local, out, history, plot;
  FlagText max_evals, seed, max_time, jobs;
  bool quiet = false;
  std::vector<std::string> sets;
};

std::string num(double v) {
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return fmt::format("{:.9g}", v);
}

std::string history_csv(const Case& c, const CaseProblem& p, const OptimizerResult& r,
                        const OptimizerOptions& o) {
  std::string out = fmt::format(
      "# vsfc optimize: case={} algorithm={} local={} seed={} max_evals={} scenarios={}\n",
      c.file.empty() ? "(embedded)" : c.file, o.global, o.local, o.seed, o.max_evals,
      p.scenarios());
  out += "evaluation,stage";
  for (const auto& v : p.variables()) out += "," + v.name;
  out += ",objective_s,penalised_s,feasible,max_constraint";
  for (const auto& n : p.info_names()) out += "," + n;
  for (size_t j = 0; j < p.scenarios(); ++j) out += fmt::format(",J[{}]_s", p.label(j));
  for (const auto& n : p.constraint_names()) out += ",g:" + n;
  out += "\n";
  for (const auto& e : r.history) {
    out += fmt::format("{},{}", e.index, e.stage);
    auto add = [&out](double v) {
      out += ',';
      out += num(v);
    };
    for (double x : e.x) add(x);
    double gmax = -kInf;
    for (double g : e.g) gmax = std::max(gmax, g);
    out += fmt::format(",{},{},{},{}", num(e.objective), num(e.penalised), e.feasible ? 1 : 0,
                       num(gmax));
    for (double v : e.info) add(v);
    // Evaluations of earlier adaptive rounds have fewer scenarios: their later columns are empty.
    for (size_t j = 0; j < p.scenarios(); ++j) j < e.J.size() ? add(e.J[j]) : (void)(out += ',');
    const size_t ng = p.constraint_names().size();
    for (size_t j = 0; j < ng; ++j) j < e.g.size() ? add(e.g[j]) : (void)(out += ',');
    out += "\n";
  }
  return out;
}

std::string settling_text(double s) {
  return std::isfinite(s) ? fmt::format("{:.3f} s", s) : std::string("does not settle");
}

void write_optimize_plots(const std::string& prefix, const CaseProblem& p, const OptimizerResult& r,
                          const Evaluation& best) {
  // Convergence: every evaluation's objective, and the best feasible one so far.
  svg::Chart conv;
  conv.title = "Convergence: worst-case objective per evaluation";
  conv.x_label = "evaluation";
  conv.y_label = "objective (s)";
  svg::Series feas{"feasible", {}, {}, "#1f77b4", 1.4, false, true};
  svg::Series infeas{"infeasible", {}, {}, "#bbbbbb", 1.4, false, true};
  svg::Series best_line{"best feasible so far", {}, {}, "#d62728", 2.0};
  double run_best = kInf;
  std::string last_stage;
  for (const auto& e : r.history) {
    (e.feasible ? feas : infeas).x.push_back(static_cast<double>(e.index));
    (e.feasible ? feas : infeas).y.push_back(e.objective);
    if (e.feasible) run_best = std::min(run_best, e.objective);
    if (std::isfinite(run_best)) {
      best_line.x.push_back(static_cast<double>(e.index));
      best_line.y.push_back(run_best);
    }
    if (e.stage != last_stage && e.index > 0) conv.markers.push_back({e.index, e.stage});
    last_stage = e.stage;
  }
  conv.series = {infeas, feas, best_line};
  svg::Chart ts = conv;
  ts.title = "Worst settling time over the scenarios (feasible evaluations)";
  ts.y_label = "settling time (s)";
  svg::Series tsp{"feasible evaluation", {}, {}, "#1f77b4", 1.4, false, true};
  for (const auto& e : r.history)
    if (e.feasible && !e.info.empty() && std::isfinite(e.info[0]))
      tsp.x.push_back(static_cast<double>(e.index)), tsp.y.push_back(e.info[0]);
  ts.series = {tsp};
  write_file_atomic(prefix + "-convergence.svg", svg::render({conv, ts}));

  // Before and after, for the nominal scenario and the scenario that is worst after tuning.
  size_t worst = 0;
  for (size_t j = 0; j < best.J.size(); ++j)
    if (best.J[j] > best.J[worst]) worst = j;
  const std::vector<double> start = r.history.front().x;
  std::vector<svg::Chart> charts;
  for (size_t j : {size_t{0}, worst}) {
    svg::Chart ch;
    std::string where = p.label(j);
    const auto& vals = p.box_values(j);
    for (size_t k = 0; k < vals.size(); ++k) {
      if (!std::isfinite(vals[k])) continue;
      const std::string& nm = p.box().names[k];
      const std::string shown = nm == "environment.stiffness_N_per_m"   ? "K_e (N/m)"
                                : nm == "environment.damping_N_s_per_m" ? "D_e (N s/m)"
                                                                        : nm;
      where += fmt::format("{} {} = {:.4g}", k ? "," : ":", shown, vals[k]);
    }
    ch.title = "Contact force, " + where;
    ch.x_label = "time (s)";
    ch.y_label = "normal force (N)";
    const char* colors[2] = {"#7f7f7f", "#1f77b4"};
    const char* names[2] = {"start gains", "tuned gains"};
    int k = 0;
    for (const auto* x : {&start, &best.x}) {
      const Case c = p.scenario_case(j, *x);
      const SimulationResult sim = simulate(c);
      svg::Series s{names[k], {}, {}, colors[k], 1.4};
      svg::Series fd{"desired", {}, {}, "#000000", 1.0, true};
      const int ax = sim.summary.step_axis;
      for (const auto& row : sim.rows) {
        s.x.push_back(row.t), s.y.push_back(row.f_true[ax]);
        if (k == 1) fd.x.push_back(row.t), fd.y.push_back(row.f_d[ax]);
      }
      ch.series.push_back(s);
      if (k == 1) {
        ch.series.push_back(fd);
        const double yf = fd.y.back();
        ch.band = {yf - sim.summary.band_N, yf + sim.summary.band_N};
        ch.band_label = "settling band";
      }
      ++k;
    }
    ch.legend_bottom = true;
    charts.push_back(ch);
    if (worst == 0) break;
  }
  write_file_atomic(prefix + "-transients.svg", svg::render(charts));
}

/// What tuning one law and force period gave.
struct Outcome {
  std::string law;
  double multiple = 6;
  bool feasible = false, holdout_ok = false;
  std::optional<double> claim_s;  ///< worst settling on the hold-out
  double ripple = 0, overshoot = 0;
  Case tuned;
  std::unique_ptr<CaseProblem> problem;
  OptimizerResult result;
  size_t best = 0;
  CaseProblem::Check holdout;
  bool rechecked = false;  ///< `best` passed its round's re-check
  /// SIGINT/SIGTERM stopped this tuning; `unchecked` is then the best feasible point of the round
  /// it stopped in when that round's re-check had not run (or not finished).
  bool interrupted = false;
  std::optional<size_t> unchecked;
};

/// The laws optimize.laws names (default: the case's), each one vsfc verify can judge.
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

/// The force periods optimize.force_period_multiples names, as multiples of T_P (default: the
/// case's).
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

/// One law and force period: the adaptive rounds, then the hold-out.
Outcome tune_one(const Case& c, const std::string& law, double mult, long budget, bool announce,
                 const OptimizeOptions& o, const std::function<bool()>& stop) {
  const OptimizeConfig& oc = c.optimize;
  const bool tty = ::isatty(2);
  Outcome out;
  out.law = law, out.multiple = mult;
  Case cc = c;
  cc.controller.law = law;
  cc.controller.force_period_s = mult * c.controller.position_period_s;
  if (announce)
    fmt::print("== law {}, force period {} x T_P = {:.4g} ms\n", law, mult,
               1e3 * cc.controller.force_period_s);
  out.problem = std::make_unique<CaseProblem>(cc, jobs_flag(o.jobs));
  CaseProblem& problem = *out.problem;
  problem.set_stop(stop);
  OptimizerOptions opt;
  opt.stop = stop;
  opt.global = oc.algorithm;
  opt.local = oc.local;
  opt.max_time_s = oc.max_time_s;
  opt.local_share = oc.local_share;
  opt.seed = static_cast<uint64_t>(oc.seed);
  opt.penalty = oc.penalty_s;
  opt.start = problem.start();
  if (!o.quiet)
    opt.progress = [tty](const Evaluation& e, const Evaluation* best, long b) {
      const std::string bs =
          best ? fmt::format("best feasible {:.4f} s", best->objective) : "no feasible point yet";
      if (tty)
        fmt::print(stderr, "\r  optimize: {:>4}/{} [{:<6}] this {:.4f} s{}; {}    ", e.index + 1, b,
                   e.stage, e.objective, e.feasible ? "" : ", infeasible", bs);
      else if ((e.index + 1) % std::max(1L, b / 10) == 0 || e.index + 1 == b)
        fmt::print(stderr, "  optimize: {}/{} evaluations ({}); {}\n", e.index + 1, b, e.stage, bs);
    };
  // Round 0 gets two thirds of the budget, the later rounds share the rest: each polishes
  // from the best point so far over the scenarios found so far. The result is the best point
  // of the last round whose re-check passed.
  const long rounds = oc.adaptive_rounds;
  const long first = rounds > 0 ? std::max(1L, budget * 2 / 3) : budget;
  const long later = rounds > 0 ? std::max(1L, (budget - first) / rounds) : 0;
  std::vector<double> x = opt.start;
  bool have = false;
  for (long round = 0; round <= rounds; ++round) {
    OptimizerOptions oo = opt;
    oo.max_evals = round == 0 ? first : later;
    oo.start = x;
    if (round > 0) oo.global = "none", oo.local = oc.local == "none" ? "sbplx" : oc.local;
    OptimizerResult r = run_optimizer(problem, problem.variables(), oo);
    if (!o.quiet && tty) fmt::print(stderr, "\n");
    const long offset = static_cast<long>(out.result.history.size());
    for (auto& e : r.history) {
      e.index += offset;
      e.stage = fmt::format("r{}:{}", round, e.stage);
      out.result.history.push_back(e);
    }
    out.result.wall_s += r.wall_s;
    for (auto [all, one] : {std::pair{&out.result.global_result, &r.global_result},
                            std::pair{&out.result.local_result, &r.local_result}})
      if (!one->empty())
        *all += fmt::format("{}round {} {}", all->empty() ? "" : "; ", round, *one);
    if (r.interrupted) {
      out.interrupted = true;
      if (r.best) out.unchecked = static_cast<size_t>(offset) + *r.best;
      break;
    }
    if (!r.best) {
      fmt::print("  round {}: NO FEASIBLE POINT over its {} scenarios ({} evaluations)\n", round,
                 problem.scenarios(), r.history.size());
      break;
    }
    const std::vector<double> xr = r.history[*r.best].x;
    x = xr;
    const double ts = r.history[*r.best].info[0];
    // Re-check on points no scenario is: Sobol, the corners, and the worst-case search. A
    // round that ends on the point the previous one checked (and passed) needs no new one.
    if (have && xr == out.result.history[out.best].x) {
      fmt::print(
          "  round {}: {} scenarios, {} evaluations, no better point (worst settling {}); its "
          "re-check stands\n",
          round, problem.scenarios(), r.history.size(), settling_text(ts));
      continue;
    }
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
        search_worst_case(t, from, static_cast<int>(oc.search_evals), rep, stop);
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
    if (chk.interrupted || cor.interrupted) {
      out.interrupted = true;
      out.unchecked = static_cast<size_t>(offset) + *r.best;
      break;
    }
    std::sort(chk.violators.begin(), chk.violators.end(),
              [](const auto& a, const auto& b) { return a.first < b.first; });
    fmt::print(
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
  if (!have) fmt::print("  no round's result passed its re-check: the budget ended first\n");
  if (have) {
    out.feasible = true;
    out.holdout = problem.check(out.result.history[out.best].x, "sobol", oc.holdout_samples,
                                static_cast<uint64_t>(oc.holdout_seed));
    if (out.holdout.interrupted) {
      out.interrupted = true;
      return out;
    }
    out.holdout_ok = out.holdout.failed == 0 && out.holdout.points > 0;
    out.claim_s = out.holdout.worst_settling_s;
    out.ripple = out.holdout.worst_ripple_pp_N;
    out.overshoot = out.holdout.worst_overshoot_pct;
    fmt::print(
        "  hold-out: {} Sobol points (seed {}), {} fail{}{}; worst settling {}, worst "
        "overshoot {:.3g} %, worst steady ripple {:.4g} N\n",
        out.holdout.points, oc.holdout_seed, out.holdout.failed,
        out.holdout.failed ? ", e.g. " : "", out.holdout.first_failure,
        out.claim_s ? settling_text(*out.claim_s) : "does not settle", out.overshoot, out.ripple);
  }
  return out;
}

/// The trade-off: hold-out worst settling against hold-out worst steady ripple, one marker
/// series per combination, coloured by law and shaded by period, named in the legend (labels
/// beside close points would overlap).
void write_tradeoff_plot(const std::string& prefix, const std::vector<std::string>& laws,
                         const std::vector<Outcome>& outcomes, double T_P) {
  svg::Chart ch;
  ch.title = "Trade-off over the box (hold-out): worst settling against worst steady ripple";
  ch.x_label = "worst steady ripple, peak to peak [N]";
  ch.y_label = "worst settling time [s]";
  const char* palette[2][3] = {{"#1f77b4", "#6baed6", "#08306b"},
                               {"#d62728", "#fc9272", "#67000d"}};
  for (size_t li = 0; li < laws.size(); ++li) {
    size_t pi = 0;
    for (const auto& oc2 : outcomes)
      if (oc2.law == laws[li]) {
        if (oc2.claim_s)
          ch.series.push_back(
              svg::Series{fmt::format("{}, T_F = {:.3g} ms", oc2.law, 1e3 * oc2.multiple * T_P),
                          {oc2.ripple},
                          {*oc2.claim_s},
                          palette[li % 2][pi % 3],
                          1.4,
                          false,
                          true});
        ++pi;
      }
  }
  write_file_atomic(prefix + "-tradeoff.svg", svg::render({ch}, 960, 420));
  fmt::print("  wrote {}-tradeoff.svg\n", prefix);
}

/// SIGINT/SIGTERM: the history so far and the best point so far, both marked as interrupted;
/// the tuned case (-o) is never written, since nothing was hold-out-verified as a whole.
int finish_interrupted(const Case& c, const std::vector<Outcome>& outcomes,
                       const OptimizeOptions& o, long budget) {
  // The best point so far by what it passed: the hold-out (a finished law and period), its
  // round's re-check, or only the scenarios it was evaluated on.
  const Outcome* pick = nullptr;
  size_t at = 0;
  int rank = 0;
  double value = kInf;
  long evaluations = 0;
  for (const auto& oc2 : outcomes) {
    evaluations += static_cast<long>(oc2.result.history.size());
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
    if (rk > rank || (rk == rank && v < value)) pick = &oc2, at = i, rank = rk, value = v;
  }
  const char* sig = StopOnSignal::signal_name();
  const std::string what =
      rank == 3   ? "its hold-out passed, but the other laws or force periods were not all tuned"
      : rank == 2 ? "feasible over its scenarios and its round's re-check passed; NOT "
                    "hold-out-verified"
                  : "feasible over the scenarios it was evaluated on; NOT re-checked and NOT "
                    "hold-out-verified";
  fmt::print("vsfc optimize: stopped by {} after {} evaluations; -o was not written\n", sig,
             evaluations);
  const Outcome& hist = pick ? *pick : outcomes.back();
  if (!o.history.empty() && hist.problem) {
    OptimizerOptions hopt;
    hopt.global = c.optimize.algorithm, hopt.local = c.optimize.local;
    hopt.seed = static_cast<uint64_t>(c.optimize.seed), hopt.max_evals = budget;
    std::string h = history_csv(c, *hist.problem, hist.result, hopt);
    h.insert(h.find('\n') + 1,
             fmt::format("# interrupted: stopped by {} after {} evaluations of law {}, force "
                         "period {} x T_P; the run did not finish\n",
                         sig, hist.result.history.size(), hist.law, hist.multiple));
    write_file_atomic(o.history, h);
    fmt::print("  wrote {} (the evaluations so far, marked interrupted)\n", o.history);
  }
  if (!pick) {
    fmt::print("  no feasible point so far\n");
    return StopOnSignal::exit_status();
  }
  const Evaluation& best = pick->result.history[at];
  const auto& vars = pick->problem->variables();
  fmt::print("  best point so far (law {}, evaluation {}; {}):\n", pick->law, best.index, what);
  for (size_t i = 0; i < vars.size(); ++i)
    fmt::print("    {:<40} {:>12.5g}\n", vars[i].name, best.x[i]);
  fmt::print("    worst settling over its {} scenarios: {}\n", best.J.size(),
             settling_text(best.info[0]));
  if (!o.out.empty()) {
    std::filesystem::path file = o.out;
    file.replace_extension(".interrupted.toml");
    Case point = pick->problem->tuned(best.x);
    point.controller.law = pick->law;
    point.controller.force_period_s = pick->multiple * c.controller.position_period_s;
    point.expect = ExpectConfig{};  // no claim: nothing was verified as a whole
    const std::string head = fmt::format(
        "# INTERRUPTED vsfc optimize run ({}): NOT a tuned case. The best gains found before it "
        "stopped\n# (evaluation {}, worst settling {} over the {} scenarios it was evaluated "
        "on): {}.\n# Do not use them before vsfc optimize finishes, or vsfc verify and vsfc "
        "check pass them.\n",
        sig, best.index, settling_text(best.info[0]), best.J.size(), what);
    write_file_atomic(file.string(), head + dump_case(point));
    fmt::print(
        "  wrote {} (marked INTERRUPTED, no [expect] claims); {} keeps its previous "
        "content\n",
        file.string(), o.out);
  }
  fmt::print(
      "  the run does not resume: run the same command again to finish (the same seed and budget "
      "retrace the same evaluations)\n");
  return StopOnSignal::exit_status();
}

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
  const int jobs_given = jobs_flag(o.jobs);
  const int jobs =
      jobs_given > 0 ? jobs_given : static_cast<int>(std::thread::hardware_concurrency());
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
  const OptimizeConfig& oc = c.optimize;
  if (c.optimize.variable.empty())
    throw InputError(fmt::format("{}: [optimize] has no [[optimize.variable]] (key, min, max)",
                                 c.file.empty() ? "(case)" : c.file));
  // The law and the force period may be chosen too: one tuning per combination, then the best
  // whose hold-out passes.
  const std::vector<std::string> laws = laws_to_tune(c);
  const std::vector<double> multiples = periods_to_tune(c);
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
  const std::string name = c.file.empty() ? "(embedded paper Fig. 4 case)" : c.file;
  const long combos = static_cast<long>(laws.size() * multiples.size());
  const long budget = std::max(1L, oc.max_evals / combos);
  std::vector<Outcome> outcomes;
  StopOnSignal signals;
  const std::function<bool()> stop = [] { return StopOnSignal::requested(); };
  fmt::print("vsfc optimize: {}; {} law(s) x {} force period(s), {} evaluations each; {} threads\n",
             name, laws.size(), multiples.size(), budget, jobs);
  fmt::print(
      "  objective: the worst over the scenarios of J = settling time (spec band, last exit, "
      "interpolated) + {:g} x (integral of the error outside the band per unit step), s\n"
      "  constraints per scenario: settles within spec.settling_deadline_s = {:g} s; the rest of "
      "the spec{}{}\n",
      oc.regularisation, c.spec.settling_deadline_s,
      oc.require_verified ? " and condition 4 (Sarpturk) of vsfc verify" : "",
      oc.require_verified ? "; the sampled-loop certificate where it applies" : "");
  fmt::print(
      "  adaptive: after each solve, a re-check on {} Sobol points (seed {} + round), the "
      "corners and a {}-simulation worst-case search; up to {} violators become scenarios, up "
      "to {} rounds; then a hold-out of {} Sobol points (seed {}) that no round used\n",
      oc.recheck_samples, oc.recheck_seed, oc.search_evals, oc.added_per_round, oc.adaptive_rounds,
      oc.holdout_samples, oc.holdout_seed);
  for (const std::string& law : laws)
    for (double mult : multiples)
      if (outcomes.empty() || !outcomes.back().interrupted)
        outcomes.push_back(tune_one(c, law, mult, budget, combos > 1, o, stop));
  if (outcomes.back().interrupted) return finish_interrupted(c, outcomes, o, budget);
  // The trade-off table, and the choice.
  Outcome* pick = nullptr;
  if (combos > 1) {
    fmt::print("  {:<6} {:>10} {:>12} {:>22} {:>18}  {}\n", "law", "T_F (ms)", "feasible",
               "hold-out worst settling", "worst ripple (N)", "hold-out");
    for (auto& oc2 : outcomes)
      fmt::print("  {:<6} {:>10.4g} {:>12} {:>22} {:>18.4g}  {}\n", oc2.law,
                 1e3 * oc2.multiple * c.controller.position_period_s, oc2.feasible ? "yes" : "no",
                 oc2.claim_s ? settling_text(*oc2.claim_s) : "-", oc2.ripple,
                 oc2.holdout_ok ? "passes" : "FAILS");
  }
  for (auto& oc2 : outcomes)
    if (oc2.holdout_ok && oc2.claim_s && (!pick || *oc2.claim_s < *pick->claim_s)) pick = &oc2;
  if (combos > 1 && !o.plot.empty())
    write_tradeoff_plot(o.plot, laws, outcomes, c.controller.position_period_s);
  if (!pick) {
    for (auto& oc2 : outcomes)
      if (oc2.feasible && !o.history.empty() && &oc2 == &outcomes.front())
        write_file_atomic(o.history, history_csv(c, *oc2.problem, oc2.result, OptimizerOptions{}));
    fmt::print(
        "  NO TUNED CASE: no combination is feasible with a passing hold-out; nothing written but "
        "the history; widen the bounds, relax the spec or shrink the box\n");
    return kExitCheckFailed;
  }
  CaseProblem& problem = *pick->problem;
  const OptimizerResult& r = pick->result;
  const Evaluation& best = r.history[pick->best];
  const Evaluation& start = r.history.front();
  OptimizerOptions hopt;
  hopt.global = oc.algorithm, hopt.local = oc.local, hopt.seed = static_cast<uint64_t>(oc.seed);
  hopt.max_evals = budget;
  if (!o.history.empty()) write_file_atomic(o.history, history_csv(c, problem, r, hopt));
  fmt::print(
      "  chosen: law {}, force period {:.4g} ms; NLopt: {}; {}; {} evaluations in {:.1f} s\n",
      pick->law, 1e3 * pick->multiple * c.controller.position_period_s, r.global_result,
      r.local_result, r.history.size(), r.wall_s);
  fmt::print("  {:<40} {:>12} {:>12}   {}\n", "variable", "start", "tuned", "bounds");
  const auto& vars = problem.variables();
  std::vector<std::string> at_bound;
  for (size_t i = 0; i < vars.size(); ++i) {
    const double u = vars[i].unit(best.x[i]);
    if (u < 0.01 || u > 0.99)
      at_bound.push_back(fmt::format("{} at its {} {:.4g}", vars[i].name, u < 0.5 ? "min" : "max",
                                     u < 0.5 ? vars[i].lo : vars[i].hi));
    fmt::print("  {:<40} {:>12.5g} {:>12.5g}   [{:g}, {:g}]{}\n", vars[i].name, start.x[i],
               best.x[i], vars[i].lo, vars[i].hi, vars[i].log ? " log" : "");
  }
  fmt::print("  worst settling over the {} scenarios: start {}, tuned {} (evaluation {})\n",
             problem.scenarios(), settling_text(start.info[0]), settling_text(best.info[0]),
             best.index);
  // What limits it: the constraints closest to active.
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
  fmt::print("  what limits it: closest constraints {} (normalised slack, 0 = active)\n", lim);
  if (!at_bound.empty()) fmt::print("  variables at a bound: {}\n", fmt::join(at_bound, "; "));
  if (problem.certificate_applies()) {
    const Certificate cert = certify(pick->tuned);
    fmt::print("  sampled-loop certificate of the tuned case: {}\n", cert.summary());
  }
  if (!o.out.empty()) {
    Case tuned = pick->tuned;
    // The claim, measured on the hold-out, and what `vsfc check` re-checks: a hold-out sweep on a
    // seed no round used, with a 5 % margin on the measured worst settling, and the certificate.
    // The input's own expectations were about the input's gains: they go.
    const double claim = *pick->claim_s;
    tuned.expect = ExpectConfig{};
    if (const Certificate cert = certify(tuned); cert.applies)
      tuned.expect.certified = cert.certified;
    tuned.expect.holdout_samples = 100;
    tuned.expect.holdout_seed = oc.holdout_seed + 1000;
    tuned.expect.sweep_settling_time_s_max = std::ceil(claim * 1.05 * 100) / 100;
    std::string head = fmt::format(
        "# Tuned by vsfc optimize from {} (algorithm {} then {}, seed {}, {} evaluations, {} "
        "scenarios after the adaptive rounds).\n"
        "# Hold-out of {} Sobol points (seed {}), none of them a scenario: every point passes; "
        "worst settling {:.3f} s, worst overshoot {:.3g} %, worst steady ripple {:.4g} N.\n"
        "# [expect] re-checks {} other points (seed {}) against {:.2f} s.\n",
        name, oc.algorithm, oc.local, oc.seed, r.history.size(), problem.scenarios(),
        pick->holdout.points, oc.holdout_seed, claim, pick->overshoot, pick->ripple,
        tuned.expect.holdout_samples, tuned.expect.holdout_seed,
        tuned.expect.sweep_settling_time_s_max);
    write_file_atomic(o.out, head + dump_case(tuned));
    fmt::print("  wrote {}\n", o.out);
  }
  if (!o.history.empty()) fmt::print("  wrote {}\n", o.history);
  if (!o.plot.empty()) {
    write_optimize_plots(o.plot, problem, r, best);
    fmt::print("  wrote {}-convergence.svg, {}-transients.svg\n", o.plot, o.plot);
  }
  return kExitOk;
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
