#pragma once
// The simulated plant: the arm (with model mismatch), the wrist force sensor with the tool, and
// the contact plane. Its ODE right-hand side is smooth within a contact mode; contact making and
// breaking are root functions, and the mode lives in the Plant (never an if on the gap inside the
// RHS). Nothing here allocates after construction.
//
// State y (size state_size()):  q (n, rad) | q' (n, rad/s) |
//   compliant sensor: tool offset from the arm's tool point d (3, m, base frame) and d' (3, m/s) |
//   analog filter: filtered sensor force (3, N, sensor frame).
#include <memory>

#include "vsfc/dynamics/dynamics.hpp"
#include "vsfc/plant/params.hpp"

namespace vsfc {

/// What the sensor hardware delivers before sampling effects: force in the sensor frame (N), the
/// force the tool exerts on the environment after tool gravity/inertia compensation.
struct SensorSignal {
  Eigen::Vector3d force_S = Eigen::Vector3d::Zero();
};

struct JacobianCache;

class Plant {
 public:
  /// The simulator's Jacobian cache for this plant (set while a simulation runs).
  JacobianCache* jacobian_cache = nullptr;

  /// The plant of robot `robot` (the simulated arm: nominal robot with the case's mismatch) with
  /// contact, tool and sensor `p`; with p.servo.enabled, `servo_model` is the servo's own model
  /// of the arm (required then). Throws InputError (p.validate()).
  Plant(const RobotDescription& robot, const PlantParams& p,
        const RobotDescription* servo_model = nullptr);

  int dof() const { return n_; }
  int state_size() const { return nx_; }
  bool compliant() const { return compliant_; }
  bool analog_filter() const { return analog_; }
  const RobotModel& model() const { return *model_; }

  /// Held joint torque (N m), set at each control tick (an arm that takes torques).
  void set_torque(const VecN& tau) { tau_ = tau; }
  const VecN& held_torque() const { return tau_; }
  /// True when the arm runs its own joint servo (params.servo.enabled): set_setpoint, not
  /// set_torque, commands it.
  bool servo() const { return servo_on_; }
  /// The servo's set-point from time t0_s (s) on: q_d(t) = q_d + qd_d (t - t0_s), rad and rad/s.
  void set_setpoint(const VecN& q_d, const VecN& qd_d, double t0_s) {
    sq_ = q_d;
    sqd_ = qd_d;
    st0_ = t0_s;
  }
  /// The servo's torque (N m) at time t (s) and state y: what its drives apply.
  const VecN& servo_torque(double t, const double* y);
  bool in_contact() const { return contact_; }
  /// Moves the contact plane by d_m (m) along its normal, away from the tool when d_m > 0 (a
  /// fault the robot peer injects: the surface gives way).
  void move_surface(double d_m) { p_e_ -= d_m * n_W_; }
  /// Changes the contact mode at an event; records the tangential anchor point.
  void set_contact(bool on, const Eigen::Ref<const Eigen::VectorXd>& y);

  /// ydot = f(t, y) in the current mode (t in s matters only to the servo's set-point ramp).
  /// Returns 0, or 1 (recoverable) if forward dynamics failed.
  int rhs(double t, const double* y, double* ydot);
  /// ydot at y after the held torque changed by dtau (N m), from ydot0 = f(y) under the torque
  /// before: only q'' moves, by D^-1 dtau, with the factor of D that the latest rhs() at this
  /// very y (and contact mode) left. Applies to a torque arm with a rigid sensor and no analog
  /// filter (nothing else in f depends on the torque); returns false otherwise, or when the
  /// latest rhs() was at another state: then call rhs().
  bool derivative_after_torque_change(const double* y, const double* ydot0, const VecN& dtau,
                                      double* ydot);
  /// The same at the start of the current set-point (torque arms: any time).
  int rhs(const double* y, double* ydot) { return rhs(st0_, y, ydot); }
  /// Root functions: [0] while out of contact: penetration (m, > 0 inside);
  /// while in contact: the unclamped normal force (N), whose zero crossing means separation.
  static constexpr int kNumRoots = 1;
  void roots(const double* y, double* g);

  /// The sensor's continuous signal at state y (compensated, noise-free, sensor frame).
  SensorSignal sensor(const double* y);
  /// The same, with the state derivative already known (e.g. from the integrator's dense output).
  SensorSignal sensor(const double* y, const double* ydot);
  /// True contact force the tool exerts on the environment (N, base frame) at y.
  Eigen::Vector3d contact_force(const double* y);
  /// Its exact directional derivative (d/ds) contact_force(y + s ydot) at s = 0 (N/s, base frame)
  /// in the current contact mode: along the trajectory (ydot = rhs(y)), the force's rate. Only
  /// ydot's q, q' and deflection parts matter; its q part need not equal y's q'.
  Eigen::Vector3d contact_force_rate(const double* y, const double* ydot);
  /// Tool contact point (m, base frame) at y.
  Eigen::Vector3d contact_point(const double* y);

  /// A consistent initial state: tool on the surface with its z axis along -normal, pressing
  /// with `force_N` (N) normal force, at rest. Throws InputError if the pose is unreachable or
  /// singular. Puts the plant in contact.
  Eigen::VectorXd equilibrium_state(double force_N, const VecN& q_guess);

  /// The tool `height_m` (m) above the surface, z axis along -normal, at rest, out of contact.
  Eigen::VectorXd approach_state(double height_m, const VecN& q_guess);

  /// Task frame K (columns: x, y tangential; z into the surface) in the base frame.
  const Eigen::Matrix3d& task_frame() const { return R_K_; }

 private:
  struct Forces {
    Eigen::Vector3d contact;  // environment on tool, W
    Eigen::Vector3d spring;   // arm on tool through the sensor (compliant), W
    double normal_unclamped;  // N
    double penetration;       // m
  };
  void evaluate(const double* y, Forces& out);
  /// Compensated sensor force (sensor frame) from evaluated forces and the state derivative.
  Eigen::Vector3d sensor_from(const double* y, const Forces& F, const double* ydot);

  PlantParams p_;  ///< contact, tool and sensor, the arm's dynamics options (read in the RHS)
  std::unique_ptr<RobotModel> model_;
  mutable std::unique_ptr<RobotData> data_;
  int n_, nx_;
  bool compliant_, analog_;
  Eigen::Vector3d n_W_, p_e_;
  Eigen::Matrix3d R_K_;
  VecN tau_;
  bool contact_ = false;
  Eigen::Vector3d anchor_ = Eigen::Vector3d::Zero();
  // The joint servo: its model of the arm, workspace, set-point and torque scratch.
  bool servo_on_ = false;
  std::unique_ptr<RobotModel> servo_model_;
  std::unique_ptr<RobotData> servo_data_;
  VecN sq_, sqd_, sacc_, stau_, tau_max_;
  double st0_ = 0;
  // RHS scratch
  VecN q_, qd_;
  // The state of the latest successful rhs() (its D factor is in data_->L); reset by a contact
  // mode change.
  VecN rhs_q_, rhs_qd_, dqdd_;
  bool rhs_valid_ = false;
  Eigen::VectorXd ydot_scratch_;
};

/// The task frame K in the base frame for a surface normal n (pointing into free space): z = -n
/// (into the surface), x = the base x axis projected onto the plane (the base y axis if the
/// surface is vertical to x), y = z x x. Plant and controller both use it.
Eigen::Matrix3d task_frame_from_normal(const Eigen::Vector3d& surface_normal);

/// Adds a mass (kg) centred at the tool point to the last link of a description, with inertia
/// I_tool (kg m^2, about the tool point, tool-frame axes; zero for a point mass).
void add_point_mass_at_tool(RobotDescription& d, double mass_kg,
                            const Eigen::Matrix3d& I_tool = Eigen::Matrix3d::Zero());

/// Damped least-squares inverse kinematics for a tool pose (position m, rotation) in W.
/// Returns false if it does not converge to 1e-10 m / 1e-10 rad within 200 iterations.
bool inverse_kinematics(const RobotModel& model, RobotData& data, const Eigen::Vector3d& p,
                        const Eigen::Matrix3d& R, VecN& q);

}  // namespace vsfc
