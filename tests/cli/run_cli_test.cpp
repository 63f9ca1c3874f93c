// `vsfc run`, `vsfc plant` and `vsfc analyze` as a user runs them, as real processes: ports,
// flags, the run log after a kill, the loopback pair of the README under load.
#include <gtest/gtest.h>
#include <signal.h>
#include <time.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

#include "cli_util.hpp"

namespace {

using vsfc::test::reap;
using vsfc::test::Result;
using vsfc::test::run;
using vsfc::test::slurp;
using vsfc::test::spawn_vsfc;
using vsfc::test::wait_for_text;

const std::string kFig4 = std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig4-sign.toml";

std::string tmp(const std::string& name) {
  return "/tmp/vsfc_runcli_" + std::to_string(::getpid()) + "_" + name;
}

// A second plant on a port in use is refused at bind (SO_REUSEADDR used to let it share the
// port and then wait for a HELLO that went to the first one), before it says it listens.
TEST(RunCli, ASecondPlantOnAPortInUseFailsAtBind) {
  const std::string port = std::to_string(36000 + ::getpid() % 4000);
  const std::string out = tmp("first.txt");
  const pid_t first =
      spawn_vsfc({"plant", kFig4, "--listen", "udp://127.0.0.1:" + port, "--wait-hello", "5"}, out);
  ASSERT_TRUE(wait_for_text(out, "listening", 10)) << slurp(out);
  const Result r = run("plant " + kFig4 + " --listen udp://127.0.0.1:" + port + " --wait-hello 1");
  EXPECT_EQ(r.status, 3) << r.out;
  EXPECT_NE(r.out.find("address in use"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("listening"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("no HELLO arrived"), std::string::npos) << r.out;
  ::kill(first, SIGTERM);
  reap(first, 10);
  std::filesystem::remove(out);
}

long data_rows(const std::string& text) {
  long n = 0;
  for (size_t pos = 0; pos < text.size();) {
    const size_t nl = text.find('\n', pos);
    if (nl == std::string::npos) break;
    if (text[pos] != '#') ++n;
    pos = nl + 1;
  }
  return n > 0 ? n - 1 : 0;  // the column header
}

// A SIGKILLed run used to leave its log only in LOG.tmp.PID, with a torn last row that analyze
// rejected. Now every row written is in LOG.partial, LOG keeps the previous run, and analyze
// reads the partial log (a torn last row with a warning).
TEST(RunCli, AKilledRunLeavesItsRowsInLogPartial) {
  const std::string log = tmp("killed.csv"), out = tmp("killed.txt");
  { std::ofstream(log) << "previous run\n"; }
  const pid_t pid = spawn_vsfc({"run", kFig4, "--robot", "sim", "--rt", "off", "--log", log}, out);
  // Kill it in the middle of the run, once it has written a few hundred rows (it takes 5 s).
  bool enough = false;
  for (int i = 0; i < 3000 && !enough; ++i) {
    enough = data_rows(slurp(log + ".partial")) > 400;
    if (!enough) ::usleep(10000);
  }
  ASSERT_TRUE(enough) << slurp(out);
  ::kill(pid, SIGKILL);
  EXPECT_EQ(reap(pid, 10), -1);
  EXPECT_EQ(slurp(log), "previous run\n");
  const std::string partial = slurp(log + ".partial");
  EXPECT_GT(data_rows(partial), 400);
  for (const auto& e : std::filesystem::directory_iterator("/tmp"))
    EXPECT_EQ(e.path().string().rfind(log + ".tmp", 0), std::string::npos) << e.path();
  const Result a = run("analyze " + log + ".partial");
  EXPECT_TRUE(a.status == 0 || a.status == 1) << a.out;
  EXPECT_NE(a.out.find("settling time"), std::string::npos) << a.out;
  // A row torn in the middle (the kill can land while a row is being written).
  const size_t last_nl = partial.rfind('\n', partial.size() - 2);
  ASSERT_NE(last_nl, std::string::npos);
  const std::string torn = partial.substr(0, last_nl + 1 + (partial.size() - last_nl) / 2);
  { std::ofstream(log + ".torn") << torn; }
  const Result t = run("analyze " + log + ".torn");
  EXPECT_TRUE(t.status == 0 || t.status == 1) << t.out;
  EXPECT_NE(t.out.find("warning"), std::string::npos) << t.out;
  EXPECT_NE(t.out.find("torn"), std::string::npos) << t.out;
  for (const std::string& f : {log, log + ".partial", log + ".torn", out})
    std::filesystem::remove(f);
}

// A normal end renames LOG.partial to LOG.
TEST(RunCli, ANormalEndRenamesThePartialLog) {
  const std::string log = tmp("normal.csv");
  const Result r = run("run " + kFig4 + " --robot sim:max --rt off --log " + log +
                       " --set simulate.duration_s=0.5");
  EXPECT_EQ(r.status, 0) << r.out;
  EXPECT_FALSE(std::filesystem::exists(log + ".partial"));
  const std::string text = slurp(log);
  EXPECT_NE(text.find("# end: completed"), std::string::npos);
  std::filesystem::remove(log);
}

// A log with a header and no row, or one row, used to "hold condition 4" (nothing evaluated).
TEST(RunCli, AnalyzeOfTooShortALogIsAnError) {
  const std::string log = tmp("short.csv");
  ASSERT_EQ(run("run " + kFig4 + " --robot sim:max --rt off --log " + log +
                " --set simulate.duration_s=0.2")
                .status,
            0);
  const std::string text = slurp(log);
  size_t header_end = 0;  // the comment and the column header
  for (int i = 0; i < 2; ++i) header_end = text.find('\n', header_end) + 1;
  const size_t row1_end = text.find('\n', header_end) + 1;
  const size_t row7_end = [&] {
    size_t p = header_end;
    for (int i = 0; i < 7; ++i) p = text.find('\n', p) + 1;
    return p;
  }();
  for (const auto& [rows, cut] :
       std::vector<std::pair<int, size_t>>{{0, header_end}, {1, row1_end}}) {
    { std::ofstream(log + ".cut") << text.substr(0, cut); }
    const Result a = run("analyze " + log + ".cut");
    EXPECT_EQ(a.status, 2) << a.out;
    EXPECT_NE(a.out.find(std::to_string(rows) + " rows"), std::string::npos) << a.out;
    EXPECT_NE(a.out.find("needs at least 2 force ticks (7 rows"), std::string::npos) << a.out;
    EXPECT_EQ(a.out.find("holds"), std::string::npos) << a.out;
  }
  // Seven rows are two force ticks: analysed.
  { std::ofstream(log + ".cut") << text.substr(0, row7_end); }
  const Result a = run("analyze " + log + ".cut");
  EXPECT_TRUE(a.status == 0 || a.status == 1) << a.out;
  EXPECT_NE(a.out.find("condition 4"), std::string::npos) << a.out;
  std::filesystem::remove(log);
  std::filesystem::remove(log + ".cut");
}

// Every flag of run, plant and analyze obeys the range of the case key it overrides, or its own:
// exit 2, naming the flag, the value and the range, before anything is connected or printed.
TEST(RunCli, EveryFlagIsCheckedBeforeAnythingHappens) {
  const std::string log = tmp("flags.csv");
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"run --robot sim:max --duration -1", "--duration -1: simulate.duration_s"},
      {"run --robot sim:max --duration nan", "--duration nan"},
      {"run --robot sim:max --duration 1e9", "(0.0, 3600.0] s"},
      {"run --robot sim --replay-tolerance nan", "--replay-tolerance nan: allowed [0.0, inf)"},
      {"run --robot sim --replay-tolerance -1", "--replay-tolerance -1"},
      {"run --robot sim --replay-tolerance inf", "--replay-tolerance inf"},
      {"run --robot udp://", "--robot udp://: the host and the port are empty"},
      {"run --robot udp://:47000", "the host is empty"},
      {"run --robot udp://127.0.0.1:", "the port is empty"},
      {"run --robot udp://127.0.0.1:0", "not in 1..65535"},
      {"run --robot udp://10.0.0.1:x", "not a number"},
      {"run --robot replay:", "the log to replay is missing"},
      {"run --robot tcp://1.2.3.4:5", "expected sim, sim:max"},
      {"run --robot sim --rt always", "--rt always"},
      {"run " + kFig4 + " --robot sim --log " + kFig4, "same file as the input CASE"},
      {"plant --listen udp://[::1]", "--listen udp://[::1]: no port"},
      {"plant --listen udp://[::1]:47000", "not an IPv4 address"},
      {"plant --wait-hello nan", "--wait-hello nan: allowed (0.0, 3600.0] s"},
      {"plant --wait-hello 0", "--wait-hello 0"},
      {"plant --max-time 1e9", "--max-time 1000000000: allowed [0.0, 3610.0] s"},
      {"plant --loss 2", "--loss 2: allowed [0.0, 1.0]"},
      {"plant --garbage nan", "--garbage nan"},
      {"plant --stop-at -1", "--stop-at -1: allowed [0.0, inf) s of plant time, inf allowed"},
      {"plant --nan-at nan", "--nan-at nan"},
      {"plant --burst-ticks -5", "--burst-ticks -5"},
      {"plant --spike-N inf", "--spike-N inf"},
      {"plant --rt always", "--rt always"},
      {"plant --pace sometimes", "--pace sometimes"},
      {"plant --nan-in tau", "--nan-in tau"},
      {"analyze " + log + "-force.svg --plot " + log, "same file as the input LOG"},
  };
  { std::ofstream(log + "-force.svg") << "x"; }
  for (const auto& [args, want] : bad) {
    const Result r = run(args);
    EXPECT_EQ(r.status, 2) << args << "\n" << r.out;
    EXPECT_NE(r.out.find(want), std::string::npos) << args << "\n" << r.out;
    EXPECT_EQ(r.out.find("listening"), std::string::npos) << args << "\n" << r.out;
    EXPECT_EQ(r.out.find("--yes"), std::string::npos) << args << "\n" << r.out;
  }
  std::filesystem::remove(log + "-force.svg");
}

// The README's loopback pair, as real processes, on a loaded 2-core machine: two CPU hogs and a
// 6 ms stall of the peer (SIGSTOP, 6 ms, SIGCONT) once the run is under way. With --profile soft
// on both sides it completes; with the strict default the first timing limit trips (the
// runner's state timeout, or the peer's watchdog when the runner is the one starved), and the
// stop says which limit and what the link measured, in the output, the log's trip column and
// the fault dump. Bounded: two 5 s runs. The only timing thresholds are the profiles' limits.
TEST(RunCli, TheReadmePairUnderLoadCompletesSoftAndTripsStrict) {
  for (const std::string profile : {"soft", "strict"}) {
    SCOPED_TRACE(profile);
    const std::string url = "udp://127.0.0.1:" +
                            std::to_string(37000 + ::getpid() % 4000 + (profile == "soft" ? 0 : 1));
    const std::string log = tmp("pair-" + profile + ".csv");
    const std::string plant_out = log + ".plant.txt", run_out = log + ".run.txt";
    std::vector<std::string> plant = {"plant", kFig4, "--listen", url};
    std::vector<std::string> runner = {"run", kFig4, "--robot", url, "--log", log};
    if (profile == "soft") {
      for (auto* v : {&plant, &runner}) v->insert(v->end(), {"--profile", "soft"});
    }
    const pid_t hogs[2] = {vsfc::test::spawn_hog(), vsfc::test::spawn_hog()};
    const pid_t peer = spawn_vsfc(plant, plant_out);
    ASSERT_TRUE(wait_for_text(plant_out, "listening", 20)) << slurp(plant_out);
    const pid_t run_pid = spawn_vsfc(runner, run_out);
    // Under way: the log has rows (or the run has already stopped).
    for (int i = 0; i < 3000 && data_rows(slurp(log + ".partial")) < 200; ++i) {
      if (slurp(run_out).find("STOPPED") != std::string::npos) break;
      ::usleep(10000);
    }
    ::kill(peer, SIGSTOP);
    const timespec stall{0, 6000000};
    ::nanosleep(&stall, nullptr);
    ::kill(peer, SIGCONT);
    const int status = reap(run_pid, 60);
    for (pid_t h : hogs) ::kill(h, SIGKILL), reap(h, 5);
    reap(peer, 30);
    const std::string out = slurp(run_out);
    const std::string text = slurp(log);
    if (profile == "soft") {
      EXPECT_EQ(status, 0) << out << slurp(plant_out);
      EXPECT_NE(out.find("completed: 2831 cycles"), std::string::npos) << out;
      EXPECT_NE(text.find("# end: completed"), std::string::npos);
    } else {
      EXPECT_EQ(status, 3) << out << slurp(plant_out);
      const bool link = out.find(
                            "by link_lost (10): no STATE for 3 ticks (5.3 ms, the strict "
                            "profile's state timeout") != std::string::npos;
      const bool watchdog =
          out.find("by peer_fault (11)") != std::string::npos &&
          out.find("its watchdog tripped (no valid command for 10 ticks") != std::string::npos;
      EXPECT_TRUE(link || watchdog) << out;
      EXPECT_NE(out.find("measured over"), std::string::npos) << out;
      EXPECT_NE(out.find("use --profile soft"), std::string::npos) << out;
      const std::string end = link ? "# end: link_lost (10)" : "# end: peer_fault (11)";
      EXPECT_NE(text.find(end), std::string::npos) << text.substr(text.size() - 300);
      EXPECT_NE(slurp(log + ".fault.csv").find(end), std::string::npos);
      EXPECT_NE(text.find(link ? ",3,10\n" : ",11\n"), std::string::npos);
    }
    for (const std::string& f : {log, log + ".fault.csv", log + ".partial", plant_out, run_out})
      std::filesystem::remove(f);
  }
}

}  // namespace
