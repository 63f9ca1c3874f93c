#include "vsfc/io/flags.hpp"

#include <fmt/format.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <stdexcept>

#include "vsfc/io/case.hpp"

namespace vsfc {

namespace {

std::string allowed(const schema::Num& r, const std::string& key, bool whole) {
  const std::string unit = *r.unit ? fmt::format(" {}", r.unit) : "";
  schema::Num spec = r;
  spec.whole = spec.whole || whole;  // "[1, 10000000]", not the number keys' "[1.0, 10000000.0]"
  const std::string range = schema::range_text(spec);
  const std::string what = whole ? "whole numbers in " : "";
  return key.empty() ? fmt::format("allowed: {}{}{}", what, range, unit)
                     : fmt::format("allowed: {}{}{}, the range of {}", what, range, unit, key);
}

void check_range(const std::string& flag, const std::string& text, double v, const schema::Num& r,
                 const std::string& key, bool whole) {
  if (std::isnan(v) || (std::isinf(v) && !r.allow_inf))
    throw InputError(fmt::format("{} {}: not allowed ({})", flag, text, allowed(r, key, whole)));
  const bool below = r.min_open ? v <= r.min : v < r.min;
  const bool above = r.max_open ? v >= r.max : v > r.max;
  if (below || above)
    throw InputError(fmt::format("{} {}: out of range ({})", flag, text, allowed(r, key, whole)));
}

long integer(const std::string& flag, const std::string& text, const schema::Num& r,
             const std::string& key) {
  // strtoll accepts leading blanks and stops at the first non-digit: demand the whole text.
  const char* s = text.c_str();
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(s, &end, 10);
  if (text.empty() || end != s + text.size() || text.find_first_of(" \t") != std::string::npos)
    throw InputError(
        fmt::format("{} {}: not a whole number ({})", flag, text, allowed(r, key, true)));
  if (errno == ERANGE)
    throw InputError(fmt::format("{} {}: out of range ({})", flag, text, allowed(r, key, true)));
  check_range(flag, text, static_cast<double>(v), r, key, true);
  return static_cast<long>(v);
}

}  // namespace

schema::Num case_key_range(const std::string& key) {
  for (const auto& k : case_keys())
    if (k.key == key && (k.type == "number" || k.type == "integer")) return k.num;
  throw std::logic_error("case_key_range: no numeric case key " + key);
}

long flag_integer(const std::string& flag, const std::string& text, const std::string& key) {
  return integer(flag, text, case_key_range(key), key);
}

long flag_integer(const std::string& flag, const std::string& text, const schema::Num& range) {
  return integer(flag, text, range, "");
}

double flag_number(const std::string& flag, const std::string& text, const std::string& key) {
  const schema::Num r = case_key_range(key);
  const char* s = text.c_str();
  char* end = nullptr;
  const double v = std::strtod(s, &end);
  if (text.empty() || end != s + text.size() || text.find_first_of(" \t") != std::string::npos)
    throw InputError(fmt::format("{} {}: not a number ({})", flag, text, allowed(r, key, false)));
  check_range(flag, text, v, r, key, false);
  return v;
}

void parse_shard(const std::string& text, long max_n, long& k, long& n) {
  const std::string form =
      fmt::format("expected K/N, two whole numbers with 1 <= K <= N <= {}, e.g. 2/8", max_n);
  const size_t slash = text.find('/');
  auto whole = [&](const std::string& part) {
    if (part.empty() || part.size() > 12 || part.find_first_not_of("0123456789") != part.npos)
      throw InputError(fmt::format("--shard {}: {}", text, form));
    return std::stol(part);
  };
  if (slash == std::string::npos) throw InputError(fmt::format("--shard {}: {}", text, form));
  k = whole(text.substr(0, slash));
  n = whole(text.substr(slash + 1));  // a second slash is not a digit: refused
  if (n < 1 || n > max_n || k < 1 || k > n)
    throw InputError(fmt::format("--shard {}: {}", text, form));
}

}  // namespace vsfc
