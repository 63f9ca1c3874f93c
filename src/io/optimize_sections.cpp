// Keys of the [optimize] section (include/vsfc/case/optimization.hpp).
#include "schema_visitors.hpp"
#include "vsfc/case/optimization.hpp"
#include "vsfc/io/schema.hpp"

namespace vsfc {

using schema::Num;

template <class V>
void OptimizeVariable::visit(V& v) {
  v.text("key", key,
         "tunable case key, e.g. controller.surface_gain (every entry) or "
         "controller.Kp_1_per_s2[3] (one entry, from 1); see docs/optimize.md");
  v.number("min", min, Num{.unit = "key's unit", .help = "lower bound"});
  v.number("max", max, Num{.unit = "key's unit", .help = "upper bound (> min)"});
  v.boolean("log", log, "search on a log scale (needs min > 0)");
}

template <class V>
void OptimizeConfig::visit(V& v) {
  v.table_array("variable", variable, "the decision variables with their bounds");
  v.integer("interior_scenarios", interior_scenarios,
            Num{.unit = "",
                .min = 0,
                .max = 1000,
                .help = "Latin hypercube scenarios inside the [verify] box (besides the nominal "
                        "case and the box corners)"});
  v.integer("seed", seed,
            Num{.unit = "", .min = 0, .help = "seed of the scenarios and of crs2/isres (--seed)"});
  v.choice("algorithm", algorithm, {"direct_l", "crs2", "isres", "none"},
           "global stage (--algorithm)");
  v.choice("local", local, {"sbplx", "neldermead", "cobyla", "bobyqa", "none"},
           "local polish from the best global point (--local)");
  v.integer(
      "max_evals", max_evals,
      Num{.unit = "",
          .min = 1,
          .max = 1000000,
          .help = "candidate evaluations in all, each simulating every scenario (--max-evals)"});
  v.number("max_time_s", max_time_s,
           Num{.unit = "s", .min = 0, .help = "wall-time limit, 0: none (--max-time)"});
  v.number("local_share", local_share,
           Num{.unit = "1", .min = 0, .max = 1, .help = "share of the evaluations for the polish"});
  v.boolean("require_verified", require_verified,
            "every scenario passes vsfc verify (condition 4 and the spec) and the "
            "certificate, where it applies, is proven");
  v.number("regularisation", regularisation,
           Num{.unit = "1",
               .min = 0,
               .help = "weight of the integral of the error outside the band (tie-breaker)"});
  v.number("penalty_s", penalty_s,
           Num{.unit = "s",
               .min = 0,
               .min_open = true,
               .help = "exact-penalty weight of constraint violations (bounds-only algorithms)"});
  v.number(
      "duration_s", duration_s,
      Num{.unit = "s", .min = 0, .help = "simulated time per scenario, 0: simulate.duration_s"});
  const Num cnt{.unit = "", .min = 0, .max = 100000, .help = ""};
  Num r = cnt, a = cnt, rs = cnt, rd = cnt, se = cnt, hs = cnt, hd = cnt;
  r.help = "re-solves after adding the re-check's worst violators as scenarios";
  a.help = "scenarios added per round (the re-check's worst violators)";
  rs.help = "Sobol points of the re-check after each solve (with the corners and a search)";
  rd.help = "scramble seed of the re-check's Sobol points";
  rd.max = kInf;
  se.help = "simulations of the NLopt worst-case search in each re-check";
  hs.help =
      "Sobol points of the final hold-out sweep (never a scenario); at least 1: a tuned case is "
      "written only if its hold-out passes";
  hs.min = 1;
  hd.help = "scramble seed of the hold-out (differs from the re-check's)";
  hd.max = kInf;
  v.integer("adaptive_rounds", adaptive_rounds, r);
  v.integer("added_per_round", added_per_round, a);
  v.integer("recheck_samples", recheck_samples, rs);
  v.integer("recheck_seed", recheck_seed, rd);
  v.integer("search_evals", search_evals, se);
  v.integer("holdout_samples", holdout_samples, hs);
  v.integer("holdout_seed", holdout_seed, hd);
  v.text("laws", laws, "laws to tune, comma-separated (sign, sat); empty: controller.law");
  v.list("force_period_multiples", force_period_multiples,
         Num{.unit = "1",
             .min = 1,
             .max = 100,
             .help = "force periods to try, as multiples of the position period; empty: the "
                     "case's"});
}

VSFC_SCHEMA_INSTANTIATE(OptimizeVariable)
VSFC_SCHEMA_INSTANTIATE(OptimizeConfig)

}  // namespace vsfc
