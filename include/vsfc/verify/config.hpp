#pragma once
// Case sections of `vsfc verify` ([verify]: the environment box and the sweep) and of
// `vsfc check` ([expect]: what CI asserts about a case).
#include <optional>
#include <string>
#include <vector>

#include "vsfc/model/robot_model.hpp"

namespace vsfc {

/// [verify]: the box of environments (normal axis) and plant uncertainties, and the sweep.
struct VerifyConfig {
  std::vector<double> stiffness_N_per_m = {2.5e4, 1e5};   ///< K_e [min, max]
  std::vector<double> damping_N_s_per_m = {25.0, 100.0};  ///< D_e [min, max]
  std::vector<double> payload_mass_kg;  ///< [min, max]; empty: plant.payload_mass_kg
  std::vector<double> friction_scale;   ///< [min, max]; empty: plant.friction_scale
  std::vector<double> delay_s;          ///< [min, max]; rounded to whole sensor samples
  bool vary_noise_seed = false;         ///< sample i uses noise seed measurement.noise_seed + i
  long samples = 64;
  std::string method = "lhs";  ///< grid | lhs | sobol | corners | random
  long seed = 1;
  double initial_error_m = 0.0;          ///< certificate: bound on |e(0)| per task axis
  double initial_error_rate_m_s = 1e-4;  ///< certificate: bound on |e'(0)| per task axis
  template <class V>
  void visit(V& v);
};

/// [expect]: each key that is set is checked by `vsfc check` (inf / absent: not checked).
struct ExpectConfig {
  double settling_time_s_max = kInf;
  double overshoot_pct_max = kInf;
  double chatter_pp_N_max = kInf;
  double steady_state_error_N_max = kInf;  ///< on |steady_state_error_N|
  std::optional<bool> certified;           ///< the certificate of condition (22') over the box
  long sweep_samples = 0;                  ///< > 0: run a sweep of this size ([verify] method/seed)
  double pass_fraction_min = 1.0;          ///< with sweep_samples: share of samples that pass
  double sweep_settling_time_s_max = kInf;  ///< with sweep_samples: slowest sample settles by
  double sweep_overshoot_pct_max = kInf;    ///< with sweep_samples: largest overshoot
  template <class V>
  void visit(V& v);
};

}  // namespace vsfc
