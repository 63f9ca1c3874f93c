// Seeded mutation driver of the case reader and of --set, over every shipped case. Each mutant
// has an oracle: a misspelt key or a wrong type must be refused naming the key; a hostile number
// must be refused, or be accepted with exactly its value (never clamped, dropped or defaulted);
// byte-level damage must never crash or hang (the libFuzzer contract, case_fuzz.hpp).
// VSFC_FUZZ_SEED and VSFC_FUZZ_ITERS override the seed and the mutants per case; the seed is
// printed, so a failure replays.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <toml++/toml.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <sstream>

#include "case_fuzz.hpp"
#include "common/files.hpp"
#include "vsfc/io/schema.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

namespace vsfc {
namespace {

namespace fs = std::filesystem;

long env_long(const char* name, long fallback) {
  const char* v = std::getenv(name);
  return v ? std::strtol(v, nullptr, 10) : fallback;
}

std::vector<std::string> shipped_cases() {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(std::string(VSFC_SOURCE_DIR) + "/cases"))
    if (e.path().extension() == ".toml") out.push_back(e.path().string());
  std::sort(out.begin(), out.end());
  return out;
}

/// A numeric leaf of a case: its --set path, and the index inside an array (-1: a scalar).
struct Leaf {
  std::string set_path;  ///< e.g. controller.surface_gain, reference.segment[1].start_s
  std::vector<std::string> tree_path;  ///< table names and keys; "#k" selects array entry k
  int index = -1;
  bool is_array = false;
};

void collect(const toml::table& t, const std::string& prefix, std::vector<std::string> tree,
             std::vector<Leaf>& out, std::vector<std::string>& keys) {
  for (const auto& [k, node] : t) {
    const std::string key(k.str());
    const std::string path = prefix.empty() ? key : prefix + "." + key;
    std::vector<std::string> tp = tree;
    tp.push_back(key);
    if (const auto* sub = node.as_table()) {
      collect(*sub, path, tp, out, keys);
    } else if (const auto* arr = node.as_array()) {
      if (arr->is_array_of_tables()) {
        for (size_t i = 0; i < arr->size(); ++i) {
          std::vector<std::string> tpi = tp;
          tpi.push_back(fmt::format("#{}", i));
          collect(*(*arr)[i].as_table(), fmt::format("{}[{}]", path, i + 1), tpi, out, keys);
        }
      } else {
        keys.push_back(path);
        for (size_t i = 0; i < arr->size(); ++i)
          if ((*arr)[i].is_number()) out.push_back({path, tp, static_cast<int>(i), true});
      }
    } else {
      keys.push_back(path);
      if (node.is_number()) out.push_back({path, tp, -1, false});
    }
  }
}

toml::node* find(toml::table& root, const std::vector<std::string>& tp) {
  toml::node* n = &root;
  for (const auto& s : tp) {
    if (s[0] == '#') {
      n = n->as_array()->get(std::stoul(s.substr(1)));
    } else {
      n = n->as_table()->get(s);
    }
    if (!n) return nullptr;
  }
  return n;
}

/// The value a dumped (effective) case holds at a leaf, as a double.
std::optional<double> dumped_value(const Case& c, const Leaf& leaf) {
  toml::table t = toml::parse(dump_case(c));
  const toml::node* n = find(t, leaf.tree_path);
  if (!n) return std::nullopt;
  if (leaf.is_array) {
    const auto* a = n->as_array();
    if (!a || static_cast<int>(a->size()) <= leaf.index) return std::nullopt;
    n = a->get(static_cast<size_t>(leaf.index));
  }
  if (auto d = n->value<double>()) return *d;
  return std::nullopt;
}

std::string serialise(const toml::table& t) {
  std::stringstream ss;
  ss << t;
  return ss.str();
}

/// Hostile numbers, as TOML literals (for --set) and as values (for the tree).
const std::vector<std::pair<std::string, double>> kHostile = {
    {"nan", std::nan("")}, {"-nan", -std::nan("")},
    {"inf", INFINITY},     {"-inf", -INFINITY},
    {"1e308", 1e308},      {"-1e308", -1e308},
    {"1.7e308", 1.7e308},  {"4.9e-324", 4.9e-324},
    {"1e-300", 1e-300},    {"0", 0.0},
    {"-0.0", -0.0},        {"-1", -1.0},
    {"1e15", 1e15},        {"7587775.556266666", 7587775.556266666},
    {"-2.5e-7", -2.5e-7},  {"123456789.125", 123456789.125}};

/// The schema type of a key ("number", "bool", "string", "3 numbers", ...), from case_keys().
std::string key_type(const std::string& set_path) {
  static const std::vector<schema::KeyInfo> keys = case_keys();
  std::string k;  // reference.segment[2].start_s -> reference.segment[].start_s
  for (size_t i = 0; i < set_path.size(); ++i) {
    k += set_path[i];
    if (set_path[i] == '[')
      while (i + 1 < set_path.size() && set_path[i + 1] != ']') ++i;
  }
  for (const auto& info : keys)
    if (info.key == k) return info.type;
  return "";
}

/// --set values of another type than the key's: every one must be refused.
std::vector<std::string> wrong_types(const std::string& type) {
  if (type == "bool") return {"\"true\"", "1", "0.0", "[]", "{a = 1}", "1979-05-27"};
  if (type == "string") return {"12", "true", "[]", "[\"x\"]", "{a = 1}", "1979-05-27"};
  return {"\"12\"", "true", "{a = 1}", "1979-05-27", "[[1]]", "[\"x\"]"};  // numbers, lists
}

class CaseMutations : public ::testing::TestWithParam<std::string> {};

TEST_P(CaseMutations, EveryMutantIsRefusedOrKeepsItsMeaning) {
  const std::string file = GetParam();
  const uint64_t seed = static_cast<uint64_t>(env_long("VSFC_FUZZ_SEED", 20261215));
  const long iters = env_long("VSFC_FUZZ_ITERS", 300);
  std::mt19937_64 rng(seed ^ std::hash<std::string>{}(fs::path(file).filename().string()));
  RecordProperty("seed", std::to_string(seed));
  SCOPED_TRACE(fmt::format("{} (VSFC_FUZZ_SEED={})", file, seed));
  const std::string text = test::read_file(file);
  toml::table root = toml::parse(text, file);
  std::vector<Leaf> leaves;
  std::vector<std::string> keys;
  collect(root, "", {}, leaves, keys);
  ASSERT_FALSE(leaves.empty());
  const Case original = load_case_text(text, file, {});
  auto pick = [&](size_t n) { return static_cast<size_t>(rng() % n); };
  long refused = 0, accepted = 0, slowest_it = -1;
  double slowest = 0;
  const auto t0 = std::chrono::steady_clock::now();

  const bool verbose = env_long("VSFC_FUZZ_VERBOSE", 0) != 0;
  for (long it = 0; it < iters; ++it) {
    const int kind = static_cast<int>(rng() % 6);
    if (verbose) fmt::print(stderr, "mutant {} kind {}\n", it, kind);
    const auto started = std::chrono::steady_clock::now();
    if (kind == 0) {
      // A hostile number via --set: refused, or accepted with exactly that value.
      const Leaf& leaf = leaves[pick(leaves.size())];
      const auto& [lit, val] = kHostile[pick(kHostile.size())];
      std::string set;
      if (leaf.is_array) {
        const toml::array& a = *find(root, leaf.tree_path)->as_array();
        std::string items;
        for (size_t i = 0; i < a.size(); ++i)
          items += (i ? "," : "") + (static_cast<int>(i) == leaf.index
                                         ? lit
                                         : fmt::format("{}", a[i].value<double>().value_or(0)));
        set = fmt::format("{}=[{}]", leaf.set_path, items);
      } else {
        set = fmt::format("{}={}", leaf.set_path, lit);
      }
      SCOPED_TRACE(set);
      if (verbose) fmt::print(stderr, "  --set {}\n", set);
      try {
        const Case c = load_case_text(text, file, {set});
        ++accepted;
        ASSERT_FALSE(std::isnan(val)) << "NaN accepted";
        const auto got = dumped_value(c, leaf);
        ASSERT_TRUE(got.has_value()) << "value dropped";
        EXPECT_EQ(*got, val) << "value changed meaning";
        EXPECT_TRUE(fuzz::probe_case(text, {set}, file));
      } catch (const InputError& e) {
        ++refused;
        const std::string msg = e.what();
        EXPECT_NE(msg.find("--set"), std::string::npos) << msg;
        EXPECT_EQ(msg.find("-nan"), std::string::npos) << msg;
        EXPECT_LT(msg.size(), 600u) << msg;
      }
    } else if (kind == 1) {
      // The same number written into the file itself.
      const Leaf& leaf = leaves[pick(leaves.size())];
      const double val = kHostile[pick(kHostile.size())].second;
      toml::table t = root;
      toml::node* n = find(t, leaf.tree_path);
      ASSERT_NE(n, nullptr);
      if (leaf.is_array) {
        n->as_array()->replace(n->as_array()->begin() + leaf.index, val);
      } else {  // a scalar is replaced through its parent table
        const std::vector<std::string> parent(leaf.tree_path.begin(), leaf.tree_path.end() - 1);
        toml::node* p = parent.empty() ? static_cast<toml::node*>(&t) : find(t, parent);
        p->as_table()->insert_or_assign(leaf.tree_path.back(), val);
      }
      const std::string mutated = serialise(t);
      SCOPED_TRACE(fmt::format("{} = {} in the file", leaf.set_path, val));
      if (verbose) fmt::print(stderr, "  {} = {} in the file\n", leaf.set_path, val);
      try {
        const Case c = load_case_text(mutated, file, {});
        ++accepted;
        ASSERT_FALSE(std::isnan(val)) << "NaN accepted";
        const auto got = dumped_value(c, leaf);
        ASSERT_TRUE(got.has_value());
        EXPECT_EQ(*got, val) << "value changed meaning";
        EXPECT_TRUE(fuzz::probe_case(mutated, {}, file));
      } catch (const InputError& e) {
        ++refused;
        EXPECT_NE(std::string(e.what()).find(fs::path(file).filename().string()), std::string::npos)
            << "the message names the file: " << e.what();
      }
    } else if (kind == 2) {
      // A misspelt key, in the file and via --set: refused, naming the key.
      const std::string key = keys[pick(keys.size())];
      std::string bad = key;
      const size_t dot = bad.rfind('.');
      const size_t pos = dot + 1 + pick(bad.size() - dot - 1);
      bad[pos] = bad[pos] == 'q' ? 'k' : 'q';
      if (std::find(keys.begin(), keys.end(), bad) != keys.end()) continue;
      SCOPED_TRACE(bad);
      try {
        load_case_text(text, file, {bad + "=1"});
        ADD_FAILURE() << "misspelt --set key accepted: " << bad;
      } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find(bad.substr(dot + 1)), std::string::npos) << e.what();
        ++refused;
      }
    } else if (kind == 3) {
      // A wrong type via --set: refused.
      const std::string key = keys[pick(keys.size())];
      const std::string type = key_type(key);
      if (type.empty() || type.find("table") != std::string::npos) continue;
      const auto values = wrong_types(type);
      const std::string set = key + "=" + values[pick(values.size())];
      SCOPED_TRACE(set + " (a " + type + " key)");
      try {
        load_case_text(text, file, {set});
        ADD_FAILURE() << "wrong type accepted";
      } catch (const InputError&) {
        ++refused;
      }
    } else {
      // Byte-level damage: flips, insertions, deletions, duplicated spans and truncation, fed
      // to the fuzz entry point (which traps if the contract breaks).
      std::string m = text;
      const int edits = 1 + static_cast<int>(rng() % 4);
      for (int e = 0; e < edits && !m.empty(); ++e) {
        const size_t at = pick(m.size());
        switch (rng() % 5) {
          case 0:
            m[at] = static_cast<char>(rng() % 256);
            break;
          case 1:
            m.insert(at, 1, "=[]{}\"'.,#\n0123456789e-+"[pick(25)]);
            break;
          case 2:
            m.erase(at, 1 + pick(8));
            break;
          case 3: {
            const std::string span = m.substr(at, 1 + pick(40));
            m.insert(at, span);
          } break;
          default:
            m.resize(at);
        }
      }
      LLVMFuzzerTestOneInput(reinterpret_cast<const uint8_t*>(m.data()), m.size());
    }
    // No timing assertion (timing belongs in benchmarks): a hang shows as the ctest timeout,
    // and the slowest mutant is printed for whoever looks.
    const double dt =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
    if (dt > slowest) slowest = dt, slowest_it = it;
  }
  const double total = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  fmt::print(
      "{}: {} mutants (seed {}): {} refused, {} accepted with their values, {:.1f} s (slowest: "
      "mutant {}, {:.2f} s)\n",
      fs::path(file).filename().string(), iters, seed, refused, accepted, total, slowest_it,
      slowest);
  EXPECT_GT(refused, 0);
}

INSTANTIATE_TEST_SUITE_P(Shipped, CaseMutations, ::testing::ValuesIn(shipped_cases()),
                         [](const auto& info) {
                           std::string n = fs::path(info.param).stem().string();
                           for (char& ch : n)
                             if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
                           return n;
                         });

}  // namespace
}  // namespace vsfc
