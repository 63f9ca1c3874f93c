// The sampled-loop certificate: where it applies, what it refuses, and that no trajectory of a
// dense sweep of the simulated arm exceeds a bound it certified (the self-consistency check of
// every sweep, here on points, seeds and cases the certificate was not designed on).
#include "vsfc/verify/certificate.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "vsfc/io/case.hpp"
#include "vsfc/sim/simulator.hpp"
#include "vsfc/verify/verify.hpp"

namespace vsfc {
namespace {

std::string path(const char* name) {
  return std::string(VSFC_SOURCE_DIR) + "/cases/" + name;
}

bool mentions(const Certificate& c, const std::string& needle) {
  for (const auto& w : c.not_applicable)
    if (w.find(needle) != std::string::npos) return true;
  return false;
}

TEST(Certificate, SaysWhichAssumptionACaseBreaks) {
  const std::string fig4 = path("paper-fig4-sign.toml");
  ASSERT_TRUE(certify(load_case(fig4)).applies);
  const std::vector<std::pair<std::string, std::string>> broken = {
      {"tool.sensor=\"compliant\"", "rigid sensor"},
      {"plant.friction=true", "joint friction"},
      {"controller.surface_time_constant_s=[0.03,0.03,0.03]", "T_s != T_f"},
      {"measurement.noise_std_N=0.01", "noise"},
      {"verify.payload_mass_kg=[0,0.5]", "payload"},
      {"controller.law=\"sat\"", "sign law"},
      {"environment.tangential=\"spring_damper\"", "frictionless"},
      {"reference.segment[1].ramp_s=0.2", "ramp"},
  };
  for (const auto& [set, why] : broken) {
    const Certificate c = certify(load_case(fig4, {set}));
    EXPECT_FALSE(c.applies) << set;
    EXPECT_FALSE(c.certified) << set;
    EXPECT_TRUE(mentions(c, why)) << set << ": expected a reason naming " << why;
  }
  // The compliant paper case names both of its departures.
  const Certificate cc = certify(load_case(path("paper-fig4-compliant.toml")));
  EXPECT_TRUE(mentions(cc, "rigid sensor"));
  EXPECT_TRUE(mentions(cc, "joint friction"));
}

TEST(Certificate, StatementsCoverTheSpecAndItsLimits) {
  const Case c = load_case(path("paper-fig4-sign.toml"));
  const Certificate cert = certify(c);
  ASSERT_TRUE(cert.certified) << cert.summary();
  std::vector<std::string> names;
  for (const auto& st : cert.statements) names.push_back(st.name);
  for (const char* n : {"stable", "reaching", "band", "force_error", "reaching_time", "settling",
                        "overshoot", "contact", "steady_error", "steady_ripple"})
    EXPECT_NE(std::find(names.begin(), names.end(), n), names.end()) << n;
  for (const auto& st : cert.statements)
    if (st.name == "settling") {
      EXPECT_EQ(st.limit, c.spec.settling_deadline_s);
      // Just below the certified bound the settling statement fails; just above it holds.
      for (double f : {0.98, 1.02}) {
        const Certificate k =
            certify(load_case(path("paper-fig4-sign.toml"),
                              {"spec.settling_deadline_s=" + std::to_string(f * st.bound)}));
        EXPECT_EQ(k.certified, f > 1) << f;
      }
    }
  EXPECT_LT(cert.refinement_change, 0.05) << "the grid resolves the box";
  // The proof's chain of bounds: after reaching, |h| < J; the force error ends below the
  // ultimate bound F_inf; the steady bound a trajectory is held to lies between F_inf and the
  // spec's band (the transient is waited out until half the gap is left).
  ASSERT_EQ(cert.steps.size(), 1u);
  const CertStepBounds& b = cert.steps[0];
  EXPECT_GT(cert.force_error_N, 0.5 * cert.band_h_N) << "an error below J/2 is not a bound";
  EXPECT_NEAR(b.steady_bound_N, 0.5 * (b.band_N + cert.force_error_N), 1e-12);
  EXPECT_LT(cert.force_error_N, b.band_N);
  EXPECT_GT(b.steady_from_s, b.reaching_s);
  // The metrics' filter W_f needs at least T_f ln(S / band) to forget a 3 N step: any sound
  // settling bound has that lag on top of the time the raw force enters its steady bound.
  EXPECT_GT(b.settling_s - b.steady_from_s,
            c.measurement.filter_time_constant_s * std::log(b.size_N / b.band_N));
  EXPECT_NEAR(cert.w_bound_N, c.controller.switching_gain_N[2], 0);
}

TEST(Certificate, ATrajectoryBeyondABoundIsAContradiction) {
  // The check of every sweep: a trajectory is compared with each certified bound. Tighten one
  // bound at a time below what the nominal trajectory does and the check must say so.
  const Case c = load_case(path("paper-fig4-sign.toml"));
  Case run = c;
  run.simulate.duration_s = spec_duration_s(c);
  const SimulationResult sim = simulate(run);
  const Certificate cert = certify(c);
  ASSERT_TRUE(cert.certified);
  EXPECT_TRUE(certificate_contradictions(cert, run, sim.rows).empty());
  auto broken = [&](auto edit, const char* needle) {
    Certificate k = cert;
    edit(k);
    const auto v = certificate_contradictions(k, run, sim.rows);
    ASSERT_FALSE(v.empty()) << needle;
    EXPECT_NE(v.front().find(needle), std::string::npos) << v.front();
  };
  // Each bound 10 % below what the trajectory actually reaches: a check looser than the bound
  // by more than that would miss it.
  const CertStepBounds& b = cert.steps[0];
  double h_max = 0, w_max = 0, e_max = 0;
  for (const auto& r : sim.rows) {
    w_max = std::max(w_max, std::abs(r.w[2]));
    if (r.force_tick && r.t >= b.t_step_s + b.reaching_s) h_max = std::max(h_max, std::abs(r.h[2]));
    if (r.t >= b.t_step_s + b.steady_from_s)
      e_max = std::max(e_max, std::abs(r.f_true[2] - b.target_N));
  }
  ASSERT_GT(h_max, 0);
  ASSERT_GT(e_max, 0);
  broken([&](Certificate& k) { k.band_h_N = 0.9 * h_max; }, "certified band");
  broken([&](Certificate& k) { k.w_bound_N = 0.9 * w_max; }, "u0");
  broken([&](Certificate& k) { k.steps[0].steady_bound_N = 0.9 * e_max; }, "|f - f_d|");
  broken([](Certificate& k) { k.steps[0].min_force_N = 5.0; }, "contact force");
  broken([](Certificate& k) { k.steps[0].settling_s = 1.0; }, "settling");
  broken([](Certificate& k) { k.steps[0].overshoot_pct = 0.01; }, "overshoot");
  // In a sweep's sample, a contradiction fails the sample and is reported with it.
  Certificate k = cert;
  k.band_h_N = 0.9 * h_max;
  const SampleResult ok = evaluate_sample(c, 0, {}, matched_surface_gain(c), &cert);
  const SampleResult bad = evaluate_sample(c, 0, {}, matched_surface_gain(c), &k);
  EXPECT_TRUE(ok.pass);
  EXPECT_TRUE(ok.contradictions.empty());
  EXPECT_FALSE(bad.pass);
  EXPECT_NE(bad.contradictions.find("certified band"), std::string::npos) << bad.contradictions;
}

// Acceptance: for the Fig. 4 case, the tuned case and a deliberately marginal one, a 300-point
// sweep (a seed none of them was designed or tuned on) finds no trajectory that exceeds a
// certified bound, and every sample passes.
TEST(Certificate, NoTrajectoryOfA300PointSweepExceedsACertifiedBound) {
  for (const char* name : {"paper-fig4-sign.toml", "tuned-sign.toml", "marginal-sign.toml"}) {
    const Case c = load_case(path(name));
    SweepOptions o;
    o.samples = 300;
    o.method = "lhs";
    o.seed = 424242;
    o.progress = false;
    o.certify = true;
    const SweepReport r = run_sweep(c, o);
    ASSERT_TRUE(r.certificate.has_value());
    EXPECT_TRUE(r.certificate->certified) << name << ": " << r.certificate->summary();
    EXPECT_EQ(r.samples, 300) << name;
    EXPECT_EQ(r.contradicted, 0) << name << ": " << r.first_contradiction;
    EXPECT_EQ(r.failed, 0) << name;
  }
}

}  // namespace
}  // namespace vsfc
