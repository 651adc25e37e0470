// Praat TextGrid files (word and phone alignments): a reader for the long and the short text formats.
//
// FreeMo's inference reads the forced-aligned words of tier 1 ("words") of a TextGrid to place its keyword switch
// codes (official code src/nets/utils.py `parse_audio`, which uses the Python `textgrid` package); this header reads
// the same files. Format: Praat's "TextGrid file formats" manual page (ooTextFile, long ("xmin = 0") and short
// (values only) text forms). Both forms are the same sequence of values; the long form adds a label before each.
// The reader takes the values in order and, where a label is present, checks that it is the one Praat writes, so
// a file whose structure is wrong is reported at the line where it goes wrong.
//
// Encodings: UTF-8 (with or without a byte-order mark) and UTF-16 big- or little-endian with a byte-order mark (Praat
// writes UTF-16 when a label is not ASCII). Text comes back as UTF-8. Interval tiers ("IntervalTier") and point tiers
// ("TextTier") are read; Praat's binary and "chronological" formats are refused with a clear error.
//
// Line ends may be LF or CRLF (a CRLF inside a multi-line label is read as LF).
//
// Every malformed input is a freemo::format_error "<file>:<line>: <reason>"; an unreadable file is a freemo::io_error.
// Checked: the header, every count against the items present, numbers (finite), xmin <= xmax for the file, each tier
// and interval, intervals in time order without overlap, points in time order, nothing after the last tier.
#pragma once

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "freemo/core/error.hpp"
#include "freemo/io/atomic_file.hpp"

namespace freemo::text {

/// One labelled time interval [xmin, xmax) of an interval tier, in seconds.
struct Interval {
  double xmin = 0, xmax = 0;
  std::string text;  ///< UTF-8; empty for silence/pauses in forced alignments
};

/// One labelled point of a point tier ("TextTier"), in seconds.
struct Point {
  double time = 0;
  std::string mark;  ///< UTF-8
};

enum class TierKind { interval, point };

struct Tier {
  TierKind kind = TierKind::interval;
  std::string name;
  double xmin = 0, xmax = 0;
  std::vector<Interval> intervals;  ///< interval tiers only, in time order
  std::vector<Point> points;        ///< point tiers only, in time order
};

struct TextGrid {
  double xmin = 0, xmax = 0;  ///< the time domain of the whole file, seconds
  std::vector<Tier> tiers;    ///< in file order (Praat's tier 1 is tiers[0])
  bool long_format = true;    ///< which of Praat's two text forms the file was in

  /// The first tier called `name`, or nullptr.
  [[nodiscard]] const Tier* find_tier(std::string_view name) const {
    for (const auto& t : tiers)
      if (t.name == name) return &t;
    return nullptr;
  }
  /// The first tier called `name`; freemo::value_error when there is none.
  [[nodiscard]] const Tier& tier(std::string_view name) const {
    if (const Tier* t = find_tier(name)) return *t;
    throw value_error("TextGrid has no tier named '" + std::string(name) + "'");
  }
};

namespace detail {

[[noreturn]] inline void tg_fail(std::string_view source, std::size_t line, const std::string& why) {
  throw format_error(std::string(source) + ":" + std::to_string(line) + ": not a valid TextGrid: " + why);
}

/// `text` for a message: at most 40 characters, a longer one cut with "..." and its length given.
inline std::string excerpt(std::string_view text) {
  if (text.size() <= 40) return std::string(text);
  return std::string(text.substr(0, 37)) + "... (" + std::to_string(text.size()) + " characters)";
}

inline void append_utf8(std::string& out, char32_t c) {
  if (c < 0x80) {
    out += static_cast<char>(c);
  } else if (c < 0x800) {
    out += static_cast<char>(0xC0 | (c >> 6));
    out += static_cast<char>(0x80 | (c & 0x3F));
  } else if (c < 0x10000) {
    out += static_cast<char>(0xE0 | (c >> 12));
    out += static_cast<char>(0x80 | ((c >> 6) & 0x3F));
    out += static_cast<char>(0x80 | (c & 0x3F));
  } else {
    out += static_cast<char>(0xF0 | (c >> 18));
    out += static_cast<char>(0x80 | ((c >> 12) & 0x3F));
    out += static_cast<char>(0x80 | ((c >> 6) & 0x3F));
    out += static_cast<char>(0x80 | (c & 0x3F));
  }
}

/// Checks that `s` is well-formed UTF-8 (RFC 3629: no overlongs, no surrogates, at most U+10FFFF).
inline void check_utf8(std::string_view source, std::string_view s) {
  std::size_t line = 1;
  for (std::size_t i = 0; i < s.size();) {
    const auto b = static_cast<unsigned char>(s[i]);
    if (b == '\n') ++line;
    if (b < 0x80) {
      ++i;
      continue;
    }
    std::size_t n = 0;
    char32_t c = 0, min = 0;
    if ((b & 0xE0) == 0xC0) {
      n = 1, c = b & 0x1F, min = 0x80;
    } else if ((b & 0xF0) == 0xE0) {
      n = 2, c = b & 0x0F, min = 0x800;
    } else if ((b & 0xF8) == 0xF0) {
      n = 3, c = b & 0x07, min = 0x10000;
    } else {
      char hex[8];
      std::snprintf(hex, sizeof hex, "0x%02X", static_cast<unsigned>(b));
      tg_fail(source, line,
              std::string("invalid UTF-8 byte ") + hex + " (the reader takes UTF-8, or UTF-16 with a byte-order mark)");
    }
    for (std::size_t k = 1; k <= n; ++k) {
      if (i + k >= s.size()) tg_fail(source, line, "truncated UTF-8 sequence");
      const auto cb = static_cast<unsigned char>(s[i + k]);
      if ((cb & 0xC0) != 0x80) tg_fail(source, line, "invalid UTF-8 continuation byte");
      c = (c << 6) | (cb & 0x3F);
    }
    if (c < min || c > 0x10FFFF || (c >= 0xD800 && c <= 0xDFFF)) tg_fail(source, line, "invalid UTF-8 code point");
    i += n + 1;
  }
}

/// UTF-16 (after its byte-order mark) to UTF-8; surrogate pairs are combined, a lone surrogate is an error.
inline std::string utf16_to_utf8(std::string_view source, std::string_view bytes, bool big_endian) {
  if (bytes.size() % 2 != 0) tg_fail(source, 1, "UTF-16 file with an odd number of bytes (truncated?)");
  std::string out;
  out.reserve(bytes.size() / 2);
  std::size_t line = 1;
  auto unit = [&](std::size_t i) -> char32_t {
    const auto a = static_cast<unsigned char>(bytes[i]), b = static_cast<unsigned char>(bytes[i + 1]);
    return big_endian ? char32_t((a << 8) | b) : char32_t((b << 8) | a);
  };
  for (std::size_t i = 0; i < bytes.size(); i += 2) {
    char32_t c = unit(i);
    if (c >= 0xD800 && c <= 0xDBFF) {
      if (i + 2 >= bytes.size()) tg_fail(source, line, "UTF-16 high surrogate at the end of the file");
      const char32_t lo = unit(i + 2);
      if (lo < 0xDC00 || lo > 0xDFFF) tg_fail(source, line, "UTF-16 high surrogate without its low surrogate");
      c = 0x10000 + ((c - 0xD800) << 10) + (lo - 0xDC00);
      i += 2;
    } else if (c >= 0xDC00 && c <= 0xDFFF) {
      tg_fail(source, line, "UTF-16 low surrogate without its high surrogate");
    }
    if (c == '\n') ++line;
    append_utf8(out, c);
  }
  return out;
}

/// One value of the file: a quoted string, a number, or a flag (<exists>/<absent>), with the label before it on the
/// same line (long format: "xmin", "text", "intervals: size", "class"...; empty in the short format).
struct TgToken {
  enum Kind { string, number, flag } kind = number;
  std::string text;   // string contents (unescaped), number text, or flag text
  std::string label;  // normalised label: words joined by one space, '=' and trailing ':' removed
  std::size_t line = 0;
};

class TgLexer {
 public:
  TgLexer(std::string_view source, std::string_view s) : source_(source), s_(s) {}

  /// The next value, or nullopt at the end of the file.
  std::optional<TgToken> next() {
    std::string label;
    for (;;) {
      while (pos_ < s_.size()) {
        const char c = s_[pos_];
        if (c == '\n') {
          ++line_;
          label.clear();
          ++pos_;
        } else if (c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v') {
          ++pos_;
        } else {
          break;
        }
      }
      if (pos_ >= s_.size()) return std::nullopt;
      const char c = s_[pos_];
      if (c == '!') {  // Praat comment to the end of the line
        while (pos_ < s_.size() && s_[pos_] != '\n') ++pos_;
        continue;
      }
      if (c == '"') return string_token(std::move(label));
      if (c == '<') return flag_token(std::move(label));
      if (c == '-' || c == '+' || c == '.' || (c >= '0' && c <= '9')) return number_token(std::move(label));
      if (c == '[') {  // an index such as "item [1]:" or "intervals [3]:" belongs to the label
        const std::size_t end = s_.find_first_of("]\n", pos_);
        if (end == std::string_view::npos || s_[end] != ']') tg_fail(source_, line_, "unterminated '['");
        add_word(label, "[]");
        pos_ = end + 1;
        continue;
      }
      // A word of a label: letters, '?', ':', '='.
      const std::size_t start = pos_;
      while (pos_ < s_.size()) {
        const char d = s_[pos_];
        if (d == ' ' || d == '\t' || d == '\r' || d == '\n' || d == '"' || d == '<' || d == '[' || d == '!') break;
        ++pos_;
      }
      std::string_view word = s_.substr(start, pos_ - start);
      if (non_finite_word(word)) return TgToken{TgToken::number, std::string(word), std::move(label), line_};
      for (char ch : word)
        if (!(std::isalnum(static_cast<unsigned char>(ch)) || ch == '?' || ch == ':' || ch == '=' || ch == '_'))
          tg_fail(source_, line_, "unexpected text '" + excerpt(word) + "'");
      // Praat's labels ("intervals: size =") are a few words; a long run of text is not one.
      if (label.size() + word.size() > max_label_size)
        tg_fail(source_, line_, "unexpected text '" + excerpt(word) + "' where a label such as 'xmin =' belongs");
      while (!word.empty() && (word.back() == ':' || word.back() == '=')) word.remove_suffix(1);
      add_word(label, word);
    }
  }

  [[nodiscard]] std::size_t line() const { return line_; }

 private:
  TgToken string_token(std::string label) {
    TgToken t{TgToken::string, {}, std::move(label), line_};
    ++pos_;
    for (;;) {
      if (pos_ >= s_.size()) tg_fail(source_, t.line, "string not closed before the end of the file");
      const char c = s_[pos_++];
      if (c == '"') {
        if (pos_ < s_.size() && s_[pos_] == '"') {  // "" is an escaped quote
          t.text += '"';
          ++pos_;
          continue;
        }
        break;
      }
      if (c == '\r' && pos_ < s_.size() && s_[pos_] == '\n') continue;  // CRLF inside a label reads as LF
      if (c == '\n') ++line_;
      t.text += c;
    }
    return t;
  }

  TgToken flag_token(std::string label) {
    const std::size_t end = s_.find_first_of(">\n", pos_);
    if (end == std::string_view::npos || s_[end] != '>') tg_fail(source_, line_, "unterminated '<' flag");
    TgToken t{TgToken::flag, std::string(s_.substr(pos_, end + 1 - pos_)), std::move(label), line_};
    pos_ = end + 1;
    return t;
  }

  TgToken number_token(std::string label) {
    const std::size_t start = pos_;
    while (pos_ < s_.size()) {
      const char d = s_[pos_];
      if (d == ' ' || d == '\t' || d == '\r' || d == '\n' || d == '!') break;
      ++pos_;
    }
    return {TgToken::number, std::string(s_.substr(start, pos_ - start)), std::move(label), line_};
  }

  /// "nan", "inf", "infinity" in any case: a value (refused as not finite), not a word of a label.
  static bool non_finite_word(std::string_view w) {
    std::string lower(w);
    for (char& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return lower == "nan" || lower == "inf" || lower == "infinity";
  }

  static constexpr std::size_t max_label_size = 256;

  static void add_word(std::string& label, std::string_view word) {
    if (word.empty()) return;
    if (!label.empty()) label += ' ';
    label += word;
  }

  std::string_view source_, s_;
  std::size_t pos_ = 0, line_ = 1;
};

class TgParser {
 public:
  TgParser(std::string_view source, std::string_view text) : source_(source), lex_(source, text) {}

  TextGrid parse() {
    TextGrid g;
    const TgToken ft = expect(TgToken::string, "File type", "the file type \"ooTextFile\"");
    if (ft.text == "ooBinaryFile")
      tg_fail(source_, ft.line, "Praat binary TextGrids are not supported (save it as a text file in Praat)");
    if (ft.text != "ooTextFile")
      tg_fail(source_, ft.line, "file type is \"" + excerpt(ft.text) + "\", not \"ooTextFile\"");
    const TgToken oc = expect(TgToken::string, "Object class", "the object class \"TextGrid\"");
    if (oc.text != "TextGrid")
      tg_fail(source_, oc.line, "object class is \"" + excerpt(oc.text) + "\", not \"TextGrid\"");
    const TgToken x0 = expect(TgToken::number, "xmin", "the file's xmin");
    g.long_format = !x0.label.empty();
    g.xmin = number(x0, "the file's xmin");
    g.xmax = number(expect(TgToken::number, "xmax", "the file's xmax"), "the file's xmax");
    if (!(g.xmin <= g.xmax)) tg_fail(source_, x0.line, "the file's xmax is before its xmin");
    const TgToken ex = expect(TgToken::flag, "tiers?", "the tiers flag <exists> or <absent>");
    if (ex.text == "<absent>") {
      end_of_file();
      return g;
    }
    if (ex.text != "<exists>") tg_fail(source_, ex.line, "tiers flag is " + ex.text + ", not <exists> or <absent>");
    const std::size_t n_tiers = count(expect(TgToken::number, "size", "the number of tiers"), "the number of tiers");
    g.tiers.reserve(std::min<std::size_t>(n_tiers, 1024));
    for (std::size_t i = 0; i < n_tiers; ++i) g.tiers.push_back(tier(i));
    end_of_file();
    return g;
  }

 private:
  Tier tier(std::size_t index) {
    const std::string which = "tier " + std::to_string(index + 1);
    const TgToken cls = next_or_fail(which + "'s class (\"IntervalTier\" or \"TextTier\")");
    check(cls, TgToken::string, "class", which + "'s class");
    Tier t;
    if (cls.text == "IntervalTier") t.kind = TierKind::interval;
    else if (cls.text == "TextTier") t.kind = TierKind::point;
    else
      tg_fail(source_, cls.line,
              which + " has class \"" + excerpt(cls.text) + "\", not \"IntervalTier\" or \"TextTier\"");
    t.name = expect(TgToken::string, "name", which + "'s name").text;
    const std::string named = which + " ('" + excerpt(t.name) + "')";
    const TgToken tx0 = expect(TgToken::number, "xmin", named + "'s xmin");
    t.xmin = number(tx0, named + "'s xmin");
    t.xmax = number(expect(TgToken::number, "xmax", named + "'s xmax"), named + "'s xmax");
    if (!(t.xmin <= t.xmax)) tg_fail(source_, tx0.line, named + ": xmax is before xmin");
    const bool intervals = t.kind == TierKind::interval;
    const char* item = intervals ? "intervals" : "points";
    const TgToken sz = expect(TgToken::number, std::string(item) + " size", named + "'s number of " + item);
    const std::size_t n = count(sz, std::string("the number of ") + item);
    for (std::size_t k = 0; k < n; ++k) {
      const std::string what = std::string(intervals ? "interval " : "point ") + std::to_string(k + 1) + " of " +
                               std::to_string(n) + " of " + named;
      if (intervals) {
        Interval iv;
        const TgToken a = expect(TgToken::number, "xmin", what + ": xmin");
        iv.xmin = number(a, what + ": xmin");
        iv.xmax = number(expect(TgToken::number, "xmax", what + ": xmax"), what + ": xmax");
        iv.text = expect(TgToken::string, "text", what + ": text").text;
        if (!(iv.xmin <= iv.xmax)) tg_fail(source_, a.line, what + ": xmax is before xmin");
        if (!t.intervals.empty() && iv.xmin < t.intervals.back().xmax - time_tolerance)
          tg_fail(source_, a.line, what + ": starts before the previous interval ends");
        t.intervals.push_back(std::move(iv));
      } else {
        Point p;
        const TgToken a = expect(TgToken::number, "number|time", what + ": time");
        p.time = number(a, what + ": time");
        p.mark = expect(TgToken::string, "mark", what + ": mark").text;
        if (!t.points.empty() && p.time < t.points.back().time)
          tg_fail(source_, a.line, what + ": before the previous point");
        t.points.push_back(std::move(p));
      }
    }
    return t;
  }

  TgToken next_or_fail(const std::string& what) {
    auto t = lex_.next();
    if (!t) tg_fail(source_, lex_.line(), "the file ends where " + what + " should be");
    return *t;
  }

  /// The next value, which must be of `kind`; in the long format its label must end with `label`'s last word(s).
  TgToken expect(TgToken::Kind kind, const std::string& label, const std::string& what) {
    TgToken t = next_or_fail(what);
    check(t, kind, label, what);
    return t;
  }

  void check(const TgToken& t, TgToken::Kind kind, const std::string& label, const std::string& what) {
    if (t.kind != kind) {
      const char* names[] = {"a quoted string", "a number", "a flag"};
      tg_fail(source_, t.line,
              "expected " + what + " (" + names[kind] + "), found " + names[t.kind] + " " + shown(t));
    }
    if (!t.label.empty() && !label_matches(t.label, label))
      tg_fail(source_, t.line, "expected " + what + " labelled '" + label.substr(0, label.find('|')) + "', found label '" +
                   t.label + "'");
  }

  /// Long-format labels are the words before the value on its line, '=' and trailing ':' dropped, an index such as
  /// "[3]" shown as "[]": "intervals: size = 57" -> "intervals size". `expected` lists accepted labels separated by
  /// '|'; a label also matches when it ends with an accepted one ("xmin" for "xmin").
  static bool label_matches(const std::string& got, const std::string& expected) {
    std::size_t b = 0;
    for (;;) {
      const std::size_t e = expected.find('|', b);
      const std::string w = expected.substr(b, e == std::string::npos ? std::string::npos : e - b);
      if (got == w || (got.size() > w.size() && got.compare(got.size() - w.size(), w.size(), w) == 0 &&
                       got[got.size() - w.size() - 1] == ' '))
        return true;
      if (e == std::string::npos) return false;
      b = e + 1;
    }
  }

  static std::string shown(const TgToken& t) {
    return t.kind == TgToken::string ? "\"" + excerpt(t.text) + "\"" : excerpt(t.text);
  }

  double number(const TgToken& t, const std::string& what) {
    double v = 0;
    const char* b = t.text.data();
    const char* e = b + t.text.size();
    if (!t.text.empty() && *b == '+') ++b;
    const auto r = std::from_chars(b, e, v);
    if (r.ec != std::errc() || r.ptr != e)
      tg_fail(source_, t.line, what + " '" + excerpt(t.text) + "' is not a number");
    if (!std::isfinite(v)) tg_fail(source_, t.line, what + " '" + t.text + "' is not a finite number");
    return v;
  }

  std::size_t count(const TgToken& t, const std::string& what) {
    std::size_t v = 0;
    const auto r = std::from_chars(t.text.data(), t.text.data() + t.text.size(), v);
    if (r.ec != std::errc() || r.ptr != t.text.data() + t.text.size())
      tg_fail(source_, t.line, what + " '" + excerpt(t.text) + "' is not a non-negative integer");
    if (v > (std::size_t{1} << 40)) tg_fail(source_, t.line, what + " '" + excerpt(t.text) + "' is implausibly large");
    return v;
  }

  void end_of_file() {
    if (auto t = lex_.next())
      tg_fail(source_, t->line, "unexpected " + shown(*t) + " after the last tier (a count is too small?)");
  }

  static constexpr double time_tolerance = 1e-9;
  std::string_view source_;
  TgLexer lex_;
};

}  // namespace detail

/// The file's text as UTF-8: strips a UTF-8 byte-order mark, converts UTF-16 (BE/LE, with its byte-order mark),
/// and checks that UTF-8 is well formed. `source` names the file in errors.
inline std::string textgrid_text_as_utf8(std::string_view bytes, std::string_view source) {
  if (bytes.size() >= 2 && static_cast<unsigned char>(bytes[0]) == 0xFE && static_cast<unsigned char>(bytes[1]) == 0xFF)
    return detail::utf16_to_utf8(source, bytes.substr(2), true);
  if (bytes.size() >= 2 && static_cast<unsigned char>(bytes[0]) == 0xFF && static_cast<unsigned char>(bytes[1]) == 0xFE)
    return detail::utf16_to_utf8(source, bytes.substr(2), false);
  if (bytes.size() >= 3 && bytes.substr(0, 3) == "\xEF\xBB\xBF") bytes.remove_prefix(3);
  if (bytes.find('\0') != std::string_view::npos)
    detail::tg_fail(source, 1, "the file holds NUL bytes (UTF-16 without a byte-order mark, or binary data)");
  detail::check_utf8(source, bytes);
  return std::string(bytes);
}

/// Parses a TextGrid from the bytes of a file (any supported encoding). `source` names it in errors.
inline TextGrid parse_textgrid(std::string_view bytes, std::string_view source = "<memory>") {
  const std::string text = textgrid_text_as_utf8(bytes, source);
  return detail::TgParser(source, text).parse();
}

/// The largest TextGrid read_textgrid reads (io::read_file; FREEMO_MAX_INPUT_MB overrides it): hours of annotated
/// speech take a few MB.
inline constexpr std::size_t textgrid_max_bytes = std::size_t{16} << 20;

/// Reads the TextGrid file at `path`. Throws freemo::io_error (unreadable, not a regular file, over
/// textgrid_max_bytes) or freemo::format_error (malformed).
inline TextGrid read_textgrid(const std::filesystem::path& path) {
  const std::string bytes = io::read_file(path, textgrid_max_bytes);
  return parse_textgrid(bytes, path.string());
}

}  // namespace freemo::text
