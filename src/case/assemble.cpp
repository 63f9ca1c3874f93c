// The assembly: the one place where a case document becomes the typed parameters of each module
// (case/assemble.hpp). Cross-key checks that name case keys live here.
#include "vsfc/case/assemble.hpp"

#include <fmt/format.h>

#include <cmath>

#include "vsfc/model/builtin.hpp"
#include "vsfc/model/urdf.hpp"
#include "vsfc/util/errors.hpp"

namespace vsfc {

namespace {

Vec3 vec3(const std::vector<double>& v) {
  return Vec3(v[0], v[1], v[2]);
}

}  // namespace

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
  if (c.built_robot && c.built_robot->file == c.file && c.built_robot->config == c.robot)
    return c.built_robot->description;
  return build_robot_description(c);
}

RobotDescription build_robot_description(const Case& c) {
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
  if (r.model != "urdf" && !r.locked_joints.empty())
    throw err("robot.locked_joints",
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
    UrdfOptions o;
    o.base_link = r.base_link;
    o.tip_link = r.tip_link;
    for (size_t i = 0; i < r.locked_joints.size(); ++i) {
      const std::string key = fmt::format("robot.locked_joints[{}]", i + 1);
      // A lock without a value would hold the joint at 0 without anyone having said so.
      if (!c.provenance.contains(key + ".value"))
        throw err(key, fmt::format("(joint \"{}\") needs a value (rad or m)",
                                   clip_text(r.locked_joints[i].name)));
      o.locked.push_back(
          {.name = r.locked_joints[i].name,
           .value = r.locked_joints[i].value,
           .name_label = fmt::format("{}: {}.name", c.where(key + ".name"), key),
           .value_label = fmt::format("{}: {}.value", c.where(key + ".value"), key)});
    }
    try {
      d = load_urdf(r.urdf, o);  // load_case resolved relative paths
    } catch (const LockedJointError&) {
      throw;  // it names the lock's file and line already
    } catch (const InputError& e) {
      // Name the key the cause is in: a link name, else the file.
      const std::string m = e.what();
      const char* key = m.find(": tip link '") != std::string::npos ||
                                m.find("is not below the base link") != std::string::npos
                            ? "robot.tip_link"
                        : m.find(": base link '") != std::string::npos ? "robot.base_link"
                                                                       : "robot.urdf";
      throw InputError(fmt::format("{}: {}: {}", c.where(key), key, m));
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
  per_joint("q_min_rad", r.q_min_rad, [](JointSpec& j, double x) { j.q_min_rad = x; });
  per_joint("q_max_rad", r.q_max_rad, [](JointSpec& j, double x) { j.q_max_rad = x; });
  per_joint("rotor_inertia_kg_m2", r.rotor_inertia_kg_m2,
            [](JointSpec& j, double x) { j.rotor_inertia_kg_m2 = x; });
  per_joint("gear_ratio", r.gear_ratio, [&](JointSpec& j, double x) {
    if (x == 0) throw err("robot.gear_ratio", "entries must be non-zero");
    j.gear_ratio = x;
  });
  return d;
}

VecN start_seed(const Case& c, const RobotDescription& robot) {
  const int n = static_cast<int>(robot.joints.size());
  const std::vector<double>& g = c.simulate.q_guess_rad;
  if (!g.empty() && g.size() != static_cast<size_t>(n))
    throw InputError(fmt::format("{}: simulate.q_guess_rad has {} entries; the robot has {} joints",
                                 c.where("simulate.q_guess_rad"), g.size(), n));
  VecN q(n);
  if (!g.empty()) {
    for (int i = 0; i < n; ++i) q[i] = g[static_cast<size_t>(i)];
    return q;
  }
  if (c.robot.model != "urdf" && c.robot.model != "dh") {  // a built-in PUMA
    // Corke's qn to 6 digits, the seed the shipped PUMA cases were made with.
    q << 0.0, 0.785398, 3.141593, 0.0, 0.785398, 0.0;
    return q;
  }
  for (int i = 0; i < n; ++i) {
    const JointSpec& j = robot.joints[static_cast<size_t>(i)];
    q[i] = std::isfinite(j.q_min_rad) && std::isfinite(j.q_max_rad)
               ? 0.5 * (j.q_min_rad + j.q_max_rad)
               : 0.0;
  }
  return q;
}

namespace {
/// Said where the controller's and the plant's arm are made, so that every command refuses such
/// an arm before it simulates anything, naming the file and key.
void require_six_joints(const Case& c, const RobotDescription& d) {
  if (d.joints.size() >= 6) return;
  throw InputError(fmt::format(
      "{}: robot '{}' ({}) has {} joint{}; vsfc's controller commands the full tool pose (3 "
      "force or position axes and 3 orientations) and needs an arm of at least 6 revolute "
      "joints; reduced tasks for fewer joints are not supported",
      c.where("robot.model"), d.name, d.source, d.joints.size(), d.joints.size() == 1 ? "" : "s"));
}
}  // namespace

RobotDescription nominal_description(const Case& c) {
  RobotDescription d = robot_description(c);
  require_six_joints(c, d);
  add_point_mass_at_tool(d, c.tool.mass_kg);
  return d;
}

namespace {
constexpr int kMaxDivider = 100000;  ///< position ticks per force period
}  // namespace

ControllerParams controller_params(const Case& c) {
  const ControllerConfig& k = c.controller;
  ControllerParams p;
  p.T_F = k.force_period_s;
  const double ratio = k.force_period_s / k.position_period_s;
  // The ratio is checked before it is rounded: a huge one would wrap the int divider.
  const bool whole = std::isfinite(ratio) && ratio >= 0.5 && ratio <= kMaxDivider + 0.5 &&
                     std::abs(ratio - std::round(ratio)) <= 1e-9 * ratio;
  if (!whole)
    throw InputError(fmt::format(
        "{}: controller.force_period_s = {} s is {} times controller.position_period_s = {} s "
        "({}); allowed: a whole number from 1 to {}",
        c.where("controller.force_period_s"), format_number(k.force_period_s), format_number(ratio),
        format_number(k.position_period_s), c.where("controller.position_period_s"), kMaxDivider));
  p.divider = static_cast<int>(std::lround(ratio));
  if (k.law == "sign") p.law = ControllerParams::Law::kSign;
  if (k.law == "cont") p.law = ControllerParams::Law::kCont;
  if (k.law == "sat") p.law = ControllerParams::Law::kSat;
  if (k.law == "super_twisting") p.law = ControllerParams::Law::kSuperTwisting;
  p.force_axis = {false, false, false};
  for (char ch : k.force_axes) {
    // A repeated letter is a typo, not an axis twice ("xxz" meant "xyz"?).
    if (ch < 'x' || ch > 'z' || p.force_axis[static_cast<size_t>(ch - 'x')])
      throw InputError(fmt::format(
          "{}: controller.force_axes = \"{}\" (allowed: the letters x, y, z, each at most once)",
          c.where("controller.force_axes"), clip_text(k.force_axes)));
    p.force_axis[static_cast<size_t>(ch - 'x')] = true;
  }
  p.Kp = Vec6(k.Kp_1_per_s2.data());
  p.Kv = Vec6(k.Kv_1_per_s.data());
  p.dls_manipulability = k.dls_manipulability;
  p.dls_damping = k.dls_damping;
  p.force_feedforward = k.force_feedforward;
  if (!k.posture_rad.empty()) {
    // Checked here, with the key: the controller alone knows neither the case nor the file.
    const RobotDescription d = robot_description(c);
    const size_t n = d.joints.size();
    if (n <= 6)
      throw InputError(fmt::format(
          "{}: controller.posture_rad is the null-space posture of arms with more than 6 joints; "
          "robot '{}' has {} (leave it empty)",
          c.where("controller.posture_rad"), d.name, n));
    if (k.posture_rad.size() != n)
      throw InputError(
          fmt::format("{}: controller.posture_rad has {} entries; the robot has {} "
                      "joints",
                      c.where("controller.posture_rad"), k.posture_rad.size(), n));
    for (size_t i = 0; i < n; ++i) {
      const JointSpec& j = d.joints[i];
      const double v = k.posture_rad[i];
      if (!(v >= j.q_min_rad && v <= j.q_max_rad))
        throw InputError(fmt::format(
            "{}: controller.posture_rad[{}] = {} rad is outside joint {} ('{}')'s range; allowed: "
            "[{}, {}] rad",
            c.where("controller.posture_rad"), i + 1, format_number(v), i + 1, j.name,
            format_number(j.q_min_rad), format_number(j.q_max_rad)));
    }
  }
  p.posture = VecN::Map(k.posture_rad.data(), static_cast<Eigen::Index>(k.posture_rad.size()));
  p.posture_Kp = k.posture_Kp_1_per_s2;
  p.posture_Kv = k.posture_Kv_1_per_s;
  p.T_s = vec3(k.surface_time_constant_s);
  p.K_s = vec3(k.surface_gain);
  p.K_i = vec3(k.integrator_gain_m_per_N_s);
  p.T = vec3(k.filter2_time_constant_s);
  p.u0 = vec3(k.switching_gain_N);
  p.delta = vec3(k.cont_delta_N);
  p.phi = vec3(k.boundary_layer_N);
  p.k1 = vec3(k.st_k1);
  p.k2 = vec3(k.st_k2);
  p.R_K = task_frame_from_normal(c.environment.surface_normal);
  p.f_initial = vec3(c.reference.initial_N);
  const auto& segs = c.reference.segment;
  if (segs.size() > p.segments.size())
    throw InputError(fmt::format("{}: reference.segment has {} entries; allowed at most {}",
                                 c.where("reference.segment"), segs.size(), p.segments.size()));
  double end_prev = 0.0;
  for (size_t i = 0; i < segs.size(); ++i) {
    if (segs[i].start_s < end_prev)
      throw InputError(fmt::format(
          "{}: reference.segment[{}].start_s = {} s starts before the previous change ends ({} s)",
          c.where("reference.segment"), i + 1, segs[i].start_s, end_prev));
    p.segments[i] = {segs[i].start_s, segs[i].ramp_s, vec3(segs[i].force_N)};
    end_prev = segs[i].start_s + segs[i].ramp_s;
  }
  p.num_segments = static_cast<int>(segs.size());
  p.analog_filter = c.measurement.filter == "analog";
  p.T_f = c.measurement.filter_time_constant_s;
  p.sample_every = c.measurement.rate == "force" ? p.divider : 1;
  p.approach = c.simulate.start == "approach";
  p.approach_speed = k.approach_speed_m_s;
  p.contact_threshold = k.contact_threshold_N;
  if (c.robot.interface == "joint_position") {
    p.interface = ControllerParams::Interface::kJointPosition;
    p.K_ik = Vec6(k.ik_gain_1_per_s.data());
    // q_d integrates the IK rate at T_P: a gain above 1/T_P overshoots the error each tick.
    for (int j = 0; j < 6; ++j)
      if (!(p.K_ik[j] * p.T_P() <= 1.0))
        throw InputError(fmt::format(
            "{}: controller.ik_gain_1_per_s[{}] = {} 1/s; allowed with robot.interface = "
            "\"joint_position\": [0, 1/T_P = {}] 1/s (controller.position_period_s = {} s)",
            c.where("controller.ik_gain_1_per_s"), j + 1, format_number(p.K_ik[j]),
            format_number(1.0 / p.T_P()), format_number(p.T_P())));
  }
  return p;
}

RobotDescription plant_description(const Case& c) {
  RobotDescription d = robot_description(c);
  require_six_joints(c, d);
  for (JointSpec& j : d.joints) {
    j.link.mass_kg *= c.plant.link_mass_scale;
    j.link.inertia_kg_m2 *= c.plant.link_mass_scale;
    j.viscous_motor_N_m_s_per_rad *= c.plant.friction_scale;
    j.coulomb_pos_motor_N_m *= c.plant.friction_scale;
    j.coulomb_neg_motor_N_m *= c.plant.friction_scale;
  }
  if (c.tool.sensor == "rigid") add_point_mass_at_tool(d, c.tool.mass_kg);
  const std::vector<double>& I = c.plant.payload_inertia_kg_m2;
  add_point_mass_at_tool(d, c.plant.payload_mass_kg,
                         inertia_from_6(Eigen::Matrix<double, 6, 1>(
                             Eigen::Map<const Eigen::Matrix<double, 6, 1>>(I.data()))));
  return d;
}

RobotDescription servo_description(const Case& c) {
  // The arm as its own controller knows it: the simulated arm (its true links and rotors, the
  // tool it was configured with) without the unknown payload and without friction.
  Case known = c;
  known.plant.payload_mass_kg = 0;
  known.plant.payload_inertia_kg_m2.assign(6, 0.0);
  return plant_description(known);
}

JointServoParams joint_servo_params(const Case& c) {
  JointServoParams s;
  const RobotConfig& r = c.robot;
  s.enabled = r.interface == "joint_position";
  s.omega_rad_s = 2 * M_PI * r.servo_bandwidth_hz;
  s.zeta = r.servo_damping;
  if (!s.enabled) return s;  // a torque arm has no servo: its keys are not used
  const double TP = c.controller.position_period_s;
  s.delay_ticks =
      static_cast<int>(whole_multiple(r.servo_delay_s, TP, "robot.servo_delay_s", c,
                                      "controller.position_period_s", 0, kMaxServoDelayTicks));
  return s;
}

PlantParams plant_params(const Case& c) {
  PlantParams p;
  p.servo = joint_servo_params(c);
  const EnvironmentConfig& e = c.environment;
  ContactParams& k = p.contact;
  k.surface_point_W_m = e.surface_point_m;
  k.surface_normal_W = e.surface_normal;
  k.normal = e.normal_model == "linear" ? ContactParams::Normal::kLinear
                                        : ContactParams::Normal::kHuntCrossley;
  k.stiffness_N_per_m = e.stiffness_N_per_m;
  k.damping_N_s_per_m = e.damping_N_s_per_m;
  k.hc_exponent = e.hc_exponent;
  k.hc_damping_s_per_m = e.hc_damping_s_per_m;
  k.tangential = e.tangential == "spring_damper" ? ContactParams::Tangential::kSpringDamper
                 : e.tangential == "coulomb"     ? ContactParams::Tangential::kCoulomb
                                                 : ContactParams::Tangential::kFrictionless;
  for (size_t i = 0; i < 2; ++i) {
    k.tangential_stiffness_N_per_m[i] = e.tangential_stiffness_N_per_m[i];
    k.tangential_damping_N_s_per_m[i] = e.tangential_damping_N_s_per_m[i];
  }
  k.friction_coefficient = e.friction_coefficient;
  k.friction_smoothing_m_s = e.friction_smoothing_m_s;
  ToolSensorParams& t = p.tool;
  t.sensor = c.tool.sensor == "compliant" ? ToolSensorParams::Sensor::kCompliant
                                          : ToolSensorParams::Sensor::kRigid;
  t.tool_mass_kg = c.tool.mass_kg;
  t.stiffness_N_per_m = c.tool.sensor_stiffness_N_per_m;
  t.damping_N_s_per_m = c.tool.sensor_damping_N_s_per_m;
  t.compensate_tool_gravity = c.measurement.compensate_tool_gravity;
  t.compensate_tool_inertia = c.measurement.compensate_tool_inertia;
  t.analog_filter = c.measurement.filter == "analog";
  t.filter_time_constant_s = c.measurement.filter_time_constant_s;
  p.dynamics.friction = c.plant.friction;
  p.dynamics.rotor_inertia = c.plant.rotor_inertia;
  p.dynamics.coulomb_smoothing_rad_s = c.plant.coulomb_smoothing_rad_s;
  p.singular_manipulability = c.controller.dls_manipulability;
  p.origins = key_origins(c);
  return p;
}

long whole_multiple(double value, double period, const std::string& key, const Case& c,
                    const char* of, long min_count, long max_count) {
  // Every count derived from a case value is checked here, where it is derived: a ratio that is
  // not finite, rounds below min_count or exceeds max_count would wrap, divide by zero or size a
  // buffer without bound further on.
  const double r = value / period;
  const auto allowed = [&] {
    return fmt::format("allowed: {} to {} times {} = {} s", min_count, max_count, of,
                       format_number(period));
  };
  if (!std::isfinite(r) || r > static_cast<double>(max_count) + 0.5)
    throw InputError(fmt::format("{}: {} = {} s is {} times {}; {}", c.where(key), key,
                                 format_number(value), format_number(r), of, allowed()));
  const long k = std::lround(r);
  if (k < min_count)
    throw InputError(fmt::format("{}: {} = {} s rounds to {} times {}; {}", c.where(key), key,
                                 format_number(value), k, of, allowed()));
  if (std::abs(r - static_cast<double>(k)) > 1e-9 * std::max(1.0, r))
    throw InputError(fmt::format("{}: {} = {} s is not a whole multiple of {} = {} s", c.where(key),
                                 key, format_number(value), of, format_number(period)));
  return k;
}

long simulated_ticks(const Case& c, double TP, long out_every) {
  const double r = c.simulate.duration_s / TP;
  if (!std::isfinite(r) || r > static_cast<double>(kMaxTicks))
    throw InputError(fmt::format(
        "{}: simulate.duration_s = {} s is {} position periods of {} s; allowed at most {} "
        "(shorten the run or lengthen controller.position_period_s)",
        c.where("simulate.duration_s"), format_number(c.simulate.duration_s), format_number(r),
        format_number(TP), kMaxTicks));
  const long K = std::lround(r);
  if (K < 1)
    throw InputError(fmt::format(
        "{}: simulate.duration_s = {} s is shorter than one position period ({} s); allowed: at "
        "least one period",
        c.where("simulate.duration_s"), format_number(c.simulate.duration_s), format_number(TP)));
  if (K / std::max(1L, out_every) + 1 > kMaxRows)
    throw InputError(fmt::format(
        "{}: simulate.duration_s = {} s would record {} trajectory rows (one every {} s); allowed "
        "at most {} (set simulate.output_period_s to a larger multiple of the position period)",
        c.where("simulate.duration_s"), format_number(c.simulate.duration_s),
        K / std::max(1L, out_every) + 1, format_number(TP * static_cast<double>(out_every)),
        kMaxRows));
  return K;
}

SensorChainParams sensor_chain_params(const Case& c, double sample_period_s) {
  const MeasurementConfig& m = c.measurement;
  SensorChainParams p;
  p.bias_S_N = Vec3(m.bias_N[0], m.bias_N[1], m.bias_N[2]);
  p.noise_std_N = m.noise_std_N;
  p.noise_seed = static_cast<uint64_t>(m.noise_seed);
  p.quantisation_N = m.quantisation_N;
  p.range_N = m.range_N;
  p.delay_samples =
      static_cast<int>(whole_multiple(m.delay_s, sample_period_s, "measurement.delay_s", c,
                                      "the sensor sampling period", 0, kMaxDelaySamples));
  return p;
}

KeyOrigins key_origins(const Case& c) {
  return KeyOrigins{c.file, c.provenance};
}

}  // namespace vsfc
