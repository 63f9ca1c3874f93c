// The bridge side of protocol v2 (vsfc plant) against a host written from docs/protocol.md, for
// what vsfc run never sends: sequence jumps, commands out of the arm's limits or not finite, a
// HELLO for another joint count, joint entries beyond the session's.
// The plant runs lock-step in a thread (each tick waits for the answer to its state), so every
// exchange is deterministic whatever the machine's load.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <functional>
#include <limits>
#include <thread>
#include <vector>

#include "vsfc/io/case.hpp"
#include "vsfc/run/peer.hpp"
#include "vsfc/run/protocol.hpp"
#include "vsfc/run/runner.hpp"
#include "vsfc/util/errors.hpp"

namespace vsfc {
namespace {

using proto::Packet;
using proto::Type;

int next_port() {
  static int k = 0;
  return 20050 + (static_cast<int>(::getpid()) * 7 + 100 * k++) % 40000;
}

Case bridge_case() {
  return load_case(VSFC_SOURCE_DIR "/cases/paper-fig4-sign.toml",
                   {"simulate.duration_s=1", "reference.segment[1].start_s=0.3"});
}

// The number before `what` in a LinkCounters text ("..., 3 jumps").
long counter(const std::string& link, const std::string& what) {
  const size_t at = link.find(" " + what);
  if (at == std::string::npos) return -1;
  const size_t start = link.rfind(", ", at);
  return std::stol(link.substr(start == std::string::npos ? 0 : start + 2));
}

/// A host that speaks the protocol as documented: HELLO, ENABLE, one COMMAND per STATE, STOP.
class FakeHost {
 public:
  FakeHost(const Case& c, int port) : c_(c) {
    sock_.bind("127.0.0.1", 0);
    sock_.set_peer("127.0.0.1", port);
  }
  void send(Packet& p) { sock_.send_packet(p, session_, seq_, tx_); }
  /// Sends p with the given sequence number, leaving the host's own count unchanged.
  void send_with_seq(Packet p, uint32_t seq) {
    p.h.session = session_;
    p.h.seq = seq;
    uint8_t buf[proto::kMaxPacket];
    sock_.send(buf, proto::encode(p, buf));
  }
  uint32_t seq() const { return seq_; }
  /// The next packet of type t (others are skipped; FAULTs are kept in faults).
  bool next(Type t, Packet& out, double timeout_s = 2) {
    uint8_t buf[proto::kMaxPacket];
    const uint64_t t_end = proto::now_ns() + static_cast<uint64_t>(timeout_s * 1e9);
    while (proto::now_ns() < t_end) {
      const long n = sock_.receive(buf, sizeof buf, static_cast<int64_t>(t_end - proto::now_ns()));
      if (n < 0 || proto::decode(buf, static_cast<size_t>(n), out) != proto::ParseError::kOk)
        continue;
      if (out.h.type == Type::kFault) ++faults;
      if (out.h.type == Type::kState && enabled_ && (out.state.status & proto::kMonitoring))
        continue;  // queued before ENABLE
      if (out.h.type == t) return true;
    }
    return false;
  }
  /// HELLO with the case's hash; joints: the case's arm's count unless given.
  Packet hello(int joints = 0) {
    Packet h;
    h.h.type = Type::kHello;
    h.hello.config_hash = case_config_hash(c_);
    h.hello.joints = static_cast<uint16_t>(
        joints ? joints : static_cast<int>(robot_description(c_).joints.size()));
    h.hello.position_period_ns = 1766667;
    send(h);
    Packet a;
    EXPECT_TRUE(next(Type::kHelloAck, a));
    return a;
  }
  void connect() {
    Packet a = hello();
    ASSERT_TRUE(a.hello_ack.accepted);
    session_ = a.h.session;
    Packet e;
    e.h.type = Type::kEnable;
    send(e);
    ASSERT_TRUE(next(Type::kEnableAck, a));
    enabled_ = true;
  }
  /// A valid command answering st: hold the measured position through the bridge's own loop.
  static Packet hold_at(const Packet& st) {
    Packet c;
    c.h.type = Type::kCommand;
    c.command.reply_to = st.h.seq;
    c.command.mode = proto::Mode::kPosition;
    c.command.valid_for_ticks = 10;
    c.command.q_d = st.state.q;
    return c;
  }
  /// Waits for the next STATE and answers it (with `answer` when given); false on no state.
  bool exchange(Packet* state = nullptr, Packet* answer = nullptr) {
    Packet st;
    if (!next(Type::kState, st)) return false;
    if (state) *state = st;
    Packet c = hold_at(st);
    if (answer) {
      answer->command.reply_to = st.h.seq;
      c = *answer;
    }
    send(c);
    return true;
  }
  void stop() {
    Packet s;
    s.h.type = Type::kStop;
    send(s);
    Packet a;
    next(Type::kStopAck, a);
  }
  long faults = 0;

 private:
  const Case& c_;
  proto::UdpSocket sock_;
  proto::LinkCounters tx_;
  uint32_t session_ = 0, seq_ = 0;
  bool enabled_ = false;
};

struct Peer {
  explicit Peer(const Case& c, double wait_hello_s = 5) : port(next_port()) {
    o.listen = "udp://127.0.0.1:" + std::to_string(port);
    o.realtime = false;
    o.quiet = true;
    o.wait_hello_s = wait_hello_s;
    o.profile = "soft";  // a host starved by a loaded machine is not what these tests check
    thread = std::thread([this, &c] {
      try {
        rep = run_peer(c, o);
      } catch (const std::exception& e) {
        error = e.what();
      }
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ~Peer() {
    if (thread.joinable()) thread.join();
  }
  void join() { thread.join(); }
  int port;
  PeerOptions o;
  PeerReport rep;
  std::string error;
  std::thread thread;
};

// One CRC-valid COMMAND of the session with its seq 1e6 ahead used to be adopted: every later
// command was "reordered", none was applied and the bridge's watchdog disabled the arm.
TEST(Bridge, ASequenceJumpFromTheHostIsCountedAndDropped) {
  const Case c = bridge_case();
  Peer peer(c);
  FakeHost h(c, peer.port);
  h.connect();
  Packet st;
  for (int i = 0; i < 50; ++i) ASSERT_TRUE(h.exchange(&st));
  h.send_with_seq(FakeHost::hold_at(st), h.seq() + 1000000);
  for (int i = 0; i < 50; ++i) ASSERT_TRUE(h.exchange(&st));
  EXPECT_EQ(st.state.status & (proto::kHolding | proto::kWatchdog), 0u) << st.state.status;
  h.stop();
  peer.join();
  EXPECT_TRUE(peer.error.empty()) << peer.error;
  EXPECT_FALSE(peer.rep.watchdog) << peer.rep.end;
  EXPECT_EQ(counter(peer.rep.link, "jumps"), 1) << peer.rep.link;
}

// A command answering a state the bridge has not sent yet is not applied (counted as expired).
TEST(Bridge, ACommandForAStateNotSentYetIsExpired) {
  const Case c = bridge_case();
  Peer peer(c);
  FakeHost h(c, peer.port);
  h.connect();
  Packet st;
  for (int i = 0; i < 20; ++i) ASSERT_TRUE(h.exchange(&st));
  Packet early = FakeHost::hold_at(st);
  early.command.reply_to = st.h.seq + 100;
  h.send(early);
  for (int i = 0; i < 20; ++i) ASSERT_TRUE(h.exchange(&st));
  h.stop();
  peer.join();
  EXPECT_EQ(counter(peer.rep.link, "expired"), 1) << peer.rep.link;
  EXPECT_FALSE(peer.rep.watchdog) << peer.rep.end;
}

// A COMMAND with a torque of 1e308 made the plant's integrator fail (exit 3, no FAULT, no hold);
// NaN was silently replaced by zero. Every command that is not finite in any field, or beyond
// the arm's limits, is rejected: FAULT to the host, the arm holds, then disables.
TEST(Bridge, ABadCommandIsRejectedWithAFaultAndTheArmHolds) {
  const Case c = bridge_case();
  const auto& joints = robot_description(c).joints;
  struct Bad {
    const char* what;
    std::function<void(proto::Command&)> spoil;
    const char* named;  // in the plant's reason
  };
  const double nan = std::nan(""), inf = std::numeric_limits<double>::infinity();
  const std::vector<Bad> bad = {
      {"torque 1e308", [](proto::Command& m) { m.mode = proto::Mode::kTorque, m.tau[0] = 1e308; },
       "tau[0] = 1e+308"},
      {"torque NaN", [&](proto::Command& m) { m.mode = proto::Mode::kTorque, m.tau[1] = nan; },
       "tau[1] = nan"},
      {"torque just beyond the drives' limit",
       [&](proto::Command& m) {
         m.mode = proto::Mode::kTorque;
         const double lim = std::isfinite(joints[2].tau_max_N_m) ? joints[2].tau_max_N_m
                                                                 : kPlantDriveLimitDefault_N_m;
         m.tau[2] = -std::nextafter(lim, inf);
       },
       "beyond the arm's limit"},
      {"torque beyond a stated tau_max", nullptr, "tau[1] = 91 N m"},
      {"position set-point NaN", [&](proto::Command& m) { m.q_d[3] = nan; }, "q_d[3] = nan"},
      {"rate set-point beyond qd_max",
       [&](proto::Command& m) { m.qd_d[4] = 2 * joints[4].qd_max_rad_s; }, "qd_d[4]"},
      {"position set-point a turn away", [&](proto::Command& m) { m.q_d[0] += 2 * M_PI; },
       "half a turn"},
      {"an unused field infinite", [&](proto::Command& m) { m.tau[5] = -inf; }, "tau[5] = -inf"},
      // The host's HELLO states no watchdog: the bridge's own (soft: 142 ticks) is the agreed one.
      {"an expiry beyond the agreed watchdog", [&](proto::Command& m) { m.valid_for_ticks = 143; },
       "valid_for_ticks = 143 outside the agreed 1..142"},
  };
  // An arm that states its limits (a case other than the paper's, whose PUMA states none).
  const Case limited = load_case(VSFC_SOURCE_DIR "/cases/paper-fig4-sign.toml",
                                 {"simulate.duration_s=1", "reference.segment[1].start_s=0.3",
                                  "robot.tau_max_N_m=[90, 90, 90, 10, 10, 10]"});
  for (const Bad& b : bad) {
    SCOPED_TRACE(b.what);
    const bool stated = !b.spoil;
    const Case& cc = stated ? limited : c;
    Peer peer(cc);
    FakeHost h(cc, peer.port);
    h.connect();
    Packet st;
    for (int i = 0; i < 20; ++i) ASSERT_TRUE(h.exchange(&st));
    Packet cmd = FakeHost::hold_at(st);
    if (stated) {
      cmd.command.mode = proto::Mode::kTorque;
      cmd.command.tau[1] = 91;
    } else {
      b.spoil(cmd.command);
    }
    ASSERT_TRUE(h.exchange(&st, &cmd));
    // The answer: a FAULT, and from the next state on the bridge holds with PEER_FAULT set.
    if (!h.next(Type::kState, st)) {
      peer.join();
      FAIL() << "no state after the bad command; the plant: " << peer.error << peer.rep.end;
    }
    EXPECT_EQ(h.faults, 1);
    EXPECT_NE(st.state.status & proto::kHolding, 0u) << st.state.status;
    EXPECT_NE(st.state.status & proto::kPeerFault, 0u) << st.state.status;
    h.stop();
    peer.join();
    EXPECT_TRUE(peer.error.empty()) << peer.error;  // the plant did not fail
    EXPECT_TRUE(peer.rep.fault);
    EXPECT_NE(peer.rep.end.find("rejected a COMMAND"), std::string::npos) << peer.rep.end;
    EXPECT_NE(peer.rep.end.find(b.named), std::string::npos) << peer.rep.end;
  }
}

// A HELLO for another joint count is refused as a configuration (reason 1), the HELLO_ACK says
// the bridge's count, and the bridge names both (also for counts the protocol cannot carry).
TEST(Bridge, AHelloWithAnotherJointCountIsRefusedNamingBothCounts) {
  const Case c = bridge_case();
  for (const int joints : {7, 5, 13, 0xFFFF}) {
    SCOPED_TRACE(joints);
    Peer peer(c, /*wait_hello_s=*/0.5);
    FakeHost h(c, peer.port);
    const Packet a = h.hello(joints);
    EXPECT_FALSE(a.hello_ack.accepted);
    EXPECT_EQ(a.hello_ack.reason, proto::Refusal::kConfiguration);
    EXPECT_EQ(a.hello_ack.joints, 6);
    peer.join();
    EXPECT_TRUE(peer.error.empty()) << peer.error;
    EXPECT_NE(
        peer.rep.end.find(fmt::format("the host's arm has {} joints, this plant's 6", joints)),
        std::string::npos)
        << peer.rep.end;
    EXPECT_NE(peer.rep.end.find("protocol v2 carries 1..12"), std::string::npos) << peer.rep.end;
  }
}

// A COMMAND with a joint entry beyond the session's six (here tau[6], q_d[11]) is malformed:
// dropped and counted, never applied; the session goes on with the next valid command.
TEST(Bridge, ACommandWithAnEntryBeyondTheSessionsJointsIsDropped) {
  const Case c = bridge_case();
  Peer peer(c);
  FakeHost h(c, peer.port);
  h.connect();
  Packet st;
  for (int i = 0; i < 20; ++i) ASSERT_TRUE(h.exchange(&st));
  Packet bad = FakeHost::hold_at(st);
  bad.command.mode = proto::Mode::kTorque;
  bad.command.tau[6] = 50;
  ASSERT_TRUE(h.exchange(&st, &bad));
  Packet nan = FakeHost::hold_at(st);
  nan.command.q_d[11] = std::nan("");
  ASSERT_TRUE(h.exchange(&st, &nan));
  for (int i = 0; i < 20; ++i) ASSERT_TRUE(h.exchange(&st));
  EXPECT_EQ(st.state.status & (proto::kHolding | proto::kPeerFault | proto::kWatchdog), 0u)
      << st.state.status;
  h.stop();
  peer.join();
  EXPECT_TRUE(peer.error.empty()) << peer.error;
  EXPECT_FALSE(peer.rep.fault) << peer.rep.end;
  EXPECT_EQ(h.faults, 0);
  EXPECT_EQ(counter(peer.rep.link, "malformed"), 2) << peer.rep.link;
  // Its STATEs carry six joints: every entry beyond is zero.
  for (size_t j = 6; j < proto::kMaxJoints; ++j) {
    EXPECT_EQ(st.state.q[j], 0.0);
    EXPECT_EQ(st.state.qd[j], 0.0);
    EXPECT_EQ(st.state.tau_applied[j], 0.0);
  }
}

}  // namespace
}  // namespace vsfc
