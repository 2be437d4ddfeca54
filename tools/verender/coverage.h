// verender's wall coverage options and outputs (render/coverage.h has the algorithm): the options, one object that
// follows a sequence frame by frame, and the outputs that a single run and `verender merge-coverage` both write.
#pragma once
#include <CLI/CLI.hpp>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "path/camera.h"
#include "render/coverage.h"
#include "render/renderer.h"
#include "render/scene.h"

namespace ve::verender {

struct CoverageOptions {
  std::string lumen, coverage, unseen, chart, overlay;
  double max_distance_mm = CoverageLimits{}.max_distance_mm, max_angle_deg = CoverageLimits{}.max_angle_deg;
  double min_patch_mm2 = 25;
  double within_mm = 0;  // 0: the whole wall
  int lumen_reach = 1;
};

void add_coverage_options(CLI::App& app, CoverageOptions& o);

// Writes the record's JSON, and where their paths are given the unseen-patch label volume and the chart of coverage
// against frame number (gnuplot).
void write_coverage_outputs(const CoverageRecord& record, const std::string& json_path, const std::string& unseen_path,
                            const std::string& chart_path);

// Follows one verender run: finds the wall, marks each frame's seen cells, colours frames by a finished run's
// coverage (--coverage-overlay), writes the outputs at the end.
class CoverageRun {
 public:
  CoverageRun(const CoverageOptions& o, const Volume& scan, const Scene& scene, const std::vector<CameraFrame>& path,
              const std::vector<std::string>& inputs);
  bool active() const { return tracker_ != nullptr || overlay_ != nullptr; }
  void prepare(RenderOptions& options) const;
  // After the frame is rendered, before it is written: returns the frame's stats entry ({"frame_seen_percent": ...},
  // null without --coverage) and tints img.rgb with --coverage-overlay.
  nlohmann::json add_frame(int frame, FrameImages& img);
  void finish();  // writes the outputs of the frames added so far

 private:
  CoverageOptions options_;
  Wall wall_;
  CoverageRecord record_;
  std::unique_ptr<CoverageTracker> tracker_;
  std::unique_ptr<CoverageRecord> overlay_;
};

// `verender merge-coverage --output all.json shard*.json [--unseen F] [--coverage-chart F]`.
int merge_coverage_main(int argc, char** argv);

}  // namespace ve::verender
