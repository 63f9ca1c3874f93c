#include "vsfc/util/output.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "vsfc/util/errors.hpp"

namespace fs = std::filesystem;

namespace vsfc {

namespace {

/// Follows a chain of symbolic links (also a dangling one) to the path that would be written.
std::string follow_links(const std::string& path) {
  fs::path p = path;
  for (int hops = 0; hops < 40; ++hops) {
    std::error_code ec;
    if (!fs::is_symlink(fs::symlink_status(p, ec))) return p.string();
    const fs::path to = fs::read_symlink(p, ec);
    if (ec) return p.string();
    p = to.is_absolute() ? to : p.parent_path() / to;
  }
  throw InputError(fmt::format("{}: too many levels of symbolic links", path));
}

}  // namespace

namespace {

/// Paths under /dev and /proc (/dev/stdout, /dev/fd/N, /proc/self/fd/N) name a stream the caller
/// opened: they are written in place even when the stream is a regular file, which renaming
/// would detach from the caller.
bool names_a_stream(const std::string& path) {
  std::error_code ec;
  const std::string abs = fs::absolute(path, ec).lexically_normal().string();
  return abs.rfind("/dev/", 0) == 0 || abs.rfind("/proc/", 0) == 0;
}

/// The descriptor a path such as /dev/stdout, /dev/fd/3 or /proc/self/fd/3 names, or -1.
int named_descriptor(const std::string& path) {
  const std::string abs = fs::absolute(path).lexically_normal().string();
  if (abs == "/dev/stdout") return 1;
  if (abs == "/dev/stderr") return 2;
  for (const char* prefix : {"/dev/fd/", "/proc/self/fd/"}) {
    const std::string pre(prefix);
    if (abs.rfind(pre, 0) == 0 && abs.size() > pre.size() &&
        abs.find_first_not_of("0123456789", pre.size()) == std::string::npos &&
        abs.size() < pre.size() + 9)
      return std::stoi(abs.substr(pre.size()));
  }
  return -1;
}

/// Creates `tmp` exclusively: an existing file or a symbolic link planted at that name (by
/// another local user, in a shared folder) is never followed or truncated.
std::FILE* create_exclusive(const std::string& tmp, mode_t mode) {
  ::unlink(tmp.c_str());  // a stale temporary of a killed run (unlink never follows a link)
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, mode);
  if (fd < 0) return nullptr;
  std::FILE* f = ::fdopen(fd, "wb");
  if (!f) ::close(fd);
  return f;
}

}  // namespace

OutputFile::OutputFile(const std::string& path, std::string what, Temp temp)
    : path_(path), what_(std::move(what)) {
  if (path.empty()) throw InputError(fmt::format("{}: empty output path", what_));
  struct stat st {};
  const bool stream = names_a_stream(path);
  target_ = stream ? path : follow_links(path);
  const bool exists = ::stat(target_.c_str(), &st) == 0;
  if (exists && S_ISDIR(st.st_mode))
    throw InputError(fmt::format("{} {}: is a directory (expected a file name)", what_, path));
  in_place_ = stream || (exists && !S_ISREG(st.st_mode));
  if (in_place_) {
    writing_ = target_;
    // Our own stdout or another open descriptor is written through a duplicate, which shares
    // its offset: reopening it would truncate what was printed there already.
    const int fd = named_descriptor(path);
    if (fd >= 0) {
      std::fflush(stdout);
      std::fflush(stderr);
      const int dup = ::fcntl(fd, F_DUPFD_CLOEXEC, 3);
      f_ = dup >= 0 ? ::fdopen(dup, "wb") : nullptr;
      if (!f_ && dup >= 0) ::close(dup);
    } else {
      f_ = std::fopen(writing_.c_str(), "wb");
    }
  } else {
    writing_ = temp == Temp::Partial ? target_ + ".partial"
                                     : fmt::format("{}.tmp.{}", target_, ::getpid());
    keep_on_abort_ = temp == Temp::Partial;
    // A partial file is the evidence of an interrupted run (a run log after a fault): a new run
    // must not erase it.
    struct stat ps {};
    if (temp == Temp::Partial && ::lstat(writing_.c_str(), &ps) == 0 && S_ISREG(ps.st_mode))
      throw InputError(fmt::format(
          "{} {}: {} holds the rows of an interrupted run; read it (vsfc analyze), then move or "
          "delete it before reusing this name",
          what_, path, writing_));
    // A replaced file keeps its permissions; a new one gets the umask's.
    f_ = create_exclusive(writing_, exists ? (st.st_mode & 07777) : 0666);
  }
  if (!f_)
    throw RuntimeFailure(
        fmt::format("{} {}: cannot write {} ({})", what_, path, writing_, std::strerror(errno)));
  if (exists && !in_place_) (void)::fchmod(::fileno(f_), st.st_mode & 07777);
}

OutputFile::~OutputFile() {
  if (committed_ || !f_) return;
  std::fclose(f_);
  if (!in_place_ && !keep_on_abort_) std::remove(writing_.c_str());
}

void OutputFile::write(std::string_view text) {
  if (std::fwrite(text.data(), 1, text.size(), f_) != text.size())
    throw RuntimeFailure(
        fmt::format("{} {}: write failed ({})", what_, path_, std::strerror(errno)));
}

bool OutputFile::sync() {
  if (std::fflush(f_) != 0) return false;
  // fsync of a device or a FIFO is meaningless (EINVAL): only a regular file is synced.
  return in_place_ || ::fsync(::fileno(f_)) == 0;
}

void OutputFile::commit() {
  if (committed_) return;
  const bool ok = sync();
  const int err = errno;
  const bool closed = std::fclose(f_) == 0;
  f_ = nullptr;
  committed_ = true;
  if (!ok || !closed) {
    if (!in_place_) std::remove(writing_.c_str());
    throw RuntimeFailure(
        fmt::format("{} {}: write failed ({})", what_, path_, std::strerror(ok ? errno : err)));
  }
  if (in_place_) return;
  if (std::rename(writing_.c_str(), target_.c_str()) != 0) {
    const int e = errno;
    std::remove(writing_.c_str());
    throw RuntimeFailure(
        fmt::format("{} {}: cannot rename into place ({})", what_, path_, std::strerror(e)));
  }
}

void write_file_atomic(const std::string& path, const std::string& content) {
  OutputFile out(path, "output");
  out.write(content);
  out.commit();
}

namespace {

struct Identity {
  bool exists = false, regular = false;
  dev_t dev = 0;
  ino_t ino = 0;
  std::string name;  ///< normalised absolute path of a file that does not exist yet
};

Identity identify(const std::string& path) {
  Identity id;
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0) {
    id.exists = true;
    id.regular = S_ISREG(st.st_mode);
    id.dev = st.st_dev;
    id.ino = st.st_ino;
  } else {
    std::error_code ec;
    const fs::path p = fs::weakly_canonical(fs::absolute(follow_links(path)), ec);
    id.name = ec ? fs::absolute(path).lexically_normal().string() : p.string();
  }
  return id;
}

bool same(const Identity& a, const Identity& b) {
  if (a.exists != b.exists) return false;
  return a.exists ? a.dev == b.dev && a.ino == b.ino : a.name == b.name;
}

}  // namespace

void check_output_path(const NamedPath& p) {
  // Before any work: a directory or a missing folder would otherwise fail after a long run,
  // with the outputs before it already written.
  if (names_a_stream(p.path)) return;
  const fs::path target = follow_links(p.path);
  std::error_code ec;
  if (fs::is_directory(target, ec))
    throw InputError(fmt::format("{} {}: is a directory (expected a file name)", p.flag, p.path));
  const fs::path dir = fs::absolute(target, ec).parent_path();
  if (!fs::is_directory(dir, ec))
    throw InputError(
        fmt::format("{} {}: the folder {} does not exist", p.flag, p.path, dir.string()));
}

void check_distinct_paths(const std::vector<NamedPath>& inputs,
                          const std::vector<NamedPath>& outputs) {
  std::vector<std::pair<const NamedPath*, Identity>> in, out;
  for (const auto& p : inputs)
    if (!p.path.empty()) in.emplace_back(&p, identify(p.path));
  for (const auto& p : outputs) {
    if (p.path.empty()) continue;
    check_output_path(p);
    Identity id = identify(p.path);
    if (id.exists && !id.regular) continue;  // /dev/null may be named twice
    for (const auto& [q, qid] : in)
      if (same(id, qid))
        throw InputError(
            fmt::format("{} {}: is the same file as the input {} {}; refusing to "
                        "overwrite an input",
                        p.flag, p.path, q->flag, q->path));
    for (const auto& [q, qid] : out)
      if (same(id, qid))
        throw InputError(
            fmt::format("{} {}: is the same file as {} {}; two outputs of one "
                        "command must differ",
                        p.flag, p.path, q->flag, q->path));
    out.emplace_back(&p, id);
  }
}

}  // namespace vsfc
