// vsfc run against vsfc plant on loopback: the controller is shared (equivalence with simulate),
// and every fault of the issue stops or degrades the way docs/runner.md says. All in process:
// the peer runs in a thread, on a port of its own per test. Bounded in time: 1.2 s runs. The
// peer runs lock-step (it integrates each tick with the answer to its state) unless a test asks
// for real time: the faults are defined in ticks, and a loaded CI machine must not turn a late
// answer into a different run.
#include "vsfc/run/runner.hpp"

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <memory>
#include <sstream>
#include <thread>
#include <tuple>

#include "vsfc/control/controller.hpp"
#include "vsfc/io/case.hpp"
#include "vsfc/run/peer.hpp"
#include "vsfc/run/run_log.hpp"

namespace vsfc {
namespace {

int next_port() {
  static int k = 0;
  return 20000 + (static_cast<int>(::getpid()) * 7 + 100 * k++) % 40000;
}

Case short_case(double duration = 1.2) {
  return load_case(
      VSFC_SOURCE_DIR "/cases/paper-fig4-sign.toml",
      {"simulate.duration_s=" + std::to_string(duration), "reference.segment[1].start_s=0.3"});
}

struct Outcome {
  RunReport run;
  PeerReport peer;
  std::vector<TrajectoryRow> log;
  std::string log_path;
};

// A local process other than the host and the bridge: it acts once, from the run's cycle hook,
// at a given cycle (so the action lands in the middle of the session, deterministically).
struct Intruder {
  int port = 0;         // the plant's
  long at_cycle = 100;  // when it acts
  std::function<void(proto::UdpSocket&, int port)> act;
  long cycle = 0;
  std::unique_ptr<proto::UdpSocket> sock;
};
Intruder* g_intruder = nullptr;
void intruder_leave() {
  if (g_intruder && g_intruder->cycle++ == g_intruder->at_cycle) {
    g_intruder->sock = std::make_unique<proto::UdpSocket>();
    g_intruder->sock->bind("127.0.0.1", 0);
    g_intruder->act(*g_intruder->sock, g_intruder->port);
  }
}

// The number before `what` in a LinkCounters text ("..., 3 from other sources, ...").
long counter(const std::string& link, const std::string& what) {
  const size_t at = link.find(" " + what);
  if (at == std::string::npos) return -1;
  const size_t start = link.rfind(", ", at);
  return std::stol(link.substr(start == std::string::npos ? 0 : start + 2));
}

// Runs whose timeouts are not the limit under test pass profile "soft" (both sides, 250 ms
// timeouts), so that a scheduler stall of a loaded CI machine is not taken for a lost link or a
// silent host (lock-step too: the runner's state timeout is wall time); the strict 3- and 10-tick
// limits are what the link-loss and watchdog tests check.
Outcome run_against_peer(const Case& c, const PeerFaults& faults, bool realtime = false,
                         Intruder* intruder = nullptr, const std::string& profile = "strict") {
  const int port = next_port();
  const std::string url = "udp://127.0.0.1:" + std::to_string(port);
  PeerOptions po;
  po.listen = url;
  po.realtime = realtime;
  po.faults = faults;
  po.quiet = true;
  po.wait_hello_s = 5;
  po.profile = profile;
  Outcome out;
  std::thread peer([&] { out.peer = run_peer(c, po); });
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  RunOptions ro;
  ro.robot = url;
  ro.rt = "off";
  ro.quiet = true;
  ro.profile = profile;
  out.log_path = "/tmp/vsfc_run_test_" + std::to_string(::getpid()) + "_" +
                 std::to_string(next_port()) + ".csv";
  ro.log = out.log_path;
  if (intruder) {
    intruder->port = port;
    g_intruder = intruder;
    set_run_cycle_hooks(nullptr, intruder_leave);
  }
  out.run = run_robot(c, ro);
  set_run_cycle_hooks(nullptr, nullptr);
  g_intruder = nullptr;
  peer.join();
  out.log = read_trajectory_csv(out.log_path);
  return out;
}

void cleanup(const Outcome& o) {
  std::filesystem::remove(o.log_path);
  std::filesystem::remove(o.log_path + ".fault.csv");
}

// A CSV as text: its '#' lines, its column names and its rows (for the runner's own columns,
// which read_trajectory_csv does not return).
struct Csv {
  std::vector<std::string> comments, names;
  std::vector<std::vector<double>> rows;
  double at(size_t row, const std::string& name) const {
    const auto it = std::find(names.begin(), names.end(), name);
    return it == names.end() ? std::nan("") : rows[row][static_cast<size_t>(it - names.begin())];
  }
};
Csv read_csv(const std::string& path) {
  Csv c;
  std::ifstream in(path);
  for (std::string line; std::getline(in, line);) {
    if (line.empty()) continue;
    if (line[0] == '#') {
      c.comments.push_back(line);
      continue;
    }
    std::vector<std::string> f;
    std::istringstream ls(line);
    for (std::string x; std::getline(ls, x, ',');) f.push_back(x);
    if (c.names.empty()) {
      c.names = f;
      continue;
    }
    std::vector<double> v;
    for (const auto& x : f) v.push_back(std::strtod(x.c_str(), nullptr));
    c.rows.push_back(v);
  }
  return c;
}

// The log holds every cycle from the first up to the stop: consecutive position ticks (the
// peer runs lock-step, so no state is skipped), and after a link loss one row (phase 3) at the
// tick where the state timeout expired.
void expect_complete_log(const Outcome& o) {
  ASSERT_FALSE(o.log.empty());
  EXPECT_EQ(static_cast<long>(o.log.size()), o.run.cycles);
  const Csv csv = read_csv(o.log_path);
  ASSERT_EQ(csv.rows.size(), o.log.size());
  const double TP = 0.0106 / 6;
  for (size_t i = 1; i < o.log.size(); ++i) {
    const bool lost = csv.at(i, "phase") == 3;
    ASSERT_EQ(lost, i + 1 == o.log.size() && o.run.trip == Trip::kLinkLost) << "row " << i;
    ASSERT_EQ(csv.at(i, "missed_ticks"),
              lost ? csv.at(i, "robot_tick") - csv.at(i - 1, "robot_tick") - 1 : 0)
        << "row " << i;
    ASSERT_NEAR(o.log[i].t - o.log[i - 1].t, TP * (1 + csv.at(i, "missed_ticks")), 1e-9)
        << "row " << i;
  }
}

TEST(Runner, LoopbackRunReproducesSimulateExactly) {
  const Case c = short_case();
  const SimulationResult sim = simulate(c);
  // Lock-step pacing: the peer integrates each tick with the answer to its state, however late
  // the host's scheduler lets it arrive (in real time a late answer is a different, physical
  // run: the previous torque is held; LoopbackRealTimeRun below).
  const Outcome o = run_against_peer(c, {}, /*realtime=*/false, nullptr, "soft");
  EXPECT_TRUE(o.run.completed) << o.run.reason;
  ASSERT_EQ(o.log.size(), sim.rows.size());
  // Same plant code, same controller object type and inputs, doubles carried bit for bit by the
  // protocol and the log: the trajectories agree to the last bit; 1e-12 allows nothing physical.
  double worst = 0;
  for (size_t i = 0; i < sim.rows.size(); ++i) {
    const auto& a = sim.rows[i];
    const auto& b = o.log[i];
    worst =
        std::max({worst, (a.q - b.q).cwiseAbs().maxCoeff(), (a.qd - b.qd).cwiseAbs().maxCoeff(),
                  (a.tau - b.tau).cwiseAbs().maxCoeff(),
                  (a.f_meas - b.f_meas).cwiseAbs().maxCoeff(), (a.h - b.h).cwiseAbs().maxCoeff()});
    if (worst > 1e-12) {
      ADD_FAILURE() << "first difference at row " << i << " t = " << a.t << ": tau "
                    << (a.tau - b.tau).cwiseAbs().maxCoeff() << " q "
                    << (a.q - b.q).cwiseAbs().maxCoeff() << " f_meas "
                    << (a.f_meas - b.f_meas).cwiseAbs().maxCoeff();
      break;
    }
  }
  EXPECT_LE(worst, 1e-12);
  EXPECT_FALSE(o.peer.watchdog);
  cleanup(o);
}

TEST(Runner, LoopbackRealTimeRunCompletesAndMatchesWhileNoCommandIsLate) {
  const Case c = short_case();
  const SimulationResult sim = simulate(c);
  const Outcome o = run_against_peer(c, {}, /*realtime=*/true, nullptr, "soft");
  EXPECT_TRUE(o.run.completed) << o.run.reason;
  ASSERT_EQ(o.log.size(), sim.rows.size());
  if (o.peer.late_commands == 0) {
    for (size_t i = 0; i < sim.rows.size(); ++i) ASSERT_EQ(o.log[i].tau, sim.rows[i].tau) << i;
  } else {
    // A late answer holds the previous torque for a tick: another physical run, as different as
    // the machine made answers late (a bound on it would be a timing threshold). It stays within
    // its limits: it completed, and no force sample came near the force limit.
    double fmax = 0;
    for (const auto& r : o.log) fmax = std::max(fmax, r.f_meas.cwiseAbs().maxCoeff());
    EXPECT_LT(fmax, c.run.force_limit_N) << o.peer.late_commands << " late commands";
  }
  cleanup(o);
}

TEST(Runner, SimBackendIsTheSamePlant) {
  const Case c = short_case();
  const SimulationResult sim = simulate(c);
  RunOptions ro;
  ro.robot = "sim:max";
  ro.rt = "off";
  ro.log = "/tmp/vsfc_run_sim_" + std::to_string(::getpid()) + ".csv";
  const RunReport r = run_robot(c, ro);
  EXPECT_TRUE(r.completed) << r.reason;
  const auto log = read_trajectory_csv(ro.log);
  ASSERT_EQ(log.size(), sim.rows.size());
  for (size_t i = 0; i < log.size(); ++i) ASSERT_EQ(log[i].tau, sim.rows[i].tau) << i;
  // Replaying the recording through the controller gives the logged commands.
  RunOptions rp;
  rp.robot = "replay:" + ro.log;
  rp.rt = "off";
  const RunReport rr = run_robot(c, rp);
  EXPECT_EQ(rr.trip, Trip::kNone) << rr.reason;
  EXPECT_LE(rr.replay_max_diff, 1e-9);
  std::filesystem::remove(ro.log);
}

// The strict limits under test are wall time: on a loaded machine a scheduling stall longer than
// 3 ticks may trip link_lost before the fault is injected. That run is the same limit working,
// but it says nothing about the fault: it is repeated (at most 10 times), and the assertions
// apply to the first run that reached the fault (robot time `fault_s`).
Outcome run_reaching(double fault_s, const Case& c, const PeerFaults& f) {
  for (int attempt = 1;; ++attempt) {
    Outcome o = run_against_peer(c, f);
    const bool early = o.run.trip == Trip::kLinkLost && o.log.size() >= 2 &&
                       o.log[o.log.size() - 2].t < fault_s - 2 * 0.0106 / 6;
    if (!early || attempt == 10) return o;
    cleanup(o);
  }
}

TEST(Runner, PeerThatStopsAnsweringIsDetectedWithinThreeTicks) {
  PeerFaults f;
  f.stop_at_s = 0.5;
  const Outcome o = run_reaching(0.5, short_case(), f);
  EXPECT_EQ(o.run.trip, Trip::kLinkLost) << o.run.reason;
  EXPECT_NE(o.run.reason.find("no STATE for 3 ticks"), std::string::npos) << o.run.reason;
  // The last state was the one before 0.5 s; the runner gives up 3 ticks (5.3 ms) later, and
  // the log's last row (phase 3, trip 10) says so.
  ASSERT_GE(o.log.size(), 2u);
  EXPECT_NEAR(o.log[o.log.size() - 2].t, 0.5, 2 * 0.0106 / 6);
  EXPECT_NEAR(o.log.back().t - o.log[o.log.size() - 2].t, 3 * 0.0106 / 6, 1e-9);
  expect_complete_log(o);
  cleanup(o);
}

TEST(Runner, FivePercentLossIsCountedAndTheRunStaysWithinItsLimits) {
  PeerFaults f;
  f.loss = 0.05;
  f.seed = 3;
  const Case c = short_case();
  // Real time: a lost state is a tick the host never sees; the peer's next state comes on time.
  const Outcome o = run_against_peer(c, f, /*realtime=*/true, nullptr, "soft");
  EXPECT_TRUE(o.run.completed) << o.run.reason;
  EXPECT_GT(o.run.missed_slots, 0);  // lost states show up as skipped robot ticks
  EXPECT_NE(o.run.link.find("lost"), std::string::npos);
  double fmax = 0;
  for (const auto& r : o.log) fmax = std::max(fmax, r.f_meas.cwiseAbs().maxCoeff());
  EXPECT_LT(fmax, c.run.force_limit_N);
  EXPECT_FALSE(o.peer.watchdog);
  cleanup(o);
}

TEST(Runner, BurstLongerThanTheWatchdogStopsBothSides) {
  PeerFaults f;
  f.burst_at_s = 0.4;
  f.burst_ticks = 30;  // > command_valid_ticks (10) and > state_timeout_ticks (3)
  const Outcome o = run_reaching(0.4, short_case(), f);
  EXPECT_EQ(o.run.trip, Trip::kLinkLost) << o.run.reason;
  EXPECT_TRUE(o.peer.watchdog) << o.peer.end;
  EXPECT_NE(o.peer.end.find("watchdog"), std::string::npos);
  expect_complete_log(o);
  cleanup(o);
}

TEST(Runner, MalformedCrcBadAndForeignPacketsAreRejectedAndCounted) {
  PeerFaults f;
  f.corrupt = 0.05, f.wrong_session = 0.05, f.garbage = 0.05, f.duplicate = 0.05;
  f.seed = 5;
  const Outcome o = run_against_peer(short_case(), f, /*realtime=*/true, nullptr, "soft");
  // A corrupted state is a lost state: the run goes on.
  EXPECT_TRUE(o.run.completed) << o.run.reason;
  for (const char* what : {" CRC failures", " malformed", " wrong session", " duplicates"}) {
    const size_t at = o.run.link.find(what);
    ASSERT_NE(at, std::string::npos) << o.run.link;
    const size_t start = o.run.link.rfind(", ", at);
    EXPECT_NE(o.run.link.substr(start + 2, at - start - 2), "0") << what << ": " << o.run.link;
  }
  cleanup(o);
}

// One 5-byte datagram from any local socket used to become the plant's peer (its sender was
// remembered before the packet was decoded): the replies went there and the run ended link_lost.
TEST(Runner, GarbageFromAnotherSocketDoesNotRetargetThePlant) {
  Intruder in;
  in.act = [](proto::UdpSocket& s, int port) {
    s.set_peer("127.0.0.1", port);
    const uint8_t junk[5] = {1, 2, 3, 4, 5};
    s.send(junk, sizeof junk);
  };
  const Outcome o = run_against_peer(short_case(), {}, false, &in, "soft");
  EXPECT_TRUE(o.run.completed) << trip_name(o.run.trip) << ": " << o.run.reason;
  EXPECT_EQ(counter(o.peer.link, "from other sources"), 1) << o.peer.link;
  EXPECT_FALSE(o.peer.watchdog);
  cleanup(o);
}

// A valid HELLO (the right configuration hash) from another port in the middle of a session is
// not answered and changes nothing: the host of the session is the sender of the first one.
TEST(Runner, HelloFromAnotherPortDuringASessionIsIgnored) {
  const Case c = short_case();
  Intruder in;
  bool answered = true;
  in.act = [&](proto::UdpSocket& s, int port) {
    s.set_peer("127.0.0.1", port);
    proto::Packet h;
    h.h.type = proto::Type::kHello;
    h.hello.config_hash = case_config_hash(c);
    h.hello.position_period_ns = 1766667;
    proto::LinkCounters lc;
    uint32_t seq = 0;
    s.send_packet(h, 0, seq, lc);
    uint8_t buf[proto::kMaxPacket];
    answered = s.receive(buf, sizeof buf, 20000000) >= 0;
  };
  const Outcome o = run_against_peer(c, {}, false, &in, "soft");
  EXPECT_TRUE(o.run.completed) << trip_name(o.run.trip) << ": " << o.run.reason;
  EXPECT_FALSE(answered);
  EXPECT_EQ(counter(o.peer.link, "from other sources"), 1) << o.peer.link;
  cleanup(o);
}

// The runner's side: a STATE of the session (the next seq, a 1 kN wrench) forged by a local
// process that learned the session is dropped because it comes from another port.
TEST(Runner, StateForgedFromAnotherPortIsDropped) {
  PeerFaults f;
  f.spoof_at_s = 0.5;
  const Outcome o = run_against_peer(short_case(), f, /*realtime=*/false, nullptr, "soft");
  EXPECT_TRUE(o.run.completed) << trip_name(o.run.trip) << ": " << o.run.reason;
  EXPECT_EQ(counter(o.run.link, "from other sources"), 1) << o.run.link;
  EXPECT_EQ(counter(o.run.link, "duplicates"), 0) << o.run.link;
  for (const auto& r : o.log) ASSERT_LT(r.f_meas.cwiseAbs().maxCoeff(), 100.0) << r.t;
  cleanup(o);
}

// A flood of garbage from another socket is counted and dropped; the plant goes on with its
// ticks (each receive reads at most kMaxDrain datagrams). A flood fills the plant's socket
// buffer, so a command may be lost with it: in real time that is a late command (held), and the
// soft profile's timeouts let the run complete on a loaded machine.
TEST(Runner, FloodFromAnotherSocketIsCountedAndDropped) {
  Intruder in;
  in.act = [](proto::UdpSocket& s, int port) {
    s.set_peer("127.0.0.1", port);
    uint8_t junk[64] = {};
    for (int i = 0; i < 2000; ++i) s.send(junk, sizeof junk);
  };
  const Outcome o = run_against_peer(short_case(), {}, /*realtime=*/true, &in, "soft");
  EXPECT_TRUE(o.run.completed) << trip_name(o.run.trip) << ": " << o.run.reason;
  EXPECT_GT(counter(o.peer.link, "from other sources"), 0) << o.peer.link;
  EXPECT_FALSE(o.peer.watchdog);
  cleanup(o);
}

// One CRC-valid STATE of the session with its seq 1e6 ahead used to be adopted: every later
// state was "reordered" and the run ended link_lost. It is counted as a jump and dropped.
TEST(Runner, ASequenceJumpFromThePlantIsCountedAndDropped) {
  PeerFaults f;
  f.seq_jump_at_s = 0.5;
  const Outcome o = run_against_peer(short_case(), f, /*realtime=*/false, nullptr, "soft");
  EXPECT_TRUE(o.run.completed) << trip_name(o.run.trip) << ": " << o.run.reason;
  EXPECT_EQ(counter(o.run.link, "jumps"), 1) << o.run.link;
  EXPECT_EQ(counter(o.run.link, "reordered"), 0) << o.run.link;
  cleanup(o);
}

// The tick is the loop's clock: one STATE whose tick jumps 1e6 ahead used to put a 1767 s jump
// into the log's time and a million missed ticks into the report. It is dropped: a lost state,
// so the peer runs in real time (lock-step, a lost state is a lost link), in the soft profile.
TEST(Runner, ATickJumpIsDroppedLikeALostState) {
  PeerFaults f;
  f.tick_jump_at_s = 0.5;
  const Outcome o = run_against_peer(short_case(), f, /*realtime=*/true, nullptr, "soft");
  EXPECT_TRUE(o.run.completed) << trip_name(o.run.trip) << ": " << o.run.reason;
  EXPECT_EQ(counter(o.run.link, "jumps"), 1) << o.run.link;
  // Skipped states (that one, and any the runner drained past when late) are a few ticks, far
  // from a million.
  EXPECT_LT(o.run.missed_slots, static_cast<long>(proto::kMaxSeqJump));
  const double TP = 0.0106 / 6;
  for (size_t i = 1; i < o.log.size(); ++i) {
    ASSERT_GT(o.log[i].t, o.log[i - 1].t) << i;
    ASSERT_LT(o.log[i].t - o.log[i - 1].t, proto::kMaxSeqJump * TP) << i;
  }
  cleanup(o);
}

TEST(Runner, ForceSpikeTripsWithinOneCycle) {
  PeerFaults f;
  f.spike_at_s = 0.6;
  f.spike_N = 100;
  const Case c = short_case();
  const Outcome o = run_against_peer(c, f, /*realtime=*/false, nullptr, "soft");
  EXPECT_EQ(o.run.trip, Trip::kForceLimit) << o.run.reason;
  // The cycle that first sees the spike is the cycle that trips: the log marks it.
  size_t first = o.log.size();
  for (size_t i = 0; i < o.log.size() && first == o.log.size(); ++i)
    if (o.log[i].f_meas.cwiseAbs().maxCoeff() > c.run.force_limit_N) first = i;
  ASSERT_LT(first, o.log.size());
  EXPECT_NEAR(o.run.t_end_s, o.log[first].t, 1e-9);
  EXPECT_TRUE(std::filesystem::exists(o.log_path + ".fault.csv"));
  // The stop sequence unloads: the desired force ramps to zero before the robot is stopped.
  EXPECT_NEAR(o.log.back().f_d.z(), 0.0, 0.1);
  expect_complete_log(o);
  cleanup(o);
}

TEST(Runner, NanFrozenAndSaturatedSensorsTrip) {
  const std::vector<std::pair<Trip, PeerFaults>> faults = [] {
    PeerFaults nan, frozen, sat;
    nan.nan_at_s = 0.5;
    frozen.freeze_sensor_at_s = 0.5;
    sat.saturate_at_s = 0.5;
    return std::vector<std::pair<Trip, PeerFaults>>{
        {Trip::kNonFinite, nan}, {Trip::kStaleSensor, frozen}, {Trip::kSensorSaturated, sat}};
  }();
  for (const auto& [want, f] : faults) {
    const Outcome o = run_against_peer(short_case(), f, /*realtime=*/false, nullptr, "soft");
    EXPECT_EQ(o.run.trip, want) << trip_name(want) << ": " << o.run.reason;
    EXPECT_NEAR(o.run.t_end_s, 0.5, 4 * 0.0106);  // the stale check waits 3 force periods
    expect_complete_log(o);
    cleanup(o);
  }
}

// A NaN in any field of a STATE trips non_finite and the reason names the field; tau_applied,
// which the loop does not use, used to pass unseen.
TEST(Runner, NanInAnyStateFieldTripsNamingIt) {
  for (const char* field : {"q", "qd", "tau_applied", "wrench"}) {
    PeerFaults f;
    f.nan_at_s = 0.5;
    f.nan_in = field;
    const Outcome o = run_against_peer(short_case(), f, /*realtime=*/false, nullptr, "soft");
    EXPECT_EQ(o.run.trip, Trip::kNonFinite) << field << ": " << o.run.reason;
    EXPECT_NE(o.run.reason.find(std::string(field) + "["), std::string::npos) << o.run.reason;
    cleanup(o);
  }
}

TEST(Runner, LossOfContactTripsTheWorkspaceBox) {
  PeerFaults f;
  f.lose_contact_at_s = 0.4;
  // With the surface gone the force loop drives the tool on at K_i u0 (an admittance: 0.16 mm/s
  // here) until the workspace box, 0.1 mm deep along the normal, stops it.
  const Case c = load_case(VSFC_SOURCE_DIR "/cases/paper-fig4-sign.toml",
                           {"simulate.duration_s=3", "reference.segment[1].start_s=0.3",
                            "controller.integrator_gain_m_per_N_s=[1.6e-4, 1.6e-4, 1.6e-4]",
                            "run.workspace_half_size_m=[0.05, 0.05, 1e-4]"});
  const Outcome o = run_against_peer(c, f, /*realtime=*/false, nullptr, "soft");
  EXPECT_EQ(o.run.trip, Trip::kWorkspace) << trip_name(o.run.trip) << ": " << o.run.reason;
  EXPECT_GT(o.run.t_end_s, 0.4);
  expect_complete_log(o);
  cleanup(o);
}

// Every stop reason is written down twice: in the log's trip column (from the cycle that trips
// to the last) and in the fault dump, both ending with the same "# end:" line. link_lost used
// to leave no trace in either. A stop while monitoring has no cycle: its trace is that line.
TEST(Runner, EveryStopReasonIsInTheLogAndTheFaultDump) {
  struct Provoke {
    Trip trip;
    std::string robot;  // "udp" (against the plant) or "sim:max"
    std::vector<std::string> sets;
    PeerFaults faults;
    bool realtime = false;
    bool operator_stop = false;
    bool replay = false;
  };
  PeerFaults nan, frozen, sat, spike, silent, deaf, mute;
  nan.nan_at_s = frozen.freeze_sensor_at_s = sat.saturate_at_s = spike.spike_at_s = 0.5;
  spike.spike_N = 100;
  silent.stop_at_s = 0.5;
  deaf.drop_commands_at_s = 0.5;
  mute.stop_at_s = 0;  // answers the HELLO, then nothing
  const std::vector<Provoke> all = {
      {Trip::kNonFinite, "udp", {}, nan},
      {Trip::kStaleSensor, "udp", {}, frozen},
      {Trip::kSensorSaturated, "udp", {}, sat},
      {Trip::kForceLimit, "udp", {}, spike},
      {Trip::kWorkspace, "sim:max", {"run.workspace_half_size_m=[1e-7, 1e-7, 1e-7]"}, {}},
      // The start pose has q2 = 0.42609 rad and pressing harder lowers it by 6e-5 rad: a lower
      // limit just below the start is crossed during the run (the PUMA's other ranges kept).
      {Trip::kJointLimit,
       "sim:max",
       {"run.check_joint_limits=true",
        "robot.q_min_rad=[-2.7925, 0.42608, -3.927, -1.9199, -1.7453, -4.6426]"},
       {}},
      {Trip::kJointVelocity,
       "sim:max",
       {"robot.qd_max_rad_s=[1e-6, 1e-6, 1e-6, 1e-6, 1e-6, 1e-6]"},
       {}},
      {Trip::kTorqueLimit, "sim:max", {"robot.tau_max_N_m=[1, 1, 1, 1, 1, 1]"}, {}},
      {Trip::kTrackingError, "sim:max", {"run.tracking_error_max_m=1e-12"}, {}},
      {Trip::kLinkLost, "udp", {}, silent},
      // The peer's watchdog: real time (lock-step, a lost command is a lost link), soft.
      {Trip::kPeerFault, "udp", {}, deaf, true},
      {Trip::kOperator, "sim:max", {}, {}, false, true},
      {Trip::kReplayMismatch, "sim:max", {}, {}, false, false, true},
      {Trip::kLinkLost, "udp", {}, mute},  // while monitoring
  };
  for (const Provoke& p : all) {
    SCOPED_TRACE(trip_name(p.trip));
    std::vector<std::string> sets = {"simulate.duration_s=1.2", "reference.segment[1].start_s=0.3"};
    sets.insert(sets.end(), p.sets.begin(), p.sets.end());
    const Case c = load_case(VSFC_SOURCE_DIR "/cases/paper-fig4-sign.toml", sets);
    Outcome o;
    if (p.robot == "udp") {
      o = run_against_peer(c, p.faults, p.realtime, nullptr, "soft");
    } else {
      RunOptions ro;
      ro.robot = p.robot;
      ro.rt = "off";
      ro.log = o.log_path = "/tmp/vsfc_stop_" + std::to_string(::getpid()) + ".csv";
      if (p.operator_stop)
        set_run_cycle_hooks(nullptr, [] {
          static long n = 0;
          if (++n == 100) std::raise(SIGINT);
        });
      if (p.replay) {  // a recording of the case, replayed with other gains
        run_robot(c, ro);
        std::filesystem::rename(ro.log, ro.log + ".rec");
        ro.robot = "replay:" + ro.log + ".rec";
        std::vector<std::string> other = sets;
        other.push_back("controller.integrator_gain_m_per_N_s=[2e-4, 2e-4, 2e-4]");
        o.run = run_robot(load_case(VSFC_SOURCE_DIR "/cases/paper-fig4-sign.toml", other), ro);
        std::filesystem::remove(ro.log + ".rec");
      } else {
        o.run = run_robot(c, ro);
      }
      set_run_cycle_hooks(nullptr, nullptr);
    }
    EXPECT_EQ(o.run.trip, p.trip) << trip_name(o.run.trip) << ": " << o.run.reason;
    const std::string end =
        fmt::format("# end: {} ({})", trip_name(p.trip), static_cast<int>(p.trip));
    for (const std::string& path : {o.log_path, o.log_path + ".fault.csv"}) {
      SCOPED_TRACE(path);
      const Csv csv = read_csv(path);
      ASSERT_FALSE(csv.comments.empty());
      EXPECT_EQ(csv.comments.back().rfind(end, 0), 0u) << csv.comments.back();
      if (p.faults.stop_at_s == 0) {  // never enabled: no cycle
        EXPECT_TRUE(csv.rows.empty());
        EXPECT_NE(csv.comments.back().find("never enabled"), std::string::npos);
        continue;
      }
      ASSERT_FALSE(csv.rows.empty());
      // From the first row that trips to the last, the trip column holds the code.
      size_t first = csv.rows.size();
      for (size_t i = 0; i < csv.rows.size(); ++i)
        if (csv.at(i, "trip") != 0) {
          first = i;
          break;
        }
      ASSERT_LT(first, csv.rows.size());
      for (size_t i = first; i < csv.rows.size(); ++i)
        ASSERT_EQ(csv.at(i, "trip"), static_cast<int>(p.trip)) << "row " << i;
      if (p.trip == Trip::kLinkLost) {
        EXPECT_EQ(csv.at(csv.rows.size() - 1, "phase"), 3);
      }
    }
    cleanup(o);
  }
}

TEST(Runner, BiasIsCalibratedStillAndOutOfContactOrRefused) {
  const std::vector<std::string> sets = {"simulate.start=approach", "simulate.duration_s=0.4",
                                         "measurement.bias_N=[0.3, -0.2, 0.5]",
                                         "measurement.noise_std_N=0.01"};
  RunOptions ro;
  ro.robot = "sim:max";
  ro.rt = "off";
  const RunReport r = run_robot(load_case(VSFC_SOURCE_DIR "/cases/paper-fig4-sign.toml", sets), ro);
  EXPECT_TRUE(r.completed) << r.reason;
  double b[3] = {0, 0, 0};
  ASSERT_EQ(std::sscanf(r.calibration.c_str(), "bias [%lf, %lf, %lf]", &b[0], &b[1], &b[2]), 3)
      << r.calibration;
  // 47 samples of 0.01 N noise over 0.5 s: the mean is within 5 sigma = 0.0073 N. The bias is in
  // the sensor frame (tool z down): the task frame sees it rotated; compare magnitudes per axis.
  const double want[3] = {0.3, -0.2, 0.5};
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(std::abs(b[i]), std::abs(want[i]), 0.0073) << i;
  // A vibrating sensor (0.5 N noise) is refused before anything moves.
  std::vector<std::string> noisy = sets;
  noisy.back() = "measurement.noise_std_N=0.5";
  try {
    run_robot(load_case(VSFC_SOURCE_DIR "/cases/paper-fig4-sign.toml", noisy), ro);
    ADD_FAILURE() << "no error";
  } catch (const RuntimeFailure& e) {
    EXPECT_NE(std::string(e.what()).find("calibration refused"), std::string::npos) << e.what();
  }
}

// The library refuses what the CLI refuses: a NaN duration used to fall back silently to the
// case's, and 1e9 s ended in std::bad_alloc; a NaN or negative tolerance disabled the replay check.
TEST(Runner, DurationAndReplayToleranceOutOfRangeAreRefused) {
  const Case c = short_case();
  for (double d : {std::nan(""), 0.0, 1e9, std::numeric_limits<double>::infinity()}) {
    RunOptions ro;
    ro.robot = "sim:max";
    ro.duration_s = d;
    EXPECT_THROW(run_robot(c, ro), InputError) << d;
  }
  for (double tol : {std::nan(""), -1.0, std::numeric_limits<double>::infinity()}) {
    RunOptions ro;
    ro.robot = "sim:max";
    ro.replay_tolerance = tol;
    EXPECT_THROW(run_robot(c, ro), InputError) << tol;
  }
}

// The soft profile raises both timeouts to 250 ms (never lowers one); the host states them in
// HELLO and a bridge whose profile allows less refuses, saying which --profile to use.
TEST(Runner, ProfilesAreAgreedInHello) {
  Case soft = short_case();
  apply_profile(soft, "soft");
  EXPECT_EQ(soft.run.state_timeout_ticks, 142);  // ceil(0.25 s / 1.7667 ms)
  EXPECT_EQ(soft.run.command_valid_ticks, 142);
  Case generous = short_case();
  generous.run.state_timeout_ticks = 500;
  apply_profile(generous, "soft");
  EXPECT_EQ(generous.run.state_timeout_ticks, 500);
  EXPECT_THROW(apply_profile(generous, "lenient"), InputError);

  for (const std::string bridge : {"strict", "soft"}) {
    const std::string url = "udp://127.0.0.1:" + std::to_string(next_port());
    PeerOptions po;
    po.listen = url;
    po.quiet = true;
    po.wait_hello_s = 2;
    po.profile = bridge;
    const Case c = short_case();
    std::thread peer([&] { run_peer(c, po); });
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    RunOptions ro;
    ro.robot = url;
    ro.rt = "off";
    ro.profile = "soft";
    ro.dry_run = true;
    try {
      const RunReport r = run_robot(c, ro);
      EXPECT_EQ(bridge, "soft") << r.reason;
      EXPECT_NE(r.preflight.find("state timeout 142 ticks"), std::string::npos) << r.preflight;
    } catch (const RuntimeFailure& e) {
      EXPECT_EQ(bridge, "strict") << e.what();
      EXPECT_NE(std::string(e.what()).find("refused the timeouts"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("--profile soft"), std::string::npos) << e.what();
    }
    peer.join();
  }
}

TEST(Runner, ConfigurationMismatchIsRefused) {
  const Case c = short_case();
  const std::string url = "udp://127.0.0.1:" + std::to_string(next_port());
  PeerOptions po;
  po.listen = url;
  po.quiet = true;
  po.wait_hello_s = 1;
  // The peer's arm has other torque limits: its configuration hash differs.
  const Case other = load_case(VSFC_SOURCE_DIR "/cases/paper-fig4-sign.toml",
                               {"robot.tau_max_N_m=[90, 90, 90, 10, 10, 10]"});
  std::thread peer([&] { run_peer(other, po); });
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  RunOptions ro;
  ro.robot = url;
  ro.rt = "off";
  try {
    run_robot(c, ro);
    ADD_FAILURE() << "no error";
  } catch (const RuntimeFailure& e) {
    EXPECT_NE(std::string(e.what()).find("refused the configuration"), std::string::npos);
  }
  peer.join();
}

// ---- n joints ----

const char* kIiwaCase = VSFC_SOURCE_DIR "/tests/run/data/iiwa14-contact.toml";

// A bridge that answers the first HELLO with HELLO_ACK from an arm of `joints` joints, and then,
// if it accepted, streams STATEs whose joint entries beyond `joints` are `beyond` (not zero).
struct FakeBridge {
  FakeBridge(int joints, bool accept, double beyond) : port(next_port()) {
    sock.bind("127.0.0.1", port);
    thread = std::thread([=, this] {
      uint8_t buf[proto::kMaxPacket];
      proto::Endpoint from;
      proto::Packet h;
      for (;;) {
        const long n = sock.receive(buf, sizeof buf, 2000000000, &from);
        if (n < 0) return;
        if (proto::decode(buf, static_cast<size_t>(n), h) == proto::ParseError::kOk &&
            h.h.type == proto::Type::kHello)
          break;
      }
      hello_joints = h.hello.joints;
      sock.set_peer(from);
      proto::Packet a;
      a.h.type = proto::Type::kHelloAck;
      a.hello_ack.accepted = accept;
      a.hello_ack.reason = accept ? proto::Refusal::kNone : proto::Refusal::kConfiguration;
      a.hello_ack.joints = static_cast<uint16_t>(joints);
      a.hello_ack.config_hash = 0x1234;
      sock.send_packet(a, 7, seq, tx);
      for (long k = 0; accept && k < 300; ++k) {  // 0.5 s of STATEs, then silence
        proto::Packet s;
        s.h.type = proto::Type::kState;
        s.state.tick = static_cast<uint64_t>(k + 1);
        s.state.status = proto::kMonitoring;
        for (size_t j = static_cast<size_t>(joints); j < proto::kMaxJoints; ++j)
          s.state.q[j] = beyond;
        sock.send_packet(s, 7, seq, tx);
        std::this_thread::sleep_for(std::chrono::microseconds(1767));
      }
    });
  }
  ~FakeBridge() { join(); }
  void join() {
    if (thread.joinable()) thread.join();
  }
  int port;
  proto::UdpSocket sock;
  proto::LinkCounters tx;
  uint32_t seq = 0;
  int hello_joints = -1;
  std::thread thread;
};

// The host says its arm's joint count in HELLO; a bridge of another arm refuses, and the host
// names both counts.
TEST(Runner, ARobotWithAnotherJointCountRefusesAndTheHostNamesBoth) {
  const Case c = short_case();
  FakeBridge bridge(7, /*accept=*/false, 0);
  RunOptions ro;
  ro.robot = "udp://127.0.0.1:" + std::to_string(bridge.port);
  ro.rt = "off";
  try {
    run_robot(c, ro);
    ADD_FAILURE() << "no error";
  } catch (const RuntimeFailure& e) {
    EXPECT_NE(std::string(e.what()).find(
                  "the robot refused the configuration: it has 7 joints, this case's arm 6"),
              std::string::npos)
        << e.what();
  }
  bridge.join();
  EXPECT_EQ(bridge.hello_joints, 6);
}

// A bridge whose STATEs carry a joint entry beyond the session's six: every one is dropped as
// malformed, so monitoring sees no state and the run stops before ENABLE (link_lost).
TEST(Runner, StatesWithEntriesBeyondTheSessionsJointsAreDroppedAsMalformed) {
  const Case c = short_case();
  FakeBridge bridge(6, /*accept=*/true, 0.25);
  RunOptions ro;
  ro.robot = "udp://127.0.0.1:" + std::to_string(bridge.port);
  ro.rt = "off";
  const RunReport r = run_robot(c, ro);
  EXPECT_EQ(r.trip, Trip::kLinkLost) << r.reason;
  EXPECT_NE(r.reason.find("while monitoring (0 received)"), std::string::npos) << r.reason;
  EXPECT_GT(counter(r.link, "malformed"), 10) << r.link;
}

// More joints than the model (and the protocol) carry is bad input naming the key, the count and
// the allowed range, before anything is connected.
TEST(Runner, AnArmOfThirteenJointsIsRefusedAsBadInput) {
  std::vector<std::string> sets = {"robot.model=\"dh\""};
  std::string joints = "robot.joint=[";
  for (int i = 0; i < 13; ++i) joints += std::string(i ? ", " : "") + "{a_m = 0.1, mass_kg = 1.0}";
  sets.push_back(joints + "]");
  RunOptions ro;
  ro.robot = "sim:max";
  ro.rt = "off";
  try {
    run_robot(load_case(VSFC_SOURCE_DIR "/cases/paper-fig4-sign.toml", sets), ro);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("robot.joint"), std::string::npos) << m;
    EXPECT_NE(m.find("13"), std::string::npos) << m;
    EXPECT_NE(m.find("1..12"), std::string::npos) << m;
  }
}

// A run log of a 7-joint arm, written here: the runner's header for 7 joints and made-up rows.
std::string seven_joint_log(const std::string& path, int rows, double tau7) {
  const std::string h = run_record_header(7);
  const size_t cols = static_cast<size_t>(std::count(h.begin(), h.end(), ',')) + 1;
  std::ofstream out(path);
  out << "# vsfc run: 7-joint test log\n" << h << "\n";
  for (int r = 0; r < rows; ++r) {
    for (size_t k = 0; k < cols; ++k) {
      // q_i = 0.01 i + r, the 7th torque tau7, every other column its index (all finite).
      const std::string name = [&] {
        size_t b = 0;
        for (size_t n = 0; n < k; ++n) b = h.find(',', b) + 1;
        return h.substr(b, h.find(',', b) - b);
      }();
      double v = static_cast<double>(k);
      if (name.rfind("q", 0) == 0 && name.find("_rad") != std::string::npos && name[1] != 'd')
        v = 0.01 * std::stoi(name.substr(1)) + r;
      if (name == "tau7_N_m") v = tau7;
      if (name == "phase" || name == "trip" || name == "status") v = 0;
      if (name == "robot_tick") v = r + 1;
      out << (k ? "," : "") << v;
    }
    out << "\n";
  }
  return path;
}

// Replay reads a 7-joint log as 7-joint states and compares all 7 torques; a log with another
// joint count than the case's arm is bad input naming the file and both counts.
TEST(Runner, ReplayOfASevenJointLogCarriesSevenJoints) {
  const Case c7 = load_case(kIiwaCase);
  const std::string log =
      seven_joint_log("/tmp/vsfc_replay7_" + std::to_string(::getpid()) + ".csv", 3, /*tau7=*/2.5);
  std::unique_ptr<RobotPort> port = make_port("replay:" + log, c7);
  RobotState s;
  ASSERT_TRUE(port->read(s, 0));
  ASSERT_EQ(s.q.size(), 7);
  ASSERT_EQ(s.qd.size(), 7);
  EXPECT_DOUBLE_EQ(s.q[6], 0.07);
  EXPECT_DOUBLE_EQ(s.q[0], 0.01);
  RobotCommand cmd;
  cmd.tau = VecN::Zero(7);
  ASSERT_TRUE(port->read(s, 0));
  EXPECT_DOUBLE_EQ(s.q[6], 1.07);
  for (int i = 0; i < 6; ++i) cmd.tau[i] = 15 + i;  // the log's tau1..tau6: their column indices
  cmd.tau[6] = 2.5;
  port->write(cmd);
  EXPECT_EQ(port->max_command_diff_N_m(), 0);
  cmd.tau[6] = 2.0;  // the seventh torque is compared too
  port->write(cmd);
  EXPECT_EQ(port->max_command_diff_N_m(), 0.5);
  // The 6-joint paper case cannot replay it, nor the 7-joint case a 6-joint log.
  for (const auto& [url, cs, have, want] :
       {std::tuple{"replay:" + log, short_case(), 7, 6}, std::tuple{std::string(), c7, 6, 7}}) {
    std::string u = url;
    if (u.empty()) {
      RunOptions ro;
      ro.robot = "sim:max";
      ro.rt = "off";
      ro.log = log + ".six.csv";
      ro.duration_s = 0.05;
      run_robot(short_case(), ro);
      u = "replay:" + ro.log;
    }
    try {
      make_port(u, cs);
      ADD_FAILURE() << "no error for " << u;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(
                    fmt::format("--robot {}: the log has {} joint columns (q1_rad .. q{}_rad); "
                                "the case's arm has {} joints",
                                u, have, have, want)),
                std::string::npos)
          << e.what();
    }
  }
  std::filesystem::remove(log);
  std::filesystem::remove(log + ".six.csv");
}

// A log header with 13 joints, or with a joint's rate column missing, is refused naming it.
TEST(Runner, ALogWithThirteenJointsOrAMissingJointColumnIsRefused) {
  const std::string path = "/tmp/vsfc_log13_" + std::to_string(::getpid()) + ".csv";
  std::string h = "t_s";
  for (int i = 1; i <= 13; ++i) h += fmt::format(",q{}_rad,qd{}_rad_s,tau{}_N_m", i, i, i);
  h += ",h_z_N";
  std::ofstream(path) << h << "\n";
  try {
    read_trajectory_log(path);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              path + ":1: 13 joint columns (q1_rad .. q13_rad); allowed 1..12");
  }
  std::ofstream(path) << "t_s,q1_rad,q2_rad,qd1_rad_s,tau1_N_m,tau2_N_m,h_z_N\n";
  try {
    read_trajectory_log(path);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()),
              path + ":1: column qd2_rad_s missing (the log has q1_rad .. q2_rad)");
  }
  std::filesystem::remove(path);
}

// The sim port on the 7-joint arm, and the replay of its log. Skips while the simulator or the
// controller refuse 7 joints.
TEST(Runner, SevenJointArmOnTheSimPortAndItsReplay) {
  const Case c = load_case(kIiwaCase);
  const SimulationResult sim = simulate(c);
  RunOptions ro;
  ro.robot = "sim:max";
  ro.rt = "off";
  ro.log = "/tmp/vsfc_run_sim7_" + std::to_string(::getpid()) + ".csv";
  const RunReport r = run_robot(c, ro);
  EXPECT_TRUE(r.completed) << r.reason;
  const auto log = read_trajectory_csv(ro.log);
  ASSERT_EQ(log.size(), sim.rows.size());
  for (size_t i = 0; i < log.size(); ++i) {
    ASSERT_EQ(log[i].q.size(), 7) << i;
    ASSERT_EQ(log[i].tau, sim.rows[i].tau) << i;
  }
  RunOptions rp;
  rp.robot = "replay:" + ro.log;
  rp.rt = "off";
  const RunReport rr = run_robot(c, rp);
  EXPECT_EQ(rr.trip, Trip::kNone) << rr.reason;
  EXPECT_LE(rr.replay_max_diff, 1e-9);
  std::filesystem::remove(ro.log);
}

// vsfc run against vsfc plant on loopback, both on the 7-joint arm: protocol v2 carries 7 joints
// bit for bit, so the run is simulate's. Skips while the simulator or the controller refuse 7
// joints.
TEST(Runner, SevenJointArmOverLoopbackReproducesSimulate) {
  const Case c = load_case(kIiwaCase);
  const SimulationResult sim = simulate(c);
  const Outcome o = run_against_peer(c, {}, /*realtime=*/false, nullptr, "soft");
  EXPECT_TRUE(o.run.completed) << o.run.reason;
  ASSERT_EQ(o.log.size(), sim.rows.size());
  for (size_t i = 0; i < sim.rows.size(); ++i) {
    ASSERT_EQ(o.log[i].q.size(), 7) << i;
    ASSERT_EQ(o.log[i].q, sim.rows[i].q) << i;
    ASSERT_EQ(o.log[i].tau, sim.rows[i].tau) << i;
  }
  cleanup(o);
}

// A 7-joint host against a 6-joint vsfc plant: the plant refuses, the host names both counts.
// Skips while the controller refuses 7 joints (the host never gets to its HELLO).
TEST(Runner, SevenJointHostAgainstASixJointPlantIsRefused) {
  const Case c7 = load_case(kIiwaCase);
  const std::string url = "udp://127.0.0.1:" + std::to_string(next_port());
  PeerOptions po;
  po.listen = url;
  po.quiet = true;
  po.wait_hello_s = 1;
  const Case c6 = short_case();
  std::thread peer([&] { run_peer(c6, po); });
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  RunOptions ro;
  ro.robot = url;
  ro.rt = "off";
  try {
    run_robot(c7, ro);
    ADD_FAILURE() << "no error";
  } catch (const RuntimeFailure& e) {
    EXPECT_NE(std::string(e.what()).find("it has 6 joints, this case's arm 7"), std::string::npos)
        << e.what();
  }
  peer.join();
}

// ---- joint-position interface ----

// The largest difference between a run's log and simulate's rows over q, q', the commanded
// torque (zero in this mode), the force sample and h; the first row where it passes `tol`.
double worst_difference(const std::vector<TrajectoryRow>& sim,
                        const std::vector<TrajectoryRow>& log, double tol) {
  double worst = 0;
  for (size_t i = 0; i < sim.size() && i < log.size(); ++i) {
    const auto& a = sim[i];
    const auto& b = log[i];
    worst =
        std::max({worst, (a.q - b.q).cwiseAbs().maxCoeff(), (a.qd - b.qd).cwiseAbs().maxCoeff(),
                  (a.tau - b.tau).cwiseAbs().maxCoeff(),
                  (a.f_meas - b.f_meas).cwiseAbs().maxCoeff(), (a.h - b.h).cwiseAbs().maxCoeff()});
    if (worst > tol) {
      ADD_FAILURE() << "first difference at row " << i << " t = " << a.t << ": q "
                    << (a.q - b.q).cwiseAbs().maxCoeff() << " f_meas "
                    << (a.f_meas - b.f_meas).cwiseAbs().maxCoeff();
      break;
    }
  }
  return worst;
}

Case joint_position_case(const char* file = nullptr) {
  std::vector<std::string> sets = {"robot.interface=\"joint_position\""};
  if (!file) {
    sets.push_back("simulate.duration_s=1.2");
    sets.push_back("reference.segment[1].start_s=0.3");
  }
  Case c = load_case(file ? file : VSFC_SOURCE_DIR "/cases/paper-fig4-sign.toml", sets);
  c.robot.servo_delay_s = 2 * c.controller.position_period_s;  // two ticks late
  return c;
}

// Set-points through the sim port and over loopback against vsfc plant: the same servo, the
// same delay line, the same controller, doubles carried bit for bit: simulate's trajectory.
TEST(Runner, JointPositionOnTheSimPortAndOverLoopbackReproducesSimulate) {
  const Case c = joint_position_case();
  const SimulationResult sim = simulate(c);
  // The servo does move the arm: the force changes with the step at 0.3 s.
  double fmin = 1e9, fmax = -1e9;
  for (const auto& r : sim.rows)
    fmin = std::min(fmin, r.f_meas.z()), fmax = std::max(fmax, r.f_meas.z());
  EXPECT_GT(fmax - fmin, 0.5);
  RunOptions ro;
  ro.robot = "sim:max";
  ro.rt = "off";
  ro.log = "/tmp/vsfc_run_simpos_" + std::to_string(::getpid()) + ".csv";
  const RunReport r = run_robot(c, ro);
  EXPECT_TRUE(r.completed) << r.reason;
  const auto log = read_trajectory_csv(ro.log);
  ASSERT_EQ(log.size(), sim.rows.size());
  EXPECT_LE(worst_difference(sim.rows, log, 1e-12), 1e-12);
  std::filesystem::remove(ro.log);
  const Outcome o = run_against_peer(c, {}, /*realtime=*/false, nullptr, "soft");
  EXPECT_TRUE(o.run.completed) << o.run.reason;
  ASSERT_EQ(o.log.size(), sim.rows.size());
  EXPECT_LE(worst_difference(sim.rows, o.log, 1e-12), 1e-12);
  EXPECT_FALSE(o.peer.watchdog);
  EXPECT_FALSE(o.peer.fault) << o.peer.end;
  cleanup(o);
}

TEST(Runner, SevenJointArmWithJointPositionOverLoopbackReproducesSimulate) {
  const Case c = joint_position_case(kIiwaCase);
  const SimulationResult sim = simulate(c);
  const Outcome o = run_against_peer(c, {}, /*realtime=*/false, nullptr, "soft");
  EXPECT_TRUE(o.run.completed) << o.run.reason;
  ASSERT_EQ(o.log.size(), sim.rows.size());
  ASSERT_EQ(o.log[0].q.size(), 7);
  EXPECT_LE(worst_difference(sim.rows, o.log, 1e-12), 1e-12);
  cleanup(o);
}

// A torque host against a plant whose arm takes set-points, and the other way round: the
// command mode is in the configuration hash, and both ends say which interface the other has.
TEST(Runner, TorqueHostAndPositionPlantRefuseEachOther) {
  const Case torque = short_case(), position = joint_position_case();
  for (bool host_torque : {true, false}) {
    const std::string url = "udp://127.0.0.1:" + std::to_string(next_port());
    PeerOptions po;
    po.listen = url;
    po.quiet = true;
    po.wait_hello_s = 1;
    PeerReport pr;
    std::thread peer([&] { pr = run_peer(host_torque ? position : torque, po); });
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    RunOptions ro;
    ro.robot = url;
    ro.rt = "off";
    try {
      run_robot(host_torque ? torque : position, ro);
      ADD_FAILURE() << "no error";
    } catch (const RuntimeFailure& e) {
      const std::string want = host_torque
                                   ? "it takes joint set-points (POSITION), this case "
                                     "commands torques"
                                   : "it takes torques, this case commands joint set-points";
      EXPECT_NE(std::string(e.what()).find(want), std::string::npos) << e.what();
    }
    peer.join();
    EXPECT_NE(pr.end.find(host_torque ? "the host commands torques, this plant's arm takes "
                                        "joint set-points"
                                      : "the host commands joint set-points, this plant's arm "
                                        "takes torques"),
              std::string::npos)
        << pr.end;
  }
}

}  // namespace
}  // namespace vsfc
