// Keys of the [verify] and [expect] sections (include/vsfc/verify/config.hpp).
#include "vsfc/io/schema.hpp"
#include "vsfc/verify/config.hpp"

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
            Num{.unit = "", .min = 0, .help = "seed of lhs and random (--seed overrides)"});
  v.number("initial_error_m", initial_error_m,
           Num{.unit = "m", .min = 0, .help = "certificate: bound on the position loop's |e(0)|"});
  v.number(
      "initial_error_rate_m_s", initial_error_rate_m_s,
      Num{.unit = "m/s", .min = 0, .help = "certificate: bound on the position loop's |e'(0)|"});
}

template <class V>
void ExpectConfig::visit(V& v) {
  const Num lim{.unit = "", .min = 0, .allow_inf = true};
  Num st = lim, ov = lim, ch = lim, ss = lim;
  st.unit = "s", st.help = "settling time at most (inf: not checked)";
  ov.unit = "%", ov.help = "overshoot at most";
  ch.unit = "N", ch.help = "chattering peak to peak at most";
  ss.unit = "N", ss.help = "|steady-state error| at most";
  v.number("settling_time_s_max", settling_time_s_max, st);
  v.number("overshoot_pct_max", overshoot_pct_max, ov);
  v.number("chatter_pp_N_max", chatter_pp_N_max, ch);
  v.number("steady_state_error_N_max", steady_state_error_N_max, ss);
  v.optional_boolean("certified", certified, "the certificate of condition (22') must be this");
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
}

VSFC_SCHEMA_INSTANTIATE(VerifyConfig)
VSFC_SCHEMA_INSTANTIATE(ExpectConfig)

}  // namespace vsfc
