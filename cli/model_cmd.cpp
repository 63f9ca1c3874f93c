// `vsfc model ROBOT_OR_CASE --q ...`: kinematics and dynamics of a robot at one state.
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "commands.hpp"
#include "vsfc/dynamics/dynamics.hpp"
#include "vsfc/io/case.hpp"
#include "vsfc/model/builtin.hpp"
#include "vsfc/model/urdf.hpp"

namespace vsfc::cli {

namespace {

struct ModelOptions {
  std::string robot;
  std::string q, qd, qdd, wrench;
  std::string wrench_frame = "base";
  std::string base_link, tip_link;
  std::vector<std::string> locks;  ///< NAME=VALUE
  bool no_friction = false, no_rotor = false, json = false;
  std::vector<std::string> sets;
};

/// Parses "a,b,c" into exactly n finite numbers; names the option on error.
VecN parse_vector(const std::string& text, int n, const char* option, const char* unit) {
  std::vector<double> v;
  size_t start = 0;
  while (start <= text.size()) {
    const size_t comma = text.find(',', start);
    const std::string item =
        text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    char* end = nullptr;
    const double x = std::strtod(item.c_str(), &end);
    if (item.empty() || end == item.c_str() || *end != '\0')
      throw InputError(
          fmt::format("{}: entry {} '{}' is not a number ({})", option, v.size() + 1, item, unit));
    if (!std::isfinite(x))
      throw InputError(
          fmt::format("{}: entry {} = {} is not finite ({})", option, v.size() + 1, item, unit));
    v.push_back(x);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  if (static_cast<int>(v.size()) != n)
    throw InputError(fmt::format("{} has {} entries; expected {} ({}, comma-separated)", option,
                                 v.size(), n, unit));
  VecN out(n);
  for (int i = 0; i < n; ++i) out[i] = v[static_cast<size_t>(i)];
  return out;
}

Case resolve_case(const ModelOptions& o) {
  const std::filesystem::path p(o.robot);
  if (!o.locks.empty() && p.extension() != ".urdf")
    throw InputError(
        fmt::format("--lock is only used with a .urdf (got '{}'); a case file locks joints with "
                    "[[robot.locked_joints]] name = ..., value = ...",
                    clip_text(o.robot, 80)));
  const auto names = builtin_names();
  if (std::find(names.begin(), names.end(), o.robot) != names.end())
    return builtin_case(o.robot, o.sets);
  if (p.extension() == ".urdf") {
    UrdfOptions u;
    u.base_link = o.base_link;
    u.tip_link = o.tip_link;
    u.tip_option = "--tip-link";
    u.lock_option = "--lock NAME=VALUE";
    for (const std::string& l : o.locks) {
      const size_t eq = l.find('=');
      const std::string value = eq == std::string::npos ? "" : l.substr(eq + 1);
      char* end = nullptr;
      const double v = std::strtod(value.c_str(), &end);
      if (eq == std::string::npos || eq == 0 || value.empty() || *end != '\0' || !std::isfinite(v))
        throw InputError(fmt::format(
            "--lock {}: expected NAME=VALUE with a finite number (rad, or m for a prismatic joint)",
            clip_text(l, 80)));
      u.locked.push_back({.name = l.substr(0, eq),
                          .value = v,
                          .name_label = "--lock " + clip_text(l, 80) + ": name",
                          .value_label = "--lock " + clip_text(l, 80) + ": value"});
    }
    // Read here first, so that a URDF error names the file and the flags, not case keys.
    (void)load_urdf(std::filesystem::absolute(p).string(), u);
    if (!o.locks.empty()) {
      // --set cannot add entries to an array of tables, so the locks go in as a case text.
      std::string text =
          fmt::format("[robot]\nmodel = \"urdf\"\nurdf = {}\nbase_link = {}\ntip_link = {}\n",
                      schema::toml_string(std::filesystem::absolute(p)),
                      schema::toml_string(o.base_link), schema::toml_string(o.tip_link));
      for (const LockedJoint& l : u.locked)
        text += fmt::format("[[robot.locked_joints]]\nname = {}\nvalue = {}\n",
                            schema::toml_string(l.name), schema::toml_number(l.value));
      return load_case_text(text, "(vsfc model flags)", o.sets);
    }
    std::vector<std::string> sets = {
        "robot.model=urdf", "robot.urdf=" + schema::toml_string(std::filesystem::absolute(p)),
        "robot.base_link=" + schema::toml_string(o.base_link),
        "robot.tip_link=" + schema::toml_string(o.tip_link)};
    sets.insert(sets.end(), o.sets.begin(), o.sets.end());
    return builtin_case("urdf", sets);
  }
  if (p.extension() == ".toml") return load_case(o.robot, o.sets);
  throw InputError(fmt::format(
      "unknown robot '{}': give a built-in robot ({}), a case file (.toml) or a URDF (.urdf)",
      o.robot, fmt::join(names, ", ")));
}

template <class M>
nlohmann::json rows(const M& m) {
  nlohmann::json j = nlohmann::json::array();
  for (int r = 0; r < m.rows(); ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (int c = 0; c < m.cols(); ++c) row.push_back(m(r, c));
    j.push_back(row);
  }
  return j;
}

template <class V>
nlohmann::json vec(const V& v) {
  nlohmann::json j = nlohmann::json::array();
  for (int i = 0; i < v.size(); ++i) j.push_back(v[i]);
  return j;
}

/// One number of the text output: fixed point, or scientific where fixed would be 300 digits.
std::string cell(double v) {
  if (v != 0 && (std::abs(v) >= 1e7 || std::abs(v) < 1e-6)) return fmt::format(" {:>11.4e}", v);
  return fmt::format(" {:>11.6f}", v);
}

template <class M>
std::string text_matrix(const M& m) {
  std::string s;
  for (int r = 0; r < m.rows(); ++r) {
    s += "   ";
    for (int c = 0; c < m.cols(); ++c) s += cell(m(r, c));
    s += "\n";
  }
  return s;
}

template <class V>
std::string text_vector(const V& v) {
  std::string s;
  for (int i = 0; i < v.size(); ++i) s += cell(v[i]);
  return s;
}

int run_model(const ModelOptions& o) {
  const Case cs = resolve_case(o);
  const RobotModel model(robot_description(cs));
  RobotData data(model);
  const int n = model.dof();
  VecN q;
  if (n == 6 && (o.q == "qz" || o.q == "qr" || o.q == "qs" || o.q == "qn"))
    q = puma_pose(o.q);
  else
    q = parse_vector(o.q, n, "--q", "rad");
  const VecN qd = o.qd.empty() ? VecN(VecN::Zero(n)) : parse_vector(o.qd, n, "--qd", "rad/s");
  const VecN qdd = o.qdd.empty() ? VecN(VecN::Zero(n)) : parse_vector(o.qdd, n, "--qdd", "rad/s^2");
  const Vec6 w =
      o.wrench.empty() ? Vec6(Vec6::Zero()) : Vec6(parse_vector(o.wrench, 6, "--wrench", "N, N m"));
  const Frame wf = o.wrench_frame == "tool" ? Frame::kTool : Frame::kBase;
  DynamicsOptions opt;
  opt.friction = !o.no_friction;
  opt.rotor_inertia = !o.no_rotor;

  const Mat6N J = jacobian(model, data, q, Frame::kBase);
  const Eigen::Matrix4d T = data.T_tool.matrix();
  const MatN D = crba(model, data, q, opt);
  const VecN G = gravity(model, data, q);
  const VecN Cqd = coriolis_matrix(model, data, q, qd) * qd;
  const VecN F = friction(model, data, qd, opt);
  const VecN tau = rnea(model, data, q, qd, qdd, opt, w, wf);
  // Finite inputs can still overflow (q' = 1e308 squares to inf): refuse rather than print nan.
  const std::pair<const char*, bool> finite[] = {{"the Jacobian", J.allFinite()},
                                                 {"D(q)", D.allFinite()},
                                                 {"G(q)", G.allFinite()},
                                                 {"C(q,q') q' (--qd)", Cqd.allFinite()},
                                                 {"the friction torque (--qd)", F.allFinite()},
                                                 {"tau (--qd, --qdd, --wrench)", tau.allFinite()}};
  for (const auto& [what, ok] : finite)
    if (!ok)
      throw InputError(fmt::format(
          "{} is not finite: the inputs overflow the dynamics (allowed: --q, --qd, --qdd and "
          "--wrench small enough that every torque is a finite number)",
          what));
  const auto& desc = model.description();
  if (desc.estimated)
    fmt::print(stderr, "vsfc: note: robot '{}' uses ESTIMATED dynamic parameters ({})\n", desc.name,
               desc.source);

  if (o.json) {
    nlohmann::json j;
    j["fk"] = rows(T);
    j["jacobian"] = rows(J);
    j["inertia"] = rows(D);
    j["gravity"] = vec(G);
    j["coriolis"] = vec(Cqd);
    j["friction"] = vec(F);
    j["tau"] = vec(tau);
    fmt::print("{}\n", j.dump());
    return 0;
  }
  fmt::print("robot {} ({} joints){}\n  source: {}\n", desc.name, n,
             desc.estimated ? ", ESTIMATED dynamics" : "", desc.source);
  fmt::print("rotor inertia {}, friction {}, wrench in {} frame\n",
             opt.rotor_inertia ? "on" : "off", opt.friction ? "on" : "off", o.wrench_frame);
  fmt::print("q     [rad]    {}\nq'    [rad/s]  {}\nq''   [rad/s^2]{}\n", text_vector(q),
             text_vector(qd), text_vector(qdd));
  fmt::print("wrench on environment [N, N m]{}\n\n", text_vector(w));
  fmt::print("tool frame in base frame (rotation; position in m):\n{}\n", text_matrix(T));
  fmt::print("Jacobian, base frame, tool point (rows vx vy vz in m/rad, wx wy wz in rad/rad):\n{}",
             text_matrix(J));
  if (n == 6)
    fmt::print("    |det J| = {:.6g} (m^3; 0 at a singularity)\n", std::abs(J.determinant()));
  fmt::print("\ninertia D(q) [kg m^2]:\n{}\n", text_matrix(D));
  fmt::print("gravity G(q)            [N m]{}\n", text_vector(G));
  fmt::print("Coriolis C(q,q') q'     [N m]{}\n", text_vector(Cqd));
  fmt::print("friction torque         [N m]{}\n", text_vector(F));
  fmt::print("inverse dynamics tau    [N m]{}\n", text_vector(tau));
  return 0;
}

}  // namespace

void setup_model(CLI::App& app, Runner& run) {
  auto o = std::make_shared<ModelOptions>();
  CLI::App* m = app.add_subcommand(
      "model", "Kinematics and dynamics of a robot at one state (fk, Jacobian, D, G, C q', tau)");
  m->add_option("ROBOT_OR_CASE", o->robot,
                "Built-in robot (puma560, puma260), a case file (.toml) or a URDF (.urdf)")
      ->required();
  m->add_option("--q", o->q, "Joint angles, rad, comma-separated (or qz, qr, qs, qn)")->required();
  m->add_option("--qd", o->qd, "Joint velocities, rad/s (default 0)");
  m->add_option("--qdd", o->qdd, "Joint accelerations, rad/s^2 (default 0)");
  m->add_option("--wrench", o->wrench,
                "Wrench the tool exerts on the environment FX,FY,FZ,MX,MY,MZ (N, N m), about the "
                "tool point");
  m->add_option("--wrench-frame", o->wrench_frame, "Axes of --wrench")
      ->check(CLI::IsMember({"base", "tool"}));
  m->add_option("--base-link", o->base_link, "URDF base link (with a .urdf)");
  m->add_option("--tip-link", o->tip_link, "URDF tip link (with a .urdf)");
  m->add_option("--lock", o->locks,
                "URDF joint held at a position, NAME=VALUE (rad, or m if prismatic); repeatable "
                "(with a .urdf)");
  m->add_flag("--no-friction", o->no_friction, "Leave joint friction out");
  m->add_flag("--no-rotor", o->no_rotor, "Leave rotor inertia out");
  m->add_flag("--json", o->json,
              "One JSON object: fk, jacobian, inertia, gravity, coriolis, friction, tau");
  add_set_option(*m, o->sets);
  m->callback([&run, o] { run = [o] { return run_model(*o); }; });
}

}  // namespace vsfc::cli
