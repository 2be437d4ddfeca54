#include "path/lumen_measure.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "path/lumen_measure_testing.h"

namespace {

double norm(const ve::Vec3& a) { return std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]); }

TEST(DistanceAlongPath, SumsTheStepsBetweenEyes) {
  std::vector<ve::CameraFrame> path(4);
  path[1].eye = {3, 4, 0};
  path[2].eye = {3, 4, 2};
  path[3].eye = {3, 4, 2};
  path[3].look_at = {3, 4, 5};
  const auto s = ve::distance_along_path(path);
  ASSERT_EQ(s.size(), 4u);
  EXPECT_DOUBLE_EQ(s[0], 0);
  EXPECT_DOUBLE_EQ(s[1], 5);
  EXPECT_DOUBLE_EQ(s[2], 7);
  EXPECT_DOUBLE_EQ(s[3], 7);
  const ve::Vec3 t = ve::path_tangent(path, 2);  // (3,4,2) - (3,4,0)
  EXPECT_NEAR(t[2], 1, 1e-12);
  const ve::Vec3 end = ve::path_tangent({path[3], path[3]}, 1);  // no motion: the view direction
  EXPECT_NEAR(end[2], 1, 1e-12);
}

// The box's distance transform against the brute-force distance to every wall voxel centre, on an anisotropic,
// rotated grid; and distance_to_wall at arbitrary points against the same brute force.
TEST(LumenMeasure, DistanceTransformMatchesBruteForce) {
  ve::Grid g;
  g.size = {18, 15, 13};
  g.spacing = {0.7, 1.1, 1.6};
  g.origin = {-3, 5, 2};
  const double c = std::cos(0.4), s = std::sin(0.4);
  g.direction = {c, -s, 0, s, c, 0, 0, 0, 1};
  ve::Volume lumen(g, ve::ScalarType::UInt8);
  std::mt19937 rng(11);
  // A blob of lumen voxels away from the edges, with random holes.
  for (int64_t k = 2; k < 11; ++k)
    for (int64_t j = 2; j < 13; ++j)
      for (int64_t i = 3; i < 15; ++i)
        if (rng() % 7 != 0) lumen.set_value(g.linear_index(i, j, k), 1);
  const ve::LumenMeasure m(lumen);
  const ve::Grid& box = m.box();
  EXPECT_EQ(box.size[0], 14);  // voxels 2..15
  std::vector<ve::Vec3> walls;
  for (int64_t k = 0; k < g.size[2]; ++k)
    for (int64_t j = 0; j < g.size[1]; ++j)
      for (int64_t i = 0; i < g.size[0]; ++i) {
        if (lumen.value(i, j, k) != 0) continue;
        bool wall = false;
        for (int a = 0; a < 6; ++a) {
          int64_t p[3] = {i, j, k};
          p[a / 2] += a % 2 ? 1 : -1;
          if (p[0] >= 0 && p[1] >= 0 && p[2] >= 0 && p[0] < g.size[0] && p[1] < g.size[1] && p[2] < g.size[2])
            wall |= lumen.value(p[0], p[1], p[2]) != 0;
        }
        if (wall) walls.push_back(g.index_to_world({double(i), double(j), double(k)}));
      }
  auto brute = [&](const ve::Vec3& x) {
    double best = 1e300;
    for (const auto& w : walls) best = std::min(best, norm({x[0] - w[0], x[1] - w[1], x[2] - w[2]}));
    return best;
  };
  int checked = 0;
  for (int64_t k = 0; k < box.size[2]; ++k)
    for (int64_t j = 0; j < box.size[1]; ++j)
      for (int64_t i = 0; i < box.size[0]; ++i) {
        const ve::Vec3 p = box.index_to_world({double(i), double(j), double(k)});
        const ve::Vec3 q = g.world_to_index(p);
        if (lumen.value(std::llround(q[0]), std::llround(q[1]), std::llround(q[2])) == 0) continue;
        const double d = std::sqrt(m.squared_distance()[static_cast<std::size_t>(box.linear_index(i, j, k))]);
        EXPECT_NEAR(d, brute(p), 1e-4);
        ++checked;
      }
  EXPECT_GT(checked, 500);
  std::uniform_real_distribution<double> u(0, 1);
  for (int n = 0; n < 200; ++n) {
    const ve::Vec3 p = g.index_to_world({3 + 12 * u(rng), 2 + 11 * u(rng), 2 + 9 * u(rng)});
    EXPECT_NEAR(m.distance_to_wall(p, 100), brute(p), 1e-9);
  }
}

// The acceptance test of issue 32: along a tube with a stenosis, the diameter matches the phantom's within half a
// voxel, and the cross-section's area matches pi R^2.
TEST(LumenMeasure, DiameterAlongANarrowingTubeMatchesThePhantom) {
  for (const ve::Vec3& spacing : {ve::Vec3{1, 1, 1}, ve::Vec3{0.8, 0.9, 1.2}}) {
    const ve::StenosisMask tube(spacing);
    const ve::LumenMeasure m(tube.mask);
    // Half a voxel: of the voxel's edge, for anisotropic voxels the cube root of its volume.
    const double half_voxel = 0.5 * std::cbrt(spacing[0] * spacing[1] * spacing[2]);
    double worst = 0, worst_area = 0, sum = 0;
    int n = 0;
    for (double along = 10; along <= tube.length - 10; along += 0.7) {
      const ve::LumenSection s = m.measure(tube.on_axis(along), tube.axis);
      ASSERT_TRUE(s.eye_in_lumen);
      ASSERT_TRUE(s.diameter_mm.has_value());
      const double err = *s.diameter_mm - tube.inscribed_diameter(along);
      worst = std::max(worst, std::abs(err));
      sum += err;
      ++n;
      const double r = tube.tube.radius_at(along);
      // The area as the diameter of the circle that has it.
      worst_area = std::max(worst_area, std::abs(2 * std::sqrt(s.area_mm2 / M_PI) - 2 * r));
      if (getenv("VERBOSE")) std::printf("%.1f r %.2f d %.3f want %.3f area %.2f want %.2f\n", along, r, *s.diameter_mm, tube.inscribed_diameter(along), s.area_mm2, M_PI*r*r);
    }
    std::printf("spacing %.1f %.1f %.1f: worst diameter error %.3f mm (mean %.3f), worst error of the area's "
                "equivalent diameter %.3f mm\n", spacing[0], spacing[1], spacing[2], worst, sum / n, worst_area);
    EXPECT_LT(worst, half_voxel);
    EXPECT_LT(worst_area, half_voxel);
  }
}

// The sphere is centred in the cross-section, not at the eye: an eye off the axis measures the same diameter; an
// eye in the wall measures nothing.
TEST(LumenMeasure, CentresTheSphereInTheCrossSection) {
  const ve::StenosisMask tube({1, 1, 1});
  const ve::LumenMeasure m(tube.mask);
  const ve::Vec3 side{tube.axis[2], 0, -tube.axis[0]};  // normal to the axis (its y component is small)
  const double sl = norm(side);
  for (double along : {15.0, 28.0}) {
    const ve::Vec3 c = tube.on_axis(along);
    const double off = 0.5 * tube.tube.radius_at(along);
    const ve::Vec3 eye{c[0] + off * side[0] / sl, c[1], c[2] + off * side[2] / sl};
    const ve::LumenSection s = m.measure(eye, tube.axis);
    ASSERT_TRUE(s.diameter_mm.has_value());
    EXPECT_NEAR(*s.diameter_mm, tube.inscribed_diameter(along), 0.5);
    EXPECT_LT(norm({s.sphere_centre[0] - c[0], s.sphere_centre[1] - c[1], s.sphere_centre[2] - c[2]}), 0.6);
  }
  const ve::Vec3 c = tube.on_axis(15);
  const ve::LumenSection wall = m.measure({c[0] + 7 * side[0] / sl, c[1], c[2] + 7 * side[2] / sl}, tube.axis);
  EXPECT_FALSE(wall.eye_in_lumen);
  EXPECT_FALSE(wall.diameter_mm.has_value());
  EXPECT_EQ(wall.area_mm2, 0);
}

}  // namespace
