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
  template <class V>
  void visit(V& v);
};

/// [spec]: what "settled" and "passes" mean. Every verdict of verify, optimize and check uses it;
/// simulate and analyze report the same metrics.
struct SpecConfig {
  double settling_deadline_s = 3.0;      ///< after each reference step (end of its ramp), s
  double band_pct = 2.0;                 ///< settling band, % of the step
  double band_N = 0.0;                   ///< absolute settling band, N (> 0: replaces band_pct)
  double overshoot_pct_max = 10.0;       ///< % of the step
  double steady_error_N_max = 0.0;       ///< |mean offset| over the window, N (0: the band)
  double ripple_pp_N_max = 0.0;          ///< peak-to-peak over the window, N (0: 2 x the band)
  double window_s = 1.0;                 ///< the steady window: the last window_s of the run, s
  bool allow_contact_loss = false;       ///< a row out of contact fails the sample unless true
  bool allow_torque_saturation = false;  ///< a clipped torque fails the sample unless true
  /// A row with a joint outside its range [q_min, q_max] fails the sample unless true.
  bool allow_joint_limit_excursion = false;
  template <class V>
  void visit(V& v);
};

/// [expect]: each key that is set is checked by `vsfc check` (inf / absent: not checked).
struct ExpectConfig {
  double settling_time_s_max = kInf;
  double overshoot_pct_max = kInf;
  double ripple_pp_N_max = kInf;           ///< steady ripple (peak to peak over the spec window)
  double steady_state_error_N_max = kInf;  ///< on |steady_state_error_N|
  double posture_error_rad_max = kInf;     ///< null-space posture error over the run (n > 6)
  std::optional<bool> certified;           ///< the sampled-loop certificate over the box
  long holdout_samples = 0;  ///< > 0: a hold-out sweep (sobol, holdout_seed) of this size
  long holdout_seed = 0;     ///< Sobol scramble seed of the hold-out (one the optimizer never used)
  long sweep_samples = 0;    ///< > 0: run a sweep of this size ([verify] method/seed)
  double pass_fraction_min = 1.0;           ///< with sweep_samples: share of samples that pass
  double sweep_settling_time_s_max = kInf;  ///< with sweep_samples: slowest sample settles by
  double sweep_overshoot_pct_max = kInf;    ///< with sweep_samples: largest overshoot
  template <class V>
  void visit(V& v);
};

}  // namespace vsfc
