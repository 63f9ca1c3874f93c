// An independent oracle for the sampled-loop certificate (include/vsfc/verify/certificate.hpp).
//
// The contact axis of the loop is rebuilt here from its physics alone, without the certificate's
// matrices: the force loop's exact zero-order-hold updates of the second filter and the
// integrator, the position loop's resolved acceleration held over each position period with the
// feed-forward of the latest force sample, and the arm along the normal as a mass m on the
// contact spring-damper, integrated by a fixed-step RK4 (no matrix exponential, so that an error
// in the certificate's discretisation cannot repeat itself here). Only m, the task-space inertia
// at the start pose, comes from the code under test. The oracle is then held against the
// certificate's own reduced map, the full nonlinear arm, the certificate's reaching rate and
// band, its per-step bounds over the box, and its refusal of a deadline it cannot meet.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "vsfc/io/case.hpp"
#include "vsfc/sim/simulator.hpp"
#include "vsfc/verify/certificate.hpp"

namespace vsfc {
namespace {

const std::string kFig4 = std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig4-sign.toml";

// sign(0) = 0, as the controller's law: no push at h = 0.
double sgn(double x) {
  return x > 0 ? 1.0 : (x < 0 ? -1.0 : 0.0);
}

// The contact axis of a case at one environment.
struct Axis {
  double T_F = 0, T_P = 0;
  int divider = 1, sample_every = 1;
  double Ki = 0, T = 0, Ks = 0, u0 = 0, Kp = 0, Kv = 0;  // task z
  double m = 0, Ke = 0, De = 0;
  double f0 = 0;        // initial desired force = contact force at the start, N
  double t_seg = kInf;  // the step's start, s (inf: none)
  double f1 = 0;        // the step's target, N
  int substeps = 200;   // RK4 steps per position period
};

Axis axis_of(const Case& c, double m, double Ke, double De) {
  const auto& k = c.controller;
  Axis a;
  a.T_F = k.force_period_s;
  a.divider = static_cast<int>(std::lround(k.force_period_s / k.position_period_s));
  a.T_P = a.T_F / a.divider;
  a.sample_every = c.measurement.rate == "force" ? a.divider : 1;
  a.Ki = k.integrator_gain_m_per_N_s[2];
  a.T = k.filter2_time_constant_s[2];
  a.Ks = k.surface_gain[2];
  a.u0 = k.switching_gain_N[2];
  a.Kp = k.Kp_1_per_s2[2];
  a.Kv = k.Kv_1_per_s[2];
  a.m = m;
  a.Ke = Ke;
  a.De = De;
  a.f0 = c.reference.initial_N[2];
  if (!c.reference.segment.empty()) {
    a.t_seg = c.reference.segment[0].start_s;
    a.f1 = c.reference.segment[0].force_N[2];
  }
  return a;
}

// A start of the loop: the second filter at w0 (N), at the start pose (X = 0, where the spring
// carries the initial force) with the integrator at X_f = e0 (so the position loop's error
// X_r - X = e0, m) and the velocity X' = v0 (m/s); by default at rest with X = X_r.
struct Start {
  double w0 = 0, e0 = 0, v0 = 0;
};

struct OracleRun {
  std::vector<double> t, f, fd;  // every position tick: time, contact force, desired force
  std::vector<double> tk, h, w;  // every force tick: time, switching function, second filter
  std::vector<double> e, xd;     // every force tick: X_r - X (m), X' (m/s)
};

// `periods` force periods of the loop. With `forced_z`, z_k is taken from it (0 beyond its end)
// instead of from the sign law: the impulse responses of test 3.
OracleRun run_oracle(const Axis& a, long periods, Start s = {},
                     const std::vector<double>* forced_z = nullptr) {
  OracleRun r;
  const long n_ticks = periods * a.divider;
  r.t.reserve(static_cast<size_t>(n_ticks));
  r.f.reserve(static_cast<size_t>(n_ticks));
  r.fd.reserve(static_cast<size_t>(n_ticks));
  // x: displacement along the normal from the start pose (m), v = x'. The spring carries f0 at
  // x = 0, so the default start is the equilibrium exactly (h = 0 exactly, no spurious first
  // switch).
  double x = 0, v = s.v0;
  const auto force = [&](double xx, double vv) { return a.f0 + a.Ke * xx + a.De * vv; };
  double w = s.w0, Xf = s.e0, z = 0, f_s = force(x, v);
  const double E = std::exp(-a.T_F / a.T);
  const double dt = a.T_P / a.substeps;
  for (long k = 0; k < periods; ++k) {
    const long n0 = k * a.divider;
    if (k > 0) {  // exact ZOH solution over the last force period, with the z held over it
      Xf += a.Ki * (z * a.T_F + a.T * (w - z) * (1 - E));
      w = z + (w - z) * E;
    }
    const double t_k = static_cast<double>(n0) * a.T_P;
    if (n0 % a.sample_every == 0) f_s = force(x, v);
    const double fd_k = t_k >= a.t_seg ? a.f1 : a.f0;
    const double h = fd_k - f_s - a.Ks * w;  // T_s = T_f, f_d' = 0 between steps
    if (forced_z)
      z = k < static_cast<long>(forced_z->size()) ? (*forced_z)[static_cast<size_t>(k)] : 0.0;
    else
      z = a.u0 * sgn(h);
    r.tk.push_back(t_k);
    r.h.push_back(h);
    r.w.push_back(w);
    r.e.push_back(Xf - x);
    r.xd.push_back(v);
    for (int j = 0; j < a.divider; ++j) {
      const long n = n0 + j;
      const double t = static_cast<double>(n) * a.T_P;
      if (j > 0 && n % a.sample_every == 0) f_s = force(x, v);
      r.t.push_back(t);
      r.f.push_back(force(x, v));
      r.fd.push_back(t >= a.t_seg ? a.f1 : a.f0);
      const double tau = j * a.T_P, e = std::exp(-tau / a.T);
      const double wt = z + (w - z) * e;
      const double Xr = Xf + a.Ki * (z * tau + a.T * (w - z) * (1 - e));
      const double Xr_d = a.Ki * wt, Xr_dd = a.Ki * (z - wt) / a.T;
      const double acc = Xr_dd + a.Kv * (Xr_d - v) + a.Kp * (Xr - x);  // held over the period
      // m x'' = m acc + f_s - f(x, x'): computed torque on the exact model, with the held
      // feed-forward of the last sample against the contact force that acts now.
      const auto xdd = [&](double xx, double vv) { return acc + (f_s - force(xx, vv)) / a.m; };
      for (int i = 0; i < a.substeps; ++i) {
        const double k1x = v, k1v = xdd(x, v);
        const double k2x = v + 0.5 * dt * k1v, k2v = xdd(x + 0.5 * dt * k1x, k2x);
        const double k3x = v + 0.5 * dt * k2v, k3v = xdd(x + 0.5 * dt * k2x, k3x);
        const double k4x = v + dt * k3v, k4v = xdd(x + dt * k3x, k4x);
        x += dt / 6 * (k1x + 2 * k2x + 2 * k3x + k4x);
        v += dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v);
      }
    }
  }
  return r;
}

long periods_for(const Axis& a, double duration_s) {
  return static_cast<long>(std::ceil(duration_s / a.T_F - 1e-9));
}

// The spec's settling time of a trajectory at position ticks (the row period): the true force
// through a first-order filter of time constant T_f, the last exit from the band of band_pct % of
// the step after the step; inf if it is still outside in the last tenth of the run.
double settling_s(const Case& c, const std::vector<double>& t, const std::vector<double>& f) {
  const double f0 = c.reference.initial_N[2], f1 = c.reference.segment[0].force_N[2];
  const double t_step = c.reference.segment[0].start_s;
  const double band = c.spec.band_pct / 100 * std::abs(f1 - f0);
  const double b = std::exp(-(t[1] - t[0]) / c.measurement.filter_time_constant_s);
  double y = f[0], last_out = t_step;
  for (size_t i = 0; i < t.size(); ++i) {
    y = b * y + (1 - b) * f[i];
    if (t[i] >= t_step && std::abs(y - f1) > band) last_out = t[i];
  }
  const double t_end = t.back();
  return last_out < t_end - 0.1 * (t_end - t_step) ? last_out - t_step : kInf;
}

double overshoot_pct(const Case& c, const std::vector<double>& t, const std::vector<double>& f) {
  const double f0 = c.reference.initial_N[2], f1 = c.reference.segment[0].force_N[2];
  const double t_step = c.reference.segment[0].start_s;
  const double b = std::exp(-(t[1] - t[0]) / c.measurement.filter_time_constant_s);
  double y = f[0], os = 0;
  for (size_t i = 0; i < t.size(); ++i) {
    y = b * y + (1 - b) * f[i];
    if (t[i] >= t_step) os = std::max(os, 100 * (y - f1) / (f1 - f0));
  }
  return os;
}

std::string degenerate(const char* key, double v) {
  return fmt::format("{}=[{},{}]", key, v, v);
}

// The case whose [verify] box is the single environment (K_e, D_e).
Case at_point(double Ke, double De) {
  return load_case(kFig4, {degenerate("verify.stiffness_N_per_m", Ke),
                           degenerate("verify.damping_N_s_per_m", De)});
}

const CertStatement* statement(const Certificate& cert, const std::string& name) {
  for (const auto& s : cert.statements)
    if (s.name == name) return &s;
  return nullptr;
}

// Nominal, and the soft and the stiff corner of the Fig. 4 box.
const std::vector<std::pair<double, double>> kThreeEnvironments = {
    {5e4, 50}, {2.5e4, 25}, {1e5, 100}};

// The corners and the centre of a case's [verify] box.
std::vector<std::pair<double, double>> corners_and_centre(const Case& c) {
  const auto& kb = c.verify.stiffness_N_per_m;
  const auto& db = c.verify.damping_N_s_per_m;
  return {{kb[0], db[0]},
          {kb[0], db[1]},
          {kb[1], db[0]},
          {kb[1], db[1]},
          {0.5 * (kb[0] + kb[1]), 0.5 * (db[0] + db[1])}};
}

TEST(Oracle, MatchesTheReducedMap) {
  const Case c = load_case(kFig4);
  const double m = certify(c).task_mass_kg;
  ASSERT_GT(m, 1);
  // Both sides are the same linear model with a piecewise-constant input; they differ by the
  // oracle's RK4 error and by round-off. At dt = T_P / 200 = 8.8 us the fastest mode of a hold
  // (the spring on m, sqrt(K_e / m) <= 70 rad/s at the stiff corner) has omega dt < 1e-3, so
  // RK4's global error is ~(omega dt)^4 ~ 1e-12 of the motion, and round-off over the 5.7e5 RK4
  // steps of a run is ~1e-13 N. 1e-6 N is therefore loose for the arithmetic, but it is the
  // scale below which the sign law would keep a difference small: a decision taken differently
  // (an h within ~1e-6 N of 0) would show up as a difference of order beta u0 ~ 0.01 N.
  for (const auto& [Ke, De] : kThreeEnvironments) {
    const Axis a = axis_of(c, m, Ke, De);
    const long periods = periods_for(a, 5.0);
    const OracleRun o = run_oracle(a, periods);
    const ReducedTrajectory r = simulate_reduced(c, Ke, De, periods);
    ASSERT_EQ(r.t_s.size(), o.t.size()) << Ke;
    ASSERT_EQ(r.force_N.size(), o.f.size()) << Ke;
    ASSERT_EQ(r.h_N.size(), o.h.size()) << Ke;
    ASSERT_EQ(r.w_N.size(), o.w.size()) << Ke;
    double df = 0, dh = 0, dw = 0;
    for (size_t i = 0; i < o.t.size(); ++i) {
      ASSERT_NEAR(r.t_s[i], o.t[i], 1e-12) << "tick " << i;
      df = std::max(df, std::abs(r.force_N[i] - o.f[i]));
    }
    long switches = 0;  // sign changes of h after the step: the end of reaching, and sliding
    for (size_t k = 0; k < o.h.size(); ++k) {
      dh = std::max(dh, std::abs(r.h_N[k] - o.h[k]));
      dw = std::max(dw, std::abs(r.w_N[k] - o.w[k]));
      if (k > 0 && o.tk[k] > a.t_seg && sgn(o.h[k]) != sgn(o.h[k - 1])) ++switches;
    }
    fmt::print(
        "reduced map vs oracle at K_e {:g}, D_e {:g}: max |df| {:.2g} N over {} ticks, "
        "|dh| {:.2g} N, |dw| {:.2g} N over {} force ticks ({} sign changes of h)\n",
        Ke, De, df, o.t.size(), dh, dw, o.h.size(), switches);
    // Not a trivial agreement: every run reaches the band within the 5 s (the soft corner only
    // just, in its last periods), so the sign law has taken its decisions on both sides.
    EXPECT_GE(switches, 1) << Ke;
    EXPECT_LT(df, 1e-6) << Ke << " " << De;
    EXPECT_LT(dh, 1e-6) << Ke << " " << De;
    EXPECT_LT(dw, 1e-6) << Ke << " " << De;
  }
}

// The oracle against the full arm's rows (every position tick) of one simulation.
struct ArmComparison {
  double df = 0, df_at = 0, df_before_step = 0, dh = 0;
  double settling_arm = 0, settling_oracle = 0, overshoot_arm = 0, overshoot_oracle = 0;
};
ArmComparison compare(const Case& c, const Axis& a, const std::vector<TrajectoryRow>& rows,
                      const OracleRun& o) {
  ArmComparison r;
  std::vector<double> ts, fs;
  for (const auto& row : rows) {
    const size_t n = static_cast<size_t>(std::lround(row.t / a.T_P));
    if (n >= o.t.size()) break;
    EXPECT_NEAR(o.t[n], row.t, 1e-9);
    ts.push_back(row.t);
    fs.push_back(row.f_true[2]);
    const double d = std::abs(row.f_true[2] - o.f[n]);
    if (d > r.df) r.df = d, r.df_at = row.t;
    if (row.t < a.t_seg) r.df_before_step = std::max(r.df_before_step, d);
    if (row.force_tick)
      r.dh = std::max(r.dh, std::abs(row.h[2] - o.h[n / static_cast<size_t>(a.divider)]));
  }
  r.settling_arm = settling_s(c, ts, fs);
  r.settling_oracle = settling_s(c, o.t, o.f);
  r.overshoot_arm = overshoot_pct(c, ts, fs);
  r.overshoot_oracle = overshoot_pct(c, o.t, o.f);
  return r;
}

TEST(Oracle, MatchesTheFullArm) {
  // The full simulation at its own tolerances, and at tolerances tight enough that CVODE's
  // error is far below the physics the oracle leaves out (measured: at the default rtol 1e-6
  // the integrator alone leaves 4.5 mN during the force ramp, a 3 ms lag of the ramp).
  const Case c = load_case(kFig4);
  const Case tight = load_case(
      kFig4, {"simulate.rtol=1e-10", "simulate.atol_q_rad=1e-12", "simulate.atol_qd_rad_s=1e-10",
              "simulate.atol_deflection_m=1e-13", "simulate.atol_force_N=1e-10"});
  const double m = certify(c).task_mass_kg;
  const Axis a = axis_of(c, m, c.environment.stiffness_N_per_m, c.environment.damping_N_s_per_m);
  const long periods = periods_for(a, c.simulate.duration_s);
  const OracleRun o = run_oracle(a, periods);
  const double step = std::abs(a.f1 - a.f0);

  // 1. The physics alone: the oracle driven by the arm's own switching decisions z_k, so that
  // the sign law cannot amplify a difference. What the oracle neglects is the arm's pose change
  // (the tool travels step / K_e = 60 um along the normal, plus the tangential axes' chatter)
  // and the nonlinear dynamics at rates ~1e-4 rad/s; relative to the arm's reach that is a
  // change of the task-space inertia and the kinematics of ~(step / K_e) / |p|, so the force
  // may differ by about step * (step / K_e) / |p| (3.4e-4 N here). Measured: 1.3e-5 N.
  const SimulationResult arm_tight = simulate(tight);
  std::vector<double> z_arm;
  for (const auto& row : arm_tight.rows)
    if (row.force_tick) z_arm.push_back(row.z[2]);
  const OracleRun replay = run_oracle(a, periods, {}, &z_arm);
  const ArmComparison pr = compare(c, a, arm_tight.rows, replay);
  const double physics_tol = step * (step / a.Ke) / c.environment.surface_point_m.norm();
  fmt::print(
      "full arm (tight tolerances) vs oracle driven by the arm's z: max |df| {:.3g} N at "
      "{:.3f} s, |dh| {:.3g} N (tolerance {:.3g} N)\n",
      pr.df, pr.df_at, pr.dh, physics_tol);
  EXPECT_LT(pr.df, physics_tol);
  EXPECT_LT(pr.dh, physics_tol);

  // 2. The closed loops, each under its own sign law. They differ by decisions taken inside
  // the band: the arm's h is ~1e-12 N off zero at the start and chatters with |w| up to u0,
  // while the oracle rests at h = 0 exactly until the step. A history of z that differs moves
  // w by at most u0, and the ZOH integrator keeps K_i T (w - z) of it as position, so the force
  // differs by up to ~K_e K_i T u0 (0.0375 N). Measured: 0.0204 N (default tolerances), 0.0159
  // N (tight). The quantities the spec decides on agree closer: the settling time to within a
  // force period or two (a decision in the last period, and the default tolerances' 3 ms
  // lag; measured 14 ms and 11 ms), the overshoot to within the same force scale.
  const double loop_tol = a.Ke * a.Ki * a.T * a.u0;
  const SimulationResult arm_default = simulate(c);
  for (const auto& [name, arm] :
       {std::pair{"default", &arm_default}, std::pair{"tight", &arm_tight}}) {
    const ArmComparison r = compare(c, a, arm->rows, o);
    fmt::print(
        "full arm ({} tolerances) vs oracle, closed loop: max |df| {:.3g} N at {:.3f} s "
        "(before the step {:.3g} N), |dh| {:.3g} N (tolerance {:.3g} N); settling "
        "{:.4f} / {:.4f} s, overshoot {:.4f} / {:.4f} %\n",
        name, r.df, r.df_at, r.df_before_step, r.dh, loop_tol, r.settling_arm, r.settling_oracle,
        r.overshoot_arm, r.overshoot_oracle);
    EXPECT_LT(r.df, loop_tol) << name;
    EXPECT_NEAR(r.settling_arm, r.settling_oracle, 2 * a.T_F) << name;
    EXPECT_NEAR(r.overshoot_arm, r.overshoot_oracle, 100 * loop_tol / step) << name;
  }
}

// The impulse response of the switching function: z_0 = 1 N, then z = 0, from rest under a
// constant reference. Then h_1 - h_0 = -beta and h_(n+1) - h_n = g_(n-1) (n >= 1), the later
// increments through the internal states; A1 = sum |g_n|.
struct Impulse {
  double beta = 0, A1 = 0, tail = 0;  // tail: sum |g_n| over the last half of the horizon
};
Impulse impulse(Axis a, long periods) {
  a.f0 = 0;  // the map is linear and the feed-forward cancels the force level
  a.t_seg = kInf;
  const std::vector<double> unit = {1.0};
  const OracleRun o = run_oracle(a, periods, {}, &unit);
  Impulse r;
  r.beta = -(o.h[1] - o.h[0]);
  for (size_t n = 1; n + 1 < o.h.size(); ++n) {
    const double g = std::abs(o.h[n + 1] - o.h[n]);
    r.A1 += g;
    if (2 * n > o.h.size()) r.tail += g;
  }
  return r;
}

TEST(Oracle, KnownAnswersForReachingAndBand) {
  // Under the sign law h_(k+1) - h_k = -beta z_k + sum_i g_(k-1-i) z_i with |z| = u0, so outside
  // the band |h| falls by at least r = u0 (beta - A1) per force period, and once inside it stays
  // below J = u0 (beta + A1). The certificate computes the same two numbers from its matrices.
  const double m = certify(load_case(kFig4)).task_mass_kg;
  for (const auto& [Ke, De] : kThreeEnvironments) {
    const Case c = at_point(Ke, De);
    const Certificate cert = certify(c);
    ASSERT_TRUE(cert.applies) << Ke;
    const Axis a = axis_of(c, m, Ke, De);
    // 1000 periods (10.6 s): the slowest internal mode decays at ~20 1/s (the position loop),
    // so |g_n| is below 1e-16 N well before the end; the tail sum shows it.
    const Impulse g = impulse(a, 1000);
    ASSERT_LT(g.tail, 1e-12 * g.A1) << Ke;
    const double r = a.u0 * (g.beta - g.A1), J = a.u0 * (g.beta + g.A1);
    const CertStatement* reaching = statement(cert, "reaching");
    ASSERT_NE(reaching, nullptr);
    const double cert_beta = (reaching->bound + cert.band_h_N) / (2 * a.u0);
    const double cert_A1 = (cert.band_h_N - reaching->bound) / (2 * a.u0);
    fmt::print(
        "K_e {:g}, D_e {:g}: beta {:.7g} (cert {:.7g}), A1 {:.7g} (cert {:.7g}); r {:.6g} "
        "N (cert {:.6g}, {:+.2f} %), J {:.6g} N (cert {:.6g}, {:+.2f} %)\n",
        Ke, De, g.beta, cert_beta, g.A1, cert_A1, r, reaching->bound,
        100 * (reaching->bound / r - 1), J, cert.band_h_N, 100 * (cert.band_h_N / J - 1));
    EXPECT_NEAR(reaching->bound, r, 0.01 * std::abs(r)) << Ke << " " << De;
    EXPECT_NEAR(cert.band_h_N, J, 0.01 * J) << Ke << " " << De;
    // Whatever the agreement, a certificate may only err on the safe side: a slower reaching
    // rate and a wider band than the exact ones.
    EXPECT_LE(reaching->bound, r * (1 + 1e-9)) << Ke << " " << De;
    EXPECT_GE(cert.band_h_N, J * (1 - 1e-9)) << Ke << " " << De;
  }
}

// The largest observed / certified ratio of each bound over a set of runs.
struct Tightness {
  long runs = 0;
  double h = 0, reach = 0, error = 0, w = 0, w_from_rest = 0, settling = 0, overshoot = 0;
  double min_force = kInf;
};

// Runs the oracle at each environment from three starts and checks every certified bound of
// the case's single step on every tick.
void check_bounds(const Case& c, const Certificate& cert,
                  const std::vector<std::pair<double, double>>& envs, std::mt19937_64& rng,
                  Tightness& tt) {
  ASSERT_EQ(cert.steps.size(), 1u);
  const CertStepBounds& sb = cert.steps[0];
  std::uniform_real_distribution<double> U(0.0, 1.0);
  const double t_end = spec_duration_s(c);
  for (const auto& [Ke, De] : envs) {
    const Axis a = axis_of(c, cert.task_mass_kg, Ke, De);
    // Starts the theory admits: |w0| <= u0 (the second filter of some z history with |z| <= u0;
    // the band |w| <= u0 is invariant), from equilibrium, a random w0 and either extreme.
    const double s = U(rng) < 0.5 ? -1 : 1;
    const std::vector<Start> starts = {{0}, {(2 * U(rng) - 1) * a.u0}, {s * a.u0}};
    for (const Start& s0 : starts) {
      const OracleRun o = run_oracle(a, periods_for(a, t_end), s0);
      ++tt.runs;
      const std::string where =
          fmt::format("K_e {:.6g} N/m, D_e {:.6g} N s/m, w0 {:.4g} N", Ke, De, s0.w0);
      double last_out = sb.t_step_s;  // the last force tick outside the band after the step
      for (size_t k = 0; k < o.h.size(); ++k) {
        EXPECT_LE(std::abs(o.w[k]), a.u0) << where << " at " << o.tk[k] << " s";
        tt.w = std::max(tt.w, std::abs(o.w[k]) / a.u0);
        if (s0.w0 == 0) tt.w_from_rest = std::max(tt.w_from_rest, std::abs(o.w[k]) / a.u0);
        if (o.tk[k] < sb.t_step_s || o.tk[k] >= sb.t_next_s) continue;
        if (std::abs(o.h[k]) >= cert.band_h_N) last_out = o.tk[k];
        if (o.tk[k] >= sb.t_step_s + sb.reaching_s) {
          EXPECT_LT(std::abs(o.h[k]), cert.band_h_N) << where << " at " << o.tk[k] << " s";
          tt.h = std::max(tt.h, std::abs(o.h[k]) / cert.band_h_N);
        }
      }
      tt.reach = std::max(tt.reach, (last_out - sb.t_step_s) / sb.reaching_s);
      for (size_t i = 0; i < o.t.size(); ++i) {
        if (o.t[i] < sb.t_step_s || o.t[i] >= sb.t_next_s) continue;
        EXPECT_GE(o.f[i], sb.min_force_N) << where << " at " << o.t[i] << " s";
        tt.min_force = std::min(tt.min_force, o.f[i]);
        if (o.t[i] >= sb.t_step_s + sb.steady_from_s) {
          const double e = std::abs(o.f[i] - o.fd[i]);
          EXPECT_LE(e, sb.steady_bound_N) << where << " at " << o.t[i] << " s";
          tt.error = std::max(tt.error, e / sb.steady_bound_N);
        }
      }
      const double ts = settling_s(c, o.t, o.f), os = overshoot_pct(c, o.t, o.f);
      EXPECT_LE(ts, sb.settling_s) << where;
      EXPECT_LE(os, sb.overshoot_pct) << where;
      tt.settling = std::max(tt.settling, ts / sb.settling_s);
      tt.overshoot = std::max(tt.overshoot, os / sb.overshoot_pct);
    }
  }
}

void print_tightness(const char* what, const Certificate& cert, const Tightness& tt) {
  const CertStepBounds& sb = cert.steps[0];
  fmt::print(
      "{}: {} runs; observed / certified: |h| after reaching {:.3f} (band {:.4g} N), "
      "reaching time {:.3f} ({:.3f} s), |f - f_d| from {:.3f} s {:.3f} ({:.4g} N), |w| / "
      "u0 {:.3f} ({:.3f} from w0 = 0), settling {:.3f} ({:.3f} s), overshoot {:.3f} ({:.3f} "
      "%); lowest force {:.4f} N >= {:.4f} N\n",
      what, tt.runs, tt.h, cert.band_h_N, tt.reach, sb.reaching_s, sb.steady_from_s, tt.error,
      sb.steady_bound_N, tt.w, tt.w_from_rest, tt.settling, sb.settling_s, tt.overshoot,
      sb.overshoot_pct, tt.min_force, sb.min_force_N);
}

TEST(Oracle, NeverExceedsTheCertifiedBounds) {
  const Case c = load_case(kFig4);
  const Certificate cert = certify(c);
  ASSERT_TRUE(cert.certified) << cert.summary();
  const auto& kb = c.verify.stiffness_N_per_m;
  const auto& db = c.verify.damping_N_s_per_m;
  const auto inside = [&](double Ke, double De) {
    return Ke >= kb[0] && Ke <= kb[1] && De >= db[0] && De <= db[1];
  };
  // The corners, the centre, where the certificate says each bound is worst, and random points
  // (a fixed seed), which lie off the certificate's grid.
  std::vector<std::pair<double, double>> envs = corners_and_centre(c);
  for (const auto& st : cert.statements)
    if (inside(st.at_Ke, st.at_De)) envs.emplace_back(st.at_Ke, st.at_De);
  std::mt19937_64 rng(20240611);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  while (envs.size() < 55)
    envs.emplace_back(kb[0] + U(rng) * (kb[1] - kb[0]), db[0] + U(rng) * (db[1] - db[0]));
  Tightness tt;
  check_bounds(c, cert, envs, rng, tt);
  print_tightness("Fig. 4 box, 55 environments", cert, tt);

  // The step just after a force tick: the force loop sees it almost a whole period late.
  const double T_F = c.controller.force_period_s;
  const double late = (std::floor(c.reference.segment[0].start_s / T_F) + 1) * T_F + 1e-6;
  const Case l = load_case(kFig4, {fmt::format("reference.segment[1].start_s={}", late)});
  const Certificate cert_l = certify(l);
  ASSERT_TRUE(cert_l.certified) << cert_l.summary();
  std::vector<std::pair<double, double>> envs_l = corners_and_centre(l);
  while (envs_l.size() < 15)
    envs_l.emplace_back(kb[0] + U(rng) * (kb[1] - kb[0]), db[0] + U(rng) * (db[1] - db[0]));
  Tightness tl;
  check_bounds(l, cert_l, envs_l, rng, tl);
  print_tightness(fmt::format("step at {:.6f} s, 15 environments", late).c_str(), cert_l, tl);
}

TEST(Oracle, RefusesWhatItCannotProve) {
  const Case c = load_case(kFig4);
  const Certificate cert = certify(c);
  ASSERT_TRUE(cert.certified) << cert.summary();
  double worst = 0, at_Ke = 0, at_De = 0;
  for (const auto& [Ke, De] : corners_and_centre(c)) {
    const Axis a = axis_of(c, cert.task_mass_kg, Ke, De);
    const OracleRun o = run_oracle(a, periods_for(a, spec_duration_s(c)));
    const double ts = settling_s(c, o.t, o.f);
    fmt::print("  settling at K_e {:g}, D_e {:g}: {:.4f} s\n", Ke, De, ts);
    if (ts > worst) worst = ts, at_Ke = Ke, at_De = De;
  }
  ASSERT_TRUE(std::isfinite(worst));
  const CertStatement* settling = statement(cert, "settling");
  ASSERT_NE(settling, nullptr);
  fmt::print(
      "worst settling (oracle) {:.4f} s at K_e {:g}, D_e {:g}; certified {:.4f} s (worst "
      "at K_e {:g}, D_e {:g})\n",
      worst, at_Ke, at_De, settling->bound, settling->at_Ke, settling->at_De);
  EXPECT_GE(settling->bound, worst);
  EXPECT_GE(cert.steps[0].settling_s, worst);

  // A deadline 3 % below what the loop actually needs somewhere in the box: certifying it
  // would be unsound.
  Case tight = c;
  tight.spec.settling_deadline_s = 0.97 * worst;
  const Certificate refused = certify(tight);
  EXPECT_FALSE(refused.certified) << refused.summary();
  const CertStatement* s = statement(refused, "settling");
  ASSERT_NE(s, nullptr);
  EXPECT_FALSE(s->proven);
  fmt::print("deadline {:.4f} s: {}\n", tight.spec.settling_deadline_s, refused.summary());

  // And the refusal is the deadline's: 3 % above the certified settling bound it certifies.
  Case loose = c;
  loose.spec.settling_deadline_s = 1.03 * settling->bound;
  const Certificate granted = certify(loose);
  EXPECT_TRUE(granted.certified) << granted.summary();
  fmt::print("deadline {:.4f} s: {}\n", loose.spec.settling_deadline_s, granted.summary());
}

TEST(Oracle, ReachingTimeBoundIsAttainedFromTheWorstStart) {
  // The reaching-time bound, rebuilt from the oracle's responses alone. In the coordinates h and
  // eta = (w, e, X') at a force tick the period map is eta' = F eta + q z, h' = h + alpha eta -
  // beta z. While reaching after an up-step z = +u0 every period, so from a start (h0, eta0)
  //   h_n - h0 = -n beta u0 + u0 sum_(m<n) alpha s_m + (alpha sum_(m<n) F^m) eta0,
  // s_m = sum_(i<m) F^i q. Over the box |eta_i| <= etabar_i = u0 sum_n |e_i F^n q| the smallest
  // fall is fall(n) = n beta u0 - u0 sum alpha s_m - sum_i |(alpha sum_(m<n) F^m)_i| etabar_i,
  // reached at the corner eta0_i = +etabar_i sign((alpha sum_(m<n) F^m)_i) (the start that
  // adds the most to h_n, so that h falls the least). Each piece is a run
  // of the oracle: the z impulse gives beta, A1 and etabar (eta at tick k >= 1 is F^(k-1) q),
  // unit initial w, e, X' under z = 0 give h_n - h_0 = (alpha sum_(m<n) F^m)_i, and z = u0 held
  // from rest gives n beta u0 - u0 sum alpha s_m. The certificate's known answer is then
  // T_F (1 + min(n*, ceil(S / r))), n* the first n with fall(n) >= S.
  const double m = certify(load_case(kFig4)).task_mass_kg;
  // 1000 periods: as in KnownAnswersForReachingAndBand, every response has decayed below 1e-12
  // of its sum well before the end (checked below), and n* is far inside (a few hundred).
  const long H = 1000;
  for (const auto& [Ke, De] : kThreeEnvironments) {
    const Case c = at_point(Ke, De);
    const Certificate cert = certify(c);
    ASSERT_TRUE(cert.applies) << Ke;
    ASSERT_EQ(cert.steps.size(), 1u) << Ke;
    const Axis a = axis_of(c, m, Ke, De);
    const double u0 = a.u0, S = std::abs(a.f1 - a.f0), J = cert.band_h_N;
    Axis lin = a;  // the map is linear and the feed-forward cancels the force level
    lin.f0 = 0;
    lin.t_seg = kInf;

    // The z impulse: beta, A1 (for r) and etabar.
    const std::vector<double> unit = {1.0}, none = {};
    const OracleRun imp = run_oracle(lin, H, {}, &unit);
    const double beta = -(imp.h[1] - imp.h[0]);
    double A1 = 0, A1_tail = 0;
    for (size_t n = 1; n + 1 < imp.h.size(); ++n) {
      const double g = std::abs(imp.h[n + 1] - imp.h[n]);
      A1 += g;
      if (2 * n > imp.h.size()) A1_tail += g;
    }
    ASSERT_LT(A1_tail, 1e-12 * A1) << Ke;
    double etabar[3] = {0, 0, 0}, tail[3] = {0, 0, 0};
    for (size_t k = 1; k < imp.h.size(); ++k) {
      const double comp[3] = {std::abs(imp.w[k]), std::abs(imp.e[k]), std::abs(imp.xd[k])};
      for (int i = 0; i < 3; ++i) {
        etabar[i] += u0 * comp[i];
        if (2 * k > imp.h.size()) tail[i] += u0 * comp[i];
      }
    }
    // The tails of e and X' do not go to zero but stay at a round-off fixed point of the RK4
    // (measured: e 3e-19 m, X' 3e-18 m/s from ~400 periods on, where an increment v dt of x is
    // below half an ulp of x ~ 1e-7 m, so x stands still while K_p e holds v). Summed over the
    // horizon that adds ~3e-10 of etabar, i.e. ~1e-11 N to a fall: far below the margins below.
    for (int i = 0; i < 3; ++i) ASSERT_LT(tail[i], 1e-9 * etabar[i]) << Ke << " " << i;

    // The free responses of h to a unit initial w (N), e (m), X' (m/s) under z = 0:
    // G[i][n] = h_n - h_0 = (alpha sum_(m<n) F^m)_i.
    const Start units[3] = {{1.0, 0, 0}, {0, 1.0, 0}, {0, 0, 1.0}};
    std::vector<double> G[3];
    for (int i = 0; i < 3; ++i) {
      const OracleRun o = run_oracle(lin, H, units[i], &none);
      G[i].resize(o.h.size());
      for (size_t n = 0; n < o.h.size(); ++n) G[i][n] = o.h[n] - o.h[0];
    }
    // z = u0 held from rest: P[n] = -(h_n - h_0) = n beta u0 - u0 sum_(m<n) alpha s_m.
    const std::vector<double> held(static_cast<size_t>(H), u0);
    const OracleRun forced = run_oracle(lin, H, {}, &held);
    const auto fall = [&](long n) {
      const size_t k = static_cast<size_t>(n);
      double f = -(forced.h[k] - forced.h[0]);
      for (int i = 0; i < 3; ++i) f -= std::abs(G[i][k]) * etabar[i];
      return f;
    };
    long n_star = -1;
    for (long n = 1; n < H; ++n)
      if (fall(n) >= S) {
        n_star = n;
        break;
      }
    ASSERT_GT(n_star, 1) << Ke;

    const double r = u0 * (beta - A1);
    const CertStatement* reaching = statement(cert, "reaching");
    ASSERT_NE(reaching, nullptr);
    const long n_r = static_cast<long>(std::ceil(S / r));
    const long n_r_cert = static_cast<long>(std::ceil(S / reaching->bound));
    const long n_known = std::min(n_star, n_r);
    const double known_s = a.T_F * static_cast<double>(1 + n_known);
    const double fall_before = fall(n_star - 1), fall_at = fall(n_star);
    fmt::print(
        "K_e {:g}, D_e {:g}: beta {:.7g}, etabar (w, e, X') = ({:.6g} N, {:.6g} m, {:.6g} m/s); "
        "n* {} (fall(n*-1) - S = {:.6g} N, fall(n*) - S = {:+.6g} N), ceil(S/r) {} (cert r: "
        "{}); known reaching {:.9f} s, certificate {:.9f} s\n",
        Ke, De, beta, etabar[0], etabar[1], etabar[2], n_star, fall_before - S, fall_at - S, n_r,
        n_r_cert, known_s, cert.steps[0].reaching_s);
    EXPECT_EQ(n_r, n_r_cert) << Ke << " " << De;
    EXPECT_NEAR(cert.steps[0].reaching_s, known_s, 1e-9) << Ke << " " << De;

    // Attained: the start that minimises the fall over n* - 1 periods, h0 just under S + J (the
    // highest h the step can leave at its first tick). Then h is still outside the band at tick
    // n* - 1 by S - tiny - fall(n* - 1), so no bound one period shorter holds from every
    // admissible start. From the same start, and from the corner of n* itself, the bound holds
    // at tick n*. The runs are under the sign law itself (not a held z): h stays positive, so
    // z = +u0 throughout, as the bound assumes.
    const double tiny = 1e-9 * S;
    // The oracle agrees with itself under superposition to round-off (~1e-13 N, as in
    // MatchesTheReducedMap); 1e-9 N is loose for that and far below the margins printed.
    const double tol = 1e-9;
    for (const long nc : {n_star - 1, n_star}) {
      Start s0;
      double* comp[3] = {&s0.w0, &s0.e0, &s0.v0};
      for (int i = 0; i < 3; ++i) *comp[i] = etabar[i] * sgn(G[i][static_cast<size_t>(nc)]);
      const double h0 = S + J - tiny;
      Axis adv = a;  // f_d = f1 from tick 0, the force level 0: h_0 = f1 - D_e v0 - K_s w0
      adv.f0 = 0;
      adv.t_seg = 0;
      adv.f1 = h0 + a.De * s0.v0 + a.Ks * s0.w0;
      const OracleRun o = run_oracle(adv, n_star + 1, s0);
      ASSERT_NEAR(o.h[0], h0, 1e-12) << Ke;
      double h_min = kInf;
      for (long k = 0; k < n_star; ++k) h_min = std::min(h_min, o.h[static_cast<size_t>(k)]);
      const double h_last = o.h[static_cast<size_t>(n_star - 1)];
      const double h_end = o.h[static_cast<size_t>(n_star)];
      // The run against the prediction from the responses: h_n = h0 - fall at this corner.
      double pred = h0 + forced.h[static_cast<size_t>(n_star - 1)] - forced.h[0];
      for (int i = 0; i < 3; ++i) pred += G[i][static_cast<size_t>(n_star - 1)] * *comp[i];
      fmt::print(
          "  corner of n = {}: h at ticks 0..n*-1 >= {:.9g} N, h(n*-1) - J = {:+.6g} N (predicted "
          "{:+.6g}), h(n*) - J = {:+.6g} N\n",
          nc, h_min, h_last - J, pred - J, h_end - J);
      EXPECT_NEAR(h_last, pred, tol) << Ke << " " << nc;
      EXPECT_LT(h_end, J) << Ke << " " << nc;  // the bound holds from the worst start too
      if (nc == n_star - 1) {
        EXPECT_GE(h_min, J - tol) << Ke << " " << De;  // n* - 1 periods are not enough
        EXPECT_GE(h_last - J, S - tiny - fall_before - tol) << Ke << " " << De;
      }
    }
  }
}

}  // namespace
}  // namespace vsfc
