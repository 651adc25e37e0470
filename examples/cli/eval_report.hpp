// The report of `freemo eval` (cmd_eval.hpp): which of the metric registry's metrics (eval/registry.hpp) every row
// of the report gets, and the report's Markdown layout: a summary, the table of every row's metrics, the metrics of
// each clip, the quality protocol in detail, the notes. The JSON report is the same object, dumped.
#pragma once

#include <cstddef>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "freemo/eval/registry.hpp"

namespace freemo::cli::eval_cli {

inline std::string fmt(const nlohmann::ordered_json& v, int digits = 4) {
  if (v.is_null()) return "–";
  std::ostringstream o;
  o << std::setprecision(digits) << v.get<double>();
  return o.str();
}

/// j[key], or null when j has none.
inline nlohmann::ordered_json field(const nlohmann::ordered_json& j, std::string_view key) {
  const std::string k(key);
  return j.contains(k) ? j[k] : nlohmann::ordered_json();
}

/// Quality is scored by the protocol freemo-quality-v2 (QualityClassifier::evaluate_at_count), which trains its own
/// classifiers; its numbers and columns are that protocol's (add_quality).
inline bool scored_by_quality_protocol(const eval::Metric& m) { return m.name == "quality"; }

/// The benchmark metrics of `scope` every row gets a number of, in the registry's order.
inline std::vector<const eval::Metric*> row_metrics(eval::MetricScope scope) {
  std::vector<const eval::Metric*> out;
  for (const eval::Metric& m : eval::metric_registry())
    if (m.benchmark && m.scope == scope && !scored_by_quality_protocol(m)) out.push_back(&m);
  return out;
}

/// The metric's column heading: its title, with ↓ when lower is better.
inline std::string heading(const eval::Metric& m) {
  return std::string(m.title) + (m.lower_is_better ? " ↓" : "");
}

inline void markdown_summary(std::ostringstream& o, const nlohmann::ordered_json& j) {
  o << "# freemo eval\n\n";
  o << "- model: `" << j["model"].get<std::string>() << "`\n- manifest: `" << j["manifest"].get<std::string>()
    << "`, split `" << j["split"].get<std::string>() << "`: " << j["clips"].size() << " clips\n- samples per clip: "
    << j["samples"] << ", generation seed " << j["seed"] << ", metric seed " << j["metric_seed"] << "\n";
  if (j["seams_smoothed"].get<bool>())
    o << "- the generated rows' chunk seams smoothed as the official visualisation (draw_utils `smooth`)\n";
  o << "- real training windows: " << j["real_train_windows"] << " (25 frames, every 5 frames)\n";
  if (j.contains("samples_saved"))
    o << "- every row's sequences saved in `" << j["samples_saved"].get<std::string>() << "` (--save-samples)\n";
  for (const auto& c : j["clips"])
    o << "- clip " << c["name"].get<std::string>() << ": " << c["frames"] << " frames, switch "
      << c["switch"].get<std::string>() << " " << c["codes"].get<std::string>() << ", " << c["audio_beats"]
      << " audio beats\n";
}

/// The main table: every row's benchmark metrics, then the quality protocol's columns.
inline void markdown_metrics_table(std::ostringstream& o, const nlohmann::ordered_json& j) {
  std::vector<const eval::Metric*> columns = row_metrics(eval::MetricScope::sequences);
  for (const eval::Metric* m : row_metrics(eval::MetricScope::windows)) columns.push_back(m);
  o << "\n| method |";
  for (const eval::Metric* m : columns) o << " " << heading(*m) << " |";
  o << " quality (P(real)) | held-out acc. | quality, all windows (v1) |\n|---|";
  for (std::size_t i = 0; i < columns.size() + 3; ++i) o << "---:|";
  o << "\n";
  for (const auto& r : j["rows"]) {
    const auto q = r.contains("quality") ? r["quality"] : nlohmann::ordered_json::object();
    const auto q1 = r.contains("quality_all_windows") ? r["quality_all_windows"] : nlohmann::ordered_json::object();
    o << "| " << r["method"].get<std::string>() << " |";
    for (const eval::Metric* m : columns) o << " " << fmt(field(r, m->name)) << " |";
    o << " " << fmt(field(q, "score")) << " | " << fmt(field(q, "heldout_accuracy")) << " | "
      << fmt(field(q1, "score")) << " |\n";
  }
}

/// Every row's metrics of the sequences, clip by clip.
inline void markdown_per_clip_table(std::ostringstream& o, const nlohmann::ordered_json& j) {
  const std::vector<const eval::Metric*> metrics = row_metrics(eval::MetricScope::sequences);
  o << "\nPer clip (";
  for (std::size_t k = 0; k < metrics.size(); ++k) o << (k ? " / " : "") << metrics[k]->title;
  o << "):\n\n| method |";
  for (const auto& c : j["clips"]) o << " " << c["name"].get<std::string>() << " |";
  o << "\n|---|";
  for (std::size_t i = 0; i < j["clips"].size(); ++i) o << "---|";
  o << "\n";
  for (const auto& r : j["rows"]) {
    o << "| " << r["method"].get<std::string>() << " |";
    for (const auto& pc : r["per_clip"]) {
      for (std::size_t k = 0; k < metrics.size(); ++k) o << (k ? " / " : " ") << fmt(field(pc, metrics[k]->name));
      o << " |";
    }
    o << "\n";
  }
}

/// One row of the quality table: the v2 score, its standard error and range, the views, the motion energy.
inline void markdown_quality_row(std::ostringstream& o, const nlohmann::ordered_json& r, bool views) {
  o << "| " << r["method"].get<std::string>() << " |";
  if (r.contains("quality")) {
    const auto& q = r["quality"];
    o << " " << fmt(q["score"]) << " | " << fmt(q["score_se"], 2) << " | " << fmt(q["score_min"], 2) << " – "
      << fmt(q["score_max"], 2) << " |";
  } else {
    o << " – | – | – |";
  }
  if (views) {
    if (r.contains("quality_views"))
      for (const char* v : {"mean_pose", "motion"})
        o << " " << fmt(r["quality_views"][v]["score"]) << " | " << fmt(r["quality_views"][v]["score_se"], 2) << " |";
    else
      o << " – | – | – | – |";
  }
  if (r.contains("motion_energy"))
    o << " " << fmt(r["motion_energy"]["velocity"]) << " | " << fmt(r["motion_energy"]["acceleration"]) << " |\n";
  else
    o << " – | – |\n";
}

inline void markdown_quality_table(std::ostringstream& o, const nlohmann::ordered_json& j) {
  const bool views = j["quality_views"].get<bool>();
  o << "\nQuality in detail (freemo-quality-v2: the mean over the repeats, its standard error and the repeats' range)"
       " and the motion of the windows the classifier sees (arm-and-hand points, per frame):\n\n"
       "| method | quality | ± s.e. | repeats' range |";
  if (views) o << " mean pose only | ± s.e. | motion only | ± s.e. |";
  o << " mean abs. velocity | mean abs. acceleration |\n|---|---:|---:|---:|";
  if (views) o << "---:|---:|---:|---:|";
  o << "---:|---:|\n";
  const auto& re = j["real_train_motion_energy"];
  o << "| real training windows (the classifier's real side) | – | – | – |";
  if (views) o << " – | – | – | – |";
  o << " " << fmt(re["velocity"]) << " | " << fmt(re["acceleration"]) << " |\n";
  for (const auto& r : j["rows"]) markdown_quality_row(o, r, views);
}

inline std::string markdown(const nlohmann::ordered_json& j) {
  std::ostringstream o;
  markdown_summary(o, j);
  markdown_metrics_table(o, j);
  markdown_per_clip_table(o, j);
  markdown_quality_table(o, j);
  o << "\nNotes:\n\n";
  for (const auto& r : j["rows"])
    if (r.contains("note")) o << "- " << r["method"].get<std::string>() << ": " << r["note"].get<std::string>() << "\n";
  for (const auto& n : j["notes"]) o << "- " << n.get<std::string>() << "\n";
  return o.str();
}

}  // namespace freemo::cli::eval_cli
