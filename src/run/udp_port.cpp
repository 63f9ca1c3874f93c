// The protocol v2 port: HELLO, ENABLE, STATE/COMMAND and STOP over UDP (docs/protocol.md).
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <memory>

#include "backends.hpp"
#include "vsfc/case/assemble.hpp"
#include "vsfc/control/controller.hpp"
#include "vsfc/run/run_config.hpp"
#include "vsfc/util/errors.hpp"

namespace vsfc {
namespace {

/// Protocol v2 over UDP.
class UdpPort : public RobotPort {
 public:
  UdpPort(const std::string& url, const Case& c) : url_(url), c_(c) {
    proto::parse_udp_url(url, host_, port_, "--robot");
    hash_ = case_config_hash(c);
    joints_ = static_cast<int>(robot_description(c).joints.size());
    const ControllerParams p = controller_params(c);
    TP_ns_ = static_cast<uint64_t>(std::llround(p.T_P() * 1e9));
    divider_ = p.divider;
  }
  void open() override {
    sock_.bind("0.0.0.0", 0);
    sock_.set_peer(host_, port_);
    proto::Packet h;
    h.h.type = proto::Type::kHello;
    h.hello.config_hash = hash_;
    h.hello.joints = static_cast<uint16_t>(joints_);
    h.hello.divider = static_cast<uint16_t>(divider_);
    h.hello.position_period_ns = TP_ns_;
    h.hello.state_timeout_ticks = static_cast<uint16_t>(c_.run.state_timeout_ticks);
    h.hello.command_valid_ticks = static_cast<uint16_t>(c_.run.command_valid_ticks);
    const uint64_t t0 = proto::now_ns();
    while (proto::now_ns() - t0 < 2000000000ull) {
      send(h);
      proto::Packet a;
      if (wait_for(proto::Type::kHelloAck, a, 100000000, /*any_session=*/true)) {
        if (!a.hello_ack.accepted && a.hello_ack.reason == proto::Refusal::kTimeouts)
          throw RuntimeFailure(fmt::format(
              "{}: the robot refused the timeouts: a command valid for {} ticks ({:.1f} ms) is "
              "more than its watchdog allows ({} ticks); start the bridge with the same "
              "--profile (vsfc plant --profile soft) or run with --profile strict",
              url_, c_.run.command_valid_ticks,
              static_cast<double>(c_.run.command_valid_ticks * TP_ns_) * 1e-6,
              a.hello_ack.command_valid_ticks));
        if (!a.hello_ack.accepted && a.hello_ack.joints != joints_)
          throw RuntimeFailure(fmt::format(
              "{}: the robot refused the configuration: it has {} joints, this case's arm {} "
              "(the arms must be the same)",
              url_, a.hello_ack.joints, joints_));
        if (!a.hello_ack.accepted &&
            a.hello_ack.config_hash == case_config_hash(c_, other_interface(c_)))
          throw RuntimeFailure(fmt::format(
              "{}: the robot refused the configuration: it takes {}, this case commands {} "
              "(robot.interface = \"{}\"; the robot's configuration is this case's with "
              "robot.interface = \"{}\")",
              url_, c_.robot.interface == "torque" ? "joint set-points (POSITION)" : "torques",
              c_.robot.interface == "torque" ? "torques" : "joint set-points", c_.robot.interface,
              other_interface(c_)));
        if (!a.hello_ack.accepted)
          throw RuntimeFailure(fmt::format(
              "{}: the robot refused the configuration (hash {:016x}, the robot's {:016x}): "
              "joint count, periods, limits or command mode differ",
              url_, hash_, a.hello_ack.config_hash));
        session_ = a.h.session;
        return;
      }
    }
    throw RuntimeFailure(fmt::format(
        "{}: no answer to HELLO within 2 s (is the peer running?){}", url_,
        rx_.foreign == 0 ? ""
                         : fmt::format("; {} datagrams came from other addresses than {}, which "
                                       "are ignored: a bridge must answer from the address it "
                                       "listens on",
                                       rx_.foreign, sock_.peer().text())));
  }
  bool read(RobotState& s, int64_t timeout_ns) override {
    // Drain the socket and keep the newest state (stale ones are dropped, never queued).
    uint8_t buf[proto::kMaxPacket];
    bool got = false;
    const uint64_t t_end =
        proto::now_ns() + static_cast<uint64_t>(std::max<int64_t>(0, timeout_ns));
    int drained = 0;
    for (;;) {
      const uint64_t now = proto::now_ns();
      const int64_t wait = got ? 0 : static_cast<int64_t>(t_end > now ? t_end - now : 0);
      if (!got && wait <= 0) return false;
      if (got && ++drained > proto::kMaxDrain) return true;  // a flood: go on with the newest
      proto::Endpoint from;
      const long n = sock_.receive(buf, sizeof buf, wait, &from);
      if (n < 0) {
        if (got) return true;
        continue;
      }
      proto::Packet p;
      if (!parse(buf, static_cast<size_t>(n), from, p)) continue;
      if (p.h.type == proto::Type::kFault) {
        fault_ = true;
        fault_reason_ = p.stop.reason;
        continue;
      }
      if (p.h.type != proto::Type::kState) continue;
      if (enabled_ && (p.state.status & proto::kMonitoring)) continue;  // queued before ENABLE
      // The tick is the loop's clock: it must advance, and by no more than a sequence number may.
      if (have_tick_ &&
          (p.state.tick <= last_tick_ || p.state.tick - last_tick_ > proto::kMaxSeqJump)) {
        ++rx_.jumps;
        continue;
      }
      have_tick_ = true;
      last_tick_ = p.state.tick;
      s.tick = p.state.tick;
      s.seq = p.h.seq;
      s.status = p.state.status | (fault_ ? proto::kPeerFault : 0u);
      s.fault_reason = fault_reason_;
      s.non_finite_field = proto::first_non_finite(p, s.non_finite_index, s.non_finite_value);
      s.ft_seq = p.state.ft_seq;
      s.rtt_ns = p.state.rtt_ns;
      s.q = VecN(joints_);
      s.qd = VecN(joints_);
      for (int i = 0; i < joints_; ++i) {
        s.q[i] = p.state.q[static_cast<size_t>(i)];
        s.qd[i] = p.state.qd[static_cast<size_t>(i)];
      }
      s.wrench = p.state.wrench;
      s.rx_ns = proto::now_ns();
      last_state_seq_ = p.h.seq;
      got = true;
    }
  }
  void enable() override {
    proto::Packet e;
    e.h.type = proto::Type::kEnable;
    const uint64_t t0 = proto::now_ns();
    while (proto::now_ns() - t0 < 1000000000ull) {
      send(e);
      proto::Packet a;
      if (wait_for(proto::Type::kEnableAck, a, 20000000, false)) {
        enabled_ = true;
        return;
      }
    }
    throw RuntimeFailure(fmt::format("{}: ENABLE not acknowledged within 1 s", url_));
  }
  void write(const RobotCommand& cmd) override {
    proto::Packet p;
    p.h.type = proto::Type::kCommand;
    p.command.reply_to = last_state_seq_;
    p.command.mode = cmd.mode;
    p.command.valid_for_ticks = cmd.valid_for_ticks;
    for (int i = 0; i < joints_; ++i) p.command.tau[static_cast<size_t>(i)] = cmd.tau[i];
    if (cmd.mode == proto::Mode::kPosition)
      for (int i = 0; i < joints_; ++i) {
        p.command.q_d[static_cast<size_t>(i)] = cmd.q_d[i];
        p.command.qd_d[static_cast<size_t>(i)] = cmd.qd_d[i];
      }
    send(p);
  }
  bool stop(uint32_t reason) override {
    proto::Packet p;
    p.h.type = proto::Type::kStop;
    p.stop.reason = reason;
    const uint64_t t0 = proto::now_ns();
    while (proto::now_ns() - t0 < 200000000ull) {
      send(p);
      proto::Packet a;
      if (wait_for(proto::Type::kStopAck, a, 20000000, false)) return true;
    }
    return false;
  }
  Pacing pacing() const override { return Pacing::kRobot; }
  std::string link_text() const override { return rx_.text(); }
  std::string name() const override { return url_; }

 private:
  void send(proto::Packet& p) { sock_.send_packet(p, session_, tx_seq_, rx_); }
  bool parse(const uint8_t* buf, size_t n, const proto::Endpoint& from, proto::Packet& p,
             bool any_session = false) {
    // Only the bridge's address is heard: a local process sending from another port can neither
    // forge a state nor answer a HELLO.
    if (!(from == sock_.peer())) return ++rx_.foreign, false;
    const proto::ParseError e = proto::decode(buf, n, p, joints_);
    if (e == proto::ParseError::kCrc) return ++rx_.crc_failures, false;
    if (e != proto::ParseError::kOk) return ++rx_.malformed, false;
    if (!any_session && p.h.session != session_) return ++rx_.wrong_session, false;
    // Every packet of the session counts in the sequence (acknowledgements too).
    return any_session || rx_.accept(p.h.seq);
  }
  bool wait_for(proto::Type t, proto::Packet& out, int64_t timeout_ns, bool any_session) {
    uint8_t buf[proto::kMaxPacket];
    const uint64_t t_end = proto::now_ns() + static_cast<uint64_t>(timeout_ns);
    for (;;) {
      const uint64_t now = proto::now_ns();
      if (now >= t_end) return false;
      proto::Endpoint from;
      const long n = sock_.receive(buf, sizeof buf, static_cast<int64_t>(t_end - now), &from);
      if (n < 0) continue;
      if (parse(buf, static_cast<size_t>(n), from, out, any_session) && out.h.type == t)
        return true;
    }
  }

  std::string url_, host_;
  int port_ = 0;
  const Case& c_;
  uint64_t hash_ = 0, TP_ns_ = 0;
  int divider_ = 6;
  int joints_ = 0;  // the case's arm: the session's joint count
  proto::UdpSocket sock_;
  proto::LinkCounters rx_;
  uint32_t session_ = 0, tx_seq_ = 0, last_state_seq_ = 0;
  uint64_t last_tick_ = 0;
  uint32_t fault_reason_ = 0;
  bool enabled_ = false, fault_ = false, have_tick_ = false;
};

}  // namespace

std::unique_ptr<RobotPort> detail::make_udp_port(const std::string& url, const Case& c) {
  return std::make_unique<UdpPort>(url, c);
}

}  // namespace vsfc
