#pragma once
// Typed parameters of the simulated plant: the contact plane, the tool below the wrist force
// sensor and the sensor's analog electronics. Plain values, units in the names, enums where the
// case has words; built from a case in one place (case/assemble.hpp). Frames: the robot's base
// frame W; the sensor frame S = the tool frame T.
#include <Eigen/Core>
#include <array>
#include <cmath>

#include "vsfc/dynamics/dynamics.hpp"
#include "vsfc/util/errors.hpp"

namespace vsfc {

/// The contact plane and its contact laws (environment.* of a case).
struct ContactParams {
  Eigen::Vector3d surface_point_W_m{0.45, -0.15, -0.25};  ///< a point of the plane, W, m
  Eigen::Vector3d surface_normal_W{0.0, 0.0, 1.0};        ///< out of the surface into free space, W
  enum class Normal { kLinear, kHuntCrossley } normal = Normal::kLinear;
  double stiffness_N_per_m = 5e4;   ///< K_e (linear, N/m) or K (Hunt-Crossley, N/m^n)
  double damping_N_s_per_m = 50.0;  ///< D_e (linear)
  double hc_exponent = 1.5;         ///< n of Hunt-Crossley
  double hc_damping_s_per_m = 0.5;  ///< c of Hunt-Crossley: f = K d^n (1 + c d')
  enum class Tangential {
    kFrictionless,
    kSpringDamper,
    kCoulomb
  } tangential = Tangential::kFrictionless;
  std::array<double, 2> tangential_stiffness_N_per_m{5e4, 5e4};  ///< task x, y
  std::array<double, 2> tangential_damping_N_s_per_m{50.0, 50.0};
  double friction_coefficient = 0.3;     ///< Coulomb mu
  double friction_smoothing_m_s = 1e-3;  ///< tanh regularisation speed

  /// Penetration (m) at which the normal law gives force_N (N) at rest.
  double penetration_at(double force_N) const;
};

/// The tool below the sensor and what the sensor's preprocessing does before sampling.
struct ToolSensorParams {
  enum class Sensor { kRigid, kCompliant } sensor = Sensor::kCompliant;
  double tool_mass_kg = 0.2;             ///< below the sensor
  double stiffness_N_per_m = 2e5;        ///< compliant sensor k_s, each translational axis
  double damping_N_s_per_m = 40.0;       ///< compliant sensor b_s
  bool compensate_tool_gravity = true;   ///< remove the tool's weight
  bool compensate_tool_inertia = true;   ///< remove the tool's inertia force
  bool analog_filter = false;            ///< first-order analog filter W_f in the electronics
  double filter_time_constant_s = 0.02;  ///< T_f of that filter
};

/// The joint servo of an arm that takes joint set-points (robot.interface = "joint_position"),
/// run inside the plant's right-hand side: per joint a second-order loop on the servo's own model
/// of the arm (D^, C^, G^: the arm without the unknown payload and without friction),
///   tau = D^(q) (w^2 (q_d(t) - q) + 2 zeta w (q'_d - q')) + C^ q' + G^, clipped at tau_max,
/// with q_d(t) = q_d,k + q'_d,k (t - t_k) over the tick. The contact force is not compensated.
struct JointServoParams {
  bool enabled = false;                ///< false: the arm takes torques
  double omega_rad_s = 2 * M_PI * 10;  ///< bandwidth w, rad/s
  double zeta = 1.0;                   ///< damping ratio, 1
  int delay_ticks = 0;                 ///< set-points apply this many position ticks late
};

/// Everything the plant needs besides its robot.
struct PlantParams {
  ContactParams contact;
  ToolSensorParams tool;
  JointServoParams servo;
  DynamicsOptions dynamics;  ///< friction, rotor inertia, Coulomb smoothing of the simulated arm
  /// A start pose with |det J| below this (m^3) is refused as singular (the controller's DLS
  /// threshold, so the controller never starts in its damped mode).
  double singular_manipulability = 1e-3;
  /// Where the case keys came from: start-pose messages name them.
  KeyOrigins origins;
  /// Throws InputError naming the key for values no plant can have (a zero normal, a compliant
  /// sensor without tool mass).
  void validate() const;
};

}  // namespace vsfc
