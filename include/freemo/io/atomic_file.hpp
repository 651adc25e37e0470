// Whole-file writes that never leave a half-written file behind, and whole-file reads with clear errors (POSIX).
//
// write_file_atomically writes a uniquely named temporary file in the target's directory, fsyncs it, renames it over
// the target (atomic on POSIX file systems) and fsyncs the directory, so a reader, or the file after a crash, holds
// either the old contents or the new ones. On any failure before the rename the temporary file is removed, the old
// file is untouched, and freemo::io_error names the path, the step that failed and the system's reason. When the
// path is a symbolic link, the file it points to is replaced (the link stays a link).
//
// Temporary files are named ".NAME.tmp-PID-XXXXXXXXXXXXXXXX" beside the target. While one is written it is
// registered, so that SIGINT or SIGTERM can remove it (remove_temporaries_on_signals installs handlers that do,
// then end the process as the signal would); and a write of NAME removes the temporaries of NAME that a process
// killed outright (SIGKILL, power loss) left: those whose process no longer exists and which are over a minute old.
//
// read_file reads a regular file only (a device, pipe or socket is refused before anything is read, so /dev/zero
// cannot fill the memory and a FIFO cannot hang the reader) and at most a limit of bytes, each format its own
// (textgrid_max_bytes, ... beside each parser); the environment variable FREEMO_MAX_INPUT_MB, when set, replaces
// every format's limit, for inputs larger than the defaults allow.
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <string>
#include <string_view>
#include <system_error>

#include "freemo/core/error.hpp"
#include "freemo/core/random.hpp"

namespace freemo::io {

namespace detail {
inline std::string errno_text(int err) { return std::error_code(err, std::generic_category()).message(); }

[[noreturn]] inline void throw_io(std::string_view verb, const std::filesystem::path& path, std::string_view step,
                                  int err) {
  throw io_error("cannot " + std::string(verb) + " '" + path.string() + "': " + std::string(step) + ": " +
                 errno_text(err));
}

/// Closes a descriptor once, reporting the error of an explicit close.
struct Fd {
  int fd = -1;
  Fd() = default;
  explicit Fd(int f) : fd(f) {}
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
  int close() {
    const int r = ::close(fd);
    fd = -1;
    return r;
  }
};

/// A name no other writer uses at the same time: "PID-" and a mix of the time, a process-wide counter and an address.
inline std::string unique_suffix() {
  static std::atomic<std::uint64_t> counter{0};
  const auto now = static_cast<std::uint64_t>(std::chrono::steady_clock::now().time_since_epoch().count());
  std::uint64_t x = mix_seed(now ^ (static_cast<std::uint64_t>(::getpid()) << 32));
  x = mix_seed(x ^ counter.fetch_add(1) ^ reinterpret_cast<std::uintptr_t>(&counter));
  char buf[48];
  std::snprintf(buf, sizeof buf, "%lld-%016llx", static_cast<long long>(::getpid()),
                static_cast<unsigned long long>(x));
  return buf;
}

/// The temporary file of a write of `target`: ".NAME.tmp-PID-XXXXXXXXXXXXXXXX" in `dir`, plus `extension`.
inline std::filesystem::path temporary_path(const std::filesystem::path& dir, const std::filesystem::path& target,
                                            const std::string& extension = "") {
  std::string name(".");  // appended piece by piece: `"." + string` trips GCC 12's -Wrestrict (bug 105329)
  name += target.filename().string();
  name += ".tmp-";
  name += unique_suffix();
  name += extension;
  return dir / name;
}

/// Temporaries being written, for the signal handlers: a slot is 0 (free), 1 (being filled) or 2 (holds a path).
struct PendingTemporary {
  std::atomic<int> state{0};
  char path[4096] = {};
};
inline constexpr std::size_t pending_slots = 16;
inline PendingTemporary pending_temporaries[pending_slots];

/// Registers the temporary `p` while it is written (a slot index, or -1 when the path is too long or all slots are
/// taken: a signal then leaves that one behind, and a later write of the same target removes it).
inline int register_temporary(const std::filesystem::path& p) {
  const std::string& s = p.native();
  if (s.size() >= sizeof(PendingTemporary::path)) return -1;
  for (std::size_t i = 0; i < pending_slots; ++i) {
    int expected = 0;
    PendingTemporary& slot = pending_temporaries[i];
    if (!slot.state.compare_exchange_strong(expected, 1)) continue;
    s.copy(slot.path, s.size());
    slot.path[s.size()] = '\0';
    slot.state.store(2, std::memory_order_release);
    return static_cast<int>(i);
  }
  return -1;
}
inline void unregister_temporary(int slot) {
  if (slot >= 0) pending_temporaries[slot].state.store(0, std::memory_order_release);
}
/// Registration for one scope.
struct RegisteredTemporary {
  int slot;
  explicit RegisteredTemporary(const std::filesystem::path& p) : slot(register_temporary(p)) {}
  RegisteredTemporary(const RegisteredTemporary&) = delete;
  RegisteredTemporary& operator=(const RegisteredTemporary&) = delete;
  ~RegisteredTemporary() { unregister_temporary(slot); }
};

/// Removes the temporaries of writes of `target` in `dir` that a killed process left: named as temporary_path names
/// them, of a process that no longer exists, last written over a minute ago. Errors are ignored (this is tidying).
inline void remove_stale_temporaries(const std::filesystem::path& dir, const std::filesystem::path& target) {
  namespace fs = std::filesystem;
  const std::string prefix = "." + target.filename().string() + ".tmp-";
  std::error_code ec;
  fs::directory_iterator it(dir, ec), end;
  const auto now = fs::file_time_type::clock::now();
  for (; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.compare(0, prefix.size(), prefix) != 0) continue;
    long long pid = 0;
    std::size_t k = prefix.size();
    for (; k < name.size() && name[k] >= '0' && name[k] <= '9' && pid < (1LL << 40); ++k)
      pid = pid * 10 + (name[k] - '0');
    if (k == prefix.size() || k >= name.size() || name[k] != '-' || pid <= 0 || pid == ::getpid()) continue;
    if (::kill(static_cast<pid_t>(pid), 0) == 0 || errno != ESRCH) continue;  // alive, or not ours to judge
    std::error_code e2;
    const auto written = fs::last_write_time(it->path(), e2);
    if (e2 || now - written < std::chrono::minutes(1)) continue;
    fs::remove(it->path(), e2);
  }
}
}  // namespace detail

/// Removes the temporary files of the writes in progress (async-signal-safe: it only calls unlink).
inline void remove_pending_temporaries() noexcept {
  for (auto& slot : detail::pending_temporaries)
    if (slot.state.load(std::memory_order_acquire) == 2) ::unlink(slot.path);
}

/// Installs handlers of SIGINT and SIGTERM that remove the temporary files of the writes in progress and then end the
/// process as the signal would have (the default action, raised again). For programs; a library leaves signals alone.
inline void remove_temporaries_on_signals() {
  struct sigaction sa{};
  sa.sa_handler = [](int sig) {
    remove_pending_temporaries();
    ::raise(sig);  // SA_RESETHAND restored the default action; it runs when the handler returns
  };
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESETHAND;
  ::sigaction(SIGINT, &sa, nullptr);
  ::sigaction(SIGTERM, &sa, nullptr);
}

/// The file a path names once symbolic links are followed (the path itself when it is not a link): the one an
/// atomic write replaces, so that the link stays in place. io_error for a loop of links.
inline std::filesystem::path link_target(const std::filesystem::path& path) {
  std::filesystem::path p = path;
  for (int hops = 0;; ++hops) {
    std::error_code ec;
    if (!std::filesystem::is_symlink(std::filesystem::symlink_status(p, ec)) || ec) return p;
    if (hops >= 40) throw io_error("cannot write '" + path.string() + "': too many levels of symbolic links");
    const std::filesystem::path to = std::filesystem::read_symlink(p, ec);
    if (ec) detail::throw_io("write", path, "reading the symbolic link", ec.value());
    p = to.is_absolute() ? to : p.parent_path() / to;
  }
}

/// Replaces the file at `path` (or, when it is a symbolic link, the file the link points to) with `bytes`,
/// atomically (see the top of this header). Throws freemo::io_error.
inline void write_file_atomically(const std::filesystem::path& requested, std::string_view bytes) {
  if (!requested.has_filename()) throw io_error("cannot write '" + requested.string() + "': the path names no file");
  const std::filesystem::path path = link_target(requested);
  const std::filesystem::path dir = path.has_parent_path() ? path.parent_path() : std::filesystem::path(".");

  detail::remove_stale_temporaries(dir, path);
  // Temporary file beside the target: O_EXCL makes the name ours; mode 0666 lets the umask decide, as for any file.
  std::filesystem::path tmp;
  detail::Fd fd;
  for (int attempt = 0; fd.fd < 0; ++attempt) {
    tmp = detail::temporary_path(dir, path);
    fd.fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    const int err = errno;  // read before anything else can change it
    std::error_code dir_ec;
    if (fd.fd < 0 && err == ENOENT && !std::filesystem::is_directory(dir, dir_ec))
      throw io_error("cannot write '" + path.string() + "': the folder '" + dir.string() + "' does not exist");
    if (fd.fd < 0 && (err != EEXIST || attempt >= 100))
      detail::throw_io("write", path, "creating the temporary file '" + tmp.string() + "'", err);
  }
  const detail::RegisteredTemporary registered(tmp);
  auto fail = [&](const std::string& step, int err) {
    if (fd.fd >= 0) fd.close();
    ::unlink(tmp.c_str());
    detail::throw_io("write", path, step, err);
  };
  // Reads errno before building the message: an allocation is not guaranteed to leave errno alone.
  auto fail_errno = [&](const char* what) {
    const int err = errno;
    fail(std::string(what) + " (" + tmp.string() + ")", err);
  };

  const char* p = bytes.data();
  std::size_t left = bytes.size();
  while (left > 0) {
    const ::ssize_t n = ::write(fd.fd, p, left);
    if (n < 0) {
      const int err = errno;
      if (err == EINTR) continue;
      fail("writing the temporary file (" + tmp.string() + ")", err);
    }
    p += n;
    left -= static_cast<std::size_t>(n);
  }
  if (::fsync(fd.fd) != 0) fail_errno("flushing the temporary file to disk");
  if (fd.close() != 0) fail_errno("closing the temporary file");
  if (::rename(tmp.c_str(), path.c_str()) != 0) fail_errno("renaming the temporary file over it");

  // Make the rename itself durable. Some file systems cannot fsync a directory (EINVAL); the file is in place anyway.
  detail::Fd d(::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
  if (d.fd < 0) detail::throw_io("write", path, "opening its directory to flush it", errno);
  if (::fsync(d.fd) != 0) {
    const int err = errno;
    if (err != EINVAL && err != EROFS) detail::throw_io("write", path, "flushing its directory", err);
  }
}

/// The default limit of read_file: 1 GiB.
inline constexpr std::size_t default_max_input_bytes = std::size_t{1} << 30;

/// `max_bytes`, or FREEMO_MAX_INPUT_MB (a positive whole number of MiB) when the environment sets it; value_error
/// when it is set to anything else.
inline std::size_t input_limit(std::size_t max_bytes) {
  const char* env = std::getenv("FREEMO_MAX_INPUT_MB");
  if (!env || !*env) return max_bytes;
  char* end = nullptr;
  errno = 0;
  const unsigned long long mb = std::strtoull(env, &end, 10);
  if (errno != 0 || *end != '\0' || mb == 0 || mb > (std::numeric_limits<std::size_t>::max() >> 20) ||
      env[0] == '-')
    throw value_error("FREEMO_MAX_INPUT_MB must be a positive whole number of MiB, not '" + std::string(env) + "'");
  return static_cast<std::size_t>(mb) << 20;
}

/// The whole contents of the regular file at `path`, at most `max_bytes` (see the top of this header). Throws
/// freemo::io_error naming the path and the reason.
inline std::string read_file(const std::filesystem::path& path, std::size_t max_bytes = default_max_input_bytes) {
  const std::size_t limit = input_limit(max_bytes);
  // O_NONBLOCK: opening a FIFO without a writer returns at once (it is then refused as not a regular file).
  detail::Fd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK));
  if (fd.fd < 0) detail::throw_io("read", path, "opening it", errno);  // errno is read before the call
  struct stat st{};
  if (::fstat(fd.fd, &st) != 0) detail::throw_io("read", path, "querying its size", errno);
  if (S_ISDIR(st.st_mode)) detail::throw_io("read", path, "opening it", EISDIR);
  if (!S_ISREG(st.st_mode))
    throw io_error("cannot read '" + path.string() + "': it is not a regular file (a device, pipe or socket)");
  const auto too_large = [&](std::size_t bytes, bool exact) {
    return io_error("cannot read '" + path.string() + "': it holds " + (exact ? "" : "at least ") +
                    std::to_string(bytes) + " bytes, over the limit of " + std::to_string(limit) +
                    " bytes for this input (FREEMO_MAX_INPUT_MB raises it)");
  };
  if (st.st_size > 0 && static_cast<std::uintmax_t>(st.st_size) > limit)
    throw too_large(static_cast<std::size_t>(st.st_size), true);
  std::string out;
  if (st.st_size > 0) out.reserve(static_cast<std::size_t>(st.st_size));
  char buf[1 << 16];
  for (;;) {
    const ::ssize_t n = ::read(fd.fd, buf, sizeof buf);
    if (n < 0) {
      const int err = errno;
      if (err == EINTR) continue;
      detail::throw_io("read", path, "reading it", err);
    }
    if (n == 0) break;
    const std::size_t have = out.size() + static_cast<std::size_t>(n);
    if (have > limit) throw too_large(have, false);
    out.append(buf, static_cast<std::size_t>(n));
  }
  return out;
}

}  // namespace freemo::io
