// Moving objects' label boundaries onto their own iso-contours, so that a masked object's surface is the scan's
// iso-surface and not the edge of its mask. A watershed ends an object at the gradient maximum, where the scan is
// still well above the threshold it is rendered at, and a neighbour grown further down takes its partial-volume rim;
// both draw the mask's voxel steps instead of the surface (render/README.md, "mask-boundary pixels").
#pragma once
#include <cstdint>
#include <vector>

#include "core/volume.h"

namespace ve {

struct RefineOptions {
  // Per label (index = label value, 0 unused): the threshold the object is rendered at; labels beyond the list,
  // or with a NaN entry, are left as they are.
  std::vector<double> thresholds;
  double band_mm = 3.0;  // how far a boundary may move outwards
};

struct RefineResult {
  std::vector<uint16_t> labels;  // on the scan's grid
  std::vector<int64_t> gained, lost;  // per label: voxels taken from the background or other objects, and given up
};

// Each refined object keeps its core, the voxels brighter than half way between its threshold and its median, and
// all objects then grow back together in decreasing order of the scan's value, 26-connected, each only into voxels
// at or above its own threshold and within band_mm of where the objects were: where two objects meet, the border
// falls at the darkest voxels between them (the wall); elsewhere each label ends where the scan drops below the
// object's threshold. A refined object's voxels that no object takes back (below every threshold) stay its own.
// Deterministic (ties broken by voxel index). Throws UsageError for a label volume on another grid.
RefineResult refine_boundaries(const Volume& scan, const std::vector<uint16_t>& labels, const RefineOptions& options);

}  // namespace ve
