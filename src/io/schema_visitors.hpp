#pragma once
// The three visitors of the case schema (private to io: toml++ stays inside io). Reader (TOML ->
// struct, with range checks and unknown-key errors), Writer (struct -> commented TOML, `vsfc case
// show`) and KeyLister (the key reference of `vsfc case keys` and docs/cases.md).
#include <toml++/toml.h>

#include "vsfc/io/schema.hpp"

namespace vsfc::schema {

/// TOML table -> struct. Keys not visited are errors naming file, line, key and the nearest
/// valid key. Values out of range name the key, the value and the allowed range.
class Reader {
 public:
  Reader(const toml::table& table, std::string file, std::string prefix, Provenance& prov);

  void number(const char* key, double& x, const Num& spec);
  void integer(const char* key, long& x, const Num& spec);
  void boolean(const char* key, bool& x, const char* help);
  /// A boolean that may be absent (absent: not printed, not checked).
  void optional_boolean(const char* key, std::optional<bool>& x, const char* help);
  void text(const char* key, std::string& x, const char* help);
  void choice(const char* key, std::string& x, const std::vector<std::string>& choices,
              const char* help);
  void vec3(const char* key, Eigen::Vector3d& x, const Num& spec);
  /// A list of numbers; fixed_len > 0 demands that length.
  void list(const char* key, std::vector<double>& x, const Num& spec, size_t fixed_len = 0);

  template <class T>
  void table(const char* key, T& x, const char* /*help*/) {
    used_.push_back(key);
    const toml::node* n = table_.get(key);
    if (!n) return;
    const toml::table* t = n->as_table();
    if (!t) fail(key, *n, "must be a table");
    Reader sub(*t, file_, path(key), prov_);
    prov_.try_emplace(path(key), where(*n, path(key)));
    x.visit(sub);
    sub.finish();
  }

  template <class T>
  void table_array(const char* key, std::vector<T>& x, const char* /*help*/) {
    used_.push_back(key);
    const toml::node* n = table_.get(key);
    if (!n) return;
    const toml::array* a = n->as_array();
    if (!a) fail(key, *n, "must be an array of tables ([[" + path(key) + "]])");
    x.clear();
    for (size_t i = 0; i < a->size(); ++i) {
      const toml::table* t = (*a)[i].as_table();
      if (!t) fail(key, (*a)[i], "entries must be tables");
      T item;
      Reader sub(*t, file_, path(key) + "[" + std::to_string(i + 1) + "]", prov_);
      item.visit(sub);
      sub.finish();
      x.push_back(std::move(item));
    }
  }

  /// Throws for any key of the table that no visit asked for.
  void finish() const;

 private:
  std::string path(const char* key) const;
  std::string where(const toml::node& n, const std::string& full_key) const;
  [[noreturn]] void fail(const char* key, const toml::node& n, const std::string& what) const;
  void check(const char* key, const toml::node& n, double v, const Num& spec) const;
  const toml::node* take(const char* key);

  const toml::table& table_;
  std::string file_, prefix_;
  Provenance& prov_;
  std::vector<std::string> used_;
};

/// struct -> TOML text with a comment per key (unit and allowed range). Parses back to the same
/// struct.
class Writer {
 public:
  explicit Writer(std::string prefix) : prefix_(std::move(prefix)) {}

  void number(const char* key, double& x, const Num& spec);
  void integer(const char* key, long& x, const Num& spec);
  void boolean(const char* key, bool& x, const char* help);
  /// A boolean that may be absent (absent: not printed, not checked).
  void optional_boolean(const char* key, std::optional<bool>& x, const char* help);
  void text(const char* key, std::string& x, const char* help);
  void choice(const char* key, std::string& x, const std::vector<std::string>& choices,
              const char* help);
  void vec3(const char* key, Eigen::Vector3d& x, const Num& spec);
  void list(const char* key, std::vector<double>& x, const Num& spec, size_t fixed_len = 0);

  template <class T>
  void table(const char* key, T& x, const char* help) {
    Writer sub(path(key));
    x.visit(sub);
    children_.push_back(comment(help) + "[" + path(key) + "]\n" + sub.str());
  }
  template <class T>
  void table_array(const char* key, std::vector<T>& x, const char* help) {
    for (size_t i = 0; i < x.size(); ++i) {
      Writer sub(path(key));
      x[i].visit(sub);
      children_.push_back((i == 0 ? comment(help) : std::string()) + "[[" + path(key) + "]]\n" +
                          sub.str());
    }
  }

  /// The table's own keys, then its sub-tables (TOML requires this order).
  std::string str() const;

 private:
  std::string path(const char* key) const { return prefix_.empty() ? key : prefix_ + "." + key; }
  static std::string comment(const char* help);
  void line(const char* key, const std::string& value, const std::string& note);

  std::string prefix_;
  std::string lines_;
  std::vector<std::string> children_;
};

/// struct -> key reference rows (defaults from a default-constructed struct).
class KeyLister {
 public:
  explicit KeyLister(std::string prefix, std::vector<KeyInfo>& out)
      : prefix_(std::move(prefix)), out_(out) {}

  void number(const char* key, double& x, const Num& spec);
  void integer(const char* key, long& x, const Num& spec);
  void boolean(const char* key, bool& x, const char* help);
  /// A boolean that may be absent (absent: not printed, not checked).
  void optional_boolean(const char* key, std::optional<bool>& x, const char* help);
  void text(const char* key, std::string& x, const char* help);
  void choice(const char* key, std::string& x, const std::vector<std::string>& choices,
              const char* help);
  void vec3(const char* key, Eigen::Vector3d& x, const Num& spec);
  void list(const char* key, std::vector<double>& x, const Num& spec, size_t fixed_len = 0);

  template <class T>
  void table(const char* key, T& x, const char* help) {
    out_.push_back({path(key), "table", "", "", "", help});
    KeyLister sub(path(key), out_);
    x.visit(sub);
  }
  template <class T>
  void table_array(const char* key, std::vector<T>& /*x*/, const char* help) {
    out_.push_back({path(key) + "[]", "array of tables", "", "none", "", help});
    T item;
    KeyLister sub(path(key) + "[]", out_);
    item.visit(sub);
  }

 private:
  std::string path(const char* key) const { return prefix_.empty() ? key : prefix_ + "." + key; }
  std::string prefix_;
  std::vector<KeyInfo>& out_;
};

}  // namespace vsfc::schema

/// Instantiates a section's visit() for the three visitors (reader, writer, key lister), in the
/// file that defines it.
#define VSFC_SCHEMA_INSTANTIATE(T)                 \
  template void T::visit(::vsfc::schema::Reader&); \
  template void T::visit(::vsfc::schema::Writer&); \
  template void T::visit(::vsfc::schema::KeyLister&);
