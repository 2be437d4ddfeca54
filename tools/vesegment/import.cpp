// vesegment import: a segmentation made elsewhere (3D Slicer's .seg.nrrd, a TotalSegmentator folder or multilabel
// file, a label map with a names JSON) into the label volume of a scene on the scan's grid, with the names and
// colours the segmentation carries beside it, and optionally the scene's surfaces in those colours.
#include <cctype>
#include <limits>
#include <map>
#include <memory>

#include "render/scene.h"
#include "vesegment/common.h"

namespace vesegment {

namespace {

struct ImportArgs {
  std::string input, reference, output, names, structures, scene_json, report;
  bool multilabel = false, refine = false;
  double refine_band_mm = 3.0;
  double threshold = std::numeric_limits<double>::quiet_NaN();
};

std::vector<std::string> parse_structures(const std::string& text) {
  std::vector<std::string> out;
  if (text.empty()) return out;
  std::stringstream s(text);
  std::string part;
  while (std::getline(s, part, ',')) out.push_back(part);
  if (text.back() == ',') out.push_back("");
  for (const auto& n : out)
    if (n.empty()) throw ve::UsageError("--structures: an empty name (give aorta,heart,...)");
  return out;
}

// Checked before any work: write_volume would refuse another extension only after it.
bool writable_output(const std::string& path) {
  std::string low = path;
  for (char& c : low) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  for (const char* ext : {".nrrd", ".nii.gz", ".nii", ".mha"}) {
    const std::string e(ext);
    if (low.size() > e.size() && low.compare(low.size() - e.size(), e.size(), e) == 0) return true;
  }
  return false;
}

// The lowest scan value inside each label: the octree's floor for a masked object, to which it clamps the scan
// around the object. Half a unit above it (one HU is the step of integer scans) the clamped surroundings stay
// outside and the surface is the segment's own voxel boundary, whatever the scan does around it; at the floor
// itself the flat clamped regions would sit exactly on the threshold.
constexpr double kAboveFloor = 0.5;
std::map<uint32_t, double> floors(const ve::Volume& ct, const ve::Volume& labels) {
  std::map<uint32_t, double> out;
  std::vector<double> low(65536, std::numeric_limits<double>::infinity());
  const int64_t n = ct.grid().voxel_count();
  ve::visit_scalars(ct, [&](const auto* c) {
    ve::visit_scalars(labels, [&](const auto* l) {
      for (int64_t i = 0; i < n; ++i)
        if (l[i] != 0) low[l[i]] = std::min(low[l[i]], static_cast<double>(c[i]));
    });
  });
  for (std::size_t k = 1; k < low.size(); ++k)
    if (std::isfinite(low[k])) out[static_cast<uint32_t>(k)] = low[k];
  return out;
}

void run_import(const ImportArgs& a) {
  ve::RunClock clock;
  const std::string side = ve::names_side_file(a.output);
  check_outputs({a.output, side, a.scene_json, a.report}, {a.input, a.reference, a.names});
  if (!writable_output(a.output))
    throw ve::UsageError("--output " + a.output + ": write .seg.nrrd, .nrrd, .nii.gz, .nii or .mha");
  ve::SegmentationReadOptions o;
  o.structures = parse_structures(a.structures);
  o.multilabel = a.multilabel;
  o.names_json = a.names;
  Phases ph("vesegment import", 4);
  const ve::Volume ct = ve::read_volume(a.reference);
  ph.next();
  const ve::Segmentation seg = ve::on_grid(ve::read_segmentation(a.input, o), ct.grid(), a.input);
  if (seg.segments.empty()) throw ve::InputError(a.input, "holds no segment");
  ph.next();
  // One label volume, as the octree takes: where segments overlap, the one listed first keeps the voxel.
  const ve::FlatSegmentation flat = ve::flatten(seg);
  ve::Segmentation out = flat.segmentation;
  json refinement = nullptr;
  if (a.refine) {
    // Masks made by a network or by hand end anywhere in the bright lumen; moved onto the iso-contour at the
    // threshold they are shown at, their surfaces are the scan's (segment/boundary_refinement.h).
    if (std::isnan(a.threshold)) throw ve::UsageError("--refine needs --threshold (the value the segments are shown at)");
    ve::Volume& layer = out.layers[0];
    std::vector<uint16_t> labels(static_cast<std::size_t>(layer.grid().voxel_count()));
    uint16_t top = 0;
    for (std::size_t v = 0; v < labels.size(); ++v) {
      labels[v] = static_cast<uint16_t>(layer.value(static_cast<int64_t>(v)));
      top = std::max(top, labels[v]);
    }
    ve::RefineOptions ro;
    ro.band_mm = a.refine_band_mm;
    ro.thresholds.assign(static_cast<std::size_t>(top) + 1, a.threshold);
    const ve::RefineResult rr = ve::refine_boundaries(ct, labels, ro);
    for (std::size_t v = 0; v < labels.size(); ++v) layer.set_value(static_cast<int64_t>(v), rr.labels[v]);
    refinement = {{"threshold", a.threshold}, {"band_mm", a.refine_band_mm}, {"gained", rr.gained}, {"lost", rr.lost}};
  }
  json labels = ve::segments_json(out);
  std::vector<std::string> warnings = seg.warnings;
  for (std::size_t s = 0; s < out.segments.size(); ++s) {
    json& e = labels["labels"][s];
    e["source"] = a.input;
    e["source_label"] = seg.segments[s].label;
    if (seg.layers.size() > 1) e["source_layer"] = seg.segments[s].layer;
    e["overlapped_by_earlier"] = flat.overlapped[s];
    if (flat.overlapped[s] > 0)
      warnings.push_back("segment '" + out.segments[s].name + "' overlaps earlier ones and keeps " +
                         std::to_string(e["voxels"].get<int64_t>()) + " of its " +
                         std::to_string(e["voxels"].get<int64_t>() + flat.overlapped[s]) +
                         " voxels (list it first with --structures to keep them all)");
  }

  // The scene's surfaces: one a segment with voxels, in its colour, at --threshold or just above its floor.
  json scene;
  if (!a.scene_json.empty()) {
    const auto floor_of = floors(ct, out.layers[0]);
    json surfaces = json::array();
    for (std::size_t s = 0; s < out.segments.size(); ++s) {
      const ve::Segment& e = out.segments[s];
      const auto f = floor_of.find(e.label);
      if (f == floor_of.end()) continue;  // no voxel: nothing to show
      surfaces.push_back({{"name", e.name},
                          {"object", e.label},
                          {"threshold", std::isnan(a.threshold) ? f->second + kAboveFloor : a.threshold},
                          {"color", labels["labels"][s]["color"]},
                          {"opacity", 1.0}});
    }
    if (surfaces.size() > ve::Scene::kMaxSurfaces)
      throw ve::UsageError("a scene holds at most " + std::to_string(ve::Scene::kMaxSurfaces) + " surfaces and " +
                           a.input + " has " + std::to_string(surfaces.size()) + " segments with voxels: pick them "
                           "with --structures");
    if (surfaces.empty()) throw ve::InputError(a.input, "has no segment with a voxel to show in a scene");
    scene = {{"surfaces", surfaces}, {"background", {0, 0, 0}}};
    ve::parse_scene(scene.dump(), a.scene_json);  // what verender will accept
  }
  for (const std::string& w : warnings)
    std::fprintf(stderr, "vesegment: warning: %s: %s\n", a.input.c_str(), w.c_str());

  ve::write_segmentation(out, a.output);
  ve::write_file_atomically(side, labels.dump(2) + "\n");
  if (!a.scene_json.empty()) ve::write_file_atomically(a.scene_json, scene.dump(2) + "\n");
  ph.next();
  json rep = labels;
  rep["command"] = "import";
  rep["input"] = a.input;
  rep["format"] = seg.source_format;
  rep["source_layers"] = seg.layers.size();
  rep["reference"] = a.reference;
  rep["output"] = a.output;
  rep["names_file"] = side;
  rep["scene_json"] = a.scene_json;
  rep["refinement"] = refinement;
  rep["grid"] = grid_json(ct.grid());
  rep["warnings"] = warnings;
  rep["rules"] = {{"overlaps", "the segment listed first keeps a shared voxel"},
                  {"scene_threshold", std::isnan(a.threshold) ? "0.5 above the lowest scan value inside each segment "
                                                                "(its floor): the segment's own voxel boundary"
                                                              : "--threshold"}};
  finish(a.report, rep, clock);
}

}  // namespace

std::function<void()> add_import_commands(CLI::App& app) {
  auto a = std::make_shared<ImportArgs>();
  auto* im = app.add_subcommand(
      "import", "A segmentation made elsewhere into the scene's label volume on the scan's grid: 3D Slicer's "
                ".seg.nrrd (3D or layered 4D), a TotalSegmentator folder of <structure>.nii.gz, its --ml file, or a "
                "label map with --names; names and colours go to <output>.json");
  im->add_option("--input", a->input, "segmentation file or TotalSegmentator output folder")->required();
  im->add_option("--reference", a->reference, "the CT the segmentation was made on (its grid)")->required();
  im->add_option("--structures", a->structures,
                 "segments to keep, by name, in this order (a folder: file stems), e.g. aorta,heart");
  im->add_flag("--ml", a->multilabel, "the input is TotalSegmentator's multilabel file (names in its header)");
  im->add_option("--names", a->names,
                 "names JSON for a plain label map: {\"1\": \"aorta\"} or {\"labels\": [{\"label\", \"name\", "
                 "\"color\"}]}");
  im->add_option("--output", a->output, "label volume (.nrrd, .nii.gz, .mha) or .seg.nrrd for 3D Slicer")->required();
  im->add_option("--scene-json", a->scene_json, "a scene (verender) with one surface a segment in its colour");
  im->add_flag("--refine", a->refine,
               "move the segments' boundaries onto their iso-contours at --threshold, so that each surface is the "
               "scan's, not its mask's voxel steps");
  number(im, "--refine-band-mm", a->refine_band_mm, "how far a refined boundary may move outwards")
      ->check(CLI::Range(0.0, 50.0))
      ->capture_default_str();
  number(im, "--threshold", a->threshold,
         "the scene surfaces' threshold, the scan's iso-surface inside each segment (default: just above each "
         "segment's lowest scan value, which shows the segment's own voxel boundary)");
  im->add_option("--report", a->report, "JSON report");
  return [=] {
    if (im->parsed()) run_import(*a);
  };
}

}  // namespace vesegment
