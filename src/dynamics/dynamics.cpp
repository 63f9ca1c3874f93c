#include "vsfc/dynamics/dynamics.hpp"

#include <cmath>
#include <limits>

#include "vsfc/dynamics/cholesky.hpp"

namespace vsfc {

namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;
using Mat6 = Eigen::Matrix<double, 6, 6>;

// Body-i wrench (force, moment about p_i) required beyond joint i, as the Newton-Euler backward
// pass; forward pass fills data.w, data.dw, data.a (acceleration of p_i) from a base acceleration.
void newton_euler(const RobotModel& model, RobotData& data, const JointIn& qd, const JointIn& qdd,
                  const Vector3d& a_base, const Vector3d& f_tip, const Vector3d& m_tip) {
  const int n = model.dof();
  Vector3d w = Vector3d::Zero(), dw = Vector3d::Zero(), a = a_base;
  Vector3d p_prev = Vector3d::Zero();
  for (int i = 0; i < n; ++i) {
    const Vector3d r = data.p[i] - p_prev;
    a += dw.cross(r) + w.cross(w.cross(r));
    const Vector3d z = data.R[i].col(2);
    const Vector3d zq = z * qd[i];
    dw += w.cross(zq) + z * qdd[i];
    w += zq;
    data.w[i] = w;
    data.dw[i] = dw;
    data.a[i] = a;
    p_prev = data.p[i];
  }
  Vector3d f = f_tip;
  Vector3d m = m_tip + (data.T_tool.translation() - data.p[n - 1]).cross(f_tip);
  for (int i = n - 1; i >= 0; --i) {
    const RobotModel::Body& b = model.body(i);
    const Matrix3d& R = data.R[i];
    const Vector3d rc = data.c[i] - data.p[i];
    const Vector3d wi = data.w[i], dwi = data.dw[i];
    const Vector3d ac = data.a[i] + dwi.cross(rc) + wi.cross(wi.cross(rc));
    const Vector3d F = b.mass_kg * ac;
    // Euler's equation with the body-frame inertia: I_W x = R I_B R^T x.
    const Vector3d Iw = R * (b.inertia_com * (R.transpose() * wi));
    const Vector3d N = R * (b.inertia_com * (R.transpose() * dwi)) + wi.cross(Iw);
    if (i < n - 1) m += (data.p[i + 1] - data.p[i]).cross(f);
    f += F;
    m += N + rc.cross(F);
    data.f[i] = f;
    data.m[i] = m;
  }
}

void wrench_to_world(const RobotData& data, const Vec6& wrench, Frame frame, Vector3d& f,
                     Vector3d& m) {
  f = wrench.head<3>();
  m = wrench.tail<3>();
  if (frame == Frame::kTool) {
    f = data.T_tool.linear() * f;
    m = data.T_tool.linear() * m;
  }
}

double coulomb(double qd, double pos, double neg, double smoothing) {
  if (smoothing > 0) return std::tanh(qd / smoothing) * (qd >= 0 ? pos : -neg);
  if (qd > 0) return pos;
  if (qd < 0) return neg;
  return 0.0;
}

Matrix3d skew(const Vector3d& v) {
  Matrix3d S;
  S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return S;
}

// Spatial cross product for motion vectors (angular; linear at the W origin).
Mat6 crm(const Vec6& s) {
  Mat6 X = Mat6::Zero();
  X.topLeftCorner<3, 3>() = skew(s.head<3>());
  X.bottomLeftCorner<3, 3>() = skew(s.tail<3>());
  X.bottomRightCorner<3, 3>() = skew(s.head<3>());
  return X;
}

// Composite inertias (mass, first moment, rotational inertia about the W origin) of the
// subtrees rooted at each body. Needs forward_kinematics().
void composite_inertias(const RobotModel& model, RobotData& data) {
  const int n = model.dof();
  Matrix3d I = Matrix3d::Zero();
  Vector3d h = Vector3d::Zero();
  double mass = 0.0;
  for (int i = n - 1; i >= 0; --i) {
    const RobotModel::Body& b = model.body(i);
    const Matrix3d& R = data.R[i];
    const Vector3d& c = data.c[i];
    // Parallel-axis theorem moves the com inertia to the W origin.
    I += R * b.inertia_com * R.transpose() + parallel_axis(b.mass_kg, c);
    h += b.mass_kg * c;
    mass += b.mass_kg;
    data.Ic[i] = I;
    data.hc[i] = h;
    data.mc[i] = mass;
  }
}

Mat6 spatial_composite(const RobotData& data, int i) {
  Mat6 X;
  const Matrix3d H = skew(data.hc[i]);
  X << data.Ic[i], H, -H, data.mc[i] * Matrix3d::Identity();
  return X;
}

Vec6 joint_axis(const RobotData& data, int i) {
  Vec6 s;
  const Vector3d z = data.R[i].col(2);
  s << z, data.p[i].cross(z);
  return s;
}

}  // namespace

const VecN& rnea(const RobotModel& model, RobotData& data, const JointIn& q, const JointIn& qd,
                 const JointIn& qdd, const DynamicsOptions& opt, const Vec6& wrench,
                 Frame wrench_frame) {
  forward_kinematics(model, data, q);
  Vector3d f_tip, m_tip;
  wrench_to_world(data, wrench, wrench_frame, f_tip, m_tip);
  // Gravity enters as an upward acceleration of the base (Luh, Walker and Paul).
  newton_euler(model, data, qd, qdd, -model.gravity(), f_tip, m_tip);
  for (int i = 0; i < model.dof(); ++i) {
    const RobotModel::Body& b = model.body(i);
    double t = data.R[i].col(2).dot(data.m[i]);
    if (opt.rotor_inertia) t += b.rotor_joint_kg_m2 * qdd[i];
    if (opt.friction)
      t += b.viscous_joint * qd[i] +
           coulomb(qd[i], b.coulomb_pos_joint, b.coulomb_neg_joint, opt.coulomb_smoothing_rad_s);
    data.tau[i] = t;
  }
  return data.tau;
}

const VecN& gravity(const RobotModel& model, RobotData& data, const JointIn& q) {
  forward_kinematics(model, data, q);
  // Static Newton-Euler: only the base acceleration -g acts.
  data.scratch.setZero(model.dof());
  newton_euler(model, data, data.scratch, data.scratch, -model.gravity(), Vector3d::Zero(),
               Vector3d::Zero());
  for (int i = 0; i < model.dof(); ++i) data.g[i] = data.R[i].col(2).dot(data.m[i]);
  return data.g;
}

const VecN& friction(const RobotModel& model, RobotData& data, const JointIn& qd,
                     const DynamicsOptions& opt) {
  for (int i = 0; i < model.dof(); ++i) {
    const RobotModel::Body& b = model.body(i);
    data.tau_f[i] = opt.friction ? b.viscous_joint * qd[i] + coulomb(qd[i], b.coulomb_pos_joint,
                                                                     b.coulomb_neg_joint,
                                                                     opt.coulomb_smoothing_rad_s)
                                 : 0.0;
  }
  return data.tau_f;
}

const MatN& crba(const RobotModel& model, RobotData& data, const JointIn& q,
                 const DynamicsOptions& opt) {
  forward_kinematics(model, data, q);
  composite_inertias(model, data);
  const int n = model.dof();
  for (int i = 0; i < n; ++i) {
    // Spatial force that accelerates the subtree of body i at unit q_i''.
    const Vector3d z = data.R[i].col(2);
    const Vector3d v = data.p[i].cross(z);
    const Vector3d F_ang = data.Ic[i] * z + data.hc[i].cross(v);
    const Vector3d F_lin = data.mc[i] * v - data.hc[i].cross(z);
    for (int j = 0; j <= i; ++j) {
      const Vector3d zj = data.R[j].col(2);
      const double Dij = zj.dot(F_ang) + data.p[j].cross(zj).dot(F_lin);
      data.D(i, j) = Dij;
      data.D(j, i) = Dij;
    }
    if (opt.rotor_inertia) data.D(i, i) += model.body(i).rotor_joint_kg_m2;
  }
  return data.D;
}

const MatN& coriolis_matrix(const RobotModel& model, RobotData& data, const JointIn& q,
                            const JointIn& qd) {
  forward_kinematics(model, data, q);
  composite_inertias(model, data);
  const int n = model.dof();
  // With world-frame joint axes S_i and composite inertias Ic_l, D_ij = S_i^T Ic_max(i,j) S_j.
  // Turning joint k moves S_i (i > k) as dS_i = S_k x S_i and the bodies beyond k as
  // dI = S_k x* I - I S_k x, which gives dD/dq_k in closed form; C follows from the
  // Christoffel symbols.
  std::array<Vec6, kMaxDof> S;
  std::array<Mat6, kMaxDof> Icomp, Xk;
  for (int i = 0; i < n; ++i) {
    S[i] = joint_axis(data, i);
    Icomp[i] = spatial_composite(data, i);
    Xk[i] = crm(S[i]);
  }
  auto dD = [&](int k, int i, int j) {
    const int l = std::max(i, j), mm = std::max(l, k);
    const Mat6& Il = Icomp[l];
    const Mat6& Im = Icomp[mm];
    double v = S[i].dot((-Xk[k].transpose() * Im - Im * Xk[k]) * S[j]);
    if (k < i) v += (Xk[k] * S[i]).dot(Il * S[j]);
    if (k < j) v += S[i].dot(Il * (Xk[k] * S[j]));
    return v;
  };
  data.C.setZero(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      double cij = 0.0;
      for (int k = 0; k < n; ++k) cij += 0.5 * (dD(k, i, j) + dD(j, i, k) - dD(i, j, k)) * qd[k];
      data.C(i, j) = cij;
    }
  return data.C;
}

bool forward_dynamics(const RobotModel& model, RobotData& data, const JointIn& q, const JointIn& qd,
                      const JointIn& tau, const DynamicsOptions& opt, const Vec6& wrench,
                      Frame wrench_frame) {
  const int n = model.dof();
  data.qdd.setZero(n);
  rnea(model, data, q, qd, data.qdd, opt, wrench, wrench_frame);  // bias terms at q'' = 0
  data.scratch = tau - data.tau;
  crba(model, data, q, opt);
  if (!cholesky(data.D, data.L)) {
    data.qdd.setConstant(n, std::numeric_limits<double>::quiet_NaN());
    return false;
  }
  data.qdd = data.scratch;
  cholesky_solve_in_place(data.L, data.qdd);
  return true;
}

}  // namespace vsfc
