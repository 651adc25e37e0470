// Whole-file writes that never leave a half-written file behind, and whole-file reads with clear errors (POSIX).
//
// write_file_atomically writes a uniquely named temporary file in the target's directory, fsyncs it, renames it over
// the target (atomic on POSIX file systems) and fsyncs the directory, so a reader, or the file after a crash, holds
// either the old contents or the new ones. On any failure before the rename the temporary file is removed, the old
// file is untouched, and freemo::io_error names the path, the step that failed and the system's reason.
#pragma once

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <filesystem>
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

/// A name no other writer uses at the same time: pid, time, a process-wide counter and an address, mixed.
inline std::string unique_suffix() {
  static std::atomic<std::uint64_t> counter{0};
  const auto now = static_cast<std::uint64_t>(std::chrono::steady_clock::now().time_since_epoch().count());
  std::uint64_t x = mix_seed(now ^ (static_cast<std::uint64_t>(::getpid()) << 32));
  x = mix_seed(x ^ counter.fetch_add(1) ^ reinterpret_cast<std::uintptr_t>(&counter));
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(x));
  return buf;
}
}  // namespace detail

/// Replaces the file at `path` with `bytes`, atomically (see the top of this header). Throws freemo::io_error.
inline void write_file_atomically(const std::filesystem::path& path, std::string_view bytes) {
  const std::filesystem::path dir = path.has_parent_path() ? path.parent_path() : std::filesystem::path(".");
  if (!path.has_filename()) throw io_error("cannot write '" + path.string() + "': the path names no file");

  // Temporary file beside the target: O_EXCL makes the name ours; mode 0666 lets the umask decide, as for any file.
  std::filesystem::path tmp;
  detail::Fd fd;
  for (int attempt = 0; fd.fd < 0; ++attempt) {
    std::string name(".");  // appended piece by piece: `"." + string` trips GCC 12's -Wrestrict (bug 105329)
    name += path.filename().string();
    name += ".tmp-";
    name += detail::unique_suffix();
    tmp = dir / name;
    fd.fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    const int err = errno;  // read before anything else can change it
    if (fd.fd < 0 && (err != EEXIST || attempt >= 100))
      detail::throw_io("write", path, "creating the temporary file '" + tmp.string() + "'", err);
  }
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

/// The whole contents of the file at `path`. Throws freemo::io_error naming the path and the reason.
inline std::string read_file(const std::filesystem::path& path) {
  detail::Fd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
  if (fd.fd < 0) detail::throw_io("read", path, "opening it", errno);  // errno is read before the call
  struct stat st{};
  if (::fstat(fd.fd, &st) != 0) detail::throw_io("read", path, "querying its size", errno);
  if (S_ISDIR(st.st_mode)) detail::throw_io("read", path, "opening it", EISDIR);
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
    out.append(buf, static_cast<std::size_t>(n));
  }
  return out;
}

}  // namespace freemo::io
