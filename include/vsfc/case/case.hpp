#pragma once
// The case document: one experiment as plain structs, units in the key names. No parser here:
// io/ reads and writes it (TOML, with the schema each struct lists in visit()), and
// case/assemble.hpp turns it into the typed parameters of each module.
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "vsfc/case/optimization.hpp"
#include "vsfc/case/run.hpp"
#include "vsfc/case/simulation.hpp"
#include "vsfc/case/verification.hpp"
#include "vsfc/model/robot_model.hpp"

namespace vsfc {

/// One joint of a DH table given in a case file (robot.model = "dh").
struct DhJointConfig {
  double d_m = 0.0, a_m = 0.0, alpha_rad = 0.0, offset_rad = 0.0;
  double mass_kg = 0.0;
  Eigen::Vector3d com_m = Eigen::Vector3d::Zero();
  std::vector<double> inertia_kg_m2 = {0, 0, 0, 0, 0, 0};  ///< [Ixx Iyy Izz Ixy Iyz Ixz]
  double rotor_inertia_kg_m2 = 0.0, gear_ratio = 1.0;
  double viscous_motor_N_m_s_per_rad = 0.0;
  double coulomb_pos_motor_N_m = 0.0, coulomb_neg_motor_N_m = 0.0;
  double q_min_rad = -kInf, q_max_rad = kInf, qd_max_rad_s = kInf, tau_max_N_m = kInf;

  template <class V>
  void visit(V& v);
  bool operator==(const DhJointConfig&) const = default;
};

/// One [[robot.locked_joints]] entry: a URDF joint held at a position (robot.model = "urdf").
struct LockedJointConfig {
  std::string name;
  double value = 0.0;  ///< rad (revolute, continuous) or m (prismatic)

  template <class V>
  void visit(V& v);
  bool operator==(const LockedJointConfig&) const = default;
};

/// [robot]: which arm, where it stands, what it carries as fixed tool.
struct RobotConfig {
  std::string model = "puma560";
  std::string urdf;
  std::string base_link, tip_link;
  std::vector<LockedJointConfig> locked_joints;
  std::string dh_convention = "standard";
  Eigen::Vector3d gravity_m_s2{0.0, 0.0, -9.81};
  Eigen::Vector3d base_xyz_m = Eigen::Vector3d::Zero(), base_rpy_rad = Eigen::Vector3d::Zero();
  Eigen::Vector3d tool_xyz_m = Eigen::Vector3d::Zero(), tool_rpy_rad = Eigen::Vector3d::Zero();
  std::vector<double> tau_max_N_m, qd_max_rad_s, q_min_rad, q_max_rad, rotor_inertia_kg_m2,
      gear_ratio;
  std::vector<DhJointConfig> joint;
  // What the arm's own controller accepts (docs/theory.md, "Force control through a position
  // interface"): joint torques, or joint set-points tracked by its servo, modelled as a
  // second-order loop of bandwidth servo_bandwidth_hz (Hz), damping ratio servo_damping (1) and a
  // set-point delay servo_delay_s (s, a whole number of position periods).
  std::string interface = "torque";  ///< torque | joint_position
  double servo_bandwidth_hz = 10.0;
  double servo_damping = 1.0;
  double servo_delay_s = 0.0;

  template <class V>
  void visit(V& v);
  bool operator==(const RobotConfig&) const = default;
};

/// A whole case. `file` is the path it was read from ("" for built-in defaults).
struct Case {
  std::string file;
  RobotConfig robot;
  EnvironmentConfig environment;
  ToolConfig tool;
  PlantConfig plant;
  MeasurementConfig measurement;
  ControllerConfig controller;
  ReferenceConfig reference;
  SimulateConfig simulate;
  SpecConfig spec;
  VerifyConfig verify;
  ExpectConfig expect;
  OptimizeConfig optimize;
  RunConfig run;
  std::map<std::string, std::string> provenance;  ///< key -> "file:line" or "--set"

  /// The robot that `robot` describes, built once when the case is read, so that a URDF is read
  /// once (a FIFO, or a file that changes meanwhile, is not read again by each module). The
  /// assembly uses it only while `file` and `robot` are still what it was built from.
  struct BuiltRobot {
    std::string file;
    RobotConfig config;
    RobotDescription description;
  };
  std::shared_ptr<const BuiltRobot> built_robot;

  template <class V>
  void visit(V& v) {
    v.table("robot", robot, "The arm: built-in model, DH table or URDF; base, tool, gravity");
    v.table("environment", environment, "The contact plane and its contact laws");
    v.table("tool", tool, "The tool below the wrist force sensor, rigid or compliant sensor");
    v.table("plant", plant, "Where the simulated arm differs from the controller's model");
    v.table("measurement", measurement, "The force measurement chain, in the order applied");
    v.table("controller", controller, "The hybrid position/force controller");
    v.table("reference", reference, "The desired force profile, task frame");
    v.table("simulate", simulate, "Integration and output");
    v.table("spec", spec,
            "What settled and passing mean: deadline, band, overshoot, steady error "
            "and ripple, contact, torque saturation");
    v.table("verify", verify, "The box of environments and uncertainties that vsfc verify sweeps");
    v.table("expect", expect, "What vsfc check asserts about this case");
    v.table("optimize", optimize,
            "What vsfc optimize tunes, over which scenarios, within which limits");
    v.table("run", run, "Limits, watchdogs and the stop sequence of vsfc run and vsfc plant");
  }
  /// "file:line" (or "--set", or "default") for a dotted key, for error messages.
  std::string where(const std::string& key) const;
};

}  // namespace vsfc
