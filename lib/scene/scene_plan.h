// Scene composition (issue 38): which objects a fly-through shows behind the airway wall, at which levels, in which
// colours and with which cues, from the scan's own data, and a report that says why. `vesegment scene` is its front
// end; the scripts only chain tools.
//
// Objects come from a segmentation made elsewhere (each at its own level, object_level.h), or by default: on a
// contrast scan the blood pool grown competitively with bone competing and then left out (paper section 4); on a
// scan without contrast the lung vessels (lung_vessels.h); where neither is found, the wall alone, with a warning.
#pragma once
#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/volume.h"
#include "io/segmentation_io.h"
#include "scene/object_level.h"
#include "scene/scan_units.h"
#include "scene/scene_constants.h"
#include "segment/artificial_field.h"

namespace ve {

struct SceneObject {
  uint32_t label = 0;  // its value in ScenePlan::labels, and its object number in the scene
  std::string name;
  std::array<float, 3> color{1, 1, 1};
  double level = 0;  // the scene's threshold for it
  ObjectSurface surface = ObjectSurface::ScanIsoSurface;
  std::string source;  // "segmentation", "contrast growing" or "lung vessels"
  std::string rule;    // why this level, in words
  nlohmann::json measured;  // the values inside and around it that the rule used
  int64_t voxels = 0;
  bool target = false;
  // The object's field when it is no masked one: the capped scan (capped_field.h) of a mask made elsewhere, or the
  // smooth mask surface of one with no edge.
  std::optional<SdfField> field;
  double capped_share = -1;  // capped scan only: the share of its surface cells the mask's smooth cap decides
  // A large object's share of boundary voxels that touch voxels outside it at or above its level (measured only for
  // those: it decides whether the masked field will do).
  double mask_step_share = -1;
};

struct SceneOptions {
  std::string target_object;  // an object's name: drawn even where others hide it
  // The wall is semi-transparent only where an object lies behind it within reach_mm, closing over fade_mm beyond;
  // reach 0 leaves it semi-transparent everywhere (the paper's composite view as it was).
  double wall_opening_reach_mm = scene_constants::kWallOpeningReachMm;
  double wall_opening_fade_mm = scene_constants::kWallOpeningFadeMm;
  int threads = 1;
};

struct ScenePlan {
  ScanUnits units;
  std::string kind;  // "segmentation", "contrast", "non-contrast" or "wall only"
  double wall_level = 0;
  std::vector<uint16_t> labels;  // on the scan's grid; only the shown objects' labels
  std::vector<SceneObject> objects;
  SceneOptions options;
  std::vector<std::string> warnings;
  nlohmann::json found;  // what the default objects' search measured (growing, lungs)
};

// The segmentation's segments (one layer on the scan's grid, as flatten() makes it) each at its own level: where the
// scan shows an edge, its iso-surface with the mask moved onto it (boundary_refinement.h); elsewhere the mask's own
// smooth surface. Throws InputError(file, ...) for a segmentation with no voxel, UsageError for a target it lacks.
ScenePlan plan_segmentation_scene(const Volume& ct, const Segmentation& flat, const SceneOptions& options,
                                  const std::string& file);

// The default objects of the scan: the contrast blood pool, or the lung vessels, or none (a warning). `airway_lumen`
// (0/1 on the scan's grid, may be null) keeps the airway's wall out of the lung vessels.
ScenePlan plan_default_scene(const Volume& ct, const std::vector<uint8_t>* airway_lumen, const SceneOptions& options,
                             const std::string& file);

// The tint of objects close behind the wall: yellow unless an object's colour lies within kTintMinColourDistance of
// it; then the candidate furthest from every object's colour.
std::array<float, 3> behind_wall_tint_color(const std::vector<std::array<float, 3>>& object_colours);

enum class SceneView {
  Surface,     // the wall alone, opaque
  Background,  // the objects alone
  Composite,   // the wall semi-transparent over the objects, with the composite view's cues
};
// verender's scene JSON (render/README.md, "Scene JSON"). Background with no object is null.
nlohmann::json scene_json(const ScenePlan& plan, SceneView view);
// vebuild-octree's --fields JSON; `field_files` names the field volume of each SmoothMask object, in object order.
nlohmann::json fields_json(const ScenePlan& plan, const std::vector<std::string>& field_files);
// What was chosen and why: the units, the kind of scene, per object its level, rule and measurements, warnings.
nlohmann::json scene_report(const ScenePlan& plan);

}  // namespace ve
