#pragma once
// The one place where a case document becomes the typed parameters of each module.
#include "vsfc/case/case.hpp"

namespace vsfc {

/// Builds the robot a case describes; throws InputError naming the key for inconsistencies.
RobotDescription robot_description(const Case& c);

/// Rotation from roll-pitch-yaw about fixed x, y, z axes (URDF convention: Rz(y) Ry(p) Rx(r)).
Eigen::Matrix3d rpy_to_matrix(const Eigen::Vector3d& rpy);

}  // namespace vsfc
