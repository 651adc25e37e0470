// Running an external program (ffmpeg, ffprobe) from the render code, POSIX only: finding it on PATH, feeding its
// standard input through a socket (so a program that dies early gives EPIPE from send(MSG_NOSIGNAL), never a
// SIGPIPE that would kill the caller), collecting its output in a temporary file, and waiting for it.
#pragma once

#include <fcntl.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/io/atomic_file.hpp"

extern char** environ;

namespace freemo::render {

/// The full path of executable `name` found on PATH (or `name` itself when it holds a '/'), or "" when none.
inline std::string find_program(std::string_view name) {
  auto executable = [](const std::string& p) {
    struct stat st {};
    return ::stat(p.c_str(), &st) == 0 && S_ISREG(st.st_mode) && ::access(p.c_str(), X_OK) == 0;
  };
  if (name.find('/') != std::string_view::npos) return executable(std::string(name)) ? std::string(name) : "";
  const char* path = std::getenv("PATH");
  std::string_view rest = path && *path ? path : "/usr/local/bin:/usr/bin:/bin";
  while (true) {
    const auto colon = rest.find(':');
    std::string dir(rest.substr(0, colon));
    if (dir.empty()) dir = ".";
    const std::string candidate = dir + "/" + std::string(name);
    if (executable(candidate)) return candidate;
    if (colon == std::string_view::npos) return "";
    rest.remove_prefix(colon + 1);
  }
}

/// A running child process whose standard input we write and whose stdout+stderr go to a temporary file.
class ChildProcess {
 public:
  /// Starts argv[0] (a path) with the arguments; io_error when it cannot be started.
  explicit ChildProcess(const std::vector<std::string>& argv, bool feed_stdin = true) {
    if (argv.empty()) throw value_error("ChildProcess: no program");
    const char* tmp = std::getenv("TMPDIR");
    log_path_ = std::string(tmp && *tmp ? tmp : "/tmp") + "/freemo-child-XXXXXX";
    std::vector<char> tmpl(log_path_.begin(), log_path_.end());
    tmpl.push_back('\0');
    log_fd_ = ::mkostemp(tmpl.data(), O_CLOEXEC);
    if (log_fd_ < 0) throw io_error("cannot create a temporary log file: " + io::detail::errno_text(errno));
    log_path_ = tmpl.data();
    int sv[2] = {-1, -1};
    if (feed_stdin && ::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, sv) != 0) {
      cleanup_log();
      throw io_error("cannot create a pipe to " + argv[0] + ": " + io::detail::errno_text(errno));
    }
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    if (feed_stdin) posix_spawn_file_actions_adddup2(&fa, sv[1], 0);
    else posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
    posix_spawn_file_actions_adddup2(&fa, log_fd_, 1);
    posix_spawn_file_actions_adddup2(&fa, log_fd_, 2);
    std::vector<char*> args;
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    const int rc = ::posix_spawn(&pid_, argv[0].c_str(), &fa, nullptr, args.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    if (feed_stdin) ::close(sv[1]);
    if (rc != 0) {
      if (feed_stdin) ::close(sv[0]);
      cleanup_log();
      throw io_error("cannot run " + argv[0] + ": " + io::detail::errno_text(rc));
    }
    in_fd_ = feed_stdin ? sv[0] : -1;
    name_ = argv[0];
  }
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;
  ~ChildProcess() {
    if (in_fd_ >= 0) ::close(in_fd_);
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      int status = 0;
      while (::waitpid(pid_, &status, 0) < 0 && errno == EINTR) {
      }
    }
    cleanup_log();
  }

  /// Writes all bytes to the child's standard input; false when the child stopped reading (it exited).
  bool write(const void* data, std::size_t size) {
    const char* p = static_cast<const char*>(data);
    while (size > 0) {
      const ssize_t n = ::send(in_fd_, p, size, MSG_NOSIGNAL);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0 && (errno == EPIPE || errno == ECONNRESET)) return false;
      if (n < 0) throw io_error("cannot write to " + name_ + ": " + io::detail::errno_text(errno));
      p += n;
      size -= static_cast<std::size_t>(n);
    }
    return true;
  }

  /// Closes standard input, waits, and returns the exit status (128 + signal when killed).
  int finish() {
    if (in_fd_ >= 0) {
      ::close(in_fd_);
      in_fd_ = -1;
    }
    int status = 0;
    while (::waitpid(pid_, &status, 0) < 0) {
      if (errno != EINTR) throw io_error("cannot wait for " + name_ + ": " + io::detail::errno_text(errno));
    }
    pid_ = -1;
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
  }

  /// What the child wrote to stdout and stderr so far.
  std::string output() const {
    try {
      return io::read_file(log_path_);
    } catch (const std::exception&) {
      return "";
    }
  }

  /// The last non-empty line of output() (for one-line error messages).
  std::string last_line() const {
    std::string s = output();
    while (!s.empty() && (s.back() == '\n' || s.back() == '\r' || s.back() == ' ')) s.pop_back();
    const auto nl = s.find_last_of("\r\n");
    return nl == std::string::npos ? s : s.substr(nl + 1);
  }

 private:
  void cleanup_log() {
    if (log_fd_ >= 0) ::close(log_fd_);
    log_fd_ = -1;
    if (!log_path_.empty() && log_path_.find("XXXXXX") == std::string::npos) ::unlink(log_path_.c_str());
  }

  pid_t pid_ = -1;
  int in_fd_ = -1;
  int log_fd_ = -1;
  std::string log_path_;
  std::string name_;
};

/// Runs a program to completion with no input and returns {exit status, stdout+stderr}.
inline std::pair<int, std::string> run_program(const std::vector<std::string>& argv) {
  ChildProcess p(argv, false);
  const int rc = p.finish();
  return {rc, p.output()};
}

}  // namespace freemo::render
