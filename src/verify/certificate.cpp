#include "vsfc/verify/certificate.hpp"

#include <fmt/format.h>

#include <Eigen/Dense>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <memory>
#include <thread>
#include <unsupported/Eigen/MatrixFunctions>
#include <utility>

#include "certificate_detail.hpp"
#include "vsfc/control/controller.hpp"
#include "vsfc/plant/plant.hpp"
#include "vsfc/util/errors.hpp"

namespace vsfc {

namespace {

using Row5 = Eigen::Matrix<double, 1, 5>;
using Mat25 = Eigen::Matrix<double, 2, 5>;
using Row3 = Eigen::RowVector3d;
using Eigen::Matrix3d;
using Eigen::Matrix4d;
using Eigen::Vector3d;
using Pair = Eigen::Array2d;  ///< two rows' values at once, lane by lane

/// What the certificate needs of a case (contact axis z).
struct Loop {
  double Ki, Ks, T, u0, T_F, T_P, Kp, Kv, G, T_f, dt_row;
  int divider, sample_every;
};

/// The exact force-period map of one environment in (h, eta), eta = (w, e, X'), and the
/// contact force at each position tick of a period as c0 h + c^T eta + d z.
struct PointModel {
  Matrix4d A;  ///< x_(k+1) = A x_k + B z_k, x = (w, X_f - X*, X - X*, X')
  Eigen::Vector4d B;
  Matrix4d Tm;  ///< (h, eta) = Tm x
  Matrix3d F;   ///< eta_(k+1) = F eta_k + q z_k
  Vector3d q;
  Row3 alpha;  ///< h_(k+1) = h_k + alpha eta_k - beta z_k
  double beta = 0;
  std::vector<Row5> out_x;  ///< force error at tick j of the period over (x_k, z_k)
  std::vector<double> c0, d;
  std::vector<Row3> c;
};

PointModel build(const Loop& L, double Ke, double De) {
  PointModel m;
  // Arm on the contact spring-damper within one hold: X'' = u - G (K_e X + D_e X').
  Eigen::Matrix3d Mc = Eigen::Matrix3d::Zero();
  Mc(0, 1) = 1;
  Mc(1, 0) = -L.G * Ke;
  Mc(1, 1) = -L.G * De;
  Mc(1, 2) = 1;
  const Eigen::Matrix3d E = (Mc * L.T_P).exp();
  const Eigen::Matrix2d Ad = E.topLeftCorner<2, 2>();
  const Eigen::Vector2d Bd = E.topRightCorner<2, 1>();
  Mat25 P;
  P << 0, 0, 1, 0, 0, 0, 0, 0, 1, 0;
  Row5 z5;
  z5 << 0, 0, 0, 0, 1;
  Row5 Fs = Row5::Zero();
  for (int j = 0; j < L.divider; ++j) {
    const double tau = j * L.T_P, e = std::exp(-tau / L.T);
    Row5 wr, Xr;
    wr << e, 0, 0, 0, 1 - e;
    Xr << L.Ki * L.T * (1 - e), 1, 0, 0, L.Ki * (tau - L.T * (1 - e));
    const Row5 Xrd = L.Ki * wr, Xrdd = L.Ki / L.T * (z5 - wr);
    const Row5 force = Ke * P.row(0) + De * P.row(1);
    m.out_x.push_back(force);
    if (j % L.sample_every == 0) Fs = force;
    const Row5 a = Xrdd + L.Kv * (Xrd - P.row(1)) + L.Kp * (Xr - P.row(0));
    const Row5 u = a + L.G * Fs;
    P = (Ad * P + Bd * u).eval();
  }
  const double a = std::exp(-L.T_F / L.T);
  Eigen::Matrix<double, 4, 5> X1;
  X1.row(0) << a, 0, 0, 0, 1 - a;
  X1.row(1) << L.Ki * L.T * (1 - a), 1, 0, 0, L.Ki * (L.T_F - L.T * (1 - a));
  X1.row(2) = P.row(0);
  X1.row(3) = P.row(1);
  m.A = X1.leftCols<4>();
  m.B = X1.col(4);
  m.Tm << -L.Ks, 0, -Ke, -De, 1, 0, 0, 0, 0, 1, -1, 0, 0, 0, 0, 1;
  const Matrix4d Ti = m.Tm.inverse();
  const Matrix4d At = m.Tm * m.A * Ti;
  const Eigen::Vector4d Bt = m.Tm * m.B;
  // The structure the proof rests on: h_(k+1) - h_k does not depend on h, nor does eta.
  const double scale = At.cwiseAbs().maxCoeff();
  if (std::abs(At(0, 0) - 1) > 1e-8 * std::max(1.0, scale) ||
      At.block<3, 1>(1, 0).cwiseAbs().maxCoeff() > 1e-8 * std::max(1.0, scale))
    throw RuntimeFailure(fmt::format(
        "certificate: the reduced map at K_e = {} N/m, D_e = {} N s/m does not have the "
        "structure its proof needs (h feeds back: {:.3g}, {:.3g})",
        Ke, De, At(0, 0) - 1, At.block<3, 1>(1, 0).cwiseAbs().maxCoeff()));
  m.F = At.bottomRightCorner<3, 3>();
  m.q = Bt.tail<3>();
  m.alpha = At.block<1, 3>(0, 1);
  m.beta = -Bt[0];
  for (const Row5& o : m.out_x) {
    const Eigen::RowVector4d hx = o.head<4>() * Ti;
    m.c0.push_back(hx[0]);
    m.c.push_back(hx.tail<3>());
    m.d.push_back(o[4]);
  }
  return m;
}

double spectral_radius(const Matrix3d& F) {
  return F.eigenvalues().cwiseAbs().maxCoeff();
}

/// F + q alpha / beta: the equivalent-control dynamics.
Matrix3d equivalent_map(const PointModel& m) {
  return m.F + m.q * m.alpha / m.beta;
}

}  // namespace

namespace detail {

// l1 and transient: see certificate_detail.hpp, where tests reach them.
void l1(const std::vector<Row3>& cs, const Matrix3d& F, const Vector3d& v,
        std::vector<double>& out) {
  const size_t nc = cs.size(), np = (nc + 1) / 2;
  out.assign(nc, kInf);
  // The rows by column, two at a time (a padding row of zeros when nc is odd): each term is
  // (c_0 x_0 + c_1 x_1) + c_2 x_2, the order of c.dot(x).
  std::vector<Pair> c0(np, Pair::Zero()), c1(np, Pair::Zero()), c2(np, Pair::Zero()),
      sum(np, Pair::Zero());
  std::vector<double> cnorm(nc);
  for (size_t i = 0; i < nc; ++i) {
    const Row3& c = cs[i];
    c0[i / 2][i % 2] = c[0], c1[i / 2][i % 2] = c[1], c2[i / 2][i % 2] = c[2];
    cnorm[i] = c.norm();
  }
  std::vector<char> stopped(nc, 0);
  size_t live = nc;  // the rows still summing
  // P = F^(n+1) is needed only every 32 terms for the tail bound: one product with F^32 there
  // instead of a 3 x 3 product per term.
  Matrix3d F32 = F;
  for (int i = 0; i < 5; ++i) F32 = F32 * F32;
  Vector3d x = v;
  Matrix3d P = Matrix3d::Identity();
  double norms = 0;
  for (long n = 0; n < 400000 && live > 0; ++n) {
    const double x0 = x[0], x1 = x[1], x2 = x[2];
    for (size_t k = 0; k < np; ++k) sum[k] += ((c0[k] * x0 + c1[k] * x1) + c2[k] * x2).abs();
    norms += x.norm();
    x = F * x;
    if ((n + 1) % 32 == 0) {
      P = F32 * P;
      const double p = P.norm();
      if (p < 0.5) {
        for (size_t i = 0; i < nc; ++i) {
          if (stopped[i]) continue;
          const double si = sum[i / 2][i % 2], tail = cnorm[i] * p / (1 - p) * norms;
          if (tail <= 1e-12 * si || tail < 1e-300) out[i] = si + tail, stopped[i] = 1, --live;
        }
      }
    }
  }
}

Transient transient(const std::vector<Row3>& c, const Matrix3d& Ft, const Vector3d& q,
                    const Vector3d& eta, double Jb, long M) {
  // Grown as needed (most points stop within a few hundred terms): a 20001-entry vector per
  // point was zeroed for nothing.
  std::vector<double> tr(1, 0.0);
  tr.reserve(512);
  double K0 = 1, cmax = 0;
  Matrix3d Pm = Matrix3d::Identity();  // Ft^(m-1)
  double pM1 = 1, norm_Pm = Pm.norm();
  const size_t nj = c.size();
  for (size_t j = 0; j < nj; ++j) cmax = std::max(cmax, c[j].norm());
  long Mused = M;
  // The rows c_j Ft^m of all ticks spelt out: entry i of c_j P is (c_j0 P_0i + c_j1 P_1i) +
  // c_j2 P_2i, the order of the product c_j * P. c_j Ft^(m-1) q is the previous m's row times q,
  // (r_0 q_0 + r_1 q_1) + r_2 q_2 as (r * q).value() sums it.
  // Two ticks at a time (a padding row of zeros when nj is odd: its v_j is 0 or NaN, which the
  // maximum ignores as std::max(v, v_j) from v = 0 does).
  const size_t np = (nj + 1) / 2;
  std::vector<Pair> C0(np, Pair::Zero()), C1(np, Pair::Zero()), C2(np, Pair::Zero()),
      cPmq(np, Pair::Zero());
  for (size_t j = 0; j < nj; ++j) {
    C0[j / 2][j % 2] = c[j][0], C1[j / 2][j % 2] = c[j][1], C2[j / 2][j % 2] = c[j][2];
    cPmq[j / 2][j % 2] = (c[j] * Pm * q).value();
  }
  const double e0 = eta[0], e1 = eta[1], e2 = eta[2];
  const double q0 = q[0], q1 = q[1], q2 = q[2];
  for (long k = 1; k <= M; ++k) {
    const Matrix3d Pn = Ft * Pm;  // Ft^m
    const double P00 = Pn(0, 0), P10 = Pn(1, 0), P20 = Pn(2, 0), P01 = Pn(0, 1), P11 = Pn(1, 1),
                 P21 = Pn(2, 1), P02 = Pn(0, 2), P12 = Pn(1, 2), P22 = Pn(2, 2);
    // max_j v_j as std::max(v, v_j) takes it from v = 0: the largest v_j that is not NaN, or 0;
    // the same in any order, here lane by lane and then across the lanes.
    Pair vmax = Pair::Zero();
    for (size_t p = 0; p < np; ++p) {
      const Pair r0 = (C0[p] * P00 + C1[p] * P10) + C2[p] * P20;
      const Pair r1 = (C0[p] * P01 + C1[p] * P11) + C2[p] * P21;
      const Pair r2 = (C0[p] * P02 + C1[p] * P12) + C2[p] * P22;
      // J / beta |c_j Ft^(m-1) q| + |c_j Ft^m| eta
      const Pair vj = Jb * cPmq[p].abs() + ((r0.abs() * e0 + r1.abs() * e1) + r2.abs() * e2);
      vmax = (vmax < vj).select(vj, vmax);
      cPmq[p] = (r0 * q0 + r1 * q1) + r2 * q2;
    }
    const double v = std::max(vmax[0], vmax[1]);
    tr.push_back(v);
    const double norm_Pn = Pn.norm();
    K0 = std::max(K0, norm_Pn);
    pM1 = norm_Pm;
    Pm = Pn;
    norm_Pm = norm_Pn;
    if (norm_Pm < 1e-12 && k > 8) {
      Mused = k;
      break;
    }
  }
  Transient out;
  out.tr = std::move(tr), out.Mused = Mused, out.K0 = K0, out.pM1 = pM1;
  // sup_n ||Ft^n|| <= K0 needs ||Ft^M|| < 1 at the stop; otherwise the tail is not bounded.
  out.tail = Pm.norm() < 1 ? (Jb * cmax * q.norm() + cmax * eta.norm()) * pM1 * K0 : kInf;
  return out;
}

}  // namespace detail

namespace {

/// Everything proven at one environment.
struct PointResult {
  double Ke = 0, De = 0;
  bool stable = false;  ///< F and F + q alpha / beta are Schur
  double r = -kInf;     ///< guaranteed decrease of |h| per force period outside the band, N
  double J = kInf;      ///< band: |h| < J is invariant, N
  double Finf = kInf;   ///< ultimate bound on |f - f_d| at the position ticks, N
  std::vector<CertStepBounds> steps;
  double window_error = kInf;  ///< |f - f_d| bound over the steady window (last step), N
};

struct StepInput {
  double t_step, t_next, S, target, from, band;
};

PointResult analyse(const Loop& L, const std::vector<StepInput>& steps, double t_window, double Ke,
                    double De) {
  PointResult R;
  R.Ke = Ke, R.De = De;
  R.steps.resize(steps.size());
  const PointModel m = build(L, Ke, De);
  const Matrix3d Ft = equivalent_map(m);
  if (!(m.beta > 0) || !(spectral_radius(m.F) < 1) || !(spectral_radius(Ft) < 1)) return R;
  R.stable = true;
  // alpha and the unit rows over (F, q): the reaching rate, the band and eta's bounds.
  std::vector<double> sums;
  detail::l1({m.alpha, Row3::Unit(0), Row3::Unit(1), Row3::Unit(2)}, m.F, m.q, sums);
  const double A1 = sums[0];
  R.r = L.u0 * (m.beta - A1);
  R.J = L.u0 * (m.beta + A1);
  Vector3d eta;  // componentwise bounds of eta under |z| <= u0 from eta_0 = 0
  for (int i = 0; i < 3; ++i) eta[i] = L.u0 * sums[static_cast<size_t>(i) + 1];
  const size_t nj = m.c.size();
  const Vector3d dq = (Ft - Matrix3d::Identity()) * m.q;
  detail::l1(m.c, Ft, dq, sums);
  double Finf = 0;
  std::vector<double> L_any(nj);  // |c_j| eta + |d_j| u0: the part not carried by h
  for (size_t j = 0; j < nj; ++j) {
    const double cq = m.c[j].dot(m.q) / m.beta;
    const double v =
        std::abs(m.c0[j] - cq) * R.J + R.J / m.beta * sums[j] + std::abs(m.d[j]) * L.u0;
    Finf = std::max(Finf, v);
    L_any[j] = m.c[j].cwiseAbs().dot(eta.transpose()) + std::abs(m.d[j]) * L.u0;
  }
  R.Finf = Finf;
  if (steps.empty()) return R;  // the band and the ultimate bound only (reduced_band_N)
  // The transient after reaching (detail::transient): exact up to Mused, then `tail`.
  const detail::Transient T = detail::transient(m.c, Ft, m.q, eta, R.J / m.beta, 20000);
  const std::vector<double>& tr = T.tr;
  const long Mused = T.Mused;
  const double tail = T.tail;
  std::vector<double> suffix(tr.size() + 1, tail);
  for (long k = Mused; k >= 1; --k)
    suffix[static_cast<size_t>(k)] =
        std::max(suffix[static_cast<size_t>(k) + 1], tr[static_cast<size_t>(k)]);
  auto first_m = [&](double target) -> long {  // smallest m with tr(m') <= target for m' >= m
    if (tail > target) return -1;
    for (long k = 1; k <= Mused; ++k)
      if (suffix[static_cast<size_t>(k)] <= target) return k;
    return Mused + 1;
  };
  double any_max = 0, band_hi = 0;
  for (size_t j = 0; j < nj; ++j) {
    any_max = std::max(any_max, L_any[j]);
    band_hi = std::max(band_hi, std::abs(m.c0[j]) * R.J + L_any[j]);
  }
  for (size_t i = 0; i < steps.size(); ++i) {
    const StepInput& s = steps[i];
    CertStepBounds& b = R.steps[i];
    b.t_step_s = s.t_step, b.t_next_s = s.t_next, b.size_N = s.S, b.target_N = s.target;
    b.band_N = s.band;
    if (!(R.r > 0)) continue;
    // Periods to reach the band: h starts below S + J and must fall by S. While reaching, z
    // keeps the step's sign, so from any eta_(k0) (|eta_i| <= eta_bar_i) the fall over n periods
    // is at least n beta u0 - u0 alpha sum_(m<n) s_m - |alpha sum_(m<n) F^m| eta_bar, with
    // s_m = sum_(i<m) F^i q; the worst-case rate r gives another bound. The smaller one counts.
    // Periods the step's window holds (the next step, or a long horizon): reaching later than
    // that is not proven, and no loop runs longer.
    const double window_periods =
        std::min(1e6, std::isfinite(s.t_next) ? (s.t_next - s.t_step) / L.T_F : 1e6);
    double nr = std::ceil(s.S / R.r);
    {
      Vector3d sm = Vector3d::Zero(), ssum = Vector3d::Zero();
      Matrix3d Fm = Matrix3d::Identity(), Fsum = Matrix3d::Zero();
      const long n_max = static_cast<long>(std::min(nr, window_periods));
      for (long n = 1; n < n_max; ++n) {
        Fsum += Fm;           // sum_(m<n) F^m
        ssum += sm;           // sum_(m<n) s_m
        sm = m.F * sm + m.q;  // s_n
        Fm = m.F * Fm;
        const double fall = n * m.beta * L.u0 - L.u0 * m.alpha.dot(ssum) -
                            (m.alpha * Fsum).cwiseAbs().dot(eta.transpose());
        if (fall >= s.S) {
          nr = static_cast<double>(n);
          break;
        }
      }
    }
    if (!(nr + 1 <= window_periods)) continue;  // not within the step's window: not proven
    b.reaching_s = L.T_F * (1 + nr);
    // Overshoot and the smallest contact force: while reaching, h keeps the sign of the step and
    // |h| <= S + J; after reaching |h| < J.
    // sigma h in [0, S + J] while reaching (sigma: the step's sign), so sigma (f - f_d) is at
    // most max(0, c0 (S + J)) + L_j, and f - f_d at least min(0, sigma c0 (S + J)) - L_j.
    const double sigma = s.target >= s.from ? 1.0 : -1.0;
    double over = band_hi, low = -band_hi;
    for (size_t j = 0; j < nj; ++j) {
      const double hmax = s.S + R.J;
      over = std::max(over, std::max(0.0, m.c0[j] * hmax) + L_any[j]);
      low = std::min(low, std::min(0.0, sigma * m.c0[j] * hmax) - L_any[j]);
    }
    b.overshoot_pct = s.S > 0 ? 100.0 * over / s.S : 0.0;
    b.min_force_N = std::min(s.target + low, s.from - band_hi);
    if (!(R.Finf < s.band)) continue;
    const long ms = first_m(0.5 * (s.band - R.Finf));
    if (ms < 0) continue;
    b.steady_from_s = L.T_F * (1 + nr + static_cast<double>(ms));
    b.steady_bound_N = 0.5 * (s.band + R.Finf);
    // The filtered force of the metrics: its error starts within Y0 and decays with T_f.
    double Y0 = s.S;
    for (size_t j = 0; j < nj; ++j)
      Y0 = std::max(Y0, s.S + std::abs(m.c0[j]) * (s.S + R.J) + L_any[j]);
    b.settling_s = b.steady_from_s + L.T_f * std::log(2 * Y0 / (s.band - R.Finf)) + L.dt_row;
    if (i + 1 == steps.size()) {
      // Over the steady window: the ultimate bound plus what remains of the transient.
      const double m_w = std::floor((t_window - s.t_step) / L.T_F - 1 - nr);
      if (m_w >= 1) {
        const long mi = static_cast<long>(std::min<double>(m_w, static_cast<double>(Mused + 1)));
        R.window_error = R.Finf + (mi <= Mused ? suffix[static_cast<size_t>(mi)] : tail);
      }
    }
  }
  (void)any_max;
  return R;
}

/// The reduced loop of a case; G_out: the task-space inverse inertia along the normal (1/kg).
/// `nominal_in`: the controller's nominal model of c when the caller has it built.
Loop loop_of(const Case& c, double& G_out, const RobotModel* nominal_in = nullptr) {
  const ControllerParams p = controller_params(c);
  Loop L;
  const int z = 2;
  L.Ki = p.K_i[z], L.Ks = p.K_s[z], L.T = p.T[z], L.u0 = p.u0[z], L.T_F = p.T_F;
  L.T_P = p.T_P(), L.Kp = p.Kp[z], L.Kv = p.Kv[z], L.T_f = p.T_f;
  L.divider = p.divider, L.sample_every = p.sample_every;
  L.dt_row = c.simulate.output_period_s > 0 ? c.simulate.output_period_s : L.T_P;
  // Task-space inverse inertia along the normal at the start pose, nominal model.
  Plant plant(plant_description(c), plant_params(c));
  const VecN q_guess = start_seed(c, plant.model().description());
  const Eigen::VectorXd y = plant.equilibrium_state(p.f_initial.z(), q_guess);
  std::unique_ptr<const RobotModel> own;
  if (!nominal_in) own = std::make_unique<const RobotModel>(nominal_description(c));
  const RobotModel& nominal = nominal_in ? *nominal_in : *own;
  RobotData data(nominal);
  const VecN q = y.head(nominal.dof());
  const MatN D = crba(nominal, data, q);
  const Mat6N J = jacobian(nominal, data, q, Frame::kBase);
  const Eigen::Vector3d n = p.R_K.col(2);
  const Eigen::Matrix<double, 3, Eigen::Dynamic> Jv = J.topRows<3>();
  const Eigen::MatrixXd DinvJt = D.ldlt().solve(Jv.transpose() * n);
  L.G = (n.transpose() * Jv * DinvJt)(0, 0);
  G_out = L.G;
  return L;
}

}  // namespace

namespace detail {

ReducedModel reduced_model(const Case& c, double Ke, double De) {
  double G = 0;
  const PointModel m = build(loop_of(c, G), Ke, De);
  ReducedModel r;
  r.F = m.F, r.Ft = equivalent_map(m), r.q = m.q, r.alpha = m.alpha, r.beta = m.beta;
  r.u0 = controller_params(c).u0[2], r.c = m.c;
  return r;
}

}  // namespace detail

namespace {

std::vector<std::string> assumptions_broken(const Case& c) {
  std::vector<std::string> out;
  auto need = [&](bool ok, const std::string& why) {
    if (!ok) out.push_back(why);
  };
  const ControllerParams p = controller_params(c);
  need(c.controller.law == "sign", fmt::format("controller.law = \"{}\": the certificate covers "
                                               "the sign law",
                                               c.controller.law));
  need(c.robot.interface != "joint_position",
       "robot.interface = \"joint_position\": the certificate's loop is the computed-torque one "
       "(the arm's own joint servo is not in its model)");
  need(c.tool.sensor == "rigid",
       "tool.sensor = \"compliant\": the certificate assumes a rigid sensor (its proof has no tool "
       "resonance); the sweep samples the compliant plant");
  need(c.environment.normal_model == "linear", "environment.normal_model is not linear");
  need(c.environment.tangential == "frictionless",
       fmt::format("environment.tangential = \"{}\": the certificate assumes a frictionless "
                   "surface",
                   c.environment.tangential));
  need(std::abs(p.T_s[2] - p.T_f) <= 1e-12 * p.T_f,
       fmt::format("controller.surface_time_constant_s z = {} s differs from "
                   "measurement.filter_time_constant_s = {} s (T_s != T_f): h then depends on "
                   "the filter state, which the proof does not cover",
                   p.T_s[2], p.T_f));
  need(!p.analog_filter, "measurement.filter = \"analog\"");
  need(p.divider % p.sample_every == 0, "the sensor period does not divide the force period");
  const MeasurementConfig& m = c.measurement;
  need(m.noise_std_N == 0 && m.quantisation_N == 0 && m.encoder_resolution_rad == 0 &&
           m.bias_N == std::vector<double>{0, 0, 0},
       "measurement noise, bias or quantisation is set: the certificate assumes an exact "
       "measurement");
  need(m.delay_s == 0 && c.verify.delay_s.empty(), "a sensor delay is set or sampled");
  need(m.compensate_tool_gravity && m.compensate_tool_inertia,
       "the tool's weight or inertia is not compensated");
  const PlantConfig& pl = c.plant;
  const bool no_friction =
      (!pl.friction || pl.friction_scale == 0) &&
      (c.verify.friction_scale.empty() || (c.verify.friction_scale == std::vector<double>{0, 0}));
  need(no_friction,
       "the simulated arm has joint friction (plant.friction, plant.friction_scale or "
       "verify.friction_scale), which the controller's model omits: the certificate assumes an "
       "exact model");
  need(pl.payload_mass_kg == 0 && c.verify.payload_mass_kg.empty() && pl.link_mass_scale == 1 &&
           pl.rotor_inertia,
       "the simulated arm differs from the controller's model (payload, link masses or rotor "
       "inertia)");
  need(p.force_feedforward, "controller.force_feedforward = false");
  need(c.simulate.start == "contact" && c.simulate.mode == "sampled",
       "the certificate is of the sampled loop starting in contact");
  need(p.force_axis[2], "task z is not force-controlled");
  bool steps_only = true, xy_zero = c.reference.initial_N[0] == 0 && c.reference.initial_N[1] == 0;
  for (const auto& g : c.reference.segment) {
    steps_only = steps_only && g.ramp_s == 0;
    xy_zero = xy_zero && g.force_N[0] == 0 && g.force_N[1] == 0;
  }
  need(steps_only, "a reference segment has a ramp: the certificate covers steps");
  need(xy_zero, "a tangential desired force is not zero");
  return out;
}

}  // namespace

namespace {
constexpr double kMaxSpecDuration_s = 3600;  ///< simulate.duration_s's maximum
}  // namespace

double spec_duration_s(const Case& c) {
  const double D = c.spec.settling_deadline_s;
  if (!std::isfinite(D))
    throw InputError(
        fmt::format("{}: spec.settling_deadline_s = {} must be finite to decide "
                    "whether a sample settles",
                    c.where("spec.settling_deadline_s"), D));
  double last = 0;
  const auto& seg = c.reference.segment;
  for (size_t i = 0; i < seg.size(); ++i) {
    last = seg[i].start_s + seg[i].ramp_s;
    if (i + 1 < seg.size() && seg[i + 1].start_s < last + D / 0.9)
      throw InputError(fmt::format(
          "{}: reference.segment[{}] starts at {} s, before the previous step's settling deadline "
          "can be decided ({} s + spec.settling_deadline_s {} s / 0.9)",
          c.where("reference.segment"), i + 1, seg[i + 1].start_s, last, D));
  }
  const double T = std::max(c.simulate.duration_s, last + std::max(D / 0.9, D + c.spec.window_s));
  // The lengthened run obeys simulate.duration_s's own range.
  if (!(T <= kMaxSpecDuration_s))
    throw InputError(fmt::format(
        "{}: spec.settling_deadline_s = {} s and spec.window_s = {} s ({}) after the last step at "
        "{} s (reference.segment, {}) need runs of {} s to be decided; allowed at most {} s (the "
        "range of simulate.duration_s)",
        c.where("spec.settling_deadline_s"), format_number(D), format_number(c.spec.window_s),
        c.where("spec.window_s"), format_number(last),
        seg.empty() ? c.file : c.where(fmt::format("reference.segment[{}].start_s", seg.size())),
        format_number(T), kMaxSpecDuration_s));
  return T;
}

std::string Certificate::summary() const {
  if (!applies) {
    std::string why;
    for (const auto& s : not_applicable) why += "\n    - " + s;
    return "the certificate does not apply to this case:" + why;
  }
  std::string s = certified ? "certified" : "NOT certified";
  for (const auto& st : statements)
    if (!st.proven) s += fmt::format("; {} not proven ({})", st.name, st.text);
  return s;
}

namespace {

/// The reference steps of the contact axis (segments that change the force) with the spec's
/// settling band of each, from the initial force f_initial_N (N).
std::vector<StepInput> step_inputs(const Case& c, double f_initial_N) {
  std::vector<StepInput> steps;
  double from = f_initial_N;
  const auto& seg = c.reference.segment;
  for (size_t i = 0; i < seg.size(); ++i) {
    const double to = seg[i].force_N[2];
    if (to == from) continue;  // a segment that does not change the force is no step
    StepInput s;
    s.t_step = seg[i].start_s;
    s.t_next = kInf;
    for (size_t k = i + 1; k < seg.size(); ++k)
      if (seg[k].force_N[2] != to) {
        s.t_next = seg[k].start_s;
        break;
      }
    s.S = std::abs(to - from);
    s.target = to;
    s.from = from;
    s.band = spec_band_N(c, to - from);
    steps.push_back(s);
    from = to;
  }
  return steps;
}

/// The loop analysed at each point of an n x n grid over the [verify] box's K_e x D_e. The grid
/// points are independent: split over `jobs` threads, 0 for all cores (the result does not depend
/// on how many).
std::vector<PointResult> run_grid(const Loop& L, const std::vector<StepInput>& steps,
                                  double t_window, const VerifyConfig& v, int n, int jobs) {
  std::vector<PointResult> res(static_cast<size_t>(n * n));
  std::atomic<int> next{0};
  auto work = [&] {
    for (int idx = next++; idx < n * n; idx = next++) {
      const int i = idx / n, k = idx % n;
      const double Ke = v.stiffness_N_per_m[0] +
                        (v.stiffness_N_per_m[1] - v.stiffness_N_per_m[0]) * i / (n - 1.0);
      const double De = v.damping_N_s_per_m[0] +
                        (v.damping_N_s_per_m[1] - v.damping_N_s_per_m[0]) * k / (n - 1.0);
      res[static_cast<size_t>(idx)] = analyse(L, steps, t_window, Ke, De);
    }
  };
  std::vector<std::thread> pool;
  const int nt =
      jobs > 0 ? jobs : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  for (int t = 1; t < nt; ++t) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
  return res;
}

/// The statements, each the worst over the fine grid against its spec limit; the refinement
/// change against the coarse grid; the band and the force error bound.
void add_statements(Certificate& cert, const std::vector<PointResult>& fine,
                    const std::vector<PointResult>& coarse, const std::vector<StepInput>& steps,
                    const SpecConfig& sp) {
  auto worst = [&](const std::vector<PointResult>& g, auto value, bool larger_is_worse) {
    const PointResult* w = &g.front();
    for (const auto& r : g)
      if (larger_is_worse ? value(r) > value(*w) : value(r) < value(*w)) w = &r;
    return w;
  };
  auto add = [&](const std::string& name, const std::string& unit, auto value, bool larger_worse,
                 double limit, const std::string& text) {
    const PointResult* w = worst(fine, value, larger_worse);
    const PointResult* wc = worst(coarse, value, larger_worse);
    CertStatement st;
    st.name = name, st.unit = unit, st.bound = value(*w), st.limit = limit, st.text = text;
    st.at_Ke = w->Ke, st.at_De = w->De;
    st.proven = std::isfinite(st.bound) &&
                (std::isnan(limit) || (larger_worse ? st.bound <= limit : st.bound > limit));
    if (std::isfinite(st.bound) && std::isfinite(value(*wc)) && st.bound != 0)
      cert.refinement_change =
          std::max(cert.refinement_change, std::abs(st.bound - value(*wc)) / std::abs(st.bound));
    cert.statements.push_back(st);
    return st.bound;
  };
  add(
      "stable", "1", [](const PointResult& r) { return r.stable ? 1.0 : 0.0; }, false, 0.5,
      "the internal and the equivalent-control dynamics are Schur stable");
  add(
      "reaching", "N per force period", [](const PointResult& r) { return r.r; }, false, 0.0,
      "|h| falls by at least this much every force period outside the band");
  cert.band_h_N = add(
      "band", "N", [](const PointResult& r) { return r.J; }, true, kNaN,
      "|h| stays below this once inside (invariance of the band)");
  cert.force_error_N = add(
      "force_error", "N", [](const PointResult& r) { return r.Finf; }, true, kNaN,
      "ultimate bound on |f - f_d| at every position tick");
  for (size_t i = 0; i < steps.size(); ++i) {
    const std::string k = steps.size() > 1 ? fmt::format(" (step {})", i + 1) : "";
    add(
        "reaching_time" + k, "s", [i](const PointResult& r) { return r.steps[i].reaching_s; }, true,
        kNaN, "h is inside the band this long after the step");
    add(
        "settling" + k, "s", [i](const PointResult& r) { return r.steps[i].settling_s; }, true,
        sp.settling_deadline_s, "the spec's settling time (filtered force in the band) is at most");
    add(
        "overshoot" + k, "%", [i](const PointResult& r) { return r.steps[i].overshoot_pct; }, true,
        sp.overshoot_pct_max, "overshoot of the filtered force at most");
    if (!sp.allow_contact_loss)
      add(
          "contact" + k, "N", [i](const PointResult& r) { return r.steps[i].min_force_N; }, false,
          0.0, "the contact force stays above this (no loss of contact)");
  }
  const double band_last = steps.empty() ? kInf : steps.back().band;
  const double se_max = sp.steady_error_N_max > 0 ? sp.steady_error_N_max : band_last;
  const double rp_max = sp.ripple_pp_N_max > 0 ? sp.ripple_pp_N_max : 2 * band_last;
  if (!steps.empty()) {
    add(
        "steady_error", "N", [](const PointResult& r) { return r.window_error; }, true, se_max,
        "|mean force error| over the steady window at most");
    add(
        "steady_ripple", "N", [](const PointResult& r) { return 2 * r.window_error; }, true, rp_max,
        "peak-to-peak force error over the steady window at most");
  }
}

/// Per-step bounds for the trajectory checks: the worst over the grid of each.
std::vector<CertStepBounds> step_bounds(const std::vector<PointResult>& fine, size_t steps) {
  std::vector<CertStepBounds> out(steps);
  for (size_t i = 0; i < steps; ++i) {
    CertStepBounds b = fine.front().steps[i];
    for (const auto& r : fine) {
      const CertStepBounds& s = r.steps[i];
      b.reaching_s = std::max(b.reaching_s, s.reaching_s);
      b.steady_from_s = std::max(b.steady_from_s, s.steady_from_s);
      b.steady_bound_N = std::max(b.steady_bound_N, s.steady_bound_N);
      b.settling_s = std::max(b.settling_s, s.settling_s);
      b.overshoot_pct = std::max(b.overshoot_pct, s.overshoot_pct);
      b.min_force_N = std::min(b.min_force_N, s.min_force_N);
    }
    out[i] = b;
  }
  return out;
}

}  // namespace

namespace {

/// The case as the certificate reads it: simulated for as long as its spec needs.
Case certified_case(const Case& c0) {
  Case c = c0;
  c.simulate.duration_s = spec_duration_s(c0);
  return c;
}

}  // namespace

std::vector<std::string> certificate_not_applicable(const Case& c) {
  return assumptions_broken(certified_case(c));
}

Certificate certify(const Case& c0, int jobs) {
  Certificate cert;
  const Case c = certified_case(c0);
  cert.not_applicable = assumptions_broken(c);
  const ControllerParams p = controller_params(c);
  cert.w_bound_N = p.u0[2];
  cert.assumptions = {
      "contact axis (task z) of the sampled loop as simulated: force period T_F, position "
      "period T_P, zero-order holds, the digital filter, T_s = T_f",
      "rigid sensor, linear contact law f = K_e x + D_e x' in contact, frictionless surface",
      "exact nominal model (no joint friction, payload or mass error); within a hold the arm "
      "moves as m X'' = m a_j - (f(t) - f(t_sample)) with m = 1/(J D^-1 J^T)_zz at the start "
      "pose (the pose changes by micrometres); the other task axes do not load the contact",
      "start at equilibrium (e = 0, w = 0); |w| <= u0 (sign law)",
      "torque saturation and damped least squares are not covered (sampled)"};
  if (!cert.not_applicable.empty()) return cert;
  cert.applies = true;
  double G = 0;
  const Loop L = loop_of(c, G);
  cert.task_mass_kg = 1.0 / G;
  const std::vector<StepInput> steps = step_inputs(c, p.f_initial.z());
  // The run ends on the position-tick grid, up to T_P/2 before duration_s: start the window one
  // position period early, which only lengthens the transient counted against it.
  const double t_window = c.simulate.duration_s - c.spec.window_s - p.T_P();
  const VerifyConfig& v = c.verify;
  cert.grid = 33;
  const std::vector<PointResult> fine = run_grid(L, steps, t_window, v, cert.grid, jobs);
  // The 17 x 17 grid is every other point of the 33 x 33 one, to the bit: K_e = lo + d i / 32
  // with i = 2 j equals lo + d j / 16 (scaling by powers of two is exact).
  static_assert(33 == 2 * (17 - 1) + 1);
  std::vector<PointResult> coarse;
  coarse.reserve(17 * 17);
  for (int i = 0; i < 17; ++i)
    for (int k = 0; k < 17; ++k) coarse.push_back(fine[static_cast<size_t>(2 * i * 33 + 2 * k)]);
  add_statements(cert, fine, coarse, steps, c.spec);
  cert.steps = step_bounds(fine, steps.size());
  cert.certified = true;
  for (const auto& st : cert.statements) cert.certified = cert.certified && st.proven;
  cert.assumptions.push_back(fmt::format(
      "the statements are exact at each of the {} x {} grid points of K_e in [{}, {}] N/m x D_e "
      "in [{}, {}] N s/m; between grid points they are not proven (a 17 x 17 grid gives bounds "
      "within {:.2g} % of these)",
      cert.grid, cert.grid, v.stiffness_N_per_m[0], v.stiffness_N_per_m[1], v.damping_N_s_per_m[0],
      v.damping_N_s_per_m[1], 100 * cert.refinement_change));
  return cert;
}

double reduced_band_N(const Case& c, const RobotModel& nominal) {
  if (!assumptions_broken(c).empty()) return kNaN;
  double G = 0;
  const Loop L = loop_of(c, G, &nominal);
  const PointResult r =
      analyse(L, {}, 0, c.environment.stiffness_N_per_m, c.environment.damping_N_s_per_m);
  return r.stable ? r.J : kNaN;
}

double reduced_band_N(const Case& c) {
  if (!assumptions_broken(c).empty()) return kNaN;
  double G = 0;
  const Loop L = loop_of(c, G);
  const PointResult r =
      analyse(L, {}, 0, c.environment.stiffness_N_per_m, c.environment.damping_N_s_per_m);
  return r.stable ? r.J : kNaN;
}

double certificate_violation(const Certificate& cert) {
  if (!cert.applies) return kNaN;
  double v = -1;
  for (const auto& st : cert.statements) {
    double g = 0;
    if (!std::isfinite(st.bound))
      g = st.name == "contact" || st.name.rfind("contact", 0) == 0 ? 1.0 : 10.0;
    else if (std::isnan(st.limit))
      continue;
    else if (st.limit == 0 || st.name == "stable")
      g = st.proven ? -0.1 : 1.0;  // a sign condition: no scale to normalise with
    else
      g = (st.bound - st.limit) / std::abs(st.limit);
    v = std::max(v, std::clamp(g, -1.0, 10.0));
  }
  return v;
}

std::vector<std::string> certificate_contradictions(const Certificate& cert, const Case& c,
                                                    const std::vector<TrajectoryRow>& rows) {
  std::vector<std::string> out;
  if (!cert.applies || rows.empty()) return out;
  const int z = 2;
  const double tol = 1e-9;
  auto say = [&](std::string s) {
    if (out.size() < 8) out.push_back(std::move(s));
  };
  for (const auto& r : rows)
    if (std::abs(r.w[z]) > cert.w_bound_N * (1 + 1e-9) + tol) {
      say(fmt::format("|w| = {:.6g} N > u0 = {:.6g} N at t = {:.4f} s", std::abs(r.w[z]),
                      cert.w_bound_N, r.t));
      break;
    }
  const Summary s = metrics(c, rows);
  for (size_t i = 0; i < cert.steps.size(); ++i) {
    const CertStepBounds& b = cert.steps[i];
    for (const auto& r : rows) {
      if (r.t >= b.t_next_s) break;
      if (r.force_tick && r.t >= b.t_step_s + b.reaching_s &&
          std::abs(r.h[z]) > cert.band_h_N * (1 + 1e-6) + tol) {
        say(fmt::format("|h| = {:.6g} N > the certified band {:.6g} N at t = {:.4f} s",
                        std::abs(r.h[z]), cert.band_h_N, r.t));
        break;
      }
    }
    for (const auto& r : rows) {
      if (r.t >= b.t_next_s) break;
      if (r.t >= b.t_step_s + b.steady_from_s &&
          std::abs(r.f_true[z] - b.target_N) > b.steady_bound_N * (1 + 1e-6) + tol) {
        say(fmt::format("|f - f_d| = {:.6g} N > the certified {:.6g} N at t = {:.4f} s",
                        std::abs(r.f_true[z] - b.target_N), b.steady_bound_N, r.t));
        break;
      }
    }
    for (const auto& r : rows) {
      if (r.t < b.t_step_s) continue;
      if (r.t >= b.t_next_s) break;
      if (r.f_true[z] < b.min_force_N - tol) {
        say(fmt::format("contact force {:.6g} N < the certified {:.6g} N at t = {:.4f} s",
                        r.f_true[z], b.min_force_N, r.t));
        break;
      }
    }
    const double t_last = i + 1 < cert.steps.size() ? b.t_next_s : rows.back().t;
    // A settling bound is checkable when the run (or the step's window) outlasts it by the 10 %
    // the metrics need to call a response settled.
    size_t g = 0;  // the metrics' segment of this step
    while (g < c.reference.segment.size() &&
           std::abs(c.reference.segment[g].start_s - b.t_step_s) > 1e-12)
      ++g;
    if (g < s.step_settling_s.size() && std::isfinite(b.settling_s) &&
        b.t_step_s + b.settling_s < t_last - 0.1 * (t_last - b.t_step_s)) {
      const auto& ts = s.step_settling_s[g];
      if (!ts || *ts > b.settling_s + tol)
        say(fmt::format("settling {} > the certified {:.4f} s (step {})",
                        ts ? fmt::format("{:.4f} s", *ts) : std::string("never"), b.settling_s,
                        i + 1));
    }
  }
  // Each step's overshoot against its own bound (the metrics' steps are the case's segments;
  // the certificate's skip those that do not change the force).
  size_t k = 0;
  for (size_t g = 0; g < s.step_overshoot_pct.size() && k < cert.steps.size(); ++g) {
    if (std::abs(c.reference.segment[g].start_s - cert.steps[k].t_step_s) > 1e-12) continue;
    if (std::isfinite(cert.steps[k].overshoot_pct) &&
        s.step_overshoot_pct[g] > cert.steps[k].overshoot_pct + 1e-7)
      say(fmt::format("overshoot {:.4f} % > the certified {:.4f} % (step {})",
                      s.step_overshoot_pct[g], cert.steps[k].overshoot_pct, k + 1));
    ++k;
  }
  return out;
}

ReducedTrajectory simulate_reduced(const Case& c, double Ke, double De, long periods) {
  double G = 0;
  const Loop L = loop_of(c, G);
  const PointModel m = build(L, Ke, De);
  const ControllerParams p = controller_params(c);
  ReducedTrajectory tr;
  Eigen::Vector4d x = Eigen::Vector4d::Zero();
  double fd = p.f_initial.z();
  for (long k = 0; k < periods; ++k) {
    const double t = static_cast<double>(k) * L.T_F;
    double fd_new = p.f_initial.z();
    for (const auto& g : c.reference.segment)
      if (t >= g.start_s) fd_new = g.force_N[2];
    if (fd_new != fd) {  // X* moves by (fd_new - fd) / K_e: shift the positions
      x[1] -= (fd_new - fd) / Ke;
      x[2] -= (fd_new - fd) / Ke;
      fd = fd_new;
    }
    const double h = -(L.Ks * x[0] + Ke * x[2] + De * x[3]);
    const double zk = L.u0 * (h > 0 ? 1.0 : (h < 0 ? -1.0 : 0.0));
    tr.h_N.push_back(h);
    tr.w_N.push_back(x[0]);
    Eigen::Matrix<double, 5, 1> xz;
    xz << x, zk;
    for (int j = 0; j < L.divider; ++j) {
      tr.t_s.push_back(t + j * L.T_P);
      tr.force_N.push_back(fd + (m.out_x[static_cast<size_t>(j)] * xz).value());
    }
    x = m.A * x + m.B * zk;
  }
  return tr;
}

}  // namespace vsfc
