// The files of `vsfc optimize`: the history CSV and the plots.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "vsfc/optimize/tune.hpp"
#include "vsfc/util/output.hpp"
#include "vsfc/util/svg.hpp"

namespace vsfc {

namespace {

std::string num(double v) {
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return fmt::format("{:.9g}", v);
}

}  // namespace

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

// One marker series per combination, coloured by law and shaded by period, named in the legend
// (labels beside close points would overlap).
void write_tradeoff_plot(const std::string& prefix, const std::vector<std::string>& laws,
                         const std::vector<TuningOutcome>& outcomes, double T_P) {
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
}

}  // namespace vsfc
