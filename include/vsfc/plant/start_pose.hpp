#pragma once
// Start poses within joint limits: the inverse kinematics of a tool pose (position m, rotation,
// both in the base frame W) that keeps every limited joint inside [q_min, q_max] (rad), and the
// search `vsfc pose` makes over the free parameters (IK branches; the self-motion of n > 6
// joints) for a pose far from singularities and limits. Deterministic: the extra starts come
// from a seeded splitmix64 generator, never from a random device.
#include <cstdint>
#include <string>
#include <vector>

#include "vsfc/dynamics/dynamics.hpp"

namespace vsfc {

/// Why a start-pose solve has no answer.
enum class PoseFailure {
  kNone,         ///< solved: residual below the tolerance, every joint within its limits
  kLimits,       ///< the pose is reachable, but only with some joint outside its range
  kOrientation,  ///< the tool point can reach the position, not with the tool's orientation
  kPosition,     ///< the tool point cannot reach the position (not even with any orientation)
};

/// The result of a solve. On failure, q and the residuals are the best point of the bounded
/// solves (smallest position + orientation error), and the limit fields name the joint that the
/// nearest out-of-range solution (kLimits) puts outside its range.
struct PoseSolution {
  VecN q;                               ///< joint angles, rad (size n)
  double position_error_m = kInf;       ///< |p - p_tool(q)|, m
  double orientation_error_rad = kInf;  ///< |rotation_vector(R R_tool(q)^T)|, rad
  PoseFailure failure = PoseFailure::kPosition;
  bool limits_active = false;  ///< at the best point some joint is on its limit (within 1e-9 rad)
  int limit_joint = -1;        ///< kLimits: the joint (0-based) furthest outside its range
  double limit_value_rad = 0;  ///< kLimits: its value at that solution, rad
  bool ok() const { return failure == PoseFailure::kNone; }
};

/// Converged means both residuals below this (m, rad), as the plain solve.
inline constexpr double kPoseTolerance = 1e-10;

struct PoseSolveOptions {
  int random_starts = 24;  ///< seeded starts (in the limit box, within +-pi of the seed)
  uint64_t seed = 1;       ///< seed of those starts (splitmix64)
  /// Pick the in-range solution nearest (Euclidean, rad) to this; empty: to the seed. For a
  /// 6-joint arm it chooses between IK branches; for n > 6 along the self-motion too.
  VecN near;
};

/// True when joint angle q (rad) is within [q_min_rad, q_max_rad] (infinite bounds: unlimited).
/// As the run-time safety monitor reads encoders (run/safety.cpp), an angle is compared modulo
/// 2 pi when the range is narrower than a turn: the PUMA's nominal q3 = pi is -pi, in range.
bool joint_in_range(const JointSpec& j, double q);
/// How many joints of q are outside their ranges (joint_in_range), 0..n.
int joints_outside_limits(const RobotDescription& d, const VecN& q);
/// True when every joint of q is in range (joint_in_range).
bool within_limits(const RobotDescription& d, const VecN& q);

/// Moves each joint that is out of range by whole turns (2 pi, which leaves the kinematics
/// unchanged) to the value nearest to seed[i] inside its range; unlimited joints to within pi of
/// seed[i]. A joint in range, or with no turn inside its range, keeps its value. Returns true if
/// q changed.
bool wrap_joints(const RobotDescription& d, const VecN& seed, VecN& q);

/// The start-pose solve. First the plain solve inverse_kinematics() (plant/plant.hpp) from the
/// seed, whose answer is kept when, after wrap_joints(), it is inside the limits (so a start pose
/// that was fine before stays the same). Else projected damped Newton, clamped to the limit box
/// with an active set, from the seed, the mid-range pose and `random_starts` seeded starts; the
/// in-range solution nearest to `near` (or the seed) wins. Without one, finds the cause:
/// unbounded solves that converge (kLimits), a position-only solve that converges
/// (kOrientation), else kPosition.
PoseSolution solve_start_pose(const RobotModel& model, RobotData& data, const Eigen::Vector3d& p,
                              const Eigen::Matrix3d& R, const VecN& seed,
                              const PoseSolveOptions& opts = {});

/// One sentence on a failed solve (what is unreachable, the residuals at the best point in m and
/// rad, and for kLimits the joint by name with its value and range in rad).
std::string pose_failure_text(const RobotDescription& d, const PoseSolution& s);

/// Distance (rad) of joint i to its nearest limit (inf for an unlimited joint; negative outside).
double limit_distance(const JointSpec& j, double q);

/// The measure `vsfc pose` ranks poses by: Yoshikawa's manipulability sqrt(det J J^T) (m^3)
/// times prod_i min(1, d_i / margin_rad), d_i the distance of joint i to its nearest limit (a
/// joint closer than margin_rad to a limit scales the score down linearly, to 0 on the limit).
struct PoseScore {
  double manipulability_m3 = 0;
  double limit_factor = 0;  ///< the product, in [0, 1]
  double score_m3 = 0;      ///< manipulability_m3 * limit_factor
};
PoseScore score_pose(const RobotModel& model, RobotData& data, const VecN& q, double margin_rad);

struct PoseSearchOptions {
  int starts = 96;          ///< seeded starts (uniform in the limit box; unlimited: +-pi)
  uint64_t seed = 1;        ///< seed of the starts (splitmix64)
  double margin_rad = 0.2;  ///< limit margin of score_pose()
  VecN near;                ///< empty: rank by the score alone
  double near_share = 0.5;  ///< with `near`: the nearest of the poses scoring >= share x best
};

struct PoseSearchResult {
  PoseSolution solution;  ///< the chosen pose (or the failure and its cause)
  PoseScore score;
  int starts_tried = 0;
  int distinct_solutions = 0;  ///< distinct in-range solutions found (1e-6 rad apart)
};

/// `vsfc pose`: every start (the seed, `near`, the mid-range pose, then the seeded ones) solved
/// with the bounded solve; the distinct in-range solutions ranked by score_pose(). On no
/// solution, the failure and its cause as solve_start_pose() finds them.
PoseSearchResult find_start_pose(const RobotModel& model, RobotData& data, const Eigen::Vector3d& p,
                                 const Eigen::Matrix3d& R, const VecN& seed,
                                 const PoseSearchOptions& opts = {});

}  // namespace vsfc
