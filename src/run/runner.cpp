// `vsfc run`: ports, the real-time loop, limits, the stop sequence and the log
// (include/vsfc/run/runner.hpp).
#include "vsfc/run/runner.hpp"

#include <fmt/format.h>
#include <sched.h>
#include <sys/mman.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cmath>
#include <csignal>
#include <cstring>
#include <ctime>
#include <exception>
#include <fstream>
#include <iterator>
#include <map>
#include <memory>
#include <sstream>
#include <thread>

#include "vsfc/control/controller.hpp"
#include "vsfc/run/run_log.hpp"
#include "vsfc/run/timing.hpp"
#include "vsfc/util/errors.hpp"
#include "vsfc/util/output.hpp"

namespace vsfc {

// ---------------------------------------------------------------------------------------------
// The loop

namespace {

std::atomic<bool> g_stop_requested{false};
void on_signal(int) {
  g_stop_requested = true;
}

}  // namespace

namespace {
void (*g_enter)() = nullptr;
void (*g_leave)() = nullptr;
}  // namespace
void set_run_cycle_hooks(void (*enter)(), void (*leave)()) {
  g_enter = enter;
  g_leave = leave;
}

RunReport run_robot(const Case& case_in, const RunOptions& o) {
  Case c = case_in;  // with the profile's timeouts
  apply_profile(c, o.profile);
  if (o.rt != "enforce" && o.rt != "warn" && o.rt != "off")
    throw InputError(fmt::format("--rt {}: allowed: enforce, warn, off", o.rt));
  const ControllerParams params = controller_params(c);
  const RobotModel nominal(nominal_description(c));
  if (nominal.dof() != 6) throw InputError("vsfc run drives 6-joint arms");
  const RunConfig& rc = c.run;
  const double TP = params.T_P();
  // o.duration_s < 0: the case's; otherwise the range of simulate.duration_s, (0, 3600] s: the
  // loop reserves its timing samples for the whole run (24 bytes a cycle) before it starts.
  if (!(o.duration_s < 0) && !(o.duration_s > 0 && o.duration_s <= 3600))
    throw InputError(
        fmt::format("--duration {}: allowed (0.0, 3600.0] s (the range of simulate.duration_s)",
                    format_number(o.duration_s)));
  if (!(o.replay_tolerance >= 0 && std::isfinite(o.replay_tolerance)))
    throw InputError(fmt::format(
        "--replay-tolerance {}: allowed [0.0, inf) N m, a finite number (NaN, inf or a negative "
        "tolerance would disable the replay check)",
        format_number(o.replay_tolerance)));
  const double duration = o.duration_s >= 0 ? o.duration_s : c.simulate.duration_s;
  const long K = std::lround(duration / TP);
  const SafetyLimits lim = safety_limits(c, nominal, params, o.profile);
  std::unique_ptr<RobotPort> port = make_port(o.robot, c);
  const bool replay = port->recorded();
  RunReport rep;
  HybridController controller(nominal, params);
  RobotData fk(nominal);
  const bool uncompensated = !c.measurement.compensate_tool_gravity;
  const double m_tool = c.tool.mass_kg;

  port->open();
  // Whatever fails from here on (ENABLE not acknowledged, a log that cannot be written), the
  // bridge is told to hold and disable rather than left waiting.
  struct StopOnThrow {
    RobotPort& port;
    ~StopOnThrow() {
      if (std::uncaught_exceptions() > 0) port.stop(0);
    }
  } stop_on_throw{*port};
  const std::string header = fmt::format(
      "# vsfc run: case={} robot={} duration_s={} T_P_s={} config_hash={:016x}\n",
      c.file.empty() ? "(embedded)" : c.file, port->name(), duration, TP, case_config_hash(c));
  // The ring holds up to 16384 records (29 s at the paper's T_P; about 1 kB each): a writer
  // stalled longer drops rows, counted. Nothing grows while the loop runs.
  LogWriter log(o.log, header, static_cast<size_t>(std::min<long>(K + 16, 1 << 14)));
  // The real-time settings apply to this thread only: the log writer already runs.
  rep.rt_obtained = apply_realtime(o.rt, static_cast<int>(rc.rt_priority));
  g_stop_requested = false;
  auto old_int = std::signal(SIGINT, on_signal);
  auto old_term = std::signal(SIGTERM, on_signal);
  struct RestoreSignals {
    decltype(old_int) i, t;
    ~RestoreSignals() {
      std::signal(SIGINT, i);
      std::signal(SIGTERM, t);
    }
  } restore{old_int, old_term};

  // Tool load predicted at q in the sensor frame (zero when the sensor unit compensates it).
  auto tool_load_S = [&](const VecN& q) {
    if (!uncompensated) return Vec3(Vec3::Zero());
    forward_kinematics(nominal, fk, q);
    return Vec3(-(fk.T_tool.linear().transpose() * (m_tool * nominal.gravity())));
  };

  // What every end of the run leaves: the STOP, the log's trailer and, after a trip, the fault
  // dump (the last cycles and the same trailer), so each stop reason is written down twice.
  RecordRing last(static_cast<size_t>(rc.fault_dump_cycles));
  auto end_log = [&](Trip t, const std::string& trailer) {
    log.finish(trailer);
    rep.log_dropped = log.dropped();
    if (t == Trip::kNone || o.log.empty()) return;
    std::string dump = header + run_record_header() + "\n";
    last.append_csv(dump);
    rep.fault_dump = o.log + ".fault.csv";
    write_file_atomic(rep.fault_dump, dump + trailer);
  };
  // A stop before ENABLE: nothing moved; the bridge is told (it must not wait for ENABLE).
  auto stop_before_enable = [&](Trip t, std::string why) {
    port->stop(static_cast<uint32_t>(t));
    rep.trip = t;
    rep.reason = std::move(why);
    rep.link = port->link_text();
    end_log(t, fmt::format("# end: {} ({}) while monitoring, never enabled: {}\n", trip_name(t),
                           static_cast<int>(t), rep.reason));
    return rep;
  };

  // Monitoring: the link, then the bias calibration (still, out of contact).
  RobotState s;
  const int64_t timeout_ns = static_cast<int64_t>(rc.state_timeout_ticks * TP * 1e9);
  long monitored = 0;
  const long monitor_ticks = std::max(1L, std::lround(o.monitor_s / TP));
  // Monitoring waits longer for a state than the loop does (the bridge may still be starting its
  // stream), but no longer than kMaxSeqJump allows a gap to be.
  const int64_t monitor_wait_ns = std::max<int64_t>(
      timeout_ns, std::min<int64_t>(200000000, static_cast<int64_t>(500 * TP * 1e9)));
  const long cal_ticks = std::lround(rc.calibrate_s / TP);
  const bool can_calibrate = c.simulate.start == "approach" && !replay;
  Vec3 sum = Vec3::Zero(), sum2 = Vec3::Zero(), bias = Vec3::Zero();
  double max_rate = 0;
  long samples = 0;
  uint32_t last_ft = 0;
  const long total_monitor = monitor_ticks + (can_calibrate ? cal_ticks : 0);
  // The link's period jitter while monitoring: what the profile's timeouts must absorb.
  LatencyStats monitor_jitter;
  monitor_jitter.reserve(static_cast<size_t>(total_monitor + 1));
  uint64_t prev_rx = 0, prev_tk = 0;
  for (long k = 0; k < total_monitor && !replay; ++k) {
    if (!port->read(s, monitor_wait_ns))
      return stop_before_enable(
          Trip::kLinkLost, fmt::format("no STATE for {:.1f} ms while monitoring ({} received)",
                                       static_cast<double>(monitor_wait_ns) * 1e-6, monitored));
    if (s.non_finite_field || !s.q.allFinite() || !s.qd.allFinite())
      return stop_before_enable(
          Trip::kNonFinite,
          s.non_finite_field
              ? fmt::format("NaN or Inf in the robot's STATE while monitoring: {}[{}] = {}",
                            s.non_finite_field, s.non_finite_index,
                            format_number(s.non_finite_value))
              : "NaN or Inf in the robot state while monitoring");
    if (port->robot_clocked() && monitored > 0 && s.tick > prev_tk)
      monitor_jitter.add(std::abs(static_cast<int64_t>(s.rx_ns - prev_rx) -
                                  static_cast<int64_t>((s.tick - prev_tk) * TP * 1e9)));
    prev_rx = s.rx_ns, prev_tk = s.tick;
    ++monitored;
    if (port->pacing() == Pacing::kHostClock)
      std::this_thread::sleep_for(std::chrono::nanoseconds(static_cast<int64_t>(TP * 1e9)));
    if (k >= monitor_ticks && s.ft_seq != last_ft) {
      const Vec3 f(s.wrench[0], s.wrench[1], s.wrench[2]);
      const Vec3 x = f - tool_load_S(s.q);
      sum += x, sum2 += x.cwiseProduct(x), ++samples;
      max_rate = std::max(max_rate, s.qd.cwiseAbs().maxCoeff());
    }
    last_ft = s.ft_seq;
  }
  if (monitor_jitter.count() > 0) {
    const double max_ms = static_cast<double>(monitor_jitter.max()) * 1e-6;
    const double limit_ms = static_cast<double>(timeout_ns) * 1e-6;
    rep.preflight = fmt::format(
        "monitoring: {} states, period jitter p99 {:.0f} us, max {:.2f} ms (state timeout {} "
        "ticks = {:.1f} ms, {} profile)",
        monitored, static_cast<double>(monitor_jitter.percentile(99)) * 1e-3, max_ms,
        rc.state_timeout_ticks, limit_ms, o.profile);
    if (max_ms > 0.5 * limit_ms) {
      rep.preflight += fmt::format(
          "; the jitter is more than half the timeout: this host (or the bridge's) is not real "
          "time{}",
          o.profile == "strict"
              ? fmt::format(", and a run will likely stop by link_lost; against a simulated plant "
                            "use --profile soft on both sides ({:.0f} ms timeouts)",
                            kSoftTimeout_s * 1e3)
              : "");
      if (o.note) o.note(rep.preflight);
    }
  }
  auto refuse = [&](const std::string& why) {
    port->stop(0);
    end_log(Trip::kNone, fmt::format("# end: refused before ENABLE: {}\n", why));
    throw RuntimeFailure(why);
  };
  if (can_calibrate) {
    if (samples < 2) refuse("bias calibration: fewer than 2 force samples while monitoring");
    bias = sum / static_cast<double>(samples);
    const Vec3 sd =
        (sum2 / static_cast<double>(samples) - bias.cwiseProduct(bias)).cwiseMax(0).cwiseSqrt();
    if (!(sd.maxCoeff() <= rc.calibrate_noise_max_N && max_rate <= rc.calibrate_still_rad_s))
      refuse(fmt::format(
          "bias calibration refused: force standard deviation [{:.4g}, {:.4g}, {:.4g}] N (at most "
          "run.calibrate_noise_max_N = {} N), largest joint rate {:.3g} rad/s (at most "
          "run.calibrate_still_rad_s = {} rad/s): the arm must be still and out of contact",
          sd[0], sd[1], sd[2], rc.calibrate_noise_max_N, max_rate, rc.calibrate_still_rad_s,
          rc.calibrate_still_rad_s));
    rep.calibration = fmt::format(
        "bias [{:.4f}, {:.4f}, {:.4f}] N from {} samples over {:.2f} s (std [{:.3g}, {:.3g}, "
        "{:.3g}] N), tool load model: {}",
        bias[0], bias[1], bias[2], samples, rc.calibrate_s, sd[0], sd[1], sd[2],
        uncompensated ? fmt::format("{} kg removed by vsfc", m_tool) : "removed by the sensor");
  } else {
    rep.calibration = replay
                          ? "replay: the logged wrench is used as recorded"
                          : "skipped: the case starts in contact (simulate.start = \"contact\"), "
                            "where bias and contact force cannot be told apart; zero bias is "
                            "assumed. On an arm, calibrate before touching (start = approach)";
  }
  if (o.dry_run) {
    port->stop(0);
    rep.completed = true;
    rep.reason = fmt::format("dry run: {} states monitored, never enabled", monitored);
    rep.link = port->link_text();
    end_log(Trip::kNone, "# end: " + rep.reason + "\n");
    return rep;
  }

  // The loop.
  port->enable();
  LatencyStats wake, compute, rtt;
  wake.reserve(static_cast<size_t>(K + 16));
  compute.reserve(static_cast<size_t>(K + 16));
  rtt.reserve(static_cast<size_t>(K + 16));
  RunRecord rec;
  RobotCommand cmd;
  cmd.tau = VecN::Zero(6);
  cmd.valid_for_ticks = static_cast<uint16_t>(rc.command_valid_ticks);
  ControllerInput in;
  in.q = VecN::Zero(6), in.qd = VecN::Zero(6);
  Vec3 p0 = Vec3::Zero();
  uint64_t prev_tick = 0, rx_prev = 0, tick_first = 0;
  uint32_t prev_ft = 0;
  long since_sample = 0, unload_left = -1;
  const long unload_ticks = std::lround(rc.unload_s / TP);
  uint64_t next = proto::now_ns();
  const bool sleep = port->pacing() == Pacing::kHostClock;
  const uint64_t TP_ns = static_cast<uint64_t>(std::llround(TP * 1e9));
  Trip trip = Trip::kNone;
  std::string why;
  bool watchdog_trip = false;  // a peer_fault because the robot's watchdog tripped
  long k = 0;
  // One cycle's log record (and its copy in the fault ring). Time is the robot's clock.
  auto log_cycle = [&](const RobotState& st, const Vec3& p_tool, const VecN& tau_row, uint64_t tick,
                       double wake_us, double compute_us, long missed, int phase) {
    const ControllerSnapshot& snap = controller.snapshot();
    TrajectoryRow& r = rec.row;
    r.t = static_cast<double>(tick - tick_first) * TP;
    r.q = st.q, r.qd = st.qd, r.tau = tau_row;
    r.p_tool = p_tool;
    r.f_true = Vec3::Constant(std::nan(""));  // the robot does not know the true force
    set_force_loop_columns(r, snap);
    r.V = snap.V, r.dV = snap.dV, r.V_dot = std::nan("");
    r.contact = snap.f_m.z() > params.contact_threshold;
    r.saturated = (st.status & proto::kFtSaturated) != 0;
    r.dls = snap.dls;
    r.tau_saturated = snap.saturated_joints;
    rec.cycle = k;
    rec.robot_tick = tick;
    rec.state_seq = st.seq;
    rec.ft_seq = st.ft_seq;
    rec.status = st.status;
    rec.wrench = {st.wrench[0], st.wrench[1], st.wrench[2]};
    rec.wake_us = wake_us;
    rec.compute_us = compute_us;
    rec.rtt_us = static_cast<double>(st.rtt_ns) * 1e-3;
    rec.missed = missed;
    rec.trip = static_cast<int>(trip);
    rec.phase = phase;
    log.push(rec);
    last.push(rec);
    ++rep.cycles;
  };
  for (;; ++k) {
    if (g_enter) g_enter();
    if (sleep) {
      const uint64_t now = proto::now_ns();
      if (now > next + TP_ns) {  // late: skip the slots, never burst
        const uint64_t m = (now - next) / TP_ns;
        rep.missed_slots += static_cast<long>(m);
        next += m * TP_ns;
      }
      proto::sleep_until(next);
    }
    const uint64_t sched = next;
    next += TP_ns;
    if (!port->read(s, timeout_ns)) {
      // The loop ends here: what follows (the reason, the last row) is the stop, not a cycle.
      if (g_leave) g_leave();
      if (replay) break;  // the end of the recording
      const double silence_ms =
          k > 0 ? static_cast<double>(proto::now_ns() - rx_prev) * 1e-6 : timeout_ns * 1e-6;
      const std::string lost = fmt::format(
          "no STATE for {} ticks ({:.1f} ms, the {} profile's state timeout; {:.1f} ms since the "
          "last one) after robot tick {}",
          rc.state_timeout_ticks, rc.state_timeout_ticks * TP * 1e3, o.profile, silence_ms,
          k > 0 ? prev_tick : s.tick);
      if (trip == Trip::kNone) {
        trip = Trip::kLinkLost;
        rep.reason = why = lost;
        rep.t_end_s = k > 0 ? static_cast<double>(prev_tick - tick_first) * TP : 0;
      } else {
        rep.reason += "; then, during the stop sequence, " + lost;
      }
      // The trace of the loss: a row (phase 3) at the tick where the timeout expired, repeating
      // the last state (the link gave nothing newer), commanding nothing.
      if (k == 0) {
        tick_first = s.tick;
        prev_tick = s.tick;
        in.q = s.q, in.qd = s.qd, in.force_sample = true;
        in.force_S = Vec3(s.wrench[0], s.wrench[1], s.wrench[2]) - bias - tool_load_S(s.q);
        controller.reset(in);
      }
      forward_kinematics(nominal, fk, s.q);
      log_cycle(s, Vec3(fk.T_tool.translation()), VecN(VecN::Zero(6)),
                prev_tick + static_cast<uint64_t>(rc.state_timeout_ticks), silence_ms * 1e3, 0,
                rc.state_timeout_ticks - 1, 3);
      break;
    }
    const uint64_t t_rx = proto::now_ns();
    // Wake latency: against this loop's schedule; robot-clocked, the period jitter (the time
    // since the previous state against the robot ticks between them).
    const int64_t lat = sleep ? static_cast<int64_t>(t_rx - sched)
                        : port->robot_clocked() && k > 0
                            ? static_cast<int64_t>(t_rx - rx_prev) -
                                  static_cast<int64_t>((s.tick - prev_tick) * TP_ns)
                            : 0;
    rx_prev = t_rx;
    if (k == 0) tick_first = s.tick;
    const long missed = k == 0 ? 0 : static_cast<long>(s.tick - prev_tick) - 1;
    rep.missed_slots += std::max(0L, missed);
    prev_tick = s.tick;
    in.q = s.q;
    in.qd = s.qd;
    in.force_sample = k == 0 || s.ft_seq != prev_ft;
    prev_ft = s.ft_seq;
    since_sample = in.force_sample ? 0 : since_sample + 1;
    // The tool pose at the measured angles, once per cycle: the tool load, the workspace check
    // and the log use it.
    forward_kinematics(nominal, fk, s.q);
    const Vec3 p_tool = fk.T_tool.translation();
    in.force_S = Vec3(s.wrench[0], s.wrench[1], s.wrench[2]) - bias - tool_load_S(s.q);
    if (k == 0) {
      controller.reset(in);
      p0 = params.R_K.transpose() * p_tool;
    }
    // Missed states: the controller's clock is its tick count, so it steps over them with the
    // last measurement held (bounded by the state timeout).
    for (long m = 0; m < std::min(missed, rc.state_timeout_ticks); ++m) controller.step(in);
    // The limits, in the documented order (the robot's report first, then the command).
    const VecN& tau = state_finite(s, in.force_S) ? controller.step(in) : cmd.tau;
    const Vec3 p = params.R_K.transpose() * p_tool - p0;
    SafetyVerdict v =
        check_safety({s, in.force_S, tau, p, since_sample}, controller.snapshot(), lim);
    Trip t = v.trip;
    if (t == Trip::kPeerFault) watchdog_trip = v.watchdog;
    if (t != Trip::kNone) why = std::move(v.reason);
    if (t == Trip::kNone && g_stop_requested && trip == Trip::kNone) {
      t = Trip::kOperator;
      why = "operator stop (SIGINT or SIGTERM)";
    }
    // A trip starts the stop sequence: with a healthy sensor and link the controller unloads
    // the contact (force reference ramped to zero), then the robot holds and disables; with a
    // sensor, link or robot fault it holds and disables at once.
    const bool sensor_fault = t == Trip::kNonFinite || t == Trip::kStaleSensor ||
                              t == Trip::kSensorSaturated || t == Trip::kPeerFault;
    if (trip == Trip::kNone && t != Trip::kNone) {
      trip = t;
      rep.reason = why;
      rep.t_end_s = static_cast<double>(k) * TP;
      if (!sensor_fault && unload_ticks > 0) {
        controller.begin_unload(rc.unload_s);
        unload_left = unload_ticks + 3;  // the last cycles command zero force
      } else {
        unload_left = 0;
      }
    } else if (trip != Trip::kNone && sensor_fault) {
      unload_left = 0;  // the sensor failed while unloading: hold at once
    }
    if (replay) {
      cmd.tau = tau;
      port->write(cmd);
      if (port->max_command_diff_N_m() > o.replay_tolerance && trip == Trip::kNone) {
        trip = Trip::kReplayMismatch;
        rep.reason = fmt::format(
            "replay: commanded torque differs from the log by {:.3g} N m at "
            "t = {:.4f} s (tolerance {:.3g} N m)",
            port->max_command_diff_N_m(), static_cast<double>(k) * TP, o.replay_tolerance);
        unload_left = 0;
      }
    } else if (unload_left != 0) {
      cmd.mode = proto::Mode::kTorque;
      cmd.tau = tau;
      port->write(cmd);
    } else {
      cmd.mode = proto::Mode::kHold;
      port->write(cmd);
    }
    const uint64_t t_done = proto::now_ns();
    const int64_t comp = static_cast<int64_t>(t_done - t_rx);
    if (comp > static_cast<int64_t>(rc.deadline_fraction * static_cast<double>(TP_ns)))
      ++rep.deadline_misses;
    if (trip == Trip::kNone) {
      wake.add(std::abs(lat));
      compute.add(comp);
      if (s.rtt_ns > 0) rtt.add(s.rtt_ns);
    }
    log_cycle(s, p_tool, cmd.mode == proto::Mode::kHold ? VecN(VecN::Zero(6)) : tau, s.tick,
              static_cast<double>(lat) * 1e-3, static_cast<double>(comp) * 1e-3,
              std::max(0L, missed),
              trip == Trip::kNone ? 0
              : unload_left != 0  ? 1
                                  : 2);
    if (g_leave) g_leave();
    if (trip != Trip::kNone) {
      if (unload_left > 0 && --unload_left > 0) continue;
      break;
    }
    if (k >= K) break;
  }
  // Stop: the robot holds and disables; never an automatic resume.
  const bool acked = port->stop(static_cast<uint32_t>(trip));
  rep.trip = trip;
  if (trip == Trip::kNone) {
    rep.completed = true;
    rep.t_end_s = static_cast<double>(k) * TP;
  } else if (rep.reason.empty()) {
    rep.reason = why;
  }
  if (!acked && trip != Trip::kLinkLost)
    rep.reason += (rep.reason.empty() ? "" : "; ") + std::string("STOP not acknowledged");
  rep.wake_p50_ns = wake.percentile(50), rep.wake_p99_ns = wake.percentile(99);
  rep.wake_max_ns = wake.max();
  rep.wake_histogram = wake.histogram();
  rep.compute_p50_ns = compute.percentile(50), rep.compute_p99_ns = compute.percentile(99);
  rep.compute_max_ns = compute.max();
  rep.rtt_p50_ns = rtt.percentile(50), rep.rtt_p99_ns = rtt.percentile(99);
  rep.rtt_max_ns = rtt.max();
  // A timing limit tripped: say what the link measured, so the stop can be told from jitter.
  if (rep.trip == Trip::kLinkLost || (rep.trip == Trip::kPeerFault && watchdog_trip)) {
    rep.reason += fmt::format(
        "; measured over {} cycles: period jitter p99 {:.0f} us, max {:.2f} ms; compute p99 {:.0f} "
        "us; round trip (robot) p99 {:.0f} us, max {:.2f} ms{}",
        wake.count(), static_cast<double>(rep.wake_p99_ns) * 1e-3,
        static_cast<double>(rep.wake_max_ns) * 1e-6, static_cast<double>(rep.compute_p99_ns) * 1e-3,
        static_cast<double>(rep.rtt_p99_ns) * 1e-3, static_cast<double>(rep.rtt_max_ns) * 1e-6,
        o.profile == "strict" && port->robot_clocked()
            ? fmt::format("; on a host that is not real time use --profile soft on both sides "
                          "({:.0f} ms timeouts, docs/runner.md)",
                          kSoftTimeout_s * 1e3)
            : "");
  }
  rep.link = port->link_text();
  if (replay) {
    rep.replay_max_diff = port->max_command_diff_N_m();
    for (const auto& w : port->warnings()) rep.warnings.push_back(w);
  }
  end_log(trip,
          trip == Trip::kNone
              ? fmt::format("# end: completed, {} cycles, t = {:.4f} s\n", rep.cycles, rep.t_end_s)
              : fmt::format("# end: {} ({}) at t = {:.4f} s: {}\n", trip_name(trip),
                            static_cast<int>(trip), rep.t_end_s, rep.reason));
  return rep;
}

}  // namespace vsfc
