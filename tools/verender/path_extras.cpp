#include "verender/path_extras.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "core/frame_pattern.h"
#include "io/atomic_file.h"
#include "io/image_io.h"
#include "io/scene_data.h"
#include "tool_main.h"

namespace ve::verender {

namespace {

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

nlohmann::json point_json(const ve::Vec3& p) { return {p[0], p[1], p[2]}; }

}  // namespace

void add_extra_options(CLI::App& app, ExtraOptions& o) {
  if (const CLI::Option* lumen = app.get_option_no_throw("--lumen")) {
    o.shared_lumen = lumen;
  } else {
    app.add_option("--lumen", o.lumen_path,
                   "Lumen mask on the scan's grid (nonzero voxels are lumen, e.g. vesegment airway): the stats give "
                   "each frame's lumen diameter (largest inscribed sphere) and cross-section area");
  }
  app.add_option("--target", o.target_text, "X,Y,Z: the stats give each frame's eye distance to this point (mm)");
  app.add_option("--target-coordinates", o.target_coordinates, "world (LPS mm) | index (voxel indices of the scan)")
      ->check(CLI::IsMember({"world", "index"}))->capture_default_str();
  app.add_option("--mpr", o.mpr_pattern,
                 "Axial, coronal and sagittal slices through the eye a frame, e.g. 'out/mpr_%04d.png' (world "
                 "orientation, radiological: the patient's right on the image's left)");
  app.add_option("--mpr-layout", o.mpr_layout,
                 "panels: the three slices alone; beside: after the endoscopic frame; grid: 2 x 2 with the frame")
      ->check(CLI::IsMember({"panels", "beside", "grid"}))->capture_default_str();
  app.add_option("--mpr-level", o.window.level, "Window level of the slices (HU; lung -600, mediastinum 40)")
      ->check(ve::finite_number())->capture_default_str();
  app.add_option("--mpr-width", o.window.width, "Window width of the slices (HU; lung 1500, mediastinum 400)")
      ->check(ve::finite_number())->check(CLI::Range(1e-3, 1e9))->capture_default_str();
  app.add_flag("--mpr-no-outlines", o.mpr_no_outlines, "Leave the scene's surfaces off the slices");
}

PathExtras::PathExtras(const ExtraOptions& o, const ve::Volume& scan, const ve::Volume* labels,
                       const ve::Octree& octree, const ve::Scene& scene, const std::vector<ve::CameraFrame>& path,
                       const std::vector<std::string>& inputs, std::size_t frame_count, int png_compression)
    : options_(o),
      path_(path),
      inputs_(inputs),
      png_compression_(png_compression),
      along_(ve::distance_along_path(path)) {
  if (!o.target_text.empty()) {
    const ve::Vec3 t = ve::parse_triple("--target", o.target_text);
    target_ = o.target_coordinates == "index" ? scan.grid().index_to_world(t) : t;
  } else if (o.target_coordinates != "world") {
    throw ve::UsageError("--target-coordinates needs --target");
  }
  if (!o.mpr_pattern.empty()) {
    ve::format_frame(o.mpr_pattern, 0);  // validates the pattern
    if (frame_count > 1 && !ve::is_frame_pattern(o.mpr_pattern))
      throw ve::UsageError("--mpr " + o.mpr_pattern + ": several frames need a pattern such as mpr_%04d.png");
    layout_ = o.mpr_layout == "panels" ? ve::MprLayout::Panels
              : o.mpr_layout == "grid" ? ve::MprLayout::Grid : ve::MprLayout::Beside;
    ve::MprOptions mo;
    mo.window = o.window;
    mo.outlines = !o.mpr_no_outlines;
    mpr_ = std::make_unique<ve::MprRenderer>(scan, labels, octree, scene, mo);
  }
  const std::string lumen_path =
      o.shared_lumen && o.shared_lumen->count() > 0 ? o.shared_lumen->as<std::string>() : o.lumen_path;
  if (!lumen_path.empty()) {
    lumen_path_ = lumen_path;
    inputs_.push_back(lumen_path);
    const ve::Volume lumen = ve::load_labels(lumen_path, scan.grid());
    const auto t0 = std::chrono::steady_clock::now();
    lumen_ = std::make_unique<ve::LumenMeasure>(lumen);
    distance_transform_ms_ = ms_since(t0);
    if (lumen_->empty()) throw ve::InputError(lumen_path, "no lumen voxel (all zero)");
  }
}

PathExtras::~PathExtras() = default;

void PathExtras::describe(nlohmann::json& stats) const {
  if (target_) stats["target"] = point_json(*target_);
  if (lumen_) {
    const auto& b = lumen_->box().size;
    stats["lumen_distance_transform"] = {
        {"file", lumen_path_}, {"box", {b[0], b[1], b[2]}}, {"ms", distance_transform_ms_}};
  }
  if (mpr_)
    stats["mpr"] = {
        {"layout", options_.mpr_layout}, {"level", options_.window.level}, {"width", options_.window.width}};
}

void PathExtras::frame(int f, const ve::FrameImages& images, nlohmann::json& fs) {
  const auto i = static_cast<std::size_t>(f);
  const ve::CameraFrame& cam = path_[i];
  fs["distance_along_path_mm"] = along_[i];
  if (target_) {
    const ve::Vec3 d{cam.eye[0] - (*target_)[0], cam.eye[1] - (*target_)[1], cam.eye[2] - (*target_)[2]};
    fs["target_distance_mm"] = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
  }
  if (lumen_) {
    const auto t0 = std::chrono::steady_clock::now();
    const ve::LumenSection s = lumen_->measure(cam.eye, ve::path_tangent(path_, i));
    nlohmann::json j = {{"eye_in_lumen", s.eye_in_lumen}, {"diameter_mm", nullptr}, {"area_mm2", nullptr},
                        {"ms", ms_since(t0)}};
    if (s.eye_in_lumen) j["area_mm2"] = s.area_mm2;
    if (s.diameter_mm) {
      j["diameter_mm"] = *s.diameter_mm;
      j["sphere_centre"] = point_json(s.sphere_centre);
    }
    fs["lumen"] = j;
  }
  if (mpr_) {
    const std::string out = ve::format_frame(options_.mpr_pattern, f);
    ve::refuse_overwriting_inputs(out, inputs_);
    const auto t0 = std::chrono::steady_clock::now();
    const ve::RgbImage img = ve::compose_mpr(*mpr_, cam, layout_, images.rgb.data(), images.width, images.height);
    const double ms = ms_since(t0);
    fs["mpr_ms"] = ms;
    ve::write_image_u8(out, img.width, img.height, 3, img.rgb.data(), png_compression_);
  }
}

}  // namespace ve::verender
