#include "scene/scene_plan.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <sstream>

#include "core/error.h"
#include "scene/capped_field.h"
#include "scene/lung_vessels.h"
#include "scene/scene_constants.h"
#include "scene/value_quantiles.h"
#include "segment/boundary_refinement.h"
#include "segment/region_growing.h"
#include "segment/segmentation_report.h"

namespace ve {

namespace {

using namespace scene_constants;
using nlohmann::json;

// Scene JSON keeps four decimals: floats printed in full (0.8500000238418579) say nothing more.
double rounded(double v) { return std::round(v * 1e4) / 1e4; }
json colour_json(const std::array<float, 3>& c) { return {rounded(c[0]), rounded(c[1]), rounded(c[2])}; }

double voxel_ml(const Grid& g) { return g.spacing[0] * g.spacing[1] * g.spacing[2] / 1000.0; }

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

ScenePlan new_plan(const Volume& ct, const SceneOptions& options) {
  ScenePlan plan;
  plan.units = scan_units(ct);
  plan.options = options;
  plan.wall_level = plan.units.level(kWallHU, kWallWindowedFraction);
  return plan;
}

// The scene holds at most 16 surfaces, the wall one of them.
void keep_within_scene_limit(ScenePlan& plan) {
  constexpr std::size_t kMaxObjects = 15;
  if (plan.objects.size() <= kMaxObjects) return;
  std::vector<char> dropped(65536, 0);
  std::ostringstream names;
  for (std::size_t i = kMaxObjects; i < plan.objects.size(); ++i) {
    dropped[plan.objects[i].label] = 1;
    names << (i > kMaxObjects ? ", " : "") << plan.objects[i].name;
  }
  for (uint16_t& l : plan.labels)
    if (dropped[l]) l = 0;
  plan.objects.resize(kMaxObjects);
  plan.warnings.push_back("a scene shows at most 15 objects behind the wall: left out " + names.str());
}

void mark_target(ScenePlan& plan) {
  const std::string& want = plan.options.target_object;
  if (want.empty()) return;
  for (SceneObject& o : plan.objects)
    if (lower(o.name) == lower(want)) {
      o.target = true;
      return;
    }
  std::string known;
  for (const SceneObject& o : plan.objects) known += (known.empty() ? "" : ", ") + o.name;
  throw UsageError("--target-object " + want + ": the scene has no object of that name (it has: " +
                   (known.empty() ? "none" : known) + ")");
}

int64_t count_label(const std::vector<uint16_t>& labels, uint32_t label) {
  return std::count(labels.begin(), labels.end(), static_cast<uint16_t>(label));
}

// The share of an object's boundary voxels (a 6-neighbour outside it) that touch a voxel outside it at or above its
// level: where its masked field would draw the mask's voxel steps rather than the scan's surface.
double mask_step_share(const Volume& ct, const Volume& labels, const LabelStats& box, uint32_t label, double level) {
  const Grid& g = ct.grid();
  int64_t boundary = 0, steps = 0;
  visit_scalars(ct, [&](const auto* scan) {
    visit_scalars(labels, [&](const auto* lab) {
      for (int64_t z = box.box_min[2]; z <= box.box_max[2]; ++z)
        for (int64_t y = box.box_min[1]; y <= box.box_max[1]; ++y)
          for (int64_t x = box.box_min[0]; x <= box.box_max[0]; ++x) {
            const int64_t i = g.linear_index(x, y, z);
            if (static_cast<uint32_t>(lab[i]) != label) continue;
            bool edge = false, step = false;
            const int64_t c[3] = {x, y, z}, stride[3] = {1, g.size[0], g.size[0] * g.size[1]};
            for (int a = 0; a < 3; ++a)
              for (int d = -1; d <= 1; d += 2) {
                if (c[a] + d < 0 || c[a] + d >= g.size[static_cast<std::size_t>(a)]) continue;
                const int64_t j = i + d * stride[a];
                if (static_cast<uint32_t>(lab[j]) == label) continue;
                edge = true;
                step |= static_cast<double>(scan[j]) >= level;
              }
            boundary += edge;
            steps += step;
          }
    });
  });
  return boundary ? static_cast<double>(steps) / static_cast<double>(boundary) : 0.0;
}

// An object of a segmentation made elsewhere: the mask's own smooth surface where the scan shows no edge (the
// artificial iso-surface of paper section 4); else the scan's iso-surface, capped smoothly a voxel and a half beyond
// the mask, so that a mask a voxel short of the scan's surface still shows it, and one cut off inside bright tissue
// ends smoothly. A capped or smooth field is a float copy on the object's box: an object whose box is large (a vessel
// tree's is the chest's) gets it only where its masked field would draw voxel steps on more than kMaxMaskStepShare of
// its boundary; otherwise it keeps the masked field, its boundary moved onto the scan's iso-contour. Returns true for
// an object that keeps its masked field.
bool make_field(SceneObject& o, const Volume& labels, const LabelStats& box, const std::string& file,
                const Volume& ct, std::vector<std::string>& warnings) {
  int64_t voxels = 1;
  for (int a = 0; a < 3; ++a) voxels *= box.box_max[a] - box.box_min[a] + 1;
  const bool small = voxels <= kMaxFieldBoxVoxels &&
                     static_cast<double>(voxels) <= kMaxFieldBoxShare * static_cast<double>(ct.grid().voxel_count());
  const std::string copy = " (" + std::to_string(std::max<int64_t>(1, voxels * 4 >> 20)) + " MiB)";
  if (o.surface == ObjectSurface::SmoothMask) {
    if (!small)
      warnings.push_back("\"" + o.name + "\" shows no edge in the scan: its smooth surface takes a float copy of its box" + copy);
    SdfOptions so;
    so.iso = o.level;
    o.field = sdf_field(labels, o.label, so, file);
    return false;
  }
  if (!small) {
    o.mask_step_share = mask_step_share(ct, labels, box, o.label, o.level);
    if (o.mask_step_share <= kMaxMaskStepShare) return true;
    warnings.push_back("\"" + o.name + "\" touches tissue as bright as itself on " +
                       std::to_string(static_cast<int>(std::lround(100 * o.mask_step_share))) +
                       " % of its boundary: its smooth cap takes a float copy of its box" + copy);
  }
  CappedField c = capped_field(ct, labels, o.label, o.level, file);
  o.capped_share = c.capped_share();
  o.field = std::move(c.field);
  return false;
}

// The contrast blood pool by competitive growing (paper section 4), bone competing and then left out. Returns the
// objects kept, relabelled 1..n by size; records every grown object's verdict in plan.found.
void grow_contrast_objects(const Volume& ct, ScenePlan& plan, const std::string& file) {
  const ScanUnits& u = plan.units;
  GrowOptions go;
  go.start = u.level(kGrowStartHU, kGrowStartWindowedFraction);
  go.stop = u.level(kGrowStopHU, kGrowStopWindowedFraction);
  go.step = (go.start - go.stop) / kGrowSteps;
  go.objects = kGrowObjects;
  go.connectivity = 26;  // an object takes every voxel above its level that a cell shares with it: its surface is
                         // then the scan's own iso-surface, not the mask's
  go.threads = plan.options.threads;
  json found = {{"start", go.start}, {"stop", go.stop}, {"step", go.step}};
  GrowResult r;
  try {
    r = grow_regions(ct, go, file);
  } catch (const InputError& e) {
    found["result"] = e.problem();
    plan.found["contrast_growing"] = found;
    return;
  }
  uint32_t top = 0;
  for (const auto& ob : r.objects) top = std::max(top, ob.label);
  const auto q = label_value_quantiles(ct, r.labels, top);
  std::vector<uint16_t> relabel(top + 1, 0);
  json verdicts = json::array();
  const Grid& g = ct.grid();
  for (const auto& ob : r.objects) {
    const ValueQuantiles& v = q[ob.label];
    const double ml = static_cast<double>(v.voxels) * voxel_ml(g);
    const bool bone = u.hounsfield && v.p90 - v.median >= kBoneSpreadHU;
    const bool blood = !u.hounsfield || (v.median >= u.level(kContrastBloodMinMedianHU, 0) && ml >= kContrastBloodMinMl);
    const char* verdict = v.voxels == 0 ? "empty" : bone ? "bone (left out)" : blood ? "shown" : "too small or too faint for contrast blood (left out)";
    verdicts.push_back({{"label", ob.label}, {"voxels", v.voxels}, {"volume_ml", ml}, {"median", v.median},
                        {"p90", v.p90}, {"verdict", verdict}});
    if (v.voxels == 0 || bone || !blood) continue;
    SceneObject o;
    o.label = static_cast<uint32_t>(plan.objects.size() + 1);
    relabel[ob.label] = static_cast<uint16_t>(o.label);
    const bool first = plan.objects.empty();
    o.name = !u.hounsfield ? "bright object " + std::to_string(o.label)
             : first       ? "contrast blood pool"
                           : "contrast-enhanced object " + std::to_string(o.label);
    o.color = first ? kBloodColour : kGrownPalette[plan.objects.size() % kGrownPalette.size()];
    o.level = go.stop;
    o.source = "contrast growing";
    std::ostringstream why;
    why << "grown competitively from " << go.start << " down to " << go.stop
        << ": its label ends where the scan falls below this level, so its surface is the scan's iso-surface";
    o.rule = why.str();
    o.measured = verdicts.back();
    plan.objects.push_back(o);
  }
  found["objects"] = verdicts;
  plan.found["contrast_growing"] = found;
  if (plan.objects.empty()) return;
  plan.labels.resize(r.labels.size());
  for (std::size_t i = 0; i < r.labels.size(); ++i) plan.labels[i] = relabel[r.labels[i]];
  for (SceneObject& o : plan.objects) o.voxels = count_label(plan.labels, o.label);
}

void add_lung_vessels(const Volume& ct, const std::vector<uint8_t>* airway, ScenePlan& plan) {
  const LungVessels lv = find_lung_vessels(ct, plan.units, airway);
  plan.found["lungs"] = {{"components", lv.lungs}, {"air_ml", lv.lung_ml}, {"median", lv.lung_median},
                         {"vessel_level", lv.level}, {"vessel_voxels", lv.voxels}};
  for (const auto& w : lv.warnings) plan.warnings.push_back(w);
  if (lv.voxels == 0) return;
  SceneObject o;
  o.label = 1;
  o.name = "lung vessels";
  o.color = kLungVesselColour;
  o.level = lv.level;
  o.source = "lung vessels";
  std::ostringstream why;
  why << "tissue inside the lungs above half way between the lungs' median (" << lv.lung_median << ") and blood ("
      << plan.units.level(kBloodHU, kBloodWindowedFraction) << ")";
  o.rule = why.str();
  o.measured = plan.found["lungs"];
  o.voxels = lv.voxels;
  plan.labels.assign(lv.mask.begin(), lv.mask.end());
  plan.objects.push_back(o);
}

}  // namespace

ScenePlan plan_segmentation_scene(const Volume& ct, const Segmentation& flat, const SceneOptions& options,
                                  const std::string& file) {
  ScenePlan plan = new_plan(ct, options);
  plan.kind = "segmentation";
  const Grid& g = ct.grid();
  if (flat.layers.size() != 1) throw std::logic_error("plan_segmentation_scene: flatten() the segmentation first");
  plan.labels.resize(static_cast<std::size_t>(g.voxel_count()));
  visit_scalars(flat.layers[0], [&](const auto* p) {
    for (std::size_t i = 0; i < plan.labels.size(); ++i) plan.labels[i] = static_cast<uint16_t>(p[i]);
  });
  const std::vector<ObjectLevel> levels = measure_object_levels(ct, plan.labels);
  if (levels.empty()) throw InputError(file, "holds no voxel on the scan's grid");
  std::vector<const ObjectLevel*> by_label(65536, nullptr);
  for (const auto& l : levels) by_label[l.label] = &l;
  const Volume label_vol = label_volume(plan.labels, g);
  std::vector<LabelStats> boxes(65536);
  for (const LabelStats& st : label_statistics(plan.labels, g)) boxes[st.label] = st;
  RefineOptions ro;  // for the objects that keep their masked field
  ro.thresholds.assign(65536, std::numeric_limits<double>::quiet_NaN());
  ro.band_mm = kRefineBandVoxels * std::min({g.spacing[0], g.spacing[1], g.spacing[2]});
  bool refine = false;
  for (const Segment& s : flat.segments) {
    const ObjectLevel* l = by_label[s.label];
    if (!l) {
      plan.warnings.push_back("segment \"" + s.name + "\" has no voxel on the scan's grid: left out");
      continue;
    }
    SceneObject o;
    o.label = s.label;
    o.name = s.name;
    o.color = s.color;
    o.level = l->level;
    o.surface = l->surface;
    o.source = "segmentation";
    o.rule = l->rule;
    o.measured = l->json();
    if (make_field(o, label_vol, boxes[s.label], file, ct, plan.warnings)) ro.thresholds[s.label] = o.level, refine = true;
    plan.objects.push_back(std::move(o));
  }
  if (refine) plan.labels = refine_boundaries(ct, plan.labels, ro).labels;
  for (SceneObject& o : plan.objects) o.voxels = count_label(plan.labels, o.label);
  keep_within_scene_limit(plan);
  mark_target(plan);
  return plan;
}

ScenePlan plan_default_scene(const Volume& ct, const std::vector<uint8_t>* airway_lumen, const SceneOptions& options,
                             const std::string& file) {
  ScenePlan plan = new_plan(ct, options);
  grow_contrast_objects(ct, plan, file);
  if (!plan.objects.empty()) {
    plan.kind = "contrast";
  } else {
    add_lung_vessels(ct, airway_lumen, plan);
    plan.kind = plan.objects.empty() ? "wall only" : "non-contrast";
  }
  if (plan.objects.empty()) {
    plan.labels.assign(static_cast<std::size_t>(ct.grid().voxel_count()), 0);
    plan.warnings.push_back("no object found to show behind the wall (no contrast blood pool, no lung vessels): the "
                            "wall alone");
  }
  keep_within_scene_limit(plan);
  mark_target(plan);
  return plan;
}

std::array<float, 3> behind_wall_tint_color(const std::vector<std::array<float, 3>>& object_colours) {
  auto gap = [&](const std::array<float, 3>& c) {
    double best = std::numeric_limits<double>::infinity();
    for (const auto& o : object_colours) {
      double d2 = 0;
      for (int k = 0; k < 3; ++k) d2 += (double(c[k]) - o[k]) * (double(c[k]) - o[k]);
      best = std::min(best, std::sqrt(d2));
    }
    return best;
  };
  if (gap(kTintCandidates[0]) >= kTintMinColourDistance) return kTintCandidates[0];
  return *std::max_element(kTintCandidates.begin(), kTintCandidates.end(),
                           [&](const auto& a, const auto& b) { return gap(a) < gap(b); });
}

namespace {

json wall_surface(const ScenePlan& plan) {
  return {{"name", "airway wall"}, {"object", 0}, {"threshold", rounded(plan.wall_level)},
          {"color", colour_json(kWallColour)}};
}

json object_surface(const SceneObject& o) {
  json j = {{"name", o.name}, {"object", o.label}, {"threshold", rounded(o.level)}, {"color", colour_json(o.color)},
            {"opacity", 1.0}};
  if (o.target) j["target"] = true;
  return j;
}

std::vector<std::array<float, 3>> object_colours(const ScenePlan& plan) {
  std::vector<std::array<float, 3>> c;
  for (const auto& o : plan.objects) c.push_back(o.color);
  return c;
}

}  // namespace

json scene_json(const ScenePlan& plan, SceneView view) {
  json surfaces = json::array();
  json scene = {{"background", {0, 0, 0}}};
  json wall = wall_surface(plan);
  if (view == SceneView::Surface || (view == SceneView::Composite && plan.objects.empty())) {
    wall["opacity"] = 1.0;
    surfaces.push_back(wall);
    scene["surfaces"] = surfaces;
    return scene;
  }
  if (view == SceneView::Composite) {
    wall["opacity"] = {{"facing", kWallOpacity.facing}, {"edge", kWallOpacity.edge}, {"exponent", kWallOpacity.exponent}};
    surfaces.push_back(wall);
    scene["depth_cue"] = {{"near_mm", kDepthCueNearMm}, {"far_mm", kDepthCueFarMm}};
    scene["behind_wall_tint"] = {{"color", colour_json(behind_wall_tint_color(object_colours(plan)))},
                                 {"near_mm", kTintNearMm}, {"far_mm", kTintFarMm}};
    if (plan.options.wall_opening_reach_mm > 0)
      scene["wall_opening"] = {{"reach_mm", plan.options.wall_opening_reach_mm},
                               {"fade_mm", plan.options.wall_opening_fade_mm}};
  }
  if (plan.objects.empty()) return nullptr;
  for (const auto& o : plan.objects) surfaces.push_back(object_surface(o));
  scene["surfaces"] = surfaces;
  return scene;
}

json fields_json(const ScenePlan& plan, const std::vector<std::string>& field_files) {
  json objects = json::array();
  std::size_t next_file = 0;
  for (const auto& o : plan.objects) {
    json e = {{"label", o.label}, {"name", o.name}};
    if (o.field) {
      e["field"] = "volume";
      e["file"] = field_files.at(next_file++);
      e["outside"] = o.field->outside;
    } else {
      e["field"] = "masked";
    }
    objects.push_back(e);
  }
  return {{"objects", objects}};
}

json scene_report(const ScenePlan& plan) {
  const std::array<float, 3> tint = behind_wall_tint_color(object_colours(plan));
  json objects = json::array();
  for (const auto& o : plan.objects) {
    json e = {{"label", o.label}, {"name", o.name}, {"color", colour_json(o.color)}, {"level", o.level},
              {"surface", object_surface_name(o.surface)}, {"source", o.source}, {"rule", o.rule},
              {"voxels", o.voxels}, {"measured", o.measured}, {"target", o.target}};
    e["field"] = !o.field ? "masked" : o.capped_share >= 0 ? "capped scan" : "smooth mask";
    if (o.field) e["field_box"] = {{"origin", o.field->box_origin}, {"size", o.field->field.grid().size}};
    if (o.capped_share >= 0) e["capped_share"] = o.capped_share;
    if (o.mask_step_share >= 0) e["mask_step_share"] = o.mask_step_share;
    objects.push_back(e);
  }
  std::ostringstream wall_rule;
  wall_rule << (plan.units.hounsfield ? "-500 HU" : "8 % up the value range (display-windowed)")
            << ": half way between tracheal air and the wall's soft tissue";
  const bool yellow = tint == kTintCandidates[0];
  return {{"units", plan.units.json()},
          {"kind", plan.kind},
          {"wall", {{"level", plan.wall_level}, {"rule", wall_rule.str()}}},
          {"objects", objects},
          {"behind_wall_tint", {{"color", colour_json(tint)},
                                {"why", yellow ? "yellow: no object's colour lies near it"
                                               : "yellow lies near an object's colour: the candidate furthest from them all"}}},
          {"wall_opening", {{"reach_mm", plan.options.wall_opening_reach_mm}, {"fade_mm", plan.options.wall_opening_fade_mm}}},
          {"found", plan.found},
          {"warnings", plan.warnings}};
}

}  // namespace ve
