#pragma once
// `vsfc optimize`: robust gain tuning with NLopt (docs/optimize.md).
//
// Two layers. The driver (`run_optimizer`) knows nothing about robots: it minimises the worst of
// a set of scenario objectives J_j(p) subject to normalised constraints g_i(p) <= 0 over a box of
// decision variables, with a global stage and a local polish, and keeps the best feasible point
// itself (NLopt 2.7.1's COBYLA may return a worse last point). The case problem
// (`CaseProblem`) evaluates a candidate by simulating and verifying every scenario of a case.
//
// Formulations: algorithms that take nonlinear constraints (ISRES, COBYLA) get the epigraph form
//   min t  s.t.  J_j(p) - t <= 0 (every scenario j),  g_i(p) <= 0,
// over (p, t); the bounds-only algorithms (DIRECT-L, CRS2, Sbplx, Nelder-Mead, BOBYQA) get the
// same problem as the exact penalty  max_j J_j(p) + rho sum_i max(0, g_i(p)).
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "vsfc/case/assemble.hpp"
#include "vsfc/verify/verify.hpp"

namespace vsfc {

/// A decision variable of the driver: physical bounds, optionally searched on a log scale.
struct DecisionVariable {
  std::string name;  ///< e.g. controller.surface_gain (units in the key name)
  double lo = 0, hi = 1;
  bool log = false;
  /// Physical value of the normalised coordinate u in [0, 1], and back (clamped).
  double value(double u) const;
  double unit(double value) const;
};

/// One evaluated candidate.
struct Evaluation {
  long index = 0;            ///< 0: the start point; then in evaluation order
  std::string stage;         ///< start | global | local | check
  std::vector<double> x;     ///< physical values of the decision variables
  std::vector<double> J;     ///< per-scenario objective, s (finite)
  std::vector<double> g;     ///< normalised constraints, feasible when <= 0 (finite)
  std::vector<double> info;  ///< problem-specific report columns (RobustProblem::info_names)
  double objective = 0;      ///< max_j J_j, s
  double penalised = 0;      ///< objective + rho sum max(0, g_i), s
  bool feasible = false;     ///< every g_i <= 0
};

/// What the driver optimises. evaluate() must fill J (scenarios() values) and g
/// (constraint_names().size() values) with finite numbers; it may be called from one thread at
/// a time (it may use threads inside).
class RobustProblem {
 public:
  virtual ~RobustProblem() = default;
  virtual size_t scenarios() const = 0;
  virtual std::vector<std::string> constraint_names() const = 0;
  virtual std::vector<std::string> info_names() const { return {}; }
  /// An upper bound of every J_j (the epigraph variable's range), s.
  virtual double objective_cap() const = 0;
  virtual void evaluate(const std::vector<double>& x, Evaluation& e) = 0;
};

struct OptimizerOptions {
  std::string global = "direct_l";  ///< direct_l | crs2 | isres | none
  std::string local = "sbplx";      ///< sbplx | neldermead | cobyla | bobyqa | none
  long max_evals = 300;             ///< evaluations in all, the start point included
  double max_time_s = 0;            ///< 0: none
  double local_share = 0.4;
  uint64_t seed = 1;
  double penalty = 10.0;      ///< rho, s per unit of normalised violation
  std::vector<double> start;  ///< physical start point (clamped into the bounds)
  /// Called after every evaluation (progress display); may be empty.
  std::function<void(const Evaluation&, const Evaluation* best_feasible, long budget)> progress;
  /// Polled before every evaluation: true ends the run there (OptimizerResult::interrupted).
  std::function<bool()> stop;
  /// What is wrong with these options ("" when nothing): a budget below one evaluation, or an
  /// algorithm name the driver does not know (run_optimizer throws InputError with this text).
  std::string invalid() const;
};

struct OptimizerResult {
  std::vector<Evaluation> history;          ///< every evaluation, in order (history[0]: the start)
  std::optional<size_t> best;               ///< the best feasible evaluation (lowest objective)
  size_t best_penalised = 0;                ///< the lowest penalised objective (feasible or not)
  std::string global_result, local_result;  ///< NLopt's result codes in words ("" if not run)
  double wall_s = 0;
  bool interrupted = false;  ///< OptimizerOptions::stop ended it (the history is what was done)
};

/// Runs the start point, the global stage, then the local polish from the best point so far.
/// Deterministic for a given seed unless max_time_s cuts it. Throws InputError for no
/// variables, invalid options (OptimizerOptions::invalid) or bad variable bounds.
OptimizerResult run_optimizer(RobustProblem& problem, const std::vector<DecisionVariable>& vars,
                              const OptimizerOptions& o);

/// A tunable case key: the decision variable of [optimize] variable i, resolved (docs/optimize.md
/// lists the keys). Throws InputError naming the key, its file:line and what is allowed.
struct TunableKey {
  std::string key;  ///< as written (with its index)
  std::string unit;
  std::vector<double>* list = nullptr;  ///< the list in a Case it resolves to, or
  double* scalar = nullptr;             ///< the scalar
  int index = -1;                       ///< -1: every entry of the list
};
TunableKey resolve_tunable(Case& c, const std::string& key);
/// Every key `vsfc optimize` can tune.
std::vector<std::string> tunable_keys();
/// Sets (every entry, or the indexed entry, of) a tunable key; returns its current value when
/// called with std::nullopt (the indexed entry, or the first of the list).
double tunable_value(Case& c, const std::string& key, std::optional<double> set = std::nullopt);

/// The scenarios and limits of a case's [optimize] section, evaluated in parallel threads.
class CaseProblem : public RobustProblem {
 public:
  /// Validates the section (bounds, keys, that both bound corners load as a valid case) and
  /// builds the scenarios: the nominal case, the corners of the [verify] box, and
  /// interior_scenarios Latin hypercube points (seeded). jobs 0: all cores.
  CaseProblem(const Case& base, int jobs);
  size_t scenarios() const override { return scenarios_.size(); }
  std::vector<std::string> constraint_names() const override;
  std::vector<std::string> info_names() const override;
  double objective_cap() const override;
  void evaluate(const std::vector<double>& x, Evaluation& e) override;

  const std::vector<DecisionVariable>& variables() const { return vars_; }
  std::vector<double> start() const;  ///< the base case's values of the variables
  /// The base case (as loaded, its own duration) with the decision variables set to x.
  Case tuned(const std::vector<double>& x) const;
  /// Scenario j: its label and box coordinates ("nominal", "corner 3", "lhs 2").
  const std::string& label(size_t j) const { return labels_[j]; }
  const std::vector<double>& box_values(size_t j) const { return values_[j]; }
  const VerifyBox& box() const { return box_; }
  /// The case of scenario j with the variables set to x (for plots and replays).
  Case scenario_case(size_t j, const std::vector<double>& x) const;
  /// Per-scenario detail of the last evaluate() call.
  struct Detail {
    std::optional<double> settling_s;
    double overshoot_pct = 0, ripple_pp_N = 0, margin = 0, band_excess_s = 0;
    double deadline_s = 0;  ///< the spec's settling deadline
    bool pass = false;
    /// What limits it: "condition 2", "condition 3", "condition 4" or a spec item's name.
    std::string limiting;
    std::string contradictions;  ///< certified bounds the trajectory violates (checks only)
    std::string error;
  };
  const std::vector<Detail>& last_detail() const { return detail_; }
  /// Adds a scenario (box coordinates values) to every later evaluation.
  void add_scenario(const std::vector<double>& values, const std::string& label);
  /// Re-checks x on points of the box the optimizer does not use: worst settling time (nullopt:
  /// some point does not settle), how many points fail, and the failing points, worst first.
  struct Check {
    long points = 0, failed = 0;
    std::optional<double> worst_settling_s;
    double worst_overshoot_pct = 0, worst_ripple_pp_N = 0;
    std::vector<double> worst_values;  ///< box coordinates of the slowest point
    std::string first_failure;
    std::vector<std::pair<double, std::vector<double>>> violators;  ///< (margin, values)
    bool interrupted = false;  ///< set_stop's predicate stopped it: no verdict
  };
  /// The points: `method` (sobol, corners, grid) with N points and the seed.
  Check check(const std::vector<double>& x, const std::string& method, long N, uint64_t seed) const;
  /// The same over explicit box coordinates.
  Check check_points(const std::vector<double>& x,
                     const std::vector<std::vector<double>>& values) const;
  /// Whether the certificate applies to the base case (then it is a constraint).
  bool certificate_applies() const { return cert_applies_; }
  int jobs() const { return jobs_; }  ///< threads of the scenarios and certificates
  /// Polled by check() between points (an interrupted check has no verdict).
  void set_stop(std::function<bool()> stop) { stop_ = std::move(stop); }

 private:
  /// With a certificate, each trajectory is also checked against its bounds (as verify does).
  /// False when `stoppable` and the stop predicate ended it before every case ran.
  bool evaluate_scenarios(const std::vector<Case>& cases, const std::vector<double>& x,
                          std::vector<Detail>& out, std::vector<double>* J,
                          const Certificate* cert = nullptr, bool stoppable = false) const;
  Case base_;
  OptimizeConfig cfg_;
  int jobs_ = 1;
  VerifyBox box_;
  std::vector<DecisionVariable> vars_;
  std::vector<Case> scenarios_;
  std::vector<std::string> labels_;
  std::vector<std::vector<double>> values_;
  std::vector<Detail> detail_;
  double horizon_s_ = 1;  ///< simulated time after the step
  bool cert_applies_ = false;
  std::function<bool()> stop_;
};

}  // namespace vsfc
