#include "vsfc/util/errors.hpp"

#include <fmt/format.h>

#include <cmath>

namespace vsfc {

std::string key_where(const std::string& file, const std::map<std::string, std::string>& origin,
                      const std::string& key) {
  auto it = origin.find(key);
  if (it == origin.end()) return file.empty() ? "(command line)" : file;
  return it->second;
}

std::string KeyOrigins::where(const std::string& key) const {
  return key_where(file, key_origin, key);
}

std::string format_number(double v) {
  if (std::isnan(v)) return "nan";  // fmt prints the sign bit of a NaN ("-nan")
  return fmt::format("{}", v);
}

std::string clip_text(std::string_view s, size_t max_chars) {
  std::string out;
  for (const char ch : s.substr(0, max_chars))
    out += (static_cast<unsigned char>(ch) < 0x20 || ch == 0x7f) ? '?' : ch;
  if (s.size() > max_chars) out += fmt::format("... ({} characters)", s.size());
  return out;
}

}  // namespace vsfc
