// `vsfc optimize`: the NLopt driver and the case problem (include/vsfc/optimize/optimize.hpp).
#include "vsfc/optimize/optimize.hpp"

#include <fmt/format.h>
#include <nlopt.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <future>
#include <map>
#include <thread>

#include "vsfc/control/controller.hpp"
#include "vsfc/io/case.hpp"
#include "vsfc/util/errors.hpp"

namespace vsfc {

double DecisionVariable::value(double u) const {
  u = std::clamp(u, 0.0, 1.0);
  if (log) return std::exp(std::log(lo) + u * (std::log(hi) - std::log(lo)));
  return lo + u * (hi - lo);
}

double DecisionVariable::unit(double v) const {
  v = std::clamp(v, lo, hi);
  if (log) return (std::log(v) - std::log(lo)) / (std::log(hi) - std::log(lo));
  return (v - lo) / (hi - lo);
}

// ---------------------------------------------------------------------------------------------
// The driver

namespace {

using Clock = std::chrono::steady_clock;

bool takes_constraints(const std::string& name) {
  return name == "isres" || name == "cobyla";
}

nlopt_algorithm algorithm_of(const std::string& name) {
  if (name == "direct_l") return NLOPT_GN_DIRECT_L;
  if (name == "crs2") return NLOPT_GN_CRS2_LM;
  if (name == "isres") return NLOPT_GN_ISRES;
  if (name == "sbplx") return NLOPT_LN_SBPLX;
  if (name == "neldermead") return NLOPT_LN_NELDERMEAD;
  if (name == "cobyla") return NLOPT_LN_COBYLA;
  if (name == "bobyqa") return NLOPT_LN_BOBYQA;
  throw InputError(fmt::format("unknown algorithm '{}'", name));
}

std::string display_name(const std::string& name) {
  static const std::map<std::string, std::string> names = {
      {"direct_l", "DIRECT-L"},      {"crs2", "CRS2-LM"},  {"isres", "ISRES"},  {"sbplx", "Sbplx"},
      {"neldermead", "Nelder-Mead"}, {"cobyla", "COBYLA"}, {"bobyqa", "BOBYQA"}};
  auto it = names.find(name);
  return it == names.end() ? name : it->second;
}

struct Driver {
  Driver(RobustProblem& p, const std::vector<DecisionVariable>& v, const OptimizerOptions& opt)
      : problem(p), vars(v), o(opt), limit(opt.max_evals) {}
  RobustProblem& problem;
  const std::vector<DecisionVariable>& vars;
  const OptimizerOptions& o;
  long limit;  ///< the current stage's last evaluation (history size)
  OptimizerResult res;
  Clock::time_point t0 = Clock::now();
  std::string stage;
  bool epigraph = false;
  double t_cap = 1;
  nlopt_opt current = nullptr;
  enum class Stop { kNone, kBudget, kTime, kInterrupted } stop = Stop::kNone;
  /// Every point evaluated so far: NLopt's methods revisit points (Sbplx re-evaluates its start,
  /// the epigraph's objective and constraints share one evaluation), a simulation is not cheap.
  std::map<std::vector<double>, size_t> seen;

  size_t n() const { return vars.size(); }
  double elapsed() const { return std::chrono::duration<double>(Clock::now() - t0).count(); }

  bool out_of_budget() {
    if (static_cast<long>(res.history.size()) >= limit) stop = Stop::kBudget;
    if (o.max_time_s > 0 && elapsed() >= o.max_time_s) stop = Stop::kTime;
    if (o.stop && o.stop()) stop = Stop::kInterrupted, res.interrupted = true;
    return stop != Stop::kNone;
  }

  static double finite(double v, double cap) {
    if (std::isnan(v)) return cap;
    return std::clamp(v, -cap, cap);
  }

  // Evaluates the normalised point u (size n), records it and returns its history index.
  size_t evaluate(const double* u) {
    std::vector<double> key(u, u + n());
    if (auto it = seen.find(key); it != seen.end()) return it->second;
    Evaluation e;
    e.index = static_cast<long>(res.history.size());
    e.stage = stage;
    e.x.resize(n());
    for (size_t i = 0; i < n(); ++i) e.x[i] = vars[i].value(u[i]);
    e.J.assign(problem.scenarios(), problem.objective_cap());
    e.g.assign(problem.constraint_names().size(), 1.0);
    problem.evaluate(e.x, e);
    const double cap = problem.objective_cap();
    e.objective = -kInf;
    for (double& j : e.J) j = finite(j, cap), e.objective = std::max(e.objective, j);
    double violation = 0;
    for (double& gi : e.g) gi = finite(gi, 1e3), violation += std::max(0.0, gi);
    e.feasible = violation == 0;
    e.penalised = e.objective + o.penalty * violation;
    res.history.push_back(std::move(e));
    const size_t k = res.history.size() - 1;
    const Evaluation& ek = res.history[k];
    if (ek.feasible && (!res.best || ek.objective < res.history[*res.best].objective)) res.best = k;
    if (ek.penalised < res.history[res.best_penalised].penalised) res.best_penalised = k;
    if (o.progress) o.progress(ek, res.best ? &res.history[*res.best] : nullptr, o.max_evals);
    seen.emplace(std::move(key), k);
    return k;
  }

  // NLopt callbacks (C API: NLopt 2.7.1's C++ API takes no captures).
  static double penalty_objective(unsigned, const double* u, double*, void* data) {
    auto& d = *static_cast<Driver*>(data);
    const bool cached = d.seen.count(std::vector<double>(u, u + d.n())) > 0;
    if (!cached && d.out_of_budget()) {
      nlopt_force_stop(d.current);
      return d.problem.objective_cap() * 10;
    }
    return d.res.history[d.evaluate(u)].penalised;
  }
  static double epigraph_objective(unsigned n, const double* u, double*, void* data) {
    auto& d = *static_cast<Driver*>(data);
    return u[n - 1] * d.t_cap;
  }
  static void epigraph_constraints(unsigned m, double* result, unsigned n, const double* u, double*,
                                   void* data) {
    auto& d = *static_cast<Driver*>(data);
    const bool cached = d.seen.count(std::vector<double>(u, u + n - 1)) > 0;
    if (!cached && d.out_of_budget()) {
      nlopt_force_stop(d.current);
      std::fill(result, result + m, 1.0);
      return;
    }
    const Evaluation& e = d.res.history[d.evaluate(u)];
    const double t = u[n - 1] * d.t_cap;
    size_t k = 0;
    for (double j : e.J) result[k++] = j - t;
    for (double gi : e.g) result[k++] = gi;
  }

  std::string run_stage(const std::string& name, long evals, std::vector<double>& u, bool local) {
    if (evals <= 0) return "";
    stage = local ? "local" : "global";
    epigraph = takes_constraints(name);
    const unsigned dim = static_cast<unsigned>(n() + (epigraph ? 1 : 0));
    nlopt_srand(o.seed);
    nlopt_opt opt = nlopt_create(algorithm_of(name), dim);
    current = opt;
    std::vector<double> lo(dim, 0.0), hi(dim, 1.0), x(u);
    nlopt_set_lower_bounds(opt, lo.data());
    nlopt_set_upper_bounds(opt, hi.data());
    // Our own budget stops the stage (force_stop); NLopt's maxeval is the same number.
    stop = Stop::kNone;
    limit = std::min(o.max_evals, static_cast<long>(res.history.size()) + evals);
    nlopt_set_maxeval(opt, static_cast<int>(epigraph ? 20 * evals : evals));
    if (o.max_time_s > 0) nlopt_set_maxtime(opt, std::max(1e-3, o.max_time_s - elapsed()));
    if (epigraph) {
      t_cap = problem.objective_cap();
      const Evaluation& from = res.history[res.best ? *res.best : res.best_penalised];
      x.push_back(std::min(1.0, from.objective / t_cap));
      nlopt_set_min_objective(opt, epigraph_objective, this);
      const unsigned m =
          static_cast<unsigned>(problem.scenarios() + problem.constraint_names().size());
      std::vector<double> tol(m, 1e-9);
      nlopt_add_inequality_mconstraint(opt, m, epigraph_constraints, this, tol.data());
    } else {
      nlopt_set_min_objective(opt, penalty_objective, this);
    }
    if (local) {
      // Derivative-free local methods: a first step of 10% of each range, gain resolution 1e-4.
      std::vector<double> dx(dim, 0.1);
      nlopt_set_initial_step(opt, dx.data());
      nlopt_set_xtol_rel(opt, 1e-4);
    }
    double f = 0;
    const nlopt_result r = nlopt_optimize(opt, x.data(), &f);
    nlopt_destroy(opt);
    current = nullptr;
    std::string words = display_name(name) + ": " + nlopt_result_words(r);
    if (r == NLOPT_FORCED_STOP && stop == Stop::kBudget) words += " (its evaluation budget used)";
    if (r == NLOPT_FORCED_STOP && stop == Stop::kTime) words += " (time limit reached)";
    if (r == NLOPT_FORCED_STOP && stop == Stop::kInterrupted) words += " (interrupted)";
    return words;
  }
};

}  // namespace

std::string OptimizerOptions::invalid() const {
  if (max_evals < 1) return fmt::format("--max-evals {}: must be >= 1", max_evals);
  // The names algorithm_of knows.
  static const char* const known[] = {"direct_l",   "crs2",   "isres", "sbplx",
                                      "neldermead", "cobyla", "bobyqa"};
  for (const std::string* name : {&global, &local})
    if (*name != "none" && std::find(std::begin(known), std::end(known), *name) == std::end(known))
      return fmt::format("unknown algorithm '{}'", *name);
  return "";
}

OptimizerResult run_optimizer(RobustProblem& problem, const std::vector<DecisionVariable>& vars,
                              const OptimizerOptions& o) {
  if (vars.empty()) throw InputError("optimize: no decision variables");
  if (const std::string why = o.invalid(); !why.empty()) throw InputError(why);
  for (const auto& v : vars)
    if (!(v.lo < v.hi) || (v.log && !(v.lo > 0)))
      throw InputError(
          fmt::format("optimize: variable {}: bad bounds [{}, {}]", v.name, v.lo, v.hi));
  Driver d(problem, vars, o);
  std::vector<double> u(vars.size(), 0.5);
  for (size_t i = 0; i < vars.size() && i < o.start.size(); ++i) u[i] = vars[i].unit(o.start[i]);
  d.stage = "start";
  d.evaluate(u.data());
  const long rest = o.max_evals - 1;
  long global = o.global == "none" ? 0 : rest;
  if (o.global != "none" && o.local != "none")
    global = std::lround(static_cast<double>(rest) * (1.0 - o.local_share));
  if (global > 0) d.res.global_result = d.run_stage(o.global, global, u, false);
  const long local = o.max_evals - static_cast<long>(d.res.history.size());
  if (o.local != "none" && local > 0 && !(o.max_time_s > 0 && d.elapsed() >= o.max_time_s) &&
      !d.res.interrupted) {
    const Evaluation& from = d.res.history[d.res.best ? *d.res.best : d.res.best_penalised];
    for (size_t i = 0; i < vars.size(); ++i) u[i] = vars[i].unit(from.x[i]);
    d.res.local_result = d.run_stage(o.local, local, u, true);
  }
  d.res.wall_s = d.elapsed();
  return d.res;
}

// ---------------------------------------------------------------------------------------------
// Tunable keys

namespace {

struct Slot {
  const char* key;
  std::vector<double>* (*list)(Case&);
  double* (*scalar)(Case&);
};

const std::vector<Slot>& slots() {
  static const std::vector<Slot> s = {
      {"controller.Kp_1_per_s2", [](Case& c) { return &c.controller.Kp_1_per_s2; }, nullptr},
      {"controller.Kv_1_per_s", [](Case& c) { return &c.controller.Kv_1_per_s; }, nullptr},
      {"controller.surface_time_constant_s",
       [](Case& c) { return &c.controller.surface_time_constant_s; }, nullptr},
      {"controller.surface_gain", [](Case& c) { return &c.controller.surface_gain; }, nullptr},
      {"controller.integrator_gain_m_per_N_s",
       [](Case& c) { return &c.controller.integrator_gain_m_per_N_s; }, nullptr},
      {"controller.filter2_time_constant_s",
       [](Case& c) { return &c.controller.filter2_time_constant_s; }, nullptr},
      {"controller.switching_gain_N", [](Case& c) { return &c.controller.switching_gain_N; },
       nullptr},
      {"controller.cont_delta_N", [](Case& c) { return &c.controller.cont_delta_N; }, nullptr},
      {"controller.boundary_layer_N", [](Case& c) { return &c.controller.boundary_layer_N; },
       nullptr},
      {"controller.st_k1", [](Case& c) { return &c.controller.st_k1; }, nullptr},
      {"controller.st_k2", [](Case& c) { return &c.controller.st_k2; }, nullptr},
      {"measurement.filter_time_constant_s", nullptr,
       [](Case& c) { return &c.measurement.filter_time_constant_s; }},
  };
  return s;
}

}  // namespace

std::vector<std::string> tunable_keys() {
  std::vector<std::string> out;
  for (const auto& s : slots()) out.push_back(s.key);
  return out;
}

TunableKey resolve_tunable(Case& c, const std::string& key) {
  TunableKey t;
  t.key = key;
  std::string name = key;
  const size_t br = key.find('[');
  if (br != std::string::npos) {
    name = key.substr(0, br);
    const size_t close = key.find(']', br);
    int idx = 0;
    try {
      if (close != key.size() - 1) throw std::invalid_argument("no ]");
      idx = std::stoi(key.substr(br + 1, close - br - 1));
    } catch (const std::exception&) {
      throw InputError(fmt::format("'{}': expected KEY or KEY[INDEX], INDEX from 1", key));
    }
    t.index = idx - 1;
  }
  for (const auto& s : slots()) {
    if (name != s.key) continue;
    for (const auto& k : case_keys())
      if (k.key == name) t.unit = k.unit;
    if (s.scalar) {
      if (t.index >= 0)
        throw InputError(fmt::format("'{}': {} is a number, not a list", key, name));
      t.scalar = s.scalar(c);
    } else {
      t.list = s.list(c);
      const int len = static_cast<int>(t.list->size());
      if (t.index >= len || t.index < -1 || (br != std::string::npos && t.index < 0))
        throw InputError(
            fmt::format("'{}': {} has {} entries; INDEX must be 1..{}", key, name, len, len));
    }
    return t;
  }
  throw InputError(
      fmt::format("'{}' is not a tunable key; tunable: {}", key, fmt::join(tunable_keys(), ", ")));
}

double tunable_value(Case& c, const std::string& key, std::optional<double> set) {
  TunableKey t = resolve_tunable(c, key);
  if (t.scalar) {
    if (set) *t.scalar = *set;
    return *t.scalar;
  }
  if (set) {
    if (t.index >= 0)
      (*t.list)[static_cast<size_t>(t.index)] = *set;
    else
      std::fill(t.list->begin(), t.list->end(), *set);
  }
  return t.list->empty() ? 0.0 : (*t.list)[static_cast<size_t>(std::max(0, t.index))];
}

// ---------------------------------------------------------------------------------------------
// The case problem

namespace {

void apply(Case& c, const std::vector<DecisionVariable>& vars, const std::vector<double>& x) {
  for (size_t i = 0; i < vars.size(); ++i) tunable_value(c, vars[i].name, x[i]);
}

double step_start(const Case& c) {
  return c.reference.segment.empty()
             ? 0.0
             : c.reference.segment[0].start_s + c.reference.segment[0].ramp_s;
}

}  // namespace

CaseProblem::CaseProblem(const Case& base, int jobs) : base_(base), cfg_(base.optimize) {
  jobs_ = jobs > 0 ? jobs : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const std::string file = base.file.empty() ? "(case)" : base.file;
  if (cfg_.variable.empty())
    throw InputError(
        fmt::format("{}: [optimize] has no [[optimize.variable]] (key, min, max); tunable keys: {}",
                    file, fmt::join(tunable_keys(), ", ")));
  Case lo_case = base, hi_case = base;
  for (size_t i = 0; i < cfg_.variable.size(); ++i) {
    const auto& v = cfg_.variable[i];
    const std::string at = fmt::format("optimize.variable[{}]", i + 1);
    const std::string where = base.where(at + ".key");
    try {
      resolve_tunable(lo_case, v.key);
    } catch (const InputError& e) {
      throw InputError(fmt::format("{}: {}.key = {}", where, at, e.what()));
    }
    if (!std::isfinite(v.min) || !std::isfinite(v.max) || !(v.min < v.max))
      throw InputError(
          fmt::format("{}: {} ({}): empty bounds [min, max] = [{}, {}]; need min < "
                      "max, both finite",
                      base.where(at + ".min"), at, v.key, v.min, v.max));
    if (v.log && !(v.min > 0))
      throw InputError(fmt::format("{}: {} ({}): log = true needs min > 0, got min = {}",
                                   base.where(at + ".min"), at, v.key, v.min));
    for (size_t k = 0; k < i; ++k)
      if (cfg_.variable[k].key == v.key)
        throw InputError(fmt::format("{}: {}: key {} appears twice", where, at, v.key));
    vars_.push_back({v.key, v.min, v.max, v.log});
    tunable_value(lo_case, v.key, v.min);
    tunable_value(hi_case, v.key, v.max);
  }
  // Both bound corners must be valid cases: the reader's ranges and the controller's
  // cross-checks name the key that a bound breaks.
  for (const Case* c : {&lo_case, &hi_case}) {
    try {
      const Case round = load_case_text(dump_case(*c), file);
      (void)controller_params(round);
    } catch (const InputError& e) {
      throw InputError(
          fmt::format("{}: [optimize] bounds: with every variable at its {} the case "
                      "is invalid: {}",
                      file, c == &lo_case ? "min" : "max", e.what()));
    }
  }
  // Scenarios: the nominal case, the corners of the [verify] box, Latin hypercube points.
  box_ = verify_box(base);
  Case nominal = base;
  if (cfg_.duration_s > 0) nominal.simulate.duration_s = cfg_.duration_s;
  const double t_step = step_start(nominal);
  nominal.simulate.duration_s = spec_duration_s(nominal);
  horizon_s_ = nominal.simulate.duration_s - t_step;
  cert_applies_ = certificate_not_applicable(base).empty();
  if (!(horizon_s_ > 0))
    throw InputError(fmt::format("{}: optimize.duration_s = {} s ends before the step at {} s",
                                 file, nominal.simulate.duration_s, t_step));
  scenarios_.push_back(nominal);
  labels_.push_back("nominal");
  std::vector<double> nominal_values;
  for (const auto& name : box_.names) {
    if (name == "environment.stiffness_N_per_m")
      nominal_values.push_back(base.environment.stiffness_N_per_m);
    else if (name == "environment.damping_N_s_per_m")
      nominal_values.push_back(base.environment.damping_N_s_per_m);
    else
      nominal_values.push_back(std::nan(""));
  }
  values_.push_back(nominal_values);
  const int d = box_.dims();
  const long corners = method_size("corners", 0, d);
  for (long i = 0; i < corners; ++i) {
    std::vector<double> values;
    Case s = sample_case(nominal, box_, unit_point("corners", 0, corners, i, d), i, values);
    scenarios_.push_back(std::move(s));
    labels_.push_back(fmt::format("corner {}", i + 1));
    values_.push_back(values);
  }
  const long K = cfg_.interior_scenarios;
  for (long i = 0; i < K; ++i) {
    std::vector<double> values;
    Case s =
        sample_case(nominal, box_, unit_point("lhs", static_cast<uint64_t>(cfg_.seed), K, i, d),
                    corners + i, values);
    scenarios_.push_back(std::move(s));
    labels_.push_back(fmt::format("lhs {}", i + 1));
    values_.push_back(values);
  }
}

std::vector<std::string> CaseProblem::constraint_names() const {
  std::vector<std::string> n;
  for (const auto& l : labels_) {
    n.push_back("settles[" + l + "]");
    n.push_back((cfg_.require_verified ? "verified[" : "spec[") + l + "]");
  }
  if (cfg_.require_verified && cert_applies_) n.push_back("certificate");
  return n;
}

std::vector<std::string> CaseProblem::info_names() const {
  return {"worst_settling_s", "worst_overshoot_pct", "worst_ripple_pp_N", "min_margin_1",
          "certificate_violation_1"};
}

void CaseProblem::add_scenario(const std::vector<double>& values, const std::string& label) {
  std::vector<double> u(values.size()), v;
  for (size_t j = 0; j < values.size(); ++j) {
    const double w = box_.hi[j] - box_.lo[j];
    u[j] = w > 0 ? (values[j] - box_.lo[j]) / w : 0.5;
  }
  scenarios_.push_back(
      sample_case(scenarios_.front(), box_, u, static_cast<long>(scenarios_.size()), v));
  labels_.push_back(label);
  values_.push_back(v);
}

double CaseProblem::objective_cap() const {
  // Not settled: the horizon plus one second, plus the capped tie-breaker.
  return horizon_s_ + 1.0 + cfg_.regularisation * 10.0 * horizon_s_;
}

std::vector<double> CaseProblem::start() const {
  Case c = base_;
  std::vector<double> x;
  for (const auto& v : vars_) x.push_back(tunable_value(c, v.name));
  return x;
}

Case CaseProblem::tuned(const std::vector<double>& x) const {
  Case c = base_;
  apply(c, vars_, x);
  return c;
}

Case CaseProblem::scenario_case(size_t j, const std::vector<double>& x) const {
  Case c = scenarios_.at(j);
  apply(c, vars_, x);
  return c;
}

bool CaseProblem::evaluate_scenarios(const std::vector<Case>& cases, const std::vector<double>& x,
                                     std::vector<Detail>& out, std::vector<double>* J,
                                     const Certificate* cert, bool stoppable) const {
  out.assign(cases.size(), Detail{});
  if (J) J->assign(cases.size(), objective_cap());
  const double Ks18 = matched_surface_gain(tuned(x));
  std::atomic<size_t> next{0};
  std::atomic<bool> stopped{false};
  auto worker = [&] {
    for (;;) {
      // A check stops between points; an optimizer evaluation is never cut (its numbers would
      // be wrong): the driver stops between evaluations.
      const size_t k = next++;
      if (k >= cases.size()) return;
      if (stoppable && stop_ && stop_()) {  // case k is not run: the check has no verdict
        stopped = true;
        return;
      }
      Detail& d = out[k];
      try {
        Case s = cases[k];
        apply(s, vars_, x);
        const SampleResult r =
            evaluate_sample(s, static_cast<long>(k), {}, Ks18, cert, SampleDepth::kVerdict);
        d.error = r.error;
        d.settling_s = r.metrics.settling_time_s;
        d.deadline_s = s.spec.settling_deadline_s;
        d.overshoot_pct = r.metrics.overshoot_pct;
        d.ripple_pp_N = r.metrics.steady_ripple_pp_N;
        d.band_excess_s = r.metrics.band_excess_s;
        // Settling is its own (continuous) constraint; the rest of the spec and, if required,
        // condition 4 (Sarpturk, the one that decides in verify) make the other.
        const double sm = spec_margin(r, false);
        d.margin = cfg_.require_verified ? std::min(conditions_margin(r), sm) : sm;
        const double scale[4] = {r.scale_N_s, r.scale_N_s, r.scale_N,
                                 std::max(1e-9, r.band_predicted_N)};
        double lowest = kInf;
        // What limits this scenario: the smallest normalised margin of condition 4 and the spec
        // items after settling.
        lowest = r.conditions[3].min_margin / scale[3];
        d.limiting = "condition 4 Sarpturk";
        for (int i = 1; i < kSpecItems; ++i) {
          const SpecItem& it = r.spec[static_cast<size_t>(i)];
          if (!std::isfinite(it.limit)) continue;
          const double m = i >= 4 ? (it.value > 0 ? -it.value : 1.0)
                                  : (it.limit - it.value) / std::max(it.limit, 1e-12);
          if (m < lowest) lowest = m, d.limiting = std::string("spec ") + kSpecNames[i];
        }
        d.pass = r.pass;
        d.contradictions = r.contradictions;
        if (!d.error.empty()) continue;
        const double excess = std::min(r.metrics.band_excess_s, 10.0 * horizon_s_);
        if (J)
          (*J)[k] =
              (d.settling_s ? *d.settling_s : horizon_s_ + 1.0) + cfg_.regularisation * excess;
      } catch (const std::exception& e) {
        d.error = e.what();  // a candidate that cannot even run is infeasible, never a crash
      }
    }
  };
  std::vector<std::thread> pool;
  const int n = std::min<int>(jobs_, static_cast<int>(cases.size()));
  for (int j = 0; j < n; ++j) pool.emplace_back(worker);
  for (auto& t : pool) t.join();
  return !stopped;
}

void CaseProblem::evaluate(const std::vector<double>& x, Evaluation& e) {
  // The candidate's certificate needs no scenario: with more than one thread it is computed
  // beside them, and its grid points fill the cores the last scenarios leave idle.
  const bool want_cert = cfg_.require_verified && cert_applies_;
  std::future<Certificate> cert;
  if (want_cert && jobs_ > 1)
    cert = std::async(std::launch::async, [this, &x] { return certify(tuned(x), jobs_); });
  evaluate_scenarios(scenarios_, x, detail_, &e.J);
  e.g.clear();
  double worst_ts = 0, worst_ov = 0, worst_rp = 0, min_margin = kInf;
  for (const auto& d : detail_) {
    const bool ok = d.error.empty();
    // Not settled: the mean normalised error outside the band, so the violation shrinks as the
    // response approaches settling (a bare 1 would be a plateau for the local methods); settled:
    // by how much it beats the deadline.
    e.g.push_back(!ok ? 1.0
                  : d.settling_s
                      ? std::clamp((*d.settling_s - d.deadline_s) / d.deadline_s, -1.0, 10.0)
                      : std::clamp(d.band_excess_s / horizon_s_, 1e-3, 10.0));
    e.g.push_back(ok ? std::clamp(-d.margin, -1.0, 10.0) : 1.0);
    worst_ts = std::max(worst_ts, ok && d.settling_s ? *d.settling_s : kInf);
    worst_ov = std::max(worst_ov, d.overshoot_pct);
    worst_rp = std::max(worst_rp, d.ripple_pp_N);
    min_margin = std::min(min_margin, ok ? d.margin : -kInf);
  }
  double cert_violation = std::nan("");
  if (want_cert) {
    try {
      cert_violation = certificate_violation(cert.valid() ? cert.get() : certify(tuned(x), jobs_));
      e.g.push_back(std::isnan(cert_violation) ? 1.0 : cert_violation);
    } catch (const std::exception&) {
      e.g.push_back(1.0);
    }
  }
  e.info = {worst_ts, worst_ov, worst_rp, min_margin, cert_violation};
}

CaseProblem::Check CaseProblem::check(const std::vector<double>& x, const std::string& method,
                                      long n, uint64_t seed) const {
  const int d = box_.dims();
  const long N = method_size(method, n, d);
  std::vector<std::vector<double>> values;
  for (long i = 0; i < N; ++i) {
    std::vector<double> v;
    (void)sample_case(scenarios_.front(), box_, unit_point(method, seed, N, i, d), i, v);
    values.push_back(v);
  }
  return check_points(x, values);
}

CaseProblem::Check CaseProblem::check_points(const std::vector<double>& x,
                                             const std::vector<std::vector<double>>& values) const {
  Check out;
  if (values.empty()) return out;
  std::vector<Case> cases;
  for (size_t i = 0; i < values.size(); ++i) {
    std::vector<double> u(values[i].size()), v;
    for (size_t j = 0; j < u.size(); ++j) {
      const double w = box_.hi[j] - box_.lo[j];
      u[j] = w > 0 ? (values[i][j] - box_.lo[j]) / w : 0.5;
    }
    cases.push_back(sample_case(scenarios_.front(), box_, u, static_cast<long>(i), v));
  }
  // A re-check point is judged as a verify sample: the spec, condition 4, and no contradiction of
  // the certificate (where it applies).
  std::vector<Detail> detail;
  const Certificate cert = certify(tuned(x), jobs_);
  if (!evaluate_scenarios(cases, x, detail, nullptr, &cert, true)) {
    out.interrupted = true;  // some points were not run: no verdict
    return out;
  }
  out.points = static_cast<long>(values.size());
  double worst = 0;
  bool all_settle = true;
  for (size_t k = 0; k < detail.size(); ++k) {
    const Detail& dd = detail[k];
    std::string why;
    if (!dd.error.empty())
      why = dd.error;
    else if (!dd.settling_s)
      why = "does not settle";
    else if (*dd.settling_s > dd.deadline_s)
      why =
          fmt::format("settles in {:.4g} s > the deadline {:.4g} s", *dd.settling_s, dd.deadline_s);
    else if (!dd.pass)
      why = dd.contradictions.empty()
                ? fmt::format("{} fails (normalised margin {:.3g})", dd.limiting, dd.margin)
                : "contradicts the certificate: " + dd.contradictions;
    if (!why.empty()) {
      ++out.failed;
      const double m = !dd.error.empty() ? -10.0
                       : dd.settling_s
                           ? std::min(dd.margin, (dd.deadline_s - *dd.settling_s) / dd.deadline_s)
                           : -1.0 - dd.band_excess_s;
      out.violators.push_back({m, values[k]});
      if (out.first_failure.empty())
        out.first_failure =
            fmt::format("point {} [{:.6g}]: {}", k + 1, fmt::join(values[k], ", "), why);
    }
    if (!dd.settling_s || !dd.error.empty()) {
      all_settle = false;
      out.worst_values = values[k];
    } else if (*dd.settling_s > worst && all_settle) {
      worst = *dd.settling_s;
      out.worst_values = values[k];
    }
    out.worst_overshoot_pct = std::max(out.worst_overshoot_pct, dd.overshoot_pct);
    out.worst_ripple_pp_N = std::max(out.worst_ripple_pp_N, dd.ripple_pp_N);
  }
  std::sort(out.violators.begin(), out.violators.end(),
            [](const auto& a, const auto& b) { return a.first < b.first; });
  if (all_settle) out.worst_settling_s = worst;
  return out;
}

}  // namespace vsfc
