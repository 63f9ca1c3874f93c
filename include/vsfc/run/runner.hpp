#pragma once
// `vsfc run`: the verified controller on an arm (docs/runner.md).
//
// The loop owns timing, limits and logging; the controller is the HybridController object that
// `simulate` uses, stepped with what the robot reports (encoders, joint rates, the sensor's
// wrench) and nothing else. A RobotPort is the robot: in process (sim), over protocol v1
// (udp://HOST:PORT) or a recorded log (replay:LOG).
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "vsfc/case/assemble.hpp"
#include "vsfc/run/protocol.hpp"
#include "vsfc/run/realtime.hpp"
#include "vsfc/run/run_config.hpp"
#include "vsfc/sim/simulator.hpp"

namespace vsfc {

/// One STATE as the loop sees it.
struct RobotState {
  uint64_t tick = 0;               ///< the robot's position-tick counter
  uint32_t seq = 0;                ///< transport sequence number (0 for in-process)
  uint32_t status = 0;             ///< proto::Status bits
  uint32_t ft_seq = 0;             ///< force-sample counter
  uint32_t rtt_ns = 0;             ///< round trip of the previous exchange, measured by the robot
  VecN q, qd;                      ///< rad, rad/s
  std::array<double, 6> wrench{};  ///< sensor frame, N and N m, as delivered
  uint64_t rx_ns = 0;              ///< host CLOCK_MONOTONIC at receipt
  /// The first field of the STATE that is NaN or Inf (its protocol name, e.g. "tau_applied"),
  /// also one the loop does not use; nullptr when every field is finite.
  const char* non_finite_field = nullptr;
  int non_finite_index = 0;
  double non_finite_value = 0;
  uint32_t fault_reason = 0;  ///< the bridge's FAULT reason (proto::FaultReason), 0: none
};

struct RobotCommand {
  proto::Mode mode = proto::Mode::kTorque;
  VecN tau;  ///< N m
  uint16_t valid_for_ticks = 3;
};

/// The robot as the loop sees it.
class RobotPort {
 public:
  virtual ~RobotPort() = default;
  /// Connects (HELLO with the configuration hash); throws RuntimeFailure with the reason.
  virtual void open() = 0;
  /// Waits up to timeout_ns for the newest STATE; false on timeout.
  virtual bool read(RobotState& s, int64_t timeout_ns) = 0;
  /// Leaves monitoring: commands count from the next state on.
  virtual void enable() = 0;
  /// Sends the answer to the last state read (never retransmitted).
  virtual void write(const RobotCommand& cmd) = 0;
  /// Asks the robot to hold and disable; waits a bounded time for the acknowledgement.
  virtual bool stop(uint32_t reason) = 0;
  /// True when the robot sets the pace (a STATE per tick); false: the loop paces itself.
  virtual bool robot_clocked() const = 0;
  virtual std::string link_text() const { return ""; }
  virtual std::string name() const = 0;
};

/// sim (in-process plant), sim:max (as fast as possible), udp://HOST:PORT, replay:LOG.
std::unique_ptr<RobotPort> make_port(const std::string& url, const Case& c);

/// Why the loop stopped (also the order in which the limits are checked each cycle).
enum class Trip : int {
  kNone = 0,
  kNonFinite = 1,        ///< NaN or Inf in the state or the command
  kStaleSensor = 2,      ///< no new force sample for run.stale_sensor_periods force periods
  kSensorSaturated = 3,  ///< the sensor reports its range
  kForceLimit = 4,       ///< |f| above run.force_limit_N
  kWorkspace = 5,        ///< the tool left the run.workspace_half_size_m box
  kJointLimit = 6,       ///< q outside the arm's joint limits
  kJointVelocity = 7,    ///< |q'| above run.joint_velocity_scale x qd_max
  kTorqueLimit = 8,      ///< the controller asked for more than tau_max
  kTrackingError = 9,    ///< |X_r - X| above run.tracking_error_max_m
  kLinkLost = 10,        ///< no STATE for run.state_timeout_ticks ticks
  kPeerFault = 11,       ///< the robot reports a fault, holds or disabled itself
  kOperator = 12,        ///< Ctrl-C / SIGTERM
  kReplayMismatch = 13,  ///< replay: a command differs from the logged one
};
const char* trip_name(Trip t);

struct RunOptions {
  std::string robot = "sim";
  std::string log;          ///< trajectory CSV (simulate's schema + runner columns)
  double duration_s = -1;   ///< < 0: simulate.duration_s
  std::string rt = "warn";  ///< enforce | warn | off
  bool dry_run = false;     ///< connect and monitor, never enable
  bool quiet = false;
  double monitor_s = 0.2;          ///< monitoring before ENABLE (link check), s
  double replay_tolerance = 1e-9;  ///< replay: |tau - tau_logged| allowed, N m
  std::string profile = "strict";  ///< strict | soft (apply_profile)
  /// Called before ENABLE (never in the loop) with advice, e.g. that the link's measured jitter
  /// does not fit the strict profile. Null: kept in RunReport::preflight only.
  void (*note)(const std::string&) = nullptr;
};

struct RunReport {
  bool completed = false;  ///< ran to the end without a trip
  Trip trip = Trip::kNone;
  std::string reason;  ///< the trip in words, with the values
  long cycles = 0, missed_slots = 0, deadline_misses = 0, log_dropped = 0;
  double t_end_s = 0;
  int64_t wake_p50_ns = 0, wake_p99_ns = 0, wake_max_ns = 0;
  int64_t compute_p50_ns = 0, compute_p99_ns = 0, compute_max_ns = 0;
  int64_t rtt_p50_ns = 0, rtt_p99_ns = 0, rtt_max_ns = 0;
  std::string wake_histogram;  ///< LatencyStats::histogram() of the wake latency
  std::string rt_obtained;     ///< what --rt could do here
  std::string calibration;     ///< what the preflight calibration did
  std::string link;
  std::string fault_dump;  ///< path of LOG.fault.csv when written
  double replay_max_diff = 0;
  std::vector<std::string> warnings;  ///< e.g. a torn last row of the replayed log
  std::string preflight;              ///< what monitoring measured of the link, and advice
};

/// Runs the case on the robot. Exit-status mapping: completed 0, trip 1, link lost / peer fault
/// 3; bad input throws InputError.
RunReport run_robot(const Case& c, const RunOptions& o);

/// Test hooks called at the start and the end of every loop cycle (the allocation test arms its
/// counter between them). Null: none.
void set_run_cycle_hooks(void (*enter)(), void (*leave)());

/// A trajectory CSV read back: simulate's output or a run log (LOG, or LOG.partial after a kill).
struct TrajectoryLog {
  std::vector<TrajectoryRow> rows;
  /// A run log's phase of each row (0 running, 1 unloading, 2 holding, 3 link lost); empty for
  /// simulate's CSV.
  std::vector<int> phase;
  /// A torn last row (a run killed while writing it) is dropped and said here.
  std::vector<std::string> warnings;
};
/// Reads a trajectory CSV written by `simulate` or `run` (by column name). Throws InputError
/// naming the file and line for anything but a torn last row.
TrajectoryLog read_trajectory_log(const std::string& path);
/// The rows only (a torn last row is dropped).
std::vector<TrajectoryRow> read_trajectory_csv(const std::string& path);

}  // namespace vsfc
