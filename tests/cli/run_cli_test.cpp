// `vsfc run`, `vsfc plant` and `vsfc analyze` as a user runs them, as real processes: ports,
// flags, the run log after a kill, the loopback pair of the README under load.
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <filesystem>
#include <string>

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

}  // namespace
