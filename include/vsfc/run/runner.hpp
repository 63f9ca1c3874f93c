#pragma once
// `vsfc run`: the verified controller on an arm (docs/runner.md).
//
// The loop owns timing, limits and logging; the controller is the HybridController object that
// `simulate` uses, stepped with what the robot reports (encoders, joint rates, the sensor's
// wrench) and nothing else. A RobotPort is the robot: in process (sim), over protocol v2
// (udp://HOST:PORT) or a recorded log (replay:LOG).
//
// The loop's parts have headers of their own, included here for the CLI and the tests: port.hpp
// (the robot), safety.hpp (the limits, Trip), run_config.hpp and realtime.hpp (shared with `vsfc
// plant`), trajectory_log.hpp (reading a log back); calibration.hpp, stop_sequence.hpp and
// run_log.hpp are the loop's own.
#include <cstdint>
#include <string>
#include <vector>

#include "vsfc/case/assemble.hpp"
#include "vsfc/run/port.hpp"
#include "vsfc/run/protocol.hpp"
#include "vsfc/run/realtime.hpp"
#include "vsfc/run/run_config.hpp"
#include "vsfc/run/safety.hpp"
#include "vsfc/run/trajectory_log.hpp"
#include "vsfc/sim/simulator.hpp"

namespace vsfc {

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

}  // namespace vsfc
