// `vsfc plant`: the simulated robot peer (include/vsfc/run/peer.hpp).
#include "vsfc/run/peer.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <ctime>
#include <optional>
#include <random>

#include "vsfc/control/controller.hpp"
#include "vsfc/run/protocol.hpp"
#include "vsfc/run/realtime.hpp"
#include "vsfc/run/run_config.hpp"
#include "vsfc/run/timing.hpp"
#include "vsfc/sim/simulator.hpp"
#include "vsfc/util/errors.hpp"

namespace vsfc {

namespace {

using proto::Packet;
using proto::Type;

enum class Phase { kWaitHello, kMonitoring, kEnabled, kHolding, kDisabled };

class Peer {
 public:
  Peer(const Case& c, const PeerOptions& o)
      : c_(c),
        o_(o),
        f_(o.faults),
        sp_(c),
        rng_(o.faults.seed),
        hold_data_(sp_.plant().model()),
        monitor_(c) {
    const ControllerParams& p = sp_.params();
    TP_ = p.T_P();
    TP_ns_ = static_cast<uint64_t>(std::llround(TP_ * 1e9));
    hash_ = case_config_hash(c);
    other_hash_ = case_config_hash(c, other_interface(c));
    servo_ = sp_.joint_position();
    joints_ = sp_.plant().dof();
    std::string host;
    int port = 0;
    proto::parse_udp_url(o.listen, host, port, "--listen");
    sock_.bind(host, port);
    max_ticks_ = std::lround((o.max_s > 0 ? o.max_s : c.simulate.duration_s + 10.0) / TP_);
    wake_.reserve(static_cast<size_t>(max_ticks_ + 1000));
    session_ = static_cast<uint32_t>(proto::now_ns() ^ (o.faults.seed * 0x9E3779B97F4A7C15ull));
    if (session_ == 0) session_ = 1;
  }

  PeerReport run() {
    const uint64_t t_start = proto::now_ns();
    uint64_t next = t_start;
    long disabled_ticks = 0;
    for (;;) {
      // Before the HELLO, wait for it without a schedule.
      if (phase_ == Phase::kWaitHello) {
        const int64_t left = static_cast<int64_t>(o_.wait_hello_s * 1e9) -
                             static_cast<int64_t>(proto::now_ns() - t_start);
        if (left <= 0)
          return finish(refused_ == 0
                            ? "no HELLO arrived"
                            : fmt::format("no acceptable HELLO arrived ({} refused, the last: {})",
                                          refused_, last_refusal_));
        receive(std::min<int64_t>(left, 100000000));
        next = proto::now_ns();
        continue;
      }
      // Lock-step (--pace max) applies to enabled ticks, which wait for their answer; monitoring
      // has no answer to wait for and is paced at T_P, or it would flood the host.
      if (phase_ == Phase::kMonitoring &&
          proto::now_ns() - t_hello_ > static_cast<uint64_t>(o_.wait_hello_s * 1e9))
        return finish(fmt::format("no ENABLE within {} s of the HELLO", o_.wait_hello_s));
      if (o_.realtime || phase_ == Phase::kMonitoring) {
        const uint64_t now = proto::now_ns();
        if (now > next + TP_ns_) {  // late by more than a period: skip the slots, never burst
          const uint64_t missed = (now - next) / TP_ns_;
          rep_.missed_slots += static_cast<long>(missed);
          next += missed * TP_ns_;
        }
        proto::sleep_until(next);
        if (o_.realtime) wake_.add(static_cast<int64_t>(proto::now_ns() - next));
      } else {
        next = proto::now_ns();
      }
      const uint64_t tick_start = o_.realtime ? next : proto::now_ns();
      next += TP_ns_;
      ++rep_.ticks;
      ++peer_tick_;
      receive(0);
      if (stopped_answering()) {  // fault injection: silent, then gone after 0.5 s
        if (++silent_ticks_ > std::lround(0.5 / TP_)) return finish("stopped answering (fault)");
        continue;
      }
      switch (phase_) {
        case Phase::kMonitoring:
        case Phase::kDisabled:
          send_state(monitor_state(), false);
          if (phase_ == Phase::kDisabled && ++disabled_ticks > 100)
            return finish(end_reason_.empty() ? "disabled" : end_reason_);
          break;
        case Phase::kEnabled:
        case Phase::kHolding:
          if (!plant_tick(tick_start)) return finish(end_reason_);
          break;
        case Phase::kWaitHello:
          break;
      }
      if (plant_tick_ >= max_ticks_) return finish("plant time limit reached");
    }
  }

 private:
  double plant_time() const { return static_cast<double>(plant_tick_) * TP_; }
  bool chance(double p) { return p > 0 && uni_(rng_) < p; }
  bool burst() const {
    const long k0 = std::isfinite(f_.burst_at_s) ? std::lround(f_.burst_at_s / TP_) : -1;
    return k0 >= 0 && plant_tick_ >= k0 && plant_tick_ < k0 + f_.burst_ticks;
  }
  bool stopped_answering() const { return plant_time() >= f_.stop_at_s; }

  PeerReport finish(const std::string& why) {
    rep_.end = why;
    rep_.plant_ticks = plant_tick_;
    rep_.link = rx_.text();
    rep_.wake_p50_ns = wake_.percentile(50);
    rep_.wake_p99_ns = wake_.percentile(99);
    rep_.wake_max_ns = wake_.max();
    return rep_;
  }

  void send(Packet& p) { sock_.send_packet(p, session_, tx_seq_, rx_); }

  // Reads the pending packets (waiting up to timeout_ns for the first; at most kMaxDrain).
  void receive(int64_t timeout_ns) {
    uint8_t buf[proto::kMaxPacket];
    for (int i = 0; i < proto::kMaxDrain; ++i) {
      proto::Endpoint from;
      const long n = sock_.receive(buf, sizeof buf, i == 0 ? timeout_ns : 0, &from);
      if (n < 0) return;
      if (stopped_answering() && phase_ != Phase::kWaitHello) continue;
      // Once a HELLO was accepted only its sender is heard: anything else, valid or not, could
      // otherwise re-target the replies or act in the session.
      if (sock_.has_peer() && !(from == sock_.peer())) {
        ++rx_.foreign;
        continue;
      }
      Packet p;
      const proto::ParseError e = proto::decode(buf, static_cast<size_t>(n), p, joints_);
      if (e == proto::ParseError::kCrc) {
        ++rx_.crc_failures;
        continue;
      }
      if (e != proto::ParseError::kOk) {
        ++rx_.malformed;
        continue;
      }
      if (p.h.type == Type::kHello) {
        on_hello(p, from);
        continue;
      }
      if (phase_ == Phase::kWaitHello || p.h.session != session_) {
        ++rx_.wrong_session;
        continue;
      }
      if (phase_ != Phase::kMonitoring &&
          (chance(f_.loss) || burst() ||
           (p.h.type == Type::kCommand && plant_time() >= f_.drop_commands_at_s)))
        continue;  // link faults
      if (!rx_.accept(p.h.seq)) continue;
      handle(p);
    }
  }

  // The sender of the first accepted HELLO is the host of the session; a refused one is answered
  // (so its sender can say why) but never remembered. A repeated HELLO of the host (its ACK was
  // lost) gets the same answer while monitoring; after ENABLE a HELLO is not of this session.
  void on_hello(const Packet& p, const proto::Endpoint& from) {
    if (phase_ != Phase::kWaitHello && phase_ != Phase::kMonitoring) {
      ++rx_.wrong_session;
      return;
    }
    Packet a;
    a.h.type = Type::kHelloAck;
    a.hello_ack.config_hash = hash_;
    a.hello_ack.command_valid_ticks = static_cast<uint16_t>(c_.run.command_valid_ticks);
    a.hello_ack.joints = static_cast<uint16_t>(joints_);
    // The joint count is in the hash too; compared on its own, a refusal can name both counts.
    const bool joints = p.hello.joints == joints_;
    const bool config = joints && p.hello.config_hash == hash_;
    // The host's watchdog must be one this bridge's profile allows (0: not stated, ours).
    const bool timeouts = p.hello.command_valid_ticks <= c_.run.command_valid_ticks;
    a.hello_ack.accepted = config && timeouts;
    a.hello_ack.reason = !config     ? proto::Refusal::kConfiguration
                         : !timeouts ? proto::Refusal::kTimeouts
                                     : proto::Refusal::kNone;
    if (!a.hello_ack.accepted) {
      ++refused_;
      last_refusal_ =
          !joints ? fmt::format(
                        "the host's arm has {} joints, this plant's {} (allowed: the same; "
                        "protocol v2 carries 1..{})",
                        p.hello.joints, joints_, proto::kMaxJoints)
          : !config && p.hello.config_hash == other_hash_
              ? fmt::format(
                    "the host commands {}, this plant's arm takes {} (robot.interface = "
                    "\"{}\"; allowed: the same interface on both sides)",
                    servo_ ? "torques" : "joint set-points",
                    servo_ ? "joint set-points" : "torques", c_.robot.interface)
          : !config
              ? fmt::format(
                    "configuration hash {:016x}, ours {:016x}: periods, limits or command "
                    "mode differ",
                    p.hello.config_hash, hash_)
              : fmt::format("a watchdog of {} ticks, ours at most {} ({} profile)",
                            p.hello.command_valid_ticks, c_.run.command_valid_ticks, o_.profile);
    }
    if (a.hello_ack.accepted && phase_ == Phase::kWaitHello) {
      valid_ticks_ =
          p.hello.command_valid_ticks ? p.hello.command_valid_ticks : c_.run.command_valid_ticks;
      state_timeout_ticks_ =
          p.hello.state_timeout_ticks ? p.hello.state_timeout_ticks : c_.run.state_timeout_ticks;
      phase_ = Phase::kMonitoring;
      sock_.set_peer(from);
      t_hello_ = proto::now_ns();
    }
    sock_.send_packet(a, session_, tx_seq_, rx_, &from);
    if (!o_.quiet)
      fmt::print(stderr,
                 "vsfc plant: HELLO from {} {} ({} joints, ours {}; configuration hash {:016x}, "
                 "ours {:016x}; timeouts: state {} ticks, command {} ticks, ours at most {}, {} "
                 "profile)\n",
                 from.text(), a.hello_ack.accepted ? "accepted" : "REFUSED", p.hello.joints,
                 joints_, p.hello.config_hash, hash_, p.hello.state_timeout_ticks,
                 p.hello.command_valid_ticks, c_.run.command_valid_ticks, o_.profile);
  }

  void handle(const Packet& p) {
    switch (p.h.type) {
      case Type::kEnable: {
        if (phase_ == Phase::kMonitoring) {
          phase_ = Phase::kEnabled;
          enable_tick_ = peer_tick_;
        }
        Packet a;
        a.h.type = Type::kEnableAck;
        a.enable_ack.enable_tick = enable_tick_;
        send(a);
        break;
      }
      case Type::kCommand:
        if (phase_ != Phase::kEnabled) break;
        // Answers a state long gone, or one not sent yet (modulo 2^32, as every seq).
        if (const auto age = static_cast<int32_t>(last_state_seq_ - p.command.reply_to);
            age < 0 || age > 8) {
          ++rx_.expired;
          break;
        }
        if (const std::string bad = command_problem(p.command); !bad.empty()) {
          reject(bad);  // never applied, not even for one tick
          break;
        }
        cmd_ = p.command;
        cmd_seq_ = p.h.seq;
        cmd_tick_ = plant_tick_;
        if (p.command.reply_to == last_state_seq_) {
          answered_ = true;
          rtt_ns_ = static_cast<uint32_t>(
              std::min<uint64_t>(proto::now_ns() - last_state_ns_, 0xFFFFFFFFull));
        }
        break;
      case Type::kStop: {
        if (phase_ == Phase::kEnabled) enter_hold(false);
        if (phase_ == Phase::kMonitoring) phase_ = Phase::kDisabled;  // never enabled: done
        if (end_reason_.empty()) end_reason_ = "stopped by the host";
        Packet a;
        a.h.type = Type::kStopAck;
        send(a);
        break;
      }
      default:
        break;
    }
  }

  // What is wrong with a command, in words; empty when it may be applied. Every f64 field must
  // be finite (also those its mode does not use), torques within the arm's tau_max, rate
  // set-points within its qd_max, and its expiry within the agreed watchdog.
  std::string command_problem(const proto::Command& cmd) {
    Packet p;
    p.h.type = Type::kCommand;
    p.command = cmd;
    int i = 0;
    double v = 0;
    if (const char* f = proto::first_non_finite(p, i, v))
      return fmt::format("{}[{}] = {} is not finite", f, i, format_number(v));
    const auto& joints = sp_.plant().model().description().joints;
    // An arm with a joint servo takes set-points only: a torque would bypass its servo.
    if (servo_ && cmd.mode == proto::Mode::kTorque)
      return "a TORQUE command; this arm takes joint set-points (POSITION, robot.interface = "
             "\"joint_position\")";
    for (size_t j = 0; j < joints.size() && j < cmd.tau.size(); ++j) {
      if (cmd.mode == proto::Mode::kTorque && std::abs(cmd.tau[j]) > drive_limit(j))
        return fmt::format("tau[{}] = {} N m beyond the arm's limit {} N m", j,
                           format_number(cmd.tau[j]), format_number(drive_limit(j)));
      if (cmd.mode != proto::Mode::kPosition) continue;
      if (std::abs(cmd.qd_d[j]) > joints[j].qd_max_rad_s)
        return fmt::format("qd_d[{}] = {} rad/s beyond the arm's limit {} rad/s", j,
                           format_number(cmd.qd_d[j]), format_number(joints[j].qd_max_rad_s));
      // A set-point the joint controller can reach without a whole turn (its torque saturates
      // at tau_max; the joint range is the arm's own protection, as on a real controller).
      const double q = sp_.y()[j];
      if (std::abs(cmd.q_d[j] - q) > M_PI)
        return fmt::format("q_d[{}] = {} rad more than half a turn from q = {} rad", j,
                           format_number(cmd.q_d[j]), format_number(q));
    }
    if (cmd.valid_for_ticks < 1 || cmd.valid_for_ticks > valid_ticks_)
      return fmt::format("valid_for_ticks = {} outside the agreed 1..{}", cmd.valid_for_ticks,
                         valid_ticks_);
    return {};
  }

  // The drives' torque limit of joint j: the arm's tau_max, or the plant's default without one.
  double drive_limit(size_t j) {
    const double t = sp_.plant().model().description().joints[j].tau_max_N_m;
    return std::isfinite(t) ? t : kPlantDriveLimitDefault_N_m;
  }

  // A bad command: FAULT to the host, hold the measured position, then disable.
  void reject(const std::string& why) {
    rep_.fault = true;
    status_ |= proto::kPeerFault;
    end_reason_ = fmt::format(
        "rejected a COMMAND at t = {:.4f} s ({}): FAULT sent, held {} ticks, then disabled",
        plant_time(), why, c_.run.hold_ticks);
    if (!o_.quiet) fmt::print(stderr, "vsfc plant: {}\n", end_reason_);
    send_fault(proto::FaultReason::kBadCommand);
    enter_hold(false);
  }

  void send_fault(proto::FaultReason r) {
    Packet f;
    f.h.type = Type::kFault;
    f.stop.reason = static_cast<uint32_t>(r);
    send(f);
  }

  void enter_hold(bool watchdog) {
    phase_ = Phase::kHolding;
    hold_since_ = plant_tick_;
    const double* y = sp_.y();
    const int n = sp_.plant().dof();
    q_hold_ = VecN::Zero(n);
    for (int i = 0; i < n; ++i) q_hold_[i] = y[i];
    if (watchdog) {
      rep_.watchdog = true;
      status_ |= proto::kWatchdog;
      end_reason_ = fmt::format(
          "watchdog: no valid command for {} ticks ({:.1f} ms, the host's {} ticks agreed in "
          "HELLO; this plant's {} profile allows {}) at t = {:.4f} s; held {} ticks, then "
          "disabled; measured until then: wake latency p99 {:.0f} us, max {:.2f} ms, {} late "
          "commands",
          cmd_ ? cmd_->valid_for_ticks : valid_ticks_,
          (cmd_ ? cmd_->valid_for_ticks : valid_ticks_) * TP_ * 1e3, valid_ticks_, o_.profile,
          c_.run.command_valid_ticks, plant_time(), c_.run.hold_ticks,
          static_cast<double>(wake_.percentile(99)) * 1e-3, static_cast<double>(wake_.max()) * 1e-6,
          rep_.late_commands);
      if (!o_.quiet) fmt::print(stderr, "vsfc plant: {}\n", end_reason_);
      send_fault(proto::FaultReason::kWatchdog);
    }
  }

  // The bridge's own joint controller: computed torque to q_target with zero velocity. The drives
  // saturate at the arm's tau_max, as real ones do.
  VecN hold_torque(const VecN& q_target, const VecN* qd_target) {
    const double* y = sp_.y();
    const RobotModel& m = sp_.plant().model();
    const int n = m.dof();
    VecN q(n), qd(n), a(n);
    for (int i = 0; i < n; ++i) q[i] = y[i], qd[i] = y[n + i];
    for (int i = 0; i < n; ++i)
      a[i] = c_.run.hold_kp_1_per_s2 * (q_target[i] - q[i]) -
             c_.run.hold_kv_1_per_s * (qd[i] - (qd_target ? (*qd_target)[i] : 0.0));
    VecN tau = rnea(m, hold_data_, q, qd, a);
    for (int i = 0; i < n; ++i) {
      const double lim = drive_limit(static_cast<size_t>(i));
      tau[i] = std::clamp(tau[i], -lim, lim);
    }
    return tau;
  }

  proto::State monitor_state() {
    // Before ENABLE and after disabling the plant is braked and does not move; its sensor is
    // read through a second chain, so the run's own noise and delay sequence starts at ENABLE.
    proto::State s{};
    bool sat = false;
    const ControllerInput& in = monitor_.measure(monitor_tick_++, sat);
    fill(s, in.q, in.qd);
    s.status = phase_ == Phase::kDisabled ? proto::kDisabled | status_ : proto::kMonitoring;
    if (in.force_sample) ++ft_seq_;
    s.ft_seq = ft_seq_;
    for (int i = 0; i < 3; ++i) s.wrench[static_cast<size_t>(i)] = in.force_S[i];
    return s;
  }

  void fill(proto::State& s, const VecN& q, const VecN& qd) {
    s.tick = peer_tick_;
    s.last_cmd_seq = cmd_seq_;
    for (int i = 0; i < joints_; ++i) {
      s.q[static_cast<size_t>(i)] = q[i];
      s.qd[static_cast<size_t>(i)] = qd[i];
      s.tau_applied[static_cast<size_t>(i)] = tau_applied_.size() ? tau_applied_[i] : 0.0;
    }
  }

  void send_state(const proto::State& s, bool faults) {
    Packet p;
    p.h.type = Type::kState;
    p.state = s;
    p.state.rtt_ns = rtt_ns_;
    if (faults && (chance(f_.loss) || burst())) {
      ++tx_seq_;  // a lost packet still used its sequence number
      last_state_seq_ = tx_seq_;
      last_state_ns_ = proto::now_ns();
      return;
    }
    if (faults && (f_.delay_us > 0 || f_.jitter_us > 0))
      proto::sleep_until(proto::now_ns() +
                         static_cast<uint64_t>(1e3 * (f_.delay_us + f_.jitter_us * uni_(rng_))));
    if (faults && plant_time() >= f_.tick_jump_at_s && !tick_jumped_) {
      tick_jumped_ = true;
      p.state.tick += 1000000;
    }
    p.h.session = session_;
    p.h.seq = ++tx_seq_;
    p.h.send_time_ns = proto::now_ns();
    uint8_t buf[proto::kMaxPacket];
    const size_t n = proto::encode(p, buf);
    last_state_seq_ = p.h.seq;
    last_state_ns_ = p.h.send_time_ns;
    if (faults && chance(f_.corrupt)) buf[40] ^= 0x5A;
    sock_.send(buf, n);
    ++rx_.sent;
    if (faults && chance(f_.duplicate)) sock_.send(buf, n);
    if (faults && chance(f_.wrong_session)) {
      Packet w = p;
      w.h.session = session_ ^ 0xA5A5A5A5u;
      const size_t m = proto::encode(w, buf);
      sock_.send(buf, m);
    }
    if (faults && plant_time() >= f_.seq_jump_at_s && !jumped_) {
      jumped_ = true;
      Packet w = p;
      w.h.seq = tx_seq_ + 1000000;
      const size_t m = proto::encode(w, buf);
      sock_.send(buf, m);
    }
    if (faults && plant_time() >= f_.spoof_at_s && !spoofed_) {
      spoofed_ = true;
      proto::UdpSocket other;
      other.bind("127.0.0.1", 0);
      Packet w = p;
      w.h.seq = tx_seq_ + 1;  // the seq the next real STATE will carry
      w.state.ft_seq = ft_seq_ + 1;
      w.state.wrench = {0, 0, 1000, 0, 0, 0};
      const size_t m = proto::encode(w, buf);
      other.send_to(sock_.peer(), buf, m);
    }
    if (faults && chance(f_.garbage)) {
      const size_t m = 1 + static_cast<size_t>(uni_(rng_) * 300);
      for (size_t i = 0; i < m; ++i) buf[i] = static_cast<uint8_t>(rng_());
      if (m >= 4 && uni_(rng_) < 0.5) std::memcpy(buf, &proto::kMagic, 4);
      sock_.send(buf, m);
    }
  }

  // One position tick of the running plant: measure, send STATE, wait for its COMMAND, hold the
  // torque, integrate. Returns false when the session is over.
  bool plant_tick(uint64_t tick_start) {
    const double t = plant_time();
    if (t >= f_.lose_contact_at_s && !contact_lost_) {
      sp_.move_surface(0.02);
      contact_lost_ = true;
    }
    bool sat = false;
    const ControllerInput& in = sp_.measure(plant_tick_, sat);
    proto::State s{};
    fill(s, in.q, in.qd);
    const bool frozen = t >= f_.freeze_sensor_at_s;
    if (in.force_sample && !frozen) {
      ++ft_seq_;
      for (int i = 0; i < 3; ++i) wrench_[static_cast<size_t>(i)] = in.force_S[i];
      if (t >= f_.nan_at_s && f_.nan_in == "wrench") wrench_.fill(std::nan(""));
      if (t >= f_.saturate_at_s) {
        wrench_[2] = c_.measurement.range_N;
        sat = true;
      }
      if (t >= f_.spike_at_s && !spiked_) {
        for (int i = 0; i < 3; ++i) wrench_[static_cast<size_t>(i)] += f_.spike_N;
        spiked_ = true;
      }
    }
    s.wrench = wrench_;
    if (t >= f_.nan_at_s) {  // a broken bridge: the field is NaN in the STATE only
      if (f_.nan_in == "q") s.q[0] = std::nan("");
      if (f_.nan_in == "qd") s.qd[0] = std::nan("");
      if (f_.nan_in == "tau_applied") s.tau_applied[0] = std::nan("");
    }
    s.ft_seq = ft_seq_;
    s.status = (phase_ == Phase::kEnabled ? proto::kEnabled : proto::kHolding) | status_ |
               (sat ? proto::kFtSaturated : 0u);
    answered_ = false;
    send_state(s, true);
    // Wait for the answer to this state until the deadline (real time) or a few periods of wall
    // time (as fast as possible).
    if (phase_ == Phase::kEnabled) {
      const uint64_t deadline =
          o_.realtime
              ? tick_start + static_cast<uint64_t>(0.9 * static_cast<double>(TP_ns_))
              : proto::now_ns() +
                    3 * TP_ns_ * static_cast<uint64_t>(std::max<long>(1, state_timeout_ticks_));
      while (!answered_ && phase_ == Phase::kEnabled) {
        const uint64_t now = proto::now_ns();
        if (now >= deadline) break;
        receive(static_cast<int64_t>(deadline - now));
      }
      if (!answered_) ++rep_.late_commands;
    }
    // The torque to hold: the command while it is valid, else the watchdog holds position.
    const int n = sp_.plant().dof();
    if (phase_ == Phase::kEnabled) {
      // Before the first command the agreed validity counts from ENABLE (the arm holds where it
      // is meanwhile): a late first answer is not a lost link.
      const bool valid =
          cmd_ ? plant_tick_ - cmd_tick_ < cmd_->valid_for_ticks : plant_tick_ < valid_ticks_;
      if (!valid) enter_hold(true);
    }
    if (servo_) return servo_tick(n);
    if (phase_ == Phase::kEnabled && !cmd_) {
      VecN q(n);
      for (int i = 0; i < n; ++i) q[i] = sp_.y()[i];
      tau_applied_ = hold_torque(q, nullptr);
    } else if (phase_ == Phase::kEnabled) {
      VecN target(n), rate(n);
      switch (cmd_->mode) {
        case proto::Mode::kTorque:
          tau_applied_ = VecN(n);
          for (int i = 0; i < n; ++i) tau_applied_[i] = cmd_->tau[static_cast<size_t>(i)];
          break;
        case proto::Mode::kPosition:
          for (int i = 0; i < n; ++i)
            target[i] = cmd_->q_d[static_cast<size_t>(i)],
            rate[i] = cmd_->qd_d[static_cast<size_t>(i)];
          tau_applied_ = hold_torque(target, &rate);
          break;
        case proto::Mode::kHold:
          enter_hold(false);
          break;
      }
    }
    if (phase_ == Phase::kHolding) {
      tau_applied_ = hold_torque(q_hold_, nullptr);
      if (plant_tick_ - hold_since_ >= c_.run.hold_ticks) {
        phase_ = Phase::kDisabled;
        if (end_reason_.empty()) end_reason_ = "held, then disabled";
        return true;
      }
    }
    sp_.apply(tau_applied_);
    sp_.advance(plant_tick_);
    ++plant_tick_;
    return true;
  }

  // The rest of a tick of an arm with a joint servo: the command's set-points, or the measured
  // position at rest while there is none or while holding, all through the servo (and its delay)
  // as in simulate; then integrate.
  bool servo_tick(int n) {
    VecN q(n), qd = VecN::Zero(n);
    for (int i = 0; i < n; ++i) q[i] = sp_.y()[i];
    if (phase_ == Phase::kEnabled && cmd_ && cmd_->mode == proto::Mode::kHold) enter_hold(false);
    if (phase_ == Phase::kEnabled && cmd_) {
      for (int i = 0; i < n; ++i)
        q[i] = cmd_->q_d[static_cast<size_t>(i)], qd[i] = cmd_->qd_d[static_cast<size_t>(i)];
    } else if (phase_ == Phase::kHolding) {
      q = q_hold_;
      if (plant_tick_ - hold_since_ >= c_.run.hold_ticks) {
        phase_ = Phase::kDisabled;
        if (end_reason_.empty()) end_reason_ = "held, then disabled";
        return true;
      }
    }
    sp_.apply_setpoint(q, qd);
    tau_applied_ = sp_.applied_torque();
    sp_.advance(plant_tick_);
    ++plant_tick_;
    return true;
  }

  const Case& c_;
  const PeerOptions& o_;
  const PeerFaults& f_;
  SampledPlant sp_;
  std::mt19937_64 rng_;
  std::uniform_real_distribution<double> uni_{0.0, 1.0};
  RobotData hold_data_;
  SampledPlant monitor_;
  proto::UdpSocket sock_;
  proto::LinkCounters rx_;
  LatencyStats wake_;
  PeerReport rep_;
  Phase phase_ = Phase::kWaitHello;
  double TP_ = 0;
  bool servo_ = false;       // the arm takes joint set-points (its own servo)
  uint64_t other_hash_ = 0;  // our configuration with the other interface: names a mismatch
  uint64_t TP_ns_ = 0, hash_ = 0, enable_tick_ = 0, peer_tick_ = 0, last_state_ns_ = 0;
  uint64_t t_hello_ = 0;
  long valid_ticks_ = 0, state_timeout_ticks_ = 0;  // agreed in HELLO
  long refused_ = 0;                                // HELLOs refused
  std::string last_refusal_;                        // why, in words
  int joints_ = 0;                                  // the plant's arm: the session's count
  uint32_t session_ = 0, tx_seq_ = 0, last_state_seq_ = 0, ft_seq_ = 0, rtt_ns_ = 0;
  uint32_t status_ = 0, cmd_seq_ = 0;
  long silent_ticks_ = 0;
  long plant_tick_ = 0, monitor_tick_ = 0, cmd_tick_ = 0, hold_since_ = 0, max_ticks_ = 0;
  std::optional<proto::Command> cmd_;
  bool answered_ = false, contact_lost_ = false, spiked_ = false, spoofed_ = false, jumped_ = false,
       tick_jumped_ = false;
  VecN q_hold_, tau_applied_;
  std::array<double, 6> wrench_{};
  std::string end_reason_;
};

}  // namespace

PeerReport run_peer(const Case& case_in, const PeerOptions& o) {
  Case c = case_in;  // with the profile's timeouts: the longest watchdog a host may ask for
  apply_profile(c, o.profile);
  Peer p(c, o);  // parses --listen and binds: "listening" is only said once it is true
  if (!o.quiet)
    fmt::print(stderr,
               "vsfc plant: {} listening on {} ({} pacing, T_P = {:.4g} ms, {} profile: a "
               "watchdog of at most {} ticks)\n",
               c.file.empty() ? "(embedded paper Fig. 4 case)" : c.file, o.listen,
               o.realtime ? "realtime" : "max", 1e3 * c.controller.position_period_s, o.profile,
               c.run.command_valid_ticks);
  const std::string rt = apply_realtime(o.rt, static_cast<int>(c.run.rt_priority));
  PeerReport r = p.run();
  r.rt_obtained = rt;
  return r;
}

}  // namespace vsfc
