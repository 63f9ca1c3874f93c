// Case files: parsing, errors that name file/line/key/value/range, --set overrides, the
// `case show` round trip, and the documentation of every key.
#include "vsfc/io/case.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>

#include "vsfc/dynamics/dynamics.hpp"
#include "vsfc/io/flags.hpp"
#include "vsfc/model/builtin.hpp"

namespace vsfc {
namespace {

namespace fs = std::filesystem;

class CaseFile : public ::testing::Test {
 protected:
  std::string write(const std::string& text, const std::string& name = "case.toml") {
    dir_ = fs::temp_directory_path() /
           ("vsfc_case_" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::create_directories(dir_);
    const fs::path p = dir_ / name;
    std::ofstream(p) << text;
    return p.string();
  }
  void TearDown() override { fs::remove_all(dir_); }

  static std::string error_of(const std::string& path, const std::vector<std::string>& sets = {}) {
    try {
      load_case(path, sets);
    } catch (const InputError& e) {
      return e.what();
    }
    return "";
  }
  fs::path dir_;
};

TEST_F(CaseFile, DefaultsAreTheBarePuma560) {
  const Case c = load_case(write(""));
  EXPECT_EQ(c.robot.model, "puma560");
  const RobotModel m(robot_description(c));
  EXPECT_EQ(m.name(), "puma560");
}

TEST_F(CaseFile, MisspeltKeyNamesFileLineAndNearestKey) {
  const std::string p = write("[robot]\nmodel = \"puma560\"\n\ngravty_m_s2 = [0, 0, -9.81]\n");
  const std::string e = error_of(p);
  EXPECT_NE(e.find(p + ":4"), std::string::npos) << e;
  EXPECT_NE(e.find("robot.gravty_m_s2"), std::string::npos) << e;
  EXPECT_NE(e.find("did you mean 'robot.gravity_m_s2'"), std::string::npos) << e;
}

TEST_F(CaseFile, UnknownSectionSuggestsNearest) {
  const std::string e = error_of(write("[robt]\nmodel = \"puma560\"\n"));
  EXPECT_NE(e.find("unknown key 'robt'"), std::string::npos) << e;
  EXPECT_NE(e.find("'robot'"), std::string::npos) << e;
}

TEST_F(CaseFile, OutOfRangeNamesKeyValueAndRange) {
  const std::string p =
      write("[robot]\nmodel = \"dh\"\n[[robot.joint]]\na_m = 0.5\n[[robot.joint]]\nmass_kg = -2\n");
  const std::string e = error_of(p);
  EXPECT_NE(e.find(p + ":6"), std::string::npos) << e;
  EXPECT_NE(e.find("robot.joint[2].mass_kg = -2.0"), std::string::npos) << e;
  EXPECT_NE(e.find("[0.0, inf)"), std::string::npos) << e;
  EXPECT_NE(e.find("kg"), std::string::npos) << e;
}

TEST_F(CaseFile, NanAndWrongTypesAreRejected) {
  EXPECT_NE(error_of(write("[robot]\ngravity_m_s2 = [0, 0, nan]\n")).find("nan is not allowed"),
            std::string::npos);
  EXPECT_NE(error_of(write("[robot]\nmodel = 3\n")).find("must be a string"), std::string::npos);
  EXPECT_NE(error_of(write("[robot]\nmodel = \"kuka\"\n")).find("allowed: puma560, puma260"),
            std::string::npos);
  EXPECT_NE(error_of(write("[robot]\ngravity_m_s2 = [0, 0]\n")).find("must have 3 entries"),
            std::string::npos);
  EXPECT_NE(error_of(write("[robot\n")).find("malformed TOML"), std::string::npos);
  EXPECT_NE(error_of((dir_ / "missing.toml").string()).find("cannot open"), std::string::npos);
}

TEST_F(CaseFile, InconsistentKeysAreNamed) {
  const std::string e = error_of(write("[robot]\nmodel = \"puma560\"\n[[robot.joint]]\na_m = 1\n"));
  EXPECT_NE(e.find("robot.joint is only used with robot.model = \"dh\""), std::string::npos) << e;
  const std::string e2 = error_of(write("[robot]\nmodel = \"puma560\"\ntau_max_N_m = [1, 2]\n"));
  EXPECT_NE(e2.find("robot.tau_max_N_m has 2 entries; the robot has 6 joints"), std::string::npos)
      << e2;
  EXPECT_NE(e2.find(":3"), std::string::npos) << e2;
}

TEST_F(CaseFile, SetOverridesAndReportsItsOrigin) {
  const std::string p = write("[robot]\nmodel = \"puma560\"\n");
  const Case c = load_case(p, {"robot.gravity_m_s2=[0, 0, -9.80665]", "robot.model=puma260"});
  EXPECT_DOUBLE_EQ(c.robot.gravity_m_s2.z(), -9.80665);
  EXPECT_EQ(c.robot.model, "puma260");
  EXPECT_EQ(c.where("robot.model"), "--set");
  EXPECT_EQ(c.where("robot.gravity_m_s2"), "--set");
  EXPECT_NE(error_of(p, {"robot.tool_xyz_m=[0,0,inf]"}).find("--set: robot.tool_xyz_m[3]"),
            std::string::npos);
  EXPECT_NE(error_of(p, {"robot.modl=dh"}).find("--set: unknown key 'robot.modl'"),
            std::string::npos);
  EXPECT_NE(error_of(p, {"nokey"}).find("expected section.key=value"), std::string::npos);
}

TEST_F(CaseFile, SetIndexesArraysOfTablesFromOne) {
  const std::string p = write(
      "[robot]\nmodel = \"dh\"\n[[robot.joint]]\na_m = 0.5\nmass_kg = 1\ncom_m = [-0.25, 0, 0]\n");
  const Case c = load_case(p, {"robot.joint[1].mass_kg=3"});
  EXPECT_DOUBLE_EQ(c.robot.joint[0].mass_kg, 3.0);
  EXPECT_NE(error_of(p, {"robot.joint[2].mass_kg=3"}).find("has no entry 2"), std::string::npos);
}

TEST_F(CaseFile, ShowRoundTripsEveryCase) {
  std::vector<std::string> paths = {
      write("[robot]\nmodel = \"dh\"\ndh_convention = \"modified\"\n"
            "tau_max_N_m = [10, inf]\n"
            "[[robot.joint]]\nalpha_rad = 1.5707963267948966\nmass_kg = 2.5\n"
            "inertia_kg_m2 = [0.1, 0.2, 0.25, 0.01, 0, 0]\n"
            "[[robot.joint]]\na_m = 0.3\noffset_rad = 0.1\nq_min_rad = -1\nq_max_rad = 1\n"
            "mass_kg = 0.1\ncom_m = [0.1, 0.0, 1e-3]\n",
            "dh.toml")};
  for (const auto& e : fs::directory_iterator(std::string(VSFC_SOURCE_DIR) + "/cases"))
    if (e.path().extension() == ".toml") paths.push_back(e.path().string());
  for (const auto& p : paths) {
    const Case c = load_case(p);
    const std::string shown = dump_case(c);
    const std::string again = dump_case(load_case(write(shown, "shown.toml")));
    // Same text after a round trip, apart from the "read from" line.
    auto body = [](const std::string& s) { return s.substr(s.find("\n[")); };
    EXPECT_EQ(body(shown), body(again)) << p;
    // And the same robot.
    if (c.robot.model != "urdf") {
      const RobotModel a(robot_description(c)),
          b(robot_description(load_case(write(shown, "s.toml"))));
      RobotData da(a), db(b);
      const VecN q = VecN::Constant(a.dof(), 0.3);
      EXPECT_LT((crba(a, da, q) - crba(b, db, q)).norm(), 1e-15) << p;
    }
  }
}

TEST_F(CaseFile, UrdfPathIsRelativeToTheCase) {
  const std::string p = write(
      "[robot]\nmodel = \"urdf\"\nurdf = \"puma560.urdf\"\nbase_link = \"base_link\"\n"
      "tip_link = \"tool0\"\nrotor_inertia_kg_m2 = [0, 0, 0, 0, 0, 0]\n");
  fs::copy_file(std::string(VSFC_SOURCE_DIR) + "/tests/data/puma560.urdf", dir_ / "puma560.urdf");
  const RobotModel m(robot_description(load_case(p)));
  EXPECT_EQ(m.dof(), 6);
  const std::string e = error_of(write("[robot]\nmodel = \"urdf\"\nurdf = \"nope.urdf\"\n"));
  EXPECT_NE(e.find(":3: robot.urdf"), std::string::npos) << e;
  EXPECT_NE(e.find("cannot open"), std::string::npos) << e;
}

TEST(CaseDocs, EveryKeyIsDocumented) {
  std::ifstream in(std::string(VSFC_SOURCE_DIR) + "/docs/cases.md");
  ASSERT_TRUE(in) << "docs/cases.md is missing";
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string doc = ss.str();
  for (const auto& k : case_keys())
    EXPECT_NE(doc.find("`" + k.key + "`"), std::string::npos)
        << k.key << " is not in docs/cases.md";
}

TEST(Flags, ANumericFlagObeysTheRangeOfTheKeyItOverrides) {
  const schema::Num samples = case_key_range("verify.samples");
  EXPECT_EQ(samples.min, 1);
  EXPECT_EQ(samples.max, 1e7);
  EXPECT_EQ(flag_integer("--samples", "64", "verify.samples"), 64);
  auto message = [](const std::function<void()>& f) -> std::string {
    try {
      f();
    } catch (const InputError& e) {
      return e.what();
    }
    return "(accepted)";
  };
  EXPECT_EQ(message([] { flag_integer("--samples", "-1", "verify.samples"); }),
            "--samples -1: out of range (allowed: whole numbers in [1, 10000000], the range of "
            "verify.samples)");
  for (const char* bad : {"", "1.5", "12x", " 3", "0x10", "99999999999999999999"})
    EXPECT_NE(message([&] { flag_integer("--samples", bad, "verify.samples"); }), "(accepted)")
        << "'" << bad << "'";
  EXPECT_EQ(flag_number("--max-time", "2.5", "optimize.max_time_s"), 2.5);
  for (const char* bad : {"-1", "nan", "inf", "1s"})
    EXPECT_NE(message([&] { flag_number("--max-time", bad, "optimize.max_time_s"); }), "(accepted)")
        << bad;
  EXPECT_THROW(case_key_range("verify.method"), std::logic_error) << "not a number key";
  long k = 0, n = 0;
  parse_shard("2/8", 100, k, n);
  EXPECT_EQ(k, 2);
  EXPECT_EQ(n, 8);
  for (const char* bad :
       {"1/2/3", "1/0", "0/2", "3/2", "a/b", "1/2x", "2", "/2", "1/", "-1/2", "1/101"})
    EXPECT_NE(message([&] { parse_shard(bad, 100, k, n); }), "(accepted)") << bad;
}

}  // namespace
}  // namespace vsfc
