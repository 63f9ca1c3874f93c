#pragma once
// Robot description (what a user or a model file states) and the frozen RobotModel built from it.
//
// Units: SI throughout (m, kg, kg m^2, rad, N m, N m s/rad). Frames:
//   W   the base frame of the robot (called "base" in the CLI and docs). The base transform places
//       the chain's first frame in W; gravity is given in W.
//   L_i the link frame of link i (standard DH: frame {i} at the distal end of link i; modified DH:
//       frame {i} on joint axis i; URDF: the child link frame of joint i). Link inertial data are
//       given in L_i.
//   T   the tool frame, placed on the last link frame by the tool transform.
// Inertia 6-vectors are ordered [Ixx Iyy Izz Ixy Iyz Ixz] (Corke's toolbox order), about the centre
// of mass, axes parallel to L_i.
#include <Eigen/Geometry>
#include <limits>
#include <string>
#include <vector>

namespace vsfc {

/// Largest number of joints a chain may have. Fixed-capacity Eigen types of this size never touch
/// the heap, which keeps every algorithm allocation-free.
inline constexpr int kMaxDof = 12;

using VecN = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxDof, 1>;
using MatN = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kMaxDof, kMaxDof>;
using Mat6N = Eigen::Matrix<double, 6, Eigen::Dynamic, 0, 6, kMaxDof>;
using Vec6 = Eigen::Matrix<double, 6, 1>;

inline constexpr double kInf = std::numeric_limits<double>::infinity();

/// Mass properties of one link, in its link frame L_i.
struct LinkInertia {
  double mass_kg = 0.0;
  Eigen::Vector3d com_m = Eigen::Vector3d::Zero();          ///< centre of mass in L_i
  Eigen::Matrix3d inertia_kg_m2 = Eigen::Matrix3d::Zero();  ///< about the com, L_i axes
};

/// Inertia (kg m^2) of a point mass (kg) at r (m) about the origin: m (|r|^2 I - r r^T), the
/// parallel-axis term.
Eigen::Matrix3d parallel_axis(double mass_kg, const Eigen::Vector3d& r);

/// Builds the symmetric 3x3 inertia from [Ixx Iyy Izz Ixy Iyz Ixz].
Eigen::Matrix3d inertia_from_6(const Eigen::Matrix<double, 6, 1>& I);
/// The inverse of inertia_from_6.
Eigen::Matrix<double, 6, 1> inertia_to_6(const Eigen::Matrix3d& I);

/// One revolute joint and the link it moves.
/// Kinematics: T(L_{i-1}, L_i)(q) = pre * Rot(axis, q + offset) * post.
///   standard DH:  pre = I, axis = z, post = Tz(d) Tx(a) Rx(alpha)
///   modified DH:  pre = Rx(alpha) Tx(a) Tz(d), axis = z, post = I
///   URDF:         pre = joint origin, axis = joint axis, post = I
/// Actuator data are motor-side, as in Corke's toolbox: joint-side rotor inertia Jm G^2, viscous
/// friction B G^2 q', Coulomb |G| Tc+ for q' > 0 and |G| Tc- for q' < 0 (Tc- is negative).
struct JointSpec {
  std::string name;
  Eigen::Isometry3d pre = Eigen::Isometry3d::Identity();
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();  ///< unit vector in the frame after `pre`
  Eigen::Isometry3d post = Eigen::Isometry3d::Identity();
  double offset_rad = 0.0;
  LinkInertia link;
  double rotor_inertia_kg_m2 = 0.0;          ///< Jm, motor side
  double gear_ratio = 1.0;                   ///< G, motor turns per joint turn (sign = direction)
  double viscous_motor_N_m_s_per_rad = 0.0;  ///< B, motor side
  double coulomb_pos_motor_N_m = 0.0;        ///< Tc+, motor side, >= 0
  double coulomb_neg_motor_N_m = 0.0;        ///< Tc-, motor side, <= 0
  double q_min_rad = -kInf, q_max_rad = kInf;
  double qd_max_rad_s = kInf;  ///< joint speed limit (symmetric)
  double tau_max_N_m = kInf;   ///< joint-side torque limit (symmetric)
};

/// The user-facing description of a serial chain of revolute joints.
struct RobotDescription {
  std::string name;
  std::string source;      ///< where the data come from (citation or file path)
  bool estimated = false;  ///< true when the dynamic data are estimates, not published values
  std::vector<JointSpec> joints;
  Eigen::Isometry3d base = Eigen::Isometry3d::Identity();  ///< first chain frame in W
  Eigen::Isometry3d tool = Eigen::Isometry3d::Identity();  ///< T in the last link frame
  Eigen::Vector3d gravity_m_s2{0.0, 0.0, -9.81};           ///< in W
};

enum class DhConvention { kStandard, kModified };

/// One row of a DH table (lengths in m, angles in rad) plus the link's data.
struct DhRow {
  double d_m = 0.0, a_m = 0.0, alpha_rad = 0.0, offset_rad = 0.0;
};

/// Fills pre/axis/post of `joint` from a DH row in the given convention.
void set_dh_kinematics(JointSpec& joint, const DhRow& row, DhConvention convention);

/// The frozen model: built once from a description, never changed. All scratch space lives in
/// RobotData. Internally each body gets a frame with its joint axis along z and its origin on the
/// axis, so that every algorithm works with z rotations only; the user's link frames are recovered
/// through fixed offsets.
class RobotModel {
 public:
  /// Validates the description (finite numbers, unit axes, positive semidefinite inertias, limits
  /// ordered, 1..kMaxDof joints) and throws vsfc::InputError naming the offending joint and field.
  explicit RobotModel(RobotDescription description);

  int dof() const { return n_; }
  const RobotDescription& description() const { return desc_; }
  const std::string& name() const { return desc_.name; }

  // Internal per-body data (frame B_i: z = joint axis, origin on the axis).
  struct Body {
    Eigen::Matrix3d R_parent;  ///< rotation of B_i at q = 0 relative to B_{i-1} (or W for i = 0)
    Eigen::Vector3d p_parent;  ///< origin of B_i in B_{i-1} (or W)
    double mass_kg;
    Eigen::Vector3d com_m;        ///< in B_i
    Eigen::Matrix3d inertia_com;  ///< about the com, B_i axes
    Eigen::Isometry3d B_to_link;  ///< link frame L_i in B_i
    double rotor_joint_kg_m2;     ///< Jm G^2
    double viscous_joint;         ///< B G^2, N m s/rad
    double coulomb_pos_joint;     ///< |G| Tc+, N m
    double coulomb_neg_joint;     ///< |G| Tc-, N m (negative)
    // Structure of the data above, found by exact tests on their entries (set by the
    // constructor), for the kinematics and dynamics kernels: a product with an exact 0 or 1 is
    // skipped, which changes no result but the sign of a zero.
    enum class Rotation : unsigned char {
      kIdentity,  ///< R_parent = 1
      kAboutX,    ///< R_parent = [1 0 0; 0 c -s; 0 s c] (DH alpha; URDF rpy (a, 0, 0))
      kGeneral,
    };
    Rotation r_parent_kind;
    unsigned char p_parent_nonzero;  ///< bit k set: p_parent[k] != 0
    unsigned char com_nonzero;       ///< bit k set: com_m[k] != 0
    bool inertia_diagonal;           ///< the off-diagonal entries of inertia_com are exactly 0
  };
  const Body& body(int i) const { return bodies_[static_cast<size_t>(i)]; }
  /// Tool frame T in the last body frame B_{n-1}.
  const Eigen::Isometry3d& tool_in_last_body() const { return tool_in_last_; }
  const Eigen::Vector3d& gravity() const { return desc_.gravity_m_s2; }

 private:
  RobotDescription desc_;
  int n_ = 0;
  std::vector<Body> bodies_;
  Eigen::Isometry3d tool_in_last_;
};

}  // namespace vsfc
