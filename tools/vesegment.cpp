// vesegment: the preprocessing of the paper's section 4. Objects brighter than their surroundings are grown from a
// threshold that is lowered until they collide; other objects are cut out by a watershed, from markers where no
// gradient separates them; artificial iso-surfaces make those renderable; several runs merge into one scene.
#include "scene/value_quantiles.h"
#include "vesegment/common.h"

namespace {

using namespace vesegment;

constexpr const char* kDescription = R"(Segments a CT scan into objects that can each be rendered with their own threshold
(paper section 4). Label volumes are uint8 when the labels fit, else uint16, on the input's grid; the output
format follows the extension (.nrrd gzip, .nii.gz, .nii, .mha; .seg.nrrd is 3D Slicer's segmentation, with the
objects' names and colours). --report writes JSON: per label its voxels, volume in ml and bounding box, plus wall
and CPU time and peak memory. Exit codes: 0 done, 1 bad input (the message names the file), 2 wrong command line,
130 interrupted. Nothing is written when a run fails.)";

// --- grow -------------------------------------------------------------------------------------------------------

struct GrowArgs {
  std::string input, output, report, seeds;
  double start = 0, stop = 0, step = 0;
  int objects = 0;
  int64_t min_voxels = 1;
  int connectivity = 6;
  int threads = 0;
};

void run_grow(const GrowArgs& a) {
  ve::RunClock clock;
  check_outputs({a.output, a.report}, {a.input, a.seeds});
  ve::GrowOptions o;
  o.start = a.start;
  o.stop = a.stop;
  o.step = a.step;
  o.objects = a.objects;
  o.min_voxels = a.min_voxels;
  o.connectivity = a.connectivity;
  o.threads = ve::resolve_threads(a.threads);
  if (a.seeds.empty() && a.objects < 1) throw ve::UsageError("grow needs --objects N or --seeds");
  // Checked before reading the scan, so a wrong command line fails at once.
  if (a.start < a.stop)
    throw ve::UsageError("thresholds in the wrong order: --start " + std::to_string(a.start) +
                         " is below --stop " + std::to_string(a.stop) + " (growth lowers the threshold)");
  Phases ph("vesegment grow", 3);
  const ve::Volume ct = ve::read_volume(a.input);
  ph.next();
  ve::MarkerSet seeds;
  if (!a.seeds.empty()) {
    seeds = ve::read_markers(a.seeds);
    for (std::size_t s = 0; s < seeds.markers.size(); ++s) o.seeds.push_back(ve::marker_voxel(seeds, s, ct.grid()));
  }
  ve::GrowResult r;
  try {
    r = ve::grow_regions(ct, o, a.input);
  } catch (const ve::InputError& e) {
    // A seed below the threshold is the seed file's fault; say so.
    if (!a.seeds.empty() && e.problem().rfind("seed", 0) == 0) throw ve::InputError(a.seeds, e.problem());
    throw;
  }
  ph.next();
  const ve::Volume labels = ve::label_volume(r.labels, ct.grid());
  ve::write_volume(labels, a.output);
  ph.next();

  json objects = json::array();
  const auto stats = ve::label_statistics(r.labels, ct.grid());
  uint32_t top_label = 0;
  for (const auto& ob : r.objects) top_label = std::max(top_label, ob.label);
  const auto percentiles = ve::label_value_quantiles(ct, r.labels, top_label);
  for (const auto& ob : r.objects) {
    json j;
    for (const auto& s : stats)
      if (s.label == ob.label) j = ve::label_json(s, ct.grid());
    if (j.is_null()) j = {{"label", ob.label}, {"voxels", 0}};
    j["value_median"] = percentiles[ob.label].median;
    j["value_p90"] = percentiles[ob.label].p90;
    j["start_voxels"] = ob.start_voxels;
    j["last_growth_threshold"] = ob.last_growth;
    // Why it stopped: still growing at --stop, or it met another object, or no voxel above the levels was left
    // beside it (its own boundary). The threshold at which it stopped is the lowest level at which it grew.
    const bool at_stop = r.levels.size() > 1 && ob.last_growth <= r.levels.back();
    j["stopped_by"] = at_stop ? "stop_level" : ob.stopped_by_contact ? "contact" : "threshold";
    j["stopped_at_threshold"] = at_stop ? json(nullptr) : json(ob.last_growth);
    json met = json::array();
    for (const auto& m : ob.met) met.push_back({{"label", m.label}, {"threshold", m.threshold}});
    j["met"] = met;
    if (!ob.seeds.empty()) j["seeds"] = ob.seeds;
    objects.push_back(j);
  }
  finish(a.report,
         {{"command", "grow"},
          {"input", a.input},
          {"output", a.output},
          {"grid", grid_json(ct.grid())},
          {"parameters",
           {{"start", a.start}, {"stop", a.stop}, {"step", a.step}, {"objects", a.objects},
            {"min_voxels", a.min_voxels}, {"connectivity", a.connectivity}, {"seeds", a.seeds},
            {"rule", "value >= threshold; lock-step breadth-first layers per level; a voxel reached by several "
                     "objects in one layer goes to the one with most neighbours in it, on a tie to none"}}},
          {"levels", r.levels},
          {"components_at_start", r.components_at_start},
          {"contested_voxels", r.contested_voxels},
          {"objects", objects}},
         clock);
}

// --- watershed --------------------------------------------------------------------------------------------------

struct WatershedArgs {
  std::string input, output, report;
  double sigma_mm = 1.0;
  double level = 0.05;
  int connectivity = 6;
  int threads = 0;
};

void run_watershed(const WatershedArgs& a) {
  ve::RunClock clock;
  check_outputs({a.output, a.report}, {a.input});
  if (!(a.level >= 0 && a.level <= 1)) throw ve::UsageError("--level must lie in [0, 1]");
  if (!(a.sigma_mm >= 0)) throw ve::UsageError("--sigma-mm must not be negative");
  Phases ph("vesegment watershed", 4);
  const ve::Volume ct = ve::read_volume(a.input);
  check_sigma_fits(a.sigma_mm, ct.grid(), a.input);
  ph.next();
  const ve::QuantizedGradient g = ve::quantized_gradient(ct, a.sigma_mm, ve::resolve_threads(a.threads));
  ph.next();
  // ITK's Level: a fraction of the gradient's range, which the quantization maps onto 0..65535.
  const auto merge_level = static_cast<uint32_t>(std::lround(a.level * 65535.0));
  ve::PlainWatershed w = ve::watershed(g.level, ct.grid(), merge_level, a.connectivity);
  ph.next();
  if (w.basins > 65535)
    throw ve::UsageError(std::to_string(w.basins) + " basins do not fit a uint16 label volume: raise --level");
  const ve::Volume labels = ve::label_volume(w.labels, ct.grid(), w.basins);
  w.labels.clear();
  w.labels.shrink_to_fit();
  ve::write_volume(labels, a.output);
  ph.next();
  finish(a.report,
         {{"command", "watershed"},
          {"input", a.input},
          {"output", a.output},
          {"grid", grid_json(ct.grid())},
          {"parameters", {{"sigma_mm", a.sigma_mm}, {"level", a.level}, {"connectivity", a.connectivity}}},
          {"gradient_max", g.max_gradient},
          {"merge_depth", static_cast<double>(merge_level) / g.scale},
          {"regional_minima", w.minima},
          {"basins", w.basins},
          {"objects", stats_json(ve::label_statistics(labels), ct.grid())}},
         clock);
}

// --- markers ----------------------------------------------------------------------------------------------------

struct MarkersArgs {
  std::string input, markers, output, report, keep;
  std::optional<double> refine_threshold;
  double refine_band_mm = 3.0;
  double sigma_mm = 1.0;
  int connectivity = 6;
  int threads = 0;
};

void run_markers(const MarkersArgs& a) {
  ve::RunClock clock;
  check_outputs({a.output, a.report}, {a.input, a.markers});
  if (!(a.sigma_mm >= 0)) throw ve::UsageError("--sigma-mm must not be negative");
  const std::vector<uint32_t> keep = a.keep.empty() ? std::vector<uint32_t>{} : parse_label_list(a.keep);
  Phases ph("vesegment markers", 4);
  const ve::Volume ct = ve::read_volume(a.input);
  check_sigma_fits(a.sigma_mm, ct.grid(), a.input);
  ph.next();
  ve::PaintedMarkers painted;
  std::size_t marker_count = 0;
  if (ve::is_volume_path(a.markers)) {
    painted = ve::markers_from_volume(ve::read_volume(a.markers), ct.grid(), a.markers);
  } else {
    const ve::MarkerSet set = ve::read_markers(a.markers);
    marker_count = set.markers.size();
    painted = ve::paint_markers(set, ct.grid());
  }
  for (uint32_t k : keep)
    if (!std::binary_search(painted.present.begin(), painted.present.end(), k)) {
      std::string have;
      for (uint32_t p : painted.present) have += (have.empty() ? "" : ", ") + std::to_string(p);
      throw ve::InputError(a.markers, "--keep names label " + std::to_string(k) +
                                          ", which no marker has (labels: " + have + ")");
    }
  if (painted.present.size() < 2)
    std::fprintf(stderr, "vesegment: warning: %s has only one label: every voxel will get it\n", a.markers.c_str());
  std::vector<uint16_t> labels = std::move(painted.labels);
  {
    ve::QuantizedGradient g = ve::quantized_gradient(ct, a.sigma_mm, ve::resolve_threads(a.threads));
    ph.next();
    ve::watershed_from_markers(std::move(g.level), ct.grid(), labels, a.connectivity);
  }
  ph.next();
  if (!keep.empty()) {
    std::vector<char> wanted(65536, 0);
    for (uint32_t k : keep) wanted[k] = 1;
    for (auto& l : labels)
      if (!wanted[l]) l = 0;
  }
  json refinement = nullptr;
  if (a.refine_threshold) {
    // The objects' boundaries moved onto their iso-contours at the threshold they will be rendered at.
    ve::RefineOptions ro;
    ro.band_mm = a.refine_band_mm;
    uint16_t top = 0;
    for (uint16_t l : labels) top = std::max(top, l);
    ro.thresholds.assign(static_cast<std::size_t>(top) + 1, *a.refine_threshold);
    const ve::RefineResult rr = ve::refine_boundaries(ct, labels, ro);
    labels = rr.labels;
    refinement = {{"threshold", *a.refine_threshold}, {"band_mm", a.refine_band_mm}, {"gained", rr.gained}, {"lost", rr.lost}};
  }
  const auto stats = ve::label_statistics(labels, ct.grid());
  if (stats.empty()) throw ve::InputError(a.markers, "the segmentation is empty");
  ve::write_volume(ve::label_volume(labels, ct.grid()), a.output);
  ph.next();
  json present = json::array();
  for (uint32_t p : painted.present) present.push_back(p);
  finish(a.report,
         {{"command", "markers"},
          {"input", a.input},
          {"markers", a.markers},
          {"output", a.output},
          {"grid", grid_json(ct.grid())},
          {"parameters", {{"sigma_mm", a.sigma_mm}, {"connectivity", a.connectivity}, {"keep", keep}}},
          {"refinement", refinement},
          {"marker_count", marker_count},
          {"marker_labels", present},
          {"marker_conflict_voxels", painted.conflicts},
          {"objects", stats_json(stats, ct.grid())}},
         clock);
}

// --- merge ------------------------------------------------------------------------------------------------------

struct MergeArgs {
  std::vector<std::string> sources;
  std::string output, names, report;
};

void run_merge(const MergeArgs& a) {
  ve::RunClock clock;
  std::vector<ve::MergeSource> sources;
  std::vector<std::string> inputs;
  for (const auto& s : a.sources) {
    sources.push_back(ve::parse_merge_source(s));
    inputs.push_back(sources.back().path);
  }
  std::vector<std::string> names;
  if (!a.names.empty()) {
    std::stringstream s(a.names);
    std::string part;
    while (std::getline(s, part, ',')) names.push_back(part);
    if (a.names.back() == ',') names.push_back("");
    for (const auto& n : names)
      if (n.empty()) throw ve::UsageError("--names: an empty name");
  }
  const std::string side = ve::names_side_file(a.output);
  check_outputs({a.output, side, a.report}, inputs);
  std::vector<ve::Volume> volumes;
  volumes.reserve(sources.size());
  for (const auto& s : sources) volumes.push_back(ve::read_volume(s.path));
  std::vector<const ve::Volume*> ptrs;
  for (const auto& v : volumes) ptrs.push_back(&v);
  const ve::MergeResult r = ve::merge_labels(sources, ptrs, names);
  // .seg.nrrd: Slicer's file, which shows the objects with their names and colours.
  if (ve::is_slicer_segmentation_path(a.output)) {
    ve::write_slicer_segmentation(ve::merged_segmentation(r, !names.empty()), a.output);
  } else {
    ve::write_volume(r.labels, a.output);
  }
  ve::write_file_atomically(side, ve::merge_names_json(r).dump(2) + "\n");
  json rep = ve::merge_names_json(r);
  rep["command"] = "merge";
  rep["output"] = a.output;
  rep["names_file"] = side;
  rep["objects"] = stats_json(ve::label_statistics(r.labels), r.labels.grid());
  finish(a.report, rep, clock);
}

// --- field ------------------------------------------------------------------------------------------------------

struct FieldArgs {
  std::string input, labels, output, report, method = "sdf";
  uint32_t label = 1;
  double offset = 300;
  ve::SdfOptions sdf;
};

void run_field(const FieldArgs& a) {
  ve::RunClock clock;
  check_outputs({a.output, a.report}, {a.input, a.labels});
  const ve::Volume ct = ve::read_volume(a.input);
  const ve::Volume labels = ve::read_volume(a.labels);
  if (!labels.grid().same_geometry(ct.grid()))
    throw ve::InputError(a.labels, "lies on another grid (" + labels.grid().describe() + ") than " + a.input + " (" +
                                       ct.grid().describe() + ")");
  if (is_float(labels.type())) throw ve::InputError(a.labels, "is no label volume: its voxels are float");
  const auto stats = ve::label_statistics(labels);
  const auto it = std::find_if(stats.begin(), stats.end(), [&](const auto& s) { return s.label == a.label; });
  if (it == stats.end()) {
    std::string have;
    for (const auto& s : stats) have += (have.empty() ? "" : ", ") + std::to_string(s.label);
    throw ve::InputError(a.labels, "holds no voxel with label " + std::to_string(a.label) +
                                       (have.empty() ? " (it is empty)" : " (labels: " + have + ")"));
  }
  json rep = {{"command", "field"}, {"input", a.input}, {"labels", a.labels}, {"label", a.label},
              {"method", a.method}, {"output", a.output}, {"object", ve::label_json(*it, ct.grid())},
              {"convention", "inside = value above the threshold"}};
  if (a.method == "lift") {
    int64_t clamped = 0;
    const ve::Volume f = ve::lift_field(ct, labels, a.label, a.offset, &clamped);
    ve::write_volume(f, a.output);
    rep["offset"] = a.offset;
    rep["clamped_voxels"] = clamped;
    rep["scene_field"] = {{"label", a.label}, {"field", "lifted"}, {"offset", a.offset}};
  } else if (a.method == "sdf") {
    const ve::SdfField f = ve::sdf_field(labels, a.label, a.sdf, a.labels);
    ve::write_volume(f.field, a.output);
    rep["slope_per_mm"] = a.sdf.slope;
    rep["true_boundary_threshold"] = a.sdf.iso;
    rep["threshold_range_volume_within_5pct"] = f.threshold_range_5pct;
    rep["surface_offset_mm_per_unit"] = 1.0 / a.sdf.slope;
    rep["equivalent_radius_mm"] = f.equivalent_radius_mm;
    rep["calibration_mm"] = f.calibration_mm;
    rep["box_origin_index"] = f.box_origin;
    rep["box_size"] = f.field.grid().size;
    rep["outside_value"] = f.outside;
    rep["scene_field"] = {{"label", a.label}, {"field", "volume"}, {"file", a.output}};
  } else {
    throw ve::UsageError("--method must be lift or sdf");
  }
  finish(a.report, rep, clock);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app(kDescription, "vesegment");
  ve::add_version(app);
  app.require_subcommand(1);

  GrowArgs ga;
  auto* grow = app.add_subcommand("grow", "Objects above --start, n biggest kept (or those with seeds), grown as the "
                                          "threshold falls by --step to --stop until they meet (paper section 4)");
  grow->add_option("--input", ga.input, "CT volume")->required();
  number(grow, "--start", ga.start, "start threshold (value >= start is above)")->required();
  number(grow, "--stop", ga.stop, "last, lowest threshold")->required();
  number(grow, "--step", ga.step, "threshold decrement per level")->required();
  grow->add_option("--objects", ga.objects, "keep the N biggest objects at the start threshold");
  grow->add_option("--min-voxels", ga.min_voxels, "drop objects smaller than this at the start threshold");
  grow->add_option("--seeds", ga.seeds, "JSON of seed points (markers format): keep the objects containing them");
  grow->add_option("--connectivity", ga.connectivity, "6 or 26")->check(CLI::IsMember({6, 26}));
  grow->add_option("--output", ga.output, "label volume (1..N by size)")->required();
  grow->add_option("--report", ga.report, "JSON report");
  add_threads_option(grow, ga.threads);

  WatershedArgs wa;
  auto* ws = app.add_subcommand("watershed", "Watershed of the gradient magnitude from its regional minima, basins "
                                             "shallower than --level merged");
  ws->add_option("--input", wa.input, "CT volume")->required();
  number(ws, "--sigma-mm", wa.sigma_mm, "Gaussian derivative sigma in mm")->required();
  number(ws, "--level", wa.level, "merge basins shallower than this fraction of the gradient range (ITK Level)")
      ->capture_default_str();
  ws->add_option("--connectivity", wa.connectivity, "6 or 26")->check(CLI::IsMember({6, 26}));
  ws->add_option("--output", wa.output, "label volume (basins 1..N by size)")->required();
  ws->add_option("--report", wa.report, "JSON report");
  add_threads_option(ws, wa.threads);

  MarkersArgs ma;
  auto* mk = app.add_subcommand("markers", "Watershed from markers on the gradient magnitude");
  mk->add_option("--input", ma.input, "CT volume")->required();
  mk->add_option("--markers", ma.markers,
                 "markers JSON {\"coordinates\": \"index\"|\"world\", \"markers\": [{\"label\", \"point\", "
                 "\"radius_mm\"}]} or a marker label volume on the scan's grid")
      ->required();
  number(mk, "--sigma-mm", ma.sigma_mm, "Gaussian derivative sigma in mm")->capture_default_str();
  mk->add_option("--keep", ma.keep, "keep only these labels, e.g. 1,3");
  mk->add_option("--refine-threshold", ma.refine_threshold,
                 "move the kept objects' boundaries onto their iso-contour at this value (the threshold they are "
                 "rendered at), so that their surfaces are the scan's, not their masks'")
      ->check(ve::finite_number());
  number(mk, "--refine-band-mm", ma.refine_band_mm, "how far a refined boundary may move outwards")
      ->check(CLI::Range(0.0, 50.0))
      ->capture_default_str();
  mk->add_option("--connectivity", ma.connectivity, "6 or 26")->check(CLI::IsMember({6, 26}));
  mk->add_option("--output", ma.output, "label volume")->required();
  mk->add_option("--report", ma.report, "JSON report");
  add_threads_option(mk, ma.threads);

  MergeArgs ra;
  auto* mg = app.add_subcommand("merge", "Several label volumes into one scene label volume: source i becomes "
                                         "label i, earlier sources win overlaps; names and colours go to "
                                         "<output>.json, and into the file itself for a .seg.nrrd (3D Slicer)");
  mg->add_option("sources", ra.sources, "file.nrrd:label (or file.nrrd for every non-zero voxel)")->required();
  mg->add_option("--output", ra.output, "scene label volume (.seg.nrrd: 3D Slicer's segmentation)")->required();
  mg->add_option("--names", ra.names, "comma-separated names, one per source");
  mg->add_option("--report", ra.report, "JSON report");

  FieldArgs fa;
  auto* fd = app.add_subcommand("field", "An artificial iso-surface for an object whose boundary is no iso-surface");
  fd->add_option("--input", fa.input, "CT volume")->required();
  fd->add_option("--labels", fa.labels, "label volume on the scan's grid")->required();
  fd->add_option("--label", fa.label, "the object's label")->required();
  fd->add_option("--method", fa.method, "sdf (default: smoothed signed distance) or lift (the paper's offset)")->capture_default_str()
      ->check(CLI::IsMember({"lift", "sdf"}));
  number(fd, "--offset", fa.offset, "lift: added to the object's voxels")->capture_default_str();
  number(fd, "--slope", fa.sdf.slope, "sdf: value units per mm of distance")->capture_default_str();
  number(fd, "--iso", fa.sdf.iso, "sdf: the threshold that gives the object's true boundary")->capture_default_str();
  number(fd, "--smooth-mm", fa.sdf.smooth_mm, "sdf: Gaussian sigma on the distance field (0 = mean spacing)");
  number(fd, "--margin-mm", fa.sdf.margin_mm, "sdf: box margin around the object (0 = automatic)");
  fd->add_option("--output", fa.output, "lift: full volume; sdf: float sub-volume on the scan's lattice")->required();
  fd->add_option("--report", fa.report, "JSON report (the threshold conventions)");

  const auto airway = add_airway_commands(app);
  const auto evaluation = add_evaluation_commands(app);
  const auto import = add_import_commands(app);
  const auto scene = add_scene_commands(app);

  return ve::run_tool(app, argc, argv, [&] {
    if (grow->parsed()) run_grow(ga);
    if (ws->parsed()) run_watershed(wa);
    if (mk->parsed()) run_markers(ma);
    if (mg->parsed()) run_merge(ra);
    if (fd->parsed()) run_field(fa);
    airway();
    evaluation();
    import();
    scene();
  });
}
