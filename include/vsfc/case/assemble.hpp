#pragma once
// The one place where a case document becomes the typed parameters of each module.
#include "vsfc/case/case.hpp"
#include "vsfc/control/controller.hpp"
#include "vsfc/plant/plant.hpp"
#include "vsfc/util/errors.hpp"

namespace vsfc {

/// Builds the robot a case describes; throws InputError naming the key for inconsistencies.
RobotDescription robot_description(const Case& c);

/// Rotation from roll-pitch-yaw about fixed x, y, z axes (URDF convention: Rz(y) Ry(p) Rx(r)).
Eigen::Matrix3d rpy_to_matrix(const Eigen::Vector3d& rpy);

/// Reads and cross-checks the controller parameters of a case (the task frame from the
/// environment's normal). Throws InputError naming the key.
ControllerParams controller_params(const Case& c);

/// The controller's nominal robot: the case's robot with the tool mass at the tool point.
RobotDescription nominal_description(const Case& c);

/// The plant's robot: the nominal description with the case's mismatch applied
/// (payload at the tool point, link mass scale, friction scale; a rigid-sensor tool is a payload).
RobotDescription plant_description(const Case& c);

/// Contact, tool and sensor electronics, and the simulated arm's dynamics options of a case.
PlantParams plant_params(const Case& c);

/// Where the case's keys came from, for modules that name keys in their messages.
KeyOrigins key_origins(const Case& c);

}  // namespace vsfc
