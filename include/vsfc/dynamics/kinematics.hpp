#pragma once
// Kinematics of a serial chain. Inputs q in rad, q' in rad/s (size model.dof()).
// All functions fill fields of RobotData and return a reference to them; none allocates.
#include "vsfc/dynamics/data.hpp"

namespace vsfc {

using JointIn = Eigen::Ref<const Eigen::VectorXd>;

/// Frames of all bodies and of the tool, in W. Fills data.R, data.p, data.c, data.T_tool.
void forward_kinematics(const RobotModel& model, RobotData& data, const JointIn& q);

/// The rotation vector (axis times angle, rad) of a rotation matrix: the SO(3) error of R_err.
Eigen::Vector3d rotation_vector(const Eigen::Matrix3d& R_err);

/// Link frame L_i (i = 0..n-1, as described by the user's DH table or URDF) in W. Needs a
/// preceding forward_kinematics().
Eigen::Isometry3d link_frame(const RobotModel& model, const RobotData& data, int i);

/// Geometric Jacobian of the tool point: rows (vx vy vz wx wy wz), 6 x n, expressed in W
/// (Frame::kBase) or in the tool frame axes (Frame::kTool). Runs forward_kinematics().
const Mat6N& jacobian(const RobotModel& model, RobotData& data, const JointIn& q,
                      Frame frame = Frame::kBase);

/// J'(q, q') q': the tool point's linear and the tool's angular acceleration at q'' = 0 (m/s^2,
/// rad/s^2), in W or tool axes. Runs forward_kinematics().
const Vec6& jdot_qdot(const RobotModel& model, RobotData& data, const JointIn& q, const JointIn& qd,
                      Frame frame = Frame::kBase);

/// Yoshikawa's manipulability sqrt(det(J J^T)) of a 6 x n Jacobian (m^3 with J in m and rad):
/// |det J| for n = 6; 0 at a singularity.
double manipulability(const Mat6N& J);

}  // namespace vsfc
