#include "vsfc/dynamics/kinematics.hpp"

#include <cmath>

namespace vsfc {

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
  const int n = model.dof();
  if (data.fk_valid && data.fk_q == q) return;
  Eigen::Matrix3d R_prev = Eigen::Matrix3d::Identity();
  Eigen::Vector3d p_prev = Eigen::Vector3d::Zero();
  for (int i = 0; i < n; ++i) {
    const RobotModel::Body& b = model.body(i);
    const Eigen::Matrix3d Rpre = R_prev * b.R_parent;
    data.p[i] = p_prev + R_prev * b.p_parent;
    // Right-multiplication by Rz(q) mixes the first two columns only.
    const double cq = std::cos(q[i]), sq = std::sin(q[i]);
    Eigen::Matrix3d& Ri = data.R[i];
    Ri.col(0) = cq * Rpre.col(0) + sq * Rpre.col(1);
    Ri.col(1) = -sq * Rpre.col(0) + cq * Rpre.col(1);
    Ri.col(2) = Rpre.col(2);
    data.c[i] = data.p[i] + Ri * b.com_m;
    R_prev = Ri;
    p_prev = data.p[i];
  }
  const Eigen::Isometry3d& tl = model.tool_in_last_body();
  data.T_tool.linear() = R_prev * tl.linear();
  data.T_tool.translation() = p_prev + R_prev * tl.translation();
  data.fk_q = q;
  data.fk_valid = true;
  data.iw_valid = false;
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
