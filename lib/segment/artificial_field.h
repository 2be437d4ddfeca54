// Artificial iso-surfaces for objects whose boundary is no iso-surface of the scan, such as a tumour next to tissue
// of the same density (paper section 4, last paragraph).
//
// Two methods, both with the renderer's convention "inside = above the threshold":
//  * lift (the paper's): the scan plus `offset` on the object's voxels, elsewhere the scan. A low offset leaves the
//    surface threshold-dependent; a high one makes the field a step and the surface terraces along voxel faces.
//  * sdf (the default): a smoothed signed distance to the object's voxel boundary, scaled to value units:
//        field = iso + slope * (d_smooth - c) / g    d > 0 inside, in mm; g = mean |grad d_smooth| there
//    where c is chosen so that the trilinearly interpolated surface at `iso` encloses exactly the mask's volume
//    (smoothing alone would shrink a convex object by about sigma^2 / r). So the threshold `iso` gives the
//    object's true boundary, a threshold t moves the
//    surface outward by (iso - t) / slope mm, and since the field is locally linear, trilinear interpolation
//    reproduces a smooth surface at every threshold: no terracing however steep the slope. The volume stays within
//    5 % while the surface moves less than 1.6 % of the equivalent-sphere radius r ((1 + dr/r)^3 in [0.95, 1.05]);
//    with 10 % kept in reserve, iso - 0.0148 slope r <= t <= iso + 0.0153 slope r: about +-480 HU for an 8 mm
//    tumour at the default 4000 HU/mm (the report gives the range for the object at hand). The slope only sets
//    how far the surface moves per HU (0.25 mm per 1000 HU by default); it costs nothing in smoothness. It is stored only on the object's box plus a
//    margin, as a float sub-volume on the scan's lattice (same spacing and direction, origin at an integer voxel).
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "core/volume.h"

namespace ve {

// The scan with `offset` added where labels == label, in the scan's type (clamped to its range; the number of
// clamped voxels is returned through `clamped`).
Volume lift_field(const Volume& scan, const Volume& labels, uint32_t label, double offset, int64_t* clamped = nullptr);

struct SdfOptions {
  double slope = 4000;    // value units (HU) per mm
  double iso = 0;         // the threshold that gives the true boundary
  double smooth_mm = 0;   // Gaussian sigma on the distance field; 0 = the mean spacing
  double margin_mm = 0;   // box margin around the object; 0 = 3 sigma + 3 voxels
};

struct SdfField {
  Volume field;                             // float32 on the box; its grid places it in the scan's space
  std::array<int64_t, 3> box_origin{0, 0, 0};  // index of its first voxel in the scan grid
  double outside = 0;                       // the value to assume beyond the box (iso - slope * margin)
  double calibration_mm = 0;                // c above: the volume-preserving level of the smoothed distance
  double distance_gradient = 1;             // mean |grad d_smooth| at the surface, divided out of the slope
  int64_t object_voxels = 0;
  double equivalent_radius_mm = 0;          // of a sphere with the object's volume
  std::array<double, 2> threshold_range_5pct{0, 0};  // thresholds keeping the volume within 5 % (first order)
};

// Throws InputError(file, ...) when the label is absent.
SdfField sdf_field(const Volume& labels, uint32_t label, const SdfOptions& options, const std::string& file = "");

// Squared Euclidean distance (mm^2) from every voxel to the nearest voxel where `seed` is non-zero, exact and
// separable (lower envelope of parabolas per axis), honouring the spacing. Seedless volumes give +infinity.
std::vector<float> squared_distance(const std::vector<uint8_t>& seed, const std::array<int64_t, 3>& size,
                                    const Vec3& spacing);

// Measures the iso-surface of `field` at each threshold as seen from `centre` (world mm), for star-shaped objects
// such as the spheres of the charts: along `directions` evenly spread rays, the first point where the trilinearly
// interpolated field drops to the threshold (or max_radius_mm), then the enclosed volume, and the angle between
// the surface normal (-gradient) and the ray: a sphere's ideal is 0 degrees, terracing shows as large angles.
struct IsoMeasure {
  double threshold = 0;
  double volume_ml = 0;
  double mean_radius_mm = 0;
  double normal_deviation_mean_deg = 0;  // NaN when no ray met the surface
  double normal_deviation_p95_deg = 0;
  int escaped = 0;  // rays that found no surface within max_radius_mm
};
std::vector<IsoMeasure> measure_iso_surfaces(const Volume& field, const Vec3& centre, double max_radius_mm,
                                             const std::vector<double>& thresholds, int directions = 2000);

}  // namespace ve
