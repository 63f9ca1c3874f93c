#pragma once
// Error types and the CLI exit-status contract.
#include <map>
#include <stdexcept>
#include <string>
#include <string_view>

namespace vsfc {

/// Exit statuses of every vsfc subcommand (documented in the README and --help).
enum ExitCode : int {
  kExitOk = 0,             ///< success
  kExitCheckFailed = 1,    ///< a check or a verification failed
  kExitBadInput = 2,       ///< bad usage or bad input (case file, URDF, command line)
  kExitRuntime = 3,        ///< runtime failure (integrator, robot fault)
  kExitNotApplicable = 4,  ///< verify --certify: the case breaks an assumption of the certificate
};

/// Bad input: a message that names where (file, line, key), what (value) and what is allowed.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A failure while running (numerics, I/O on outputs, robot).
class RuntimeFailure : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Where the keys of an input came from, so that a module that validates typed parameters can
/// name the key's file and line without knowing the case document.
struct KeyOrigins {
  std::string file;                               ///< the input file ("": built-in defaults)
  std::map<std::string, std::string> key_origin;  ///< dotted key -> "file:line" or "--set"
  /// "file:line" or "--set" for a key; the file itself (or "(command line)") when not recorded.
  std::string where(const std::string& key) const;
};

/// The same lookup for a file and a key -> origin table held elsewhere (the case document).
std::string key_where(const std::string& file, const std::map<std::string, std::string>& origin,
                      const std::string& key);

/// Formats a double for messages: shortest text that round-trips, "nan", "inf".
std::string format_number(double v);

/// A user-given text for a message: at most `max_chars` characters (then "... (N characters)"),
/// control characters shown as '?', so a message never carries a 300-digit value or a newline.
std::string clip_text(std::string_view s, size_t max_chars = 48);

}  // namespace vsfc
