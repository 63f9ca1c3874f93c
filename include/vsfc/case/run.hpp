#pragma once
// Case section of `vsfc run` and `vsfc plant` ([run]: limits, watchdogs, stop sequence,
// calibration). docs/runner.md.
#include <vector>

namespace vsfc {

struct RunConfig {
  double force_limit_N = 30.0;  ///< |f| on any task axis (compensated, filtered input), N
  std::vector<double> workspace_half_size_m = {0.05, 0.05, 0.05};  ///< task-frame box, start
  bool check_joint_limits = true;       ///< trip outside the arm's joint limits (modulo 2 pi)
  double joint_velocity_scale = 1.0;    ///< trip at this share of the arm's qd_max
  double tracking_error_max_m = 0.01;   ///< |X_r - X| on any task axis, m
  long stale_sensor_periods = 3;        ///< force periods without a new sample
  long state_timeout_ticks = 3;         ///< runner: position ticks without a STATE
  long command_valid_ticks = 10;        ///< COMMAND expiry: the bridge holds after this
  long hold_ticks = 300;                ///< bridge: ticks of holding before it disables
  double unload_s = 0.2;                ///< stop sequence: force reference ramp to zero, s
  long fault_dump_cycles = 200;         ///< cycles written to LOG.fault.csv on a stop
  double calibrate_s = 0.5;             ///< bias calibration: averaging time, s
  double calibrate_noise_max_N = 0.2;   ///< bias calibration: largest standard deviation
  double calibrate_still_rad_s = 1e-3;  ///< bias calibration: largest joint rate
  double hold_kp_1_per_s2 = 400.0;      ///< bridge hold: joint stiffness (computed torque)
  double hold_kv_1_per_s = 40.0;        ///< bridge hold: joint damping
  double deadline_fraction = 0.5;       ///< a command is late after this share of T_P
  long rt_priority = 80;                ///< SCHED_FIFO priority with --rt enforce|warn
  template <class V>
  void visit(V& v);
};

}  // namespace vsfc
