#pragma once
// Case section of `vsfc optimize` ([optimize]: the decision variables, the scenario set, the
// limits and the budget). See docs/optimize.md.
#include <string>
#include <vector>

#include "vsfc/model/robot_model.hpp"

namespace vsfc {

/// One decision variable: a tunable case key (every entry of a list, or one entry with a 1-based
/// index, e.g. controller.Kp_1_per_s2[3]) between min and max, in the key's own unit.
struct OptimizeVariable {
  std::string key;
  double min = 0.0, max = 0.0;
  bool log = false;  ///< search log(value) (min > 0): for gains spanning decades
  template <class V>
  void visit(V& v);
};

/// [optimize]
struct OptimizeConfig {
  std::vector<OptimizeVariable> variable;
  long interior_scenarios = 4;         ///< Latin hypercube points inside the [verify] box
  long seed = 1;                       ///< of the Latin hypercube and the stochastic algorithms
  std::string algorithm = "direct_l";  ///< global stage: direct_l | crs2 | isres | none
  std::string local = "sbplx";   ///< local polish: sbplx | neldermead | cobyla | bobyqa | none
  long max_evals = 300;          ///< candidate evaluations in all (each: every scenario)
  double max_time_s = 0.0;       ///< 0: no time limit
  double local_share = 0.4;      ///< share of the evaluations given to the local polish
  bool require_verified = true;  ///< condition 4 holds in every scenario; certificate proven
  double regularisation = 0.2;   ///< weight of the band-excess integral (1)
  double penalty_s = 10.0;       ///< exact-penalty weight for bounds-only algorithms, s
  double duration_s = 0.0;       ///< simulated time per scenario; 0: simulate.duration_s
  long adaptive_rounds = 3;      ///< re-solves after adding the re-check's worst violators
  long added_per_round = 4;      ///< scenarios added per round (the worst violators)
  long recheck_samples = 256;    ///< Sobol points of the re-check after each solve
  long recheck_seed = 101;       ///< scramble seed of the re-check
  long search_evals = 20;        ///< simulations of the worst-case search in each re-check
  long holdout_samples = 400;    ///< Sobol points of the final hold-out (never a scenario)
  long holdout_seed = 202;       ///< scramble seed of the hold-out
  std::string laws;              ///< comma-separated laws to try (sign, sat); "": the case's
  std::vector<double> force_period_multiples;  ///< T_F / T_P to try; empty: the case's
  template <class V>
  void visit(V& v);
};

}  // namespace vsfc
