#pragma once
// The case reader's fuzz contract, shared by the libFuzzer entry point (case_fuzz.cpp) and the
// seeded mutation driver (case_mutation_test.cpp).
//
// Contract: any input either is refused with InputError, or loads; a case that loads dumps to a
// text that loads again to the same dump, and a short simulation of it ends normally or with
// InputError / RuntimeFailure. Anything else (a crash, another exception, a hang) is a bug.
#include <algorithm>
#include <string>
#include <string_view>
#include <vector>

#include "vsfc/io/case.hpp"
#include "vsfc/sim/simulator.hpp"
#include "vsfc/util/errors.hpp"

namespace vsfc::fuzz {

/// Splits the fuzz input into the case text and its --set lines.
inline void split_input(std::string_view in, std::string& text, std::vector<std::string>& sets) {
  constexpr std::string_view kMark = "\n#--set\n";
  const size_t at = in.find(kMark);
  text = std::string(in.substr(0, at));
  if (at == std::string_view::npos) return;
  std::string_view rest = in.substr(at + kMark.size());
  while (!rest.empty()) {
    const size_t nl = rest.find('\n');
    sets.emplace_back(rest.substr(0, nl));
    if (nl == std::string_view::npos) break;
    rest = rest.substr(nl + 1);
  }
}

/// Loads, round-trips and briefly simulates one case; returns false if the contract breaks.
/// `name` is the file name the text is read as (relative URDF paths resolve against it).
inline bool probe_case(const std::string& text, const std::vector<std::string>& sets,
                       const std::string& name) {
  Case c;
  try {
    c = load_case_text(text, name, sets);
  } catch (const InputError&) {
    return true;  // refused with a message: fine
  }
  // The effective case is a case: it must load again to the same effective case.
  try {
    const std::string dump = dump_case(c);
    Case again = load_case_text(dump, name, {});
    again.file = c.file;
    if (dump_case(again) != dump) return false;
  } catch (const InputError&) {
    return false;
  }
  // A short run: bounded time and memory whatever the case asked for.
  c.simulate.duration_s = std::min(c.simulate.duration_s, 0.03);
  c.simulate.output_period_s = 0;
  try {
    (void)simulate(c);
  } catch (const InputError&) {
  } catch (const RuntimeFailure&) {
  }
  return true;
}

}  // namespace vsfc::fuzz
