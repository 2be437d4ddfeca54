// The airway tree of a chest CT, found and segmented without a seed: the trachea is found in the axial slices as a
// compact air region of tracheal size near the left-right middle, followed over several slices; the tree is grown
// from it in waves with per-branch leak control (a front that suddenly widens has left the airway), at thresholds
// raised step by step until the volume jumps (the explosion control compared in EXACT'09). Works on Hounsfield
// scans and on display-windowed ones (air, lung and fat all at the lowest value), where only the geometry of the
// fronts separates the airway from the lung.
#pragma once
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/volume.h"
#include "segment/airway_branches.h"

namespace ve {

struct AirwayOptions {
  // A point in the trachea (continuous voxel index); unset: found automatically.
  std::optional<Vec3> seed_index;
  // A front wider than this many times its branch's recent width has left the airway.
  double leak_factor = 2.5;
  // No airway front is wider than this (mm^2; the trachea's cross-section is at most about 700 mm^2).
  double max_front_mm2 = 2500;
  // The sweep stops at the first threshold where more branches leak than at the one before, or where the volume
  // grows by more than this factor in one step (a leak the fronts did not catch): the threshold before it is used.
  double explosion_factor = 2.0;
  // A piece of a front narrower than a disc of this diameter (mm) is no branch of its own, while the tree is grown
  // (noise cuts fronts into small pieces); the branches of a finished lumen are told apart down to
  // kMinLabelledBranchDiameterMm (airway_branches.h).
  double min_branch_diameter_mm = 3.0;
  // The tree continued past the global threshold's ends, branch by branch at thresholds of their own
  // (airway_extension.h; Hounsfield scans only); false: the global threshold alone (EXACT'09's single-threshold
  // baseline).
  bool extend_ends = true;
  // Also label the branches (AirwaySegmentation::branches), on the scratch the growth already holds.
  bool branches = false;
  // Threads for the per-slice and smoothing work (the result is the same for any count).
  int threads = 1;
};

// One threshold of the sweep.
struct AirwayStep {
  double threshold = 0;
  int64_t voxels = 0;
  int leaks = 0;  // branches stopped by the leak control at this threshold
};

struct AirwayTree {
  // World LPS mm. The trachea's top is where the lumen leaves the scan or the larynx begins; the carina is the
  // centre of the last front before the trachea splits into the main bronchi.
  Vec3 trachea_top{};
  std::optional<Vec3> carina, left_main_bronchus, right_main_bronchus;
  std::vector<Vec3> branch_ends;  // the last front of each branch that ended inside the airway
};

struct AirwaySegmentation {
  std::vector<uint8_t> lumen;  // 0/1 on the scan's grid
  double threshold = 0;        // air is value < threshold (Hounsfield) or <= threshold (windowed), in stored values
  bool hounsfield = true;
  // Stored value = Hounsfield units + this: 1024 for a scan written without its rescale (air near 0, soft tissue
  // near 1024, bone above 1500; stored_hounsfield_offset), else 0.
  double hounsfield_offset = 0;
  // A display-windowed scan whose air lies above the window's floor is read as Hounsfield units through these two
  // of its values (window_inversion.h); both 0 otherwise.
  double window_air_value = 0, window_tissue_value = 0;
  bool leak_stopped = false;  // a branch was stopped by the leak control, or the sweep by an explosion
  int64_t voxels = 0;
  double volume_ml = 0;
  AirwayTree tree;
  std::vector<AirwayStep> sweep;
  // The growth past the global threshold's ends: voxels added, ends tried and continued.
  int64_t extension_voxels = 0;
  int ends_tried = 0, ends_extended = 0;
  std::optional<AirwayBranches> branches;  // with AirwayOptions::branches
  std::vector<std::string> warnings;
};

// 1024 when the scan looks like CT numbers stored without their rescale intercept: nothing below -200, values up
// to 1500 or more, a fifth or more of the voxels at 900 to 1200 (fat to blood, less 1024) and a twentieth or more
// below 300 (air and lung); else 0. A display-windowed scan (at most 255 here) is not taken for one.
double stored_hounsfield_offset(const Volume& ct);
// The same for a scan whose value range [lo, hi] the caller already has (one pass over the voxels fewer).
double stored_hounsfield_offset(const Volume& ct, double lo, double hi);

// Throws InputError("", "no trachea found in FILE: ...") when no slice run looks like a trachea or none is one (an
// air tube through the top of the chest, between the lungs, branching into them or reaching the scan's lower end:
// airway_anatomy.h; a seed given skips these checks), and
// InputError(file, ...) for a seed outside the grid or not in air.
AirwaySegmentation segment_airway(const Volume& ct, const AirwayOptions& options, const std::string& file);

// The landmarks of a lumen mask that is already an airway (from segment_airway or elsewhere): its topmost axial
// cross-section is taken as the trachea, and the branches are followed from there. Throws InputError(file, ...)
// for an empty mask.
// `order_scratch`: one int32 a voxel, all -1, kept by the caller across calls (restored before returning); null:
// allocated here.
AirwayTree airway_tree(const std::vector<uint8_t>& lumen, const Grid& grid, const std::string& file,
                       std::vector<int32_t>* order_scratch = nullptr);

}  // namespace ve
