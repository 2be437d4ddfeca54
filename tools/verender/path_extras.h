// verender's measurements along the path (--lumen, --target) and slices that follow the camera (--mpr): kept out
// of verender.cpp, which calls them once per frame.
#pragma once
#include <CLI/CLI.hpp>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "octree/octree.h"
#include "path/camera.h"
#include "path/lumen_measure.h"
#include "render/mpr.h"
#include "render/renderer.h"
#include "render/scene.h"

namespace ve::verender {

struct ExtraOptions {
  std::string lumen_path, target_text, target_coordinates = "world";
  // --lumen may already be verender's own (the coverage tracking reads the same mask): then it is read from there.
  const CLI::Option* shared_lumen = nullptr;
  std::string mpr_pattern, mpr_layout = "beside";
  ve::Window window;
  bool mpr_no_outlines = false;
};

void add_extra_options(CLI::App& app, ExtraOptions& options);

class PathExtras {
 public:
  // Loads the lumen and computes its distance transform (once, over its bounding box) when --lumen is given;
  // refuses an --mpr pattern that would replace an input. `inputs` are the files verender reads.
  PathExtras(const ExtraOptions& options, const ve::Volume& scan, const ve::Volume* labels, const ve::Octree& octree,
             const ve::Scene& scene, const std::vector<ve::CameraFrame>& path, const std::vector<std::string>& inputs,
             std::size_t frame_count, int png_compression);
  ~PathExtras();

  // What the stats say once: the target, the lumen's box and the distance transform's time.
  void describe(nlohmann::json& stats) const;
  // Frame f's measurements into its stats; its --mpr image written.
  void frame(int f, const ve::FrameImages& images, nlohmann::json& frame_stats);

 private:
  const ExtraOptions& options_;
  const std::vector<ve::CameraFrame>& path_;
  std::vector<std::string> inputs_;
  int png_compression_;
  std::vector<double> along_;
  std::optional<ve::Vec3> target_;
  std::string lumen_path_;
  std::unique_ptr<ve::LumenMeasure> lumen_;
  double distance_transform_ms_ = 0;
  std::unique_ptr<ve::MprRenderer> mpr_;
  ve::MprLayout layout_ = ve::MprLayout::Beside;
};

}  // namespace ve::verender
