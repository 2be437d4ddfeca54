// vesegment scene: the scene of a fly-through (lib/scene): which objects lie behind the airway wall, each at the level
// its own data gives, with the composite view's cues, and a report of what was chosen and why. The objects come from
// --segmentation, or by default from the scan (the contrast blood pool, or the lung vessels, or none).
#include <filesystem>
#include <memory>

#include "render/scene.h"
#include "scene/scene_plan.h"
#include "vesegment/common.h"

namespace vesegment {

namespace {

struct SceneArgs {
  std::string input, segmentation, structures, names, airway, output_dir, target_object;
  bool multilabel = false;
  ve::SceneOptions options;
  int threads = 0;
};

std::vector<std::string> split_names(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream s(text);
  std::string part;
  while (std::getline(s, part, ','))
    if (!part.empty()) out.push_back(part);
  return out;
}

std::vector<uint8_t> read_airway(const std::string& path, const ve::Grid& grid) {
  const ve::Volume v = ve::read_volume(path);
  if (!v.grid().same_geometry(grid)) throw ve::InputError(path, "lies on another grid than the scan");
  std::vector<uint8_t> lumen(static_cast<std::size_t>(grid.voxel_count()));
  ve::visit_scalars(v, [&](const auto* p) {
    for (std::size_t i = 0; i < lumen.size(); ++i) lumen[i] = p[i] != 0;
  });
  return lumen;
}

// Every scene goes through verender's own reader before it is written, so that a tool never writes a scene verender
// refuses.
void write_scene(const std::string& path, const json& scene) {
  ve::parse_scene(scene.dump(), path);
  ve::write_file_atomically(path, scene.dump(1) + "\n");
}

void run_scene(SceneArgs a) {
  ve::RunClock clock;
  namespace fs = std::filesystem;
  const fs::path dir(a.output_dir);
  auto out = [&](const std::string& name) { return (dir / name).string(); };
  const std::vector<std::string> outputs = {out("scene-labels.nrrd"), out("fields.json"), out("surface.json"),
                                            out("background.json"), out("both.json"), out("scene-report.json")};
  check_outputs(outputs, {a.input, a.segmentation, a.names, a.airway});
  a.options.target_object = a.target_object;
  a.options.threads = ve::resolve_threads(a.threads);
  Phases ph("vesegment scene", 3);
  const ve::Volume ct = ve::read_volume(a.input);
  ph.next();
  ve::ScenePlan plan;
  std::vector<std::string> reader_warnings;
  if (!a.segmentation.empty()) {
    ve::SegmentationReadOptions o;
    o.structures = split_names(a.structures);
    o.multilabel = a.multilabel;
    o.names_json = a.names;
    const ve::Segmentation seg = ve::on_grid(ve::read_segmentation(a.segmentation, o), ct.grid(), a.segmentation);
    if (seg.segments.empty()) throw ve::InputError(a.segmentation, "holds no segment");
    reader_warnings = seg.warnings;
    plan = ve::plan_segmentation_scene(ct, ve::flatten(seg).segmentation, a.options, a.segmentation);
  } else {
    std::vector<uint8_t> airway;
    if (!a.airway.empty()) airway = read_airway(a.airway, ct.grid());
    plan = ve::plan_default_scene(ct, a.airway.empty() ? nullptr : &airway, a.options, a.input);
  }
  for (const auto& w : reader_warnings) plan.warnings.insert(plan.warnings.begin(), w);
  ph.next();

  fs::create_directories(dir);
  std::vector<std::string> field_files;
  for (const auto& o : plan.objects)
    if (o.field) {
      const std::string name = "field-" + std::to_string(o.label) + ".nrrd";
      ve::write_volume(o.field->field, out(name));
      field_files.push_back(name);
    }
  ve::write_volume(ve::label_volume(plan.labels, ct.grid()), out("scene-labels.nrrd"));
  if (!plan.objects.empty()) ve::write_file_atomically(out("fields.json"), ve::fields_json(plan, field_files).dump(1) + "\n");
  write_scene(out("surface.json"), ve::scene_json(plan, ve::SceneView::Surface));
  const json background = ve::scene_json(plan, ve::SceneView::Background);
  if (!background.is_null()) write_scene(out("background.json"), background);
  write_scene(out("both.json"), ve::scene_json(plan, ve::SceneView::Composite));
  ph.next();
  for (const auto& w : plan.warnings) std::fprintf(stderr, "vesegment scene: warning: %s\n", w.c_str());
  for (const auto& o : plan.objects)
    std::fprintf(stderr, "vesegment scene: %s at %.1f (%s): %s\n", o.name.c_str(), o.level,
                 ve::object_surface_name(o.surface), o.rule.c_str());
  json rep = ve::scene_report(plan);
  rep["command"] = "scene";
  rep["input"] = a.input;
  rep["segmentation"] = a.segmentation;
  rep["outputs"] = {{"labels", outputs[0]}, {"fields", plan.objects.empty() ? "" : outputs[1]},
                    {"scenes", {outputs[2], background.is_null() ? "" : outputs[3], outputs[4]}},
                    {"field_volumes", field_files}};
  finish(out("scene-report.json"), rep, clock);
}

}  // namespace

std::function<void()> add_scene_commands(CLI::App& app) {
  auto a = std::make_shared<SceneArgs>();
  auto* sc = app.add_subcommand(
      "scene", "The scene of a fly-through: the objects behind the airway wall, each at the level its own data gives "
               "(or its mask's smooth surface where the scan shows no edge), from --segmentation or by default the "
               "contrast blood pool, else the lung vessels, else the wall alone; writes to --output-dir "
               "scene-labels.nrrd, fields.json (vebuild-octree --fields), field-<label>.nrrd, surface.json, "
               "background.json, both.json (verender --scene) and scene-report.json (each level and why)");
  sc->add_option("--input", a->input, "the CT scan")->required();
  sc->add_option("--segmentation", a->segmentation,
                 "objects made elsewhere: 3D Slicer .seg.nrrd, TotalSegmentator folder or --ml file, label map "
                 "(--names)");
  sc->add_option("--structures", a->structures, "segments to keep, by name, in this order");
  sc->add_flag("--ml", a->multilabel, "the segmentation is TotalSegmentator's multilabel file");
  sc->add_option("--names", a->names, "names JSON for a plain label map");
  sc->add_option("--airway", a->airway, "the airway lumen (vesegment airway), kept out of the lung vessels");
  sc->add_option("--output-dir", a->output_dir, "where the scene's files go")->required();
  sc->add_option("--target-object", a->target_object, "the object to draw even where others hide it (its name)");
  number(sc, "--wall-reach-mm", a->options.wall_opening_reach_mm,
         "the wall is semi-transparent only where an object lies within this distance behind it (0: everywhere)")
      ->check(CLI::Range(0.0, 1000.0))
      ->capture_default_str();
  number(sc, "--wall-fade-mm", a->options.wall_opening_fade_mm, "beyond the reach the wall closes over this distance")
      ->check(CLI::Range(0.1, 1000.0))
      ->capture_default_str();
  add_threads_option(sc, a->threads);
  return [=] {
    if (sc->parsed()) run_scene(*a);
  };
}

}  // namespace vesegment
