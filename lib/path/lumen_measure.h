// Measurements along a camera path: the distance flown, and the lumen's width at the eye from its mask's distance
// transform (the maximum inscribed sphere) and its cross-section in the plane normal to the path.
#pragma once
#include <cstdint>
#include <optional>
#include <vector>

#include "core/volume.h"
#include "path/camera.h"

namespace ve {

// Distance along the path in mm at each frame: the summed lengths of the straight steps between consecutive eyes,
// from frame 0 of the whole path (so that every shard of a sequence reports the same numbers).
std::vector<double> distance_along_path(const std::vector<CameraFrame>& path);

// The path's unit direction at frame i: the central difference of the neighbouring eyes (one-sided at the ends),
// the view direction where the eyes do not move.
Vec3 path_tangent(const std::vector<CameraFrame>& path, std::size_t i);

struct LumenSection {
  // The eye lies in the lumen: the mask's trilinear interpolant is at least 0.5 there. Without it nothing else is
  // measured.
  bool eye_in_lumen = false;
  // The diameter of the largest sphere that fits between the mask's wall voxels with its centre in the cross-section
  // (the plane through the eye normal to the path, inside the lumen region that holds the eye); unset when the scan
  // holds no wall voxel at all.
  std::optional<double> diameter_mm;
  Vec3 sphere_centre{0, 0, 0};  // world LPS mm
  double area_mm2 = 0;          // of the cross-section region that holds the eye
};

// The distance transform of a lumen mask (nonzero voxels are lumen), computed once over the lumen's bounding box
// and one voxel around it, and the measurements made from it. lib/path/README.md says how they are made and how
// accurate they are.
class LumenMeasure {
 public:
  explicit LumenMeasure(const Volume& lumen);

  // The measurements at `eye` in the plane normal to `normal` (world LPS mm; normal need not be unit length).
  LumenSection measure(const Vec3& eye, const Vec3& normal) const;

  // The exact distance in mm from a world point to the nearest wall voxel centre (a background voxel of the box
  // that has a lumen voxel among its 6 neighbours), searched within `reach_mm`; +inf when there is none there.
  double distance_to_wall(const Vec3& world, double reach_mm) const;

  const Grid& box() const { return box_; }  // the bounding box with its margin, as a grid on the scan's lattice
  // The squared distance (mm^2) from each voxel centre of the box to the nearest background voxel centre.
  const std::vector<float>& squared_distance() const { return dist2_; }
  bool empty() const { return box_.voxel_count() == 0; }

 private:
  // The wall voxel centres within `reach` of a world point, as offsets from it in mm along the box's axes.
  std::vector<Vec3> walls_near(const Vec3& world, double reach) const;
  double mask_at(const Vec3& box_index) const;  // trilinear interpolant of the binary mask, 0 outside the box
  bool lumen_voxel(int64_t i, int64_t j, int64_t k) const;

  Grid box_;
  std::vector<uint8_t> inside_;
  std::vector<float> dist2_;
  double step_mm_ = 0;         // the cross-section's sampling step
  double wall_offset_mm_ = 0;  // how far inside the wall voxels' centres the wall is taken to be
};

}  // namespace ve
