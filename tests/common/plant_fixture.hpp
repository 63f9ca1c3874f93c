#pragma once
// The plant tests' shared set-up: the Fig. 4 contact (cases/paper-fig4-sign.toml) on the built-in
// PUMA 560 with a chosen sensor and normal law, filled by hand.
#include "vsfc/model/builtin.hpp"
#include "vsfc/plant/plant.hpp"

namespace vsfc::test {

inline PlantParams fig4_plant_params(
    ToolSensorParams::Sensor sensor,
    ContactParams::Normal normal = ContactParams::Normal::kLinear) {
  PlantParams p;
  p.contact.surface_point_W_m = Eigen::Vector3d(0.45, -0.15, -0.25);
  p.contact.surface_normal_W = Eigen::Vector3d(0, 0, 1);
  p.contact.normal = normal;
  p.contact.stiffness_N_per_m = normal == ContactParams::Normal::kLinear ? 5e4 : 2e6;
  p.contact.damping_N_s_per_m = 50.0;
  p.contact.hc_exponent = 1.5;
  p.contact.hc_damping_s_per_m = 0.5;
  p.tool.sensor = sensor;
  p.tool.tool_mass_kg = 0.2;
  p.tool.stiffness_N_per_m = 2e5;
  p.tool.damping_N_s_per_m = 40.0;
  return p;
}

/// The arm a plant simulates: with a rigid sensor the tool is a payload of the last link.
inline RobotDescription plant_arm(const PlantParams& p) {
  RobotDescription d = puma560_description();
  if (p.tool.sensor == ToolSensorParams::Sensor::kRigid)
    add_point_mass_at_tool(d, p.tool.tool_mass_kg);
  return d;
}

}  // namespace vsfc::test
