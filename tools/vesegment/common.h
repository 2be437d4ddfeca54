// vesegment's shared pieces: argument parsing, reports, output checks, progress phases. Each group of
// subcommands registers itself with add_*_commands and returns what runs it once the command line is parsed.
#pragma once
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "segment/artificial_field.h"
#include "segment/boundary_refinement.h"
#include "io/atomic_file.h"
#include "core/error.h"
#include "core/parallel.h"
#include "segment/gradient.h"
#include "segment/label_merge.h"
#include "segment/markers.h"
#include "core/progress.h"
#include "segment/region_growing.h"
#include "segment/segmentation_report.h"
// tool_main.h catches CLI::Success before its subclass CallForHelp; harmless (both exit 0) but g++ 12 warns.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wexceptions"
#include "tool_main.h"
#pragma GCC diagnostic pop
#include "io/segmentation_io.h"
#include "io/volume_io.h"
#include "segment/watershed.h"
#include <functional>
#include <optional>

namespace vesegment {

using nlohmann::json;

// Every floating-point option refuses NaN and infinity, which CLI11 lets through.
inline CLI::Option* number(CLI::App* sub, const char* name, double& value, const char* help) {
  return sub->add_option(name, value, help)->check(ve::finite_number());
}

// --threads: the result is the same for any count; only the time changes.
inline CLI::Option* add_threads_option(CLI::App* sub, int& threads) {
  return sub->add_option("--threads", threads, "threads (0: all cores); the result does not depend on it")
      ->check(CLI::Range(0, 256))
      ->capture_default_str();
}

inline std::vector<double> parse_triple(const std::string& text, const char* what) {
  std::vector<double> v;
  std::stringstream s(text);
  std::string part;
  while (std::getline(s, part, ',')) {
    try {
      std::size_t used = 0;
      v.push_back(std::stod(part, &used));
      if (used != part.size()) throw std::invalid_argument(part);
    } catch (const std::exception&) {
      throw ve::UsageError(std::string(what) + ": \"" + text + "\" is not three comma-separated numbers");
    }
    if (!std::isfinite(v.back())) throw ve::UsageError(std::string(what) + " must be finite");
  }
  if (v.size() != 3) throw ve::UsageError(std::string(what) + ": \"" + text + "\" is not three numbers");
  return v;
}

inline std::vector<uint32_t> parse_label_list(const std::string& text) {
  std::vector<uint32_t> out;
  std::stringstream s(text);
  std::string part;
  while (std::getline(s, part, ',')) {
    if (part.empty() || !std::all_of(part.begin(), part.end(), [](unsigned char c) { return std::isdigit(c); }) ||
        part.size() > 5 || std::stoul(part) < 1 || std::stoul(part) > 65534)
      throw ve::UsageError("--keep: \"" + part + "\" is no label (integers 1..65534, comma-separated)");
    out.push_back(static_cast<uint32_t>(std::stoul(part)));
  }
  if (out.empty()) throw ve::UsageError("--keep needs at least one label");
  return out;
}

inline json stats_json(const std::vector<ve::LabelStats>& stats, const ve::Grid& grid) {
  json a = json::array();
  for (const auto& s : stats) a.push_back(ve::label_json(s, grid));
  return a;
}

inline json grid_json(const ve::Grid& g) {
  return {{"size", {g.size[0], g.size[1], g.size[2]}},
          {"spacing_mm", {g.spacing[0], g.spacing[1], g.spacing[2]}},
          {"origin_mm", {g.origin[0], g.origin[1], g.origin[2]}},
          {"direction", g.direction}};
}

inline void finish(const std::string& report_path, json report, const ve::RunClock& clock) {
  if (report_path.empty()) return;
  report["resources"] = clock.json();
  ve::write_report(report_path, report);
}

// Every output's path is checked against every input before any work, so a mistake costs nothing.
inline void check_outputs(const std::vector<std::string>& outputs, const std::vector<std::string>& inputs) {
  for (const auto& o : outputs)
    if (!o.empty()) ve::refuse_overwriting_inputs(o, inputs);
  for (std::size_t a = 0; a < outputs.size(); ++a)
    for (std::size_t b = a + 1; b < outputs.size(); ++b)
      if (!outputs[a].empty() && outputs[a] == outputs[b])
        throw ve::UsageError(outputs[a] + ": given as two different outputs");
}

// A Gaussian wider than the whole scan smooths it to a constant: surely a slip (mm for voxels, a stray exponent).
inline void check_sigma_fits(double sigma_mm, const ve::Grid& g, const std::string& file) {
  if (sigma_mm > g.longest_extent_mm()) {
    std::ostringstream m;
    m << "--sigma-mm " << sigma_mm << " is wider than the whole scan " << file << " (" << g.longest_extent_mm()
      << " mm along its longest axis)";
    throw ve::UsageError(m.str());
  }
}

// Phases of a run as progress on a terminal (silent otherwise).
struct Phases {
  ve::Progress progress;
  int done = 0;
  Phases(const std::string& name, int total) : progress(name, total) {}
  void next() { progress.update(++done); }
};


// synth, sweep and dice: evaluation subcommands for the tests and the stability study (evaluation.cpp).
std::function<void()> add_evaluation_commands(CLI::App& app);
// airway: the airway tree without a seed (airway.cpp).
std::function<void()> add_airway_commands(CLI::App& app);
// import: segmentations made elsewhere (3D Slicer, TotalSegmentator, label map and names) into a scene's labels
// (import.cpp).
std::function<void()> add_import_commands(CLI::App& app);
// scene: the fly-through's scene, its objects' levels and cues (scene.cpp).
std::function<void()> add_scene_commands(CLI::App& app);

}  // namespace vesegment
