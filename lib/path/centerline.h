// Automatic centre lines through a segmented lumen (airway, colon, vessel): the least-cost voxel path on a cost
// that is cheap in the middle of the lumen and dear near its wall, smoothed into keyframes for a camera path.
#pragma once
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/volume.h"

namespace ve {

// Voxels with value < threshold that are 6-connected to `seed` (a linear index), as 0/1 on the volume's grid.
// 6-connectivity, because air leaking diagonally through a one-voxel wall would take the lungs into the airway.
// Throws InputError(file, ...) when the seed itself is not below the threshold.
std::vector<uint8_t> flood_fill_below(const Volume& volume, double threshold, int64_t seed, const std::string& file);

// 0/1 lumen from a mask or label volume: voxels equal to `label`, or all non-zero voxels when it is unset.
std::vector<uint8_t> lumen_from_mask(const Volume& mask, std::optional<double> label = std::nullopt);

// Least-cost path from voxel `from` to voxel `to` (linear indices) through lumen voxels on the 26-neighbourhood.
// A step costs its length in mm times the mean of c = 1 / (eps_mm2 + d^2) at its two ends, with d^2 the squared
// distance to the wall (from squared_distance_transform): a path along the wall costs far more than one through
// the middle, while the length factor still rules out detours. A* with the straight-line distance times the
// smallest c as its (admissible) estimate. Returns the voxels from `from` to `to`, or nothing when `to` cannot be
// reached.
std::vector<int64_t> minimal_path(const std::vector<uint8_t>& lumen, const std::vector<float>& dist2, const Grid& grid,
                                  int64_t from, int64_t to, double eps_mm2);

// Gaussian smoothing of a polyline along its arc length (sigma in mm), sampled every step_mm. Beyond the ends the
// curve is continued by point reflection, which keeps both end points in place and straight pieces straight.
std::vector<Vec3> smooth_polyline(const std::vector<Vec3>& points, double sigma_mm, double step_mm);

struct CenterlineOptions {
  double eps_mm2 = 0;    // 0: 1% of the smallest spacing squared; it only keeps the cost finite
  double smooth_mm = 0;  // 0: twice the largest spacing, enough to remove the voxel staircase
  // lumen_centerline_via: how far the smoothed curve is drawn back to each way point, 0 (not at all) to 1 (through
  // it). A half keeps vepath --airway's path within 5 mm of chest-cta's carina and the same on a turned grid.
  double way_point_pull = 0.5;
};

struct Centerline {
  std::vector<Vec3> voxel_path;  // world centres of the minimal path's voxels, `from` to `to`
  // World: the voxel path smoothed, moved to the centroids of the lumen's cross-sections (sub-voxel, where the voxel
  // path is off by up to half a voxel an axis) and smoothed again; from the exact start point to the exact end point.
  std::vector<Vec3> keyframes;
  std::vector<double> voxel_wall_mm;  // per voxel of voxel_path: the distance to the nearest voxel outside the lumen
  double min_wall_mm = 0;        // the smallest distance to the wall along the voxel path
  int64_t lumen_voxels = 0;
};

// The centre line from `from_index` to `to_index` (continuous voxel indices). Throws InputError(file, ...) when a
// point lies outside the grid, its nearest voxel is not lumen, or the two are not connected through the lumen.
Centerline lumen_centerline(const std::vector<uint8_t>& lumen, const Grid& grid, const Vec3& from_index,
                            const Vec3& to_index, const CenterlineOptions& options, const std::string& file);

// The same through way points between the first and the last (continuous voxel indices): the least-cost voxel path
// visits each in turn, and the smoothing runs over the whole path, so the keyframes pass near a way point rather
// than exactly through it (options.way_point_pull). Throws InputError(file, ...) as above, for a way point too.
Centerline lumen_centerline_via(const std::vector<uint8_t>& lumen, const Grid& grid, const std::vector<Vec3>& points_index,
                                const CenterlineOptions& options, const std::string& file);

// The same through the air of a CT scan: the lumen is flood_fill_below(ct, below) from the start point, so no
// separate segmentation is needed. The end point must be reached by that fill; InputError(file, ...) otherwise.
Centerline centerline_through_air(const Volume& ct, double below, const Vec3& from_index, const Vec3& to_index,
                                  const CenterlineOptions& options, const std::string& file);

// The linear index of the voxel nearest to a continuous index, or nothing when it lies outside the grid.
std::optional<int64_t> nearest_voxel(const Grid& grid, const Vec3& index);

}  // namespace ve
