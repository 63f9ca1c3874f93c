#include "vsfc/dynamics/kinematics.hpp"

#include <cmath>

#include "lanes.hpp"
#include "vsfc/dynamics/sincos.hpp"

namespace vsfc {

namespace {

// A x for a 3 x 3 A and a 3-vector x whose nonzero entries are flagged in `nz` (bit k: x[k] != 0):
// the terms with an exact zero are left out, which changes no result but the sign of a zero.
// The full product sums (A0 x0 + A1 x1) + A2 x2 (as Eigen's 3 x 3 product for a column).
inline void mul_masked(const Eigen::Matrix3d& A, const double* x, unsigned nz, double* out) {
  const double* a = A.data();  // column-major
  switch (nz) {
    case 0:
      out[0] = out[1] = out[2] = 0.0;
      return;
    case 1:
      for (int r = 0; r < 3; ++r) out[r] = a[r] * x[0];
      return;
    case 2:
      for (int r = 0; r < 3; ++r) out[r] = a[3 + r] * x[1];
      return;
    case 4:
      for (int r = 0; r < 3; ++r) out[r] = a[6 + r] * x[2];
      return;
    case 3:
      for (int r = 0; r < 3; ++r) out[r] = a[r] * x[0] + a[3 + r] * x[1];
      return;
    case 5:
      for (int r = 0; r < 3; ++r) out[r] = a[r] * x[0] + a[6 + r] * x[2];
      return;
    case 6:
      for (int r = 0; r < 3; ++r) out[r] = a[3 + r] * x[1] + a[6 + r] * x[2];
      return;
    default:
      for (int r = 0; r < 2; ++r) out[r] = (a[r] * x[0] + a[3 + r] * x[1]) + a[6 + r] * x[2];
      out[2] = a[2] * x[0] + (a[5] * x[1] + a[8] * x[2]);
  }
}

using lanes::load2;
using lanes::store2;
using lanes::V2;

}  // namespace

RobotData::RobotData(const RobotModel& model)
    : n(model.dof()), L(MatN::Zero(model.dof(), model.dof())) {
  for (int i = 0; i < kMaxDof; ++i) {
    R[i].setIdentity();
    p[i].setZero();
    c[i].setZero();
    w[i].setZero();
    dw[i].setZero();
    a[i].setZero();
    f[i].setZero();
    m[i].setZero();
    Iw[i].setZero();
    Ic[i].setZero();
    hc[i].setZero();
    mc[i] = 0.0;
  }
  T_tool.setIdentity();
  fk_q.setZero(n);
  tau.setZero(n);
  g.setZero(n);
  tau_f.setZero(n);
  qdd.setZero(n);
  D.setZero(n, n);
  C.setZero(n, n);
  J.setZero(6, n);
  Jdqd.setZero();
  scratch.setZero(n);
}

void forward_kinematics(const RobotModel& model, RobotData& data, const JointIn& q) {
  using Rotation = RobotModel::Body::Rotation;
  const int n = model.dof();
  if (data.fk_valid && data.fk_q == q) return;
  // Frame i from frame i - 1 (W for i = 0): R_i = R_{i-1} R_parent Rz(q_i),
  // p_i = p_{i-1} + R_{i-1} p_parent. Products with the exact zeros and ones of R_parent,
  // p_parent and com_m (RobotModel::Body) are left out.
  // The joints' sin and cos first: independent of each other, they overlap in the pipeline.
  double sq[kMaxDof], cq[kMaxDof];
  sincos_rad(q.data(), sq, cq, n);
  for (int i = 0; i < n; ++i) {
    const RobotModel::Body& b = model.body(i);
    double Rpre[9];  // R_{i-1} R_parent, column-major
    double* pi = data.p[i].data();
    if (i == 0) {
      // R_{-1} = 1, p_{-1} = 0.
      for (int k = 0; k < 9; ++k) Rpre[k] = b.R_parent.data()[k];
      for (int k = 0; k < 3; ++k) pi[k] = b.p_parent[k];
    } else {
      const Eigen::Matrix3d& Rp = data.R[i - 1];
      const double* rp = Rp.data();
      switch (b.r_parent_kind) {
        case Rotation::kIdentity:
          for (int k = 0; k < 9; ++k) Rpre[k] = rp[k];
          break;
        case Rotation::kAboutX: {
          const double c1 = b.R_parent(1, 1), s1 = b.R_parent(2, 1);
          const double c2 = b.R_parent(1, 2), s2 = b.R_parent(2, 2);
          for (int r = 0; r < 3; ++r) Rpre[r] = rp[r];
          const V2 a1 = load2(rp + 3), a2 = load2(rp + 6);
          store2(Rpre + 3, a1 * c1 + a2 * s1);
          store2(Rpre + 6, a1 * c2 + a2 * s2);
          Rpre[5] = rp[5] * c1 + rp[8] * s1;
          Rpre[8] = rp[5] * c2 + rp[8] * s2;
          break;
        }
        default:
          Eigen::Map<Eigen::Matrix3d>(Rpre).noalias() = Rp * b.R_parent;
      }
      double d[3];
      mul_masked(Rp, b.p_parent.data(), b.p_parent_nonzero, d);
      const double* pp = data.p[i - 1].data();
      for (int k = 0; k < 3; ++k) pi[k] = pp[k] + d[k];
    }
    // Right-multiplication by Rz(q) mixes the first two columns only.
    const double c = cq[i], s = sq[i];
    double* ri = data.R[i].data();
    // Rows 0 and 1 two at a time (SSE2 lanes), row 2 alone: the same products and sums.
    const V2 x0 = load2(Rpre), x1 = load2(Rpre + 3);
    store2(ri, x0 * c + x1 * s);
    store2(ri + 3, x0 * -s + x1 * c);
    ri[2] = c * Rpre[2] + s * Rpre[5];
    ri[5] = -s * Rpre[2] + c * Rpre[5];
    for (int r = 0; r < 3; ++r) ri[6 + r] = Rpre[6 + r];
    double d[3];
    mul_masked(data.R[i], b.com_m.data(), b.com_nonzero, d);
    double* ci = data.c[i].data();
    for (int k = 0; k < 3; ++k) ci[k] = pi[k] + d[k];
  }
  const Eigen::Matrix3d& R_last = data.R[n - 1];
  const Eigen::Isometry3d& tl = model.tool_in_last_body();
  data.T_tool.linear() = R_last * tl.linear();
  data.T_tool.translation() = data.p[n - 1] + R_last * tl.translation();
  data.fk_q = q;
  data.fk_valid = true;
  data.iw_valid = false;
  data.j_base_valid = false;
}

Eigen::Vector3d rotation_vector(const Eigen::Matrix3d& R_err) {
  const Eigen::AngleAxisd aa(R_err);
  return aa.axis() * aa.angle();
}

Eigen::Isometry3d link_frame(const RobotModel& model, const RobotData& data, int i) {
  Eigen::Isometry3d B = Eigen::Isometry3d::Identity();
  B.linear() = data.R[i];
  B.translation() = data.p[i];
  return B * model.body(i).B_to_link;
}

const Mat6N& jacobian(const RobotModel& model, RobotData& data, const JointIn& q, Frame frame) {
  forward_kinematics(model, data, q);
  if (frame == Frame::kBase && data.j_base_valid) return data.J;
  const Eigen::Vector3d pt = data.T_tool.translation();
  for (int i = 0; i < model.dof(); ++i) {
    const Eigen::Vector3d z = data.R[i].col(2);
    data.J.block<3, 1>(0, i) = z.cross(pt - data.p[i]);
    data.J.block<3, 1>(3, i) = z;
  }
  if (frame == Frame::kTool) {
    const Eigen::Matrix3d Rt = data.T_tool.linear().transpose();
    for (int i = 0; i < model.dof(); ++i) {
      data.J.block<3, 1>(0, i) = Rt * data.J.block<3, 1>(0, i);
      data.J.block<3, 1>(3, i) = Rt * data.J.block<3, 1>(3, i);
    }
  }
  data.j_base_valid = frame == Frame::kBase;
  return data.J;
}

const Vec6& jdot_qdot(const RobotModel& model, RobotData& data, const JointIn& q, const JointIn& qd,
                      Frame frame) {
  forward_kinematics(model, data, q);
  // Velocity recursion with q'' = 0: acceleration of the joint points, then of the tool point.
  Eigen::Vector3d w = Eigen::Vector3d::Zero(), dw = Eigen::Vector3d::Zero();
  Eigen::Vector3d a = Eigen::Vector3d::Zero(), p_prev = Eigen::Vector3d::Zero();
  for (int i = 0; i < model.dof(); ++i) {
    const Eigen::Vector3d r = data.p[i] - p_prev;
    a += dw.cross(r) + w.cross(w.cross(r));
    const Eigen::Vector3d zq = data.R[i].col(2) * qd[i];
    dw += w.cross(zq);
    w += zq;
    p_prev = data.p[i];
  }
  const Eigen::Vector3d r = data.T_tool.translation() - p_prev;
  a += dw.cross(r) + w.cross(w.cross(r));
  if (frame == Frame::kTool) {
    const Eigen::Matrix3d Rt = data.T_tool.linear().transpose();
    a = Rt * a;
    dw = Rt * dw;
  }
  data.Jdqd << a, dw;
  return data.Jdqd;
}

double manipulability(const Mat6N& J) {
  if (J.cols() == 6) return std::abs(Eigen::Matrix<double, 6, 6>(J).determinant());
  const Eigen::Matrix<double, 6, 6> JJt = J * J.transpose();
  return std::sqrt(std::max(0.0, JJt.determinant()));
}

}  // namespace vsfc
