// What every fuzz harness of tests/fuzz/ shares: its entry point's name, the view of the input, and the rule that the
// kit's own exceptions (freemo::error and everything derived from it: format_error, io_error, value_error,
// shape_error) are how a parser refuses an input. Anything else that leaves a harness (std::bad_alloc,
// std::out_of_range, a library's own exception), a crash, a sanitizer report or a hang is a finding.
//
// Built with -fsanitize=fuzzer (FREEMO_BUILD_FUZZERS=ON) the entry point is libFuzzer's LLVMFuzzerTestOneInput.
// The replay program (fuzz_replay, the normal build) links every harness into one executable: each harness is
// compiled with FREEMO_FUZZ_ENTRY=fuzz_<name> and FREEMO_FUZZ_NAME="<name>" and registers itself under that name.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string_view>

#include "freemo/core/error.hpp"

#ifndef FREEMO_FUZZ_ENTRY
#define FREEMO_FUZZ_ENTRY LLVMFuzzerTestOneInput
#endif

namespace freemo::fuzz {

using Entry = int (*)(const std::uint8_t*, std::size_t);

/// Records a harness for the replay program (defined in replay_main.cpp).
bool register_harness(const char* name, Entry entry);

/// The input as the byte string the parsers take.
inline std::string_view bytes_of(const std::uint8_t* data, std::size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

/// Runs `parse`; a kit exception is an expected outcome and is swallowed, anything else propagates.
template <class Parse>
void expect_kit_errors(Parse&& parse) {
  try {
    parse();
  } catch (const freemo::error&) {
  }
}

}  // namespace freemo::fuzz

extern "C" int FREEMO_FUZZ_ENTRY(const std::uint8_t* data, std::size_t size);

#ifdef FREEMO_FUZZ_NAME
namespace {
[[maybe_unused]] const bool freemo_fuzz_registered =
    freemo::fuzz::register_harness(FREEMO_FUZZ_NAME, &FREEMO_FUZZ_ENTRY);
}
#endif
