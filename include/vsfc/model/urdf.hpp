#pragma once
// URDF robots through urdfdom: a serial chain of revolute and continuous joints from a named base
// link to a named tip link. Fixed joints are merged: their links' inertias join the moving body
// they hang on, and fixed joints after the last moving joint become the tool transform. A locked
// joint (UrdfOptions::locked) is a fixed joint at the given position, so a gripper's fingers or a
// prismatic joint can be held still and their masses kept. URDF <dynamics damping friction> map to
// joint-side viscous and symmetric Coulomb friction; <limit> gives position, speed and effort
// limits. URDF has no rotor inertia; a case file may add it.
#include <string>
#include <vector>

#include "vsfc/model/robot_model.hpp"
#include "vsfc/util/errors.hpp"

namespace vsfc {

/// A URDF joint held at one position: it becomes a fixed joint there.
struct LockedJoint {
  std::string name;
  double value = 0.0;  ///< rad (revolute, continuous) or m (prismatic)
  /// What a message about this lock puts before " = ...": where the user gave the name and the
  /// value, e.g. "cases/x.toml:9: robot.locked_joints[1].name" or "--lock name".
  std::string name_label, value_label;
};

struct UrdfOptions {
  std::string base_link;  ///< empty: the URDF's root link
  std::string tip_link;   ///< empty: the only leaf below the base
  std::vector<LockedJoint> locked;
  std::string tip_option = "robot.tip_link";        ///< where the user sets the tip, for messages
  std::string lock_option = "robot.locked_joints";  ///< where the user locks a joint, for messages
};

/// An error about one LockedJoint. Its message starts with that lock's label (file and line), so
/// a caller passes it on as it is.
class LockedJointError : public InputError {
 public:
  using InputError::InputError;
};

/// Parses `path` and extracts the chain base_link -> tip_link. Every link that moves with the chain
/// is in the model: links hung on a body through fixed or locked joints (side branches and links
/// below the tip alike) join that body's mass. A revolute, continuous or prismatic joint that hangs
/// off the chain and is not locked is refused, naming the joint and lock_option: dropping it would
/// drop its links' masses, and merging it at an assumed position would hide a choice. Links hung
/// on the base before the first moving joint do not move and are not part of the description.
/// Throws LockedJointError for a lock whose joint is unknown, not lockable, locked twice or given
/// a value outside its limits; InputError naming the file and the offending link or joint for the
/// rest (prismatic, floating or planar joints on the chain, moving side branches, unknown links,
/// malformed XML, numbers that are not finite).
RobotDescription load_urdf(const std::string& path, const UrdfOptions& options);

/// The same with base and tip only, nothing locked.
RobotDescription load_urdf(const std::string& path, const std::string& base_link = "",
                           const std::string& tip_link = "",
                           const std::string& tip_option = "robot.tip_link");

}  // namespace vsfc
