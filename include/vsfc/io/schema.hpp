#pragma once
// The case-file schema: what a key is (unit, range, meaning). Every case struct lists its keys
// once, in `template <class V> void visit(V& v)`, and io's three visitors walk that list (reader,
// writer, key lister: src/io/schema_visitors.hpp, private to io with toml++). Parsing and
// printing cannot drift.
#include <Eigen/Core>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "vsfc/model/robot_model.hpp"
#include "vsfc/util/errors.hpp"

namespace vsfc::schema {

/// A numeric key's unit and allowed range.
struct Num {
  const char* unit = "";
  double min = -kInf;
  double max = kInf;
  bool min_open = false;   ///< exclude min
  bool max_open = false;   ///< exclude max
  bool allow_inf = false;  ///< +-inf allowed (e.g. "no limit")
  const char* help = "";
  bool whole = false;  ///< an integer key: bounds and values print as integers
};

/// "[0, inf)", "(0, 1]", "any finite number"...
std::string range_text(const Num& spec);

/// Where each key's value came from: "file:line" or "--set".
using Provenance = std::map<std::string, std::string>;

/// Levenshtein distance, for "did you mean".
size_t edit_distance(const std::string& a, const std::string& b);

/// One row of the key reference.
struct KeyInfo {
  std::string key;   ///< dotted path, [] for arrays of tables
  std::string type;  ///< number, integer, bool, string, one of ..., [x, y, z], list
  std::string unit;
  std::string default_value;
  std::string range;
  std::string help;
  Num num{};  ///< number and integer keys: the allowed range (flags that override them obey it)
};

/// Formats a double as TOML (shortest round-trip text, always with a decimal point, inf/nan).
std::string toml_number(double v);
/// Quotes a string as a TOML basic string.
std::string toml_string(const std::string& s);

}  // namespace vsfc::schema
