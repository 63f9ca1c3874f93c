// `vsfc optimize CASE`: robust gain tuning (docs/optimize.md).
#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <thread>

#include "commands.hpp"
#include "default_case.hpp"
#include "vsfc/io/case.hpp"
#include "vsfc/io/errors.hpp"
#include "vsfc/io/output.hpp"
#include "vsfc/io/svg.hpp"
#include "vsfc/optimize/optimize.hpp"

namespace vsfc::cli {

namespace {

struct OptimizeOptions {
  std::string file, algorithm, local, out, history, plot;
  long max_evals = -1, seed = -1;
  double max_time = -1;
  int jobs = 0;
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
    for (double v : e.J) add(v);
    for (double v : e.g) add(v);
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
  if (o.max_evals == 0 || o.max_evals < -1)
    throw InputError(fmt::format("--max-evals {}: must be >= 1", o.max_evals));
  if (o.max_evals > 0) c.optimize.max_evals = o.max_evals;
  if (o.seed >= 0) c.optimize.seed = o.seed;
  if (o.max_time >= 0) c.optimize.max_time_s = o.max_time;
  if (!(o.max_time >= -1) || (o.max_time < 0 && o.max_time != -1))
    throw InputError(fmt::format("--max-time {}: must be >= 0 s", o.max_time));
  if (c.optimize.algorithm == "none" && c.optimize.local == "none")
    throw InputError("--algorithm none with --local none: nothing to run");
  CaseProblem problem(c, o.jobs);
  const int jobs = o.jobs > 0 ? o.jobs : static_cast<int>(std::thread::hardware_concurrency());

  OptimizerOptions opt;
  opt.global = c.optimize.algorithm;
  opt.local = c.optimize.local;
  opt.max_evals = c.optimize.max_evals;
  opt.max_time_s = c.optimize.max_time_s;
  opt.local_share = c.optimize.local_share;
  opt.seed = static_cast<uint64_t>(c.optimize.seed);
  opt.penalty = c.optimize.penalty_s;
  opt.start = problem.start();
  const bool tty = ::isatty(2);
  if (!o.quiet)
    opt.progress = [tty](const Evaluation& e, const Evaluation* best, long budget) {
      const std::string b =
          best ? fmt::format("best feasible {:.4f} s", best->objective) : "no feasible point yet";
      const std::string ts = e.info.empty() ? "" : settling_text(e.info[0]);
      if (tty)
        fmt::print(stderr, "\r  optimize: {:>4}/{} [{:<6}] this {:.4f} s ({}){}; {}    ",
                   e.index + 1, budget, e.stage, e.objective, ts, e.feasible ? "" : ", infeasible",
                   b);
      else if ((e.index + 1) % std::max(1L, budget / 20) == 0 || e.index + 1 == budget)
        fmt::print(stderr, "  optimize: {}/{} evaluations ({}); {}\n", e.index + 1, budget, e.stage,
                   b);
    };
  const std::string name = c.file.empty() ? "(embedded paper Fig. 4 case)" : c.file;
  fmt::print("vsfc optimize: {} (law {}, force period {:.4g} ms, position period {:.4g} ms)\n",
             name, c.controller.law, 1e3 * c.controller.force_period_s,
             1e3 * c.controller.position_period_s);
  const VerifyBox& box = problem.box();
  fmt::print(
      "  scenarios: {} (the nominal case, the {} corners of the [verify] box {}, {} Latin "
      "hypercube points with seed {})\n",
      problem.scenarios(), 1L << box.dims(), fmt::join(box.names, " x "),
      c.optimize.interior_scenarios, c.optimize.seed);
  fmt::print(
      "  objective: the worst over the scenarios of J = settling time ({:g}% band, last exit, "
      "interpolated) + {:g} x (integral of the error outside the band per unit step), s\n",
      c.simulate.settle_band_pct, c.optimize.regularisation);
  fmt::print("  constraints per scenario: overshoot <= {:g} %{}, settles{}\n",
             c.optimize.overshoot_pct_max,
             std::isfinite(c.optimize.chatter_pp_N_max)
                 ? fmt::format(", chattering <= {:g} N", c.optimize.chatter_pp_N_max)
                 : "",
             c.optimize.require_verified
                 ? "; conditions 2-4 of vsfc verify hold; (22') certified over the box"
                 : "");
  fmt::print(
      "  algorithms: {} then {}; {} evaluations at most{}; {} threads\n", c.optimize.algorithm,
      c.optimize.local, c.optimize.max_evals,
      c.optimize.max_time_s > 0 ? fmt::format(", {:g} s at most", c.optimize.max_time_s) : "",
      jobs);

  const OptimizerResult r = run_optimizer(problem, problem.variables(), opt);
  if (!o.quiet && tty) fmt::print(stderr, "\n");
  if (!o.history.empty()) write_file_atomic(o.history, history_csv(c, problem, r, opt));

  std::vector<std::string> stage_words;
  for (const std::string* w : {&r.global_result, &r.local_result})
    if (!w->empty()) stage_words.push_back(*w);
  const std::string stages = fmt::format("{}", fmt::join(stage_words, "; "));
  fmt::print("  NLopt: {}\n  evaluations: {} in {:.1f} s ({:.3f} s each, {} scenarios each)\n",
             stages, r.history.size(), r.wall_s, r.wall_s / static_cast<double>(r.history.size()),
             problem.scenarios());
  const Evaluation& start = r.history.front();
  if (!r.best) {
    const Evaluation& bp = r.history[r.best_penalised];
    std::string worst;
    for (size_t i = 0; i < bp.g.size(); ++i)
      if (bp.g[i] > 0) worst += fmt::format(" {} ({:.3g})", problem.constraint_names()[i], bp.g[i]);
    fmt::print(
        "  NO FEASIBLE POINT: every evaluation violates a constraint; the least violating "
        "(evaluation {}) breaks:{}\n  nothing written but the history; widen the bounds or "
        "relax the limits\n",
        bp.index, worst);
    return kExitCheckFailed;
  }
  const Evaluation& best = r.history[*r.best];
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
  const double ts_start = start.info[0], ts_best = best.info[0];
  fmt::print("  worst settling time over the {} scenarios: start {}, tuned {} (evaluation {})\n",
             problem.scenarios(), settling_text(ts_start), settling_text(ts_best), best.index);
  fmt::print("  worst overshoot {:.3g} %, worst chattering {:.4g} N peak to peak\n", best.info[1],
             best.info[2]);
  if (c.controller.law == "sign" || c.controller.law == "cont")
    fmt::print(
        "  against the paper: its sign law (Fig. 4) settles in about 2.1 s, its continuous law "
        "(Fig. 5) in about 1.4 s; tuned worst case {} = {:.1f}x and {:.1f}x faster\n",
        settling_text(ts_best), 2.1 / ts_best, 1.4 / ts_best);
  if (c.optimize.require_verified)
    fmt::print("  certificate of (22') over the box: certified, smallest margin {:.4g} N/s\n",
               best.info[4]);
  // What limits the result: the constraints closest to active and the variables at a bound.
  std::vector<std::pair<double, std::string>> close;
  const auto names = problem.constraint_names();
  for (size_t i = 0; i < best.g.size(); ++i)
    if (names[i].rfind("settles", 0) != 0) close.push_back({-best.g[i], names[i]});
  std::sort(close.begin(), close.end());
  // The per-scenario detail of the best point names the verify condition behind "verified[...]".
  Evaluation again = best;
  problem.evaluate(best.x, again);
  const char* cond_names[5] = {"", "", "condition 2 (22')", "condition 3 Filippov existence",
                               "condition 4 Sarpturk"};
  auto explain = [&](const std::string& cname) {
    if (cname.rfind("verified[", 0) != 0) return std::string();
    for (size_t j = 0; j < problem.scenarios(); ++j)
      if (cname == "verified[" + problem.label(j) + "]")
        return fmt::format("; {}", cond_names[problem.last_detail()[j].limiting]);
    return std::string();
  };
  std::string lim;
  for (size_t i = 0; i < std::min<size_t>(3, close.size()); ++i)
    lim += fmt::format("{}{} (slack {:.3g}{})", i ? ", " : "", close[i].second, close[i].first,
                       explain(close[i].second));
  fmt::print("  what limits it: closest constraints {} (normalised slack, 0 = active)\n", lim);
  // The fastest candidate that was rejected, and why: what stands between the result and faster.
  const Evaluation* faster = nullptr;
  for (const auto& e : r.history)
    if (!e.feasible && std::isfinite(e.info[0]) && e.info[0] < ts_best &&
        (!faster || e.info[0] < faster->info[0]))
      faster = &e;
  if (faster) {
    std::vector<std::pair<double, std::string>> v;
    for (size_t i = 0; i < faster->g.size(); ++i)
      if (faster->g[i] > 0) v.push_back({-faster->g[i], names[i]});
    std::sort(v.begin(), v.end());
    std::string why;
    for (size_t i = 0; i < std::min<size_t>(4, v.size()); ++i)
      why += fmt::format("{}{} ({:.3g})", i ? ", " : "", v[i].second, -v[i].first);
    fmt::print(
        "  fastest rejected candidate: evaluation {}, worst settling {}, rejected for {} "
        "(normalised violation; {} constraints violated)\n",
        faster->index, settling_text(faster->info[0]), why, v.size());
  }
  if (!at_bound.empty()) fmt::print("  variables at a bound: {}\n", fmt::join(at_bound, "; "));

  const CaseProblem::Check chk = problem.check_grid(best.x, c.optimize.check_samples);
  if (chk.points > 0)
    fmt::print(
        "  re-check on a {}-point grid of the box (not used by the optimizer): worst settling {}, "
        "worst overshoot {:.3g} %, {} of {} points fail{}{}\n",
        chk.points, chk.worst_settling_s ? settling_text(*chk.worst_settling_s) : "does not settle",
        chk.worst_overshoot_pct, chk.failed, chk.points, chk.failed ? ": " : "", chk.first_failure);

  if (!o.out.empty()) {
    const Case tuned = problem.tuned(best.x);
    std::string head = fmt::format(
        "# Tuned by vsfc optimize from {} (algorithm {} then {}, seed {}, {} evaluations).\n"
        "# Worst settling time over its {} scenarios: {} (start: {}).\n",
        name, c.optimize.algorithm, c.optimize.local, c.optimize.seed, r.history.size(),
        problem.scenarios(), settling_text(ts_best), settling_text(ts_start));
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
  s->add_option("--max-evals", o->max_evals,
                "Candidate evaluations in all (default: optimize.max_evals)");
  s->add_option("--max-time", o->max_time, "Wall-time limit, s (default: optimize.max_time_s)");
  s->add_option("--seed", o->seed,
                "Seed of the scenarios and of crs2/isres (default: optimize.seed)");
  s->add_option("--jobs", o->jobs, "Threads for a candidate's scenarios (default: all cores)");
  s->add_option("-o,--output", o->out, "The tuned case (TOML)");
  s->add_option("--history", o->history, "Every evaluation as CSV");
  s->add_option("--plot", o->plot, "PREFIX-convergence.svg and PREFIX-transients.svg");
  s->add_flag("-q,--quiet", o->quiet, "No progress on stderr");
  add_set_option(*s, o->sets);
  s->callback([&run, o] { run = [o] { return run_optimize(*o); }; });
}

}  // namespace vsfc::cli
