#pragma once
// `vsfc verify`: the sliding mode and the loop's stability across the environment's bounds.
//
// Conditions (docs/verification.md), on the contact (task z) axis unless said otherwise:
//  1. the paper's condition (22) under its matching condition (18): u0 b18 > |D_e e'' + K_e e'|,
//     b18 = (K_i D_e + K_s18) / T with the K_s that (18) implies for the nominal environment;
//     margins in the block-diagram convention (N/s) and the paper's (m/s^2, u0_paper = K_i K_v u0);
//  2. the generalised condition (22'): u0 min(K_i K_e, 2b - K_i K_e) > |D_e e'' + K_e e'|,
//     b = (K_i D_e + K_s) / T (N/s);
//  3. Filippov existence along the trajectory of the full plant, all force axes at once: the
//     equivalent control within +-u0 and h'(+u0) < 0 < h'(-u0), after reaching (N);
//  4. sampled data: Sarpturk's |h_(k+1)| < |h_k| while |h_k| is outside the predicted band (the
//     largest one-step change of h of the reduced loop, about b u0 T_F), all force axes (N).
// e' and e'' are the position loop's tracking error rates from the plant's right-hand side just
// after each force-loop update. Samples are sampled-mode simulations of the case, long enough to
// decide the spec ([spec]): a sample passes only if condition 4 and every spec item hold and
// its trajectory contradicts no certified bound. Conditions 1-3 are continuous-time conditions
// of an ideal sliding mode: reported with that meaning, not decisive.
#include <array>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "vsfc/sim/simulator.hpp"
#include "vsfc/verify/certificate.hpp"

namespace vsfc {

/// The box: named dimensions with bounds (units in the names).
struct VerifyBox {
  std::vector<std::string> names;  ///< e.g. environment.stiffness_N_per_m
  std::vector<double> lo, hi;
  int dims() const { return static_cast<int>(names.size()); }
};
VerifyBox verify_box(const Case& c);

/// Point i of N in [0, 1]^d, a pure function of (method, seed, N, i).
std::vector<double> unit_point(const std::string& method, uint64_t seed, long N, long i, int d);
/// How many samples a method produces for a requested N (corners: 2^d; grid: k^d <= N).
long method_size(const std::string& method, long N, int d);

/// The case of sample i: the base case with the box coordinates applied.
Case sample_case(const Case& base, const VerifyBox& box, const std::vector<double>& u, long i,
                 std::vector<double>& values);

struct ConditionResult {
  bool holds = true;         ///< every evaluated margin > 0
  double min_margin = kInf;  ///< smallest margin (unit per condition)
  double at_s = 0;           ///< time of the smallest margin
  long evaluated = 0;        ///< points where it was evaluated
};

/// The spec items, in report order.
inline constexpr int kSpecItems = 7;
inline constexpr const char* kSpecNames[kSpecItems] = {
    "settling", "overshoot",         "steady_error", "steady_ripple",
    "contact",  "torque_saturation", "joint_limits"};
inline constexpr const char* kSpecUnits[kSpecItems] = {"s", "%", "N", "N", "rows", "ticks", "rows"};

struct SpecItem {
  bool pass = true;
  double value = 0;     ///< measured (settling: inf when it never settles), unit of the item
  double limit = kInf;  ///< the spec's limit
};

/// The spec items of a trajectory (metrics of simulate): settling after every step within the
/// deadline, overshoot, |steady error| and steady ripple over the window, rows out of contact,
/// torque-saturated ticks, rows with a joint outside its range.
std::array<SpecItem, kSpecItems> evaluate_spec(const Case& c, const Summary& s);

/// What evaluate_sample() computes. kReport: everything a verify report shows. kVerdict: what
/// decides `pass` and the margins (condition 4, the spec, the certificate's bounds) and
/// conditions 1 and 2, without Filippov's existence test (condition 3: reported, never decisive,
/// and a tenth of a sample's cost); its ConditionResult then has evaluated = 0. The optimizer's
/// scenarios and re-checks use it.
enum class SampleDepth { kReport, kVerdict };

struct SampleResult {
  long index = 0;
  std::vector<double> values;  ///< box coordinates
  long noise_seed = 0;
  std::array<ConditionResult, 4> conditions;
  double paper_margin_paper_units = kInf;  ///< condition 1 in the paper's convention, m/s^2
  double Ks18 = 0;                         ///< the K_s that (18) implies (nominal environment)
  Summary metrics;
  double share_existence = 0;    ///< of post-reaching force ticks, inside the existence region
  double share_Vdot_nonpos = 0;  ///< of force ticks after the step, V' <= 0
  double band_measured_N = 0, band_predicted_N = 0;
  double scale_N_s = 1, scale_N = 1;  ///< u0 b and u0 of this sample, to normalise the margins
  std::array<SpecItem, kSpecItems> spec;
  std::string contradictions;  ///< certified bounds this trajectory violates ("": none)
  /// Condition 4, every spec item, and no contradiction (conditions 1-3 are reported, not
  /// decisive).
  bool pass = true;
  std::string error;  ///< a failed simulation (counted as a failed sample)
};

/// A sample that failed before it could be judged (a simulation that cannot start or stops):
/// every condition and spec item fails, with the reason in `error`.
SampleResult failed_sample(long index, const std::vector<double>& values, const std::string& error);

/// The normal stiffness the force loop sees (N/m): K_e with a rigid sensor, the series stiffness
/// k_s K_e / (k_s + K_e) of sensor and environment with a compliant one.
double loop_stiffness(const Case& c);

/// The surface gain that the matching condition (18) implies for a case's own (nominal)
/// environment: K_s18 = K_i (K T - D_e) with K = loop_stiffness(c), contact axis.
double matched_surface_gain(const Case& nominal);

/// Simulates one sample (for spec_duration_s at least) and evaluates the four conditions and the
/// spec on its trajectory; Ks18 is the surface gain (18) implies for the nominal environment
/// (condition 1). With a certificate that applies, the trajectory is checked against every
/// certified bound.
SampleResult evaluate_sample(const Case& sample, long index, const std::vector<double>& values,
                             double Ks18, const Certificate* cert = nullptr,
                             SampleDepth depth = SampleDepth::kReport);

/// What a recorded trajectory alone shows (a robot's log or a simulate CSV): the metrics,
/// condition 4 (Sarpturk, needs h only) and the bands. Conditions 1-3 need the plant's state and
/// the position loop's error rates, which a log does not have: they are marked not evaluated
/// (evaluated = 0, holds = false).
SampleResult analyze_trajectory(const Case& c, std::vector<TrajectoryRow> rows);

struct SweepOptions {
  long samples = 64;
  std::string method = "lhs";
  uint64_t seed = 1;
  int jobs = 0;  ///< 0: all cores
  long shard_k = 1, shard_n = 1;
  std::string csv_path;  ///< streamed, through a temporary file; written only when complete
  bool progress = true;
  bool certify = false;
  int search_evals = 0;       ///< > 0: NLopt worst-case search with this budget, after the sweep
  std::string replay_prefix;  ///< e.g. "vsfc simulate CASE --set ..."; box values are appended
  /// A CSV of the same configuration and shard (a partial file, or a finished run's -o): its
  /// samples are taken from it, not run again. The result is the uninterrupted run's, byte for
  /// byte.
  std::string resume_path;
  /// Polled before each sample and each search simulation: true stops handing out work; the
  /// running samples finish, and the completed rows go to partial_path.
  std::function<bool()> stop;
  /// Where a stopped sweep keeps its completed rows (index order, then a '# interrupted:'
  /// line): the resume file of the next run. Empty: nothing is kept.
  std::string partial_path;
  /// What is wrong with these options ("" when nothing): the method is one of grid, lhs,
  /// sobol, corners, random, and the shard K/N has 1 <= K <= N (run_sweep throws InputError
  /// with this text; the shard against the sample count is checked there).
  std::string invalid() const;
};

/// Per condition or spec item over a sweep: how many samples fail it, the worst value and where.
struct ItemStats {
  long failed = 0;
  double worst = kNaN;  ///< conditions: the smallest margin; spec items: the largest value
  long worst_index = -1;
  std::vector<double> worst_values;  ///< box coordinates of that sample
};

struct SweepReport {
  long samples = 0, passed = 0, failed = 0;
  /// False for a joint-position interface: Filippov's test needs the torque loop's analysis
  /// model and is not evaluated.
  bool filippov_evaluated = true;
  std::vector<std::string> box_names;
  std::string replay_prefix;
  std::array<ItemStats, 4> condition_stats;
  std::array<ItemStats, kSpecItems> spec_stats;
  std::array<double, kSpecItems> spec_limits{};
  std::string stiffness_seen;  ///< which stiffness (18), (22) and (22') use
  long contradicted = 0;       ///< samples whose trajectory contradicts the certificate
  std::string first_contradiction;
  std::string method;
  uint64_t seed = 0;
  std::optional<SampleResult> worst;
  std::string worst_command;  ///< replay_prefix + the worst sample's box values as --set
  std::optional<Certificate> certificate;
  std::array<ConditionResult, 4> conditions;
  double paper_margin_paper_units = kInf;  ///< condition 1 in the paper's convention, m/s^2
  double Ks18 = 0;                         ///< the K_s that (18) implies (nominal environment)
  /// Transient over the samples: the slowest settling time (nullopt when a sample never
  /// settles) and the largest overshoot.
  std::optional<double> worst_settling_s = 0.0;
  double worst_overshoot_pct = 0;
  std::optional<SampleResult> search_best;  ///< worst found by the NLopt search
  std::string search_result;                ///< NLopt's result code in words
  long search_evaluations = 0;
  bool search_failed = false;  ///< the search found a point that fails (a failure of the sweep)
  std::string config;          ///< sweep_config_hash of the run (in the CSV's first line)
  long planned = 0;            ///< samples of this shard
  long resumed = 0;            ///< of them, taken from the resume file
  long completed = 0;          ///< of them, done (resumed included)
  /// SweepOptions::stop ended the sweep or its search early: the report is incomplete and -o
  /// was not written; the completed rows are in partial_path (if one was given).
  bool interrupted = false;
  bool search_interrupted = false;
  std::string partial_path;
  /// The verdict: every sample and the search's point pass, and a requested certificate is
  /// certified. Exit status 0, else 1 (4: a requested certificate does not apply).
  bool ok() const;
  /// The replay command of a point (box coordinates).
  std::string replay(const std::vector<double>& values) const;
  /// One line: "N samples, P passed, F failed".
  std::string brief() const;
  /// The full report `vsfc verify` prints: what was sampled, per condition and spec item the
  /// failures, the worst value (units in the text) and the replay of that sample, the
  /// contradictions, the worst sample and search point, the certificate, and the verdict.
  std::string text() const;
};

/// Draws PREFIX-map.svg from a sweep's sample CSV (written by run_sweep): pass/fail over
/// K_e (N/m) x D_e (N s/m) and the normalised margin against K_e. False (nothing written) when
/// the box has no K_e x D_e plane.
bool write_sweep_map(const std::string& prefix, const std::string& csv);

/// Runs a sweep (its shard); rows go to the CSV in index order as they complete.
SweepReport run_sweep(const Case& c, const SweepOptions& o);
/// NLopt's search of the box for the largest violation (DIRECT-L, then a Sbplx polish) starting
/// from the worst sample's parameters, `evals` simulations in all. Fills search_* of the report.
/// `cert`: the case's certificate when the caller has it (the sweep's), else computed here with
/// `jobs` threads (0: all cores).
void search_worst_case(const Case& c, const std::vector<double>& start_values, int evals,
                       SweepReport& rep, const std::function<bool()>& stop = {},
                       const Certificate* cert = nullptr, int jobs = 0);

/// The configuration hash of a sweep: the fully resolved case (defaults filled in, --set applied,
/// its file name left out) with the method, seed, sample count and --certify. Shards and resume
/// files must carry the same one.
std::string sweep_config_hash(const Case& c, const std::string& method, uint64_t seed, long samples,
                              bool certify);

/// NLopt's result code in words (e.g. "evaluation budget used", "round-off limited").
std::string nlopt_result_words(int code);

/// The report JSON with exactly the keys: samples, passed, failed, method, seed, worst,
/// certified, conditions, spec, certificate, contradictions.
std::string report_json(const SweepReport& r);
/// Merges shard CSVs (written by run_sweep) into one CSV and report, as the unsharded run. Refuses
/// (InputError, naming the file) shards of another sweep (configuration hash, method, seed,
/// samples, certificate), mixed shard counts, an incomplete or repeated shard set, partial files,
/// and any row that is not whole, readable and exactly the next sample of its shard.
SweepReport merge_shards(const std::vector<std::string>& csvs, const std::string& out_csv);

/// The smallest margin over condition 4 (divided by the predicted band) and the spec items
/// ((limit - value) / limit; a sample that never settles: -1 - final error / band); < 0 when
/// one fails (or the trajectory contradicts the certificate, or the simulation failed).
double normalised_margin(const SampleResult& r);
/// Its two parts: condition 4 (and -1 for a contradiction or a failed simulation), and the
/// spec items (without the settling deadline if settling is false).
double conditions_margin(const SampleResult& r);
double spec_margin(const SampleResult& r, bool settling);

}  // namespace vsfc
