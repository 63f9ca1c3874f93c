// Keys of the [run] section (include/vsfc/case/run.hpp).
#include "schema_visitors.hpp"
#include "vsfc/case/run.hpp"
#include "vsfc/io/schema.hpp"

namespace vsfc {

using schema::Num;

template <class V>
void RunConfig::visit(V& v) {
  const Num pos{.unit = "", .min = 0, .min_open = true};
  auto num = [&](const char* key, double& x, const char* unit, const char* help) {
    Num s = pos;
    s.unit = unit;
    s.help = help;
    v.number(key, x, s);
  };
  auto ticks = [&](const char* key, long& x, long lo, const char* help, double hi = 1e9) {
    v.integer(key, x, Num{.unit = "", .min = static_cast<double>(lo), .max = hi, .help = help});
  };
  num("force_limit_N", force_limit_N, "N", "trip: |f| on any task axis above this");
  v.list("workspace_half_size_m", workspace_half_size_m,
         Num{.unit = "m",
             .min = 0,
             .min_open = true,
             .help = "trip: the tool point leaves this task-frame box around its start"},
         3);
  v.boolean("check_joint_limits", check_joint_limits,
            "trip when a joint leaves the arm's limits (angles modulo 2 pi)");
  v.number("joint_velocity_scale", joint_velocity_scale,
           Num{.unit = "1",
               .min = 0,
               .max = 1,
               .min_open = true,
               .help = "trip: |q'| above this share of the arm's qd_max"});
  num("tracking_error_max_m", tracking_error_max_m, "m", "trip: |X_r - X| on a task axis");
  ticks("stale_sensor_periods", stale_sensor_periods, 1,
        "trip: force periods without a new force sample");
  // At most 1000: a session must not survive a gap longer than proto::kMaxSeqJump (1024).
  ticks("state_timeout_ticks", state_timeout_ticks, 1,
        "runner: position ticks without a STATE before it stops (link lost)", 1000);
  ticks("command_valid_ticks", command_valid_ticks, 1,
        "COMMAND expiry: ticks after which the bridge holds on its own", 1000);
  ticks("hold_ticks", hold_ticks, 1, "bridge: ticks of holding before it disables");
  v.number("unload_s", unload_s,
           Num{.unit = "s", .min = 0, .help = "stop sequence: force reference ramp to zero"});
  ticks("fault_dump_cycles", fault_dump_cycles, 1, "cycles written to LOG.fault.csv on a stop");
  num("calibrate_s", calibrate_s, "s", "bias calibration: averaging time");
  num("calibrate_noise_max_N", calibrate_noise_max_N, "N",
      "bias calibration: largest standard deviation of a force axis");
  num("calibrate_still_rad_s", calibrate_still_rad_s, "rad/s",
      "bias calibration: largest joint rate (the arm must be still)");
  num("hold_kp_1_per_s2", hold_kp_1_per_s2, "1/s^2", "bridge hold: joint stiffness");
  num("hold_kv_1_per_s", hold_kv_1_per_s, "1/s", "bridge hold: joint damping");
  v.number("deadline_fraction", deadline_fraction,
           Num{.unit = "1",
               .min = 0,
               .max = 1,
               .min_open = true,
               .help = "a command is late after this share of the position period"});
  v.integer("rt_priority", rt_priority,
            Num{.unit = "", .min = 1, .max = 99, .help = "SCHED_FIFO priority (--rt)"});
}

VSFC_SCHEMA_INSTANTIATE(RunConfig)

}  // namespace vsfc
