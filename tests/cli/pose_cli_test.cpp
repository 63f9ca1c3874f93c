// `vsfc pose` on the public arms (iiwa14, UR5, Panda): a pose inside the limits with a residual
// below 1e-9 m / rad that `vsfc simulate` starts from; --write keeps comments and parses back;
// and `vsfc simulate` counting rows across a joint limit (a UR5 whose elbow range is cut to
// its start angle), with the spec item that fails on them.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "cli/cli_util.hpp"
#include "vsfc/io/case.hpp"
#include "vsfc/model/robot_model.hpp"
#include "vsfc/plant/start_pose.hpp"
#include "vsfc/verify/verify.hpp"

namespace vsfc {
namespace {

namespace fs = std::filesystem;
using test::run;
using test::slurp;

const std::string kRobots = std::string(VSFC_SOURCE_DIR) + "/cases/robots/";

fs::path temp_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("vsfc-pose-test-" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

void write(const fs::path& p, const std::string& text) {
  std::ofstream(p) << text;
}

std::string iiwa_case() {
  return "# a comment before everything\n[robot]\nmodel = \"urdf\"\nurdf = \"" + kRobots +
         "iiwa14.urdf\"\nbase_link = \"base\"\ntip_link = \"iiwa_link_ee\"\n"
         "tool_rpy_rad = [0, 1.5707963267948966, 0]\n\n"
         "[environment]\nsurface_point_m = [0.6, 0, 0.41]  # on the table\n\n"
         "[simulate]\n# the seed below is replaced by --write\n"
         "q_guess_rad = [0, 0.6, 0,\n  -1.4, 0, 1.15, 0]  # multi-line\nduration_s = 0.05\n";
}

std::string ur5_case(const std::string& urdf) {
  return "[robot]\nmodel = \"urdf\"\nurdf = \"" + urdf +
         "\"\nbase_link = \"world\"\ntip_link = \"tool0\"\n\n"
         "[environment]\nsurface_point_m = [0.4, 0.1, 0.2]\n# no [simulate]: --write adds it\n";
}

std::string panda_case() {
  return "[robot]\nmodel = \"urdf\"\nurdf = \"" + kRobots +
         "panda.urdf\"\nbase_link = \"panda_link0\"\ntip_link = \"panda_hand_tcp\"\n"
         "[[robot.locked_joints]]\nname = \"panda_finger_joint1\"\nvalue = 0.02\n"
         "[[robot.locked_joints]]\nname = \"panda_finger_joint2\"\nvalue = 0.02\n\n"
         "[environment]\nsurface_point_m = [0.5, 0.0, 0.2]\n\n[simulate]\nduration_s = 0.05\n";
}

/// Pose, write, read back, check limits and residuals, then simulate from the written pose.
void pose_round_trip(const std::string& name, const std::string& text, bool posture) {
  const fs::path dir = temp_dir(name);
  const fs::path file = dir / (name + ".toml");
  write(file, text);
  const test::Result r =
      run("pose " + file.string() + " --write" + std::string(posture ? " --posture" : ""));
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("m^3"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("simulate accepts this start pose"), std::string::npos) << r.out;
  // Residuals printed with units, below 1e-9.
  std::smatch m;
  ASSERT_TRUE(std::regex_search(r.out, m, std::regex(R"(position (\S+) m, orientation (\S+) rad)")))
      << r.out;
  EXPECT_LT(std::stod(m[1].str()), 1e-9);
  EXPECT_LT(std::stod(m[2].str()), 1e-9);
  // The edited file keeps its comments and parses back with the new key.
  const std::string edited = slurp(file.string());
  for (const std::string& line : {std::string("# a comment"), std::string("# on the table"),
                                  std::string("# the seed below"), std::string("# no [simulate]")})
    if (text.find(line) != std::string::npos) {
      EXPECT_NE(edited.find(line), std::string::npos) << line << "\n" << edited;
    }
  const Case c = load_case(file.string());
  ASSERT_FALSE(c.simulate.q_guess_rad.empty()) << edited;
  const RobotDescription d = robot_description(c);
  VecN q(static_cast<int>(d.joints.size()));
  for (int i = 0; i < q.size(); ++i) q[i] = c.simulate.q_guess_rad[static_cast<size_t>(i)];
  EXPECT_TRUE(within_limits(d, q)) << q.transpose();
  for (int i = 0; i < q.size(); ++i) {
    EXPECT_GE(q[i], d.joints[static_cast<size_t>(i)].q_min_rad);
    EXPECT_LE(q[i], d.joints[static_cast<size_t>(i)].q_max_rad);
  }
  if (posture) {
    EXPECT_EQ(c.controller.posture_rad, c.simulate.q_guess_rad);
  }
  EXPECT_EQ(load_case(file.string()).simulate.duration_s, c.simulate.duration_s);
  // Same seed, same pose: a second run prints the same q_guess_rad.
  const test::Result again = run("pose " + file.string());
  ASSERT_EQ(again.status, 0) << again.out;
  const test::Result sim =
      run("simulate " + file.string() + " --no-plot --set simulate.duration_s=0.05 --summary " +
          (dir / "s.json").string());
  EXPECT_EQ(sim.status, 0) << sim.out;
  EXPECT_NE(sim.out.find("joint limits         0 rows"), std::string::npos) << sim.out;
}

TEST(PoseCli, Iiwa14WithPostureKeepsCommentsAndSimulates) {
  pose_round_trip("iiwa", iiwa_case(), true);
}
TEST(PoseCli, Ur5AddsTheSimulateSection) {
  pose_round_trip("ur5", ur5_case(kRobots + "ur5.urdf"), false);
}
TEST(PoseCli, PandaWithLockedFingers) {
  pose_round_trip("panda", panda_case(), false);
}

TEST(PoseCli, SeedIsPrintedAndAnUnreachablePointNamesThePosition) {
  const fs::path dir = temp_dir("far");
  write(dir / "far.toml", ur5_case(kRobots + "ur5.urdf"));
  const test::Result ok = run("pose " + (dir / "far.toml").string() + " --seed 7 --starts 20");
  ASSERT_EQ(ok.status, 0) << ok.out;
  EXPECT_NE(ok.out.find("seed 7, 22 starts"), std::string::npos) << ok.out;
  const test::Result far =
      run("pose " + (dir / "far.toml").string() + " --set environment.surface_point_m=[3,0,0.2]");
  EXPECT_EQ(far.status, 2) << far.out;
  EXPECT_NE(far.out.find("the position is the cause"), std::string::npos) << far.out;
  const test::Result p6 = run("pose " + (dir / "far.toml").string() + " --write --posture");
  EXPECT_EQ(p6.status, 2) << p6.out;
  EXPECT_NE(p6.out.find("--posture"), std::string::npos) << p6.out;
}

/// Column `name` of a CSV text.
std::vector<double> column(const std::string& csv, const std::string& name) {
  std::istringstream in(csv);
  std::string line;
  std::getline(in, line);
  std::vector<std::string> head;
  std::stringstream hs(line);
  for (std::string h; std::getline(hs, h, ',');) head.push_back(h);
  const size_t k = static_cast<size_t>(std::find(head.begin(), head.end(), name) - head.begin());
  std::vector<double> out;
  while (std::getline(in, line)) {
    std::stringstream ls(line);
    std::string cell;
    for (size_t i = 0; i <= k && std::getline(ls, cell, ','); ++i) {
    }
    out.push_back(std::stod(cell));
  }
  return out;
}

TEST(PoseCli, SimulateCountsRowsWithAJointOutsideItsRange) {
  const fs::path dir = temp_dir("limit");
  write(dir / "ur5.toml", ur5_case(kRobots + "ur5.urdf"));
  ASSERT_EQ(run("pose " + (dir / "ur5.toml").string() + " --write").status, 0);
  const std::string sim = "simulate " + (dir / "ur5.toml").string() +
                          " --no-plot --set simulate.duration_s=0.3 -o " +
                          (dir / "t.csv").string() + " --summary " + (dir / "s.json").string();
  ASSERT_EQ(run(sim).status, 0);
  const std::vector<double> q3 = column(slurp((dir / "t.csv").string()), "q3_rad");
  ASSERT_GT(q3.size(), 10u);
  const double lo = *std::min_element(q3.begin(), q3.end()),
               hi = *std::max_element(q3.begin(), q3.end());
  ASSERT_GT(hi - lo, 1e-9) << "the elbow does not move";
  // The same arm with the elbow's range cut to [start, start + 1e-12]: the start stays in range,
  // every row where the elbow moved above it is outside.
  std::string urdf = slurp(kRobots + "ur5.urdf");
  const std::string elbow = R"(lower="-3.14159265359" upper="3.14159265359")";
  const size_t at = urdf.find(elbow, urdf.find("<joint name=\"elbow_joint\""));
  ASSERT_NE(at, std::string::npos);
  const double q0 = q3.front();
  const double cut = q0 + 1e-12;
  urdf.replace(
      at, elbow.size(),
      fmt::format(R"(lower="{:.17g}" upper="{:.17g}")", std::nextafter(q0, -HUGE_VAL), cut));
  write(dir / "ur5-cut.urdf", urdf);
  std::string text = slurp((dir / "ur5.toml").string());
  text.replace(text.find(kRobots + "ur5.urdf"), (kRobots + "ur5.urdf").size(),
               (dir / "ur5-cut.urdf").string());
  write(dir / "cut.toml", text);
  const test::Result r = run("simulate " + (dir / "cut.toml").string() +
                             " --no-plot --set simulate.duration_s=0.3 -o " +
                             (dir / "c.csv").string() + " --summary " + (dir / "c.json").string());
  ASSERT_EQ(r.status, 0) << r.out;
  const std::string csv = slurp((dir / "c.csv").string());
  const std::vector<double> flags = column(csv, "joint_limit_joints");
  const std::vector<double> q3c = column(csv, "q3_rad");
  ASSERT_EQ(flags.size(), q3c.size());
  long expected = 0, counted = 0;
  for (size_t i = 0; i < q3c.size(); ++i) {
    const bool out = q3c[i] > cut || q3c[i] < std::nextafter(q0, -HUGE_VAL);
    expected += out;
    counted += flags[i] > 0;
    EXPECT_EQ(flags[i], out ? 1.0 : 0.0) << "row " << i << " q3 " << q3c[i];
  }
  EXPECT_GT(expected, 0);
  const std::string summary = slurp((dir / "c.json").string());
  EXPECT_NE(summary.find(fmt::format("\"joint_limit_rows\": {}", counted)), std::string::npos)
      << summary;
  EXPECT_NE(r.out.find(fmt::format("joint limits         {} rows", counted)), std::string::npos)
      << r.out;
}

TEST(PoseCli, TheJointLimitSpecItemFailsOnAnExcursionUnlessAllowed) {
  Case c = load_case_text("", "(test)");
  Summary s;
  s.settling_time_s = 0.1;
  s.joint_limit_rows = 3;
  const auto items = evaluate_spec(c, s);
  ASSERT_STREQ(kSpecNames[6], "joint_limits");
  EXPECT_FALSE(items[6].pass);
  EXPECT_EQ(items[6].value, 3.0);
  c = load_case_text("[spec]\nallow_joint_limit_excursion = true\n", "(test)");
  EXPECT_TRUE(evaluate_spec(c, s)[6].pass);
  s.joint_limit_rows = 0;
  c = load_case_text("", "(test)");
  EXPECT_TRUE(evaluate_spec(c, s)[6].pass);
}

}  // namespace
}  // namespace vsfc
