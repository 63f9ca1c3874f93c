// The [robot] section of case files: its keys and how a RobotDescription is built from them.
#include <fmt/format.h>

#include "vsfc/io/case.hpp"
#include "vsfc/model/builtin.hpp"
#include "vsfc/model/urdf.hpp"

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
void RobotConfig::visit(V& v) {
  v.choice("model", model, {"puma560", "puma260", "dh", "urdf"},
           "built-in arm, a DH table ([[robot.joint]]) or a URDF file");
  v.text("urdf", urdf, "URDF file, relative to the case file (model = \"urdf\")");
  v.text("base_link", base_link, "URDF base link (empty: the root link)");
  v.text("tip_link", tip_link, "URDF tip link (empty: the single leaf)");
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
  v.list("rotor_inertia_kg_m2", rotor_inertia_kg_m2,
         Num{.unit = "kg m^2",
             .min = 0,
             .help = "per-joint rotor inertia Jm; empty keeps the model's"});
  v.list("gear_ratio", gear_ratio,
         Num{.unit = "1", .help = "per-joint gear ratio G; empty keeps the model's"});
  v.table_array("joint", joint, "DH table, one entry per joint, base to tip (model = \"dh\")");
}

VSFC_SCHEMA_INSTANTIATE(RobotConfig)

Eigen::Matrix3d rpy_to_matrix(const Eigen::Vector3d& rpy) {
  using Eigen::AngleAxisd;
  using Eigen::Vector3d;
  return (AngleAxisd(rpy.z(), Vector3d::UnitZ()) * AngleAxisd(rpy.y(), Vector3d::UnitY()) *
          AngleAxisd(rpy.x(), Vector3d::UnitX()))
      .toRotationMatrix();
}

namespace {

Eigen::Isometry3d pose(const Eigen::Vector3d& xyz, const Eigen::Vector3d& rpy) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = rpy_to_matrix(rpy);
  T.translation() = xyz;
  return T;
}

JointSpec joint_from_dh(const DhJointConfig& c, DhConvention conv, int i) {
  JointSpec j;
  j.name = fmt::format("joint{}", i + 1);
  set_dh_kinematics(j, DhRow{c.d_m, c.a_m, c.alpha_rad, c.offset_rad}, conv);
  j.link.mass_kg = c.mass_kg;
  j.link.com_m = c.com_m;
  j.link.inertia_kg_m2 =
      inertia_from_6(Eigen::Map<const Eigen::Matrix<double, 6, 1>>(c.inertia_kg_m2.data()));
  j.rotor_inertia_kg_m2 = c.rotor_inertia_kg_m2;
  j.gear_ratio = c.gear_ratio;
  j.viscous_motor_N_m_s_per_rad = c.viscous_motor_N_m_s_per_rad;
  j.coulomb_pos_motor_N_m = c.coulomb_pos_motor_N_m;
  j.coulomb_neg_motor_N_m = c.coulomb_neg_motor_N_m;
  j.q_min_rad = c.q_min_rad;
  j.q_max_rad = c.q_max_rad;
  j.qd_max_rad_s = c.qd_max_rad_s;
  j.tau_max_N_m = c.tau_max_N_m;
  return j;
}

}  // namespace

RobotDescription robot_description(const Case& c) {
  const RobotConfig& r = c.robot;
  auto err = [&](const std::string& key, const std::string& what) {
    return InputError(fmt::format("{}: {} {}", c.where(key), key, what));
  };
  if (r.model != "dh" && !r.joint.empty())
    throw err("robot.joint",
              fmt::format("is only used with robot.model = \"dh\" (model is \"{}\")", r.model));
  if (r.model != "urdf" && !r.urdf.empty())
    throw err("robot.urdf",
              fmt::format("is only used with robot.model = \"urdf\" (model is \"{}\")", r.model));
  RobotDescription d;
  if (r.model == "dh") {
    if (r.joint.empty()) throw err("robot.joint", "needs at least one [[robot.joint]] entry");
    if (r.joint.size() > static_cast<size_t>(kMaxDof))
      throw err("robot.joint",
                fmt::format("has {} entries; allowed 1..{}", r.joint.size(), kMaxDof));
    const DhConvention conv =
        r.dh_convention == "modified" ? DhConvention::kModified : DhConvention::kStandard;
    for (size_t i = 0; i < r.joint.size(); ++i)
      d.joints.push_back(joint_from_dh(r.joint[i], conv, static_cast<int>(i)));
    d.name = "dh";
    d.source = c.file.empty() ? "case" : c.file;
  } else if (r.model == "urdf") {
    if (r.urdf.empty()) throw err("robot.urdf", "is required with robot.model = \"urdf\"");
    try {
      d = load_urdf(r.urdf, r.base_link, r.tip_link);  // load_case resolved relative paths
    } catch (const InputError& e) {
      throw InputError(fmt::format("{}: robot.urdf: {}", c.where("robot.urdf"), e.what()));
    }
  } else {
    d = builtin_description(r.model);
  }
  d.base = pose(r.base_xyz_m, r.base_rpy_rad) * d.base;
  d.tool = d.tool * pose(r.tool_xyz_m, r.tool_rpy_rad);
  d.gravity_m_s2 = r.gravity_m_s2;
  const size_t n = d.joints.size();
  auto per_joint = [&](const char* key, const std::vector<double>& v, auto setter) {
    if (v.empty()) return;
    if (v.size() != n)
      throw err(fmt::format("robot.{}", key),
                fmt::format("has {} entries; the robot has {} joints", v.size(), n));
    for (size_t i = 0; i < n; ++i) setter(d.joints[i], v[i]);
  };
  per_joint("tau_max_N_m", r.tau_max_N_m, [](JointSpec& j, double x) { j.tau_max_N_m = x; });
  per_joint("qd_max_rad_s", r.qd_max_rad_s, [](JointSpec& j, double x) { j.qd_max_rad_s = x; });
  per_joint("rotor_inertia_kg_m2", r.rotor_inertia_kg_m2,
            [](JointSpec& j, double x) { j.rotor_inertia_kg_m2 = x; });
  per_joint("gear_ratio", r.gear_ratio, [&](JointSpec& j, double x) {
    if (x == 0) throw err("robot.gear_ratio", "entries must be non-zero");
    j.gear_ratio = x;
  });
  return d;
}

}  // namespace vsfc
