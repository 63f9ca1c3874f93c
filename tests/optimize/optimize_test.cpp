// vsfc optimize: the NLopt driver on a problem with a known optimum, reproducibility, the case
// problem on the paper case, and bad input.
#include "vsfc/optimize/optimize.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "vsfc/io/case.hpp"
#include "vsfc/optimize/tune.hpp"
#include "vsfc/util/errors.hpp"

namespace vsfc {
namespace {

// min over x of max_j |x - c_j|^2 with c = (1, 0), (-1, 0), (0, 1), subject to x0 >= 0.2.
// Unconstrained, the optimum is the centre (0, 0) of the smallest enclosing circle (value 1);
// with the constraint active it is (0.2, 0) with value (0.2 + 1)^2 = 1.44: there the other two
// distances are 0.64 and 1.04, and moving x1 off 0 only increases (x0 + 1)^2 + x1^2.
class Circle : public RobustProblem {
 public:
  size_t scenarios() const override { return 3; }
  std::vector<std::string> constraint_names() const override { return {"x0 >= 0.2"}; }
  double objective_cap() const override { return 20; }
  void evaluate(const std::vector<double>& x, Evaluation& e) override {
    const double c[3][2] = {{1, 0}, {-1, 0}, {0, 1}};
    for (int j = 0; j < 3; ++j)
      e.J[static_cast<size_t>(j)] = std::pow(x[0] - c[j][0], 2) + std::pow(x[1] - c[j][1], 2);
    e.g[0] = 0.2 - x[0];
    ++calls;
  }
  long calls = 0;
};

const std::vector<DecisionVariable> kBox = {{"x0", -2, 2, false}, {"x1", -2, 2, false}};

struct Algo {
  const char* global;
  const char* local;
};

class KnownOptimum : public ::testing::TestWithParam<Algo> {};

TEST_P(KnownOptimum, FindsTheConstrainedMinimax) {
  Circle p;
  OptimizerOptions o;
  o.global = GetParam().global;
  o.local = GetParam().local;
  o.max_evals = 600;
  o.start = {-1.5, 1.5};
  const OptimizerResult r = run_optimizer(p, kBox, o);
  ASSERT_TRUE(r.best.has_value());
  const Evaluation& b = r.history[*r.best];
  // Tolerances: the local stages stop at xtol_rel 1e-4 of the unit box; the objective's slope
  // at the optimum is 2.4 per unit of x0, so 1e-2 in x is 2.4e-2 in f at worst.
  EXPECT_NEAR(b.objective, 1.44, 2.5e-2) << o.global << "+" << o.local;
  EXPECT_NEAR(b.x[0], 0.2, 1e-2);
  EXPECT_NEAR(b.x[1], 0.0, 1e-1);
  EXPECT_TRUE(b.feasible);
  EXPECT_LE(static_cast<long>(r.history.size()), o.max_evals);
  EXPECT_EQ(p.calls, static_cast<long>(r.history.size()));
}

INSTANTIATE_TEST_SUITE_P(Algorithms, KnownOptimum,
                         ::testing::Values(Algo{"direct_l", "sbplx"}, Algo{"crs2", "neldermead"},
                                           Algo{"isres", "cobyla"}, Algo{"none", "cobyla"},
                                           Algo{"direct_l", "bobyqa"}),
                         [](const ::testing::TestParamInfo<Algo>& i) {
                           return std::string(i.param.global) + "_" + i.param.local;
                         });

TEST(Optimizer, SameSeedSameHistoryAndTheSeedMatters) {
  auto history = [](uint64_t seed) {
    Circle p;
    OptimizerOptions o;
    o.global = "crs2";
    o.local = "none";
    o.max_evals = 60;
    o.seed = seed;
    std::vector<std::vector<double>> xs;
    for (const auto& e : run_optimizer(p, kBox, o).history) xs.push_back(e.x);
    return xs;
  };
  EXPECT_EQ(history(7), history(7));
  EXPECT_NE(history(7), history(8));
}

TEST(Optimizer, KeepsTheBestFeasiblePointAndNeverExceedsTheBudget) {
  Circle p;
  OptimizerOptions o;
  o.global = "isres";
  o.local = "cobyla";
  o.max_evals = 37;
  const OptimizerResult r = run_optimizer(p, kBox, o);
  EXPECT_EQ(r.history.size(), 37u);
  ASSERT_TRUE(r.best.has_value());
  for (const auto& e : r.history)
    if (e.feasible) {
      EXPECT_GE(e.objective, r.history[*r.best].objective);
    }
  EXPECT_FALSE(r.global_result.empty());
  EXPECT_FALSE(r.local_result.empty());
}

TEST(Optimizer, NonFiniteValuesNeverReachNlopt) {
  class Nan : public Circle {
    void evaluate(const std::vector<double>& x, Evaluation& e) override {
      Circle::evaluate(x, e);
      if (x[0] < 0) e.J[0] = std::nan(""), e.g[0] = kInf;
    }
  } p;
  OptimizerOptions o;
  o.max_evals = 80;
  const OptimizerResult r = run_optimizer(p, kBox, o);
  for (const auto& e : r.history) {
    EXPECT_TRUE(std::isfinite(e.objective));
    EXPECT_TRUE(std::isfinite(e.penalised));
  }
  ASSERT_TRUE(r.best.has_value());
  EXPECT_NEAR(r.history[*r.best].objective, 1.44, 5e-2);
}

TEST(Optimizer, BadOptionsAreInputErrors) {
  Circle p;
  OptimizerOptions o;
  o.max_evals = 0;
  EXPECT_THROW(run_optimizer(p, kBox, o), InputError);
  o.max_evals = 10;
  o.global = "simulated_annealing";
  EXPECT_THROW(run_optimizer(p, kBox, o), InputError);
  o.global = "direct_l";
  EXPECT_THROW(run_optimizer(p, {{"x", 1, 1, false}}, o), InputError);
  EXPECT_THROW(run_optimizer(p, {{"x", 0, 1, true}}, o), InputError);
}

TEST(Optimizer, OptionsNameWhatIsWrongWithThem) {
  OptimizerOptions o;
  EXPECT_EQ(o.invalid(), "");
  o.max_evals = 0;
  EXPECT_EQ(o.invalid(), "--max-evals 0: must be >= 1");
  o.max_evals = 10;
  o.local = "simulated_annealing";
  EXPECT_EQ(o.invalid(), "unknown algorithm 'simulated_annealing'");
  o.local = "none", o.global = "none";
  EXPECT_EQ(o.invalid(), "") << "nothing to run is the caller's to refuse";
  for (const char* a : {"direct_l", "crs2", "isres"}) {
    o.global = a;
    EXPECT_EQ(o.invalid(), "") << a;
  }
  for (const char* a : {"sbplx", "neldermead", "cobyla", "bobyqa"}) {
    o.local = a;
    EXPECT_EQ(o.invalid(), "") << a;
  }
}

TEST(DecisionVariable, LogScaleMapsTheUnitIntervalOntoTheBoundsGeometrically) {
  const DecisionVariable v{"k", 1e-5, 1e-3, true};
  EXPECT_NEAR(v.value(0.0), 1e-5, 1e-18);
  EXPECT_NEAR(v.value(0.5), 1e-4, 1e-16);
  EXPECT_NEAR(v.value(1.0), 1e-3, 1e-16);
  EXPECT_NEAR(v.unit(v.value(0.3)), 0.3, 1e-12);
  EXPECT_EQ(v.unit(1.0), 1.0);  // clamped
}

TEST(Tunable, ResolvesListsEntriesAndScalarsAndRejectsTheRest) {
  Case c = load_case(VSFC_SOURCE_DIR "/cases/paper-fig4-sign.toml");
  tunable_value(c, "controller.Kp_1_per_s2[3]", 2500.0);
  EXPECT_EQ(c.controller.Kp_1_per_s2[2], 2500.0);
  EXPECT_EQ(c.controller.Kp_1_per_s2[0], 400.0);
  tunable_value(c, "controller.surface_gain", 0.7);
  for (double k : c.controller.surface_gain) EXPECT_EQ(k, 0.7);
  tunable_value(c, "measurement.filter_time_constant_s", 0.01);
  EXPECT_EQ(c.measurement.filter_time_constant_s, 0.01);
  EXPECT_EQ(tunable_value(c, "controller.Kp_1_per_s2[3]"), 2500.0);
  EXPECT_EQ(resolve_tunable(c, "controller.integrator_gain_m_per_N_s").unit, "m/(N s)");
  EXPECT_THROW(resolve_tunable(c, "environment.stiffness_N_per_m"), InputError);
  EXPECT_THROW(resolve_tunable(c, "controller.Kp_1_per_s2[7]"), InputError);
  EXPECT_THROW(resolve_tunable(c, "controller.Kp_1_per_s2[0]"), InputError);
  EXPECT_THROW(resolve_tunable(c, "controller.Kp_1_per_s2[x]"), InputError);
  EXPECT_THROW(resolve_tunable(c, "measurement.filter_time_constant_s[1]"), InputError);
}

// A small version of the paper problem: a narrower box (K_e, D_e within 20% of nominal), the
// nominal case and the box corners, 1.6 s after the step, a Sbplx polish only.
Case small_paper_case() {
  return load_case(VSFC_SOURCE_DIR "/cases/paper-fig4-sign.toml",
                   {"optimize.interior_scenarios=0", "optimize.duration_s=2.6",
                    "verify.stiffness_N_per_m=[4e4, 6e4]", "verify.damping_N_s_per_m=[40, 60]"});
}

TEST(CaseProblem, ImprovesOnADeliberatelyBadStart) {
  Case c = small_paper_case();
  // Tune K_i alone and start far too slow: a tenth of the paper's gain, ramping the 3 N step
  // at 0.15 N/s.
  c.optimize.variable.resize(1);
  c.optimize.variable[0].max = 3e-4;
  c.controller.integrator_gain_m_per_N_s = {3.75e-6, 3.75e-6, 3.75e-6};
  CaseProblem p(c, 2);
  EXPECT_EQ(p.scenarios(), 5u);  // nominal and 4 corners
  OptimizerOptions o;
  o.global = "none";
  o.local = "sbplx";
  o.max_evals = 12;
  o.start = p.start();
  EXPECT_NEAR(o.start[0], 3.75e-6, 1e-18);
  const OptimizerResult r = run_optimizer(p, p.variables(), o);
  const Evaluation& start = r.history.front();
  ASSERT_TRUE(r.best.has_value());
  const Evaluation& best = r.history[*r.best];
  // Nothing settles within the 1.6 s after the step (the start is clamped to the bound 1e-5).
  EXPECT_FALSE(std::isfinite(start.info[0]));
  EXPECT_LT(best.objective, start.objective - 0.5);
  EXPECT_LT(best.penalised, start.penalised);
  EXPECT_TRUE(std::isfinite(best.info[0]));
  // The result is what the tuned case then simulates: same settling time for the nominal case.
  const Case tuned = p.tuned(best.x);
  Case nominal = tuned;
  nominal.simulate.duration_s = 2.6;
  const SimulationResult sim = simulate(nominal);
  ASSERT_TRUE(sim.summary.settling_time_s.has_value());
  EXPECT_LE(*sim.summary.settling_time_s, best.info[0] + 1e-12);
  // The tuned case differs from the input only in the decision variables.
  Case back = tuned;
  back.controller.integrator_gain_m_per_N_s = c.controller.integrator_gain_m_per_N_s;
  EXPECT_EQ(dump_case(back), dump_case(c));
}

// The constraints of the case problem, one at a time, on both sides of their limits.
TEST(CaseProblem, EachConstraintIsViolatedExactlyWhenItsLimitIs) {
  Case c = small_paper_case();
  c.optimize.variable.resize(1);  // K_i only; evaluate the start point
  auto g_of = [&](const std::vector<std::string>& sets) {
    Case k = c;
    for (const auto& s : sets) {
      const auto eq = s.find('=');
      if (s.rfind("spec.settling_deadline_s", 0) == 0)
        k.spec.settling_deadline_s = std::stod(s.substr(eq + 1));
      if (s.rfind("spec.overshoot_pct_max", 0) == 0)
        k.spec.overshoot_pct_max = std::stod(s.substr(eq + 1));
    }
    CaseProblem p(k, 2);
    Evaluation e;
    p.evaluate(p.start(), e);
    return std::make_pair(e, p.constraint_names());
  };
  // Every scenario of the narrow box settles in about 2.06 s +- 0.4 s.
  const auto [loose, names] = g_of({"spec.settling_deadline_s=5"});
  const auto [tight, names2] = g_of({"spec.settling_deadline_s=1.0"});
  ASSERT_EQ(names, names2);
  ASSERT_EQ(names[0], "settles[nominal]");
  EXPECT_LT(loose.g[0], 0) << "2.06 s beats a 5 s deadline";
  EXPECT_GT(tight.g[0], 0) << "2.06 s misses a 1 s deadline";
  // A deadline it settles after, within a run long enough to see it settle: the violation is
  // by how much it is late, (2.06 - 1.8) / 1.8.
  const auto [late, names1] = g_of({"spec.settling_deadline_s=1.8"});
  EXPECT_GT(late.g[0], 0.05);
  EXPECT_LT(late.g[0], 0.3);
  const auto gmax = [](const Evaluation& e) { return *std::max_element(e.g.begin(), e.g.end()); };
  EXPECT_LE(gmax(loose), 0) << "every constraint holds with a 5 s deadline";
  EXPECT_GT(gmax(tight), 0);
  // The spec's overshoot limit: the nominal overshoot is 0.31 %.
  const auto [ov, names3] = g_of({"spec.overshoot_pct_max=0.01"});
  ASSERT_EQ(names3[1], "verified[nominal]");
  EXPECT_GT(ov.g[1], 0);
  EXPECT_LT(loose.g[1], 0);
  // The certificate is a constraint here (the case is certifiable): with a deadline between the
  // sampled settling and the certified bound, the scenarios pass but the certificate does not.
  EXPECT_EQ(names.back(), "certificate");
  const auto [mid, names4] = g_of({"spec.settling_deadline_s=2.5"});
  EXPECT_LT(mid.g[0], 0);
  EXPECT_GT(mid.g.back(), 0) << "the certified settling bound exceeds 2.5 s";
}

TEST(CaseProblem, TheReCheckReportsViolatorsWorstFirstAndTheyBecomeScenarios) {
  Case c = small_paper_case();
  c.optimize.variable.resize(1);
  c.spec.settling_deadline_s = 2.0;  // the soft part of the box misses it
  CaseProblem p(c, 2);
  const auto chk = p.check(p.start(), "sobol", 8, 5);
  ASSERT_GT(chk.failed, 0);
  EXPECT_LT(chk.failed, chk.points);
  EXPECT_NE(chk.first_failure.find("deadline"), std::string::npos) << chk.first_failure;
  ASSERT_EQ(static_cast<long>(chk.violators.size()), chk.failed);
  for (size_t i = 1; i < chk.violators.size(); ++i)
    EXPECT_LE(chk.violators[i - 1].first, chk.violators[i].first);
  // The worst violator is the softest environment: settling is slowest where K_e is least.
  for (const auto& v : chk.violators)
    EXPECT_GE(v.second[0], chk.violators.front().second[0] - 1e-9);
  const size_t before = p.scenarios();
  p.add_scenario(chk.violators.front().second, "added");
  ASSERT_EQ(p.scenarios(), before + 1);
  EXPECT_EQ(p.label(before), "added");
  for (size_t j = 0; j < chk.violators.front().second.size(); ++j)
    EXPECT_NEAR(p.box_values(before)[j], chk.violators.front().second[j],
                1e-9 * std::abs(chk.violators.front().second[j]));
}

TEST(CaseProblem, BadSectionsAreInputErrorsNamingTheKey) {
  auto expect_error = [](std::vector<std::string> sets, const std::string& needle) {
    sets.push_back("optimize.interior_scenarios=0");
    const Case c = load_case(VSFC_SOURCE_DIR "/cases/paper-fig4-sign.toml", sets);
    try {
      CaseProblem p(c, 1);
      ADD_FAILURE() << "no error for " << needle;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expect_error({"optimize.variable[1].max=1e-5"}, "empty bounds");
  expect_error({"optimize.variable[2].key=environment.stiffness_N_per_m"}, "not a tunable key");
  expect_error({"optimize.variable[2].key=controller.surface_gain"}, "appears twice");
  expect_error({"optimize.variable[3].log=true", "optimize.variable[3].min=-1"}, "log = true");
  // A bound outside the key's own range: the error names the key and its range.
  expect_error({"optimize.variable[3].log=false", "optimize.variable[3].min=-1"},
               "controller.surface_gain");
  Case none = load_case(VSFC_SOURCE_DIR "/cases/paper-fig4-sign.toml");
  none.optimize.variable.clear();
  EXPECT_THROW(CaseProblem(none, 1), InputError);
}

TEST(Tuning, ThePlanNamesTheLawsPeriodsAndBudgetAndRefusesBadSections) {
  const std::string fig4 = VSFC_SOURCE_DIR "/cases/paper-fig4-sign.toml";
  const TuningRun run = plan_tuning(
      load_case(fig4, {"optimize.laws=\"sign, sat\"", "optimize.force_period_multiples=[6, 12]",
                       "optimize.max_evals=100"}));
  EXPECT_EQ(run.laws, (std::vector<std::string>{"sign", "sat"}));
  EXPECT_EQ(run.multiples, (std::vector<double>{6, 12}));
  EXPECT_EQ(run.combos, 4);
  EXPECT_EQ(run.budget, 25);
  EXPECT_EQ(run.name, fig4);
  EXPECT_FALSE(run.interrupted());
  auto expect_error = [&](const std::vector<std::string>& sets, const std::string& needle) {
    try {
      plan_tuning(load_case(fig4, sets));
      ADD_FAILURE() << "no error for " << needle;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expect_error({"optimize.laws=\"sign, pid\""}, "optimize.laws");
  expect_error({"optimize.force_period_multiples=[2.5]"}, "optimize.force_period_multiples");
  Case none = load_case(fig4);
  none.optimize.variable.clear();
  EXPECT_THROW(plan_tuning(none), InputError);
  Case same = load_case(fig4);
  same.optimize.holdout_seed = same.optimize.recheck_seed;
  try {
    plan_tuning(same);
    ADD_FAILURE() << "a hold-out seed among the re-check seeds was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("optimize.holdout_seed"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace vsfc
