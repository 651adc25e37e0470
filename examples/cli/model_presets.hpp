// The model presets the command line knows, and the run-time choice among them: `with_preset(name, f)` calls
// f.template operator()<Net>() with the FreeMo type of that preset (small or paper), so each command is written once
// as a template over the network.
#pragma once

#include <filesystem>
#include <string>
#include <utility>

#include "freemo/core/error.hpp"
#include "freemo/model/presets.hpp"

#ifndef FREEMO_BUNDLED_MODEL
#define FREEMO_BUNDLED_MODEL ""
#endif

namespace freemo::cli {

template <class F>
decltype(auto) with_preset(const std::string& name, F&& f) {
  if (name == "small") return std::forward<F>(f).template operator()<model::SmallFreeMo<float>>();
  if (name == "paper") return std::forward<F>(f).template operator()<model::PaperFreeMo<float>>();
  throw value_error("unknown model preset '" + name + "' (choose small or paper)");
}

/// The bundled model: $FREEMO_MODEL if set, else <prefix>/share/freemo/freemo-small.freemo next to an installed
/// program, else the source tree's examples/bundled/freemo-small.freemo.
inline std::filesystem::path bundled_model() {
  namespace fs = std::filesystem;
  if (const char* env = std::getenv("FREEMO_MODEL"); env && *env) return env;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const fs::path installed = exe.parent_path().parent_path() / "share" / "freemo" / "freemo-small.freemo";
    if (fs::exists(installed, ec)) return installed;
  }
  const fs::path source = FREEMO_BUNDLED_MODEL;
  if (!source.empty() && fs::exists(source, ec)) return source;
  throw value_error("no bundled model found (set FREEMO_MODEL or give --model M)");
}

}  // namespace freemo::cli
