// The [robot] section of case files: its keys and how a RobotDescription is built from them.
#include <fmt/format.h>

#include "schema_visitors.hpp"
#include "vsfc/io/case.hpp"

namespace vsfc {

using schema::Num;

template <class V>
void DhJointConfig::visit(V& v) {
  v.number("d_m", d_m, Num{.unit = "m", .help = "DH link offset d"});
  v.number("a_m", a_m, Num{.unit = "m", .help = "DH link length a"});
  v.number("alpha_rad", alpha_rad, Num{.unit = "rad", .help = "DH link twist alpha"});
  v.number("offset_rad", offset_rad,
           Num{.unit = "rad", .help = "joint angle offset: theta = q + offset"});
  v.number("mass_kg", mass_kg, Num{.unit = "kg", .min = 0, .help = "link mass"});
  v.vec3("com_m", com_m, Num{.unit = "m", .help = "centre of mass in the link frame"});
  v.list("inertia_kg_m2", inertia_kg_m2,
         Num{.unit = "kg m^2", .help = "inertia about the com, [Ixx Iyy Izz Ixy Iyz Ixz]"}, 6);
  v.number("rotor_inertia_kg_m2", rotor_inertia_kg_m2,
           Num{.unit = "kg m^2", .min = 0, .help = "motor rotor inertia Jm (motor side)"});
  v.number("gear_ratio", gear_ratio,
           Num{.unit = "1", .help = "motor turns per joint turn G (non-zero; sign = direction)"});
  v.number("viscous_motor_N_m_s_per_rad", viscous_motor_N_m_s_per_rad,
           Num{.unit = "N m s/rad", .min = 0, .help = "viscous friction B, motor side"});
  v.number("coulomb_pos_motor_N_m", coulomb_pos_motor_N_m,
           Num{.unit = "N m", .min = 0, .help = "Coulomb friction Tc+ for q' > 0, motor side"});
  v.number("coulomb_neg_motor_N_m", coulomb_neg_motor_N_m,
           Num{.unit = "N m", .max = 0, .help = "Coulomb friction Tc- for q' < 0, motor side"});
  v.number("q_min_rad", q_min_rad,
           Num{.unit = "rad", .allow_inf = true, .help = "lower joint limit"});
  v.number("q_max_rad", q_max_rad,
           Num{.unit = "rad", .allow_inf = true, .help = "upper joint limit"});
  v.number("qd_max_rad_s", qd_max_rad_s,
           Num{.unit = "rad/s",
               .min = 0,
               .min_open = true,
               .allow_inf = true,
               .help = "joint speed limit"});
  v.number("tau_max_N_m", tau_max_N_m,
           Num{.unit = "N m",
               .min = 0,
               .min_open = true,
               .allow_inf = true,
               .help = "joint torque limit"});
}

template <class V>
void LockedJointConfig::visit(V& v) {
  v.text("name", name, "URDF joint to hold still (revolute, continuous or prismatic)");
  v.number(
      "value", value,
      Num{.unit = "rad or m", .help = "its position (required): rad if it turns, m if it slides"});
}

template <class V>
void RobotConfig::visit(V& v) {
  v.choice("model", model, {"puma560", "puma260", "dh", "urdf"},
           "built-in arm, a DH table ([[robot.joint]]) or a URDF file");
  v.text("urdf", urdf, "URDF file, relative to the case file (model = \"urdf\")");
  v.text("base_link", base_link, "URDF base link (empty: the root link)");
  v.text("tip_link", tip_link, "URDF tip link (empty: the single leaf)");
  v.table_array("locked_joints", locked_joints,
                "URDF joints held at a position, one entry per joint (model = \"urdf\"): fixed "
                "there, their links' masses kept");
  v.choice("dh_convention", dh_convention, {"standard", "modified"},
           "DH convention of [[robot.joint]] (model = \"dh\")");
  v.vec3("gravity_m_s2", gravity_m_s2, Num{.unit = "m/s^2", .help = "gravity in the base frame"});
  v.vec3("base_xyz_m", base_xyz_m,
         Num{.unit = "m", .help = "position of the chain's first frame in the base frame"});
  v.vec3("base_rpy_rad", base_rpy_rad,
         Num{.unit = "rad", .help = "orientation of that frame, roll-pitch-yaw (fixed x, y, z)"});
  v.vec3("tool_xyz_m", tool_xyz_m, Num{.unit = "m", .help = "tool point in the last link frame"});
  v.vec3(
      "tool_rpy_rad", tool_rpy_rad,
      Num{.unit = "rad", .help = "tool frame orientation in the last link frame, roll-pitch-yaw"});
  v.list("tau_max_N_m", tau_max_N_m,
         Num{.unit = "N m",
             .min = 0,
             .min_open = true,
             .allow_inf = true,
             .help = "per-joint torque limits; empty keeps the model's"});
  v.list("qd_max_rad_s", qd_max_rad_s,
         Num{.unit = "rad/s",
             .min = 0,
             .min_open = true,
             .allow_inf = true,
             .help = "per-joint speed limits; empty keeps the model's"});
  v.list("q_min_rad", q_min_rad,
         Num{.unit = "rad",
             .allow_inf = true,
             .help = "per-joint lower position limits (e.g. a narrower safe range); empty keeps "
                     "the model's"});
  v.list("q_max_rad", q_max_rad,
         Num{.unit = "rad",
             .allow_inf = true,
             .help = "per-joint upper position limits; empty keeps the model's"});
  v.list("rotor_inertia_kg_m2", rotor_inertia_kg_m2,
         Num{.unit = "kg m^2",
             .min = 0,
             .help = "per-joint rotor inertia Jm; empty keeps the model's"});
  v.list("gear_ratio", gear_ratio,
         Num{.unit = "1", .help = "per-joint gear ratio G; empty keeps the model's"});
  v.table_array("joint", joint, "DH table, one entry per joint, base to tip (model = \"dh\")");
  v.choice("interface", interface, {"torque", "joint_position"},
           "what the arm's controller takes: joint torques, or joint set-points (q_d, q_d') that "
           "its own servo tracks (industrial arms: UR, KUKA RSI, ABB EGM); simulate, verify and "
           "run all use it");
  v.number("servo_bandwidth_hz", servo_bandwidth_hz,
           Num{.unit = "Hz",
               .min = 0,
               .max = 1000,
               .min_open = true,
               .help = "interface = \"joint_position\": the arm's joint servo bandwidth w / 2 pi"});
  v.number("servo_damping", servo_damping,
           Num{.unit = "1",
               .min = 0,
               .max = 10,
               .min_open = true,
               .help = "interface = \"joint_position\": the servo's damping ratio zeta"});
  v.number("servo_delay_s", servo_delay_s,
           Num{.unit = "s",
               .min = 0,
               .max = 1,
               .help = "interface = \"joint_position\": set-point delay, a whole multiple of "
                       "controller.position_period_s"});
}

VSFC_SCHEMA_INSTANTIATE(RobotConfig)

}  // namespace vsfc
