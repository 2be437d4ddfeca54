// The paper's thresholding-based segmentation of objects brighter than their surroundings (section 4): objects
// above a start threshold, all but the n biggest deleted, then grown while the threshold is lowered step by step
// until they collide.
#pragma once
#include <cstdint>
#include <vector>

#include "core/volume.h"

namespace ve {

struct GrowOptions {
  double start = 0;  // "above" means value >= threshold throughout
  double stop = 0;   // the last level; start >= stop
  double step = 1;   // > 0; the levels are start, start - step, ... and finally stop itself
  int objects = 1;   // keep the n biggest objects at the start level (ignored with seeds); at most 32000
  int64_t min_voxels = 1;            // and of those only the ones with at least this many voxels
  std::vector<int64_t> seeds;        // linear indices: keep the objects containing them instead
  int connectivity = 6;
  int threads = 1;  // for the final passes over the volume (the lock-step growing is serial); no effect on the result
};

struct GrowContact {
  uint32_t label = 0;    // the other object
  double threshold = 0;  // the level at which they first met
};

struct GrownObject {
  uint32_t label = 0;             // final label: 1..n by final size, largest first
  int64_t start_voxels = 0;       // size at the start threshold
  int64_t voxels = 0;             // final size
  double last_growth = 0;         // the lowest level at which it still gained voxels (start if never)
  bool stopped_by_contact = false;  // it met another object (else it ran out of voxels above the levels)
  std::vector<GrowContact> met;   // ordered by label
  std::vector<std::size_t> seeds;  // indices into GrowOptions::seeds that lie in it
};

struct GrowResult {
  std::vector<uint16_t> labels;  // on the input grid, 0 = background
  std::vector<GrownObject> objects;  // by label
  std::vector<double> levels;
  int64_t contested_voxels = 0;  // reached by two objects at once and left to neither
  int64_t components_at_start = 0;
};

// Growth is fair: at each level all objects advance together one breadth-first layer at a time (lock-step), and a
// voxel is decided only when its whole layer is known. A voxel first reached in a layer goes to the object that
// reached it then (arrival); reached by several objects in the same layer it goes to the one owning most of its
// neighbours (the connectivity's), and on an exact tie to none: it stays background and blocks both for good
// ("one voxel one object: objects that meet stop there"). So the result does not depend on scan order, object
// numbering or seed order: mirroring the input mirrors the output.
// Throws UsageError for bad options and InputError(file, ...) when nothing lies above the start threshold or a
// seed lies below it. Working memory: 2 bytes a voxel plus the fronts and the start components' runs (16 bytes
// a run of voxels above the start threshold along x, see threshold_components.h).
GrowResult grow_regions(const Volume& volume, const GrowOptions& options, const std::string& file = "");

}  // namespace ve
