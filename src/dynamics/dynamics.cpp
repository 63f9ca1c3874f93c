#include "vsfc/dynamics/dynamics.hpp"

#include <cmath>
#include <limits>

#include "lanes.hpp"
#include "vsfc/dynamics/cholesky.hpp"
#include "vsfc/dynamics/fixed_size.hpp"

namespace vsfc {

namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;
using Mat6 = Eigen::Matrix<double, 6, 6>;

// R I_com R^T of every body into data.Iw, once per set of frames. T = R I_com is formed first,
// then only the upper triangle of T R^T, mirrored: the result is exactly symmetric. Rows 0 and 1
// go two at a time (SSE2 lanes), row 2 alone; every entry is the same sum in the same order,
// ((x0 y0 + x1 y1) + x2 y2), as the scalar loops it replaced.
void world_inertias(const RobotModel& model, RobotData& data) {
  if (data.iw_valid) return;
  using lanes::V2;
  for (int i = 0; i < model.dof(); ++i) {
    const double* R = data.R[i].data();  // column-major: R(r, k) = R[r + 3 k]
    const Matrix3d& I = model.body(i).inertia_com;
    const V2 r0 = lanes::load2(R), r1 = lanes::load2(R + 3),
             r2 = lanes::load2(R + 6);  // rows 0-1 of R's columns
    V2 t01[3];                          // rows 0-1 of T's columns
    double t2[3];                       // row 2 of T
    if (model.body(i).inertia_diagonal) {
      // The products with the exact zeros of I left out (changes no result).
      const double d[3] = {I(0, 0), I(1, 1), I(2, 2)};
      t01[0] = r0 * d[0], t01[1] = r1 * d[1], t01[2] = r2 * d[2];
      for (int k = 0; k < 3; ++k) t2[k] = R[2 + 3 * k] * d[k];
    } else {
      for (int k = 0; k < 3; ++k) {
        t01[k] = (r0 * I(0, k) + r1 * I(1, k)) + r2 * I(2, k);
        t2[k] = (R[2] * I(0, k) + R[5] * I(1, k)) + R[8] * I(2, k);
      }
    }
    // W(r, c) = T(r, .) . R(c, .); columns 1 and 2 of the upper triangle take rows 0-1 at once.
    const V2 w1 = (t01[0] * R[1] + t01[1] * R[4]) + t01[2] * R[7];
    const V2 w2 = (t01[0] * R[2] + t01[1] * R[5]) + t01[2] * R[8];
    const double w00 = (t01[0][0] * R[0] + t01[1][0] * R[3]) + t01[2][0] * R[6];
    const double w22 = (t2[0] * R[2] + t2[1] * R[5]) + t2[2] * R[8];
    Matrix3d& W = data.Iw[i];
    W(0, 0) = w00;
    W(0, 1) = W(1, 0) = w1[0];
    W(1, 1) = w1[1];
    W(0, 2) = W(2, 0) = w2[0];
    W(1, 2) = W(2, 1) = w2[1];
    W(2, 2) = w22;
  }
  data.iw_valid = true;
}

// Body-i wrench (force, moment about p_i) required beyond joint i, as the Newton-Euler backward
// pass; forward pass fills data.w, data.dw, data.a (acceleration of p_i) from a base acceleration.
// kMoving: q' may be nonzero (else the joint rates are taken as zero and qd is not read);
// kAccel: q'' is read (else taken as zero). Each body's own wrench (m a_c, and
// I_W w' + w x I_W w + r_c x m a_c) is formed in the forward pass, kept in data.f, data.m, and
// the backward pass only accumulates.
template <bool kMoving, bool kAccel>
void newton_euler(const RobotModel& model, RobotData& data, const double* qd, const double* qdd,
                  const Vector3d& a_base, const Vector3d& f_tip, const Vector3d& m_tip) {
  const int n = model.dof();
  if (kMoving || kAccel) world_inertias(model, data);
  Vector3d w = Vector3d::Zero(), dw = Vector3d::Zero(), a = a_base;
  Vector3d p_prev = Vector3d::Zero();
  for (int i = 0; i < n; ++i) {
    const RobotModel::Body& b = model.body(i);
    const Vector3d& p = data.p[i];
    const Vector3d rc = data.c[i] - p;
    Vector3d ac;
    if (kMoving || kAccel) {
      const Vector3d r = p - p_prev;
      a += dw.cross(r) + w.cross(w.cross(r));
      const Vector3d z = data.R[i].col(2);
      if (kMoving) {
        const Vector3d zq = z * qd[i];
        if (kAccel)
          dw += w.cross(zq) + z * qdd[i];
        else
          dw += w.cross(zq);
        w += zq;
      } else {
        dw += z * qdd[i];
      }
      ac = a + dw.cross(rc) + w.cross(w.cross(rc));
    } else {
      ac = a;  // static: every point accelerates with the base
    }
    data.w[i] = w;
    data.dw[i] = dw;
    data.a[i] = a;
    p_prev = p;
    const Vector3d F = b.mass_kg * ac;
    // Euler's equation with the W-frame inertia I_W = R I_B R^T.
    Vector3d N;
    if (kMoving || kAccel) {
      const Matrix3d& Iw = data.Iw[i];
      if (kMoving)
        N = Iw * dw + w.cross(Iw * w);
      else
        N = Iw * dw;
      data.m[i] = N + rc.cross(F);
    } else {
      data.m[i] = rc.cross(F);
    }
    data.f[i] = F;
  }
  Vector3d f = f_tip;
  Vector3d m = m_tip + (data.T_tool.translation() - data.p[n - 1]).cross(f_tip);
  for (int i = n - 1; i >= 0; --i) {
    if (i < n - 1) m += (data.p[i + 1] - data.p[i]).cross(f);
    f += data.f[i];
    m += data.m[i];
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
  world_inertias(model, data);
  Matrix3d I = Matrix3d::Zero();
  Vector3d h = Vector3d::Zero();
  double mass = 0.0;
  for (int i = n - 1; i >= 0; --i) {
    const double mb = model.body(i).mass_kg;
    const Vector3d& c = data.c[i];
    const Matrix3d& Iw = data.Iw[i];
    // Parallel-axis theorem moves the com inertia to the W origin: + m (|c|^2 1 - c c^T).
    const double c2 = c.squaredNorm();
    for (int r = 0; r < 3; ++r) {
      I(r, r) += Iw(r, r) + mb * (c2 - c[r] * c[r]);
      for (int k = r + 1; k < 3; ++k) {
        const double v = I(r, k) + (Iw(r, k) + mb * -(c[r] * c[k]));
        I(r, k) = v;
        I(k, r) = v;
      }
    }
    h += mb * c;
    mass += mb;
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

// data.tau = z_i . m_i plus the rotor (with kAccel) and friction torques, after newton_euler.
template <bool kAccel>
void joint_torques(const RobotModel& model, RobotData& data, const JointIn& qd, const double* qdd,
                   const DynamicsOptions& opt) {
  for (int i = 0; i < model.dof(); ++i) {
    const RobotModel::Body& b = model.body(i);
    double t = data.R[i].col(2).dot(data.m[i]);
    if (kAccel && opt.rotor_inertia) t += b.rotor_joint_kg_m2 * qdd[i];
    if (opt.friction)
      t += b.viscous_joint * qd[i] +
           coulomb(qd[i], b.coulomb_pos_joint, b.coulomb_neg_joint, opt.coulomb_smoothing_rad_s);
    data.tau[i] = t;
  }
}

// D_ij = S_j . (I^c_i S_i), j <= i, mirrored, from the composite inertias; N > 0 fixes the size
// at compile time (with_fixed_size).
template <int N>
void joint_space_inertia(const RobotModel& model, RobotData& data, const DynamicsOptions& opt) {
  const int n = N > 0 ? N : model.dof();
  // Joint i's spatial axis (z_i, p_i x z_i): angular part, linear part at the W origin, stored
  // by coordinate so that two D_ij (j, j + 1) are formed at once.
  alignas(16) double zc[3][kMaxDof], vc[3][kMaxDof];
  for (int i = 0; i < n; ++i) {
    const Vector3d z = data.R[i].col(2);
    const Vector3d v = data.p[i].cross(z);
    for (int k = 0; k < 3; ++k) {
      zc[k][i] = z[k];
      vc[k][i] = v[k];
    }
  }
  using lanes::load2;
  using lanes::V2;
  double* D = data.D.data();  // column-major, n x n
  for (int i = 0; i < n; ++i) {
    // Spatial force that accelerates the subtree of body i at unit q_i''.
    const Vector3d z(zc[0][i], zc[1][i], zc[2][i]), v(vc[0][i], vc[1][i], vc[2][i]);
    const Vector3d F_ang = data.Ic[i] * z + data.hc[i].cross(v);
    const Vector3d F_lin = data.mc[i] * v - data.hc[i].cross(z);
    // D_ij = z_j . F_ang + v_j . F_lin, each dot summed as Eigen's: (x0 y0 + x1 y1) + x2 y2.
    const V2 a0 = {F_ang[0], F_ang[0]}, a1 = {F_ang[1], F_ang[1]}, a2 = {F_ang[2], F_ang[2]};
    const V2 l0 = {F_lin[0], F_lin[0]}, l1 = {F_lin[1], F_lin[1]}, l2 = {F_lin[2], F_lin[2]};
    int j = 0;
    for (; j + 1 <= i; j += 2) {
      const V2 z0 = load2(&zc[0][j]), z1 = load2(&zc[1][j]), z2 = load2(&zc[2][j]);
      const V2 v0 = load2(&vc[0][j]), v1 = load2(&vc[1][j]), v2 = load2(&vc[2][j]);
      const V2 d = ((z0 * a0 + z1 * a1) + z2 * a2) + ((v0 * l0 + v1 * l1) + v2 * l2);
      lanes::store2(&D[j + n * i], d);
      D[i + n * j] = d[0];
      D[i + n * (j + 1)] = d[1];
    }
    for (; j <= i; ++j) {
      const double Dij = ((zc[0][j] * F_ang[0] + zc[1][j] * F_ang[1]) + zc[2][j] * F_ang[2]) +
                         ((vc[0][j] * F_lin[0] + vc[1][j] * F_lin[1]) + vc[2][j] * F_lin[2]);
      D[i + n * j] = Dij;
      D[j + n * i] = Dij;
    }
    if (opt.rotor_inertia) D[i + n * i] += model.body(i).rotor_joint_kg_m2;
  }
}

}  // namespace

const VecN& rnea(const RobotModel& model, RobotData& data, const JointIn& q, const JointIn& qd,
                 const JointIn& qdd, const DynamicsOptions& opt, const Vec6& wrench,
                 Frame wrench_frame) {
  forward_kinematics(model, data, q);
  Vector3d f_tip, m_tip;
  wrench_to_world(data, wrench, wrench_frame, f_tip, m_tip);
  // Gravity enters as an upward acceleration of the base (Luh, Walker and Paul).
  newton_euler<true, true>(model, data, qd.data(), qdd.data(), -model.gravity(), f_tip, m_tip);
  joint_torques<true>(model, data, qd, qdd.data(), opt);
  return data.tau;
}

const VecN& gravity(const RobotModel& model, RobotData& data, const JointIn& q) {
  forward_kinematics(model, data, q);
  // Static Newton-Euler: only the base acceleration -g acts.
  newton_euler<false, false>(model, data, nullptr, nullptr, -model.gravity(), Vector3d::Zero(),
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
  with_fixed_size(model.dof(), [&](auto N) { joint_space_inertia<N()>(model, data, opt); });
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
  forward_kinematics(model, data, q);
  Vector3d f_tip, m_tip;
  wrench_to_world(data, wrench, wrench_frame, f_tip, m_tip);
  // The bias terms (rnea at q'' = 0) into data.tau.
  newton_euler<true, false>(model, data, qd.data(), nullptr, -model.gravity(), f_tip, m_tip);
  joint_torques<false>(model, data, qd, nullptr, opt);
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
