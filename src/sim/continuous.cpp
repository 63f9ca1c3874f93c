#include "vsfc/sim/continuous.hpp"

#include <fmt/format.h>

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <type_traits>

#include "cvode.hpp"

namespace vsfc {

namespace {
int rhs_cb(sunrealtype t, N_Vector x, N_Vector xdot, void* ud) {
  return static_cast<ContinuousModel*>(ud)->rhs(t, N_VGetArrayPointer(x), N_VGetArrayPointer(xdot));
}
int root_cb(sunrealtype t, N_Vector x, sunrealtype* g, void* ud) {
  static_cast<ContinuousModel*>(ud)->roots(t, N_VGetArrayPointer(x), g);
  return 0;
}
int jac_cb(sunrealtype t, N_Vector x, N_Vector fx, SUNMatrix J, void* ud, N_Vector tmp1,
           N_Vector tmp2, N_Vector) {
  return static_cast<ContinuousModel*>(ud)->jacobian(
      t, N_VGetArrayPointer(x), N_VGetArrayPointer(fx), SUNDenseMatrix_Data(J),
      N_VGetArrayPointer(tmp1), N_VGetArrayPointer(tmp2));
}
}  // namespace

ContinuousModel::ContinuousModel(Plant& plant, HybridController& controller)
    : plant_(plant), ctl_(controller), p_(controller.params()) {
  np_ = plant.state_size();
  sign_law_ = p_.law == ControllerParams::Law::kSign;
  axis_ = p_.force_axis;
  xdot_a_.setZero(size());
  xdot_b_.setZero(size());
  dxdot_.setZero(size(), 3);
  n_ = plant.dof();
  q_ = VecN::Zero(n_);
  qd_ = VecN::Zero(n_);
  tau_a_ = VecN::Zero(n_);
  dtau_.setZero(n_, 3);
  // Magnitudes over which the right-hand side changes appreciably (rad, rad/s, m, m/s, N, m):
  // not the tolerances, so that states at zero (q' at rest, w, X_f) get increments well above
  // round-off however tight the tolerances are.
  jac_scale_.setOnes(size());
  if (plant.compliant()) {
    jac_scale_.segment(2 * n_, 3).setConstant(1e-4);
    jac_scale_.segment(2 * n_ + 3, 3).setConstant(1e-2);
  }
  jac_scale_.segment(np_ + 3, 3).setConstant(1e-4);
}

int ContinuousModel::jacobian(double t, const double* x, const double* fx, double* J, double* x_tmp,
                              double* f_tmp) {
  // CVODE's own difference quotients step a state near zero by its absolute tolerance times
  // 1000 h eps n |f|_wrms: at tight tolerances a change of q' whose effect is below the round-off
  // of z_eq (which depends on q' through K_e, ~1e4 N per rad/s). Those columns were noise and
  // Newton failed on every other step (440 failures in 960 steps, rtol 1e-9, three-axis sign law).
  const int nx = size();
  std::copy(x, x + nx, x_tmp);
  for (int j = 0; j < nx; ++j) {
    const double inc = 1.5e-8 * std::max(std::abs(x[j]), jac_scale_[j]);
    x_tmp[j] = x[j] + inc;
    ++jacobian_rhs_evals_;
    if (rhs(t, x_tmp, f_tmp) != 0) return 1;
    for (int i = 0; i < nx; ++i) J[static_cast<size_t>(j) * nx + i] = (f_tmp[i] - fx[i]) / inc;
    x_tmp[j] = x[j];
  }
  return 0;
}

Vec3 ContinuousModel::measured(const double* x) {
  return p_.R_K.transpose() * plant_.contact_force(x);
}

void ContinuousModel::derivative(double t, const double* x, const Vec3& z, double* xdot) {
  (void)t;
  for (int i = 0; i < n_; ++i) {
    q_[i] = x[i];
    qd_[i] = x[n_ + i];
  }
  const Vec3 w(x + np_), Xf(x + np_ + 3), f(x + np_ + 6);
  Vec3 Xr = Vec3::Zero(), Xr_d = Vec3::Zero(), Xr_dd = Vec3::Zero();
  for (int j = 0; j < 3; ++j) {
    if (!axis_[static_cast<size_t>(j)]) continue;
    Xr[j] = Xf[j];
    Xr_d[j] = p_.K_i[j] * w[j];
    Xr_dd[j] = p_.K_i[j] * (z[j] - w[j]) / p_.T[j];
  }
  // The feed-forward J^T f_m uses the measured force, as the sampled controller does with its
  // latest sample, so that the sampled loop tends to this model as its periods shrink.
  const Vec3 fm = measured(x);
  last_tau_ = ctl_.position_torque(q_, qd_, Xr, Xr_d, Xr_dd, fm, last_loop_);
  plant_.set_torque(last_tau_);
  plant_.rhs(x, xdot);
  for (int j = 0; j < 3; ++j) {
    const bool on = axis_[static_cast<size_t>(j)];
    xdot[np_ + j] = on ? (z[j] - w[j]) / p_.T[j] : 0.0;
    xdot[np_ + 3 + j] = on ? p_.K_i[j] * w[j] : 0.0;
    xdot[np_ + 6 + j] = (fm[j] - f[j]) / p_.T_f;
  }
}

void ContinuousModel::h_and_hdot(double t, const double* x, const double* xdot, const Vec3& z,
                                 Vec3& h, Vec3& hd) {
  Vec3 f_d, f_d_dot;
  ctl_.reference(t, f_d, f_d_dot);
  const Vec3 w(x + np_), f(x + np_ + 6);
  const Vec3 fm = measured(x);
  const Vec3 fdot = (fm - f) / p_.T_f;
  // f_m' along the trajectory, exact: a difference quotient's round-off (1e-5 N/s here) would
  // enter the equivalent control as noise, which no tolerance removes.
  const Vec3 fm_dot = p_.R_K.transpose() * plant_.contact_force_rate(x, xdot);
  const Vec3 fddot = (fm_dot - fdot) / p_.T_f;
  for (int j = 0; j < 3; ++j) {
    if (!axis_[static_cast<size_t>(j)]) {
      h[j] = hd[j] = 0.0;
      continue;
    }
    h[j] = p_.T_s[j] * (f_d_dot[j] - fdot[j]) + (f_d[j] - f[j]) - p_.K_s[j] * w[j];
    hd[j] = -p_.T_s[j] * fddot[j] + (f_d_dot[j] - fdot[j]) - p_.K_s[j] * (z[j] - w[j]) / p_.T[j];
  }
}

Vec3 ContinuousModel::h_of(double t, const double* x) {
  Vec3 f_d, f_d_dot, h = Vec3::Zero();
  ctl_.reference(t, f_d, f_d_dot);
  const Vec3 w(x + np_), f(x + np_ + 6);
  const Vec3 fdot = (measured(x) - f) / p_.T_f;
  for (int j = 0; j < 3; ++j)
    if (axis_[static_cast<size_t>(j)])
      h[j] = p_.T_s[j] * (f_d_dot[j] - fdot[j]) + (f_d[j] - f[j]) - p_.K_s[j] * w[j];
  return h;
}

Vec3 ContinuousModel::hdot_change(const double* x, const double* dxdot, const Vec3& dz) {
  // h' depends on x' only through f_m' (linear in x') and on z through w'.
  const Vec3 dfm_dot = p_.R_K.transpose() * plant_.contact_force_rate(x, dxdot);
  Vec3 d = Vec3::Zero();
  for (int j = 0; j < 3; ++j)
    if (axis_[static_cast<size_t>(j)])
      d[j] = -p_.T_s[j] * dfm_dot[j] / p_.T_f - p_.K_s[j] * dz[j] / p_.T[j];
  return d;
}

Vec3 ContinuousModel::control(double t, const double* x, Vec3* h_out, Vec3* hdot_out) {
  Vec3 z = Vec3::Zero(), h;
  if (!sign_law_) {
    // Continuous laws: z is a function of h.
    Vec3 f_d, f_d_dot;
    ctl_.reference(t, f_d, f_d_dot);
    h = h_of(t, x);
    const Vec3 f(x + np_ + 6);
    for (int j = 0; j < 3; ++j)
      if (axis_[static_cast<size_t>(j)]) z[j] = ctl_.law(j, h[j], f_d[j] - f[j]);
    if (h_out) *h_out = h;
    if (hdot_out) {
      derivative(t, x, z, xdot_a_.data());
      h_and_hdot(t, x, xdot_a_.data(), z, h, *hdot_out);
    }
    return z;
  }
  int S[3], ns = 0;
  for (int j = 0; j < 3; ++j) {
    if (!axis_[static_cast<size_t>(j)]) continue;
    if (mode_[static_cast<size_t>(j)] == kSliding)
      S[ns++] = j;
    else
      z[j] = p_.u0[j] * mode_[static_cast<size_t>(j)];
  }
  if (ns == 0) {
    if (h_out) *h_out = h_of(t, x);  // h needs no derivative
    if (hdot_out) {
      derivative(t, x, z, xdot_a_.data());
      h_and_hdot(t, x, xdot_a_.data(), z, h, *hdot_out);
    }
    return z;
  }
  // h' = a + G z_S is affine in z_S: evaluate it at z_S = 0, and its change G e_k for a unit z on
  // each sliding axis from the change of x' alone (exact, no difference of two h'), then solve
  // h_S' = 0 for the equivalent control.
  for (int k = 0; k < ns; ++k) z[S[k]] = 0.0;
  derivative(t, x, z, xdot_a_.data());
  Vec3 a;
  h_and_hdot(t, x, xdot_a_.data(), z, h, a);
  tau_a_ = last_tau_;
  const PositionLoopSignals loop_a = last_loop_;
  bool clipped = last_loop_.saturated_joints > 0;
  Eigen::Matrix3d G = Eigen::Matrix3d::Zero();
  for (int k = 0; k < ns; ++k) {
    Vec3 zk = z;
    zk[S[k]] = 1.0;
    derivative(t, x, zk, xdot_b_.data());
    clipped = clipped || last_loop_.saturated_joints > 0;
    dxdot_.col(k) = xdot_b_ - xdot_a_;
    dtau_.col(k) = last_tau_ - tau_a_;
    G.col(k) = hdot_change(x, dxdot_.col(k).data(), Vec3::Unit(S[k]));
  }
  Eigen::Matrix3d B = Eigen::Matrix3d::Zero();
  for (int r = 0; r < ns; ++r)
    for (int k = 0; k < ns; ++k) B(r, k) = G(S[r], k);
  // Padded to a fixed 3 x 3 system (identity outside the sliding block): no heap allocation.
  for (int r = ns; r < 3; ++r) B(r, r) = 1.0;
  Eigen::Vector3d rhs_v = Eigen::Vector3d::Zero();
  for (int r = 0; r < ns; ++r) rhs_v[r] = -a[S[r]];
  const Eigen::Vector3d zs = B.partialPivLu().solve(rhs_v);
  for (int k = 0; k < ns; ++k) z[S[k]] = zs[k];
  affine_ = {a, G, {S[0], ns > 1 ? S[1] : 0, ns > 2 ? S[2] : 0}, ns, clipped};
  if (h_out) *h_out = h;
  if (hdot_out) {
    if (clipped) {
      // A clipped torque is not affine in z: evaluate at z itself.
      derivative(t, x, z, xdot_a_.data());
      h_and_hdot(t, x, xdot_a_.data(), z, h, *hdot_out);
    } else {
      // h' and the torque at z from the same affine parts (one right-hand side fewer).
      *hdot_out = a + G.leftCols(ns) * zs.head(ns);
      last_tau_ = tau_a_ + dtau_.leftCols(ns) * zs.head(ns);
      last_loop_ = loop_a;  // the same pose and rates: the same DLS and posture error
    }
  }
  return z;
}

void ContinuousModel::existence(double t, const double* x, Vec3& z_eq, Vec3& hdot_plus,
                                Vec3& hdot_minus) {
  const bool sign = sign_law_;
  const auto modes = mode_;
  sign_law_ = true;  // the test is about the sign law's existence condition, whatever runs
  mode_ = {kSliding, kSliding, kSliding};
  affine_.ns = 0;
  z_eq = control(t, x);
  int n_axes = 0;
  for (int j = 0; j < 3; ++j) n_axes += axis_[static_cast<size_t>(j)] ? 1 : 0;
  // h' = a + G z is affine in the sliding z (the equivalent control's own parts): h'_j at z_eq
  // with z_j = +-u0 follows without another right-hand side, unless a torque was clipped.
  const bool affine = affine_.ns == n_axes && !affine_.clipped;
  Vec3 h;
  for (int j = 0; j < 3; ++j) {
    hdot_plus[j] = hdot_minus[j] = 0.0;
    if (!axis_[static_cast<size_t>(j)]) continue;
    for (double sgn : {1.0, -1.0}) {
      if (affine) {
        Vec3 z = z_eq;
        z[j] = sgn * p_.u0[j];
        double hd = affine_.a[j];
        for (int k = 0; k < affine_.ns; ++k)
          hd += affine_.G(j, k) * z[affine_.S[static_cast<size_t>(k)]];
        (sgn > 0 ? hdot_plus : hdot_minus)[j] = hd;
        continue;
      }
      Vec3 z = z_eq;
      z[j] = sgn * p_.u0[j];
      derivative(t, x, z, xdot_a_.data());
      Vec3 hd;
      h_and_hdot(t, x, xdot_a_.data(), z, h, hd);
      (sgn > 0 ? hdot_plus : hdot_minus)[j] = hd[j];
    }
  }
  sign_law_ = sign;
  mode_ = modes;
}

int ContinuousModel::rhs(double t, const double* x, double* xdot) {
  const Vec3 z = control(t, x);
  derivative(t, x, z, xdot);
  return 0;
}

void ContinuousModel::roots(double t, const double* x, double* g) {
  plant_.roots(x, g);
  for (int j = 0; j < 3; ++j) g[1 + j] = 1.0;
  if (!sign_law_) return;
  Vec3 h;
  const Vec3 z = control(t, x, &h);
  for (int j = 0; j < 3; ++j) {
    if (!axis_[static_cast<size_t>(j)]) continue;
    g[1 + j] = mode_[static_cast<size_t>(j)] == kSliding ? p_.u0[j] - std::abs(z[j]) : h[j];
  }
}

void ContinuousModel::signals(double t, const double* x, Signals& s) {
  s.z = control(t, x, &s.h, &s.h_dot);
  s.tau = last_tau_;
  s.f_m = measured(x);
  s.w = Vec3(x + np_);
  s.X_f = Vec3(x + np_ + 3);
  s.f = Vec3(x + np_ + 6);
  Vec3 fdd;
  ctl_.reference(t, s.f_d, fdd);
}

int ContinuousModel::filippov(int j, double t, const double* x, int otherwise) {
  const size_t a = static_cast<size_t>(j);
  const int keep = mode_[a];
  Vec3 hdp, hdm;
  mode_[a] = kPositive;
  control(t, x, nullptr, &hdp);
  mode_[a] = kNegative;
  control(t, x, nullptr, &hdm);
  mode_[a] = keep;
  if (hdp[j] < 0 && hdm[j] > 0) return kSliding;
  if (hdp[j] < 0 && hdm[j] < 0) return kNegative;
  if (hdp[j] > 0 && hdm[j] > 0) return kPositive;
  return otherwise;
}

int ContinuousModel::reset_modes(double t, const double* x, double tol) {
  if (!sign_law_) return 0;
  int changed = 0;
  for (int j = 0; j < 3; ++j) {
    if (!axis_[static_cast<size_t>(j)]) continue;
    const double h = h_of(t, x)[j];
    int m = h > 0 ? kPositive : kNegative;
    if (std::abs(h) <= tol) m = filippov(j, t, x, m);
    if (m != mode_[static_cast<size_t>(j)]) ++changed;
    mode_[static_cast<size_t>(j)] = m;
  }
  return changed;
}

void ContinuousModel::on_axis_root(int j, double t, const double* x) {
  const size_t a = static_cast<size_t>(j);
  if (mode_[a] == kSliding) {
    // Leaving the sliding mode: the equivalent control reached u0; switch to that side.
    const Vec3 z = control(t, x);
    mode_[a] = z[j] > 0 ? kPositive : kNegative;
    return;
  }
  // At h_j = 0 the existence test decides axis j alone: the other axes keep their modes (a
  // switched axis far from its surface must not be tested for sliding there).
  const int before = mode_[a];
  const int m = filippov(j, t, x, before);
  mode_[a] = m == before ? -before : m;  // the same mode: it crosses
}

SimulationResult simulate_continuous(const Case& c_in) {
  const auto wall0 = std::chrono::steady_clock::now();
  if (c_in.controller.law == "super_twisting")
    throw InputError(
        fmt::format("{}: simulate.mode = \"continuous\" supports the sign, cont and sat laws, not "
                    "controller.law = \"super_twisting\"",
                    c_in.where("simulate.mode")));
  // Its model is the torque loop's closed form (the controller's position_torque inside the
  // ODE); the set-point loop is sampled by nature (differential IK at T_P).
  if (c_in.robot.interface != "torque")
    throw InputError(fmt::format(
        "{}: simulate.mode = \"continuous\" models an arm that takes torques, not robot.interface "
        "= \"{}\" (its set-points come from differential IK at T_P: use simulate.mode = "
        "\"sampled\")",
        c_in.where("simulate.mode"), clip_text(c_in.robot.interface)));
  if (c_in.simulate.start != "contact")
    throw InputError(
        fmt::format("{}: simulate.mode = \"continuous\" starts in contact (simulate.start "
                    "= \"contact\"); the approach phase is a sampled-mode feature",
                    c_in.where("simulate.start")));
  // The analysis model has its own analog W_f; the plant carries no filter state.
  Case c = c_in;
  c.measurement.filter = "digital";
  Plant plant(plant_description(c), plant_params(c));
  const RobotModel nominal(nominal_description(c));
  ControllerParams params = controller_params(c);
  params.analog_filter = true;
  HybridController ctl(nominal, params);
  const VecN q_guess = start_seed(c, plant.model().description());
  const Eigen::VectorXd yp = plant.equilibrium_state(params.f_initial.z(), q_guess);
  ContinuousModel model(plant, ctl);
  const int np = plant.state_size(), nx = model.size();
  Eigen::VectorXd x0 = Eigen::VectorXd::Zero(nx);
  x0.head(np) = yp;
  x0.tail<3>() = params.R_K.transpose() * plant.contact_force(yp.data());
  ctl.reset(ideal_input(plant, yp.data()));
  // |h| within the force tolerance is on the surface: a sliding axis's h drifts by integration
  // error of that size, and a fixed 1e-9 N switched it at the next break (an extra event and
  // restart each, at rtol 1e-4). At least 1e-9 N: the start pose's own h (round-off, 9e-12 N on
  // the paper cases) is on it at any tolerance.
  double f_max = params.f_initial.cwiseAbs().maxCoeff();
  for (const auto& s : c.reference.segment)
    for (double f : s.force_N) f_max = std::max(f_max, std::abs(f));
  const double h_tol = std::max(1e-9, c.simulate.atol_force_N + c.simulate.rtol * f_max);
  model.reset_modes(0.0, x0.data(), h_tol);

  Eigen::VectorXd atol(nx);
  const int n = plant.dof();
  atol.head(n).setConstant(c.simulate.atol_q_rad);
  atol.segment(n, n).setConstant(c.simulate.atol_qd_rad_s);
  if (plant.compliant()) {
    atol.segment(2 * n, 3).setConstant(c.simulate.atol_deflection_m);
    atol.segment(2 * n + 3, 3).setConstant(c.simulate.atol_deflection_m * 1e3);
  }
  atol.segment(np, 3).setConstant(c.simulate.atol_force_N);
  atol.segment(np + 3, 3).setConstant(c.simulate.atol_deflection_m);
  atol.segment(np + 6, 3).setConstant(c.simulate.atol_force_N);
  Cvode cv(&model, rhs_cb, root_cb, ContinuousModel::kNumRoots, x0, atol, c.simulate.rtol, jac_cb);

  // Known discontinuities of f_d and its slope: segment starts and ramp ends.
  std::vector<double> breaks;
  for (const auto& s : c.reference.segment) {
    breaks.push_back(s.start_s);
    if (s.ramp_s > 0) breaks.push_back(s.start_s + s.ramp_s);
  }
  const double T_end = c.simulate.duration_s;
  breaks.push_back(T_end);
  const double TP = params.T_P();
  long out_every = 1;
  if (c.simulate.output_period_s > 0)
    out_every = whole_multiple(c.simulate.output_period_s, TP, "simulate.output_period_s", c,
                               "controller.position_period_s", 1, kMaxTicks);
  (void)simulated_ticks(c, TP, out_every);
  const double out_dt = TP * static_cast<double>(out_every);
  SimulationResult result;
  Summary summary;
  CvodeCounters& cc = summary.cvode;
  long axis_events = 0;
  auto record = [&](double t, const double* x) {
    ContinuousModel::Signals s;
    model.signals(t, x, s);
    TrajectoryRow r = plant_row(t, plant, x, VecN(Eigen::Map<const Eigen::VectorXd>(x, n)),
                                VecN(Eigen::Map<const Eigen::VectorXd>(x + n, n)), s.tau);
    set_force_loop_columns(r, s);
    r.V = 0.5 * s.h.squaredNorm();
    r.V_dot = s.h.dot(s.h_dot);
    r.dV = std::nan("");
    r.saturated = false;
    r.dls = model.last_position_loop().dls;
    r.tau_saturated = model.last_position_loop().saturated_joints;
    r.joint_limit = joints_outside_limits(plant.model().description(), r.q);
    r.posture_error = model.last_position_loop().posture_error;
    result.rows.push_back(r);
  };
  double t = 0.0;
  record(t, cv.y());
  long k_out = 1;
  constexpr long kMaxEventsPerRow = 200;
  long events_this_row = 0, steps_this_row = 0;
  bool rows_done = false;
  size_t ib = 0;
  while (ib < breaks.size() && breaks[ib] <= 0) ++ib;
  CVodeSetStopTime(cv.mem(), breaks[ib]);
  // One step per call and the rows from its interpolant: CVODE's normal mode stops at every row
  // and evaluates the root functions there (2832 rows in a 5 s run against about 200 steps), each
  // an equivalent control of 1 + (sliding axes) right-hand sides.
  const std::unique_ptr<std::remove_pointer_t<N_Vector>, void (*)(N_Vector)> x_row(
      N_VClone(cv.vec()), N_VDestroy);
  while (t < T_end - 1e-12) {
    const int flag = CVode(cv.mem(), breaks[ib], cv.vec(), &t, CV_ONE_STEP);
    if (flag < 0)
      throw RuntimeFailure(fmt::format("integrator failed at t = {:.6f} s: {} (continuous mode)", t,
                                       CVodeGetReturnFlagName(flag)));
    for (double t_row;
         !rows_done && (t_row = std::min(static_cast<double>(k_out) * out_dt, T_end)) <= t;) {
      const double* x = cv.y();
      if (t_row < t) {
        CVodeGetDky(cv.mem(), t_row, 0, x_row.get());
        x = N_VGetArrayPointer(x_row.get());
      }
      record(t_row, x);
      ++k_out;
      events_this_row = steps_this_row = 0;
      rows_done = t_row >= T_end - 1e-12;
    }
    // The step budget CV_NORMAL had per row (a case that needs thousands of steps per position
    // period is not integrable in useful time).
    if (++steps_this_row > kMaxStepsPerCall)
      throw RuntimeFailure(fmt::format(
          "integrator failed at t = {:.6f} s: CV_TOO_MUCH_WORK (continuous mode: more than {} "
          "steps within one output period)",
          t, kMaxStepsPerCall));
    if (flag == CV_ROOT_RETURN) {
      int dir[ContinuousModel::kNumRoots];
      CVodeGetRootInfo(cv.mem(), dir);
      const Eigen::Map<const Eigen::VectorXd> xv(cv.y(), nx);
      if (dir[0] != 0) {
        const bool on = plant.in_contact();
        if (!on && dir[0] > 0) plant.set_contact(true, xv.head(np));
        if (on && dir[0] < 0) plant.set_contact(false, xv.head(np));
      }
      for (int j = 0; j < 3; ++j)
        if (dir[1 + j] != 0) {
          model.on_axis_root(j, t, cv.y());
          ++axis_events;
        }
      ++cc.events;
      // Events without end inside one output period (a Zeno bounce or switching of absurd
      // gains) would never reach the next row.
      if (++events_this_row > kMaxEventsPerRow)
        throw RuntimeFailure(fmt::format(
            "integrator stopped at t = {:.6f} s: more than {} contact or switching events within "
            "one output period (continuous mode; gains or stiffness far outside what this loop "
            "can follow)",
            t, kMaxEventsPerRow));
      cv.reinit(t, cc);
      CVodeSetStopTime(cv.mem(), breaks[ib]);
      continue;
    }
    if (t >= breaks[ib] - 1e-12 && ib + 1 < breaks.size()) {
      // f_d jumped: restart and let the axes whose h left zero switch.
      ++ib;
      model.reset_modes(t, cv.y(), h_tol);
      cv.reinit(t, cc);
      CVodeSetStopTime(cv.mem(), breaks[ib]);
    }
  }
  cv.harvest(cc);
  cc.rhs_evals += model.jacobian_rhs_evals();  // CVODE counts only its own difference quotients
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  const CvodeCounters keep = cc;
  summary = metrics(c_in, result.rows);
  summary.cvode = keep;
  summary.switching_events = axis_events;
  summary.torque_saturated_ticks = 0;
  summary.wall_s = wall;
  summary.rtf = c.simulate.duration_s / wall;
  result.summary = summary;
  return result;
}

}  // namespace vsfc
