// The branches of an airway lumen, one by one: each with its parent, generation, centre line, length, mean lumen
// diameter and end point, and a label volume of them for 3D Slicer (`vesegment airway --branch-labels`). Grown
// from the trachea's top in waves (airway_waves.h): a branch begins where a front falls apart into pieces of
// branch size; a stub shorter than its own width (a bump of the wall, a front cut by noise) is no branch and is
// given back to its parent, and a parent left with one child goes on as that child.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "core/volume.h"

namespace ve {

// A front's piece is told apart as a branch down to this diameter: a lumen of 1.5 mm, the thinnest a 1 mm scan
// shows, less its partial volume.
inline constexpr double kMinLabelledBranchDiameterMm = 1.0;
// A branch with no children shorter than this many of its own diameters (and than kMinBranchLengthMm) is a stub.
inline constexpr double kMinBranchLengthDiameters = 1.0;
inline constexpr double kMinBranchLengthMm = 2.0;

struct AirwayBranch {
  int id = 0;
  int parent = -1;     // -1: the trachea
  int generation = 0;  // trachea 0, main bronchi 1, lobar bronchi 2, ...
  std::vector<Vec3> centre_line;  // world LPS mm, from its parent's last point (where it leaves it) to its end
  double length_mm = 0;           // along the centre line
  double mean_diameter_mm = 0;    // of a circle of the branch's mean cross-section (its volume over its length)
  int64_t voxels = 0;
  Vec3 end{};  // world LPS mm, a lumen voxel of its last front
  std::vector<int> children;
};

struct AirwayBranches {
  std::vector<AirwayBranch> branches;  // branches[i].id == i; parents before their children
  // On the lumen's grid: 0 outside the branches (and for lumen not connected to the trachea), else id + 1.
  std::vector<int32_t> label;
};

// Throws InputError(file, ...) for an empty lumen.
// `order_scratch` as airway_tree's.
AirwayBranches airway_branches(const std::vector<uint8_t>& lumen, const Grid& grid, const std::string& file,
                               std::vector<int32_t>* order_scratch = nullptr);

// The tree seen from the front (world -y, LPS; the patient's right on the image's left, superior up), one pixel a
// millimetre of the smallest spacing, each branch in its generation's colour (kGenerationColours, the last one for
// all deeper), darker with depth: a look at how deep the tree goes. RGB, row by row from the top.
struct TreeImage {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;
};
TreeImage generation_image(const AirwayBranches& branches, const Grid& grid);
// Generation 0 (the trachea) to 9 and deeper.
inline constexpr uint8_t kGenerationColours[10][3] = {{230, 230, 230}, {120, 120, 255}, {60, 190, 255}, {60, 220, 160},
                                                       {150, 230, 60},  {250, 220, 50},  {255, 150, 40}, {250, 70, 60},
                                                       {230, 60, 200},  {170, 90, 255}};

// The label volume (uint16 for up to 65535 branches, else int32) of `branches.label`.
Volume branch_label_volume(const AirwayBranches& branches, const Grid& grid);

}  // namespace ve
