#pragma once
// URDF robots through urdfdom: a serial chain of revolute and continuous joints from a named base
// link to a named tip link. Fixed joints are merged: their links' inertias join the moving body
// they hang on, and fixed joints after the last moving joint become the tool transform. URDF
// <dynamics damping friction> map to joint-side viscous and symmetric Coulomb friction; <limit>
// gives position, speed and effort limits. URDF has no rotor inertia; a case file may add it.
#include <string>

#include "vsfc/model/robot_model.hpp"

namespace vsfc {

/// Parses `path` and extracts the chain base_link -> tip_link. An empty base_link means the
/// URDF's root link; an empty tip_link means its only leaf reachable through moving joints.
/// Throws InputError naming the file and the offending link or joint (prismatic, floating or
/// planar joints, branches with moving joints, unknown links, malformed XML, numbers that are
/// not finite). `tip_option` names where the user sets the tip link, for the messages.
RobotDescription load_urdf(const std::string& path, const std::string& base_link = "",
                           const std::string& tip_link = "",
                           const std::string& tip_option = "robot.tip_link");

}  // namespace vsfc
