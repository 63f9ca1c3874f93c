#include "vsfc/control/controller.hpp"

#include <fmt/format.h>

#include <array>
#include <cmath>
#include <utility>

#include "vsfc/dynamics/cholesky.hpp"
#include "vsfc/dynamics/fixed_size.hpp"
#include "vsfc/dynamics/lu6.hpp"
#include "vsfc/util/errors.hpp"

namespace vsfc {

namespace {

double sgn(double x) {
  return x > 0 ? 1.0 : (x < 0 ? -1.0 : 0.0);
}  // sign(0) = 0: no push

}  // namespace

std::string ControllerParams::invalid() const {
  if (!(T_F > 0) || !std::isfinite(T_F)) return fmt::format("T_F = {} s must be > 0", T_F);
  if (divider < 1) return fmt::format("divider = {} must be >= 1", divider);
  if (sample_every < 1) return fmt::format("sample_every = {} must be >= 1", sample_every);
  if (num_segments < 0 || num_segments > static_cast<int>(segments.size()))
    return fmt::format("num_segments = {} must be 0 to {}", num_segments, segments.size());
  if (!analog_filter && !(T_f > 0)) return fmt::format("T_f = {} s must be > 0", T_f);
  for (int j = 0; j < 3; ++j) {
    if (!force_axis[static_cast<size_t>(j)]) continue;
    if (!(T[j] > 0)) return fmt::format("T[{}] = {} s must be > 0", j, T[j]);
    // The laws divide by these: zero would give 0/0 on the surface h = 0.
    if (law == Law::kSat && !(phi[j] > 0))
      return fmt::format("phi[{}] = {} N must be > 0", j, phi[j]);
    if (law == Law::kCont && !(delta[j] > 0))
      return fmt::format("delta[{}] = {} N must be > 0", j, delta[j]);
  }
  if (!(posture_Kp >= 0) || !std::isfinite(posture_Kp))
    return fmt::format("posture_Kp = {} 1/s^2 must be >= 0", posture_Kp);
  if (!(posture_Kv >= 0) || !std::isfinite(posture_Kv))
    return fmt::format("posture_Kv = {} 1/s must be >= 0", posture_Kv);
  if (!posture.allFinite()) return "posture must be finite";
  if (interface == Interface::kJointPosition) {
    // q_d integrates q'_d at T_P: K T_P <= 1 keeps that integration of the IK error monotone.
    for (int j = 0; j < 6; ++j)
      if (!(K_ik[j] >= 0) || !(K_ik[j] * T_P() <= 1.0))
        return fmt::format("K_ik[{}] = {} 1/s must be in [0, 1/T_P = {}] 1/s", j, K_ik[j],
                           1.0 / T_P());
  }
  return "";
}

HybridController::HybridController(const RobotModel& nominal, const ControllerParams& p)
    : model_(nominal), data_(nominal), p_(p), L_(MatN::Zero(nominal.dof(), nominal.dof())) {
  if (const std::string why = p.invalid(); !why.empty())
    throw InputError("invalid controller parameters: " + why);
  const int n = model_.dof();
  // The task is the full tool pose (3 force or position axes, 3 orientations): 6 joints at least.
  if (n < 6)
    throw InputError(fmt::format(
        "robot '{}' has {} joints; the hybrid controller commands the full 6-D tool pose (3 "
        "force/position axes and 3 orientations) and needs at least 6 joints",
        model_.name(), n));
  if (p.posture.size() != 0 && p.posture.size() != n)
    throw InputError(
        fmt::format("invalid controller parameters: posture has {} entries; the "
                    "robot '{}' has {} joints",
                    p.posture.size(), model_.name(), n));
  tau_ = VecN::Zero(n);
  qdd_ = VecN::Zero(n);
  q_post_ = VecN::Zero(n);
  qdd0_ = VecN::Zero(n);
  W_.setZero(6, n);
  q_set_ = VecN::Zero(n);
  qd_set_ = VecN::Zero(n);
  q_next_ = VecN::Zero(n);
}

void HybridController::begin_unload(double ramp_s) {
  Vec3 f_d, f_d_dot;
  const double t = static_cast<double>(tick_) * p_.T_P();
  reference(t, f_d, f_d_dot);
  unload_from_ = f_d;
  unload_ramp_ = ramp_s;
  unload_t0_ = t;
}

void HybridController::reference(double t, Vec3& f_d, Vec3& f_d_dot) const {
  if (t >= unload_t0_) {
    const double r = unload_ramp_ > 0 ? (t - unload_t0_) / unload_ramp_ : 1.0;
    f_d = unload_from_ * std::max(0.0, 1.0 - r);
    f_d_dot = r < 1.0 ? Vec3(-unload_from_ / unload_ramp_) : Vec3::Zero();
    return;
  }
  // Steps enter through f_d alone (f_d' = 0 between samples); ramps through their slope.
  f_d = p_.f_initial;
  f_d_dot.setZero();
  for (int i = 0; i < p_.num_segments; ++i) {
    const auto& s = p_.segments[static_cast<size_t>(i)];
    if (t < s.start) break;
    if (s.ramp > 0 && t < s.start + s.ramp) {
      f_d_dot = (s.force - f_d) / s.ramp;
      f_d = f_d + f_d_dot * (t - s.start);
      break;
    }
    f_d = s.force;
  }
}

void HybridController::reset(const ControllerInput& first) {
  forward_kinematics(model_, data_, first.q);
  p0_ = data_.T_tool.translation();
  R0_ = data_.T_tool.linear();
  q_post_ = p_.posture.size() != 0 ? p_.posture : VecN(first.q);
  f_m_ = p_.R_K.transpose() * (R0_ * first.force_S);
  f_ = f_m_;
  f_prev_sample_ = f_m_;
  w_k_.setZero();
  Xf_k_.setZero();
  z_.setZero();
  st_v_.setZero();
  tick_ = 0;
  unload_t0_ = 1e301;
  force_tick_start_ = 0;
  Xc_.setZero();
  approaching_ = p_.approach;
  V_prev_ = 0;
  snap_ = ControllerSnapshot{};
  q_set_ = first.q;
  q_next_ = first.q;
  qd_set_.setZero();
}

double HybridController::law(int j, double h, double fe, double st_v) const {
  switch (p_.law) {
    case ControllerParams::Law::kSign:
      return p_.u0[j] * sgn(h);
    case ControllerParams::Law::kCont:
      return std::abs(fe) * h / (std::abs(h) + p_.delta[j]);  // eqs. 24, 25
    case ControllerParams::Law::kSat:
      return p_.u0[j] * std::clamp(h / p_.phi[j], -1.0, 1.0);
    case ControllerParams::Law::kSuperTwisting:
      return p_.k1[j] * std::sqrt(std::abs(h)) * sgn(h) + st_v;
  }
  return 0.0;
}

const VecN& HybridController::step(const ControllerInput& in) {
  const long k = tick_;
  const double TP = p_.T_P(), t = static_cast<double>(k) * TP;
  snap_.tick = k;
  snap_.t_s = t;

  // Orientation of the sensor from the nominal model at the measured joints.
  forward_kinematics(model_, data_, in.q);
  const Eigen::Matrix3d R = data_.T_tool.linear();

  // Force measurement: rotate into the task frame, then W_f.
  if (in.force_sample) {
    f_prev_sample_ = f_m_;
    f_m_ = p_.R_K.transpose() * (R * in.force_S);
    if (p_.analog_filter) {
      f_ = f_m_;  // already filtered by the sensor electronics
    } else {
      const double b = std::exp(-TP * p_.sample_every / p_.T_f);
      f_ = b * f_ + (1.0 - b) * f_m_;
    }
  }
  Vec3 f_d, f_d_dot;
  reference(t, f_d, f_d_dot);

  // Force loop.
  // Approach: position-controlled descent along task z until the filtered normal force reaches
  // the threshold; then force control starts where the reference is (X_c), from rest.
  if (approaching_) {
    snap_.approach = true;
    if (k % p_.divider == 0 && f_.z() >= p_.contact_threshold) {
      approaching_ = false;
      Xc_ = Vec3(0, 0, p_.approach_speed * t);
      force_tick_start_ = k;
      w_k_.setZero();
      Xf_k_.setZero();
      z_.setZero();
      V_prev_ = 0;
    } else {
      const Vec3 Xr(0, 0, p_.approach_speed * t), Xr_d(0, 0, p_.approach_speed);
      position_command(in.q, in.qd, Xr, Xr_d, Vec3::Zero(), f_m_);
      snap_.force_tick = false;
      snap_.X_f = Xr;
      return finish_step(f_d);
    }
  }
  snap_.approach = false;
  snap_.force_tick = k % p_.divider == 0;
  if (snap_.force_tick) {
    // Second filter and integrator at t_k from the exact ZOH solution of the last interval.
    const double tau_k = static_cast<double>(k - force_tick_start_) * TP;
    for (int j = 0; j < 3; ++j) {
      const double e = std::exp(-tau_k / p_.T[j]);
      Xf_k_[j] += p_.K_i[j] * (z_[j] * tau_k + p_.T[j] * (w_k_[j] - z_[j]) * (1.0 - e));
      w_k_[j] = z_[j] + (w_k_[j] - z_[j]) * e;
    }
    force_tick_start_ = k;
    double V = 0;
    for (int j = 0; j < 3; ++j) {
      if (!p_.force_axis[static_cast<size_t>(j)]) {
        snap_.h[j] = z_[j] = 0;
        continue;
      }
      // f' from the filter itself (digital: the latest sample drives it); analog: a difference.
      const double fdot = p_.analog_filter ? (f_m_[j] - f_prev_sample_[j]) / (TP * p_.sample_every)
                                           : (f_m_[j] - f_[j]) / p_.T_f;
      const double fe = f_d[j] - f_[j], fe_dot = f_d_dot[j] - fdot;
      const double h = p_.T_s[j] * fe_dot + fe - p_.K_s[j] * w_k_[j];
      snap_.h[j] = h;
      z_[j] = law(j, h, fe, st_v_[j]);
      // The super-twisting integral v' = k2 sign(h), over the force period that starts now.
      if (p_.law == ControllerParams::Law::kSuperTwisting) st_v_[j] += p_.T_F * p_.k2[j] * sgn(h);
      V += 0.5 * h * h;
    }
    snap_.dV = V - V_prev_;
    snap_.V = V;
    V_prev_ = V;
  }

  // Reference of the position loop at this tick (smooth X_r, X_r', X_r'').
  Vec3 Xr = Vec3::Zero(), Xr_d = Vec3::Zero(), Xr_dd = Vec3::Zero();
  const double tau = static_cast<double>(k - force_tick_start_) * TP;
  for (int j = 0; j < 3; ++j) {
    if (!p_.force_axis[static_cast<size_t>(j)]) continue;
    const double e = std::exp(-tau / p_.T[j]);
    const double w = z_[j] + (w_k_[j] - z_[j]) * e;
    Xr[j] = Xf_k_[j] + p_.K_i[j] * (z_[j] * tau + p_.T[j] * (w_k_[j] - z_[j]) * (1.0 - e));
    Xr_d[j] = p_.K_i[j] * w;
    Xr_dd[j] = p_.K_i[j] * (z_[j] - w) / p_.T[j];
    snap_.w[j] = w;
    snap_.X_f[j] = Xr[j];
  }
  Xr += Xc_;

  position_command(in.q, in.qd, Xr, Xr_d, Xr_dd, f_m_);
  return finish_step(f_d);
}

void HybridController::position_command(const VecN& q, const VecN& qd, const Vec3& Xr,
                                        const Vec3& Xr_d, const Vec3& Xr_dd, const Vec3& f_ff_K) {
  if (joint_position())
    position_setpoint(q, Xr, Xr_d, loop_);
  else
    position_torque(q, qd, Xr, Xr_d, Xr_dd, f_ff_K, loop_);
}

namespace {

using Mat6 = Eigen::Matrix<double, 6, 6>;

}  // namespace

bool HybridController::solve_six(const Mat6N& J, const Vec6& r, VecN& x) const {
  const Mat6 J6 = J;
  // One factorisation for the singularity test and the solve.
  Mat6 LU = J6;
  std::array<int, 6> perm;
  const bool dls = std::abs(lu6(LU, perm)) < p_.dls_manipulability;
  if (dls) {
    const double l2 = p_.dls_damping * p_.dls_damping;
    const Mat6 A = J6 * J6.transpose() + l2 * Mat6::Identity();
    x = J6.transpose() * A.ldlt().solve(r);
  } else {
    x = lu6_solve(LU, perm, r);
  }
  return dls;
}

void HybridController::position_setpoint(const VecN& q, const Vec3& Xr, const Vec3& Xr_d,
                                         PositionLoopSignals& out) {
  const Mat6N& J = jacobian(model_, data_, q, Frame::kBase);
  const Eigen::Matrix3d R = data_.T_tool.linear();
  const Vec3 p = data_.T_tool.translation();
  const Eigen::Matrix3d RKt = p_.R_K.transpose();
  // The same task-frame errors as the torque path; the rotation error holds the start pose.
  const Vec3 X = RKt * (p - p0_);
  const Vec3 eR = RKt * rotation_vector(R0_ * R.transpose());
  Vec3 v_lin, v_rot;
  for (int j = 0; j < 3; ++j) {
    v_lin[j] = Xr_d[j] + p_.K_ik[j] * (Xr[j] - X[j]);
    v_rot[j] = p_.K_ik[3 + j] * eR[j];
    out.task_error[j] = Xr[j] - X[j];
    out.task_error[3 + j] = eR[j];
  }
  Vec6 v;
  v.head<3>() = p_.R_K * v_lin;
  v.tail<3>() = p_.R_K * v_rot;
  out.saturated_joints = 0;  // no torque is commanded: the arm's drives saturate on their own
  const int n = model_.dof();
  const double l2 = p_.dls_damping * p_.dls_damping;
  if (n == 6) {
    out.dls = solve_six(J, v, qd_set_);
  } else {
    // The posture task at rate level: the acceleration task K_pn e - K_vn q' at q'' = 0 moves
    // at q' = (K_pn / K_vn) e. Projected through J^+ so the tool rate stays v*.
    const double g = p_.posture_Kv > 0 ? p_.posture_Kp / p_.posture_Kv : 0.0;
    out.posture_error = 0;
    for (int i = 0; i < n; ++i) {
      const double e = q_post_[i] - q[i];
      qdd0_[i] = g * e;  // scratch: the posture rate q'_0, rad/s
      out.posture_error = std::max(out.posture_error, std::abs(e));
    }
    Eigen::Matrix<double, 6, 6> A = J * J.transpose();
    out.dls = std::sqrt(std::max(0.0, A.determinant())) < p_.dls_manipulability;
    if (out.dls) A += l2 * Eigen::Matrix<double, 6, 6>::Identity();
    const Vec6 r = v - J * qdd0_;
    qd_set_ = qdd0_ + J.transpose() * A.ldlt().solve(r);
  }
  q_set_ = q_next_;
  q_next_ = q_set_ + p_.T_P() * qd_set_;
}

const VecN& HybridController::finish_step(const Vec3& f_d) {
  snap_.f_d = f_d;
  snap_.f_m = f_m_;
  snap_.f = f_;
  snap_.z = z_;
  snap_.task_error = loop_.task_error;
  snap_.dls = loop_.dls;
  snap_.saturated_joints = loop_.saturated_joints;
  snap_.posture_error = loop_.posture_error;
  ++tick_;
  return tau_;
}

const VecN& HybridController::position_torque(const VecN& q, const VecN& qd, const Vec3& Xr,
                                              const Vec3& Xr_d, const Vec3& Xr_dd,
                                              const Vec3& f_ff_K, PositionLoopSignals& out) {
  const Mat6N& J = jacobian(model_, data_, q, Frame::kBase);
  const Eigen::Matrix3d R = data_.T_tool.linear();
  const Vec3 p = data_.T_tool.translation();
  const Vec6 v = J * qd;
  const Vec6 jdqd = jdot_qdot(model_, data_, q, qd, Frame::kBase);
  // Resolved acceleration in the task frame (the contact pose is the origin of X).
  const Eigen::Matrix3d RKt = p_.R_K.transpose();
  const Vec3 X = RKt * (p - p0_), Xd = RKt * v.head<3>();
  const Vec3 eR = RKt * rotation_vector(R0_ * R.transpose()), wK = RKt * v.tail<3>();
  Vec6 acc;
  Vec3 a_lin, a_rot;
  for (int j = 0; j < 3; ++j) {
    a_lin[j] = Xr_dd[j] + p_.Kv[j] * (Xr_d[j] - Xd[j]) + p_.Kp[j] * (Xr[j] - X[j]);
    a_rot[j] = -p_.Kv[3 + j] * wK[j] + p_.Kp[3 + j] * eR[j];
    out.task_error[j] = Xr[j] - X[j];
    out.task_error[3 + j] = eR[j];
  }
  acc.head<3>() = p_.R_K * a_lin;
  acc.tail<3>() = p_.R_K * a_rot;
  acc -= jdqd;
  const int n = model_.dof();
  if (n == 6) {
    out.dls = solve_six(J, acc, qdd_);
  } else {
    redundant_acceleration(q, qd, J, acc, out);
  }
  // Computed torque with the nominal model, plus the measured contact force.
  Vec6 wrench = Vec6::Zero();
  if (p_.force_feedforward) wrench.head<3>() = p_.R_K * f_ff_K;
  DynamicsOptions nominal;
  nominal.friction = false;  // friction is a disturbance the loops must reject
  tau_ = rnea(model_, data_, q, qd, qdd_, nominal, wrench, Frame::kBase);
  out.saturated_joints = 0;
  for (int i = 0; i < n; ++i) {
    const double lim = model_.description().joints[static_cast<size_t>(i)].tau_max_N_m;
    if (std::abs(tau_[i]) > lim) {
      tau_[i] = std::copysign(lim, tau_[i]);
      ++out.saturated_joints;
    }
  }
  return tau_;
}

}  // namespace vsfc

namespace vsfc {

namespace {

/// A A^T for a 6 x n A: its lower triangle as sums over A's columns in order, mirrored (the
/// same sums, in the same order, as n outer products of the columns, at 21 of their 36 entries).
/// Eigen's product over a run-time inner size takes its general path, several times slower.
Mat6 row_gram(const Mat6N& A) {
  const int n = static_cast<int>(A.cols());
  return with_fixed_size(n, [&](auto N) {
    const int m = N() > 0 ? N() : n;
    const double* a = A.data();  // column-major, leading dimension 6
    Mat6 G;
#pragma GCC unroll 6
    for (int j = 0; j < 6; ++j) {
#pragma GCC unroll 6
      for (int i = j; i < 6; ++i) {
        double s = 0;
#pragma GCC unroll 8
        for (int k = 0; k < m; ++k) s += a[i + 6 * k] * a[j + 6 * k];
        G(i, j) = G(j, i) = s;
      }
    }
    return G;
  });
}

}  // namespace

void HybridController::redundant_acceleration(const VecN& q, const VecN& qd, const Mat6N& J,
                                              const Vec6& acc, PositionLoopSignals& out) {
  const int n = model_.dof();
  // The posture task, projected into the null space of the tool pose task below.
  out.posture_error = 0;
  for (int i = 0; i < n; ++i) {
    const double e = q_post_[i] - q[i];
    qdd0_[i] = p_.posture_Kp * e - p_.posture_Kv * qd[i];
    out.posture_error = std::max(out.posture_error, std::abs(e));
  }
  // Manipulability sqrt(det(J J^T)) (m^3 like |det J| of a 6-joint arm).
  // J J^T is symmetric positive semi-definite: sqrt(det) is the product of its Cholesky diagonal
  // (0 where the factorisation fails: singular).
  const Mat6 JJt = row_gram(J);
  Mat6 C;
  const double manip = cholesky(JJt, C) ? C.diagonal().prod() : 0.0;
  out.dls = manip < p_.dls_manipulability;
  Vec6 r = acc;  // what the task still needs after the posture acceleration: a - J q''_0
  for (int k = 0; k < n; ++k) r -= J.col(k) * qdd0_[k];
  if (out.dls) {
    // Near a singularity: damped least squares, whose null space is approximately J's.
    const double l2 = p_.dls_damping * p_.dls_damping;
    const Mat6 A = JJt + l2 * Mat6::Identity();
    qdd_ = qdd0_ + J.transpose() * A.ldlt().solve(r);
    return;
  }
  // Dynamically consistent: q'' = q''_0 + D^-1 J^T (J D^-1 J^T)^-1 (a - J' q' - J q''_0), so
  // J q'' = a - J' q' exactly and the posture part D (I - J^# J) q''_0 exerts no force at the
  // tool (in the nominal model).
  DynamicsOptions nominal;
  nominal.friction = false;
  if (!cholesky(crba(model_, data_, q, nominal), L_)) {  // not positive definite: no inverse
    qdd_ = qdd0_ + J.transpose() * JJt.ldlt().solve(r);
    return;
  }
  // With D = L L^T and W = J L^-T (6 x n): J D^-1 J^T = W W^T and D^-1 J^T mu = L^-T (W^T mu),
  // one backward substitution. From W L^T = J, column j of W follows from those before it, each
  // a 6-vector operation. W W^T is positive definite here (J has full rank, D is positive
  // definite), so its Cholesky factor solves for mu.
  for (int j = 0; j < n; ++j) {
    W_.col(j) = J.col(j);
    for (int k = 0; k < j; ++k) W_.col(j) -= L_(j, k) * W_.col(k);
    W_.col(j) /= L_(j, j);
  }
  const Mat6 Lambda_inv = row_gram(W_);
  Vec6 mu = r;
  if (cholesky(Lambda_inv, C))
    cholesky_solve_in_place(C, mu);
  else
    mu = Lambda_inv.ldlt().solve(r);  // rounding on the edge of the manipulability threshold
  VecN x(n);
  for (int j = 0; j < n; ++j) x[j] = W_.col(j).dot(mu);
  cholesky_backward_in_place(L_, x);
  qdd_ = qdd0_ + x;
}

}  // namespace vsfc
