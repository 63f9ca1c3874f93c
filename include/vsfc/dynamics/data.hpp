#pragma once
// RobotData: every scratch quantity of the dynamics algorithms, sized once for a model.
// After construction no algorithm allocates (tests/dynamics/no_alloc_test.cpp checks this).
#include <Eigen/Cholesky>
#include <array>

#include "vsfc/model/robot_model.hpp"

namespace vsfc {

/// Switches of the dynamics algorithms.
struct DynamicsOptions {
  bool rotor_inertia = true;  ///< add the reflected rotor inertia Jm G^2 to the diagonal
  bool friction = true;       ///< include viscous and Coulomb joint friction
  /// Coulomb smoothing: 0 uses the exact sign (0 at q' = 0); v > 0 uses tanh(q'/v), which keeps
  /// an ODE right-hand side smooth. rad/s.
  double coulomb_smoothing_rad_s = 0.0;
};

/// Frame in which a wrench or a Jacobian is expressed. In both cases the point is the tool point
/// and rows/entries are ordered (force or linear velocity x y z, moment or angular velocity x y z).
enum class Frame { kBase, kTool };

struct RobotData {
  explicit RobotData(const RobotModel& model);

  int n;
  // Forward kinematics, all in the base frame W (filled by forward_kinematics()).
  std::array<Eigen::Matrix3d, kMaxDof> R;  ///< body frame orientation; z column = joint axis
  std::array<Eigen::Vector3d, kMaxDof> p;  ///< body frame origin (a point on the joint axis), m
  std::array<Eigen::Vector3d, kMaxDof> c;  ///< centre of mass, m
  Eigen::Isometry3d T_tool;                ///< tool frame in W
  /// The q of the frames above: forward_kinematics() skips the work when called again with the
  /// same q (the algorithms call it one after another on the same state).
  VecN fk_q;
  bool fk_valid = false;
  /// R I_com R^T of each body: its inertia about its centre of mass in W axes, for the frames
  /// above. Filled on demand by the dynamics algorithms (rnea and crba share it);
  /// forward_kinematics() clears iw_valid whenever it recomputes the frames.
  std::array<Eigen::Matrix3d, kMaxDof> Iw;
  bool iw_valid = false;
  /// J holds the base-frame Jacobian of the frames above (jacobian() with Frame::kBase then
  /// returns it as is); cleared when the frames are recomputed or J is taken in tool axes.
  bool j_base_valid = false;

  // Recursive Newton-Euler scratch (W frame).
  std::array<Eigen::Vector3d, kMaxDof> w, dw, a, f, m;

  // Composite rigid body scratch (W frame, about the W origin).
  std::array<Eigen::Matrix3d, kMaxDof> Ic;
  std::array<Eigen::Vector3d, kMaxDof> hc;
  std::array<double, kMaxDof> mc;

  // Results (each algorithm writes its own).
  VecN tau;    ///< rnea: joint torques, N m
  VecN g;      ///< gravity(): gravity torques, N m
  VecN tau_f;  ///< friction(): torque that overcomes friction, N m
  VecN qdd;    ///< forward_dynamics(): rad/s^2
  MatN D;      ///< crba(): joint-space inertia, kg m^2
  MatN C;      ///< coriolis_matrix(): Christoffel-form C(q, q'), N m s
  Mat6N J;     ///< jacobian()
  Vec6 Jdqd;   ///< jdot_qdot(): J'(q, q') q', m/s^2 and rad/s^2
  MatN L;      ///< forward_dynamics(): Cholesky factor of D (lower triangle)
  VecN scratch;
};

}  // namespace vsfc
