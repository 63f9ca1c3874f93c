#include "vsfc/io/case.hpp"

#include <fmt/format.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "schema_visitors.hpp"
#include "vsfc/util/input.hpp"

namespace vsfc {

namespace {

constexpr const char* kSetSource = "<--set>";

/// Splits "robot.joint[2].mass_kg" into segments {"robot", "joint[2]", "mass_kg"}.
std::vector<std::string> split_key(const std::string& key) {
  std::vector<std::string> out;
  std::string cur;
  for (char ch : key) {
    if (ch == '.') {
      out.push_back(cur);
      cur.clear();
    } else {
      cur += ch;
    }
  }
  out.push_back(cur);
  return out;
}

void apply_set(toml::table& root, const std::string& assignment, schema::Provenance& prov) {
  const size_t eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0)
    throw InputError(
        fmt::format("--set {}: expected section.key=value", clip_text(assignment, 80)));
  const std::string key = assignment.substr(0, eq), raw = assignment.substr(eq + 1);
  // The value is TOML (numbers, booleans, arrays, quoted strings); a bare word is a string.
  toml::table parsed;
  try {
    parsed = toml::parse("v = " + raw, std::string_view(kSetSource));
  } catch (const toml::parse_error&) {
    try {
      parsed = toml::parse("v = " + schema::toml_string(raw), std::string_view(kSetSource));
    } catch (const toml::parse_error& e) {  // not even a string: invalid UTF-8, say
      throw InputError(fmt::format("--set {}: the value is neither a TOML value nor text ({})",
                                   clip_text(key, 80), e.description()));
    }
  }
  const std::vector<std::string> segs = split_key(key);
  if (segs.size() < 2)
    throw InputError(
        fmt::format("--set {}: the key needs a section, e.g. robot.model", clip_text(key, 80)));
  toml::table* t = &root;
  for (size_t i = 0; i + 1 < segs.size(); ++i) {
    std::string name = segs[i];
    long index = 0;
    if (const size_t lb = name.find('['); lb != std::string::npos) {
      const size_t rb = name.find(']', lb);
      // Digits only, from 1, and the bracket closed at the end of the segment.
      const std::string digits =
          rb == std::string::npos ? std::string() : name.substr(lb + 1, rb - lb - 1);
      if (rb != name.size() - 1 || digits.empty() || digits.size() > 6 ||
          digits.find_first_not_of("0123456789") != std::string::npos ||
          (index = std::stol(digits)) < 1)
        throw InputError(fmt::format(
            "--set {}: bad index in '{}' (allowed: a whole number from 1, e.g. robot.joint[2])",
            clip_text(key, 80), clip_text(name)));
      name = name.substr(0, lb);
    }
    if (name.empty())
      throw InputError(fmt::format("--set {}: empty key segment", clip_text(key, 80)));
    if (index > 0) {
      toml::array* a = t->get_as<toml::array>(name);
      if (!a || index > static_cast<long>(a->size()) || !(*a)[index - 1].is_table())
        throw InputError(fmt::format("--set {}: '{}' has no entry {} (entries count from 1)",
                                     clip_text(key, 80), name, index));
      t = (*a)[index - 1].as_table();
    } else {
      toml::node* n = t->get(name);
      if (!n) n = &t->insert_or_assign(name, toml::table{}).first->second;
      if (!n->is_table())
        throw InputError(fmt::format("--set {}: '{}' is not a table", clip_text(key, 80), name));
      t = n->as_table();
    }
  }
  t->insert_or_assign(segs.back(), *parsed.get("v"));
  prov[key] = "--set";
}

Case read_table(toml::table& root, const std::string& file, const std::vector<std::string>& sets) {
  Case c;
  c.file = file;
  for (const auto& s : sets) apply_set(root, s, c.provenance);
  schema::Reader reader(root, file, "", c.provenance);
  c.visit(reader);
  reader.finish();
  // Paths are relative to the case file; store them resolved so that `case show` output works
  // from anywhere.
  if (!c.robot.urdf.empty() && std::filesystem::path(c.robot.urdf).is_relative() && !file.empty())
    c.robot.urdf =
        (std::filesystem::absolute(file).parent_path() / c.robot.urdf).lexically_normal().string();
  // A normal is normalised where it is used; a huge one must not overflow to "no contact".
  const double n = c.environment.surface_normal.stableNorm();
  if (!std::isfinite(n) || n < 1e-9 * c.environment.surface_normal.cwiseAbs().maxCoeff() ||
      c.environment.surface_normal.isZero(0))
    throw InputError(fmt::format(
        "{}: environment.surface_normal = [{}, {}, {}] has no direction (allowed: any finite "
        "non-zero vector)",
        c.where("environment.surface_normal"), format_number(c.environment.surface_normal.x()),
        format_number(c.environment.surface_normal.y()),
        format_number(c.environment.surface_normal.z())));
  // Cross-key checks happen where the model is built, so that every subcommand sees them; the
  // robot is kept, so that no module reads the URDF again.
  c.built_robot = std::make_shared<const Case::BuiltRobot>(
      Case::BuiltRobot{c.file, c.robot, build_robot_description(c)});
  return c;
}

}  // namespace

Case load_case(const std::string& path, const std::vector<std::string>& sets) {
  const std::string text = read_text_file(path, "case file", kMaxCaseBytes);
  toml::table root;
  try {
    root = toml::parse(text, std::string_view(path));
  } catch (const toml::parse_error& e) {
    throw InputError(fmt::format("{}:{}:{}: malformed TOML: {}", path, e.source().begin.line,
                                 e.source().begin.column, e.description()));
  }
  return read_table(root, path, sets);
}

Case load_case_text(const std::string& text, const std::string& name,
                    const std::vector<std::string>& sets) {
  toml::table root;
  try {
    root = toml::parse(text, std::string_view(name));
  } catch (const toml::parse_error& e) {
    throw InputError(fmt::format("{}:{}:{}: malformed TOML: {}", name, e.source().begin.line,
                                 e.source().begin.column, e.description()));
  }
  return read_table(root, name, sets);
}

Case builtin_case(const std::string& robot_name, const std::vector<std::string>& sets) {
  toml::table root;
  root.insert("robot", toml::table{{"model", robot_name}});
  return read_table(root, "", sets);
}

std::string dump_case(const Case& c) {
  Case copy = c;
  schema::Writer w("");
  copy.visit(w);
  std::string head = "# vsfc case: effective values, every default filled in\n";
  if (!c.file.empty()) head += fmt::format("# read from {}\n", c.file);
  return head + w.str();
}

std::vector<schema::KeyInfo> case_keys() {
  std::vector<schema::KeyInfo> out;
  Case c;
  schema::KeyLister l("", out);
  c.visit(l);
  return out;
}

}  // namespace vsfc
