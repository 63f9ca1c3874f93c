#pragma once
// `vsfc optimize` over a whole case (docs/optimize.md): each law and force period the
// [optimize] section names is tuned in turn (adaptive rounds of the driver over a CaseProblem,
// each re-checked on points no scenario is), its result checked on a hold-out, and the fastest
// combination whose hold-out passes is chosen. The report is written through a log callback as
// it happens; the history, the tuned case and the plots are files.
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "vsfc/optimize/optimize.hpp"

namespace vsfc {

/// Receives the report as it happens, a line or several at a time (each ends in a line end).
using TuneLog = std::function<void(const std::string&)>;

/// What tuning one law and force period gave.
struct TuningOutcome {
  std::string law;
  double multiple = 6;  ///< force period / position period
  bool feasible = false, holdout_ok = false;
  std::optional<double> claim_s;  ///< worst settling on the hold-out, s
  double ripple = 0;              ///< worst steady ripple on the hold-out, N
  double overshoot = 0;           ///< worst overshoot on the hold-out, %
  Case tuned;
  std::unique_ptr<CaseProblem> problem;
  OptimizerResult result;
  size_t best = 0;  ///< in result.history
  CaseProblem::Check holdout;
  bool rechecked = false;  ///< `best` passed its round's re-check
  /// The stop predicate ended this tuning; `unchecked` is then the best feasible point of the
  /// round it stopped in when that round's re-check had not run (or not finished).
  bool interrupted = false;
  std::optional<size_t> unchecked;
};

/// The laws optimize.laws names (default: the case's), each one vsfc verify can judge. Throws
/// InputError naming the key otherwise.
std::vector<std::string> laws_to_tune(const Case& c);
/// The force periods optimize.force_period_multiples names, as whole multiples of T_P in
/// 1..100 (default: the case's). Throws InputError naming the key otherwise.
std::vector<double> periods_to_tune(const Case& c);

struct TuneOptions {
  int jobs = 0;  ///< threads for a candidate's scenarios; 0: all cores
  /// Polled between evaluations and check points: true ends the tuning (TuningRun::interrupted).
  std::function<bool()> stop;
  /// Progress after every evaluation (as OptimizerOptions::progress) and after each round's
  /// driver run; either may be empty.
  std::function<void(const Evaluation&, const Evaluation* best_feasible, long budget)> progress;
  std::function<void()> round_done;
  TuneLog log;  ///< the report (may be empty)
};

/// The plan and the outcome of a case's tuning.
struct TuningRun {
  std::string name;  ///< the case's file, or "(embedded paper Fig. 4 case)"
  std::vector<std::string> laws;
  std::vector<double> multiples;  ///< force periods, in position periods
  long combos = 1;                ///< laws x periods
  long budget = 1;                ///< evaluations per combination
  std::vector<TuningOutcome> outcomes;
  std::optional<size_t> pick;  ///< the chosen outcome: the fastest whose hold-out passes
  /// The stop predicate ended it: no pick, the last outcome is incomplete.
  bool interrupted() const { return !outcomes.empty() && outcomes.back().interrupted; }
};

/// Checks the case's [optimize] section (variables, laws, force periods, a hold-out seed apart
/// from the re-check seeds) and plans the run: the laws, the periods and the budget of each.
/// Throws InputError naming the key.
TuningRun plan_tuning(const Case& c);

/// Tunes every combination of the plan (stopping at an interruption) and picks the result.
/// Writes the header, each round and each hold-out to o.log.
void tune_case(const Case& c, TuningRun& run, const TuneOptions& o);

/// The files of a tuning ("": not written): the tuned case, the history CSV, the plot prefix.
struct TuningFiles {
  std::string out, history, plot;
};

/// After a complete tuning: the trade-off table and plot (several combinations), then the
/// chosen result (variables, what limits it, the certificate) and its files; or, with no
/// combination feasible with a passing hold-out, "NO TUNED CASE" and false.
bool finish_tuning(const Case& c, TuningRun& run, const TuningFiles& files, const TuneLog& log);

/// After an interruption by the signal named `signal`: the history so far and the best point so
/// far, both marked as interrupted (OUT.interrupted.toml, no [expect] claims); -o is never
/// written, since nothing was hold-out-verified as a whole.
void finish_interrupted_tuning(const Case& c, const TuningRun& run, const TuningFiles& files,
                               const std::string& signal, const TuneLog& log);

/// The history CSV: a comment line with the run's settings, then every evaluation (variables,
/// objective s, penalised s, feasibility, the largest constraint, info columns, J per scenario
/// in s, every constraint).
std::string history_csv(const Case& c, const CaseProblem& p, const OptimizerResult& r,
                        const OptimizerOptions& o);
/// PREFIX-convergence.svg (objective per evaluation, worst settling) and PREFIX-transients.svg
/// (contact force of the nominal scenario and the worst one, start against tuned gains).
void write_optimize_plots(const std::string& prefix, const CaseProblem& p, const OptimizerResult& r,
                          const Evaluation& best);
/// PREFIX-tradeoff.svg: hold-out worst settling (s) against worst steady ripple (N) per
/// combination; T_P is the position period (s).
void write_tradeoff_plot(const std::string& prefix, const std::vector<std::string>& laws,
                         const std::vector<TuningOutcome>& outcomes, double T_P);

}  // namespace vsfc
