// The airway tree continued past the ends the global threshold reached, branch by branch, each at its own threshold
// (README "The tree as deep as the scan shows it"): the wavefront growing with locally adapted thresholds of the
// EXACT'09 methods (van Rikxoort et al.; Pulmonary Toolkit's explosion control per wavefront). A thin bronchus's
// lumen is partial-volumed to -700 .. -500 HU and the Gaussian the global sweep grows on raises it further, so the
// global threshold, held down by the widest leak, stops near the lobar bronchi; from each end the growth goes on in
// the unsmoothed scan at thresholds raised step by step, keeping the highest at which its own fronts do not leak.
#pragma once
#include <cstdint>
#include <vector>

#include "segment/airway_waves.h"

namespace ve::airway_internal {

// The local sweep's thresholds on a Hounsfield scan (HU, on the unsmoothed scan): from just above the air of a wide
// lumen up to where a voxel is half lumen, half wall (-480 HU for a wall of 40 HU): past that the wall itself is
// grown into.
inline constexpr double kExtensionFirstHounsfield = -900;
inline constexpr double kExtensionLastHounsfield = -500;
inline constexpr double kExtensionStepHounsfield = 50;
// None on a display-windowed scan: its lowest value holds the lumen, the lung and the fat alike (all below the
// window), so a threshold above it adds only partial-volumed wall, and the growth at it is the global sweep's.
// Measured on the windowed chest phantom (level 150, width 450): half the wall's voxels of every generation past the
// trachea lie at the window's floor, so no threshold separates a bronchus from the lung there.
// A growth continued from one end holds at most its branch's median cross-section times this length (and at least
// kMinExtensionVoxels, at most kMaxExtensionShare of the tree grown so far): beyond, it has left the airway through
// a leak whose fronts never widened enough for the leak test (on chest-cta resampled to 0.5 mm, 153 such growths
// each ran to the whole tree's size and took 5 of the 6.6 s). 300 mm: the paths from a segmental bronchus to its
// smallest bronchi, about 60 mm, times the cross-section's growth over their generations (1.26 a generation).
inline constexpr double kMaxSubtreeReachMm = 300;
inline constexpr double kMaxExtensionShare = 1.0;
inline constexpr int64_t kMinExtensionVoxels = 2000;

struct ExtensionResult {
  int64_t added_voxels = 0;
  int ends_tried = 0, ends_extended = 0, growths = 0;
};

// Continues `trunk` (grown at the global threshold; its kept voxels are set in `lumen`, 1) from each of its branch
// ends that did not leak. `thresholds` ascend, in stored values, tested with `hounsfield`'s rule (AirTest).
// The sweep reads `ct` unsmoothed. Adds the voxels grown to `lumen` (1); `order_of` as grow_tree's.
ExtensionResult extend_branch_ends(const Volume& ct, const Growth& trunk, const std::vector<double>& thresholds,
                                   bool hounsfield, const AirwayOptions& o, std::vector<uint8_t>& lumen,
                                   std::vector<int32_t>& order_of);

}  // namespace ve::airway_internal
