// The vsfc binary as a user runs it: JSON keys, published numbers, exit statuses and messages.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "cli_util.hpp"

namespace {

using vsfc::test::Result;
using vsfc::test::run;
using vsfc::test::slurp;

const std::string kQn = "0,0.7853981633974483,3.141592653589793,0,0.7853981633974483,0";

TEST(Cli, ModelJsonHasExactlyTheDocumentedKeysAndPublishedGravity) {
  const Result r = run("model puma560 --q " + kQn + " --json");
  ASSERT_EQ(r.status, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  std::vector<std::string> keys;
  for (auto it = j.begin(); it != j.end(); ++it) keys.push_back(it.key());
  EXPECT_EQ(keys, (std::vector<std::string>{"coriolis", "fk", "friction", "gravity", "inertia",
                                            "jacobian", "tau"}));
  const std::vector<double> want = {0, 31.6399, 6.0351, 0, 0.0283, 0};
  for (size_t i = 0; i < 6; ++i) EXPECT_NEAR(j["gravity"][i].get<double>(), want[i], 1e-4);
  EXPECT_EQ(j["fk"].size(), 4u);
  EXPECT_EQ(j["jacobian"].size(), 6u);
  EXPECT_EQ(j["jacobian"][0].size(), 6u);
  // At rest with no wrench the inverse dynamics is the gravity load.
  for (size_t i = 0; i < 6; ++i)
    EXPECT_NEAR(j["tau"][i].get<double>(), j["gravity"][i].get<double>(), 1e-12);
}

TEST(Cli, WrenchAndFlagsReachTheDynamics) {
  const Result a = run("model puma560 --q qn --qd 1,1,1,1,1,1 --json");
  const Result b = run("model puma560 --q qn --qd 1,1,1,1,1,1 --no-friction --json");
  ASSERT_EQ(a.status, 0);
  ASSERT_EQ(b.status, 0);
  const auto ja = nlohmann::json::parse(a.out), jb = nlohmann::json::parse(b.out);
  EXPECT_NEAR(ja["tau"][1].get<double>(), 56.5044, 1e-4);  // toolbox rne(qd = 1) with friction
  EXPECT_NEAR(jb["friction"][1].get<double>(), 0.0, 0.0);
  const Result w = run("model puma560 --q qn --wrench 1,2,3,1,2,3 --wrench-frame tool --json");
  ASSERT_EQ(w.status, 0);
  const auto jw = nlohmann::json::parse(w.out);
  const auto jg = nlohmann::json::parse(run("model puma560 --q qn --json").out);
  EXPECT_GT(std::abs(jw["tau"][3].get<double>() - jg["tau"][3].get<double>()), 1.0);
}

TEST(Cli, TextOutputStatesUnits) {
  const Result r = run("model puma560 --q qn");
  ASSERT_EQ(r.status, 0);
  for (const char* s : {"[N m]", "[kg m^2]", "[rad]", "m/rad"})
    EXPECT_NE(r.out.find(s), std::string::npos) << s;
  const Result e = run("model puma260 --q qn");
  EXPECT_NE(e.out.find("ESTIMATED"), std::string::npos);
}

TEST(Cli, BadInputExitsTwoWithAClearMessage) {
  struct Case {
    std::string args, needle;
  };
  for (const Case& c : std::vector<Case>{
           {"model puma560 --q 1,2,3", "--q has 3 entries; expected 6"},
           {"model puma560 --q 0,0,nan,0,0,0", "entry 3 = nan is not finite"},
           {"model puma560 --q 0,0,x,0,0,0", "entry 3 'x' is not a number"},
           {"model kuka --q 0", "unknown robot 'kuka'"},
           {"model puma560 --q qn --wrench 1,2", "--wrench has 2 entries"},
           {"model puma560 --q qn --set robot.gravty_m_s2=[0,0,1]", "did you mean"},
           {"model /nonexistent.urdf --q qn", "cannot open"},
           {"model " + std::string(VSFC_SOURCE_DIR) + "/tests/data/puma560.urdf --q qn",
            "several children"},
           {"model puma560 --q qn --wrench-frame world", "world"},
           {"frobnicate", "subcommand"},
           {"", "subcommand"},
       }) {
    const Result r = run(c.args);
    EXPECT_EQ(r.status, 2) << c.args << "\n" << r.out;
    EXPECT_NE(r.out.find(c.needle), std::string::npos) << c.args << "\n" << r.out;
  }
}

TEST(Cli, UrdfRobotWithTipLink) {
  const Result r = run("model " + std::string(VSFC_SOURCE_DIR) +
                       "/tests/data/puma560.urdf --tip-link tool0 --q qn --no-rotor --json");
  ASSERT_EQ(r.status, 0) << r.out;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_NEAR(j["gravity"][1].get<double>(), 31.6399, 1e-4);
}

TEST(Cli, CaseShowParsesBackAndVersionAndHelpExitZero) {
  EXPECT_EQ(run("case show puma560").status, 0);
  EXPECT_EQ(run("case keys --markdown").status, 0);
  const Result v = run("--version");
  EXPECT_EQ(v.status, 0);
  EXPECT_NE(v.out.find("vsfc "), std::string::npos);
  const Result h = run("model --help");
  EXPECT_EQ(h.status, 0);
  EXPECT_NE(h.out.find("--wrench-frame"), std::string::npos);
  const Result top = run("--help");
  EXPECT_NE(top.out.find("2 bad usage or input"), std::string::npos) << top.out;
}

TEST(Cli, SimulateDefaultCaseWritesItsOutputs) {
  const std::string dir = "/tmp/vsfc_cli_simulate_" + std::to_string(::getpid());
  std::filesystem::create_directories(dir);
  const Result r =
      run("simulate -o " + dir + "/t.csv --summary " + dir + "/s.json --plot " + dir + "/p");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("paper-fig4-sign"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("settling time"), std::string::npos);
  for (const char* f : {"/t.csv", "/s.json", "/p-force.svg", "/p-h.svg", "/p-lyapunov.svg"})
    EXPECT_TRUE(std::filesystem::exists(dir + f)) << f;
  std::ifstream csv(dir + "/t.csv");
  std::string header;
  std::getline(csv, header);
  for (const char* col : {"t_s", "q1_rad", "tau6_N_m", "f_true_z_N", "f_meas_z_N", "f_filt_z_N",
                          "f_d_z_N", "h_z_N", "z_z_N", "w_z_N", "X_f_z_m", "V_N2"})
    EXPECT_NE(header.find(col), std::string::npos) << col;
  // Nothing half-written: no temporary files remain.
  for (const auto& e : std::filesystem::directory_iterator(dir))
    EXPECT_EQ(e.path().string().find(".tmp."), std::string::npos) << e.path();
  std::filesystem::remove_all(dir);
}

TEST(Cli, IntegratorFailureExitsThreeWithTimeFlagAndState) {
  // An absurdly stiff contact with round-off-level tolerances exhausts CVODE's step budget.
  const Result r =
      run("simulate --set simulate.rtol=1e-12 --set simulate.atol_q_rad=1e-30 "
          "--set simulate.atol_qd_rad_s=1e-30 --set environment.stiffness_N_per_m=1e13");
  EXPECT_EQ(r.status, 3) << r.out;
  EXPECT_NE(r.out.find("integrator failed at t = "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("CV_TOO_MUCH_WORK"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("state: "), std::string::npos) << r.out;
}

TEST(Cli, VerifyAcceptanceCommandWritesTheReport) {
  const std::string dir = "/tmp/vsfc_cli_verify_" + std::to_string(::getpid());
  std::filesystem::create_directories(dir);
  const std::string fig4 = std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig4-sign.toml";
  const Result r =
      run("verify " + fig4 + " --samples 64 --method lhs --seed 1 --search-evals 4 --report " +
          dir + "/r.json -o " + dir + "/s.csv --plot " + dir + "/v");
  ASSERT_EQ(r.status, 0) << r.out;
  std::ifstream in(dir + "/r.json");
  const auto j = nlohmann::json::parse(in);
  for (const char* k : {"samples", "passed", "failed", "method", "seed", "worst", "certified",
                        "conditions", "spec", "certificate", "contradictions"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_EQ(j.size(), 11u);
  EXPECT_EQ(j["samples"], 64);
  EXPECT_TRUE(j["certified"].is_null()) << "no certificate was asked for";
  EXPECT_NE(j["worst"]["replay"].get<std::string>().find("vsfc simulate"), std::string::npos);
  EXPECT_TRUE(std::filesystem::exists(dir + "/v-map.svg"));
  // --certify: certified here; a deadline the certificate cannot prove: exit 1, naming it; a
  // compliant sensor: the certificate does not apply, exit 4.
  const Result c = run("verify " + fig4 + " --samples 2 --search-evals 0 --certify");
  EXPECT_EQ(c.status, 0) << c.out;
  EXPECT_NE(c.out.find("CERTIFIED (every statement proven)"), std::string::npos) << c.out;
  const Result x = run("verify " + fig4 +
                       " --samples 2 --search-evals 0 --certify --set spec.settling_deadline_s=4");
  EXPECT_EQ(x.status, 1) << x.out;
  EXPECT_NE(x.out.find("NOT CERTIFIED"), std::string::npos) << x.out;
  const Result na = run("verify " + fig4 +
                        " --samples 2 --search-evals 0 --certify --set tool.sensor=\"compliant\"");
  EXPECT_EQ(na.status, 4) << na.out;
  EXPECT_NE(na.out.find("DOES NOT APPLY"), std::string::npos) << na.out;
  std::filesystem::remove_all(dir);
}

TEST(Cli, CheckFailsOnABrokenExpectation) {
  const std::string fig4 = std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig4-sign.toml";
  const Result ok = run("check " + fig4);
  EXPECT_EQ(ok.status, 0) << ok.out;
  const Result bad = run("check " + fig4 + " --set expect.settling_time_s_max=0.5");
  EXPECT_EQ(bad.status, 1) << bad.out;
  EXPECT_NE(bad.out.find("FAIL"), std::string::npos);
}

TEST(Cli, CheckNamesACaseThatCannotRunChecksTheOthersAndListsUncheckedOnes) {
  // A 2-joint arm with an expectation (refused by the controller: exit 2, named), fig4 checked
  // after it, puma560-pedestal without [expect] (listed as unchecked, not passed silently).
  const std::string dir = std::string(VSFC_SOURCE_DIR) + "/cases/";
  const std::string planar = "/tmp/vsfc_check_planar_" + std::to_string(::getpid()) + ".toml";
  {
    std::ofstream out(planar);
    out << slurp(dir + "planar-2r-dh.toml") << "\n[expect]\nsettling_time_s_max = 3.0\n";
  }
  const Result r =
      run("check " + planar + " " + dir + "paper-fig4-sign.toml " + dir + "puma560-pedestal.toml");
  std::filesystem::remove(planar);
  EXPECT_EQ(r.status, 2) << r.out;
  EXPECT_NE(r.out.find("ERROR"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("has 2 joints"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("at least 6 revolute joints"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("paper-fig4-sign.toml               settling_time_s"), std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("puma560-pedestal.toml  no [expect] section: nothing checked"),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("1 of 3 cases could not be checked"), std::string::npos) << r.out;
}

TEST(Cli, SimulateAndVerifyRefuseATwoJointArmBeforeSampling) {
  // The message comes before any sample: no progress line, the file and the key, exit 2.
  const std::string planar = std::string(VSFC_SOURCE_DIR) + "/cases/planar-2r-dh.toml";
  for (const std::string cmd : {"verify", "simulate --no-plot"}) {
    const Result r = run(cmd + " " + planar);
    EXPECT_EQ(r.status, 2) << cmd << ": " << r.out;
    EXPECT_NE(r.out.find("planar-2r-dh.toml:4: robot 'dh'"), std::string::npos) << cmd << r.out;
    EXPECT_EQ(r.out.find("samples"), std::string::npos) << cmd << r.out;
  }
}

TEST(Cli, PostureTargetIsCheckedAgainstTheArmWithItsKey) {
  const std::string dir = std::string(VSFC_SOURCE_DIR) + "/cases/";
  const Result out = run("simulate --no-plot " + dir +
                         "iiwa14-table.toml --set 'controller.posture_rad=[100,0,0,0,0,0,0]'");
  EXPECT_EQ(out.status, 2) << out.out;
  EXPECT_NE(out.out.find("--set: controller.posture_rad[1] = 100 rad is outside joint 1"),
            std::string::npos)
      << out.out;
  const Result len =
      run("simulate --no-plot " + dir + "iiwa14-table.toml --set 'controller.posture_rad=[0,0]'");
  EXPECT_NE(len.out.find("controller.posture_rad has 2 entries; the robot has 7"),
            std::string::npos)
      << len.out;
  const Result six = run("simulate --no-plot " + dir +
                         "ur5-table.toml --set 'controller.posture_rad=[0,0,0,0,0,0]'");
  EXPECT_EQ(six.status, 2) << six.out;
  EXPECT_NE(six.out.find("more than 6 joints"), std::string::npos) << six.out;
}

TEST(Cli, CertificateDoesNotApplyToAJointPositionInterface) {
  // The certificate's loop is the computed-torque one: not applicable (exit 4), never a crash of
  // the plant it would build without the servo's model.
  const Result r = run("verify " + std::string(VSFC_SOURCE_DIR) +
                       "/cases/ur5-table-position.toml --samples 2 --certify --set "
                       "plant.friction_scale=0");
  EXPECT_EQ(r.status, 4) << r.out;
  EXPECT_NE(r.out.find("robot.interface = \"joint_position\""), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("not evaluated"), std::string::npos) << r.out;  // Filippov's row
}

TEST(Cli, MisspeltUrdfLinkNamesItsKeyAndTheFilesLinks) {
  const std::string ur5 = std::string(VSFC_SOURCE_DIR) + "/cases/ur5-table.toml";
  const Result tip = run("simulate --no-plot " + ur5 + " --set robot.tip_link=toolO");
  EXPECT_EQ(tip.status, 2) << tip.out;
  EXPECT_NE(tip.out.find("--set: robot.tip_link:"), std::string::npos) << tip.out;
  EXPECT_NE(tip.out.find("links in the file: base, base_link"), std::string::npos) << tip.out;
  const Result base = run("simulate --no-plot " + ur5 + " --set robot.base_link=wrld");
  EXPECT_NE(base.out.find("--set: robot.base_link:"), std::string::npos) << base.out;
}

TEST(Cli, VerifyBadInputExitsTwo) {
  const std::string fig4 = std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig4-sign.toml";
  for (const std::string& args : {
           "verify " + fig4 + " --set verify.stiffness_N_per_m=[2e5,1e5]",
           "verify " + fig4 + " --samples 0",
           "verify " + fig4 + " --method halton",
           "verify " + fig4 + " --shard 3/2",
           "verify " + fig4 + " --shard 0/2",
           "verify " + fig4 + " --shard x",
       }) {
    const Result r = run(args);
    EXPECT_EQ(r.status, 2) << args << "\n" << r.out;
  }
}

TEST(Cli, SimulateBadInputExitsTwo) {
  for (const std::string& args : {std::string("simulate --set controller.position_period_s=0.004"),
                                  std::string("simulate --set environment.stiffness_N_per_m=-1"),
                                  std::string("simulate --set controller.dls_manipulability=10"),
                                  std::string("simulate /nonexistent.toml")}) {
    const Result r = run(args);
    EXPECT_EQ(r.status, 2) << args << "\n" << r.out;
    EXPECT_NE(r.out.find("error"), std::string::npos) << r.out;
  }
  // A failed run leaves no output behind.
  const std::string out = "/tmp/vsfc_cli_bad_" + std::to_string(::getpid()) + ".csv";
  EXPECT_EQ(run("simulate -o " + out + " --set environment.stiffness_N_per_m=-1").status, 2);
  EXPECT_FALSE(std::filesystem::exists(out));
}

TEST(Cli, OptimizeBadInputExitsTwoNamingTheKey) {
  const std::string fig4 = std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig4-sign.toml";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"optimize " + fig4 + " --set optimize.variable[1].max=1e-5", "empty bounds"},
      {"optimize " + fig4 + " --set optimize.variable[2].key=environment.stiffness_N_per_m",
       "not a tunable key"},
      {"optimize " + fig4 + " --max-evals 0", "--max-evals"},
      {"optimize " + fig4 + " --algorithm annealing", "--algorithm"},
      {"optimize " + fig4 + " --set optimize.max_evals=0", "optimize.max_evals"},
      {"optimize " + std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig5-cont.toml", "[optimize]"},
  };
  for (const auto& [args, needle] : cases) {
    const std::string out = "/tmp/vsfc_opt_bad_" + std::to_string(::getpid()) + ".toml";
    const Result r = run(args + " -o " + out);
    EXPECT_EQ(r.status, 2) << args << "\n" << r.out;
    EXPECT_NE(r.out.find(needle), std::string::npos) << r.out;
    EXPECT_FALSE(std::filesystem::exists(out));
  }
}

TEST(Cli, OptimizeSameSeedSameHistoryAndTheTunedCaseRuns) {
  // A small problem: a narrow box, no interior scenarios, CRS2 (stochastic, so the seed matters).
  const std::string args = std::string("optimize ") + VSFC_SOURCE_DIR +
                           "/cases/paper-fig4-sign.toml -q --algorithm crs2 --local none "
                           "--max-evals 6 --seed 3 --set optimize.interior_scenarios=0 "
                           "--set optimize.adaptive_rounds=1 --set optimize.recheck_samples=4 "
                           "--set optimize.search_evals=0 --set optimize.holdout_samples=4 "
                           "--set verify.stiffness_N_per_m=[4.5e4,5.5e4] "
                           "--set verify.damping_N_s_per_m=[45,55] --set optimize.duration_s=2.5";
  const std::string base = "/tmp/vsfc_opt_" + std::to_string(::getpid());
  const Result a = run(args + " --jobs 2 --history " + base + "-a.csv -o " + base + ".toml");
  const Result b = run(args + " --jobs 1 --history " + base + "-b.csv");
  ASSERT_TRUE(a.status == 0 || a.status == 1) << a.out;
  EXPECT_EQ(b.status, a.status);
  const std::string ha = slurp(base + "-a.csv"), hb = slurp(base + "-b.csv");
  EXPECT_FALSE(ha.empty());
  EXPECT_EQ(ha, hb);  // threads change nothing; the same seed gives the same history
  EXPECT_NE(a.out.find("NLopt: round 0 CRS2-LM"), std::string::npos) << a.out;
  if (a.status == 0) {
    // The tuned case runs as is.
    const Result s = run("simulate " + base + ".toml --no-plot --set simulate.duration_s=2.5 -o " +
                         base + "-sim.csv");
    EXPECT_EQ(s.status, 0) << s.out;
  }
  for (const char* suffix : {"-a.csv", "-b.csv", ".toml", "-sim.csv"})
    std::filesystem::remove(base + suffix);
}

TEST(Cli, EveryNumericFlagObeysTheRangeOfItsKey) {
  // Each was accepted, or silently replaced by a default, before; --samples 1e12 grew to
  // 16.7 GB before std::bad_alloc. Exit 2, naming the flag, the value and the allowed range.
  const std::string fig4 = std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig4-sign.toml";
  const std::string v = "verify " + fig4 + " ";
  const std::string opt = "optimize " + fig4 + " ";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {v + "--samples -1", "--samples -1: out of range (allowed: whole numbers in [1, 10000000]"},
      {v + "--samples 1000000000000", "--samples 1000000000000: out of range"},
      {v + "--samples 12x", "--samples 12x: not a whole number"},
      {v + "--jobs -1", "--jobs -1: out of range (allowed: whole numbers in [0, 1024] threads)"},
      {v + "--seed -5",
       "--seed -5: out of range (allowed: whole numbers in [0, inf), the range "
       "of verify.seed)"},
      {v + "--search-evals -1", "--search-evals -1: out of range"},
      {v + "--shard 1/2/3", "--shard 1/2/3: expected K/N"},
      {v + "--shard 1/0", "--shard 1/0: expected K/N"},
      {v + "--shard 0/2", "--shard 0/2: expected K/N"},
      {v + "--shard 3/2", "--shard 3/2: expected K/N"},
      {v + "--shard a/b", "--shard a/b: expected K/N"},
      {v + "--shard 1/2x", "--shard 1/2x: expected K/N"},
      {v + "--shard 5/5 --samples 4", "N = 5 is more than the 4 samples"},
      {v + "--plot p", "--plot p: the map is drawn from the sample CSV; give -o too"},
      {v + "-o /tmp --samples 2", "is a directory"},
      {"check " + fig4 + " --jobs -1", "--jobs -1: out of range"},
      {opt + "--max-evals -1",
       "--max-evals -1: out of range (allowed: whole numbers in [1, "
       "1000000], the range of optimize.max_evals)"},
      {opt + "--max-time -1",
       "--max-time -1: out of range (allowed: [0.0, inf) s, the range of "
       "optimize.max_time_s)"},
      {opt + "--max-time nan", "--max-time nan: not allowed"},
      {opt + "--seed -5", "--seed -5: out of range"},
      {opt + "--jobs -1", "--jobs -1: out of range"},
      {opt + "-o " + fig4, "refusing to overwrite an input"},
  };
  for (const auto& [args, needle] : cases) {
    const Result r = run(args);
    EXPECT_EQ(r.status, 2) << args << "\n" << r.out;
    EXPECT_NE(r.out.find(needle), std::string::npos) << args << "\n" << r.out;
  }
}

/// Starts `vsfc ARGS` with its output in `log`; returns its pid (the shell execs vsfc).
pid_t spawn(const std::string& args, const std::string& log) {
  const std::string cmd = "exec " + std::string(VSFC_BIN) + " " + args + " > " + log + " 2>&1";
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  return pid;
}

/// Waits until `file` contains `needle` (false after timeout_s).
bool wait_for_text(const std::string& file, const std::string& needle, double timeout_s) {
  for (int i = 0; i < static_cast<int>(timeout_s * 50); ++i) {
    if (slurp(file).find(needle) != std::string::npos) return true;
    ::usleep(20000);
  }
  return false;
}

int exit_status_of(pid_t pid) {
  int st = 0;
  ::waitpid(pid, &st, 0);
  return WIFEXITED(st) ? WEXITSTATUS(st) : 1000 + WTERMSIG(st);
}

/// Kills the child if a failed assertion leaves it running.
struct Reaper {
  pid_t pid;
  ~Reaper() {
    if (::waitpid(pid, nullptr, WNOHANG) == 0) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, nullptr, 0);
    }
  }
};

TEST(Cli, VerifyStoppedBySigintKeepsItsSamplesAndItsResumeIsTheUninterruptedRun) {
  const std::string dir = "/tmp/vsfc_cli_sigint_" + std::to_string(::getpid());
  std::filesystem::create_directories(dir);
  const std::string fig4 = std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig4-sign.toml";
  const std::string sweep = "verify " + fig4 + " --samples 60 --jobs 2 --search-evals 2";
  const Result whole = run(sweep + " -o " + dir + "/whole.csv --report " + dir + "/whole.json");
  ASSERT_EQ(whole.status, 0) << whole.out;
  // A real SIGINT to a running sweep, once some samples are done.
  std::ofstream(dir + "/out.csv") << "previous\n";
  const std::string log = dir + "/log.txt";
  const pid_t pid = spawn(sweep + " -o " + dir + "/out.csv --report " + dir + "/out.json", log);
  const Reaper reaper{pid};
  ASSERT_TRUE(wait_for_text(log, "verify: 12/60 samples", 60)) << slurp(log);
  ::kill(pid, SIGINT);
  EXPECT_EQ(exit_status_of(pid), 130) << slurp(log);
  const std::string said = slurp(log);
  EXPECT_NE(said.find("stopped by SIGINT"), std::string::npos) << said;
  EXPECT_EQ(slurp(dir + "/out.csv"), "previous\n") << "an interrupted run writes no output";
  EXPECT_FALSE(std::filesystem::exists(dir + "/out.json"));
  const std::string partial = slurp(dir + "/out.csv.partial");
  EXPECT_NE(partial.find("# interrupted: "), std::string::npos) << partial;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    EXPECT_EQ(e.path().string().find(".tmp."), std::string::npos) << e.path();
  // The command it printed finishes the sweep: the uninterrupted run's bytes.
  const size_t at = said.find("To finish");
  ASSERT_NE(at, std::string::npos) << said;
  const size_t from = said.find('\n', at) + 1;
  const std::string finish = said.substr(from, said.find('\n', from) - from);
  EXPECT_NE(finish.find("--resume " + dir + "/out.csv.partial"), std::string::npos) << finish;
  const Result done = run("--version > /dev/null; " + finish.substr(finish.find_first_not_of(' ')));
  EXPECT_EQ(done.status, 0) << done.out;
  EXPECT_NE(done.out.find("resumed: "), std::string::npos) << done.out;
  EXPECT_EQ(slurp(dir + "/out.csv"), slurp(dir + "/whole.csv"));
  EXPECT_EQ(slurp(dir + "/out.json"), slurp(dir + "/whole.json"));
  // A resume of another case is refused.
  const Result other = run(sweep + " -o " + dir + "/x.csv --resume " + dir +
                           "/out.csv.partial --set controller.surface_gain=[0.04,0.04,0.04]");
  EXPECT_EQ(other.status, 2) << other.out;
  EXPECT_NE(other.out.find("another configuration"), std::string::npos) << other.out;
  // SIGKILL cannot be caught: the outputs keep their previous content all the same.
  const pid_t killed =
      spawn(sweep + " -o " + dir + "/out.csv --report " + dir + "/out.json", dir + "/killed.txt");
  const Reaper reap_killed{killed};
  ASSERT_TRUE(wait_for_text(dir + "/killed.txt", "verify: 6/60 samples", 60));
  ::kill(killed, SIGKILL);
  EXPECT_EQ(exit_status_of(killed), 1000 + SIGKILL);
  EXPECT_EQ(slurp(dir + "/out.csv"), slurp(dir + "/whole.csv"));
  EXPECT_EQ(slurp(dir + "/out.json"), slurp(dir + "/whole.json"));
  std::filesystem::remove_all(dir);
}

TEST(Cli, OptimizeStoppedBySigtermKeepsItsHistoryAndMarksItsBestPointUnverified) {
  const std::string dir = "/tmp/vsfc_cli_sigterm_" + std::to_string(::getpid());
  std::filesystem::create_directories(dir);
  const std::string args = std::string("optimize ") + VSFC_SOURCE_DIR +
                           "/cases/paper-fig4-sign.toml --algorithm crs2 --local none "
                           "--max-evals 40 --seed 3 --jobs 2 --set optimize.interior_scenarios=0 "
                           "--set optimize.adaptive_rounds=1 --set optimize.recheck_samples=4 "
                           "--set optimize.search_evals=0 --set optimize.holdout_samples=4 "
                           "--set verify.stiffness_N_per_m=[4.5e4,5.5e4] "
                           "--set verify.damping_N_s_per_m=[45,55] --set optimize.duration_s=2.5";
  std::ofstream(dir + "/tuned.toml") << "previous\n";
  const std::string log = dir + "/log.txt";
  const pid_t pid = spawn(args + " -o " + dir + "/tuned.toml --history " + dir + "/h.csv", log);
  const Reaper reaper{pid};
  // Progress every 2 of the 26 evaluations of round 0.
  ASSERT_TRUE(wait_for_text(log, "optimize: 4/", 120)) << slurp(log);
  ::kill(pid, SIGTERM);
  EXPECT_EQ(exit_status_of(pid), 143) << slurp(log);
  const std::string said = slurp(log);
  EXPECT_NE(said.find("stopped by SIGTERM"), std::string::npos) << said;
  EXPECT_EQ(slurp(dir + "/tuned.toml"), "previous\n") << "never a tuned case as if verified";
  const std::string h = slurp(dir + "/h.csv");
  EXPECT_NE(h.find("# interrupted: stopped by SIGTERM after"), std::string::npos) << h;
  EXPECT_GE(std::count(h.begin(), h.end(), '\n'), 3 + 4) << h;
  const std::string point = slurp(dir + "/tuned.interrupted.toml");
  EXPECT_EQ(point.rfind("# INTERRUPTED vsfc optimize run", 0), 0u) << point;
  EXPECT_NE(point.find("NOT hold-out-verified"), std::string::npos) << point;
  const Result show = run("case show " + dir + "/tuned.interrupted.toml");
  EXPECT_EQ(show.status, 0) << show.out;
  std::filesystem::remove_all(dir);
}

TEST(Cli, MergeRefusesAnIncompleteShardSetAndAnOutputThatIsAShard) {
  const std::string dir = "/tmp/vsfc_cli_merge_" + std::to_string(::getpid());
  std::filesystem::create_directories(dir);
  const std::string fig4 = std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig4-sign.toml";
  for (int k = 1; k <= 3; ++k)
    ASSERT_EQ(run("verify " + fig4 + " --samples 6 --shard " + std::to_string(k) + "/3 -o " + dir +
                  "/s" + std::to_string(k) + ".csv")
                  .status,
              0);
  const Result two = run("merge " + dir + "/s1.csv " + dir + "/s2.csv -o " + dir + "/m.csv");
  EXPECT_EQ(two.status, 2) << two.out;
  EXPECT_NE(two.out.find("missing shard 3/3"), std::string::npos) << two.out;
  EXPECT_FALSE(std::filesystem::exists(dir + "/m.csv"));
  const Result self =
      run("merge " + dir + "/s1.csv " + dir + "/s2.csv " + dir + "/s3.csv -o " + dir + "/s1.csv");
  EXPECT_EQ(self.status, 2) << self.out;
  EXPECT_NE(self.out.find("refusing to overwrite an input"), std::string::npos) << self.out;
  std::filesystem::remove_all(dir);
}

/// The indented code block that follows the first line of `doc` containing `marker`.
std::string doc_block(const std::string& doc, const std::string& marker) {
  std::istringstream in(doc);
  std::string line, block;
  bool found = false, inside = false;
  while (std::getline(in, line)) {
    if (!found) {
      found = line.find(marker) != std::string::npos;
      continue;
    }
    if (line.rfind("    ", 0) == 0) {
      inside = true;
      block += line.substr(4) + "\n";
    } else if (inside) {
      break;
    }
  }
  return block;
}

TEST(Cli, TheDocumentedGnuParallelRecipeMergesToTheUnshardedRunByteForByte) {
  if (std::system("command -v parallel > /dev/null 2>&1") != 0)
    GTEST_SKIP() << "GNU parallel is not installed (Debian package 'parallel'; scripts/dev.sh "
                    "installs it, so CI has it)";
  const std::string doc = slurp(std::string(VSFC_SOURCE_DIR) + "/docs/verification.md");
  std::string recipe = doc_block(doc, "GNU parallel on one or several machines");
  std::string unsharded = doc_block(doc, "the same CSV and report as the unsharded run");
  ASSERT_NE(recipe.find("parallel -j 8 vsfc verify"), std::string::npos) << recipe;
  ASSERT_NE(unsharded.find("vsfc verify"), std::string::npos) << unsharded;
  // The recipe exactly, on a small sweep: 12 samples instead of 10000.
  for (std::string* s : {&recipe, &unsharded}) {
    const size_t at = s->find("--samples 10000");
    ASSERT_NE(at, std::string::npos) << *s;
    s->replace(at, 15, "--samples 12");
  }
  const std::string dir = "/tmp/vsfc_cli_parallel_" + std::to_string(::getpid());
  std::filesystem::create_directories(dir + "/whole");
  std::filesystem::create_directory_symlink(std::string(VSFC_SOURCE_DIR) + "/cases",
                                            dir + "/cases");
  std::filesystem::create_directory_symlink(std::string(VSFC_SOURCE_DIR) + "/cases",
                                            dir + "/whole/cases");
  std::ofstream(dir + "/recipe.sh") << recipe;
  std::ofstream(dir + "/whole/unsharded.sh") << unsharded;
  const std::string path =
      "PATH=" + std::filesystem::path(VSFC_BIN).parent_path().string() + ":$PATH HOME=" + dir + " ";
  const Result p =
      run("--version > /dev/null; cd " + dir + " && " + path + "bash -e recipe.sh < /dev/null");
  ASSERT_EQ(p.status, 0) << recipe << p.out;
  const Result w = run("--version > /dev/null; cd " + dir + "/whole && " + path +
                       "bash -e unsharded.sh < /dev/null");
  ASSERT_EQ(w.status, 0) << unsharded << w.out;
  const std::string merged = slurp(dir + "/samples.csv");
  EXPECT_EQ(std::count(merged.begin(), merged.end(), '\n'), 4 + 12);
  EXPECT_EQ(merged, slurp(dir + "/whole/samples.csv"));
  EXPECT_EQ(slurp(dir + "/report.json"), slurp(dir + "/whole/report.json"));
  std::filesystem::remove_all(dir);
}

TEST(Cli, TheShippedTunedCasePassesItsChecks) {
  const Result r = run(std::string("check ") + VSFC_SOURCE_DIR + "/cases/tuned-sign.toml");
  EXPECT_EQ(r.status, 0) << r.out;
}

// The acceptance sequence of the runner: vsfc plant in the background, vsfc run against it, vsfc
// analyze on the log; then a peer killed mid-run.
TEST(Cli, RunAgainstThePlantPeerAndAnalyzeTheLog) {
  const std::string port = std::to_string(41000 + ::getpid() % 9000);
  const std::string fig4 = std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig4-sign.toml";
  // The soft profile on both sides, as in the README: a stall of a loaded CI machine is not a
  // lost link here.
  const std::string sets = " --set simulate.duration_s=1.5 --set reference.segment[1].start_s=0.3";
  const std::string soft = " --profile soft";
  const std::string log = "/tmp/vsfc_cli_run_" + port + ".csv";
  const std::string peer_out = "/tmp/vsfc_cli_peer_" + port + ".txt";
  std::system((std::string(VSFC_BIN) + " plant " + fig4 + sets + soft +
               " --listen udp://127.0.0.1:" + port + " --wait-hello 10 > " + peer_out + " 2>&1 &")
                  .c_str());
  ASSERT_TRUE(vsfc::test::wait_for_text(peer_out, "listening", 10)) << slurp(peer_out);
  const Result r = run("run " + fig4 + sets + soft + " --robot udp://127.0.0.1:" + port +
                       " --log " + log + " --rt off");
  EXPECT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("completed"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("wake latency p50"), std::string::npos);
  const Result a = run("analyze " + log + sets + " --plot " + log + "-plot");
  EXPECT_EQ(a.status, 0) << a.out;
  EXPECT_NE(a.out.find("settling time"), std::string::npos) << a.out;
  EXPECT_NE(a.out.find("condition 4 (Sarpturk, sampled): holds"), std::string::npos) << a.out;
  EXPECT_NE(slurp(log + "-plot-force.svg").find("measured force"), std::string::npos);
  for (const char* p : {"-plot-force.svg", "-plot-h.svg", "-plot-lyapunov.svg"})
    std::filesystem::remove(log + p);
  ::usleep(800000);  // the peer holds, disables and reports
  EXPECT_NE(slurp(peer_out).find("stopped by the host"), std::string::npos) << slurp(peer_out);
  std::filesystem::remove(log);
  std::filesystem::remove(peer_out);
}

// The peer killed once the run has logged a while. (On a loaded machine the 3-tick state timeout
// may trip on a scheduling stall first: the same stop, logged the same way.)
TEST(Cli, KilledPeerStopsTheRunWithinThreeTicks) {
  const std::string port = std::to_string(51000 + ::getpid() % 9000);
  const std::string fig4 = std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig4-sign.toml";
  const std::string log = "/tmp/vsfc_cli_kill_" + port + ".csv";
  const std::string peer_out = log + ".peer.txt", run_out = log + ".run.txt";
  const pid_t peer = vsfc::test::spawn_vsfc(
      {"plant", fig4, "--listen", "udp://127.0.0.1:" + port, "--wait-hello", "10"}, peer_out);
  ASSERT_TRUE(vsfc::test::wait_for_text(peer_out, "listening", 10)) << slurp(peer_out);
  const pid_t runner = vsfc::test::spawn_vsfc(
      {"run", fig4, "--robot", "udp://127.0.0.1:" + port, "--log", log, "--rt", "off"}, run_out);
  for (int i = 0; i < 2000; ++i) {
    const std::string t = slurp(log + ".partial");
    if (std::count(t.begin(), t.end(), '\n') > 300 ||
        slurp(run_out).find("STOPPED") != std::string::npos)
      break;
    ::usleep(10000);
  }
  ::kill(peer, SIGKILL);
  vsfc::test::reap(peer, 10);
  const int status = vsfc::test::reap(runner, 30);
  const std::string out = slurp(run_out);
  EXPECT_EQ(status, 3) << out;  // link lost
  EXPECT_NE(out.find("link_lost"), std::string::npos) << out;
  EXPECT_NE(out.find("no STATE for 3 ticks"), std::string::npos) << out;
  // The log is complete up to the fault, ends with the link-lost row (phase 3, trip 10) and the
  // "# end:" line, and the last cycles are dumped next to it.
  const std::string text = slurp(log);
  EXPECT_NE(text.find(",3,10\n# end: link_lost (10)"), std::string::npos)
      << text.substr(text.size() - 400);
  EXPECT_TRUE(std::filesystem::exists(log + ".fault.csv"));
  for (const std::string& f : {log, log + ".fault.csv", peer_out, run_out})
    std::filesystem::remove(f);
}

TEST(Cli, CtrlCTakesTheStopSequenceAndDryRunNeverEnables) {
  const std::string fig4 = std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig4-sign.toml";
  const std::string log = "/tmp/vsfc_cli_int_" + std::to_string(::getpid()) + ".csv";
  const Result r =
      run("--version > /dev/null; timeout --preserve-status -s INT 0.8 " + std::string(VSFC_BIN) +
          " run " + fig4 + " --robot sim --rt off --log " + log);
  EXPECT_EQ(r.status, 1) << r.out;
  EXPECT_NE(r.out.find("operator_stop"), std::string::npos) << r.out;
  // The log has the unloading cycles (phase 1, trip 12 = operator_stop), and the last one
  // commands zero force.
  const std::string text = slurp(log);
  EXPECT_NE(text.find(",1,12\n"), std::string::npos);
  std::istringstream in(text);
  std::string line, header, last;
  while (std::getline(in, line))
    if (!line.empty() && line[0] != '#') (header.empty() ? header : last) = line;
  auto split = [](const std::string& l) {
    std::vector<std::string> f;
    std::istringstream ls(l);
    for (std::string x; std::getline(ls, x, ',');) f.push_back(x);
    return f;
  };
  const std::vector<std::string> names = split(header), values = split(last);
  const size_t col =
      static_cast<size_t>(std::find(names.begin(), names.end(), "f_d_z_N") - names.begin());
  ASSERT_LT(col, values.size());
  EXPECT_EQ(std::stod(values[col]), 0.0) << last;
  std::filesystem::remove(log);
  std::filesystem::remove(log + ".fault.csv");

  const std::string port = std::to_string(45000 + ::getpid() % 5000);
  std::system((std::string(VSFC_BIN) + " plant " + fig4 + " -q --listen udp://127.0.0.1:" + port +
               " --wait-hello 5 > /dev/null 2>&1 &")
                  .c_str());
  ::usleep(200000);
  const Result d = run("run " + fig4 + " --robot udp://127.0.0.1:" + port + " --dry-run --rt off");
  EXPECT_EQ(d.status, 0) << d.out;
  EXPECT_NE(d.out.find("dry run"), std::string::npos) << d.out;
  EXPECT_NE(d.out.find("never enabled"), std::string::npos) << d.out;
}

TEST(Cli, RunPlantAndAnalyzeBadInputAndADeadPeer) {
  const std::string fig4 = std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig4-sign.toml";
  for (const std::string& args : {
           "run " + fig4 + " --robot ftp://x",
           "run " + fig4 + " --robot udp://127.0.0.1:99999",
           "run " + fig4 + " --robot sim --rt always",
           "run " + fig4 + " --robot udp://10.0.0.1:47000",  // a real arm without --yes
           "run " + fig4 + " --set run.force_limit_N=-1",
           "plant " + fig4 + " --listen udp://localhost:47000",
           "plant " + fig4 + " --loss 2",
           "plant " + fig4 + " --pace sometimes",
           "analyze " + fig4,
       }) {
    const Result r = run(args);
    EXPECT_EQ(r.status, 2) << args << "\n" << r.out;
    EXPECT_NE(r.out.find("error"), std::string::npos) << r.out;
  }
  // Nobody listening: a runtime failure that says so, nothing written.
  const std::string log = "/tmp/vsfc_cli_dead_" + std::to_string(::getpid()) + ".csv";
  const Result d = run("run " + fig4 + " --robot udp://127.0.0.1:9 --log " + log + " --rt off");
  EXPECT_EQ(d.status, 3) << d.out;
  EXPECT_NE(d.out.find("no answer to HELLO"), std::string::npos) << d.out;
  EXPECT_FALSE(std::filesystem::exists(log));
}

}  // namespace

namespace vsfc {
namespace {

// Found by the hostile pass: outputs that collide with the interrupted-run file, an empty
// required output, and a reader that goes away are refused or reported, never silent.
TEST(Cli, OutputsThatCannotBeWrittenAreRefusedOrReported) {
  const std::string dir = "/tmp/vsfc_cli_outputs_" + std::to_string(::getpid());
  std::filesystem::create_directories(dir);
  const std::string fig4 = std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig4-sign.toml";
  const Result partial = run("verify " + fig4 + " --samples 2 --search-evals 0 -o " + dir +
                             "/g.csv --report " + dir + "/g.csv.partial");
  EXPECT_EQ(partial.status, 2) << partial.out;
  EXPECT_NE(partial.out.find("kept if interrupted"), std::string::npos) << partial.out;
  // No argument may be empty: `-o ''` meant "not given", `simulate ''` the default case.
  for (const char* args : {"merge a.csv -o ''", "simulate ''", "simulate -o ''",
                           "verify --report=", "simulate --summary ''"}) {
    const Result empty = run(args);
    EXPECT_EQ(empty.status, 2) << args << ": " << empty.out;
    EXPECT_NE(empty.out.find("an empty value"), std::string::npos) << args << ": " << empty.out;
  }
  const Result summary_dir =
      run("simulate " + fig4 + " --no-plot --set simulate.duration_s=0.05 -o " + dir +
          "/s.csv --summary " + dir);
  EXPECT_EQ(summary_dir.status, 2) << summary_dir.out;
  EXPECT_NE(summary_dir.out.find("--summary"), std::string::npos) << summary_dir.out;
  EXPECT_FALSE(std::filesystem::exists(dir + "/s.csv")) << "nothing is written before the check";
  // A FIFO whose reader leaves after 10 bytes: a write error (status 3), not death by SIGPIPE.
  const std::string fifo = dir + "/fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const Result pipe = run("simulate " + fig4 + " --no-plot --set simulate.duration_s=0.5 -o " +
                          fifo + " & head -c 10 " + fifo + " > /dev/null; wait $!");
  EXPECT_EQ(pipe.status, 3) << pipe.out;
  std::filesystem::remove_all(dir);
}

TEST(Cli, AUrdfIsReadOnceSoAFifoUrdfWorks) {
  // The case's robot is built once when the case is read (Case::built_robot): simulate, plant and
  // controller do not read the URDF again. Before, the second open of a FIFO blocked for ever.
  const std::string dir = testing::TempDir() + "vsfc_fifo_urdf";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string fifo = dir + "/arm.urdf";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const std::string src = std::string(VSFC_SOURCE_DIR);
  // One writer, once. A vsfc that opened the FIFO again would block: the guard kills it after
  // 60 s, so the test fails instead of hanging.
  const Result r =
      run("simulate " + src + "/cases/puma560-urdf.toml --no-plot --set robot.urdf='\"" + fifo +
          "\"' --set simulate.duration_s=0.05 & pid=$!; (timeout 30 cat " + src +
          "/tests/data/puma560.urdf > " + fifo +
          "); (sleep 60; kill $pid) >/dev/null 2>&1 & g=$!; wait $pid; s=$?; kill $g; exit $s");
  EXPECT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("integrator  "), std::string::npos) << r.out;
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace vsfc
