#include "vsfc/util/input.hpp"

#include <fmt/format.h>

#include <filesystem>
#include <fstream>

#include "vsfc/util/errors.hpp"

namespace vsfc {

std::string read_text_file(const std::string& path, const std::string& what, size_t max_bytes) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    throw InputError(fmt::format("{}: is a directory (expected a {})", path, what));
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(fmt::format("{}: cannot open {}", path, what));
  // Read in chunks up to the bound, so a device or a FIFO that never ends is refused too.
  std::string out;
  char buf[65536];
  while (in) {
    in.read(buf, sizeof buf);
    out.append(buf, static_cast<size_t>(in.gcount()));
    if (out.size() > max_bytes)
      throw InputError(fmt::format("{}: {} larger than {} MiB; allowed at most {} bytes", path,
                                   what, max_bytes >> 20, max_bytes));
  }
  if (in.bad()) throw InputError(fmt::format("{}: reading the {} failed", path, what));
  return out;
}

}  // namespace vsfc
