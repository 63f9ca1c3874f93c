// Hostile inputs and outputs: every count derived from a case value is range-checked where it
// is derived, normalised vectors survive overflow, a directory is not a case, messages stay
// short, and outputs never replace what is not a regular file nor overwrite an input.
#include <fcntl.h>
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <thread>

#include "common/files.hpp"
#include "vsfc/io/case.hpp"
#include "vsfc/sim/simulator.hpp"
#include "vsfc/util/errors.hpp"
#include "vsfc/util/output.hpp"
#include "vsfc/verify/certificate.hpp"
#include "vsfc/verify/verify.hpp"

namespace fs = std::filesystem;

namespace vsfc {
namespace {

const std::string kFig4 = std::string(VSFC_SOURCE_DIR) + "/cases/paper-fig4-sign.toml";

/// The InputError text of simulating the Fig. 4 case with `sets` (short runs), "" if none.
std::string sim_error(std::vector<std::string> sets) {
  sets.insert(sets.begin(), "simulate.duration_s=0.05");
  try {
    simulate(load_case(kFig4, sets));
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

void expect_error(const std::vector<std::string>& sets, const std::string& needle) {
  const std::string msg = sim_error(sets);
  EXPECT_NE(msg.find(needle), std::string::npos) << "got: '" << msg << "'";
  EXPECT_EQ(msg.find("-nan"), std::string::npos) << msg;
  EXPECT_LT(msg.size(), 400u) << msg;
}

TEST(Hardening, DerivedCountsAreRangeCheckedWhereDerived) {
  // Each of these divided by zero, wrapped an int or meant zero before.
  expect_error({"simulate.output_period_s=1e-15"},
               "simulate.output_period_s = 1e-15 s rounds to 0");
  expect_error({"simulate.output_period_s=7587775.556266666"}, "simulate.output_period_s");
  expect_error({"simulate.output_period_s=7587775.556266666"}, "allowed: 1 to 100000000");
  expect_error({"measurement.delay_s=1e308"}, "measurement.delay_s = 1e+308 s is inf times");
  expect_error({"measurement.delay_s=5e3"}, "allowed: 0 to 100000 times");
  expect_error({"controller.force_period_s=1e308"}, "controller.force_period_s = 1e+308 s");
  expect_error({"controller.position_period_s=1e-300"}, "allowed: a whole number from 1 to");
  expect_error({"controller.position_period_s=1e-300"}, "controller.position_period_s");
  // Too many ticks or rows: an input error before anything is allocated.
  expect_error({"controller.position_period_s=1e-7", "controller.force_period_s=1e-6",
                "simulate.duration_s=3600"},
               "allowed at most 100000000");
  expect_error({"simulate.duration_s=3600", "controller.position_period_s=0.001",
                "controller.force_period_s=0.006"},
               "trajectory rows");
  // The same in the continuous model.
  expect_error({"simulate.mode=\"continuous\"", "simulate.output_period_s=1e-15"}, "rounds to 0");
  // The spec lengthens verify's runs: within simulate.duration_s's range, or an input error.
  for (const char* set : {"spec.window_s=1e300", "reference.segment[1].start_s=1e300",
                          "reference.segment[1].ramp_s=4000"}) {
    try {
      (void)spec_duration_s(load_case(kFig4, {set}));
      ADD_FAILURE() << set;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("allowed at most 3600 s"), std::string::npos)
          << e.what();
    }
  }
  // A run shorter than one position period, an axis named twice, an index that is not 1, 2, ...
  expect_error({"simulate.duration_s=1e-6"}, "shorter than one position period");
  expect_error({"controller.force_axes=\"xxz\""}, "each at most once");
  for (const char* set : {"robot.joint[1e0].mass_kg=1", "robot.joint[0].mass_kg=1",
                          "robot.joint[+1].mass_kg=1", "robot.joint[ 1].mass_kg=1"}) {
    try {
      load_case(std::string(VSFC_SOURCE_DIR) + "/cases/planar-2r-dh.toml", {set});
      ADD_FAILURE() << set;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("bad index"), std::string::npos) << e.what();
    }
  }
  // 0 hold-out points always failed the tuned-case gate: the key's range starts at 1.
  try {
    load_case(kFig4, {"optimize.holdout_samples=0"});
    ADD_FAILURE() << "optimize.holdout_samples = 0 accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("[1, 100000]"), std::string::npos) << e.what();
  }
  // The start pose's error names the force and the stiffness that place it out of reach.
  expect_error({"reference.initial_N=[0,0,1e308]"}, "penetration f / K_e");
  // A verify box whose largest delay the sensor chain cannot hold: refused before any sample.
  try {
    (void)verify_box(load_case(kFig4, {"verify.delay_s=[0,1e308]"}));
    ADD_FAILURE() << "verify.delay_s = [0, 1e308] accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("verify.delay_s"), std::string::npos) << e.what();
  }
  // Legal values still work: whole multiples, zero delay.
  EXPECT_EQ(sim_error({"simulate.output_period_s=0.0106", "measurement.delay_s=0.0106"}), "");
}

TEST(Hardening, HugeNormalIsADirectionNotNoContact) {
  const auto a = simulate(
      load_case(kFig4, {"simulate.duration_s=0.3", "environment.surface_normal=[1e308,1e308,0]"}));
  const auto b =
      simulate(load_case(kFig4, {"simulate.duration_s=0.3", "environment.surface_normal=[1,1,0]"}));
  ASSERT_EQ(a.rows.size(), b.rows.size());
  EXPECT_TRUE(a.rows.back().contact);
  EXPECT_NEAR(a.rows.back().f_true.z(), b.rows.back().f_true.z(), 1e-9);
  for (const char* n : {"[0,0,0]", "[0.0,-0.0,0]"}) {
    const std::string msg = sim_error({std::string("environment.surface_normal=") + n});
    EXPECT_NE(msg.find("environment.surface_normal"), std::string::npos) << n << ": " << msg;
  }
}

TEST(Hardening, ADirectoryIsNotACase) {
  const fs::path d = fs::temp_directory_path() / fmt::format("vsfc_dir_case_{}", ::getpid());
  fs::create_directories(d);
  try {
    load_case(d.string());
    ADD_FAILURE() << "a directory was read as a case";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("is a directory"), std::string::npos) << e.what();
  }
  fs::remove_all(d);
  // A device that never ends is refused at the size bound, not read until memory runs out.
  try {
    load_case("/dev/zero");
    ADD_FAILURE() << "/dev/zero was read as a case";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("larger than 16 MiB"), std::string::npos) << e.what();
  }
}

TEST(Hardening, MessagesClipLongValues) {
  const std::string digits(300, '7');
  for (const std::string& set :
       {"simulate.duration_s=\"" + digits + "\"", "simulate." + digits + "=1",
        "simulate.duration_s=" + digits + "." + digits}) {
    try {
      load_case(kFig4, {set});
      ADD_FAILURE() << set;
    } catch (const InputError& e) {
      EXPECT_LT(std::string(e.what()).size(), 300u) << e.what();
      EXPECT_NE(std::string(e.what()).find("characters)"), std::string::npos) << e.what();
    }
  }
  // Bytes that are neither TOML nor UTF-8 text (found by libFuzzer: an uncaught parse error).
  for (const std::string& set : {std::string("simulate.mode=\xff\xfe"), std::string("a.b=\x01")}) {
    try {
      load_case(kFig4, {set});
      ADD_FAILURE() << set;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("--set"), std::string::npos) << e.what();
    }
  }
  EXPECT_EQ(format_number(-std::nan("")), "nan");
  EXPECT_EQ(clip_text("a\nb"), "a?b");
}

class OutputFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           fmt::format("vsfc_out_{}_{}", ::getpid(),
                       ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string p(const char* name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

TEST_F(OutputFiles, RegularFileIsReplacedAtomicallyAndKeepsItsMode) {
  std::ofstream(p("a.txt")) << "old";
  ::chmod(p("a.txt").c_str(), 0640);
  {
    OutputFile f(p("a.txt"));
    f.write("new");
    EXPECT_EQ(test::read_file(p("a.txt")), "old") << "the target changes only at commit";
    EXPECT_NE(f.writing_path(), p("a.txt"));
  }  // not committed: the temporary is removed, the old content stays
  EXPECT_EQ(test::read_file(p("a.txt")), "old");
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator()), 1);
  write_file_atomic(p("a.txt"), "new");
  EXPECT_EQ(test::read_file(p("a.txt")), "new");
  EXPECT_EQ(fs::status(p("a.txt")).permissions() & fs::perms::all,
            fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read);
}

TEST_F(OutputFiles, SymlinkIsFollowedNotReplaced) {
  std::ofstream(p("target.txt")) << "old";
  fs::create_symlink("target.txt", p("link.txt"));
  write_file_atomic(p("link.txt"), "new");
  EXPECT_TRUE(fs::is_symlink(fs::symlink_status(p("link.txt"))));
  EXPECT_EQ(test::read_file(p("target.txt")), "new");
  // A dangling link creates its target.
  fs::create_symlink("made.txt", p("dangling.txt"));
  write_file_atomic(p("dangling.txt"), "x");
  EXPECT_TRUE(fs::is_symlink(fs::symlink_status(p("dangling.txt"))));
  EXPECT_EQ(test::read_file(p("made.txt")), "x");
}

TEST_F(OutputFiles, DevicesAreWrittenInPlaceNeverReplaced) {
  write_file_atomic("/dev/null", "discarded");
  EXPECT_TRUE(fs::is_character_file("/dev/null"));
  try {
    write_file_atomic("/dev/full", "x");
    ADD_FAILURE() << "/dev/full accepted a write";
  } catch (const RuntimeFailure& e) {
    EXPECT_NE(std::string(e.what()).find("/dev/full"), std::string::npos);
  }
  EXPECT_TRUE(fs::is_character_file("/dev/full"));
}

TEST_F(OutputFiles, AFifoReaderGetsTheContent) {
  ASSERT_EQ(::mkfifo(p("fifo").c_str(), 0600), 0);
  std::string got;
  std::thread reader([&] { got = test::read_file(p("fifo")); });
  write_file_atomic(p("fifo"), "through the pipe\n");
  reader.join();
  EXPECT_EQ(got, "through the pipe\n");
  EXPECT_TRUE(fs::is_fifo(p("fifo")));
}

TEST_F(OutputFiles, APlantedLinkAtTheTemporaryNameIsNeverFollowed) {
  // Another local user may guess PATH.tmp.PID or PATH.partial in a shared folder.
  std::ofstream(p("victim.txt")) << "precious";
  fs::create_symlink(p("victim.txt"), p("out.csv") + fmt::format(".tmp.{}", ::getpid()));
  fs::create_symlink(p("victim.txt"), p("log.csv") + ".partial");
  write_file_atomic(p("out.csv"), "rows");
  {
    OutputFile log(p("log.csv"), "--log", OutputFile::Temp::Partial);
    log.write("row");
    log.commit();
  }
  EXPECT_EQ(test::read_file(p("victim.txt")), "precious");
  EXPECT_FALSE(fs::is_symlink(fs::symlink_status(p("out.csv"))));
  EXPECT_EQ(test::read_file(p("out.csv")), "rows");
  EXPECT_EQ(test::read_file(p("log.csv")), "row");
}

TEST_F(OutputFiles, AnOpenDescriptorIsWrittenThroughNotReopened) {
  // /dev/stdout redirected to a file is a regular file: renaming over it would lose the text,
  // reopening it would truncate what was printed before. Written through a duplicate instead.
  int fds[2];
  ASSERT_EQ(::pipe(fds), 0);
  write_file_atomic(fmt::format("/dev/fd/{}", fds[1]), "through the descriptor");
  ::close(fds[1]);
  char buf[64] = {};
  EXPECT_EQ(::read(fds[0], buf, sizeof buf - 1), 22);
  EXPECT_STREQ(buf, "through the descriptor");
  ::close(fds[0]);
  const int fd = ::open(p("redirected.txt").c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(::write(fd, "report\n", 7), 7);
  write_file_atomic(fmt::format("/proc/self/fd/{}", fd), "csv\n");
  ::close(fd);
  EXPECT_EQ(test::read_file(p("redirected.txt")), "report\ncsv\n");
}

TEST_F(OutputFiles, OutputsAreCheckedBeforeAnyWork) {
  auto refused = [&](const std::string& path, const std::string& needle) {
    try {
      check_output_path({"--summary", path});
      ADD_FAILURE() << path;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("--summary " + path + ": " + needle), std::string::npos)
          << e.what();
    }
  };
  refused(dir_.string(), "is a directory");
  refused(p("nodir/x.json"), "the folder");
  check_output_path({"--summary", p("fine.json")});
  check_output_path({"-o", "/dev/stdout"});
}

TEST_F(OutputFiles, DirectoryIsRefused) {
  try {
    write_file_atomic(dir_.string(), "x");
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("is a directory"), std::string::npos);
  }
}

TEST_F(OutputFiles, PartialSiblingSurvivesAnAbort) {
  {
    OutputFile f(p("run.csv"), "--log", OutputFile::Temp::Partial);
    EXPECT_EQ(f.writing_path(), p("run.csv") + ".partial");
    f.write("row\n");
    EXPECT_TRUE(f.sync());
  }
  EXPECT_EQ(test::read_file(p("run.csv") + ".partial"), "row\n");
  EXPECT_FALSE(fs::exists(p("run.csv")));
  // The next run under the same name does not erase that evidence.
  try {
    OutputFile again(p("run.csv"), "--log", OutputFile::Temp::Partial);
    ADD_FAILURE() << "a new run would have erased the interrupted run's rows";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("interrupted run"), std::string::npos) << e.what();
  }
  EXPECT_EQ(test::read_file(p("run.csv") + ".partial"), "row\n");
}

TEST_F(OutputFiles, AnOutputMayNotBeAnInputOrAnotherOutput) {
  std::ofstream(p("case.toml")) << "x";
  fs::create_symlink("case.toml", p("alias.toml"));
  auto refused = [&](const std::vector<NamedPath>& in, const std::vector<NamedPath>& out,
                     const std::string& needle) {
    try {
      check_distinct_paths(in, out);
      ADD_FAILURE() << "accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  refused({{"CASE", p("case.toml")}}, {{"-o", p("case.toml")}}, "same file as the input CASE");
  refused({{"CASE", p("case.toml")}}, {{"-o", p("alias.toml")}}, "refusing to overwrite");
  refused({{"CASE", p("case.toml")}}, {{"-o", dir_.string() + "/./case.toml"}}, "CASE");
  refused({}, {{"-o", p("new.csv")}, {"--summary", p("new.csv")}}, "two outputs");
  // Distinct files, and /dev/null twice, are fine.
  check_distinct_paths({{"CASE", p("case.toml")}}, {{"-o", p("a.csv")},
                                                    {"--summary", p("b.json")},
                                                    {"--report", "/dev/null"},
                                                    {"--plot", "/dev/null"},
                                                    {"--x", ""}});
}

}  // namespace
}  // namespace vsfc
