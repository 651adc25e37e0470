// A library for LD_PRELOAD that makes one directory behave like a full or a read-only file system, for the tests in
// tests/faults/ where mounting a small or read-only file system is not permitted (a container without CAP_SYS_ADMIN).
//
//   FREEMO_FAULT_DIR=D         the directory; only files directly in D are affected (by the path given to the call)
//   FREEMO_FAULT=nospace:N     write() to files opened in D stores N bytes in all, then fails with ENOSPC
//   FREEMO_FAULT=readonly      open() for writing, creat(), rename(), unlink() and mkdir() in D fail with EROFS
//
// Without both variables every call is passed through unchanged.
#include <dlfcn.h>
#include <fcntl.h>
#include <limits.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/uio.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <string>

namespace {

enum class Fault { none, nospace, readonly };

struct Config {
  Fault fault = Fault::none;
  unsigned long long budget = 0;  // bytes a nospace fault lets through
  std::string dir;                // real path of FREEMO_FAULT_DIR
};

const Config& config() {
  static const Config c = [] {
    Config r;
    const char* dir = getenv("FREEMO_FAULT_DIR");
    const char* fault = getenv("FREEMO_FAULT");
    char real[PATH_MAX];
    if (!dir || !fault || !realpath(dir, real)) return r;
    r.dir = real;
    if (strncmp(fault, "nospace:", 8) == 0) {
      r.fault = Fault::nospace;
      r.budget = strtoull(fault + 8, nullptr, 10);
    } else if (strcmp(fault, "readonly") == 0) {
      r.fault = Fault::readonly;
    }
    return r;
  }();
  return c;
}

/// Whether `path` names an entry directly in the fault directory.
bool in_fault_dir(const char* path) {
  const Config& c = config();
  if (c.fault == Fault::none || !path) return false;
  std::string parent(path);
  const auto slash = parent.find_last_of('/');
  parent = slash == std::string::npos ? "." : slash == 0 ? "/" : parent.substr(0, slash);
  char real[PATH_MAX];
  return realpath(parent.c_str(), real) && c.dir == real;
}

constexpr int max_fds = 4096;
std::atomic<bool> tracked[max_fds];            // descriptors open on files in the fault directory
std::atomic<unsigned long long> written{0};    // bytes written to them so far

template <class F>
F real(const char* name) {
  return reinterpret_cast<F>(dlsym(RTLD_NEXT, name));
}

bool refuses_creation(const char* path, int flags) {
  return config().fault == Fault::readonly && (flags & (O_WRONLY | O_RDWR | O_CREAT | O_TRUNC)) &&
         in_fault_dir(path);
}

int track(int fd, const char* path) {
  if (fd >= 0 && fd < max_fds && config().fault == Fault::nospace && in_fault_dir(path)) tracked[fd] = true;
  return fd;
}

int refuse(int err) {
  errno = err;
  return -1;
}

/// How many of `count` bytes a write to `fd` may store; 0 with errno ENOSPC when the budget is spent.
size_t allowance(int fd, size_t count) {
  if (fd < 0 || fd >= max_fds || !tracked[fd] || count == 0) return count;
  const unsigned long long budget = config().budget;
  unsigned long long used = written.load();
  for (;;) {
    const unsigned long long left = used < budget ? budget - used : 0;
    const unsigned long long n = count < left ? count : left;
    if (n == 0) {
      errno = ENOSPC;
      return 0;
    }
    if (written.compare_exchange_weak(used, used + n)) return static_cast<size_t>(n);
  }
}

mode_t mode_argument(int flags, va_list ap) {
  return (flags & O_CREAT) || (flags & O_TMPFILE) == O_TMPFILE ? static_cast<mode_t>(va_arg(ap, int)) : 0;
}

}  // namespace

extern "C" {

int open(const char* path, int flags, ...) {
  va_list ap;
  va_start(ap, flags);
  const mode_t mode = mode_argument(flags, ap);
  va_end(ap);
  if (refuses_creation(path, flags)) return refuse(EROFS);
  return track(real<int (*)(const char*, int, ...)>("open")(path, flags, mode), path);
}

int open64(const char* path, int flags, ...) {
  va_list ap;
  va_start(ap, flags);
  const mode_t mode = mode_argument(flags, ap);
  va_end(ap);
  if (refuses_creation(path, flags)) return refuse(EROFS);
  return track(real<int (*)(const char*, int, ...)>("open64")(path, flags, mode), path);
}

// openat with a directory descriptor and a relative path is passed through (the kit opens by full path).
static int open_at(const char* real_name, int dirfd, const char* path, int flags, mode_t mode) {
  const bool by_path = dirfd == AT_FDCWD || path[0] == '/';
  if (by_path && refuses_creation(path, flags)) return refuse(EROFS);
  const int fd = real<int (*)(int, const char*, int, ...)>(real_name)(dirfd, path, flags, mode);
  return by_path ? track(fd, path) : fd;
}

int openat(int dirfd, const char* path, int flags, ...) {
  va_list ap;
  va_start(ap, flags);
  const mode_t mode = mode_argument(flags, ap);
  va_end(ap);
  return open_at("openat", dirfd, path, flags, mode);
}

int openat64(int dirfd, const char* path, int flags, ...) {
  va_list ap;
  va_start(ap, flags);
  const mode_t mode = mode_argument(flags, ap);
  va_end(ap);
  return open_at("openat64", dirfd, path, flags, mode);
}

int creat(const char* path, mode_t mode) { return open(path, O_WRONLY | O_CREAT | O_TRUNC, mode); }
int creat64(const char* path, mode_t mode) { return open64(path, O_WRONLY | O_CREAT | O_TRUNC, mode); }

int close(int fd) {
  if (fd >= 0 && fd < max_fds) tracked[fd] = false;
  return real<int (*)(int)>("close")(fd);
}

ssize_t write(int fd, const void* buf, size_t count) {
  const size_t n = allowance(fd, count);
  if (n == 0 && count != 0) return -1;
  return real<ssize_t (*)(int, const void*, size_t)>("write")(fd, buf, n);
}

// One write() per buffer, so the budget applies as to write() (a short count is legal for writev too).
ssize_t writev(int fd, const struct iovec* iov, int iovcnt) {
  if (fd < 0 || fd >= max_fds || !tracked[fd])
    return real<ssize_t (*)(int, const struct iovec*, int)>("writev")(fd, iov, iovcnt);
  ssize_t total = 0;
  for (int i = 0; i < iovcnt; ++i) {
    const ssize_t n = write(fd, iov[i].iov_base, iov[i].iov_len);
    if (n < 0) return total > 0 ? total : -1;
    total += n;
    if (static_cast<size_t>(n) < iov[i].iov_len) break;
  }
  return total;
}

int rename(const char* from, const char* to) {
  if (config().fault == Fault::readonly && (in_fault_dir(from) || in_fault_dir(to))) return refuse(EROFS);
  return real<int (*)(const char*, const char*)>("rename")(from, to);
}

int unlink(const char* path) {
  if (config().fault == Fault::readonly && in_fault_dir(path)) return refuse(EROFS);
  return real<int (*)(const char*)>("unlink")(path);
}

int mkdir(const char* path, mode_t mode) {
  if (config().fault == Fault::readonly && in_fault_dir(path)) return refuse(EROFS);
  return real<int (*)(const char*, mode_t)>("mkdir")(path, mode);
}

}  // extern "C"
