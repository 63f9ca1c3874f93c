// Keys of the [verify] and [expect] sections (include/vsfc/case/verification.hpp).
#include "schema_visitors.hpp"
#include "vsfc/case/verification.hpp"
#include "vsfc/io/schema.hpp"

namespace vsfc {

using schema::Num;

template <class V>
void VerifyConfig::visit(V& v) {
  v.list("stiffness_N_per_m", stiffness_N_per_m,
         Num{.unit = "N/m",
             .min = 0,
             .min_open = true,
             .help = "box of the normal stiffness K_e: [min, max]"},
         2);
  v.list("damping_N_s_per_m", damping_N_s_per_m,
         Num{.unit = "N s/m", .min = 0, .help = "box of the normal damping D_e: [min, max]"}, 2);
  v.list(
      "payload_mass_kg", payload_mass_kg,
      Num{.unit = "kg", .min = 0, .help = "box of the unknown payload: [min, max] (empty: fixed)"});
  v.list("friction_scale", friction_scale,
         Num{.unit = "1",
             .min = 0,
             .help = "box of the plant friction scale: [min, max] (empty: fixed)"});
  v.list(
      "delay_s", delay_s,
      Num{.unit = "s",
          .min = 0,
          .help = "box of the sensor delay: [min, max], rounded to whole samples (empty: fixed)"});
  v.boolean("vary_noise_seed", vary_noise_seed,
            "sample i uses noise seed measurement.noise_seed + i");
  v.integer("samples", samples,
            Num{.unit = "", .min = 1, .max = 10000000, .help = "sweep size (--samples overrides)"});
  v.choice("method", method, {"grid", "lhs", "sobol", "corners", "random"},
           "how the box is sampled");
  v.integer("seed", seed,
            Num{.unit = "", .min = 0, .help = "seed of lhs, random and sobol (--seed overrides)"});
}

template <class V>
void SpecConfig::visit(V& v) {
  v.number("settling_deadline_s", settling_deadline_s,
           Num{.unit = "s",
               .min = 0,
               .min_open = true,
               .help = "settled (inside the band for good) at most this long after each step"});
  v.number("band_pct", band_pct,
           Num{.unit = "%",
               .min = 0,
               .max = 50,
               .min_open = true,
               .help = "settling band, % of the step"});
  v.number("band_N", band_N,
           Num{.unit = "N", .min = 0, .help = "absolute settling band (> 0 replaces band_pct)"});
  v.number("overshoot_pct_max", overshoot_pct_max,
           Num{.unit = "%", .min = 0, .allow_inf = true, .help = "overshoot at most"});
  v.number("steady_error_N_max", steady_error_N_max,
           Num{.unit = "N",
               .min = 0,
               .allow_inf = true,
               .help = "|mean force error| over the steady window at most (0: the band)"});
  v.number("ripple_pp_N_max", ripple_pp_N_max,
           Num{.unit = "N",
               .min = 0,
               .allow_inf = true,
               .help = "peak-to-peak force error over the steady window at most (0: the band's "
                       "full width, 2 x band)"});
  v.number("window_s", window_s,
           Num{.unit = "s",
               .min = 0,
               .min_open = true,
               .help = "steady window: the last window_s of the run (after the deadline)"});
  v.boolean("allow_contact_loss", allow_contact_loss,
            "a row out of contact fails a sample unless true");
  v.boolean("allow_torque_saturation", allow_torque_saturation,
            "a clipped joint torque fails a sample unless true");
  v.boolean("allow_joint_limit_excursion", allow_joint_limit_excursion,
            "a row with a joint outside its range [q_min, q_max] fails a sample unless true");
}

template <class V>
void ExpectConfig::visit(V& v) {
  const Num lim{.unit = "", .min = 0, .allow_inf = true};
  Num st = lim, ov = lim, ch = lim, ss = lim;
  st.unit = "s", st.help = "settling time at most (inf: not checked)";
  ov.unit = "%", ov.help = "overshoot at most";
  ch.unit = "N", ch.help = "steady ripple (peak to peak over the spec window) at most";
  ss.unit = "N", ss.help = "|steady-state error| at most";
  v.number("settling_time_s_max", settling_time_s_max, st);
  v.number("overshoot_pct_max", overshoot_pct_max, ov);
  v.number("ripple_pp_N_max", ripple_pp_N_max, ch);
  v.number("steady_state_error_N_max", steady_state_error_N_max, ss);
  Num pe = lim;
  pe.unit = "rad",
  pe.help =
      "null-space posture error (largest joint deviation from the posture target over the "
      "run) at most; arms with more than 6 joints";
  v.number("posture_error_rad_max", posture_error_rad_max, pe);
  v.optional_boolean("certified", certified,
                     "the sampled-loop certificate (on its grid over the box) must be this");
  v.integer("sweep_samples", sweep_samples,
            Num{.unit = "", .min = 0, .max = 100000, .help = "> 0: run a sweep of this size"});
  v.number("pass_fraction_min", pass_fraction_min,
           Num{.unit = "1",
               .min = 0,
               .max = 1,
               .help = "with sweep_samples: share of samples that must pass"});
  Num sst = lim, sov = lim;
  sst.unit = "s", sst.help = "with sweep_samples: every sample settles within (worst case)";
  sov.unit = "%", sov.help = "with sweep_samples: overshoot of every sample at most";
  v.number("sweep_settling_time_s_max", sweep_settling_time_s_max, sst);
  v.number("sweep_overshoot_pct_max", sweep_overshoot_pct_max, sov);
  v.integer("holdout_samples", holdout_samples,
            Num{.unit = "",
                .min = 0,
                .max = 100000,
                .help = "> 0: a hold-out sweep of this many scrambled Sobol points; every one "
                        "must pass"});
  v.integer("holdout_seed", holdout_seed,
            Num{.unit = "", .min = 0, .help = "scramble seed of the hold-out sweep"});
}

VSFC_SCHEMA_INSTANTIATE(VerifyConfig)
VSFC_SCHEMA_INSTANTIATE(ExpectConfig)
VSFC_SCHEMA_INSTANTIATE(SpecConfig)

}  // namespace vsfc
