// Boundary refinement on analytic phantoms: a mask that stops short of its sphere's iso-surface is moved onto it; two
// bright objects meeting across a dark wall part at the wall; a neighbour that took an object's rim gives it back.
#include "segment/boundary_refinement.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/phantom.h"

namespace ve {
namespace {

Grid cube(int64_t n) {
  Grid g;
  g.size = {n, n, n};
  return g;
}

Vec3 at(const Grid& g, int64_t v) {
  return {double(v % g.size[0]), double((v / g.size[0]) % g.size[1]), double(v / (g.size[0] * g.size[1]))};
}

double dist(const Vec3& a, const Vec3& b) { return std::hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]); }

TEST(BoundaryRefinement, AMaskShortOfItsIsoSurfaceIsMovedOntoIt) {
  // A bright ball (400 inside, 0 outside, a 4 mm ramp between): rendered at 200, its surface is the 200 contour at
  // radius 10; the mask ends 2 mm inside it, as a watershed at the gradient maximum would.
  const Grid g = cube(40);
  const Vec3 c{20, 20, 20};
  Volume scan(g, ScalarType::Int16);
  std::vector<uint16_t> labels(static_cast<std::size_t>(g.voxel_count()), 0);
  for (int64_t v = 0; v < g.voxel_count(); ++v) {
    const double r = dist(at(g, v), c);
    scan.set_value(v, std::clamp(200.0 + (10.0 - r) * 100.0, 0.0, 400.0));
    labels[static_cast<std::size_t>(v)] = r <= 8.0;
  }
  RefineOptions o;
  o.thresholds = {0, 200};
  const RefineResult r = refine_boundaries(scan, labels, o);
  int64_t wrong = 0;
  for (int64_t v = 0; v < g.voxel_count(); ++v) {
    const bool want = scan.value(v) >= 200;  // every voxel at or above the threshold, and only those (no interior dark)
    wrong += (r.labels[static_cast<std::size_t>(v)] == 1) != want;
  }
  EXPECT_EQ(wrong, 0);
  EXPECT_GT(r.gained[1], 0);
  // Every labelled voxel's outside neighbours are below the threshold: the label ends on the iso-contour.
  for (int64_t v = 0; v < g.voxel_count(); ++v)
    if (!r.labels[static_cast<std::size_t>(v)]) {
      EXPECT_TRUE(scan.value(v) < 200 || dist(at(g, v), c) > 12) << v;
    }
}

TEST(BoundaryRefinement, TwoObjectsMeetingAcrossADarkWallPartAtTheWall) {
  // Two bright slabs (400) either side of a wall at x = 20 (100, above the rendering threshold 50), the right one
  // rising through its partial-volume rim (120 and 200 at x = 21 and 22); the left one's label grown over the wall
  // and through that rim, as a threshold flood from the left takes a neighbour's rim.
  const Grid g = cube(40);
  Volume scan(g, ScalarType::Int16);
  std::vector<uint16_t> labels(static_cast<std::size_t>(g.voxel_count()), 0);
  for (int64_t v = 0; v < g.voxel_count(); ++v) {
    const double x = at(g, v)[0];
    scan.set_value(v, x == 20 ? 100 : x == 21 ? 120 : x == 22 ? 200 : 400);
    labels[static_cast<std::size_t>(v)] = x <= 22 ? 1 : 2;
  }
  RefineOptions o;
  o.thresholds = {0, 50, 50};
  o.band_mm = 5;
  const RefineResult r = refine_boundaries(scan, labels, o);
  for (int64_t v = 0; v < g.voxel_count(); ++v) {
    const double x = at(g, v)[0];
    if (x < 20) {
      EXPECT_EQ(r.labels[static_cast<std::size_t>(v)], 1) << x;
    } else if (x > 20) {
      EXPECT_EQ(r.labels[static_cast<std::size_t>(v)], 2) << x;
    }
  }
  EXPECT_GE(r.lost[1], 2 * 40 * 40);  // the right slab's rim went back
  EXPECT_EQ(r.gained[2], r.lost[1]);
}

TEST(BoundaryRefinement, ObjectsWithoutAThresholdStayAsTheyAre) {
  const Grid g = cube(12);
  Volume scan(g, ScalarType::Int16);
  std::vector<uint16_t> labels(static_cast<std::size_t>(g.voxel_count()), 0);
  for (int64_t v = 0; v < g.voxel_count(); ++v) {
    scan.set_value(v, 300);
    labels[static_cast<std::size_t>(v)] = at(g, v)[0] < 4 ? 3 : 0;
  }
  RefineOptions o;
  o.thresholds = {0, 100};  // label 3 has none
  const RefineResult r = refine_boundaries(scan, labels, o);
  EXPECT_EQ(r.labels, labels);
}

}  // namespace
}  // namespace ve
