// fuzz_replay: runs every input of a corpus through one harness of tests/fuzz/, without libFuzzer, so the normal
// (and the sanitizer) build of the test suite replays the seeds and every regression input found by fuzzing.
//
//   fuzz_replay <harness> <file or folder>...     (a folder: each regular file in it, in name order)
//
// Exit status 0 when every input was parsed or refused with a kit exception; 1 when an input made the harness throw
// anything else (each such input is named with the exception), when there was no input at all (a wrong folder must
// not pass), or when the harness is unknown. A crash or a sanitizer report ends the program, which fails the test.
#include <algorithm>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <stdexcept>
#include <string>
#include <typeinfo>
#include <vector>

#include "fuzz_harness.hpp"

namespace fs = std::filesystem;

namespace {

std::map<std::string, freemo::fuzz::Entry>& harnesses() {
  static std::map<std::string, freemo::fuzz::Entry> table;
  return table;
}

/// A harness that is never right: the check that an exception escaping a harness fails the replay
/// (test fuzz.replay.fails_on_unexpected_exception).
int always_unexpected(const std::uint8_t*, std::size_t) { throw std::logic_error("not a kit exception"); }

std::vector<fs::path> inputs_of(const std::vector<std::string>& args) {
  std::vector<fs::path> files;
  for (const auto& a : args) {
    if (!fs::is_directory(a)) {
      files.emplace_back(a);
      continue;
    }
    std::vector<fs::path> in_folder;
    for (const auto& e : fs::directory_iterator(a))
      if (e.is_regular_file()) in_folder.push_back(e.path());
    std::sort(in_folder.begin(), in_folder.end());
    files.insert(files.end(), in_folder.begin(), in_folder.end());
  }
  return files;
}

/// Runs one input; false (with a message) when something other than a kit exception left the harness.
bool replay_one(freemo::fuzz::Entry entry, const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) {
    std::fprintf(stderr, "FAIL %s: cannot be read\n", file.c_str());
    return false;
  }
  const std::string bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  try {
    entry(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
    return true;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "FAIL %s: unexpected exception (%s): %s\n", file.c_str(), typeid(e).name(), e.what());
  } catch (...) {
    std::fprintf(stderr, "FAIL %s: unexpected exception of a type not derived from std::exception\n", file.c_str());
  }
  return false;
}

}  // namespace

bool freemo::fuzz::register_harness(const char* name, Entry entry) {
  harnesses().emplace(name, entry);
  return true;
}

int main(int argc, char** argv) {
  harnesses().emplace("always-unexpected", &always_unexpected);
  if (argc < 3) {
    std::fprintf(stderr, "usage: fuzz_replay <harness> <file or folder>...\nharnesses:");
    for (const auto& [name, entry] : harnesses()) std::fprintf(stderr, " %s", name.c_str());
    std::fprintf(stderr, "\n");
    return 1;
  }
  const auto it = harnesses().find(argv[1]);
  if (it == harnesses().end()) {
    std::fprintf(stderr, "fuzz_replay: no harness '%s'\n", argv[1]);
    return 1;
  }
  const std::vector<fs::path> files = inputs_of(std::vector<std::string>(argv + 2, argv + argc));
  if (files.empty()) {
    std::fprintf(stderr, "fuzz_replay %s: no inputs\n", argv[1]);
    return 1;
  }
  std::size_t failed = 0;
  for (const auto& f : files)
    if (!replay_one(it->second, f)) ++failed;
  std::printf("fuzz_replay %s: %zu inputs, %zu failed\n", argv[1], files.size(), failed);
  return failed == 0 ? 0 : 1;
}
