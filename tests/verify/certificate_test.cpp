// The sampled-loop certificate: where it applies, what it refuses, and that no trajectory of a
// dense sweep of the simulated arm exceeds a bound it certified (the self-consistency check of
// every sweep, here on points, seeds and cases the certificate was not designed on); its fast
// inner loops against plain per-row references, to the bit.
#include "vsfc/verify/certificate.hpp"

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <string>

#include "common/random.hpp"
#include "verify/certificate_detail.hpp"  // internal: src/ is on this test's include path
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

// --- The certificate's two fast inner loops against one plain pass per row, to the bit ---

using detail::Row3;
using Eigen::Matrix3d;
using Eigen::Vector3d;

uint64_t bits(double x) {
  return std::bit_cast<uint64_t>(x);
}

// (a0 b0 + a1 b1) + a2 b2: the order the certificate's comments give c.dot(x) and c * P.
double dot3(double a0, double a1, double a2, double b0, double b1, double b2) {
  return (a0 * b0 + a1 * b1) + a2 * b2;
}

// Entry i of c P, summed as dot3 sums it.
Row3 times(const Row3& c, const Matrix3d& P) {
  Row3 r;
  for (int i = 0; i < 3; ++i) r[i] = dot3(c[0], c[1], c[2], P(0, i), P(1, i), P(2, i));
  return r;
}

struct L1Row {
  double sum = kInf;
  long terms = 0;  // the terms summed before it stopped (0: it never did)
};

// sum_n |c F^n v| for one row at a time, scalar, with the production's stopping rule: every 32
// terms, once p = ||F^N||_F < 0.5 (F^N as products of F^32), stop when the tail
// ||c|| p / (1 - p) sum_(i<N) ||F^i v|| is below 1e-12 of the sum (or below 1e-300).
std::vector<L1Row> l1_reference(const std::vector<Row3>& cs, const Matrix3d& F, const Vector3d& v) {
  Matrix3d F32 = F;
  for (int i = 0; i < 5; ++i) F32 = F32 * F32;
  std::vector<L1Row> out;
  for (const Row3& c : cs) {
    L1Row r;
    const double cn = c.norm();
    Vector3d x = v;
    Matrix3d P = Matrix3d::Identity();
    double sum = 0, norms = 0;
    for (long n = 0; n < 400000; ++n) {
      sum += std::abs(dot3(c[0], c[1], c[2], x[0], x[1], x[2]));
      norms += x.norm();
      x = F * x;
      if ((n + 1) % 32 != 0) continue;
      P = F32 * P;
      const double p = P.norm();
      if (!(p < 0.5)) continue;
      const double tail = cn * p / (1 - p) * norms;
      if (tail <= 1e-12 * sum || tail < 1e-300) {
        r = {sum + tail, n + 1};
        break;
      }
    }
    out.push_back(r);
  }
  return out;
}

// tr(m) = max_j Jb |c_j Ft^(m-1) q| + |c_j Ft^m| eta for m = 1, 2, ..., one tick at a time, with
// the production's stop (||Ft^m|| < 1e-12 after m > 8, or M) and tail. `odd_max` counts the m
// at which an odd tick is strictly above every even one (what skipping odd ticks would miss).
detail::Transient transient_reference(const std::vector<Row3>& cs, const Matrix3d& Ft,
                                      const Vector3d& q, const Vector3d& eta, double Jb, long M,
                                      long& odd_max) {
  detail::Transient t;
  t.tr = {0.0};
  t.Mused = M;
  double cmax = 0;
  for (const Row3& c : cs) cmax = std::max(cmax, c.norm());
  Matrix3d Pm = Matrix3d::Identity();  // Ft^(m-1)
  for (long m = 1; m <= M; ++m) {
    const Matrix3d Pn = Ft * Pm;  // Ft^m
    double v = 0, v_even = 0;
    for (size_t j = 0; j < cs.size(); ++j) {
      const Row3 rm1 = times(cs[j], Pm), r = times(cs[j], Pn);
      const double vj =
          Jb * std::abs(dot3(rm1[0], rm1[1], rm1[2], q[0], q[1], q[2])) +
          dot3(std::abs(r[0]), std::abs(r[1]), std::abs(r[2]), eta[0], eta[1], eta[2]);
      v = std::max(v, vj);
      if (j % 2 == 0) v_even = std::max(v_even, vj);
    }
    if (v > v_even) ++odd_max;
    t.tr.push_back(v);
    const double norm_Pn = Pn.norm();
    t.K0 = std::max(t.K0, norm_Pn);
    t.pM1 = Pm.norm();
    Pm = Pn;
    if (norm_Pn < 1e-12 && m > 8) {
      t.Mused = m;
      break;
    }
  }
  t.tail = Pm.norm() < 1 ? (Jb * cmax * q.norm() + cmax * eta.norm()) * t.pM1 * t.K0 : kInf;
  return t;
}

// Bitwise equal l1 sums; returns whether the rows stopped at different terms (what stopping
// every row at the first one's stop would get wrong).
bool expect_l1_matches(const std::vector<Row3>& cs, const Matrix3d& F, const Vector3d& v,
                       const std::string& what) {
  std::vector<double> got;
  detail::l1(cs, F, v, got);
  const std::vector<L1Row> ref = l1_reference(cs, F, v);
  EXPECT_EQ(got.size(), cs.size()) << what;
  bool differ = false;
  for (size_t i = 0; i < cs.size() && i < got.size(); ++i) {
    EXPECT_EQ(bits(got[i]), bits(ref[i].sum))
        << what << ", row " << i << " of " << cs.size() << ": " << got[i] << " vs " << ref[i].sum;
    differ = differ || ref[i].terms != ref[0].terms;
  }
  return differ;
}

// Bitwise equal transients; returns how many m an odd tick decided.
long expect_transient_matches(const std::vector<Row3>& cs, const Matrix3d& Ft, const Vector3d& q,
                              const Vector3d& eta, double Jb, long M, const std::string& what) {
  long odd_max = 0;
  const detail::Transient ref = transient_reference(cs, Ft, q, eta, Jb, M, odd_max);
  const detail::Transient got = detail::transient(cs, Ft, q, eta, Jb, M);
  EXPECT_EQ(got.Mused, ref.Mused) << what;
  EXPECT_EQ(bits(got.K0), bits(ref.K0)) << what;
  EXPECT_EQ(bits(got.pM1), bits(ref.pM1)) << what;
  EXPECT_EQ(bits(got.tail), bits(ref.tail)) << what << ": " << got.tail << " vs " << ref.tail;
  EXPECT_EQ(got.tr.size(), ref.tr.size()) << what;
  long wrong = 0;
  for (size_t m = 0; m < std::min(got.tr.size(), ref.tr.size()); ++m)
    if (bits(got.tr[m]) != bits(ref.tr[m]) && wrong++ < 3)
      ADD_FAILURE() << what << ", tr(" << m << ") = " << got.tr[m] << " vs " << ref.tr[m];
  EXPECT_EQ(wrong, 0) << what << ": tr(m) differs at that many m";
  return odd_max;
}

// A random 3 x 3 map of spectral radius rho (non-normal: transients above rho^n), on states of
// scales 1, 1e-4 and 1e-2 as (w, e, X') in N, m and m/s: then rows that weigh the small states
// heavily need more terms than the others.
Matrix3d random_map(test::Rng& g, double rho) {
  Matrix3d A;
  for (int i = 0; i < 9; ++i) A(i / 3, i % 3) = g.uniform(-1, 1);
  const Eigen::DiagonalMatrix<double, 3> D(1, 1e-4, 1e-2), Di(1, 1e4, 1e2);
  return D * A * Di * (rho / A.eigenvalues().cwiseAbs().maxCoeff());
}

// Rows whose entries mix magnitudes 1 and 1e5, as the force rows over (w, e, X') do; one zero
// row among many (its tail is 0: it stops at the first check).
std::vector<Row3> random_rows(test::Rng& g, size_t n) {
  std::vector<Row3> cs(n);
  for (Row3& c : cs)
    for (int k = 0; k < 3; ++k) c[k] = g.uniform(-1, 1) * (g.uniform(0, 1) < 0.5 ? 1.0 : 1e5);
  if (n > 8) cs[5].setZero();
  return cs;
}

const std::vector<size_t> kRowCounts = {1, 2, 3, 4, 7, 8, 33};

TEST(CertificateDetail, L1EqualsAPassPerRowBitwiseOnRandomMaps) {
  test::Rng g(2024);
  int differ = 0, calls = 0;  // of the calls with more than one row
  for (const double rho : {0.3, 0.6, 0.8, 0.95})
    for (const size_t n : kRowCounts) {
      const Matrix3d F = random_map(g, rho);
      const Vector3d v(g.uniform(-1, 1), g.uniform(-1e-4, 1e-4), g.uniform(-1e-2, 1e-2));
      const bool d =
          expect_l1_matches(random_rows(g, n), F, v,
                            "rho " + std::to_string(rho) + ", " + std::to_string(n) + " rows");
      if (n > 1) differ += d, ++calls;
    }
  // Rows of one call stop at different terms in most calls: a shared stop would show.
  EXPECT_GE(2 * differ, calls) << "rows that stop together cannot tell per-row stops apart";
  // Not contracting: no row ever stops, every sum is infinite.
  for (const double rho : {1.0, 1.02}) {
    const std::vector<Row3> cs = random_rows(g, 3);
    const Matrix3d F = random_map(g, rho);
    expect_l1_matches(cs, F, Vector3d(1, -1, 0.5), "rho " + std::to_string(rho));
    std::vector<double> out;
    detail::l1(cs, F, Vector3d(1, -1, 0.5), out);
    for (const double s : out) EXPECT_EQ(s, kInf) << "rho " << rho;
  }
}

// The rows analyse() passes: alpha and the unit rows over (F, q), the force rows over
// (Ft, (Ft - I) q), at the Fig. 4 case's environment and its box's corners.
TEST(CertificateDetail, L1EqualsAPassPerRowBitwiseOnTheFig4Model) {
  const Case c = load_case(path("paper-fig4-sign.toml"));
  for (const auto& [Ke, De] : std::vector<std::pair<double, double>>{
           {5e4, 50}, {2.5e4, 25}, {2.5e4, 100}, {1e5, 25}, {1e5, 100}}) {
    const detail::ReducedModel m = detail::reduced_model(c, Ke, De);
    const std::string at = "K_e " + std::to_string(Ke) + ", D_e " + std::to_string(De);
    ASSERT_EQ(m.c.size(), 6u) << at;
    expect_l1_matches({m.alpha, Row3::Unit(0), Row3::Unit(1), Row3::Unit(2)}, m.F, m.q,
                      at + ", alpha and units");
    EXPECT_TRUE(
        expect_l1_matches(m.c, m.Ft, (m.Ft - Matrix3d::Identity()) * m.q, at + ", force rows"))
        << at << ": the force rows all stop at one term, so a shared stop would go unseen";
  }
}

TEST(CertificateDetail, TransientEqualsATickByTickLoopBitwiseOnRandomMaps) {
  test::Rng g(77);
  long odd = 0;
  for (const double rho : {0.3, 0.6, 0.8, 0.95})
    for (const size_t n : kRowCounts) {
      const Matrix3d Ft = random_map(g, rho);
      const Vector3d q(g.uniform(-1, 1), g.uniform(-1e-4, 1e-4), g.uniform(-1e-2, 1e-2));
      const Vector3d eta(g.uniform(0, 2), g.uniform(0, 1e-4), g.uniform(0, 1e-2));
      odd += expect_transient_matches(
          random_rows(g, n), Ft, q, eta, g.uniform(0.1, 10), 20000,
          "rho " + std::to_string(rho) + ", " + std::to_string(n) + " ticks");
    }
  // Stopped at M before ||Ft^m|| < 1e-12: below 1 (a finite tail) and above it (no tail).
  for (const double rho : {0.999, 1.5})
    for (const long M : {5L, 400L})
      expect_transient_matches(random_rows(g, 7), random_map(g, rho), Vector3d(1, -0.5, 0.2),
                               Vector3d(1, 1e-4, 1e-2), 2.0, M,
                               "rho " + std::to_string(rho) + ", M " + std::to_string(M));
  EXPECT_GT(odd, 100) << "odd ticks must decide the maximum often";
}

// The transient analyse() computes: eta's bounds and J from l1, as it derives them.
TEST(CertificateDetail, TransientEqualsATickByTickLoopBitwiseOnTheFig4Model) {
  const Case c = load_case(path("paper-fig4-sign.toml"));
  for (const auto& [Ke, De] : std::vector<std::pair<double, double>>{
           {5e4, 50}, {2.5e4, 25}, {2.5e4, 100}, {1e5, 25}, {1e5, 100}}) {
    const detail::ReducedModel m = detail::reduced_model(c, Ke, De);
    std::vector<double> s;
    detail::l1({m.alpha, Row3::Unit(0), Row3::Unit(1), Row3::Unit(2)}, m.F, m.q, s);
    const double J = m.u0 * (m.beta + s[0]);
    const Vector3d eta = m.u0 * Vector3d(s[1], s[2], s[3]);
    expect_transient_matches(m.c, m.Ft, m.q, eta, J / m.beta, 20000,
                             "K_e " + std::to_string(Ke) + ", D_e " + std::to_string(De));
  }
}

// The references above spell out c.dot(x), c * P and r * q as the certificate's comments say
// Eigen sums them; the fast loops rely on that order being Eigen's own.
TEST(CertificateDetail, EigenSumsThreeTermsInTheOrderTheCommentsName) {
  test::Rng g(5);
  for (int t = 0; t < 1000; ++t) {
    const Row3 c = random_rows(g, 1)[0];
    const Vector3d x(g.uniform(-1, 1), g.uniform(-1e-5, 1e-5), g.uniform(-1e3, 1e3));
    const Matrix3d P = random_map(g, 0.9);
    EXPECT_EQ(bits(c.dot(x.transpose())), bits(dot3(c[0], c[1], c[2], x[0], x[1], x[2])));
    const Row3 cP = c * P, ref = times(c, P);
    for (int i = 0; i < 3; ++i) EXPECT_EQ(bits(cP[i]), bits(ref[i])) << i;
    EXPECT_EQ(bits((cP * x).value()), bits(dot3(ref[0], ref[1], ref[2], x[0], x[1], x[2])));
  }
}

TEST(Certificate, DoesNotDependOnTheNumberOfJobs) {
  const Case c = load_case(path("paper-fig4-sign.toml"));
  const Certificate a = certify(c, 1), b = certify(c, 2);
  ASSERT_TRUE(a.applies);
  EXPECT_EQ(a.certified, b.certified);
  EXPECT_EQ(bits(a.refinement_change), bits(b.refinement_change));
  EXPECT_EQ(bits(a.band_h_N), bits(b.band_h_N));
  EXPECT_EQ(bits(a.force_error_N), bits(b.force_error_N));
  ASSERT_EQ(a.statements.size(), b.statements.size());
  for (size_t i = 0; i < a.statements.size(); ++i) {
    const CertStatement &x = a.statements[i], &y = b.statements[i];
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(bits(x.bound), bits(y.bound)) << x.name;
    EXPECT_EQ(bits(x.limit), bits(y.limit)) << x.name;
    EXPECT_EQ(x.proven, y.proven) << x.name;
    EXPECT_EQ(bits(x.at_Ke), bits(y.at_Ke)) << x.name;
    EXPECT_EQ(bits(x.at_De), bits(y.at_De)) << x.name;
  }
  ASSERT_EQ(a.steps.size(), b.steps.size());
  for (size_t i = 0; i < a.steps.size(); ++i) {
    const CertStepBounds &x = a.steps[i], &y = b.steps[i];
    for (const auto f :
         {&CertStepBounds::t_step_s, &CertStepBounds::t_next_s, &CertStepBounds::size_N,
          &CertStepBounds::target_N, &CertStepBounds::band_N, &CertStepBounds::reaching_s,
          &CertStepBounds::steady_from_s, &CertStepBounds::steady_bound_N,
          &CertStepBounds::settling_s, &CertStepBounds::overshoot_pct,
          &CertStepBounds::min_force_N})
      EXPECT_EQ(bits(x.*f), bits(y.*f)) << "step " << i;
  }
}

// The optimizer asks whether the certificate applies without computing it.
TEST(Certificate, NotApplicableWithoutComputingSaysWhatCertifySays) {
  for (const char* file :
       {"paper-fig4-sign.toml", "paper-fig4-compliant.toml", "paper-fig5-cont.toml"}) {
    const Case c = load_case(path(file));
    EXPECT_EQ(certificate_not_applicable(c), certify(c).not_applicable) << file;
  }
  EXPECT_TRUE(certificate_not_applicable(load_case(path("paper-fig4-sign.toml"))).empty());
  EXPECT_FALSE(certificate_not_applicable(load_case(path("paper-fig4-compliant.toml"))).empty());
}

// How analyse() wires the pieces, without golden numbers: the band statement's bound is, at the
// grid point where it is worst, J = u0 (beta + sum |alpha F^n q|) from the reduced model there.
TEST(Certificate, TheBandIsTheReducedModelsJAtItsWorstPoint) {
  const Case c = load_case(path("paper-fig4-sign.toml"));
  const Certificate cert = certify(c);
  ASSERT_TRUE(cert.applies);
  const CertStatement* band = nullptr;
  for (const auto& st : cert.statements)
    if (st.name == "band") band = &st;
  ASSERT_NE(band, nullptr);
  const detail::ReducedModel m = detail::reduced_model(c, band->at_Ke, band->at_De);
  std::vector<double> sums;
  detail::l1({m.alpha}, m.F, m.q, sums);
  const double J = m.u0 * (m.beta + sums[0]);
  EXPECT_EQ(bits(band->bound), bits(J)) << band->bound << " vs " << J;
  EXPECT_EQ(bits(cert.band_h_N), bits(J));
}

// Pinned to the bit (hexadecimal literals, printed with %a): the Fig. 4 certificate's statements
// and step bounds. The tests above say what is right; this one says that nothing moved, so that a
// change in how analyse() uses the transient (its J / beta, its rows) cannot pass unseen. A
// deliberate change of the certificate's arithmetic updates these with its reason.
TEST(Certificate, TheFig4CertificateIsPinnedToTheBit) {
  const Certificate cert = certify(load_case(path("paper-fig4-sign.toml")));
  ASSERT_TRUE(cert.certified);
  const std::vector<std::pair<std::string, double>> pins = {
      {"reaching", 0x1.07189a1d9bcc2p-8},     {"band", 0x1.0d99fb8a4adbap-5},
      {"force_error", 0x1.4aae401de806fp-5},  {"reaching_time", 0x1.032617c1bda51p+2},
      {"settling", 0x1.10df8d7a229a4p+2},     {"overshoot", 0x1.973106a201255p+1},
      {"contact", 0x1.73c8c4ebc7a54p+1},      {"steady_error", 0x1.50d2f09790ba1p-5},
      {"steady_ripple", 0x1.50d2f09790ba1p-4}};
  for (const auto& [name, value] : pins) {
    bool found = false;
    for (const auto& st : cert.statements)
      if (st.name == name) {
        found = true;
        EXPECT_EQ(bits(st.bound), bits(value)) << name << ": " << st.bound << " vs " << value;
      }
    EXPECT_TRUE(found) << name;
  }
  ASSERT_EQ(cert.steps.size(), 1u);
  const CertStepBounds& b = cert.steps[0];
  EXPECT_EQ(bits(b.reaching_s), bits(0x1.032617c1bda51p+2));
  EXPECT_EQ(bits(b.steady_from_s), bits(0x1.0941205bc01a3p+2));
  EXPECT_EQ(bits(b.steady_bound_N), bits(0x1.9b19af6b1cf94p-5));
  EXPECT_EQ(bits(b.settling_s), bits(0x1.10df8d7a229a4p+2));
  EXPECT_EQ(bits(b.overshoot_pct), bits(0x1.973106a201255p+1));
  EXPECT_EQ(bits(b.min_force_N), bits(0x1.73c8c4ebc7a54p+1));
}

}  // namespace
}  // namespace vsfc
