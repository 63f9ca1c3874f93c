// vsfc verify: samplers, known answers on both sides of the (22') boundary, the certificate
// against dense sampling, shard + merge = whole run, merge refusals, stop and resume,
// reproducibility, bad input.
#include "vsfc/verify/verify.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "common/files.hpp"
#include "vsfc/io/case.hpp"

namespace vsfc {
namespace {

const std::string kFig4 = std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig4-sign.toml";

// The optimizer's depth leaves out Filippov's test only: the verdict, every margin and metric
// that decides are those of the full report, on a sample that passes and on one that fails.
TEST(Sample, VerdictDepthDecidesAsTheFullReportWithoutConditionThree) {
  for (const double deadline : {-1.0, 0.05}) {  // the case's spec, and one it cannot meet
    Case c = load_case(kFig4);
    if (deadline > 0) c.spec.settling_deadline_s = deadline;
    const double Ks18 = matched_surface_gain(c);
    const SampleResult full = evaluate_sample(c, 0, {}, Ks18);
    const SampleResult verdict = evaluate_sample(c, 0, {}, Ks18, nullptr, SampleDepth::kVerdict);
    EXPECT_GT(full.conditions[2].evaluated, 0);
    EXPECT_EQ(verdict.conditions[2].evaluated, 0);
    EXPECT_EQ(full.pass, deadline < 0);
    EXPECT_EQ(verdict.pass, full.pass);
    for (int i : {0, 1, 3}) {
      EXPECT_EQ(verdict.conditions[i].holds, full.conditions[i].holds) << i;
      EXPECT_EQ(verdict.conditions[i].min_margin, full.conditions[i].min_margin) << i;
    }
    for (int i = 0; i < kSpecItems; ++i) {
      EXPECT_EQ(verdict.spec[i].pass, full.spec[i].pass) << kSpecNames[i];
      EXPECT_EQ(verdict.spec[i].value, full.spec[i].value) << kSpecNames[i];
    }
    EXPECT_EQ(verdict.band_predicted_N, full.band_predicted_N);
    EXPECT_EQ(conditions_margin(verdict), conditions_margin(full));
  }
}

TEST(Samplers, LatinHypercubeHitsEveryStratumOnce) {
  const long N = 50;
  for (int j = 0; j < 3; ++j) {
    std::set<long> strata;
    for (long i = 0; i < N; ++i) {
      const double u = unit_point("lhs", 7, N, i, 3)[static_cast<size_t>(j)];
      ASSERT_GE(u, 0.0);
      ASSERT_LT(u, 1.0);
      strata.insert(static_cast<long>(u * N));
    }
    EXPECT_EQ(strata.size(), static_cast<size_t>(N)) << "dimension " << j;
  }
  // A pure function of (method, seed, N, i): the same point whenever it is asked for.
  EXPECT_EQ(unit_point("lhs", 7, N, 13, 3), unit_point("lhs", 7, N, 13, 3));
  EXPECT_NE(unit_point("lhs", 7, N, 13, 3), unit_point("lhs", 8, N, 13, 3));
}

TEST(Samplers, SobolCornersGridRandom) {
  // Sobol: the first points of the first two dimensions (index 0, the origin, is skipped).
  EXPECT_EQ(unit_point("sobol", 0, 8, 0, 2), (std::vector<double>{0.5, 0.5}));
  EXPECT_EQ(unit_point("sobol", 0, 8, 1, 2), (std::vector<double>{0.75, 0.25}));
  EXPECT_EQ(unit_point("sobol", 0, 8, 2, 2), (std::vector<double>{0.25, 0.75}));
  EXPECT_EQ(method_size("corners", 99, 3), 8);
  EXPECT_EQ(unit_point("corners", 0, 8, 5, 3), (std::vector<double>{1, 0, 1}));
  EXPECT_EQ(method_size("grid", 30, 2), 25);
  EXPECT_EQ(unit_point("grid", 0, 25, 24, 2), (std::vector<double>{1, 1}));
  const auto r = unit_point("random", 3, 10, 4, 2);
  EXPECT_EQ(r, unit_point("random", 3, 10, 4, 2));
  EXPECT_TRUE(r[0] >= 0 && r[0] < 1 && r[1] >= 0 && r[1] < 1);
}

// The boundary of (22') with no tracking error: K_i K_e = 2b, i.e. K_e* = 2 (K_i D_e + K_s) / (T
// K_i).
double boundary_Ke(const Case& c, double De) {
  const auto& k = c.controller;
  const double Ki = k.integrator_gain_m_per_N_s[2], Ks = k.surface_gain[2],
               T = k.filter2_time_constant_s[2];
  return 2 * (Ki * De + Ks) / (T * Ki);
}

TEST(Samplers, SeededSobolIsADigitalShift) {
  // Seed 0 is the plain sequence; another seed shifts every point's digits, so each of the 2^k
  // dyadic intervals of a 2^k-point set still holds exactly one point.
  EXPECT_NE(unit_point("sobol", 5, 64, 3, 2), unit_point("sobol", 0, 64, 3, 2));
  for (int j = 0; j < 2; ++j) {
    std::set<long> cells;
    for (long i = 0; i < 64; ++i) {
      const double u = unit_point("sobol", 5, 64, i, 2)[static_cast<size_t>(j)];
      ASSERT_TRUE(u >= 0 && u < 1);
      cells.insert(static_cast<long>(u * 64));
    }
    // Index 0 (the origin) is skipped, so 64 points starting at 1 fill 63 or 64 cells.
    EXPECT_GE(cells.size(), 63u) << j;
  }
}

// An independent reading of the spec from a trajectory: the true force through W_f at the row
// period, the last exit from the band after the step, the overshoot, and the steady window.
struct Measured {
  double settling_s = kInf, overshoot_pct = 0, steady_error_N = 0, ripple_N = 0;
};
Measured measure(const Case& c, const std::vector<TrajectoryRow>& rows) {
  Measured m;
  const double t_step = c.reference.segment[0].start_s, f0 = c.reference.initial_N[2],
               f1 = c.reference.segment[0].force_N[2];
  const double band = c.spec.band_pct / 100 * std::abs(f1 - f0);
  const double b = std::exp(-(rows[1].t - rows[0].t) / c.measurement.filter_time_constant_s);
  double y = rows[0].f_true[2], last_out = -1, prev_y = y, prev_t = rows[0].t;
  for (const auto& r : rows) {
    y = b * y + (1 - b) * r.f_true[2];
    if (r.t >= t_step) {
      m.overshoot_pct = std::max(m.overshoot_pct, 100 * (y - f1) / (f1 - f0));
      if (std::abs(y - f1) > band) last_out = r.t;
    }
    (void)prev_y, (void)prev_t;
    prev_y = y, prev_t = r.t;
  }
  const double t_end = rows.back().t;
  if (last_out < t_end - 0.1 * (t_end - t_step)) m.settling_s = std::max(0.0, last_out - t_step);
  double lo = kInf, hi = -kInf, sum = 0;
  long n = 0;
  for (const auto& r : rows)
    if (r.t >= t_end - c.spec.window_s - 1e-12) {
      const double e = r.f_true[2] - r.f_d[2];
      lo = std::min(lo, e), hi = std::max(hi, e), sum += e, ++n;
    }
  m.steady_error_N = std::abs(sum / static_cast<double>(n));
  m.ripple_N = hi - lo;
  return m;
}

TEST(Spec, KnownAnswersOnBothSidesOfEachLimit) {
  Case c = load_case(kFig4, {"environment.stiffness_N_per_m=3e4"});
  c.simulate.duration_s = spec_duration_s(c);
  const SimulationResult sim = simulate(c);
  const Measured m = measure(c, sim.rows);
  ASSERT_TRUE(std::isfinite(m.settling_s));
  // The metrics agree with the independent reading (the settling time to one row period, the
  // interpolation of the last exit being the difference).
  EXPECT_NEAR(*sim.summary.settling_time_s, m.settling_s, 2e-3);
  EXPECT_NEAR(sim.summary.overshoot_pct, m.overshoot_pct, 1e-9);
  EXPECT_NEAR(std::abs(sim.summary.steady_state_error_N), m.steady_error_N, 1e-12);
  EXPECT_NEAR(sim.summary.steady_ripple_pp_N, m.ripple_N, 1e-12);
  // Each limit 3 % on either side of the measured value decides the item.
  for (double f : {0.97, 1.03}) {
    Case k = c;
    k.spec.settling_deadline_s = f * m.settling_s;
    k.spec.overshoot_pct_max = f * m.overshoot_pct;
    k.spec.steady_error_N_max = f * m.steady_error_N;
    k.spec.ripple_pp_N_max = f * m.ripple_N;
    const auto items = evaluate_spec(k, sim.summary);
    for (int i = 0; i < 4; ++i)
      EXPECT_EQ(items[static_cast<size_t>(i)].pass, f > 1) << kSpecNames[i] << " at " << f;
  }
}

TEST(Spec, ASampleThatNeverArrivesFailsNamingTheItem) {
  // The repros: a surface gain that keeps the force from arriving (every sample), and a
  // force period ten times the paper's (the stiff samples overshoot and never settle). The spec
  // item says why; the certificate does not certify either.
  const std::vector<std::pair<const char*, long>> repros = {
      {"controller.surface_gain=[10.0,10.0,10.0]", 4}, {"controller.force_period_s=0.106", 2}};
  for (const auto& [set, failing] : repros) {
    const Case c = load_case(kFig4, {set});
    SweepOptions o;
    o.samples = 4;
    o.method = "grid";
    o.progress = false;
    o.certify = true;
    const SweepReport r = run_sweep(c, o);
    EXPECT_EQ(r.failed, failing) << set;
    EXPECT_FALSE(r.ok()) << set;
    EXPECT_EQ(r.spec_stats[0].failed, failing) << set;
    EXPECT_EQ(r.spec_stats[0].worst, kInf) << set << ": it never settles";
    ASSERT_TRUE(r.certificate.has_value());
    EXPECT_FALSE(r.certificate->certified) << set;
  }
}

TEST(Spec, TheRunIsLongEnoughToDecideAndBadSpecsAreRefused) {
  const Case c = load_case(kFig4);
  // The last step at 1 s, deadline 5 s: max(5 / 0.9, 5 + 1) after the step.
  EXPECT_NEAR(spec_duration_s(c), 7.0, 1e-12);
  EXPECT_THROW(spec_duration_s(load_case(kFig4, {"spec.settling_deadline_s=inf"})), InputError);
  const Case two = load_case_text(test::read_file(kFig4) +
                                      "\n[[reference.segment]]\nstart_s = 3.0\nforce_N = [0.0, "
                                      "0.0, 4.0]\n",
                                  "two.toml");
  EXPECT_THROW(spec_duration_s(two), InputError);  // 3 s < 1 s + 5 s / 0.9
}

TEST(Search, AFailingPointFoundByTheSearchFailsTheSweep) {
  // One grid sample at the centre passes a 3.2 s deadline; the soft corner does not (3.7 s). The
  // search must find it and the verdict must count it.
  const Case c = load_case(kFig4, {"spec.settling_deadline_s=3.2"});
  SweepOptions o;
  o.samples = 1;
  o.method = "grid";
  o.progress = false;
  SweepReport r = run_sweep(c, o);
  ASSERT_EQ(r.failed, 0);
  ASSERT_TRUE(r.ok());
  search_worst_case(c, r.worst->values, 12, r);
  ASSERT_TRUE(r.search_best.has_value());
  EXPECT_TRUE(r.search_failed);
  EXPECT_FALSE(r.ok());
  EXPECT_LT(normalised_margin(*r.search_best), 0);
}

TEST(Sweep, ConditionTwoHoldsBelowTheBoundaryAndFailsAbove) {
  // Sampled: trajectories with K_e well on either side of K_e* (D_e fixed). Close to K_e* the
  // margin u0 (2b - K_i K_e) vanishes and the sampled loop's own K_e e' decides, so the boxes keep
  // their distance from the boundary.
  const Case base = load_case(kFig4, {"verify.damping_N_s_per_m=[50,50]"});
  const double Kb = boundary_Ke(base, 50);
  SweepOptions o;
  o.samples = 2;
  o.method = "corners";
  o.progress = false;
  Case below = base, above = base;
  below.verify.stiffness_N_per_m = {0.2 * Kb, 0.5 * Kb};
  above.verify.stiffness_N_per_m = {1.5 * Kb, 2.0 * Kb};
  const SweepReport rb = run_sweep(below, o), ra = run_sweep(above, o);
  EXPECT_TRUE(rb.conditions[1].holds) << rb.conditions[1].min_margin;
  EXPECT_FALSE(ra.conditions[1].holds) << ra.conditions[1].min_margin;
  // 3 % below the boundary u0 (2b - K_i K_e) is only 0.09 N/s, less than the sampled loop's own
  // |D_e e'' + K_e e'| (about 1 N/s while reaching): the distance term decides, and it fails.
  Case near = base;
  near.verify.stiffness_N_per_m = {0.97 * Kb, 0.97 * Kb};
  const SweepReport rn = run_sweep(near, o);
  EXPECT_FALSE(rn.conditions[1].holds) << rn.conditions[1].min_margin;
  EXPECT_LT(rn.conditions[1].min_margin, -0.5) << "the distance term is subtracted";
}

TEST(Sweep, ConditionFourDecidesEvenWhenTheSpecHolds) {
  // The compliant case at a stiff environment: the force settles and every spec item holds, but
  // |h| grows outside the predicted band at some force ticks (Sarpturk's sampled condition, by
  // 4.4e-3 N, the same against CVODE at rtol 1e-10): the sample fails, and condition 4 is what
  // fails it. (At K_e 9.69e4 N/m the condition holds by 7.5e-3 N; the old BDF default's error
  // had made it fail there.)
  const Case c =
      load_case(std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig4-compliant.toml",
                {"verify.stiffness_N_per_m=[1.28e5,1.28e5]", "verify.damping_N_s_per_m=[46,46]"});
  SweepOptions o;
  o.samples = 1;
  o.method = "grid";
  o.progress = false;
  const SweepReport r = run_sweep(c, o);
  ASSERT_EQ(r.samples, 1);
  for (int i = 0; i < kSpecItems; ++i) EXPECT_EQ(r.spec_stats[static_cast<size_t>(i)].failed, 0);
  EXPECT_FALSE(r.conditions[3].holds);
  EXPECT_EQ(r.failed, 1);
  EXPECT_FALSE(r.ok());
}

TEST(Sweep, ShardsMergeToTheWholeRunAndRerunsAreIdentical) {
  const auto dir = std::filesystem::temp_directory_path() / "vsfc_verify_shards";
  std::filesystem::create_directories(dir);
  const Case c = load_case(kFig4);
  SweepOptions o;
  o.samples = 6;
  o.method = "lhs";
  o.seed = 3;
  o.progress = false;
  o.certify = true;
  o.replay_prefix = "vsfc simulate case.toml";
  o.csv_path = (dir / "whole.csv").string();
  const SweepReport whole = run_sweep(c, o);
  o.csv_path = (dir / "again.csv").string();
  run_sweep(c, o);
  EXPECT_EQ(test::read_file((dir / "whole.csv").string()),
            test::read_file((dir / "again.csv").string()));
  std::vector<std::string> shards;
  for (long k = 1; k <= 3; ++k) {
    SweepOptions s = o;
    s.shard_k = k;
    s.shard_n = 3;
    s.jobs = 1;
    s.csv_path = (dir / fmt::format("shard{}.csv", k)).string();
    run_sweep(c, s);
    shards.push_back(s.csv_path);
  }
  const SweepReport merged = merge_shards(shards, (dir / "merged.csv").string());
  EXPECT_EQ(test::read_file((dir / "whole.csv").string()),
            test::read_file((dir / "merged.csv").string()));
  EXPECT_EQ(report_json(whole), report_json(merged));
  EXPECT_NE(merged.worst_command.find("vsfc simulate case.toml --set environment."),
            std::string::npos);
  // The report has exactly the documented keys.
  const auto j = nlohmann::json::parse(report_json(whole));
  std::vector<std::string> keys;
  for (auto it = j.begin(); it != j.end(); ++it) keys.push_back(it.key());
  EXPECT_EQ(keys, (std::vector<std::string>{"certificate", "certified", "conditions",
                                            "contradictions", "failed", "method", "passed",
                                            "samples", "seed", "spec", "worst"}));
  std::filesystem::remove_all(dir);
}

/// The N shard CSVs of a 6-sample sweep.
std::vector<std::string> write_shards(const Case& c, const std::filesystem::path& dir,
                                      const std::string& name, long n, uint64_t seed = 3) {
  std::vector<std::string> files;
  for (long k = 1; k <= n; ++k) {
    SweepOptions s;
    s.samples = 6;
    s.method = "lhs";
    s.seed = seed;
    s.progress = false;
    s.jobs = 1;
    s.shard_k = k;
    s.shard_n = n;
    s.csv_path = (dir / fmt::format("{}{}of{}.csv", name, k, n)).string();
    run_sweep(c, s);
    files.push_back(s.csv_path);
  }
  return files;
}

std::string merge_error(const std::vector<std::string>& files) {
  try {
    merge_shards(files, "");
  } catch (const InputError& e) {
    return e.what();
  }
  return "(merged without an error)";
}

/// `path` with its lines transformed by `edit` (it returns the new text of the whole file).
std::string rewrite(const std::string& path, const std::string& to,
                    const std::function<std::string(const std::vector<std::string>&)>& edit) {
  std::vector<std::string> lines;
  std::istringstream in(test::read_file(path));
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  std::ofstream(to, std::ios::binary) << edit(lines);
  return to;
}

TEST(Merge, RefusesMissingMixedForeignDuplicateAndDamagedShards) {
  const auto dir = std::filesystem::temp_directory_path() / "vsfc_merge_refusals";
  std::filesystem::create_directories(dir);
  const Case c = load_case(kFig4);
  const auto s3 = write_shards(c, dir, "s", 3);
  ASSERT_EQ(merge_error(s3), "(merged without an error)");
  auto has = [](const std::string& msg, const std::string& what) {
    return msg.find(what) != std::string::npos;
  };
  // 2 of 3: the "8 samples, 8 passed" while the header says 12.
  std::string e = merge_error({s3[0], s3[1]});
  EXPECT_TRUE(has(e, "missing shard 3/3")) << e;
  e = merge_error({s3[0], s3[0], s3[1], s3[2]});
  EXPECT_TRUE(has(e, "is shard 1/3, and so is")) << e;
  // Mixed shard counts: 1/3 and 3/3 with 2/2.
  const auto s2 = write_shards(c, dir, "s", 2);
  e = merge_error({s3[0], s2[1], s3[2]});
  EXPECT_TRUE(has(e, "mixed shard counts") && has(e, s2[1])) << e;
  // Another case (other gains) and another seed, same method and sample count.
  const auto g =
      write_shards(load_case(kFig4, {"controller.switching_gain_N=[1.1,1.1,1.1]"}), dir, "gain", 3);
  e = merge_error({s3[0], g[1], s3[2]});
  EXPECT_TRUE(has(e, "configuration hash") && has(e, g[1])) << e;
  const auto seed = write_shards(c, dir, "seed", 3, 4);
  e = merge_error({s3[0], seed[1], s3[2]});
  EXPECT_TRUE(has(e, "seed 3 against 4") && has(e, seed[1])) << e;
  // A shard truncated mid-row (it used to count as passed), or at a line end (a row missing).
  const std::string mid = rewrite(s3[1], (dir / "mid.csv").string(), [](const auto& l) {
    std::string t;
    for (size_t i = 0; i + 1 < l.size(); ++i) t += l[i] + "\n";
    return t + l.back().substr(0, l.back().size() / 2);
  });
  e = merge_error({s3[0], mid, s3[2]});
  EXPECT_TRUE(has(e, "no line end") && has(e, mid)) << e;
  const std::string cut = rewrite(s3[1], (dir / "cut.csv").string(), [](const auto& l) {
    std::string t;
    for (size_t i = 0; i + 1 < l.size(); ++i) t += l[i] + "\n";
    return t;
  });
  e = merge_error({s3[0], cut, s3[2]});
  EXPECT_TRUE(has(e, "sample 4 of shard 2/3 is missing") && has(e, cut)) << e;
  // Whole lines that are not whole rows: a field short, a number garbled, a row of another shard.
  auto with_last = [&](const std::string& name,
                       const std::function<std::string(const std::string&)>& f) {
    return rewrite(s3[1], (dir / name).string(), [&](const auto& l) {
      std::string t;
      for (size_t i = 0; i + 1 < l.size(); ++i) t += l[i] + "\n";
      return t + f(l.back()) + "\n";
    });
  };
  const std::string shortrow =
      with_last("short.csv", [](const std::string& r) { return r.substr(0, r.rfind(',')); });
  e = merge_error({s3[0], shortrow, s3[2]});
  EXPECT_TRUE(has(e, "fields, the header has")) << e;
  const std::string garbled = with_last("garbled.csv", [](const std::string& r) {
    const size_t a = r.find(',', r.find(',') + 1);  // the second box value
    return r.substr(0, r.find(',') + 1) + "12x4" + r.substr(a);
  });
  e = merge_error({s3[0], garbled, s3[2]});
  EXPECT_TRUE(has(e, "'12x4' is not a number") && has(e, garbled)) << e;
  // A box value that reads as a number but is not a point of the box (found by a hostile pass:
  // -nan reached the merged report's replay command).
  for (const char* v : {"nan", "-nan", "inf", "1e999"}) {
    const std::string nonfinite = with_last("nonfinite.csv", [&](const std::string& r) {
      const size_t a = r.find(',', r.find(',') + 1);
      return r.substr(0, r.find(',') + 1) + v + r.substr(a);
    });
    e = merge_error({s3[0], nonfinite, s3[2]});
    EXPECT_TRUE(has(e, "is not a finite number")) << v << ": " << e;
  }
  const std::string foreign = with_last("foreign.csv", [&](const std::string&) {
    std::istringstream in(test::read_file(s3[0]));
    std::string l, last;
    while (std::getline(in, l)) last = l;
    return last;  // sample 3 of shard 1/3
  });
  e = merge_error({s3[0], foreign, s3[2]});
  EXPECT_TRUE(has(e, "row of sample 3, which is not the next sample of shard 2/3")) << e;
  std::filesystem::remove_all(dir);
}

TEST(Merge, AndResumeRankTheWorstSampleAsTheRunDoes) {
  // Samples that never settle are ranked by their final error over the band: the CSV must carry
  // both, or a merge picks another worst sample than the run.
  const auto dir = std::filesystem::temp_directory_path() / "vsfc_merge_never_settles";
  std::filesystem::create_directories(dir);
  // (Samples 1, 2, 4, 5, 7 and 8 never settle at ten times the paper's force period; 2 is worst,
  // as with CVODE at rtol 1e-10.)
  const Case c = load_case(kFig4, {"controller.force_period_s=0.106"});
  SweepOptions o;
  o.samples = 9;
  o.method = "grid";
  o.progress = false;
  o.jobs = 2;
  const SweepReport whole = run_sweep(c, o);
  ASSERT_EQ(whole.spec_stats[0].failed, 6);
  ASSERT_TRUE(whole.worst.has_value());
  EXPECT_EQ(whole.worst->index, 2);
  std::vector<std::string> files;
  for (long k = 1; k <= 3; ++k) {
    SweepOptions s = o;
    s.shard_k = k, s.shard_n = 3;
    s.csv_path = (dir / fmt::format("s{}.csv", k)).string();
    run_sweep(c, s);
    files.push_back(s.csv_path);
  }
  EXPECT_EQ(report_json(merge_shards(files, "")), report_json(whole));
  std::filesystem::remove_all(dir);
}

TEST(Sweep, AStoppedSweepKeepsItsRowsAndAResumeGivesTheUninterruptedBytes) {
  const auto dir = std::filesystem::temp_directory_path() / "vsfc_sweep_resume";
  std::filesystem::create_directories(dir);
  const Case c = load_case(kFig4);
  SweepOptions o;
  o.samples = 8;
  o.method = "lhs";
  o.seed = 5;
  o.progress = false;
  o.certify = true;
  o.jobs = 2;
  o.search_evals = 3;
  o.replay_prefix = "vsfc simulate case.toml";
  o.csv_path = (dir / "whole.csv").string();
  const SweepReport whole = run_sweep(c, o);
  ASSERT_FALSE(whole.interrupted);
  // Stopped after a few samples (as SIGINT does): -o keeps its previous content, the rows done
  // are in the partial file, index order, with the trailer.
  const std::string out = (dir / "out.csv").string(), partial = out + ".partial";
  std::ofstream(out) << "previous\n";
  SweepOptions s = o;
  s.csv_path = out;
  s.partial_path = partial;
  std::atomic<int> polls{0};
  s.stop = [&] { return ++polls > 5; };
  const SweepReport stopped = run_sweep(c, s);
  EXPECT_TRUE(stopped.interrupted);
  EXPECT_GE(stopped.completed, 3);
  EXPECT_LT(stopped.completed, 8);
  EXPECT_EQ(test::read_file(out), "previous\n");
  const std::string kept = test::read_file(partial);
  EXPECT_NE(kept.find(fmt::format("# interrupted: {} of 8", stopped.completed)), std::string::npos)
      << kept;
  EXPECT_THROW(merge_shards({partial}, ""), InputError) << "a partial file is no shard";
  // Resumed (and stopped once more, then resumed again): the uninterrupted bytes and report.
  s.resume_path = partial;
  polls = 0;
  const SweepReport again = run_sweep(c, s);
  EXPECT_TRUE(again.interrupted);
  EXPECT_GT(again.completed, stopped.completed);
  s.stop = nullptr;
  const SweepReport resumed = run_sweep(c, s);
  EXPECT_FALSE(resumed.interrupted);
  EXPECT_EQ(resumed.resumed, again.completed);
  EXPECT_EQ(test::read_file(out), test::read_file(o.csv_path));
  EXPECT_EQ(report_json(resumed), report_json(whole));
  // A resume file of another configuration is refused, naming what differs.
  SweepOptions other = o;
  other.csv_path.clear();
  other.resume_path = partial;
  other.seed = 6;
  try {
    run_sweep(c, other);
    ADD_FAILURE() << "a resume of another seed ran";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("seed 5"), std::string::npos) << e.what();
  }
  other.seed = 5;
  try {
    run_sweep(load_case(kFig4, {"controller.surface_gain=[0.04,0.04,0.04]"}), other);
    ADD_FAILURE() << "a resume of another case ran";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("another case"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

TEST(Sweep, AnAbsurdSampleFailsWithoutStoppingTheSweep) {
  // A payload far beyond what the arm can carry (unknown to the controller) ruins that sample; the
  // sweep records it as failed (with the integrator's message if it stopped) and carries on.
  SweepOptions o;
  o.samples = 2;
  o.method = "corners";
  o.progress = false;
  o.jobs = 2;
  const Case c =
      load_case(kFig4, {"verify.payload_mass_kg=[0,1e9]", "verify.stiffness_N_per_m=[5e4,5e4]",
                        "verify.damping_N_s_per_m=[50,50]", "simulate.duration_s=1.2"});
  const SweepReport r = run_sweep(c, o);
  EXPECT_EQ(r.samples, method_size("corners", 2, 3));
  EXPECT_GE(r.failed, 1);
}

TEST(Sweep, BadInput) {
  EXPECT_THROW(verify_box(load_case(kFig4, {"verify.stiffness_N_per_m=[2e5,1e5]"})), InputError);
  EXPECT_THROW(run_sweep(load_case(kFig4, {"controller.law=cont"}), SweepOptions{}), InputError);
}

}  // namespace
}  // namespace vsfc
