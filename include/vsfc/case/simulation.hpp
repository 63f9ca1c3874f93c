#pragma once
// Case sections of the closed-loop simulation. Units are in the key names. Frames: the base frame
// W of the robot; the task frame K, whose z axis points INTO the contact surface (so pressing
// forces are positive) and whose x, y axes are tangential; the sensor frame S = the tool frame T.
#include <Eigen/Core>
#include <string>
#include <vector>

namespace vsfc {

/// [environment]: a plane with unilateral contact.
struct EnvironmentConfig {
  Eigen::Vector3d surface_point_m{0.45, -0.15, -0.25};  ///< a point of the plane, W
  Eigen::Vector3d surface_normal{0.0, 0.0, 1.0};        ///< out of the surface into free space, W
  std::string normal_model = "linear";                  ///< linear | hunt_crossley
  double stiffness_N_per_m = 5e4;                       ///< K_e (linear) or K (Hunt-Crossley)
  double damping_N_s_per_m = 50.0;                      ///< D_e (linear)
  double hc_exponent = 1.5;                             ///< n of Hunt-Crossley
  double hc_damping_s_per_m = 0.5;          ///< lambda / K of Hunt-Crossley: f = K d^n (1 + c d')
  std::string tangential = "frictionless";  ///< frictionless | spring_damper | coulomb
  std::vector<double> tangential_stiffness_N_per_m = {5e4, 5e4};  ///< task x, y
  std::vector<double> tangential_damping_N_s_per_m = {50.0, 50.0};
  double friction_coefficient = 0.3;     ///< Coulomb mu
  double friction_smoothing_m_s = 1e-3;  ///< tanh regularisation speed
  template <class V>
  void visit(V& v);
};

/// [tool]: the tool below the wrist force sensor.
struct ToolConfig {
  std::string sensor = "compliant";        ///< rigid | compliant
  double mass_kg = 0.2;                    ///< tool mass (below the sensor)
  double sensor_stiffness_N_per_m = 2e5;   ///< compliant sensor k_s, each translational axis
  double sensor_damping_N_s_per_m = 40.0;  ///< compliant sensor b_s
  template <class V>
  void visit(V& v);
};

/// [plant]: where the simulated arm differs from the controller's nominal model.
struct PlantConfig {
  bool friction = true;
  bool rotor_inertia = true;
  double coulomb_smoothing_rad_s = 0.01;  ///< tanh regularisation of joint Coulomb friction
  double payload_mass_kg = 0.0;  ///< extra mass at the tool point, unknown to the controller
  std::vector<double> payload_inertia_kg_m2 = {0, 0, 0, 0, 0, 0};  ///< about its com, tool axes
  double link_mass_scale = 1.0;  ///< plant link masses and inertias = nominal * scale
  double friction_scale = 1.0;   ///< plant friction = nominal * scale
  template <class V>
  void visit(V& v);
};

/// [measurement]: the force sensor chain, applied in this order.
struct MeasurementConfig {
  bool compensate_tool_gravity = true;
  bool compensate_tool_inertia = true;
  std::vector<double> bias_N = {0.0, 0.0, 0.0};  ///< sensor frame
  double noise_std_N = 0.0;
  long noise_seed = 1;
  double quantisation_N = 0.0;           ///< 0: none
  double range_N = 200.0;                ///< saturation, per axis
  double delay_s = 0.0;                  ///< fixed delay, a multiple of the sampling period
  std::string rate = "position";         ///< position | force: when the sensor is sampled
  std::string filter = "digital";        ///< digital | analog first-order filter W_f
  double filter_time_constant_s = 0.02;  ///< T_f
  double encoder_resolution_rad = 0.0;   ///< 0: ideal encoders
  template <class V>
  void visit(V& v);
};

/// [controller]: the hybrid position/force controller.
struct ControllerConfig {
  double force_period_s = 0.0106;
  double position_period_s = 0.0106 / 6;  ///< T_P; must divide the force period
  std::string law = "sign";               ///< sign | cont | sat | super_twisting
  std::string force_axes = "xyz";         ///< task axes under force control (letters of x, y, z)
  // Position loop (resolved acceleration, task frame; rotations always position controlled).
  std::vector<double> Kp_1_per_s2 = {400, 400, 400, 400, 400, 400};
  std::vector<double> Kv_1_per_s = {40, 40, 40, 40, 40, 40};
  double approach_speed_m_s = 0.002;  ///< approach phase: descent speed along task z
  double contact_threshold_N = 0.5;   ///< approach phase: filtered normal force that ends it
  double dls_manipulability = 1e-3;   ///< manipulability sqrt(det J J^T), m^3: below it, damped LS
  double dls_damping = 0.02;          ///< lambda of damped least squares
  bool force_feedforward = true;      ///< J^T f_m in the computed torque
  // Null-space posture task (more than 6 joints).
  std::vector<double> posture_rad;    ///< target, one per joint; empty: the start pose
  double posture_Kp_1_per_s2 = 25.0;  ///< K_pn
  double posture_Kv_1_per_s = 10.0;   ///< K_vn
  /// robot.interface = "joint_position": gain K of the differential IK v* = X_r' + K (X_r - X),
  /// task x y z rx ry rz, 1/s.
  std::vector<double> ik_gain_1_per_s = {10, 10, 10, 10, 10, 10};
  // Force loop, per force-controlled task axis x, y, z.
  std::vector<double> surface_time_constant_s = {0.02, 0.02, 0.02};     ///< T_s
  std::vector<double> surface_gain = {0.5, 0.5, 0.5};                   ///< K_s (dimensionless)
  std::vector<double> integrator_gain_m_per_N_s = {2e-5, 2e-5, 2e-5};   ///< K_i
  std::vector<double> filter2_time_constant_s = {0.025, 0.025, 0.025};  ///< T (paper: 1/K_v)
  std::vector<double> switching_gain_N = {1.0, 1.0, 1.0};               ///< u0
  std::vector<double> cont_delta_N = {0.5, 0.5, 0.5};                   ///< delta of eq. 24
  std::vector<double> boundary_layer_N = {0.2, 0.2, 0.2};               ///< phi of sat
  std::vector<double> st_k1 = {1.0, 1.0, 1.0};                          ///< super-twisting, N^(1/2)
  std::vector<double> st_k2 = {5.0, 5.0, 5.0};                          ///< super-twisting, N/s
  template <class V>
  void visit(V& v);
};

/// One change of the desired force: from its previous value to force_N, starting at start_s,
/// as a step (ramp_s = 0) or a linear ramp over ramp_s.
struct ReferenceSegment {
  double start_s = 1.0;
  std::vector<double> force_N = {0.0, 0.0, 6.0};
  double ramp_s = 0.0;
  template <class V>
  void visit(V& v);
};

/// [reference]: desired force per task axis: initial_N, then the segments in time order. The
/// metrics of `simulate` analyse the first segment.
struct ReferenceConfig {
  std::vector<double> initial_N = {0.0, 0.0, 3.0};
  std::vector<ReferenceSegment> segment = {ReferenceSegment{}};
  template <class V>
  void visit(V& v);
};

/// [simulate]: run control.
struct SimulateConfig {
  std::string mode = "sampled";      ///< sampled (what hardware runs)
  std::string start = "contact";     ///< contact (at equilibrium) | approach (from above)
  double approach_height_m = 0.002;  ///< approach: start height of the tool above the surface
  double duration_s = 5.0;
  /// Empty: the robot's default seed (the PUMA's qn; else each joint's mid-range, 0 if unlimited).
  std::vector<double> q_guess_rad;
  /// auto: Bogacki-Shampine 3(2), handing over to CVODE's BDF if the plant proves stiff; bs3,
  /// dopri5 (Dormand-Prince 5(4)) or bdf: that method throughout (sampled mode; the continuous
  /// model always uses BDF).
  std::string integrator = "auto";
  double rtol = 1e-6;
  /// Largest integrator step, s (0: none): a convergence check, e.g. T_P / 4 forces 4 steps a
  /// tick whatever the error estimate says.
  double max_step_s = 0.0;
  double atol_q_rad = 1e-8;
  double atol_qd_rad_s = 1e-6;
  double atol_deflection_m = 1e-9;
  double atol_force_N = 1e-6;
  double output_period_s = 0.0;  ///< 0: every position tick
  template <class V>
  void visit(V& v);
};

}  // namespace vsfc
