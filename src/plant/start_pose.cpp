#include "vsfc/plant/start_pose.hpp"

#include <fmt/format.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <array>
#include <cmath>
#include <deque>
#include <mutex>
#include <string>
#include <utility>

#include "vsfc/plant/plant.hpp"
#include "vsfc/util/errors.hpp"

namespace vsfc {

namespace {

constexpr double kTwoPi = 6.283185307179586;
constexpr double kPi = 3.141592653589793;

/// splitmix64 (Steele, Lea, Flood 2014): a tiny generator whose stream depends only on the seed
/// (std::uniform_real_distribution is not specified to the bit across standard libraries).
struct SplitMix {
  uint64_t s;
  double uniform() {
    uint64_t z = (s += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    z ^= z >> 31;
    return static_cast<double>(z >> 11) * 0x1.0p-53;
  }
};

struct Box {
  VecN lo, hi;
};

Box limit_box(const RobotDescription& d) {
  const int n = static_cast<int>(d.joints.size());
  Box b{VecN(n), VecN(n)};
  for (int i = 0; i < n; ++i) {
    b.lo[i] = d.joints[static_cast<size_t>(i)].q_min_rad;
    b.hi[i] = d.joints[static_cast<size_t>(i)].q_max_rad;
  }
  return b;
}

/// q with each joint moved by whole turns into its literal [q_min, q_max] where a turn does it
/// (the bounded solves clamp to the literal box; a PUMA q3 = pi is -pi there).
VecN literal(const RobotDescription& d, VecN q) {
  for (int i = 0; i < q.size(); ++i) {
    const JointSpec& j = d.joints[static_cast<size_t>(i)];
    if (q[i] >= j.q_min_rad && q[i] <= j.q_max_rad) continue;
    const double k_lo = std::ceil((j.q_min_rad - q[i]) / kTwoPi);
    const double k_hi = std::floor((j.q_max_rad - q[i]) / kTwoPi);
    if (k_lo <= k_hi) q[i] += kTwoPi * (std::abs(k_lo) < std::abs(k_hi) ? k_lo : k_hi);
  }
  return q;
}

Box unbounded(int n) {
  return Box{VecN::Constant(n, -kInf), VecN::Constant(n, kInf)};
}

struct Residual {
  double p = kInf, o = kInf;
  bool on_limit = false;
};

Residual residual_at(const RobotModel& model, RobotData& data, const Eigen::Vector3d& p,
                     const Eigen::Matrix3d& R, const VecN& q, const Box& box) {
  forward_kinematics(model, data, q);
  Residual r;
  r.p = (p - data.T_tool.translation()).norm();
  r.o = rotation_vector(R * data.T_tool.linear().transpose()).norm();
  for (int i = 0; i < q.size(); ++i)
    r.on_limit = r.on_limit || q[i] <= box.lo[i] + 1e-9 || q[i] >= box.hi[i] - 1e-9;
  return r;
}

/// Damped Newton on the pose error (rows = 6) or the position error alone (rows = 3), with q
/// kept in the box: a joint on a bound whose descent direction points out of the box is frozen
/// for the step (an active set), every step is clamped, and no joint moves more than 0.5 rad per
/// step (far starts near singularities would jump otherwise). Returns true on convergence.
bool bounded_newton(const RobotModel& model, RobotData& data, const Eigen::Vector3d& p,
                    const Eigen::Matrix3d& R, int rows, const Box& box, VecN& q) {
  const int n = model.dof();
  q = literal(model.description(), q);
  for (int i = 0; i < n; ++i) q[i] = std::clamp(q[i], box.lo[i], box.hi[i]);
  const double lambda2 = 1e-6;  // the plain solve's damping, squared
  // A start that gains less than 1 % in 40 iterations is stuck (on a limit, or in a local
  // minimum of the residual): converging starts need fewer than 20 iterations in all.
  constexpr int kWindow = 40;
  std::array<double, kWindow> history;
  using JRows = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 6, kMaxDof>;
  using ARows = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 6, 6>;
  using VRows = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 6, 1>;
  for (int it = 0; it < 400; ++it) {
    const Mat6N& J6 = jacobian(model, data, q, Frame::kBase);
    Vec6 e6;
    e6.head<3>() = p - data.T_tool.translation();
    e6.tail<3>() = rotation_vector(R * data.T_tool.linear().transpose());
    if (e6.head<3>().norm() < kPoseTolerance && (rows == 3 || e6.tail<3>().norm() < kPoseTolerance))
      return true;
    const double err = e6.head(rows).norm();
    if (it >= kWindow && err > 0.99 * history[static_cast<size_t>(it % kWindow)]) return false;
    history[static_cast<size_t>(it % kWindow)] = err;
    JRows J = J6.topRows(rows);
    const VRows e = e6.head(rows);
    const VecN g = J.transpose() * e;  // descent direction of |e|^2 / 2
    for (int i = 0; i < n; ++i)
      if ((q[i] <= box.lo[i] && g[i] < 0) || (q[i] >= box.hi[i] && g[i] > 0)) J.col(i).setZero();
    // Damping grows with the error (Sugihara's Levenberg-Marquardt rule): far starts take
    // gradient-like steps, not wild ones along near-singular directions.
    const double damping = lambda2 + 0.05 * e.squaredNorm();
    ARows A = J * J.transpose();
    A.diagonal().array() += damping;
    const VRows y = A.ldlt().solve(e);
    VecN dq(n);
    dq.noalias() = J.transpose() * y;
    double big = 0;  // a loop: GCC 12 warns (falsely) on a vectorised maxCoeff here
    for (int i = 0; i < n; ++i) big = std::max(big, std::abs(dq[i]));
    if (!dq.allFinite()) return false;
    if (big > 0.5) dq *= 0.5 / big;
    for (int i = 0; i < n; ++i) q[i] = std::clamp(q[i] + dq[i], box.lo[i], box.hi[i]);
  }
  return false;
}

/// An in-range solution from start q: the bounded solve, else the unbounded one (which converges
/// from more starts) when whole turns bring it into range. q is the bounded solve's end point
/// when neither gives one.
bool solve_in_range(const RobotModel& model, RobotData& data, const Eigen::Vector3d& p,
                    const Eigen::Matrix3d& R, const Box& box, const VecN& seed, VecN& q) {
  const RobotDescription& d = model.description();
  const VecN q0 = q;
  if (bounded_newton(model, data, p, R, 6, box, q)) {
    wrap_joints(d, seed, q);
    q = literal(d, q);
    return true;
  }
  VecN u = q0;
  if (!bounded_newton(model, data, p, R, 6, unbounded(model.dof()), u)) return false;
  wrap_joints(d, seed, u);
  u = literal(d, u);
  if (!within_limits(d, u)) return false;
  q = u;
  return true;
}

/// The starts of the bounded solves: the seed, `near` (if given), the mid-range pose, then
/// `count` seeded draws. `whole_box`: draws over each joint's full range (unlimited: seed +- pi);
/// else within +-pi of the seed, inside the range.
std::vector<VecN> starts(const RobotDescription& d, const VecN& seed, const VecN& near, int count,
                         uint64_t rng_seed, bool whole_box) {
  const int n = static_cast<int>(d.joints.size());
  std::vector<VecN> out{seed};
  if (near.size() == n) out.push_back(near);
  VecN mid = seed, a(n), b(n);
  for (int i = 0; i < n; ++i) {
    const JointSpec& j = d.joints[static_cast<size_t>(i)];
    if (std::isfinite(j.q_min_rad) && std::isfinite(j.q_max_rad))
      mid[i] = 0.5 * (j.q_min_rad + j.q_max_rad);
    a[i] = whole_box && std::isfinite(j.q_min_rad) ? j.q_min_rad
                                                   : std::max(j.q_min_rad, seed[i] - kPi);
    b[i] = whole_box && std::isfinite(j.q_max_rad) ? j.q_max_rad
                                                   : std::min(j.q_max_rad, seed[i] + kPi);
    if (a[i] > b[i]) {  // the seed lies more than pi outside the range
      a[i] = std::isfinite(j.q_min_rad) ? j.q_min_rad : j.q_max_rad - kTwoPi;
      b[i] = std::isfinite(j.q_max_rad) ? j.q_max_rad : j.q_min_rad + kTwoPi;
    }
  }
  out.push_back(mid);
  SplitMix rng{rng_seed};
  for (int k = 0; k < count; ++k) {
    VecN q(n);
    for (int i = 0; i < n; ++i) q[i] = a[i] + rng.uniform() * (b[i] - a[i]);
    out.push_back(q);
  }
  return out;
}

/// How far q is outside its limits: the largest excess (rad) and its joint.
double worst_excess(const RobotDescription& d, const VecN& q, int& joint) {
  double worst = 0;
  joint = -1;
  for (int i = 0; i < q.size(); ++i) {
    if (joint_in_range(d.joints[static_cast<size_t>(i)], q[i])) continue;
    const double x = -limit_distance(d.joints[static_cast<size_t>(i)], q[i]);
    if (x > worst) worst = x, joint = i;
  }
  return worst;
}

void fill(PoseSolution& s, const VecN& q, const Residual& r) {
  s.q = q;
  s.position_error_m = r.p;
  s.orientation_error_rad = r.o;
  s.limits_active = r.on_limit;
}

/// Why no bounded start converged: the cause, and the best bounded point's residuals in s.
void diagnose(const RobotModel& model, RobotData& data, const Eigen::Vector3d& p,
              const Eigen::Matrix3d& R, const VecN& seed, const std::vector<VecN>& from,
              const VecN* plain, PoseSolution& s) {
  const RobotDescription& d = model.description();
  const int n = model.dof();
  const Box free = unbounded(n);
  double least = kInf;
  bool in_range = false;
  auto consider = [&](VecN q) {
    wrap_joints(d, seed, q);
    int j = -1;
    const double x = worst_excess(d, q, j);
    if (j < 0 && !in_range) {  // whole turns brought an unbounded solution into range
      in_range = true;
      fill(s, q, residual_at(model, data, p, R, q, limit_box(d)));
      s.failure = PoseFailure::kNone;
    }
    if (j >= 0 && x < least) least = x, s.limit_joint = j, s.limit_value_rad = q[j];
  };
  if (plain) consider(*plain);
  for (const VecN& q0 : from) {
    VecN q = q0;
    if (bounded_newton(model, data, p, R, 6, free, q)) consider(q);
  }
  if (in_range) return;
  if (s.limit_joint >= 0) {
    s.failure = PoseFailure::kLimits;
    return;
  }
  s.limit_joint = -1;
  for (const VecN& q0 : from) {
    VecN q = q0;
    if (bounded_newton(model, data, p, R, 3, free, q)) {
      s.failure = PoseFailure::kOrientation;
      return;
    }
  }
  s.failure = PoseFailure::kPosition;
}

}  // namespace

double limit_distance(const JointSpec& j, double q) {
  return std::min(q - j.q_min_rad, j.q_max_rad - q);
}

bool joint_in_range(const JointSpec& j, double q) {
  // Literally inside: in range, without the wrap (whose rounding could push a value on a limit
  // just outside it; a safety monitor calls this for every joint at every tick).
  if (q >= j.q_min_rad && q <= j.q_max_rad) return true;
  const double span = j.q_max_rad - j.q_min_rad;
  if (std::isfinite(span) && span < kTwoPi)
    q = j.q_min_rad + std::fmod(std::fmod(q - j.q_min_rad, kTwoPi) + kTwoPi, kTwoPi);
  return q >= j.q_min_rad && q <= j.q_max_rad;
}

int joints_outside_limits(const RobotDescription& d, const VecN& q) {
  int count = 0;
  for (int i = 0; i < q.size(); ++i)
    if (!joint_in_range(d.joints[static_cast<size_t>(i)], q[i])) ++count;
  return count;
}

bool within_limits(const RobotDescription& d, const VecN& q) {
  return joints_outside_limits(d, q) == 0;
}

bool wrap_joints(const RobotDescription& d, const VecN& seed, VecN& q) {
  bool changed = false;
  for (int i = 0; i < q.size(); ++i) {
    const JointSpec& j = d.joints[static_cast<size_t>(i)];
    const bool limited = std::isfinite(j.q_min_rad) || std::isfinite(j.q_max_rad);
    // A limited joint already in range keeps its value: a start pose that was fine stays.
    if (limited && joint_in_range(j, q[i])) continue;
    // Turns k with q + 2 pi k in range; the one nearest to the seed.
    const double k_near = std::round((seed[i] - q[i]) / kTwoPi);
    const double k_lo =
        std::isfinite(j.q_min_rad) ? std::ceil((j.q_min_rad - q[i]) / kTwoPi) : -kInf;
    const double k_hi =
        std::isfinite(j.q_max_rad) ? std::floor((j.q_max_rad - q[i]) / kTwoPi) : kInf;
    if (k_lo > k_hi) continue;
    const double k = std::clamp(k_near, k_lo, k_hi);
    if (k != 0) {
      q[i] += kTwoPi * k;
      changed = true;
    }
  }
  return changed;
}

namespace {

/// Everything the solve reads, as raw bytes: the chain's kinematics (what forward_kinematics()
/// uses), the joint ranges, the target, the seed and the options. Equal keys give equal solves.
std::string pose_key(const RobotModel& model, const Eigen::Vector3d& p, const Eigen::Matrix3d& R,
                     const VecN& seed, const PoseSolveOptions& opts) {
  std::string k;
  auto put = [&k](const auto* v, size_t count) {
    k.append(reinterpret_cast<const char*>(v), count * sizeof(*v));
  };
  const int n = model.dof(), ns = static_cast<int>(seed.size());
  const int nn = static_cast<int>(opts.near.size());
  put(&n, 1);
  for (int i = 0; i < n; ++i) {
    const RobotModel::Body& b = model.body(i);
    const JointSpec& j = model.description().joints[static_cast<size_t>(i)];
    put(b.R_parent.data(), 9);
    put(b.p_parent.data(), 3);
    put(&j.q_min_rad, 1);
    put(&j.q_max_rad, 1);
  }
  put(model.tool_in_last_body().matrix().data(), 16);
  put(p.data(), 3);
  put(R.data(), 9);
  put(&ns, 1);
  put(seed.data(), static_cast<size_t>(ns));
  put(&nn, 1);
  put(opts.near.data(), static_cast<size_t>(nn));
  put(&opts.random_starts, 1);
  put(&opts.seed, 1);
  return k;
}

/// The last solves of this process. A sweep or an optimizer simulates the same arm from the same
/// start hundreds of times with other gains or environments, and a bounded solve costs up to
/// 10 M instructions; the solve is deterministic, so a hit returns the very doubles it would.
class PoseMemo {
 public:
  bool find(const std::string& key, PoseSolution& out) {
    const std::lock_guard<std::mutex> lock(mu_);
    for (const auto& [k, s] : entries_)
      if (k == key) {
        out = s;
        return true;
      }
    return false;
  }
  void add(std::string key, const PoseSolution& s) {
    const std::lock_guard<std::mutex> lock(mu_);
    for (const auto& e : entries_)
      if (e.first == key) return;  // another thread solved it meanwhile
    entries_.emplace_back(std::move(key), s);
    if (entries_.size() > kCapacity) entries_.pop_front();
  }

 private:
  static constexpr size_t kCapacity = 64;
  std::mutex mu_;
  std::deque<std::pair<std::string, PoseSolution>> entries_;
};

PoseSolution solve_uncached(const RobotModel& model, RobotData& data, const Eigen::Vector3d& p,
                            const Eigen::Matrix3d& R, const VecN& seed,
                            const PoseSolveOptions& opts);

}  // namespace

PoseSolution solve_start_pose(const RobotModel& model, RobotData& data, const Eigen::Vector3d& p,
                              const Eigen::Matrix3d& R, const VecN& seed,
                              const PoseSolveOptions& opts) {
  static PoseMemo memo;
  std::string key = pose_key(model, p, R, seed, opts);
  PoseSolution s;
  if (memo.find(key, s)) return s;
  s = solve_uncached(model, data, p, R, seed, opts);
  memo.add(std::move(key), s);
  return s;
}

namespace {

PoseSolution solve_uncached(const RobotModel& model, RobotData& data, const Eigen::Vector3d& p,
                            const Eigen::Matrix3d& R, const VecN& seed,
                            const PoseSolveOptions& opts) {
  const RobotDescription& d = model.description();
  const int n = model.dof();
  const Box box = limit_box(d);
  PoseSolution s;
  VecN plain = seed;
  const bool plain_ok = inverse_kinematics(model, data, p, R, plain);
  if (plain_ok) {
    wrap_joints(d, seed, plain);
    if (within_limits(d, plain)) {
      fill(s, plain, residual_at(model, data, p, R, plain, box));
      s.failure = PoseFailure::kNone;
      return s;
    }
  }
  const VecN near = literal(d, opts.near.size() == n ? opts.near : seed);
  const std::vector<VecN> from =
      starts(d, seed, opts.near, opts.random_starts, opts.seed, /*whole_box=*/false);
  double nearest = kInf, best_miss = kInf;
  for (const VecN& q0 : from) {
    VecN q = q0;
    const bool conv = solve_in_range(model, data, p, R, box, seed, q);
    const Residual r = residual_at(model, data, p, R, q, box);
    if (conv) {
      const double dist = (q - near).norm();
      if (dist < nearest) {
        nearest = dist;
        fill(s, q, r);
        s.failure = PoseFailure::kNone;
      }
    } else if (!std::isfinite(nearest) && r.p + r.o < best_miss) {
      best_miss = r.p + r.o;
      fill(s, q, r);
    }
  }
  if (std::isfinite(nearest)) return s;
  diagnose(model, data, p, R, seed, from, plain_ok ? &plain : nullptr, s);
  return s;
}

}  // namespace

std::string pose_failure_text(const RobotDescription& d, const PoseSolution& s) {
  const std::string best = fmt::format(
      "best in-range point: position error {} m, orientation error {} rad{}",
      fmt::format("{:.3g}", s.position_error_m), fmt::format("{:.3g}", s.orientation_error_rad),
      s.limits_active ? ", with a joint on its limit" : "");
  switch (s.failure) {
    case PoseFailure::kNone:
      return "solved";
    case PoseFailure::kLimits: {
      const JointSpec& j = d.joints[static_cast<size_t>(s.limit_joint)];
      return fmt::format(
          "the joint limits are the cause: the pose is reachable only with joint '{}' (joint "
          "{}) at {} rad, outside its range [{}, {}] rad; no solution within the limits ({})",
          j.name, s.limit_joint + 1, fmt::format("{:.6g}", s.limit_value_rad),
          format_number(j.q_min_rad), format_number(j.q_max_rad), best);
    }
    case PoseFailure::kOrientation:
      return fmt::format(
          "the orientation is the cause: the position is reachable, but not with the tool's z "
          "along the surface normal into the surface and its x along the task frame's x ({})",
          best);
    case PoseFailure::kPosition:
      break;
  }
  return fmt::format("the position is the cause: the tool point cannot reach it ({})", best);
}

PoseScore score_pose(const RobotModel& model, RobotData& data, const VecN& q, double margin_rad) {
  PoseScore s;
  s.manipulability_m3 = manipulability(jacobian(model, data, q, Frame::kBase));
  s.limit_factor = 1.0;
  for (int i = 0; i < q.size(); ++i) {
    const double dist = limit_distance(model.description().joints[static_cast<size_t>(i)], q[i]);
    s.limit_factor *= std::clamp(dist / margin_rad, 0.0, 1.0);
  }
  s.score_m3 = s.manipulability_m3 * s.limit_factor;
  return s;
}

PoseSearchResult find_start_pose(const RobotModel& model, RobotData& data, const Eigen::Vector3d& p,
                                 const Eigen::Matrix3d& R, const VecN& seed,
                                 const PoseSearchOptions& opts) {
  const RobotDescription& d = model.description();
  const Box box = limit_box(d);
  PoseSearchResult out;
  const std::vector<VecN> from = starts(d, seed, opts.near, opts.starts, opts.seed, true);
  out.starts_tried = static_cast<int>(from.size());
  struct Found {
    VecN q;
    PoseScore score;
  };
  std::vector<Found> found;
  for (const VecN& q0 : from) {
    VecN q = q0;
    if (!solve_in_range(model, data, p, R, box, seed, q)) continue;
    const bool seen = std::any_of(found.begin(), found.end(), [&](const Found& f) {
      return (f.q - q).cwiseAbs().maxCoeff() < 1e-6;
    });
    if (!seen) found.push_back({q, score_pose(model, data, q, opts.margin_rad)});
  }
  out.distinct_solutions = static_cast<int>(found.size());
  if (found.empty()) {
    PoseSolveOptions so;
    so.seed = opts.seed;
    so.near = opts.near;
    out.solution = solve_start_pose(model, data, p, R, seed, so);
    if (out.solution.ok()) {  // the plain solve from the seed found one the starts missed
      out.distinct_solutions = 1;
      out.score = score_pose(model, data, out.solution.q, opts.margin_rad);
    }
    return out;
  }
  size_t pick = 0;
  for (size_t k = 1; k < found.size(); ++k)
    if (found[k].score.score_m3 > found[pick].score.score_m3) pick = k;
  if (opts.near.size() == model.dof()) {
    const double floor_score = opts.near_share * found[pick].score.score_m3;
    double nearest = kInf;
    for (size_t k = 0; k < found.size(); ++k) {
      const double dist = (found[k].q - literal(d, opts.near)).norm();
      if (found[k].score.score_m3 >= floor_score && dist < nearest) nearest = dist, pick = k;
    }
  }
  fill(out.solution, found[pick].q, residual_at(model, data, p, R, found[pick].q, box));
  out.solution.failure = PoseFailure::kNone;
  out.score = found[pick].score;
  return out;
}

}  // namespace vsfc
