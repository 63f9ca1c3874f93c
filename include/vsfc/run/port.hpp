#pragma once
// The robot as `vsfc run`'s loop sees it (docs/runner.md): a RobotPort delivers STATEs and takes
// COMMANDs, in process (sim), over protocol v2 (udp://HOST:PORT) or from a recorded log
// (replay:LOG). The loop asks the port, never its type, how it is paced and what it is.
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "vsfc/case/case.hpp"
#include "vsfc/model/robot_model.hpp"
#include "vsfc/run/protocol.hpp"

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
  VecN tau;   ///< N m (kTorque)
  VecN q_d;   ///< joint set-points, rad (kPosition)
  VecN qd_d;  ///< joint rate set-points, rad/s (kPosition)
  uint16_t valid_for_ticks = 3;
};

/// Who sets the loop's pace.
enum class Pacing {
  kRobot,      ///< the robot sends a STATE per tick; the loop answers each
  kHostClock,  ///< the loop sleeps to its own absolute schedule, one T_P per cycle
  kNone,       ///< as fast as the port answers (sim:max, replay)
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
  virtual Pacing pacing() const = 0;
  /// True when the robot sets the pace (a STATE per tick); false: the loop paces itself.
  bool robot_clocked() const { return pacing() == Pacing::kRobot; }
  /// A recording (replay:LOG), not an arm: there is no link to monitor and no sensor to
  /// calibrate, its last state ends the run, and every command is compared with the logged one.
  virtual bool recorded() const { return false; }
  /// A recording: the largest |tau - tau_logged| over the commands written so far, N m.
  virtual double max_command_diff_N_m() const { return 0; }
  /// What opening the port found worth saying (e.g. a torn last row of a replayed log).
  virtual std::vector<std::string> warnings() const { return {}; }
  virtual std::string link_text() const { return ""; }
  virtual std::string name() const = 0;
};

/// sim (in-process plant), sim:max (as fast as possible), udp://HOST:PORT, replay:LOG. Throws
/// InputError for another URL or a log that cannot be replayed.
std::unique_ptr<RobotPort> make_port(const std::string& url, const Case& c);

}  // namespace vsfc
