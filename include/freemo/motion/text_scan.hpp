// Line-aware scanning of text files (BVH, CSV): tokens with their line numbers, strict number parsing, and
// freemo::format_error messages of the form "<file>:<line>: <reason>".
#pragma once

#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "freemo/core/error.hpp"

namespace freemo::motion::detail {

[[noreturn]] inline void fail_at(const std::string& source, std::size_t line, const std::string& why) {
  throw format_error(source + ":" + std::to_string(line) + ": " + why);
}

/// Shortens a token for an error message.
inline std::string quote(std::string_view s) {
  if (s.size() > 40) return "'" + std::string(s.substr(0, 40)) + "...'";
  return "'" + std::string(s) + "'";
}

/// A finite number written as a whole token ("1", "-2.5e-3", "+4"); nullopt-like via bool.
inline bool parse_double(std::string_view s, double& out) {
  if (!s.empty() && s[0] == '+') s.remove_prefix(1);
  if (s.empty() || s[0] == '+') return false;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), out);
  return r.ec == std::errc() && r.ptr == s.data() + s.size() && std::isfinite(out);
}

/// A non-negative integer token (no sign, no fraction), at most `max`.
inline bool parse_count(std::string_view s, std::uint64_t max, std::uint64_t& out) {
  if (s.empty()) return false;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), out);
  return r.ec == std::errc() && r.ptr == s.data() + s.size() && out <= max;
}

inline bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v'; }

/// The text split into lines (without '\n'; a trailing '\r' is whitespace anyway), numbered from 1.
class Lines {
 public:
  explicit Lines(std::string_view text) {
    std::size_t start = 0;
    while (start <= text.size()) {
      const std::size_t end = text.find('\n', start);
      if (end == std::string_view::npos) {
        if (start < text.size()) lines_.push_back(text.substr(start));
        break;
      }
      lines_.push_back(text.substr(start, end - start));
      start = end + 1;
    }
  }
  std::size_t size() const { return lines_.size(); }
  std::string_view operator[](std::size_t i) const { return lines_[i]; }

 private:
  std::vector<std::string_view> lines_;
};

/// Whitespace-separated tokens of one line.
inline std::vector<std::string_view> split_ws(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && is_space(line[i])) ++i;
    const std::size_t b = i;
    while (i < line.size() && !is_space(line[i])) ++i;
    if (i > b) out.push_back(line.substr(b, i - b));
  }
  return out;
}

inline std::string_view trim(std::string_view s) {
  while (!s.empty() && is_space(s.front())) s.remove_prefix(1);
  while (!s.empty() && is_space(s.back())) s.remove_suffix(1);
  return s;
}

/// A cursor over the tokens of `Lines`, across line breaks, that knows the line of each token.
class Tokens {
 public:
  Tokens(const Lines& lines, std::string source) : lines_(lines), source_(std::move(source)) {}

  const std::string& source() const { return source_; }
  /// Line number (from 1) of the next token, or of the end of the text.
  std::size_t line() {
    skip();
    return line_ < lines_.size() ? line_ + 1 : lines_.size();
  }
  bool at_end() {
    skip();
    return line_ >= lines_.size();
  }
  /// The next token; format_error "unexpected end of file, expected <what>" at the end.
  std::string_view next(const char* what) {
    skip();
    if (line_ >= lines_.size())
      fail_at(source_, lines_.size(), std::string("unexpected end of file, expected ") + what);
    const std::string_view l = lines_[line_];
    const std::size_t b = pos_;
    while (pos_ < l.size() && !is_space(l[pos_])) ++pos_;
    last_line_ = line_ + 1;
    return l.substr(b, pos_ - b);
  }
  /// The rest of the current line of the last token, trimmed; moves to the next line.
  std::string_view rest_of_line() {
    if (line_ >= lines_.size()) return {};
    const std::string_view r = trim(lines_[line_].substr(pos_));
    ++line_;
    pos_ = 0;
    return r;
  }
  /// Line of the token returned last.
  std::size_t last_line() const { return last_line_; }
  /// Index (from 0) of the line the cursor is on; after rest_of_line(), the first line not yet read.
  std::size_t line_index() const { return line_; }
  double number(const char* what) {
    const std::string_view t = next(what);
    double v = 0;
    if (!parse_double(t, v)) fail_at(source_, last_line_, std::string("expected ") + what + ", found " + quote(t));
    return v;
  }
  [[noreturn]] void fail(const std::string& why) const { fail_at(source_, last_line_, why); }

 private:
  void skip() {
    while (line_ < lines_.size()) {
      const std::string_view l = lines_[line_];
      while (pos_ < l.size() && is_space(l[pos_])) ++pos_;
      if (pos_ < l.size()) return;
      ++line_;
      pos_ = 0;
    }
  }
  const Lines& lines_;
  std::string source_;
  std::size_t line_ = 0, pos_ = 0, last_line_ = 1;
};

/// A number as text that reads back to the same value: %.9g for float, %.17g for double.
template <class T>
std::string number_text(T v) {
  char buf[40];
  const int n = std::snprintf(buf, sizeof buf, sizeof(T) <= 4 ? "%.9g" : "%.17g", static_cast<double>(v));
  return std::string(buf, static_cast<std::size_t>(n > 0 ? n : 0));
}

}  // namespace freemo::motion::detail
