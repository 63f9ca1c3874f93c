#pragma once
// Output files. A regular file (or a path that does not exist yet) is written to a temporary
// sibling and renamed over its target on commit, so a failure or a kill never leaves a
// half-written file and the previous content survives. A symbolic link is followed: its target is
// replaced, the link is kept. Anything that is not a regular file (a character device such as
// /dev/null or /dev/full, a FIFO, a socket) and any path under /dev or /proc (/dev/stdout, which
// may be a redirected regular file) is written in place and never replaced. A directory is
// refused (exit 2). Temporaries are created with O_EXCL | O_NOFOLLOW: a link planted at their
// name is never followed.
#include <cstdio>
#include <string>
#include <string_view>
#include <vector>

namespace vsfc {

/// An output being written. Without commit() the destructor removes the temporary file (a
/// partial sibling, see Temp::Partial, is kept: it is the evidence of an interrupted run).
class OutputFile {
 public:
  enum class Temp {
    Private,  ///< PATH.tmp.PID, removed when not committed
    Partial,  ///< PATH.partial, kept after a kill or a failure (a run log's synced rows)
  };
  /// Opens the output; throws InputError for a directory or an unusable path, RuntimeFailure
  /// when the file cannot be created. `what` names the output in messages ("-o", "--report").
  OutputFile(const std::string& path, std::string what = "output", Temp temp = Temp::Private);
  ~OutputFile();
  OutputFile(const OutputFile&) = delete;
  OutputFile& operator=(const OutputFile&) = delete;

  std::FILE* stream() const { return f_; }
  /// Appends; throws RuntimeFailure on a write error (a full disk, say).
  void write(std::string_view text);
  /// Flushes the C stream and fsyncs the file: everything written so far is on disk.
  bool sync();
  /// Syncs, closes and (for a regular file) renames the temporary over the target.
  void commit();
  /// True when the output is written in place (not a regular file).
  bool in_place() const { return in_place_; }
  /// The file being written (the temporary, or the target when in place).
  const std::string& writing_path() const { return writing_; }
  /// The final target (after following symbolic links).
  const std::string& target() const { return target_; }

 private:
  std::string path_, what_, target_, writing_;
  std::FILE* f_ = nullptr;
  bool in_place_ = false, committed_ = false, keep_on_abort_ = false;
};

/// Writes `content` to `path` as an OutputFile (atomically for regular files); throws
/// RuntimeFailure naming the path on error.
void write_file_atomic(const std::string& path, const std::string& content);

/// One file a command reads or writes, named by the flag that gave it.
struct NamedPath {
  std::string flag;  ///< "CASE", "-o", "--report", ...
  std::string path;  ///< empty: not given (ignored)
};

/// Refuses (InputError, exit 2) an output that is the same file as an input or as another output
/// of the same command (after following links; "." and ".." resolved). Non-regular outputs
/// (/dev/null) may repeat.
/// Also checks each output up front (check_output_path).
void check_distinct_paths(const std::vector<NamedPath>& inputs,
                          const std::vector<NamedPath>& outputs);

/// Refuses (InputError, exit 2) an output that is a directory or lies in a folder that does not
/// exist, naming the flag: checked before any work, not after a long run.
void check_output_path(const NamedPath& p);

}  // namespace vsfc
