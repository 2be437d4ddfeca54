#include "segment/artificial_field.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "core/error.h"

namespace ve {
namespace {

// A voxelised sphere of radius r mm around the centre of a grid of spacing s.
Volume sphere_labels(double r, double s, int64_t n, Vec3* centre_world) {
  Grid g;
  g.size = {n, n, n};
  g.spacing = {s, s, s};
  g.origin = {-20, 30, 7};
  Volume v(g, ScalarType::UInt8);
  const double c = (n - 1) / 2.0 + 0.3;  // off the lattice, so the mask is no symmetric voxel pattern
  for (int64_t k = 0; k < n; ++k)
    for (int64_t j = 0; j < n; ++j)
      for (int64_t i = 0; i < n; ++i)
        if (std::hypot((i - c) * s, (j - c) * s, (k - c) * s) <= r) v.set_value(g.linear_index(i, j, k), 2);
  *centre_world = g.index_to_world({c, c, c});
  return v;
}

TEST(SquaredDistance, IsExactWithAnisotropicSpacing) {
  std::vector<uint8_t> seed(10 * 8 * 6, 0);
  seed[(2 * 8 + 3) * 10 + 4] = 1;  // (4, 3, 2)
  const std::vector<float> d = squared_distance(seed, {10, 8, 6}, {0.5, 1.0, 2.0});
  EXPECT_FLOAT_EQ(d[(5 * 8 + 7) * 10 + 9], 2.5f * 2.5f + 4.0f * 4.0f + 6.0f * 6.0f);
  EXPECT_FLOAT_EQ(d[(2 * 8 + 3) * 10 + 4], 0.0f);
  const std::vector<float> none = squared_distance(std::vector<uint8_t>(seed.size(), 0), {10, 8, 6}, {1, 1, 1});
  EXPECT_TRUE(std::isinf(none[0]));
}

TEST(Lift, AddsTheOffsetOnTheObjectOnly) {
  Grid g;
  g.size = {4, 4, 4};
  Volume ct(g, ScalarType::Int16), labels(g, ScalarType::UInt8);
  ct.set_value(5, 60);
  ct.set_value(6, 32000);
  labels.set_value(5, 3);
  labels.set_value(6, 3);
  int64_t clamped = 0;
  const Volume f = lift_field(ct, labels, 3, 1000, &clamped);
  EXPECT_EQ(f.value(5), 1060);
  EXPECT_EQ(f.value(6), 32767);
  EXPECT_EQ(f.value(7), 0);
  EXPECT_EQ(clamped, 1);
}

TEST(Sdf, IsoGivesTheTrueVolumeOnTheScanLattice) {
  Vec3 c;
  const Volume labels = sphere_labels(8.0, 1.5, 24, &c);
  const SdfField f = sdf_field(labels, 2, SdfOptions{});
  // The box sits on the scan's lattice: same spacing and direction, origin at a voxel of the scan.
  const Grid& b = f.field.grid();
  EXPECT_EQ(b.spacing, labels.grid().spacing);
  EXPECT_EQ(b.direction, labels.grid().direction);
  const Vec3 o = labels.grid().index_to_world({double(f.box_origin[0]), double(f.box_origin[1]), double(f.box_origin[2])});
  for (int a = 0; a < 3; ++a) EXPECT_DOUBLE_EQ(b.origin[a], o[a]);
  // About the object's voxel count lies above iso (the exact criterion is the interpolated volume, below).
  int64_t above = 0;
  for (int64_t i = 0; i < b.voxel_count(); ++i) above += f.field.value(i) > 0;
  EXPECT_NEAR(static_cast<double>(above), static_cast<double>(f.object_voxels), 0.04 * f.object_voxels);
  EXPECT_LT(f.outside, 0);
  EXPECT_NEAR(f.equivalent_radius_mm, 8.0, 0.2);
  EXPECT_THROW(sdf_field(labels, 7, SdfOptions{}, "l.nrrd"), InputError);
}

// The chart's claim in a test: the sdf keeps the true volume (5 %) over its documented range with near-radial
// normals, while the paper's lift with a large offset terraces (normals off by far more) and with a small offset
// moves its surface with the threshold.
TEST(Sdf, KeepsTheSizeWithoutTerracingUnlikeLift) {
  Vec3 c;
  const Volume labels = sphere_labels(8.0, 1.5, 24, &c);
  const SdfField f = sdf_field(labels, 2, SdfOptions{});
  // The object's real size: its mask's volume (within 0.5 % of the analytic sphere here).
  const double truth_ml = static_cast<double>(f.object_voxels) * 1.5 * 1.5 * 1.5 / 1000.0;
  EXPECT_NEAR(truth_ml, 4.0 / 3.0 * std::numbers::pi * 512.0 / 1000.0, 0.01);
  const auto m = measure_iso_surfaces(f.field, c, 14.0,
                                      {f.threshold_range_5pct[0], 0.0, f.threshold_range_5pct[1]}, 1000);
  for (const auto& x : m) {
    EXPECT_NEAR(x.volume_ml / truth_ml, 1.0, 0.05) << "threshold " << x.threshold;
    EXPECT_LT(x.normal_deviation_mean_deg, 5.0) << "threshold " << x.threshold;
  }
  // Lift on a flat background of 0: the object's voxels at 2000.
  Volume ct(labels.grid(), ScalarType::Int16);
  const Volume lifted = lift_field(ct, labels, 2, 2000);
  const auto l = measure_iso_surfaces(lifted, c, 14.0, {200.0, 1000.0, 1800.0}, 1000);
  EXPECT_GT(l[1].normal_deviation_mean_deg, 3 * m[1].normal_deviation_mean_deg);
  EXPECT_GT(l[0].volume_ml / l[2].volume_ml, 1.3);  // the surface moves with the threshold
}

}  // namespace
}  // namespace ve
