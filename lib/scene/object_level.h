// Each object's level from its own data (issue 38): where an object given as a mask shows as an iso-surface of the
// scan, at which level, and where it does not (no edge between it and its surroundings), so that its mask's own smooth
// surface is drawn instead (the artificial iso-surface of paper section 4).
#pragma once
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/volume.h"

namespace ve {

enum class ObjectSurface {
  ScanIsoSurface,  // the scan's own iso-surface at `level`, the mask moved onto it (boundary_refinement.h)
  SmoothMask,      // the mask's smoothed signed distance (artificial_field.h), no terraces
};
const char* object_surface_name(ObjectSurface s);

struct ObjectLevel {
  uint32_t label = 0;
  int64_t voxels = 0, core_voxels = 0, shell_voxels = 0;
  double lowest = 0;  // the scan's lowest value in the mask: a masked field's floor
  double core_median = 0, shell_median = 0;
  double core_spread = 0, shell_spread = 0;  // 1.4826 x the median absolute deviation: how much each varies
  double noise = 0;  // the scan's noise sigma in the core, from neighbouring voxels' differences
  double level = 0;
  double shell_below = 0, core_above = 0;  // the shares of the shell below the level and of the core at or above it
  ObjectSurface surface = ObjectSurface::ScanIsoSurface;
  std::string rule;  // why, in words, for the report
  nlohmann::json json() const;
};

// Measures every label 1..65535 present in `labels` (on the scan's grid). The work for each object stays within its
// bounding box and a margin of a few voxels, so it grows with the objects, not with the scan.
std::vector<ObjectLevel> measure_object_levels(const Volume& ct, const std::vector<uint16_t>& labels);

}  // namespace ve
