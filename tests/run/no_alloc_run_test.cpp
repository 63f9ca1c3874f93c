// The runner's cycle allocates nothing: read the state, check the limits, step the controller,
// send the command, push the log record (an in-process peer and the sim port), on the 6-joint
// paper case and on a 7-joint arm (tests/run/data/iiwa14-contact.toml).
#include <gtest/gtest.h>
#include <unistd.h>

#include <optional>
#include <thread>

#include "common/alloc_counter.hpp"
#include "vsfc/control/controller.hpp"
#include "vsfc/io/case.hpp"
#include "vsfc/run/peer.hpp"
#include "vsfc/run/runner.hpp"

namespace {

std::optional<vsfc::test::AllocationGuard> g_guard;
long g_total = 0, g_cycles = 0, g_from = 0;  // cycles counted from g_from on
void enter() {
  g_guard.emplace();
}
void leave() {
  if (g_cycles >= g_from) g_total += vsfc::test::allocations_counted();
  ++g_cycles;
  g_guard.reset();
}

vsfc::Case small() {
  return vsfc::load_case(VSFC_SOURCE_DIR "/cases/paper-fig4-sign.toml",
                         {"simulate.duration_s=0.5", "reference.segment[1].start_s=0.2",
                          "measurement.noise_std_N=0.01", "measurement.delay_s=0.0106"});
}

vsfc::Case seven() {
  return vsfc::load_case(VSFC_SOURCE_DIR "/tests/run/data/iiwa14-contact.toml",
                         {"simulate.duration_s=0.5", "measurement.noise_std_N=0.01"});
}

void cycle_over_udp(const vsfc::Case& c) {
  vsfc::PeerOptions po;
  po.listen = "udp://127.0.0.1:" + std::to_string(30000 + ::getpid() % 20000);
  po.realtime = false;
  po.quiet = true;
  po.profile = "soft";  // a loaded machine's stall must not end the run: timeouts are not tested
  std::thread peer([&] { vsfc::run_peer(c, po); });
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  vsfc::RunOptions ro;
  ro.robot = po.listen;
  ro.rt = "off";
  ro.profile = "soft";
  g_total = g_cycles = g_from = 0;
  vsfc::set_run_cycle_hooks(enter, leave);
  const vsfc::RunReport r = vsfc::run_robot(c, ro);
  vsfc::set_run_cycle_hooks(nullptr, nullptr);
  peer.join();
  EXPECT_TRUE(r.completed) << r.reason;
  EXPECT_GT(g_cycles, 250);
  EXPECT_EQ(g_total, 0) << "allocations in " << g_cycles << " cycles";
}

void cycle_with_the_sim_port(const vsfc::Case& c) {
  vsfc::RunOptions ro;
  ro.robot = "sim:max";
  ro.rt = "off";
  g_total = g_cycles = 0;
  g_from = 1;  // CVODE allocates its work space in its first step (the first cycle)
  vsfc::set_run_cycle_hooks(enter, leave);
  const vsfc::RunReport r = vsfc::run_robot(c, ro);
  vsfc::set_run_cycle_hooks(nullptr, nullptr);
  EXPECT_TRUE(r.completed) << r.reason;
  EXPECT_GT(g_cycles, 250);
  EXPECT_EQ(g_total, 0) << "allocations in " << g_cycles << " cycles (CVODE and the plant)";
}

TEST(NoAlloc, RunnerCycleOverUdp) {
  cycle_over_udp(small());
}

TEST(NoAlloc, RunnerCycleWithTheSimPortAndItsPlant) {
  cycle_with_the_sim_port(small());
}

TEST(NoAlloc, RunnerCycleOverUdpOnASevenJointArm) {
  const vsfc::Case c = seven();
  cycle_over_udp(c);
}

TEST(NoAlloc, RunnerCycleWithTheSimPortOnASevenJointArm) {
  const vsfc::Case c = seven();
  cycle_with_the_sim_port(c);
}

}  // namespace
