// `vsfc pose CASE`: a start pose within the joint limits, far from singularities and limits
// (find_start_pose, plant/start_pose.hpp), printed and with --write stored in the case file.
#include <fmt/format.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <regex>

#include "commands.hpp"
#include "vsfc/io/case.hpp"
#include "vsfc/io/flags.hpp"
#include "vsfc/plant/start_pose.hpp"
#include "vsfc/sim/simulator.hpp"
#include "vsfc/util/input.hpp"
#include "vsfc/util/output.hpp"

namespace vsfc::cli {

namespace {

struct PoseOptions {
  std::string file;
  std::vector<std::string> sets;
  std::string near;
  FlagText seed, starts, margin;
  bool write = false, posture = false;
};

VecN parse_joints(const std::string& text, int n, const char* option) {
  std::vector<double> v;
  size_t start = 0;
  while (true) {
    const size_t comma = text.find(',', start);
    const std::string item = text.substr(start, comma == std::string::npos ? comma : comma - start);
    char* end = nullptr;
    const double x = std::strtod(item.c_str(), &end);
    if (item.empty() || *end != '\0' || !std::isfinite(x))
      throw InputError(fmt::format("{}: entry {} '{}' is not a finite number (rad)", option,
                                   v.size() + 1, clip_text(item)));
    v.push_back(x);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  if (static_cast<int>(v.size()) != n)
    throw InputError(fmt::format(
        "{} has {} entries; the robot has {} joints (rad, comma-separated)", option, v.size(), n));
  VecN q(n);
  for (int i = 0; i < n; ++i) q[i] = v[static_cast<size_t>(i)];
  return q;
}

long whole_flag(const FlagText& f, const char* name, long dflt, long lo, long hi) {
  if (!f.given) return dflt;
  char* end = nullptr;
  const long v = std::strtol(f.text.c_str(), &end, 10);
  if (f.text.empty() || *end != '\0' || v < lo || v > hi)
    throw InputError(
        fmt::format("{} {}: expected a whole number in [{}, {}]", name, clip_text(f.text), lo, hi));
  return v;
}

std::string toml_array(const VecN& q) {
  std::string s = "[";
  for (int i = 0; i < q.size(); ++i) s += (i ? ", " : "") + schema::toml_number(q[i]);
  return s + "]";
}

/// Sets `key = value` in table [section] of a TOML text, keeping everything else (comments,
/// order, blank lines): the key's line (or lines, for a multi-line array) is replaced and a
/// trailing comment kept; a missing key goes after the section's last key; a missing section is
/// appended. A dotted `section.key = ...` at the top level is replaced in place too.
std::string set_toml_key(const std::string& text, const std::string& section,
                         const std::string& key, const std::string& value) {
  std::vector<std::string> lines;
  size_t start = 0;
  while (start < text.size()) {
    const size_t nl = text.find('\n', start);
    lines.push_back(text.substr(start, nl == std::string::npos ? nl : nl - start));
    if (nl == std::string::npos) break;
    start = nl + 1;
  }
  const std::regex header(R"(^\s*\[\s*([A-Za-z0-9_.\-]+)\s*\]\s*(#.*)?$)");
  const std::regex array_header(R"(^\s*\[\[)");
  const std::regex own(R"(^\s*)" + key + R"(\s*=)");
  const std::regex dotted(R"(^\s*)" + section + R"(\s*\.\s*)" + key + R"(\s*=)");
  std::string current;  // "" : the root table
  bool in_array_table = false;
  long section_line = -1, last_key = -1, hit = -1;
  for (size_t i = 0; i < lines.size() && hit < 0; ++i) {
    std::smatch m;
    if (std::regex_search(lines[i], array_header)) {
      current.clear(), in_array_table = true;
      continue;
    }
    if (std::regex_match(lines[i], m, header)) {
      current = m[1].str(), in_array_table = false;
      if (current == section) section_line = static_cast<long>(i), last_key = section_line;
      continue;
    }
    const bool root = current.empty() && !in_array_table;
    if (current == section && !in_array_table) {
      if (std::regex_search(lines[i], own)) hit = static_cast<long>(i);
      const size_t first = lines[i].find_first_not_of(" \t");
      if (first != std::string::npos && lines[i][first] != '#') last_key = static_cast<long>(i);
    } else if (root && std::regex_search(lines[i], dotted)) {
      hit = static_cast<long>(i);
    }
  }
  if (hit >= 0) {
    // The value runs from '=' to its end: a bracketed array may span lines (a '#' starts a
    // comment, whose brackets do not count); a scalar ends at a comment or the line's end.
    const size_t h = static_cast<size_t>(hit);
    const size_t eq = lines[h].find('=');
    const size_t v0 = lines[h].find_first_not_of(" \t", eq + 1);
    size_t end_line = h, end_col = std::string::npos;
    if (v0 != std::string::npos && lines[h][v0] == '[') {
      int depth = 0;
      for (size_t i = h; i < lines.size() && end_col == std::string::npos; ++i)
        for (size_t j = i == h ? v0 : 0; j < lines[i].size(); ++j) {
          const char ch = lines[i][j];
          if (ch == '#') break;
          if (ch == '[') ++depth;
          if (ch == ']' && --depth == 0) {
            end_line = i, end_col = j + 1;
            break;
          }
        }
    } else {
      end_col = std::min(lines[h].find('#', eq), lines[h].size());
    }
    if (end_col == std::string::npos)
      throw InputError(
          fmt::format("--write: cannot find the end of the value of {}.{} in the "
                      "case file (an unclosed array)",
                      section, key));
    std::string tail = lines[end_line].substr(std::min(end_col, lines[end_line].size()));
    const size_t hash = tail.find('#');
    tail = hash == std::string::npos ? "" : " " + tail.substr(hash);
    lines[h] = lines[h].substr(0, eq + 1) + " " + value + tail;
    lines.erase(lines.begin() + static_cast<long>(h) + 1,
                lines.begin() + static_cast<long>(end_line) + 1);
  } else if (section_line >= 0) {
    lines.insert(lines.begin() + last_key + 1, key + " = " + value);
  } else {
    if (!lines.empty() && !lines.back().empty()) lines.push_back("");
    lines.push_back("[" + section + "]");
    lines.push_back(key + " = " + value);
  }
  std::string out;
  for (size_t i = 0; i < lines.size(); ++i) out += lines[i] + (i + 1 < lines.size() ? "\n" : "");
  if (!text.empty() && text.back() == '\n') out += '\n';
  if (text.empty() || hit < 0) {
    if (out.empty() || out.back() != '\n') out += '\n';
  }
  return out;
}

int run_pose(const PoseOptions& o) {
  Case c = load_case(o.file, o.sets);
  const RobotDescription desc = plant_description(c);
  const RobotModel model(desc);
  RobotData data(model);
  const int n = model.dof();
  const PlantParams pp = plant_params(c);
  const Eigen::Vector3d p = pp.contact.surface_point_W_m;
  const Eigen::Matrix3d R = task_frame_from_normal(pp.contact.surface_normal_W);
  const VecN seed = start_seed(c, desc);
  PoseSearchOptions so;
  so.seed = static_cast<uint64_t>(whole_flag(o.seed, "--seed", 1, 0, 1L << 62));
  so.starts = static_cast<int>(whole_flag(o.starts, "--starts", so.starts, 0, 100000));
  if (o.margin.given) {
    char* end = nullptr;
    so.margin_rad = std::strtod(o.margin.text.c_str(), &end);
    if (o.margin.text.empty() || *end != '\0' || !(so.margin_rad > 0) || so.margin_rad > 3.2)
      throw InputError(
          fmt::format("--margin {}: expected a number in (0, 3.2] rad", clip_text(o.margin.text)));
  }
  if (!o.near.empty()) so.near = parse_joints(o.near, n, "--near");
  if (o.posture && n <= 6)
    throw InputError(fmt::format(
        "--posture: robot '{}' has {} joints; controller.posture_rad is the null-space target of "
        "an arm with more than 6",
        desc.name, n));
  if (o.posture && !o.write)
    throw InputError("--posture writes controller.posture_rad: give --write too");
  // Said before the search: --write replaces the file, which must be one its user may write
  // (the rename would otherwise replace a read-only file and take over its ownership).
  if (o.write && ::access(o.file.c_str(), W_OK) != 0)
    throw InputError(
        fmt::format("{}: --write: the case file is not writable by this user; "
                    "allowed: a case file you may write (or leave out --write)",
                    o.file));

  const PoseSearchResult r = find_start_pose(model, data, p, R, seed, so);
  fmt::print(
      "case {}: robot '{}' ({} joints); tool point on [{:.6g}, {:.6g}, {:.6g}] m, tool z "
      "along -normal [{:.6g}, {:.6g}, {:.6g}] (task frame x [{:.6g}, {:.6g}, {:.6g}], not "
      "rotated)\n",
      o.file, desc.name, n, p.x(), p.y(), p.z(), R(0, 2) + 0.0, R(1, 2) + 0.0, R(2, 2) + 0.0,
      R(0, 0) + 0.0, R(1, 0) + 0.0, R(2, 0) + 0.0);
  fmt::print(
      "  search: seed {}, {} starts, {} distinct in-range solutions; measure "
      "sqrt(det J J^T) x prod min(1, d_limit / {:g} rad){}\n",
      so.seed, r.starts_tried, r.distinct_solutions, so.margin_rad,
      so.near.size() == n
          ? fmt::format(", nearest to --near among >= {:g} x the best", so.near_share)
          : "");
  if (!r.solution.ok())
    throw InputError(fmt::format("{}: no start pose: {}", c.where("environment.surface_point_m"),
                                 pose_failure_text(desc, r.solution)));
  const VecN& q = r.solution.q;
  fmt::print("  {:>3}  {:<24} {:>12} {:>28} {:>14}\n", "#", "joint", "q (rad)", "range (rad)",
             "to limit (rad)");
  for (int i = 0; i < n; ++i) {
    const JointSpec& j = desc.joints[static_cast<size_t>(i)];
    const double dist = limit_distance(j, q[i]);
    fmt::print("  {:>3}  {:<24} {:>12.6f} {:>28} {:>14}\n", i + 1, clip_text(j.name, 24), q[i],
               fmt::format("[{:.4f}, {:.4f}]", j.q_min_rad, j.q_max_rad),
               std::isfinite(dist) ? fmt::format("{:.4f}", dist) : "unlimited");
  }
  fmt::print(
      "  manipulability       {:.6g} m^3 (sqrt(det J J^T)); limit factor {:.4f}; score "
      "{:.6g} m^3\n",
      r.score.manipulability_m3, r.score.limit_factor, r.score.score_m3);
  fmt::print("  residual             position {:.3g} m, orientation {:.3g} rad\n",
             r.solution.position_error_m, r.solution.orientation_error_rad);
  fmt::print("  simulate.q_guess_rad = {}\n", toml_array(q));
  // The pose must be one simulate accepts (the contact equilibrium's penetration and the
  // sensor's deflection move the goal a little; the singularity check).
  c.simulate.q_guess_rad.assign(q.data(), q.data() + n);
  if (o.posture) c.controller.posture_rad.assign(q.data(), q.data() + n);
  check_runnable(c);
  fmt::print("  simulate accepts this start pose\n");
  if (!o.write) return kExitOk;

  const std::string original = read_text_file(o.file, "CASE", kMaxCaseBytes);
  std::string text = set_toml_key(original, "simulate", "q_guess_rad", toml_array(q));
  if (o.posture) text = set_toml_key(text, "controller", "posture_rad", toml_array(q));
  // Read the edited text back before it replaces the case: from a sibling, so that paths
  // relative to the case's folder still resolve.
  const std::filesystem::path target(o.file);
  const std::string check = (target.parent_path() / ("." + target.filename().string() +
                                                     fmt::format(".pose.{}.toml", ::getpid())))
                                .string();
  write_file_atomic(check, text);
  try {
    const Case back = load_case(check, o.sets);
    std::filesystem::remove(check);
    if (back.simulate.q_guess_rad != c.simulate.q_guess_rad ||
        (o.posture && back.controller.posture_rad != c.controller.posture_rad))
      throw RuntimeFailure(fmt::format(
          "--write: the edited {} does not read back with the new key(s); the case is left as "
          "it was",
          o.file));
  } catch (...) {
    std::error_code ec;
    std::filesystem::remove(check, ec);
    throw;
  }
  write_file_atomic(o.file, text);
  fmt::print("  wrote simulate.q_guess_rad{} to {}\n",
             o.posture ? " and controller.posture_rad" : "", o.file);
  return kExitOk;
}

}  // namespace

void setup_pose(CLI::App& app, Runner& run) {
  auto o = std::make_shared<PoseOptions>();
  CLI::App* s = app.add_subcommand(
      "pose",
      "Find a start pose within the joint limits: tool point on environment.surface_point_m, "
      "tool z along the normal into the surface, largest manipulability x limit factor");
  s->add_option("CASE", o->file, "Case file (.toml)")->required();
  add_set_option(*s, o->sets);
  add_flag_text(*s, "--seed", o->seed, "Seed of the seeded starts (default 1)");
  add_flag_text(*s, "--starts", o->starts, "Number of seeded starts (default 96)");
  add_flag_text(*s, "--margin", o->margin,
                "Limit margin of the measure, rad (default 0.2): a joint closer to a limit "
                "scales the score down linearly");
  s->add_option("--near", o->near,
                "q1,q2,...: among the poses scoring at least half the best, the nearest to this "
                "(rad)");
  s->add_flag("--write", o->write,
              "Write simulate.q_guess_rad into CASE (comments and order kept)");
  s->add_flag("--posture", o->posture,
              "With --write and more than 6 joints: also write controller.posture_rad");
  s->callback([o, &run] { run = [o] { return run_pose(*o); }; });
}

}  // namespace vsfc::cli
