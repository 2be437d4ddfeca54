// Connected components of the voxels at or above a threshold, the start labelling of the paper's region growing
// (section 4: "all objects above the start threshold, all but the n biggest deleted").
// Found run by run along the rows (scan-line labelling with union-find over runs): the volume is read once in
// memory order, where a breadth-first flood jumps between slices at every step. The result is the runs
// themselves, so no per-voxel label array is needed to hold components that are about to be deleted.
#pragma once
#include <cstdint>
#include <vector>

#include "core/volume.h"

namespace ve {

struct ThresholdComponents {
  struct Run {
    uint32_t begin = 0, end = 0;  // linear voxel indices [begin, end) within one row
    uint32_t component = 0;       // index into `components`
  };
  struct Component {
    int64_t size = 0;
    uint32_t first = 0;  // its first voxel in scan order
  };
  std::vector<Run> runs;              // in scan order
  std::vector<Component> components;  // in order of their first voxel

  // The component holding voxel v, or -1 when v lies below the threshold (or outside the volume).
  int64_t component_of(int64_t v) const;
};

// Voxels with static_cast<double>(value) >= threshold (NaN never is), joined with the 6 or 26 neighbours.
// Throws UsageError unless connectivity is 6 or 26, InputError(file, ...) for 4G voxels or more.
ThresholdComponents threshold_components(const Volume& volume, double threshold, int connectivity,
                                         const std::string& file = "");

}  // namespace ve
