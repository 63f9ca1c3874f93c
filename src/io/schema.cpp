#include "vsfc/io/schema.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cmath>

#include "schema_visitors.hpp"

namespace vsfc::schema {

std::string range_text(const Num& s) {
  const bool lo = std::isfinite(s.min), hi = std::isfinite(s.max);
  std::string r;
  if (!lo && !hi)
    r = "any finite number";
  else {
    // An integer key's bounds print as integers: "[1, 10000000]", not "[1.0, 10000000.0]".
    auto bound = [&](double v) {
      return s.whole ? fmt::format("{}", static_cast<long long>(v)) : toml_number(v);
    };
    r = fmt::format("{}{}, {}{}", lo ? (s.min_open ? "(" : "[") : "(", lo ? bound(s.min) : "-inf",
                    hi ? bound(s.max) : "inf", hi ? (s.max_open ? ")" : "]") : ")");
  }
  r += s.allow_inf ? " (inf allowed)" : "";
  return r;
}

size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (size_t j = 1; j <= b.size(); ++j)
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (a[i - 1] != b[j - 1])});
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

std::string toml_number(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  std::string s = fmt::format("{}", v);
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return s;
}

std::string toml_string(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\t':
        out += "\\t";
        break;
      default:
        out += c;
    }
  }
  return out + "\"";
}

// ---------------------------------------------------------------------------------------------
// Reader

Reader::Reader(const toml::table& table, std::string file, std::string prefix, Provenance& prov)
    : table_(table), file_(std::move(file)), prefix_(std::move(prefix)), prov_(prov) {}

std::string Reader::path(const char* key) const {
  return prefix_.empty() ? std::string(key) : prefix_ + "." + key;
}

std::string Reader::where(const toml::node& n, const std::string& full_key) const {
  // --set values are recorded by the loader before reading; toml++ drops the source region of
  // copied nodes, so the provenance map is the authority for them.
  for (const std::string& k : {full_key, full_key.substr(0, full_key.rfind('['))})  // list items
    if (auto it = prov_.find(k); it != prov_.end() && it->second == "--set") return "--set";
  const auto& src = n.source();
  if (src.begin.line == 0) return "(command line)";
  return fmt::format("{}:{}", file_, src.begin.line);
}

void Reader::fail(const char* key, const toml::node& n, const std::string& what) const {
  throw InputError(fmt::format("{}: {} {}", where(n, path(key)), path(key), what));
}

const toml::node* Reader::take(const char* key) {
  used_.push_back(key);
  const toml::node* n = table_.get(key);
  if (n) prov_[path(key)] = where(*n, path(key));
  return n;
}

void Reader::check(const char* key, const toml::node& n, double v, const Num& s) const {
  const std::string unit = *s.unit ? fmt::format(" {}", s.unit) : "";
  if (std::isnan(v))
    fail(key, n, fmt::format("= nan is not allowed (allowed: {}{})", range_text(s), unit));
  if (std::isinf(v) && !s.allow_inf)
    fail(key, n,
         fmt::format("= {} is not allowed (allowed: {}{})", toml_number(v), range_text(s), unit));
  const bool below = s.min_open ? v <= s.min : v < s.min;
  const bool above = s.max_open ? v >= s.max : v > s.max;
  if (below || above)
    fail(key, n,
         fmt::format("= {} is out of range (allowed: {}{})",
                     s.whole ? fmt::format("{}", static_cast<long long>(v)) : toml_number(v),
                     range_text(s), unit));
}

namespace {
std::string type_of(const toml::node& n) {
  switch (n.type()) {
    case toml::node_type::string:
      return fmt::format("the string \"{}\"", clip_text(*n.value<std::string>()));
    case toml::node_type::integer:
      return "an integer";
    case toml::node_type::floating_point:
      return "a float";
    case toml::node_type::boolean:
      return "a boolean";
    case toml::node_type::array:
      return "an array";
    case toml::node_type::table:
      return "a table";
    default:
      return "a date or time";
  }
}

bool as_double(const toml::node& n, double& v) {
  if (auto d = n.value_exact<double>()) {
    v = *d;
    return true;
  }
  if (auto i = n.value_exact<int64_t>()) {
    v = static_cast<double>(*i);
    return true;
  }
  return false;
}
}  // namespace

void Reader::number(const char* key, double& x, const Num& spec) {
  const toml::node* n = take(key);
  if (!n) return;
  double v;
  if (!as_double(*n, v)) fail(key, *n, "must be a number, got " + type_of(*n));
  check(key, *n, v, spec);
  x = v;
}

void Reader::integer(const char* key, long& x, const Num& spec) {
  const toml::node* n = take(key);
  if (!n) return;
  auto i = n->value_exact<int64_t>();
  if (!i) fail(key, *n, "must be an integer, got " + type_of(*n));
  Num whole = spec;
  whole.whole = true;
  check(key, *n, static_cast<double>(*i), whole);
  x = static_cast<long>(*i);
}

void Reader::boolean(const char* key, bool& x, const char*) {
  const toml::node* n = take(key);
  if (!n) return;
  auto b = n->value_exact<bool>();
  if (!b) fail(key, *n, "must be true or false, got " + type_of(*n));
  x = *b;
}

void Reader::optional_boolean(const char* key, std::optional<bool>& x, const char* help) {
  bool v = false;
  const toml::node* n = table_.get(key);
  if (!n) {
    used_.push_back(key);
    return;
  }
  boolean(key, v, help);
  x = v;
}

void Reader::text(const char* key, std::string& x, const char*) {
  const toml::node* n = take(key);
  if (!n) return;
  auto s = n->value_exact<std::string>();
  if (!s) fail(key, *n, "must be a string, got " + type_of(*n));
  x = *s;
}

void Reader::choice(const char* key, std::string& x, const std::vector<std::string>& choices,
                    const char*) {
  const toml::node* n = take(key);
  if (!n) return;
  auto s = n->value_exact<std::string>();
  if (!s) fail(key, *n, "must be a string, got " + type_of(*n));
  if (std::find(choices.begin(), choices.end(), *s) == choices.end())
    fail(key, *n,
         fmt::format("= \"{}\" is not allowed (allowed: {})", *s, fmt::join(choices, ", ")));
  x = *s;
}

void Reader::vec3(const char* key, Eigen::Vector3d& x, const Num& spec) {
  std::vector<double> v;
  list(key, v, spec, 3);
  if (!v.empty()) x = Eigen::Vector3d(v[0], v[1], v[2]);
}

void Reader::list(const char* key, std::vector<double>& x, const Num& spec, size_t fixed_len) {
  const toml::node* n = take(key);
  if (!n) return;
  const toml::array* a = n->as_array();
  if (!a) fail(key, *n, "must be an array of numbers, got " + type_of(*n));
  if (fixed_len && a->size() != fixed_len)
    fail(key, *n, fmt::format("must have {} entries, got {}", fixed_len, a->size()));
  std::vector<double> out;
  for (size_t i = 0; i < a->size(); ++i) {
    double v;
    const std::string k = fmt::format("{}[{}]", key, i + 1);
    if (!as_double((*a)[i], v)) fail(k.c_str(), *n, "must be a number, got " + type_of((*a)[i]));
    check(k.c_str(), *n, v, spec);
    out.push_back(v);
  }
  x = std::move(out);
}

void Reader::finish() const {
  for (const auto& [k, node] : table_) {
    const std::string key(k.str());
    if (std::find(used_.begin(), used_.end(), key) != used_.end()) continue;
    std::string best;
    size_t best_d = 1000;
    for (const auto& u : used_) {
      const size_t d = edit_distance(key, u);
      if (d < best_d) best_d = d, best = u;
    }
    const std::string hint =
        best.empty() ? "" : fmt::format("; did you mean '{}'?", path(best.c_str()));
    const std::string loc = where(node, path(key.c_str()));
    throw InputError(
        fmt::format("{}: unknown key '{}'{}", loc, clip_text(path(key.c_str()), 80), hint));
  }
}

// ---------------------------------------------------------------------------------------------
// Writer

std::string Writer::comment(const char* help) {
  return *help ? fmt::format("# {}\n", help) : std::string();
}

void Writer::line(const char* key, const std::string& value, const std::string& note) {
  lines_ += fmt::format("{} = {}", key, value);
  if (!note.empty()) lines_ += "  # " + note;
  lines_ += "\n";
}

namespace {
std::string note_for(const Num& s) {
  std::string n = *s.unit ? fmt::format("{}, ", s.unit) : std::string();
  return n + range_text(s);
}
}  // namespace

void Writer::number(const char* key, double& x, const Num& s) {
  line(key, toml_number(x), note_for(s));
}
void Writer::integer(const char* key, long& x, const Num& spec) {
  Num s = spec;
  s.whole = true;
  line(key, fmt::format("{}", x), note_for(s));
}
void Writer::boolean(const char* key, bool& x, const char*) {
  line(key, x ? "true" : "false", "");
}
void Writer::text(const char* key, std::string& x, const char*) {
  line(key, toml_string(x), "");
}
void Writer::optional_boolean(const char* key, std::optional<bool>& x, const char*) {
  if (x) line(key, *x ? "true" : "false", "");
}
void Writer::choice(const char* key, std::string& x, const std::vector<std::string>& c,
                    const char*) {
  line(key, toml_string(x), fmt::format("one of {}", fmt::join(c, ", ")));
}
void Writer::vec3(const char* key, Eigen::Vector3d& x, const Num& s) {
  line(key, fmt::format("[{}, {}, {}]", toml_number(x[0]), toml_number(x[1]), toml_number(x[2])),
       note_for(s));
}
void Writer::list(const char* key, std::vector<double>& x, const Num& s, size_t) {
  std::vector<std::string> items;
  for (double v : x) items.push_back(toml_number(v));
  line(key, fmt::format("[{}]", fmt::join(items, ", ")), note_for(s));
}

std::string Writer::str() const {
  std::string out = lines_;
  for (const auto& c : children_) out += "\n" + c;
  return out;
}

// ---------------------------------------------------------------------------------------------
// KeyLister

void KeyLister::number(const char* key, double& x, const Num& s) {
  out_.push_back({path(key), "number", s.unit, toml_number(x), range_text(s), s.help, s});
}
void KeyLister::integer(const char* key, long& x, const Num& spec) {
  Num s = spec;
  s.whole = true;
  out_.push_back({path(key), "integer", s.unit, fmt::format("{}", x), range_text(s), s.help, s});
}
void KeyLister::boolean(const char* key, bool& x, const char* help) {
  out_.push_back({path(key), "bool", "", x ? "true" : "false", "true, false", help});
}
void KeyLister::optional_boolean(const char* key, std::optional<bool>& x, const char* help) {
  out_.push_back(
      {path(key), "bool", "", x ? (*x ? "true" : "false") : "(absent)", "true, false", help});
}
void KeyLister::text(const char* key, std::string& x, const char* help) {
  out_.push_back({path(key), "string", "", toml_string(x), "", help});
}
void KeyLister::choice(const char* key, std::string& x, const std::vector<std::string>& c,
                       const char* help) {
  out_.push_back(
      {path(key), "string", "", toml_string(x), fmt::format("{}", fmt::join(c, ", ")), help});
}
void KeyLister::vec3(const char* key, Eigen::Vector3d& x, const Num& s) {
  out_.push_back(
      {path(key), "[x, y, z]", s.unit,
       fmt::format("[{}, {}, {}]", toml_number(x[0]), toml_number(x[1]), toml_number(x[2])),
       range_text(s), s.help});
}
void KeyLister::list(const char* key, std::vector<double>& x, const Num& s, size_t fixed_len) {
  std::vector<std::string> items;
  for (double v : x) items.push_back(toml_number(v));
  out_.push_back({path(key), fixed_len ? fmt::format("{} numbers", fixed_len) : "list of numbers",
                  s.unit, fmt::format("[{}]", fmt::join(items, ", ")), range_text(s), s.help});
}

}  // namespace vsfc::schema
