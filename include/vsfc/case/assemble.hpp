#pragma once
// The one place where a case document becomes the typed parameters of each module.
#include <string>

#include "vsfc/case/case.hpp"
#include "vsfc/control/controller.hpp"
#include "vsfc/plant/plant.hpp"
#include "vsfc/plant/sensor_chain.hpp"
#include "vsfc/util/errors.hpp"

namespace vsfc {

/// The robot a case describes: the one built when the case was read (Case::built_robot) while
/// it still matches, else built now. Throws InputError naming the key for inconsistencies.
RobotDescription robot_description(const Case& c);
/// Builds it from the [robot] section (reads a URDF file), ignoring Case::built_robot.
RobotDescription build_robot_description(const Case& c);

/// Rotation from roll-pitch-yaw about fixed x, y, z axes (URDF convention: Rz(y) Ry(p) Rx(r)).
Eigen::Matrix3d rpy_to_matrix(const Eigen::Vector3d& rpy);

/// Reads and cross-checks the controller parameters of a case (the task frame from the
/// environment's normal). Throws InputError naming the key.
ControllerParams controller_params(const Case& c);

/// The seed of the start-pose solve (rad, one per joint of `robot`): simulate.q_guess_rad, or
/// when it is empty the robot's default (the PUMA's qn; else each joint's mid-range, 0 where a
/// joint is unlimited). Throws InputError naming the key for a wrong length or a NaN.
VecN start_seed(const Case& c, const RobotDescription& robot);

/// The controller's nominal robot: the case's robot with the tool mass at the tool point.
RobotDescription nominal_description(const Case& c);

/// The plant's robot: the nominal description with the case's mismatch applied
/// (payload at the tool point, link mass scale, friction scale; a rigid-sensor tool is a payload).
RobotDescription plant_description(const Case& c);

/// Contact, tool and sensor electronics, and the simulated arm's dynamics options of a case.
PlantParams plant_params(const Case& c);
/// robot.interface = "joint_position": the arm's joint servo (bandwidth, damping, delay as a
/// whole number of position periods, checked naming robot.servo_delay_s); disabled otherwise.
JointServoParams joint_servo_params(const Case& c);
/// The joint servo's own model of the arm: plant_description(c) without the payload (the arm's
/// controller knows its links, rotors and configured tool, not what the tool carries).
RobotDescription servo_description(const Case& c);

/// Bounds of the counts derived from case values (ticks, rows, delay samples): beyond them a
/// run would take hours or memory without bound, so they are input errors (exit 2).
inline constexpr long kMaxTicks = 100'000'000;       ///< position ticks of one simulation
inline constexpr long kMaxRows = 2'500'000;          ///< trajectory rows kept in memory (~1.7 GB)
inline constexpr long kMaxDelaySamples = 100'000;    ///< sensor delay, in sensor samples
inline constexpr long kMaxServoDelayTicks = 10'000;  ///< joint servo set-point delay, ticks

/// value / period as a whole count in [min_count, max_count]; throws InputError naming `key`
/// (its file and line), the value and the allowed range otherwise (not finite, out of range,
/// or not a whole multiple within 1e-9). `of` names the period in the message.
long whole_multiple(double value, double period, const std::string& key, const Case& c,
                    const char* of, long min_count, long max_count);

/// Position ticks of simulate.duration_s at period TP, checked against kMaxTicks and (with one
/// row every `out_every` ticks) kMaxRows.
long simulated_ticks(const Case& c, double TP, long out_every);

/// The force sensor's sampling chain of a case: bias, noise, quantisation, range, and the delay
/// as a whole number of sensor samples of `sample_period_s` (checked: whole_multiple).
SensorChainParams sensor_chain_params(const Case& c, double sample_period_s);

/// Where the case's keys came from, for modules that name keys in their messages.
KeyOrigins key_origins(const Case& c);

}  // namespace vsfc
