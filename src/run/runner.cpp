// `vsfc run`: the real-time loop (include/vsfc/run/runner.hpp). Shaped as libfranka's control
// loop: setup, monitoring, calibration, ENABLE, the cycle loop, the stop. The ports, the limits,
// the calibration, the stop sequence and the log are units of their own (port.hpp, safety.hpp,
// calibration.hpp, stop_sequence.hpp, run_log.hpp).
#include "vsfc/run/runner.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <exception>
#include <memory>
#include <thread>

#include "vsfc/case/assemble.hpp"
#include "vsfc/control/controller.hpp"
#include "vsfc/plant/start_pose.hpp"
#include "vsfc/run/calibration.hpp"
#include "vsfc/run/run_log.hpp"
#include "vsfc/run/stop_sequence.hpp"
#include "vsfc/run/timing.hpp"
#include "vsfc/util/errors.hpp"
#include "vsfc/util/output.hpp"

namespace vsfc {

namespace {

std::atomic<bool> g_stop_requested{false};
void on_signal(int) {
  g_stop_requested = true;
}

void (*g_enter)() = nullptr;
void (*g_leave)() = nullptr;

// The case with the profile's timeouts and what the run derives from it, checked in this order
// before anything is connected.
struct Setup {
  Setup(const Case& case_in, const RunOptions& o)
      : c(profiled(case_in, o)), params(controller_params(c)), nominal(nominal_description(c)) {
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
    // A replay compares the logged torques with the controller's; a set-point arm commands none
    // and its log has no set-point columns yet.
    if (o.robot.rfind("replay:", 0) == 0 && c.robot.interface != "torque")
      throw InputError(fmt::format(
          "{}: robot.interface = \"{}\": --robot replay:LOG compares commanded torques, and an "
          "arm that takes joint set-points is commanded none; replay supports robot.interface = "
          "\"torque\" only",
          c.where("robot.interface"), clip_text(c.robot.interface)));
    duration_s = o.duration_s >= 0 ? o.duration_s : c.simulate.duration_s;
    K = std::lround(duration_s / params.T_P());
  }
  static Case profiled(const Case& case_in, const RunOptions& o) {
    Case c = case_in;
    apply_profile(c, o.profile);
    if (o.rt != "enforce" && o.rt != "warn" && o.rt != "off")
      throw InputError(fmt::format("--rt {}: allowed: enforce, warn, off", o.rt));
    return c;
  }

  Case c;
  ControllerParams params;
  RobotModel nominal;
  double duration_s = 0;
  long K = 0;  ///< position ticks to run
};

// Connects on construction; whatever fails from then on (ENABLE not acknowledged, a log that
// cannot be written), the bridge is told to hold and disable rather than left waiting.
struct OpenPort {
  explicit OpenPort(RobotPort& p) : port(p) { port.open(); }
  ~OpenPort() {
    if (std::uncaught_exceptions() > 0) port.stop(0);
  }
  RobotPort& port;
};

// SIGINT and SIGTERM ask for an operator stop while the run lasts.
struct SignalGuard {
  SignalGuard() {
    g_stop_requested = false;
    old_int = std::signal(SIGINT, on_signal);
    old_term = std::signal(SIGTERM, on_signal);
  }
  ~SignalGuard() {
    std::signal(SIGINT, old_int);
    std::signal(SIGTERM, old_term);
  }
  void (*old_int)(int) = nullptr;
  void (*old_term)(int) = nullptr;
};

class Run {
 public:
  Run(const Case& case_in, const RunOptions& o);
  /// Monitoring before ENABLE: the link must deliver finite states; collects the calibration's
  /// samples. False: it stopped the run (the report says why).
  bool monitor();
  /// The bias from the monitoring's samples; throws RuntimeFailure when it refuses.
  void calibrate();
  RunReport dry_run();
  const RunReport& report() const { return rep_; }
  void enable();
  /// One cycle of the loop; false when the loop ends.
  bool cycle();
  /// The stop: STOP, the report's numbers, the log's trailer and the fault dump.
  RunReport stop();

 private:
  Vec3 tool_load_S(const VecN& q);
  void end_log(Trip t, const std::string& trailer);
  void stop_before_enable(Trip t, std::string why);
  [[noreturn]] void refuse(const std::string& why);
  void report_jitter(const LatencyStats& jitter);
  uint64_t pace();
  int64_t wake_latency(uint64_t t_rx, uint64_t sched) const;
  long take_state();
  void check(const VecN& tau);
  void command(const VecN& tau);
  void account(int64_t lat, int64_t comp);
  void lose_link();
  void log_cycle(const VecN& tau_row, uint64_t tick, double wake_us, double compute_us, long missed,
                 int phase);

  const RunOptions& o_;
  const Setup setup_;
  const Case& c_ = setup_.c;
  const RunConfig& rc_ = setup_.c.run;
  const ControllerParams& params_ = setup_.params;
  const RobotModel& nominal_ = setup_.nominal;
  const int n_ = nominal_.dof();  // joints of every state, command and log row
  const double TP_ = params_.T_P();
  const uint64_t TP_ns_ = static_cast<uint64_t>(std::llround(TP_ * 1e9));
  const SafetyLimits lim_;
  std::unique_ptr<RobotPort> port_;
  RunReport rep_;
  HybridController controller_;
  RobotData fk_;
  const bool uncompensated_ = !c_.measurement.compensate_tool_gravity;
  const double m_tool_ = c_.tool.mass_kg;
  OpenPort open_;
  const std::string header_;
  LogWriter log_;
  const std::string rt_obtained_;  // the real-time settings apply to this thread only
  SignalGuard signals_;
  // What every end of the run leaves: the STOP, the log's trailer and, after a trip, the fault
  // dump (the last cycles and the same trailer), so each stop reason is written down twice.
  RecordRing last_;

  // Monitoring and calibration.
  RobotState s_;  // the newest state (monitoring's last one until the loop reads)
  const int64_t timeout_ns_ = static_cast<int64_t>(rc_.state_timeout_ticks * TP_ * 1e9);
  const bool can_calibrate_ = c_.simulate.start == "approach" && !port_->recorded();
  long monitored_ = 0;
  BiasCalibration calibration_;
  Vec3 bias_ = Vec3::Zero();

  // The loop.
  LatencyStats wake_, compute_, rtt_;
  RunRecord rec_;
  RobotCommand cmd_;
  ControllerInput in_;
  Vec3 p_tool_ = Vec3::Zero(), p0_ = Vec3::Zero();  // tool point (base frame), its start (task)
  uint64_t prev_tick_ = 0, rx_prev_ = 0, tick_first_ = 0, next_ = 0;
  uint32_t prev_ft_ = 0;
  long since_sample_ = 0;
  StopSequence stop_{std::lround(rc_.unload_s / TP_)};
  const bool sleep_ = port_->pacing() == Pacing::kHostClock;
  std::string why_;             // the latest trip's reason
  bool watchdog_trip_ = false;  // a peer_fault because the robot's watchdog tripped
  long k_ = 0;
};

Run::Run(const Case& case_in, const RunOptions& o)
    : o_(o),
      setup_(case_in, o),
      lim_(safety_limits(c_, nominal_, params_, o.profile)),
      port_(make_port(o.robot, c_)),
      controller_(nominal_, params_),
      fk_(nominal_),
      open_(*port_),
      header_(
          fmt::format("# vsfc run: case={} robot={} duration_s={} T_P_s={} config_hash={:016x}\n",
                      c_.file.empty() ? "(embedded)" : c_.file, port_->name(), setup_.duration_s,
                      TP_, case_config_hash(c_))),
      // The ring holds up to 16384 records (29 s at the paper's T_P; about 1 kB each): a writer
      // stalled longer drops rows, counted. Nothing grows while the loop runs.
      log_(o.log, header_, setup_.nominal.dof(),
           static_cast<size_t>(std::min<long>(setup_.K + 16, 1 << 14))),
      rt_obtained_(apply_realtime(o.rt, static_cast<int>(rc_.rt_priority))),
      last_(static_cast<size_t>(rc_.fault_dump_cycles)) {
  rep_.rt_obtained = rt_obtained_;
}

// Tool load predicted at q in the sensor frame (zero when the sensor unit compensates it).
Vec3 Run::tool_load_S(const VecN& q) {
  if (!uncompensated_) return Vec3(Vec3::Zero());
  forward_kinematics(nominal_, fk_, q);
  return Vec3(-(fk_.T_tool.linear().transpose() * (m_tool_ * nominal_.gravity())));
}

void Run::end_log(Trip t, const std::string& trailer) {
  log_.finish(trailer);
  rep_.log_dropped = log_.dropped();
  if (t == Trip::kNone || o_.log.empty()) return;
  std::string dump = header_ + run_record_header(setup_.nominal.dof()) + "\n";
  last_.append_csv(dump);
  rep_.fault_dump = o_.log + ".fault.csv";
  write_file_atomic(rep_.fault_dump, dump + trailer);
}

// A stop before ENABLE: nothing moved; the bridge is told (it must not wait for ENABLE).
void Run::stop_before_enable(Trip t, std::string why) {
  port_->stop(static_cast<uint32_t>(t));
  rep_.trip = t;
  rep_.reason = std::move(why);
  rep_.link = port_->link_text();
  end_log(t, fmt::format("# end: {} ({}) while monitoring, never enabled: {}\n", trip_name(t),
                         static_cast<int>(t), rep_.reason));
}

void Run::refuse(const std::string& why) {
  port_->stop(0);
  end_log(Trip::kNone, fmt::format("# end: refused before ENABLE: {}\n", why));
  throw RuntimeFailure(why);
}

bool Run::monitor() {
  const long monitor_ticks = std::max(1L, std::lround(o_.monitor_s / TP_));
  // Monitoring waits longer for a state than the loop does (the bridge may still be starting its
  // stream), but no longer than kMaxSeqJump allows a gap to be.
  const int64_t monitor_wait_ns = std::max<int64_t>(
      timeout_ns_, std::min<int64_t>(200000000, static_cast<int64_t>(500 * TP_ * 1e9)));
  const long cal_ticks = std::lround(rc_.calibrate_s / TP_);
  const long total_monitor = monitor_ticks + (can_calibrate_ ? cal_ticks : 0);
  // The link's period jitter while monitoring: what the profile's timeouts must absorb.
  LatencyStats jitter;
  jitter.reserve(static_cast<size_t>(total_monitor + 1));
  uint64_t prev_rx = 0, prev_tk = 0;
  uint32_t last_ft = 0;
  for (long k = 0; k < total_monitor && !port_->recorded(); ++k) {
    if (!port_->read(s_, monitor_wait_ns)) {
      stop_before_enable(Trip::kLinkLost,
                         fmt::format("no STATE for {:.1f} ms while monitoring ({} received)",
                                     static_cast<double>(monitor_wait_ns) * 1e-6, monitored_));
      return false;
    }
    if (s_.non_finite_field || !s_.q.allFinite() || !s_.qd.allFinite()) {
      stop_before_enable(
          Trip::kNonFinite,
          s_.non_finite_field
              ? fmt::format("NaN or Inf in the robot's STATE while monitoring: {}[{}] = {}",
                            s_.non_finite_field, s_.non_finite_index,
                            format_number(s_.non_finite_value))
              : "NaN or Inf in the robot state while monitoring");
      return false;
    }
    if (port_->robot_clocked() && monitored_ > 0 && s_.tick > prev_tk)
      jitter.add(std::abs(static_cast<int64_t>(s_.rx_ns - prev_rx) -
                          static_cast<int64_t>((s_.tick - prev_tk) * TP_ * 1e9)));
    prev_rx = s_.rx_ns, prev_tk = s_.tick;
    ++monitored_;
    if (port_->pacing() == Pacing::kHostClock)
      std::this_thread::sleep_for(std::chrono::nanoseconds(static_cast<int64_t>(TP_ * 1e9)));
    if (k >= monitor_ticks && s_.ft_seq != last_ft)
      calibration_.add(Vec3(s_.wrench[0], s_.wrench[1], s_.wrench[2]) - tool_load_S(s_.q), s_.qd);
    last_ft = s_.ft_seq;
  }
  report_jitter(jitter);
  return true;
}

// What monitoring measured of the link, and advice when it does not fit the profile.
void Run::report_jitter(const LatencyStats& jitter) {
  if (jitter.count() == 0) return;
  const double max_ms = static_cast<double>(jitter.max()) * 1e-6;
  const double limit_ms = static_cast<double>(timeout_ns_) * 1e-6;
  rep_.preflight = fmt::format(
      "monitoring: {} states, period jitter p99 {:.0f} us, max {:.2f} ms (state timeout {} "
      "ticks = {:.1f} ms, {} profile)",
      monitored_, static_cast<double>(jitter.percentile(99)) * 1e-3, max_ms,
      rc_.state_timeout_ticks, limit_ms, o_.profile);
  if (max_ms > 0.5 * limit_ms) {
    rep_.preflight += fmt::format(
        "; the jitter is more than half the timeout: this host (or the bridge's) is not real "
        "time{}",
        o_.profile == "strict"
            ? fmt::format(", and a run will likely stop by link_lost; against a simulated plant "
                          "use --profile soft on both sides ({:.0f} ms timeouts)",
                          kSoftTimeout_s * 1e3)
            : "");
    if (o_.note) o_.note(rep_.preflight);
  }
}

void Run::calibrate() {
  if (!can_calibrate_) {
    rep_.calibration = port_->recorded()
                           ? "replay: the logged wrench is used as recorded"
                           : "skipped: the case starts in contact (simulate.start = \"contact\"), "
                             "where bias and contact force cannot be told apart; zero bias is "
                             "assumed. On an arm, calibrate before touching (start = approach)";
    return;
  }
  const BiasCalibration::Result r =
      calibration_.finish(rc_.calibrate_noise_max_N, rc_.calibrate_still_rad_s);
  if (!r.ok) refuse(r.refusal);
  bias_ = r.bias;
  rep_.calibration = fmt::format(
      "bias [{:.4f}, {:.4f}, {:.4f}] N from {} samples over {:.2f} s (std [{:.3g}, {:.3g}, "
      "{:.3g}] N), tool load model: {}",
      bias_[0], bias_[1], bias_[2], calibration_.samples(), rc_.calibrate_s, r.sd[0], r.sd[1],
      r.sd[2],
      uncompensated_ ? fmt::format("{} kg removed by vsfc", m_tool_) : "removed by the sensor");
}

RunReport Run::dry_run() {
  port_->stop(0);
  rep_.completed = true;
  rep_.reason = fmt::format("dry run: {} states monitored, never enabled", monitored_);
  rep_.link = port_->link_text();
  end_log(Trip::kNone, "# end: " + rep_.reason + "\n");
  return rep_;
}

void Run::enable() {
  port_->enable();
  // Everything the loop stores is reserved before its first cycle.
  wake_.reserve(static_cast<size_t>(setup_.K + 16));
  compute_.reserve(static_cast<size_t>(setup_.K + 16));
  rtt_.reserve(static_cast<size_t>(setup_.K + 16));
  cmd_.tau = VecN::Zero(n_);
  cmd_.q_d = VecN::Zero(n_);
  cmd_.qd_d = VecN::Zero(n_);
  cmd_.valid_for_ticks = static_cast<uint16_t>(rc_.command_valid_ticks);
  in_.q = VecN::Zero(n_), in_.qd = VecN::Zero(n_);
  next_ = proto::now_ns();
}

// Self-paced in real time: sleeps to the absolute schedule; late, it skips the slots, never
// bursts. Returns this cycle's scheduled time.
uint64_t Run::pace() {
  if (sleep_) {
    const uint64_t now = proto::now_ns();
    if (now > next_ + TP_ns_) {
      const uint64_t m = (now - next_) / TP_ns_;
      rep_.missed_slots += static_cast<long>(m);
      next_ += m * TP_ns_;
    }
    proto::sleep_until(next_);
  }
  const uint64_t sched = next_;
  next_ += TP_ns_;
  return sched;
}

// Wake latency: against this loop's schedule; robot-clocked, the period jitter (the time since
// the previous state against the robot ticks between them).
int64_t Run::wake_latency(uint64_t t_rx, uint64_t sched) const {
  return sleep_ ? static_cast<int64_t>(t_rx - sched)
         : port_->robot_clocked() && k_ > 0
             ? static_cast<int64_t>(t_rx - rx_prev_) -
                   static_cast<int64_t>((s_.tick - prev_tick_) * TP_ns_)
             : 0;
}

// The controller's input from the new state; returns the robot ticks missed before it.
long Run::take_state() {
  if (k_ == 0) tick_first_ = s_.tick;
  const long missed = k_ == 0 ? 0 : static_cast<long>(s_.tick - prev_tick_) - 1;
  rep_.missed_slots += std::max(0L, missed);
  prev_tick_ = s_.tick;
  in_.q = s_.q;
  in_.qd = s_.qd;
  in_.force_sample = k_ == 0 || s_.ft_seq != prev_ft_;
  prev_ft_ = s_.ft_seq;
  since_sample_ = in_.force_sample ? 0 : since_sample_ + 1;
  // The tool pose at the measured angles, once per cycle: the tool load, the workspace check
  // and the log use it.
  forward_kinematics(nominal_, fk_, s_.q);
  p_tool_ = fk_.T_tool.translation();
  in_.force_S = Vec3(s_.wrench[0], s_.wrench[1], s_.wrench[2]) - bias_ - tool_load_S(s_.q);
  if (k_ == 0) {
    controller_.reset(in_);
    p0_ = params_.R_K.transpose() * p_tool_;
  }
  // Missed states: the controller's clock is its tick count, so it steps over them with the
  // last measurement held (bounded by the state timeout).
  for (long m = 0; m < std::min(missed, rc_.state_timeout_ticks); ++m) controller_.step(in_);
  return missed;
}

// The limits, then the operator; a trip starts the stop sequence: with a healthy sensor and link
// the controller unloads the contact (force reference ramped to zero), then the robot holds and
// disables; with a sensor, link or robot fault it holds and disables at once.
void Run::check(const VecN& tau) {
  const Vec3 p = params_.R_K.transpose() * p_tool_ - p0_;
  const bool sp = controller_.joint_position();
  SafetyVerdict v = check_safety(
      {s_, in_.force_S, tau, p, since_sample_, sp ? &controller_.q_setpoint() : nullptr,
       sp ? &controller_.qd_setpoint() : nullptr},
      controller_.snapshot(), lim_);
  if (v.trip == Trip::kNone && g_stop_requested && !stop_.tripped())
    v = {Trip::kOperator, "operator stop (SIGINT or SIGTERM)"};
  if (v.trip == Trip::kPeerFault) watchdog_trip_ = v.watchdog;
  if (v.trip != Trip::kNone) why_ = std::move(v.reason);
  if (stop_.report(v.trip)) {
    rep_.reason = why_;
    rep_.t_end_s = static_cast<double>(k_) * TP_;
    if (stop_.unloading()) controller_.begin_unload(rc_.unload_s);
  }
}

// The answer to the state: a recording gets every command to compare; a robot the torque while
// running or unloading, else HOLD.
void Run::command(const VecN& tau) {
  if (port_->recorded()) {
    cmd_.tau = tau;
    port_->write(cmd_);
    if (port_->max_command_diff_N_m() > o_.replay_tolerance && stop_.hold(Trip::kReplayMismatch))
      rep_.reason = fmt::format(
          "replay: commanded torque differs from the log by {:.3g} N m at "
          "t = {:.4f} s (tolerance {:.3g} N m)",
          port_->max_command_diff_N_m(), static_cast<double>(k_) * TP_, o_.replay_tolerance);
  } else if (stop_.commands_torque() && controller_.joint_position()) {
    cmd_.mode = proto::Mode::kPosition;
    cmd_.q_d = controller_.q_setpoint();  // fixed-capacity vectors: no allocation
    cmd_.qd_d = controller_.qd_setpoint();
    port_->write(cmd_);
  } else if (stop_.commands_torque()) {
    cmd_.mode = proto::Mode::kTorque;
    cmd_.tau = tau;
    port_->write(cmd_);
  } else {
    cmd_.mode = proto::Mode::kHold;
    port_->write(cmd_);
  }
}

// Deadline and timing samples (of the running phase only).
void Run::account(int64_t lat, int64_t comp) {
  if (comp > static_cast<int64_t>(rc_.deadline_fraction * static_cast<double>(TP_ns_)))
    ++rep_.deadline_misses;
  if (!stop_.tripped()) {
    wake_.add(std::abs(lat));
    compute_.add(comp);
    if (s_.rtt_ns > 0) rtt_.add(s_.rtt_ns);
  }
}

bool Run::cycle() {
  if (g_enter) g_enter();
  const uint64_t sched = pace();
  if (!port_->read(s_, timeout_ns_)) {
    // The loop ends here: what follows (the reason, the last row) is the stop, not a cycle.
    if (g_leave) g_leave();
    if (!port_->recorded()) lose_link();  // a recording's end is the end of the run
    return false;
  }
  const uint64_t t_rx = proto::now_ns();
  const int64_t lat = wake_latency(t_rx, sched);
  rx_prev_ = t_rx;
  const long missed = take_state();
  const VecN& tau = state_finite(s_, in_.force_S) ? controller_.step(in_) : cmd_.tau;
  check(tau);
  command(tau);
  const int64_t comp = static_cast<int64_t>(proto::now_ns() - t_rx);
  account(lat, comp);
  log_cycle(cmd_.mode == proto::Mode::kHold ? VecN(VecN::Zero(n_)) : tau, s_.tick,
            static_cast<double>(lat) * 1e-3, static_cast<double>(comp) * 1e-3, std::max(0L, missed),
            stop_.phase());
  if (g_leave) g_leave();
  if (stop_.tripped() ? !stop_.next_cycle() : k_ >= setup_.K) return false;
  ++k_;
  return true;
}

// No state within the timeout: the link is lost (or, in a stop sequence, adds to its reason).
void Run::lose_link() {
  const double silence_ms = k_ > 0 ? static_cast<double>(proto::now_ns() - rx_prev_) * 1e-6
                                   : static_cast<double>(timeout_ns_) * 1e-6;
  const std::string lost = fmt::format(
      "no STATE for {} ticks ({:.1f} ms, the {} profile's state timeout; {:.1f} ms since the "
      "last one) after robot tick {}",
      rc_.state_timeout_ticks, rc_.state_timeout_ticks * TP_ * 1e3, o_.profile, silence_ms,
      k_ > 0 ? prev_tick_ : s_.tick);
  if (stop_.hold(Trip::kLinkLost)) {
    rep_.reason = why_ = lost;
    rep_.t_end_s = k_ > 0 ? static_cast<double>(prev_tick_ - tick_first_) * TP_ : 0;
  } else {
    rep_.reason += "; then, during the stop sequence, " + lost;
  }
  // The trace of the loss: a row (phase 3) at the tick where the timeout expired, repeating the
  // last state (the link gave nothing newer), commanding nothing.
  if (k_ == 0) {
    tick_first_ = s_.tick;
    prev_tick_ = s_.tick;
    in_.q = s_.q, in_.qd = s_.qd, in_.force_sample = true;
    in_.force_S = Vec3(s_.wrench[0], s_.wrench[1], s_.wrench[2]) - bias_ - tool_load_S(s_.q);
    controller_.reset(in_);
  }
  forward_kinematics(nominal_, fk_, s_.q);
  p_tool_ = fk_.T_tool.translation();
  log_cycle(VecN(VecN::Zero(n_)), prev_tick_ + static_cast<uint64_t>(rc_.state_timeout_ticks),
            silence_ms * 1e3, 0, rc_.state_timeout_ticks - 1, 3);
}

// One cycle's log record (and its copy in the fault ring). Time is the robot's clock.
void Run::log_cycle(const VecN& tau_row, uint64_t tick, double wake_us, double compute_us,
                    long missed, int phase) {
  const ControllerSnapshot& snap = controller_.snapshot();
  TrajectoryRow& r = rec_.row;
  r.t = static_cast<double>(tick - tick_first_) * TP_;
  r.q = s_.q, r.qd = s_.qd, r.tau = tau_row;
  r.p_tool = p_tool_;
  r.f_true = Vec3::Constant(std::nan(""));  // the robot does not know the true force
  set_force_loop_columns(r, snap);
  r.V = snap.V, r.dV = snap.dV, r.V_dot = std::nan("");
  r.contact = snap.f_m.z() > params_.contact_threshold;
  r.saturated = (s_.status & proto::kFtSaturated) != 0;
  r.dls = snap.dls;
  r.tau_saturated = snap.saturated_joints;
  r.posture_error = snap.posture_error;
  r.joint_limit = joints_outside_limits(nominal_.description(), s_.q);
  rec_.cycle = k_;
  rec_.robot_tick = tick;
  rec_.state_seq = s_.seq;
  rec_.ft_seq = s_.ft_seq;
  rec_.status = s_.status;
  rec_.wrench = {s_.wrench[0], s_.wrench[1], s_.wrench[2]};
  rec_.wake_us = wake_us;
  rec_.compute_us = compute_us;
  rec_.rtt_us = static_cast<double>(s_.rtt_ns) * 1e-3;
  rec_.missed = missed;
  rec_.trip = static_cast<int>(stop_.trip());
  rec_.phase = phase;
  log_.push(rec_);
  last_.push(rec_);
  ++rep_.cycles;
}

RunReport Run::stop() {
  // The robot holds and disables; never an automatic resume.
  const Trip trip = stop_.trip();
  const bool acked = port_->stop(static_cast<uint32_t>(trip));
  rep_.trip = trip;
  if (trip == Trip::kNone) {
    rep_.completed = true;
    rep_.t_end_s = static_cast<double>(k_) * TP_;
  } else if (rep_.reason.empty()) {
    rep_.reason = why_;
  }
  if (!acked && trip != Trip::kLinkLost)
    rep_.reason += (rep_.reason.empty() ? "" : "; ") + std::string("STOP not acknowledged");
  rep_.wake_p50_ns = wake_.percentile(50), rep_.wake_p99_ns = wake_.percentile(99);
  rep_.wake_max_ns = wake_.max();
  rep_.wake_histogram = wake_.histogram();
  rep_.compute_p50_ns = compute_.percentile(50), rep_.compute_p99_ns = compute_.percentile(99);
  rep_.compute_max_ns = compute_.max();
  rep_.rtt_p50_ns = rtt_.percentile(50), rep_.rtt_p99_ns = rtt_.percentile(99);
  rep_.rtt_max_ns = rtt_.max();
  // A timing limit tripped: say what the link measured, so the stop can be told from jitter.
  if (trip == Trip::kLinkLost || (trip == Trip::kPeerFault && watchdog_trip_)) {
    rep_.reason += fmt::format(
        "; measured over {} cycles: period jitter p99 {:.0f} us, max {:.2f} ms; compute p99 {:.0f} "
        "us; round trip (robot) p99 {:.0f} us, max {:.2f} ms{}",
        wake_.count(), static_cast<double>(rep_.wake_p99_ns) * 1e-3,
        static_cast<double>(rep_.wake_max_ns) * 1e-6,
        static_cast<double>(rep_.compute_p99_ns) * 1e-3,
        static_cast<double>(rep_.rtt_p99_ns) * 1e-3, static_cast<double>(rep_.rtt_max_ns) * 1e-6,
        o_.profile == "strict" && port_->robot_clocked()
            ? fmt::format("; on a host that is not real time use --profile soft on both sides "
                          "({:.0f} ms timeouts, docs/runner.md)",
                          kSoftTimeout_s * 1e3)
            : "");
  }
  rep_.link = port_->link_text();
  if (port_->recorded()) {
    rep_.replay_max_diff = port_->max_command_diff_N_m();
    for (const auto& w : port_->warnings()) rep_.warnings.push_back(w);
  }
  end_log(trip, trip == Trip::kNone
                    ? fmt::format("# end: completed, {} cycles, t = {:.4f} s\n", rep_.cycles,
                                  rep_.t_end_s)
                    : fmt::format("# end: {} ({}) at t = {:.4f} s: {}\n", trip_name(trip),
                                  static_cast<int>(trip), rep_.t_end_s, rep_.reason));
  return rep_;
}

}  // namespace

void set_run_cycle_hooks(void (*enter)(), void (*leave)()) {
  g_enter = enter;
  g_leave = leave;
}

RunReport run_robot(const Case& c, const RunOptions& o) {
  Run run(c, o);                            // checks, connects, opens the log, real time, signals
  if (!run.monitor()) return run.report();  // stopped before ENABLE
  run.calibrate();
  if (o.dry_run) return run.dry_run();
  run.enable();
  while (run.cycle()) {
  }
  return run.stop();
}

}  // namespace vsfc
