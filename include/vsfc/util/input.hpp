#pragma once
// Reading input files (cases, URDFs, logs) with a size bound: /dev/zero or a runaway file must
// not grow memory without limit, and a directory is not a file.
#include <cstddef>
#include <string>

namespace vsfc {

inline constexpr size_t kMaxCaseBytes = 16u << 20;  ///< case files and URDFs: 16 MiB

/// The whole content of `path`; throws InputError naming `what` and the path if it is a
/// directory, cannot be opened, or is longer than `max_bytes`.
std::string read_text_file(const std::string& path, const std::string& what, size_t max_bytes);

}  // namespace vsfc
