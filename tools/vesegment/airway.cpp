// vesegment airway: the airway tree of a chest CT, with no seed needed (lib/segment/airway.h), and its landmarks.
#include "segment/airway.h"
#include "segment/airway_branches.h"
#include "io/image_io.h"
#include "vesegment/common.h"

namespace vesegment {

namespace {

struct AirwayArgs {
  std::string input, output, report, seed, coordinates = "world", branch_labels, tree_image;
  bool single_threshold = false;
  int threads = 0;
};

json point_json(const std::optional<ve::Vec3>& p) {
  return p ? json{(*p)[0], (*p)[1], (*p)[2]} : json(nullptr);
}

void run_airway(const AirwayArgs& a) {
  ve::RunClock clock;
  check_outputs({a.output, a.report, a.branch_labels, a.tree_image}, {a.input});
  ve::AirwayOptions o;
  o.extend_ends = !a.single_threshold;
  o.branches = !a.report.empty() || !a.branch_labels.empty() || !a.tree_image.empty();
  o.threads = ve::resolve_threads(a.threads);
  std::optional<ve::Vec3> seed;
  if (!a.seed.empty()) {
    const auto v = parse_triple(a.seed, "--seed");
    seed = ve::Vec3{v[0], v[1], v[2]};
  }
  Phases ph("vesegment airway", o.branches ? 4 : 3);
  const ve::Volume ct = ve::read_volume(a.input);
  if (seed) o.seed_index = a.coordinates == "index" ? *seed : ct.grid().world_to_index(*seed);
  ph.next();
  const ve::AirwaySegmentation r = ve::segment_airway(ct, o, a.input);
  ph.next();
  ve::Volume labels(ct.grid(), ve::ScalarType::UInt8);
  std::copy(r.lumen.begin(), r.lumen.end(), labels.data<uint8_t>());
  ve::write_volume(labels, a.output);
  ph.next();
  json branches = json::array();
  if (r.branches) {
    const ve::AirwayBranches& tree = *r.branches;
    if (!a.branch_labels.empty()) ve::write_volume(ve::branch_label_volume(tree, ct.grid()), a.branch_labels);
    if (!a.tree_image.empty()) {
      const ve::TreeImage im = ve::generation_image(tree, ct.grid());
      ve::write_image_u8(a.tree_image, im.width, im.height, 3, im.rgb.data());
    }
    for (const ve::AirwayBranch& b : tree.branches)
      branches.push_back({{"id", b.id},
                          {"label", b.id + 1},
                          {"parent", b.parent < 0 ? json(nullptr) : json(b.parent)},
                          {"generation", b.generation},
                          {"length_mm", b.length_mm},
                          {"mean_diameter_mm", b.mean_diameter_mm},
                          {"end", point_json(b.end)},
                          {"children", b.children}});
    ph.next();
  }
  for (const std::string& w : r.warnings) std::fprintf(stderr, "vesegment airway: warning: %s\n", w.c_str());
  json ends = json::array();
  for (const ve::Vec3& p : r.tree.branch_ends) ends.push_back(point_json(p));
  json sweep = json::array();
  for (const ve::AirwayStep& s : r.sweep) sweep.push_back({{"threshold", s.threshold}, {"voxels", s.voxels}, {"leaks", s.leaks}});
  finish(a.report,
         {{"command", "airway"},
          {"input", a.input},
          {"output", a.output},
          {"grid", grid_json(ct.grid())},
          {"coordinates", "world LPS mm"},
          {"hounsfield", r.hounsfield},
          {"hounsfield_offset", r.hounsfield_offset},
          {"window_inverted", r.window_air_value != r.window_tissue_value
                                  ? json{{"air_value", r.window_air_value}, {"tissue_value", r.window_tissue_value}}
                                  : json(nullptr)},
          {"value_range", {ct.value_range().first, ct.value_range().second}},
          {"threshold", r.threshold},
          {"air_rule", r.hounsfield ? "value < threshold" : "value <= threshold (display-windowed scan)"},
          {"voxels", r.voxels},
          {"volume_ml", r.volume_ml},
          {"leak_stopped", r.leak_stopped},
          {"trachea_top", point_json(r.tree.trachea_top)},
          {"carina", point_json(r.tree.carina)},
          {"left_main_bronchus", point_json(r.tree.left_main_bronchus)},
          {"right_main_bronchus", point_json(r.tree.right_main_bronchus)},
          {"branch_ends", ends},
          {"sweep", sweep},
          {"local_growth", {{"enabled", o.extend_ends && r.hounsfield},
                            {"voxels_added", r.extension_voxels},
                            {"ends_tried", r.ends_tried},
                            {"ends_continued", r.ends_extended}}},
          {"branches", branches},
          {"warnings", r.warnings}},
         clock);
}

}  // namespace

std::function<void()> add_airway_commands(CLI::App& app) {
  auto a = std::make_shared<AirwayArgs>();
  auto* aw = app.add_subcommand("airway", "The airway tree, found and segmented without a seed: the trachea found in "
                                          "the axial slices, the tree grown with leak control at a threshold raised "
                                          "until the volume jumps, then on from each branch end at thresholds of its "
                                          "own (exit 1 when no trachea is in view)");
  aw->add_option("--input", a->input, "chest CT (Hounsfield units, or display-windowed with air at its lowest value)")
      ->required();
  aw->add_option("--output", a->output, "airway lumen, uint8 0/1 on the scan's grid")->required();
  aw->add_option("--seed", a->seed, "a point in the trachea X,Y,Z instead of finding it");
  aw->add_option("--coordinates", a->coordinates, "of --seed: world (LPS mm) or index (voxel i,j,k)")
      ->check(CLI::IsMember({"world", "index"}))
      ->capture_default_str();
  aw->add_option("--report", a->report,
                 "JSON: threshold, volume, trachea top, carina, main bronchi, branch ends (world LPS mm), leaks, and the "
                 "branches (parent, generation, length, mean lumen diameter, end point)");
  aw->add_option("--branch-labels", a->branch_labels,
                 "the branches as a label volume (uint16, branch id + 1; the report's \"label\"), for 3D Slicer");
  aw->add_option("--tree-image", a->tree_image,
                 "PNG: the tree seen from the front, each branch in its generation's colour (trachea white, main "
                 "bronchi blue, then cyan, green, ... to violet at generation 9)");
  aw->add_flag("--single-threshold", a->single_threshold,
               "the global threshold alone, not continued branch by branch (the EXACT'09 single-threshold baseline)");
  add_threads_option(aw, a->threads);
  return [=] {
    if (aw->parsed()) run_airway(*a);
  };
}

}  // namespace vesegment
