// `freemo convert IN -o OUT`: motion files between formats (.npy, official .json, OpenPose frame folders, .csv,
// .bvh), optionally selecting joints, mapping a BVH skeleton onto FreeMo's 54 points, projecting 3D to 2D and changing
// the frame rate. Formats come from the extensions (a folder = OpenPose frames); see docs/motion.md.
#pragma once

#include <cmath>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "cli/command.hpp"
#include "freemo/motion/motion_file.hpp"
#include "freemo/motion/project.hpp"
#include "freemo/motion/resample.hpp"
#include "freemo/motion/retarget.hpp"

namespace freemo::cli {

struct ConvertSettings {
  std::string input, output, skeleton, joints;
  double fps = 0, input_fps = 25;
  bool to_2d = false, approximate_nose = false, no_end_sites = false;
  int sample = -1;
};

inline std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  for (std::string item; std::getline(ss, item, ',');)
    if (!item.empty()) out.push_back(item);
  return out;
}

inline int run_convert(const ConvertSettings& o) {
  using namespace freemo::motion;
  format_for_writing(o.output);  // an unknown output format fails before any work
  if (!o.skeleton.empty()) skeleton_preset(o.skeleton);
  LoadOptions lo;
  if (!o.skeleton.empty()) lo.skeleton = o.skeleton;
  lo.fps = o.input_fps;
  lo.bvh.end_sites = !o.no_end_sites;
  const std::vector<std::string> joints = split_list(o.joints);
  MotionSet<float> set = load_motions<float>(o.input, lo);
  if (o.sample >= 0) {
    if (static_cast<std::size_t>(o.sample) >= set.size())
      throw value_error("--sample " + std::to_string(o.sample) + ": the input has " + std::to_string(set.size()) +
                        " motions");
    set = MotionSet<float>{set[static_cast<std::size_t>(o.sample)]};
  }
  for (auto& m : set) {
    // A 3D capture skeleton and a 54-point target: map the joints (docs/motion.md lists which points stay missing).
    if (!o.skeleton.empty() && !same_layout(m.skeleton, skeleton_preset(o.skeleton))) {
      Skeleton target = skeleton_preset(o.skeleton);
      target.dims = m.dims();
      if (!same_layout(m.skeleton, target)) {
        if (o.skeleton != "freemo54")
          throw value_error("--skeleton " + o.skeleton + ": only freemo54 can be mapped from a capture skeleton");
        m = retarget(m, bvh_to_freemo54(o.approximate_nose));
      }
    }
    if (!joints.empty()) m = m.select(m.skeleton.indices(joints));
    if (o.to_2d) m = project_2d(m);
    if (o.fps > 0 && o.fps != m.fps) m = resample(m, o.fps);
  }
  save_motions(o.output, set);
  const auto& m = set.front();
  std::cout << "wrote " << o.output << " (" << format_name(format_for_writing(o.output)) << "): " << set.size()
            << (set.size() == 1 ? " motion, " : " motions, ") << m.frames() << " frames x " << m.points()
            << " points x " << m.dims() << "D at " << m.fps << " fps, skeleton " << m.skeleton.name << "\n";
  return 0;
}

inline Command add_convert(CLI::App& app) {
  auto o = std::make_shared<ConvertSettings>();
  CLI::App* cmd = app.add_subcommand("convert", "Convert motion files (.npy, .json, OpenPose folder, .csv, .bvh)");
  cmd->add_option("input", o->input, "Input file or folder of OpenPose *_keypoints.json frames")->required();
  cmd->add_option("-o,--output", o->output, "Output file (.npy .json .csv .bvh) or folder (OpenPose frames)")
      ->required();
  cmd->add_option("--fps", o->fps, "Resample to this frame rate (linear interpolation; default: keep the input's)")
      ->check(frame_rate())
      ->default_str("");
  cmd->add_option("--input-fps", o->input_fps, "Frame rate of an input that has none (.npy, .json, OpenPose)")
      ->check(frame_rate());
  cmd->add_option("--skeleton", o->skeleton,
                  "Layout: of .npy/.json/OpenPose input (freemo54 or body25_hands; default freemo54); "
                  "for a BVH input, freemo54 maps its joints onto FreeMo's 54 points");
  cmd->add_option("--joints", o->joints, "Keep only these points, comma-separated names, in this order");
  cmd->add_flag("--to-2d", o->to_2d, "Project 3D to the frontal 2D view (image x = X, y = -Y)");
  cmd->add_flag("--approximate-nose", o->approximate_nose,
                "With --skeleton freemo54 on a BVH: place the nose between Head and HeadEnd instead of missing");
  cmd->add_flag("--no-end-sites", o->no_end_sites, "BVH input: leave out the End Site points");
  cmd->add_option("--sample", o->sample, "Keep only motion number N (0-based) of a multi-motion input (default: all)")
      ->check(whole_number())
      ->default_str("");
  return {cmd, [o] { return run_convert(*o); }};
}

}  // namespace freemo::cli
