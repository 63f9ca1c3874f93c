// Keys of the simulation sections of case files (see include/vsfc/case/simulation.hpp).
#include "schema_visitors.hpp"
#include "vsfc/case/simulation.hpp"
#include "vsfc/io/schema.hpp"

namespace vsfc {

using schema::Num;

template <class V>
void EnvironmentConfig::visit(V& v) {
  v.vec3("surface_point_m", surface_point_m,
         Num{.unit = "m", .help = "a point of the contact plane, base frame"});
  v.vec3("surface_normal", surface_normal,
         Num{.unit = "1",
             .help = "plane normal out of the surface into free space, base frame (normalised)"});
  v.choice("normal_model", normal_model, {"linear", "hunt_crossley"},
           "normal contact law: linear spring-damper (never pulls) or Hunt-Crossley");
  v.number("stiffness_N_per_m", stiffness_N_per_m,
           Num{.unit = "N/m", .min = 0, .min_open = true, .help = "normal stiffness K_e"});
  v.number("damping_N_s_per_m", damping_N_s_per_m,
           Num{.unit = "N s/m", .min = 0, .help = "normal damping D_e (linear law)"});
  v.number("hc_exponent", hc_exponent,
           Num{.unit = "1", .min = 1, .max = 3, .help = "Hunt-Crossley exponent n"});
  v.number("hc_damping_s_per_m", hc_damping_s_per_m,
           Num{.unit = "s/m", .min = 0, .help = "Hunt-Crossley damping: f = K d^n (1 + c d')"});
  v.choice("tangential", tangential, {"frictionless", "spring_damper", "coulomb"},
           "tangential contact law while in contact");
  v.list("tangential_stiffness_N_per_m", tangential_stiffness_N_per_m,
         Num{.unit = "N/m", .min = 0, .help = "task x, y stiffness (spring_damper)"}, 2);
  v.list("tangential_damping_N_s_per_m", tangential_damping_N_s_per_m,
         Num{.unit = "N s/m", .min = 0, .help = "task x, y damping (spring_damper)"}, 2);
  v.number("friction_coefficient", friction_coefficient,
           Num{.unit = "1", .min = 0, .max = 2, .help = "Coulomb friction coefficient mu"});
  v.number("friction_smoothing_m_s", friction_smoothing_m_s,
           Num{.unit = "m/s",
               .min = 0,
               .min_open = true,
               .help = "tanh regularisation of Coulomb friction"});
}

template <class V>
void ToolConfig::visit(V& v) {
  v.choice("sensor", sensor, {"rigid", "compliant"},
           "rigid: the paper's eq. 8; compliant: tool mass on the sensor's spring-damper");
  v.number("mass_kg", mass_kg, Num{.unit = "kg", .min = 0, .help = "tool mass below the sensor"});
  v.number(
      "sensor_stiffness_N_per_m", sensor_stiffness_N_per_m,
      Num{.unit = "N/m", .min = 0, .min_open = true, .help = "sensor stiffness k_s (compliant)"});
  v.number("sensor_damping_N_s_per_m", sensor_damping_N_s_per_m,
           Num{.unit = "N s/m", .min = 0, .help = "sensor damping b_s (compliant)"});
}

template <class V>
void PlantConfig::visit(V& v) {
  v.boolean("friction", friction, "joint friction in the simulated arm");
  v.boolean("rotor_inertia", rotor_inertia, "rotor inertia in the simulated arm");
  v.number("coulomb_smoothing_rad_s", coulomb_smoothing_rad_s,
           Num{.unit = "rad/s",
               .min = 0,
               .min_open = true,
               .help = "tanh regularisation of joint Coulomb friction"});
  v.number("payload_mass_kg", payload_mass_kg,
           Num{.unit = "kg", .min = 0, .help = "mass at the tool point unknown to the controller"});
  v.list("payload_inertia_kg_m2", payload_inertia_kg_m2,
         Num{.unit = "kg m^2",
             .help = "payload inertia about its centre (the tool point), tool axes, [Ixx Iyy Izz "
                     "Ixy Iyz Ixz]"},
         6);
  v.number("link_mass_scale", link_mass_scale,
           Num{.unit = "1",
               .min = 0,
               .min_open = true,
               .help = "plant link masses and inertias over nominal"});
  v.number("friction_scale", friction_scale,
           Num{.unit = "1", .min = 0, .help = "plant joint friction over nominal"});
}

template <class V>
void MeasurementConfig::visit(V& v) {
  v.boolean("compensate_tool_gravity", compensate_tool_gravity,
            "subtract the tool's weight (m_t g)");
  v.boolean("compensate_tool_inertia", compensate_tool_inertia,
            "subtract the tool's inertia force (m_t a)");
  v.list("bias_N", bias_N, Num{.unit = "N", .help = "sensor bias, sensor frame x, y, z"}, 3);
  v.number("noise_std_N", noise_std_N,
           Num{.unit = "N", .min = 0, .help = "Gaussian noise per axis"});
  v.integer("noise_seed", noise_seed, Num{.unit = "", .min = 0, .help = "seed of the noise"});
  v.number("quantisation_N", quantisation_N,
           Num{.unit = "N", .min = 0, .help = "resolution (0: none)"});
  v.number("range_N", range_N,
           Num{.unit = "N",
               .min = 0,
               .min_open = true,
               .allow_inf = true,
               .help = "saturation per axis (flagged)"});
  v.number("delay_s", delay_s,
           Num{.unit = "s", .min = 0, .help = "fixed delay, a multiple of the sampling period"});
  v.choice("rate", rate, {"position", "force"},
           "sensor sampled at the position or at the force period");
  v.choice("filter", filter, {"digital", "analog"},
           "first-order filter W_f: exact discretisation at the sampling rate, or analog before "
           "the sampler");
  v.number("filter_time_constant_s", filter_time_constant_s,
           Num{.unit = "s", .min = 0, .min_open = true, .help = "T_f of W_f (eq. 9)"});
  v.number("encoder_resolution_rad", encoder_resolution_rad,
           Num{.unit = "rad", .min = 0, .help = "joint encoder quantisation (0: ideal)"});
}

template <class V>
void ControllerConfig::visit(V& v) {
  v.number("force_period_s", force_period_s,
           Num{.unit = "s", .min = 0, .min_open = true, .help = "force loop period T_F"});
  v.number("position_period_s", position_period_s,
           Num{.unit = "s",
               .min = 0,
               .min_open = true,
               .help = "position loop period T_P; the force period must be an integer multiple"});
  v.choice("law", law, {"sign", "cont", "sat", "super_twisting"},
           "switching law: sign (eq. 13), cont (eqs. 24-25), saturation, super-twisting");
  v.text("force_axes", force_axes, "task axes under force control, letters of \"xyz\"");
  const Num pos{.unit = "", .min = 0, .min_open = true};
  Num kp = pos, kv = pos, t = pos, n = pos, ki = pos, ks = pos;
  kp.unit = "1/s^2", kp.help = "position gains K_p, task x y z rx ry rz";
  kv.unit = "1/s", kv.help = "velocity gains K_v, task x y z rx ry rz";
  v.list("Kp_1_per_s2", Kp_1_per_s2, kp, 6);
  v.list("Kv_1_per_s", Kv_1_per_s, kv, 6);
  v.number("dls_manipulability", dls_manipulability,
           Num{.unit = "m^3",
               .min = 0,
               .help = "manipulability sqrt(det J J^T), abs(det J) for 6 joints, below which "
                       "damped least squares is used"});
  v.number("dls_damping", dls_damping,
           Num{.unit = "1", .min = 0, .help = "damped least squares lambda"});
  v.boolean("force_feedforward", force_feedforward, "add J^T f_m to the computed torque");
  v.list("posture_rad", posture_rad,
         Num{.unit = "rad",
             .help = "null-space posture target, one per joint (arms with more than 6 joints; "
                     "empty: the start pose)"});
  v.number("posture_Kp_1_per_s2", posture_Kp_1_per_s2,
           Num{.unit = "1/s^2", .min = 0, .help = "null-space posture stiffness K_pn"});
  v.number("posture_Kv_1_per_s", posture_Kv_1_per_s,
           Num{.unit = "1/s", .min = 0, .help = "null-space posture damping K_vn"});
  v.list("ik_gain_1_per_s", ik_gain_1_per_s,
         Num{.unit = "1/s",
             .min = 0,
             .help = "robot.interface = \"joint_position\": differential-IK gain K of v* = X_r' "
                     "+ K (X_r - X), task x y z rx ry rz; K T_P at most 1"},
         6);
  t.unit = "s", t.help = "surface time constant T_s, task x y z";
  v.list("surface_time_constant_s", surface_time_constant_s, t, 3);
  ks.unit = "1", ks.help = "surface gain K_s, task x y z";
  v.list("surface_gain", surface_gain, ks, 3);
  ki.unit = "m/(N s)", ki.help = "integrator gain K_i (admittance), task x y z";
  v.list("integrator_gain_m_per_N_s", integrator_gain_m_per_N_s, ki, 3);
  n.unit = "s", n.help = "second filter time constant T, task x y z";
  v.list("filter2_time_constant_s", filter2_time_constant_s, n, 3);
  v.list("switching_gain_N", switching_gain_N,
         Num{.unit = "N", .min = 0, .min_open = true, .help = "u0 of the sign and saturation laws"},
         3);
  v.list("cont_delta_N", cont_delta_N,
         Num{.unit = "N", .min = 0, .min_open = true, .help = "delta of cont(h) = h/(|h| + delta)"},
         3);
  v.list("boundary_layer_N", boundary_layer_N,
         Num{.unit = "N", .min = 0, .min_open = true, .help = "phi of u0 sat(h/phi)"}, 3);
  v.list("st_k1", st_k1, Num{.unit = "N^0.5", .min = 0, .help = "super-twisting k1"}, 3);
  v.list("st_k2", st_k2, Num{.unit = "N/s", .min = 0, .help = "super-twisting k2"}, 3);
}

template <class V>
void ReferenceSegment::visit(V& v) {
  v.number("start_s", start_s, Num{.unit = "s", .min = 0, .help = "when the change starts"});
  v.list("force_N", force_N, Num{.unit = "N", .help = "desired force after the change, task x y z"},
         3);
  v.number("ramp_s", ramp_s, Num{.unit = "s", .min = 0, .help = "ramp duration (0: a step)"});
}

template <class V>
void ReferenceConfig::visit(V& v) {
  v.list("initial_N", initial_N, Num{.unit = "N", .help = "desired force at the start, task x y z"},
         3);
  v.table_array("segment", segment, "changes of the desired force, in time order");
}

template <class V>
void SimulateConfig::visit(V& v) {
  v.choice("mode", mode, {"sampled", "continuous"},
           "sampled: the controller acts at its ticks (what hardware runs); continuous: the "
           "analysis model (filters and integrator as ODE states, exact sliding)");
  v.choice("start", start, {"contact", "approach"},
           "contact: in contact at the equilibrium of the first desired force; approach: from "
           "above, position-controlled descent, then force control");
  v.number("approach_height_m", approach_height_m,
           Num{.unit = "m",
               .min = 0,
               .max = 0.1,
               .min_open = true,
               .help = "approach: start height of the tool above the surface"});
  v.number("duration_s", duration_s,
           Num{.unit = "s", .min = 0, .max = 3600, .min_open = true, .help = "simulated time"});
  v.list("q_guess_rad", q_guess_rad,
         Num{.unit = "rad",
             .help = "seed of the inverse kinematics that places the tool on the surface, one "
                     "per joint (empty: the robot's default seed)"});
  v.choice("integrator", integrator, {"auto", "bs3", "dopri5", "bdf"},
           "sampled mode's integrator between ticks: auto (Bogacki-Shampine 3(2), handing over "
           "to CVODE's BDF if the plant proves stiff), or bs3, dopri5 (Dormand-Prince 5(4)) or "
           "bdf throughout");
  v.number("rtol", rtol,
           Num{.unit = "1", .min = 1e-12, .max = 1e-3, .help = "integrator relative tolerance"});
  v.number("max_step_s", max_step_s,
           Num{.unit = "s",
               .min = 0,
               .help = "largest integrator step (0: none); a convergence check, e.g. a quarter of "
                       "the position period"});
  v.number("atol_q_rad", atol_q_rad,
           Num{.unit = "rad", .min = 0, .min_open = true, .help = "abs. tolerance of q"});
  v.number("atol_qd_rad_s", atol_qd_rad_s,
           Num{.unit = "rad/s", .min = 0, .min_open = true, .help = "abs. tolerance of q'"});
  v.number(
      "atol_deflection_m", atol_deflection_m,
      Num{.unit = "m", .min = 0, .min_open = true, .help = "abs. tolerance of sensor deflection"});
  v.number("atol_force_N", atol_force_N,
           Num{.unit = "N", .min = 0, .min_open = true, .help = "abs. tolerance of force states"});
  v.number("output_period_s", output_period_s,
           Num{.unit = "s", .min = 0, .help = "trajectory row period (0: every position tick)"});
}

VSFC_SCHEMA_INSTANTIATE(EnvironmentConfig)
VSFC_SCHEMA_INSTANTIATE(ToolConfig)
VSFC_SCHEMA_INSTANTIATE(PlantConfig)
VSFC_SCHEMA_INSTANTIATE(MeasurementConfig)
VSFC_SCHEMA_INSTANTIATE(ControllerConfig)
VSFC_SCHEMA_INSTANTIATE(ReferenceConfig)
VSFC_SCHEMA_INSTANTIATE(ReferenceSegment)
VSFC_SCHEMA_INSTANTIATE(SimulateConfig)

}  // namespace vsfc
