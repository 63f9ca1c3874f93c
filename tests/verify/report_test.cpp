// What `vsfc verify` and `vsfc check` print, rendered by the library: the sweep report (sampled,
// proven and assumed lines), the certificate's text, the options' own validation, and the
// [expect] verdicts of a case, each naming its key.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "vsfc/io/case.hpp"
#include "vsfc/verify/check.hpp"
#include "vsfc/verify/verify.hpp"

namespace vsfc {
namespace {

const std::string kFig4 = std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig4-sign.toml";

bool contains(const std::string& text, const std::string& needle) {
  return text.find(needle) != std::string::npos;
}

bool ends_with(const std::string& text, const std::string& end) {
  return text.size() >= end.size() && text.compare(text.size() - end.size(), end.size(), end) == 0;
}

Certificate two_statements(bool second_proven) {
  Certificate c;
  c.applies = true;
  c.certified = second_proven;
  c.task_mass_kg = 2.5;
  c.w_bound_N = 4;
  c.assumptions = {"rigid sensor", "exact nominal model"};
  c.statements.push_back({"band", "N", 0.125, kNaN, true, 1e4, 50, "|h| stays below this"});
  c.statements.push_back(
      {"settling", "s", 2.5, 2.3, second_proven, 3e4, 20, "the settling time is at most"});
  return c;
}

TEST(SweepReportText, HasTheSampledProvenAndAssumedLines) {
  SweepReport r;
  r.samples = 3, r.passed = 2, r.failed = 1;
  r.method = "lhs", r.seed = 7;
  r.stiffness_seen = "the environment's K_e (rigid sensor)";
  r.certificate = two_statements(false);
  const std::string t = r.text();
  EXPECT_EQ(t.rfind("sampled: 3 samples (lhs method, seed 7); 2 passed, 1 failed\n", 0), 0u) << t;
  for (const char* line :
       {"  condition ", "  Sarpturk (sampled)", "  spec item ", "  settling ",
        "  torque_saturation ", "(18), (22) and (22') use the environment's K_e"})
    EXPECT_TRUE(contains(t, line)) << "missing '" << line << "' in\n" << t;
  EXPECT_TRUE(contains(t, "certificate of the sampled loop: NOT CERTIFIED\n")) << t;
  // The proven column: yes for the band, NO for the settling time above its limit.
  EXPECT_TRUE(contains(t, "0.125 N")) << t;
  EXPECT_TRUE(contains(t, "yes        (10000, 50)  |h| stays below this")) << t;
  EXPECT_TRUE(contains(t, "NO         (30000, 20)  the settling time is at most")) << t;
  EXPECT_TRUE(contains(t, "  task-space mass along the normal 2.5 kg; |w| <= u0 = 4 N\n")) << t;
  EXPECT_TRUE(contains(t, "  assumed:\n  - rigid sensor\n  - exact nominal model\n")) << t;
  EXPECT_TRUE(ends_with(t, "\nverdict: FAIL\n")) << t;
  EXPECT_EQ(r.brief(), "3 samples, 2 passed, 1 failed");
}

TEST(SweepReportText, AllPassingAndCertifiedIsAPass) {
  SweepReport r;
  r.samples = 2, r.passed = 2;
  r.method = "grid";
  r.certificate = two_statements(true);
  const std::string t = r.text();
  EXPECT_TRUE(contains(t, "certificate of the sampled loop: CERTIFIED (every statement proven)"));
  EXPECT_TRUE(contains(t, "verdict: PASS\n")) << t;
  EXPECT_FALSE(contains(t, "CONTRADICTION")) << t;
  r.contradicted = 1, r.first_contradiction = "sample #4: band";
  EXPECT_TRUE(contains(r.text(),
                       "  CONTRADICTION: 1 sample(s) violate a certified bound; first: "
                       "sample #4: band\n"));
  EXPECT_TRUE(contains(r.text(), "verdict: FAIL\n"));
}

TEST(CertificateText, SaysWhyItDoesNotApply) {
  Certificate c;
  c.not_applicable = {"controller.law = \"sat\": the certificate covers the sign law"};
  EXPECT_EQ(c.text(),
            "certificate: DOES NOT APPLY to this case (nothing is proven; the sweep is the "
            "evidence):\n  - controller.law = \"sat\": the certificate covers the sign law\n");
  // From a case: the compliant sensor is named.
  const Certificate cc = certify(load_case(kFig4, {"tool.sensor=\"compliant\""}));
  EXPECT_TRUE(contains(cc.text(), "DOES NOT APPLY")) << cc.text();
  EXPECT_TRUE(contains(cc.text(), "rigid sensor")) << cc.text();
}

TEST(SweepOptions, ValidateThemselvesWithTheFlagMessages) {
  SweepOptions o;
  EXPECT_EQ(o.invalid(), "");
  o.method = "halton";
  EXPECT_EQ(o.invalid(), "--method halton: allowed grid, lhs, sobol, corners, random");
  o.method = "sobol";
  o.shard_k = 3, o.shard_n = 2;
  EXPECT_EQ(o.invalid(), "--shard 3/2: K must be in 1..N");
  o.shard_k = 0;
  EXPECT_EQ(o.invalid(), "--shard 0/2: K must be in 1..N");
  // The library entry point refuses what invalid() names, before any sample.
  o.method = "halton", o.shard_k = 1, o.progress = false;
  try {
    run_sweep(load_case(kFig4), o);
    ADD_FAILURE() << "an unknown method was accepted";
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "--method halton: allowed grid, lhs, sobol, corners, random");
  }
}

const ExpectationVerdict* find(const CheckResult& r, const std::string& key) {
  for (const auto& v : r.verdicts)
    if (v.key == key) return &v;
  return nullptr;
}

TEST(Check, EachExpectationIsDecidedAndNamesItsKey) {
  // The paper case settles within its 2.3 s; no arm has a steady ripple of a micronewton. No
  // sweep: the expectations on one simulation and the certificate.
  const Case c = load_case(kFig4, {"expect.sweep_samples=0", "expect.ripple_pp_N_max=1e-6"});
  std::vector<std::string> streamed;
  CheckOptions o;
  o.on_verdict = [&](const ExpectationVerdict& v) { streamed.push_back(v.key); };
  const CheckResult r = check_expectations(c, o);
  const ExpectationVerdict* settling = find(r, "expect.settling_time_s_max");
  ASSERT_NE(settling, nullptr);
  EXPECT_TRUE(settling->pass);
  EXPECT_EQ(settling->what, "settling_time_s <=");
  EXPECT_EQ(settling->limit, "2.3 s");
  const ExpectationVerdict* ripple = find(r, "expect.ripple_pp_N_max");
  ASSERT_NE(ripple, nullptr);
  EXPECT_FALSE(ripple->pass);
  EXPECT_EQ(ripple->limit, "1e-06 N");
  const ExpectationVerdict* cert = find(r, "expect.certified");
  ASSERT_NE(cert, nullptr);
  EXPECT_TRUE(cert->pass);
  EXPECT_EQ(cert->measured, "true");
  EXPECT_FALSE(r.pass());
  // Every verdict was reported as it was decided, in table order.
  ASSERT_EQ(streamed.size(), r.verdicts.size());
  for (size_t i = 0; i < streamed.size(); ++i) EXPECT_EQ(streamed[i], r.verdicts[i].key);
  // The table: a row per expectation named by the case file, then the verdict.
  const std::string t = r.text();
  EXPECT_EQ(t.rfind(check_header_text() + "\n", 0), 0u) << t;
  EXPECT_TRUE(contains(t, settling->text("paper-fig4-sign.toml") + "\n")) << t;
  EXPECT_TRUE(contains(settling->text("x.toml"), "pass"));
  EXPECT_TRUE(contains(ripple->text("x.toml"), "FAIL"));
  EXPECT_TRUE(ends_with(t, "\nsome expectations FAIL\n")) << t;
}

TEST(Check, ASweepExpectationThatFailsNamesItsKey) {
  // Four grid samples (2 x 2 over K_e x D_e) pass, but none settles within a millisecond.
  Case c = load_case(kFig4, {"verify.method=\"grid\""});
  c.expect = ExpectConfig{};
  c.expect.sweep_samples = 4;
  c.expect.sweep_settling_time_s_max = 0.001;
  const CheckResult r = check_expectations(c);
  const ExpectationVerdict* frac = find(r, "expect.pass_fraction_min");
  ASSERT_NE(frac, nullptr);
  EXPECT_TRUE(frac->pass) << frac->measured;
  EXPECT_EQ(frac->measured, "4/4");
  const ExpectationVerdict* slow = find(r, "expect.sweep_settling_time_s_max");
  ASSERT_NE(slow, nullptr);
  EXPECT_FALSE(slow->pass) << slow->measured;
  EXPECT_EQ(find(r, "expect.settling_time_s_max"), nullptr) << "not asked for, not checked";
  EXPECT_FALSE(r.pass());
}

}  // namespace
}  // namespace vsfc
