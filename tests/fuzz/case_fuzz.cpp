// Fuzz target of the case reader (libFuzzer entry point): the input is a case file's text,
// optionally followed by "\n#--set\n" and one --set assignment per line. Built with clang's
// -fsanitize=fuzzer (cmake -DVSFC_BUILD_FUZZERS=ON, see docs/cases.md) it runs under libFuzzer;
// tests/fuzz/case_mutation_test.cpp drives it with seeded mutations of the shipped cases in CI.
// The contract is in case_fuzz.hpp.
#include "case_fuzz.hpp"

#include <cstddef>
#include <cstdint>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string text;
  std::vector<std::string> sets;
  vsfc::fuzz::split_input(std::string_view(reinterpret_cast<const char*>(data), size), text, sets);
  if (!vsfc::fuzz::probe_case(text, sets, "fuzz.toml")) __builtin_trap();
  return 0;
}
