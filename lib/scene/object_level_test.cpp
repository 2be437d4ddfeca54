// Each object's level from its own data, on phantoms whose true level is known: a nodule in lung with masks that are
// right, shifted, dilated and eroded by a voxel (as segmentations made elsewhere are); objects with no edge.
#include "scene/object_level.h"

#include <gtest/gtest.h>

#include "scene/scene_testing.h"

namespace ve {
namespace {

using namespace scene_testing;
using vec3::norm;
using vec3::sub;

constexpr double kLung = -860, kNodule = 30, kNoise = 30;

// A nodule of radius 6 mm (30 HU) in lung (-860 HU), 1 mm voxels, partial volume over one voxel, noise 30 HU.
struct NoduleInLung {
  Grid g = cube_grid(40);
  Vec3 c{19.5, 20.0, 20.5};
  double radius = 6;
  Volume scan = sampled(
      g, [&](const Vec3& p) { return blend(radius - norm(sub(p, c)), 1.0, kNodule, kLung); }, kNoise, 7);
  std::vector<uint16_t> mask(int shift, int grow) const {
    return mask_of(g, [&](const Vec3& p) { return norm(sub(p, c)) <= radius; }, 1, shift, grow);
  }
};

TEST(ObjectLevel, ANoduleInLungGetsTheLevelHalfWayBetweenItAndTheLung) {
  const NoduleInLung ph;
  // Right, shifted by a voxel, dilated and eroded by one: the level stays near the true half-way level (-415 HU),
  // within 12 % of the contrast, and the scan's iso-surface is chosen every time.
  for (const auto& [shift, grow] : std::vector<std::pair<int, int>>{{0, 0}, {1, 0}, {0, 1}, {0, -1}}) {
    const auto levels = measure_object_levels(ph.scan, ph.mask(shift, grow));
    ASSERT_EQ(levels.size(), 1u);
    const ObjectLevel& l = levels[0];
    EXPECT_NEAR(l.level, 0.5 * (kNodule + kLung), 0.12 * (kNodule - kLung)) << shift << " " << grow;
    EXPECT_EQ(l.surface, ObjectSurface::ScanIsoSurface) << l.rule;
    EXPECT_NEAR(l.shell_median, kLung, 3 * kNoise);
    EXPECT_GT(l.shell_below, 0.95);
    // The noise from neighbours' differences is the phantom's own sigma, not the spread of the values (with the mask
    // too wide its core reaches into the partial-volume rim, whose steps count as noise).
    if (grow <= 0) {
      EXPECT_NEAR(l.noise, kNoise, 0.25 * kNoise) << shift << " " << grow;
    }
  }
}

TEST(ObjectLevel, AnObjectWithNoEdgeGetsItsMasksSmoothSurface) {
  // A box drawn in uniform soft tissue (40 HU, noise 30): nothing in the scan separates it from its surroundings.
  const Grid g = cube_grid(32);
  const Volume scan = sampled(g, [](const Vec3&) { return 40.0; }, kNoise, 3);
  const auto mask = mask_of(g, [](const Vec3& p) { return std::abs(p[0] - 16) < 6 && std::abs(p[1] - 16) < 6 && std::abs(p[2] - 16) < 8; }, 1);
  const auto levels = measure_object_levels(scan, mask);
  ASSERT_EQ(levels.size(), 1u);
  EXPECT_EQ(levels[0].surface, ObjectSurface::SmoothMask) << levels[0].rule;
}

TEST(ObjectLevel, AFaintObjectBesideTissueOfTheSameDensityGetsItsMasksSmoothSurface) {
  // An unenhanced aorta (40 HU) in the mediastinum: half its surroundings are soft tissue of the same density, half fat
  // (-100): the half-way level leaves only about half of the shell below it.
  const Grid g = cube_grid(40);
  const Vec3 c{20, 20, 20};
  const Volume scan = sampled(
      g, [&](const Vec3& p) { return norm(sub(p, c)) <= 10 || p[0] < 20 ? 40.0 : -100.0; }, kNoise, 5);
  const auto mask = mask_of(g, [&](const Vec3& p) { return norm(sub(p, c)) <= 10; }, 1);
  const auto levels = measure_object_levels(scan, mask);
  ASSERT_EQ(levels.size(), 1u);
  EXPECT_EQ(levels[0].surface, ObjectSurface::SmoothMask) << levels[0].rule;
  EXPECT_LT(levels[0].shell_below, 0.7);
}

TEST(ObjectLevel, AnObjectDarkerThanItsSurroundingsGetsItsMasksSmoothSurface) {
  // A cyst (0 HU) in enhanced liver (120 HU): the renderer's "inside is above the threshold" cannot show it as an
  // iso-surface of the scan.
  const Grid g = cube_grid(32);
  const Vec3 c{16, 16, 16};
  const Volume scan = sampled(g, [&](const Vec3& p) { return blend(6 - norm(sub(p, c)), 1.0, 0.0, 120.0); }, 10, 9);
  const auto levels = measure_object_levels(scan, mask_of(g, [&](const Vec3& p) { return norm(sub(p, c)) <= 6; }, 1));
  ASSERT_EQ(levels.size(), 1u);
  EXPECT_EQ(levels[0].surface, ObjectSurface::SmoothMask);
  EXPECT_NE(levels[0].rule.find("not brighter"), std::string::npos) << levels[0].rule;
}

TEST(ObjectLevel, OtherObjectsVoxelsStayOutOfTheShell) {
  // Two touching balls, a bright one (400) beside the nodule: the nodule's shell is the lung, not its neighbour.
  const Grid g = cube_grid(40);
  const Vec3 a{14, 20, 20}, b{26, 20, 20};
  const Volume scan = sampled(
      g, [&](const Vec3& p) { return norm(sub(p, a)) <= 6 ? 30.0 : norm(sub(p, b)) <= 6 ? 400.0 : kLung; }, 10, 11);
  std::vector<uint16_t> labels = mask_of(g, [&](const Vec3& p) { return norm(sub(p, a)) <= 6; }, 1);
  const auto other = mask_of(g, [&](const Vec3& p) { return norm(sub(p, b)) <= 6; }, 2);
  for (std::size_t i = 0; i < labels.size(); ++i)
    if (other[i]) labels[i] = other[i];
  const auto levels = measure_object_levels(scan, labels);
  ASSERT_EQ(levels.size(), 2u);
  EXPECT_NEAR(levels[0].shell_median, kLung, 30);
  EXPECT_NEAR(levels[1].shell_median, kLung, 30);
}

}  // namespace
}  // namespace ve
