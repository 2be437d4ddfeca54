#include "segment/region_growing.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <limits>

#include "core/error.h"

namespace ve {
namespace {

Volume blank(int64_t nx, int64_t ny, int64_t nz) {
  Grid g;
  g.size = {nx, ny, nz};
  return Volume(g, ScalarType::Int16);
}

void box(Volume& v, int64_t i0, int64_t i1, int64_t j0, int64_t j1, int64_t k0, int64_t k1, double value) {
  for (int64_t k = k0; k < k1; ++k)
    for (int64_t j = j0; j < j1; ++j)
      for (int64_t i = i0; i < i1; ++i) v.set_value(v.grid().linear_index(i, j, k), value);
}

GrowOptions levels(double start, double stop, double step, int objects) {
  GrowOptions o;
  o.start = start;
  o.stop = stop;
  o.step = step;
  o.objects = objects;
  return o;
}

int64_t count(const GrowResult& r, uint16_t label) {
  int64_t n = 0;
  for (auto l : r.labels) n += l == label;
  return n;
}

TEST(Grow, KeepsTheNBiggestObjectsLabelledBySize) {
  Volume v = blank(40, 20, 20);
  box(v, 1, 11, 1, 11, 1, 11, 500);    // 1000 voxels
  box(v, 15, 23, 1, 9, 1, 9, 500);     // 512
  box(v, 30, 35, 1, 6, 1, 6, 500);     // 125
  GrowOptions o;
  o.start = 400;
  o.stop = 400;
  o.step = 10;
  o.objects = 2;
  const GrowResult r = grow_regions(v, o);
  EXPECT_EQ(r.components_at_start, 3);
  ASSERT_EQ(r.objects.size(), 2u);
  EXPECT_EQ(count(r, 1), 1000);
  EXPECT_EQ(count(r, 2), 512);
  EXPECT_EQ(r.labels[v.grid().linear_index(32, 3, 3)], 0);
  o.objects = 5;
  o.min_voxels = 200;
  EXPECT_EQ(grow_regions(v, o).objects.size(), 2u);
}

// Two touching objects of different intensity, each brightest at its core and falling to 200 where they touch
// (A peaks at 500, B at 400): as the threshold falls each fills its own body, and at their contact they stop.
TEST(Grow, TouchingObjectsOfDifferentIntensityStopAtTheirContact) {
  Volume v = blank(30, 12, 12);
  const Grid& g = v.grid();
  for (int64_t k = 1; k < 11; ++k)
    for (int64_t j = 1; j < 11; ++j) {
      for (int64_t i = 2; i < 14; ++i) v.set_value(g.linear_index(i, j, k), 500 - 50 * std::abs(i - 7));
      for (int64_t i = 14; i < 26; ++i) v.set_value(g.linear_index(i, j, k), 400 - 33 * std::abs(i - 20));
    }
  GrowOptions o = levels(350, 100, 10, 2);
  const GrowResult r = grow_regions(v, o);
  ASSERT_EQ(r.objects.size(), 2u);
  const uint16_t a = r.labels[g.linear_index(7, 5, 5)], b = r.labels[g.linear_index(20, 5, 5)];
  EXPECT_NE(a, b);
  for (int64_t k = 0; k < 12; ++k)
    for (int64_t j = 0; j < 12; ++j)
      for (int64_t i = 0; i < 30; ++i) {
        const bool body = j >= 1 && j < 11 && k >= 1 && k < 11;
        const uint16_t want = !body ? 0 : (i >= 2 && i < 14) ? a : (i >= 14 && i < 26) ? b : 0;
        ASSERT_EQ(r.labels[g.linear_index(i, j, k)], want) << i << " " << j << " " << k;
      }
  for (const auto& ob : r.objects) {
    EXPECT_EQ(ob.voxels, 1200);
    EXPECT_TRUE(ob.stopped_by_contact);
    ASSERT_EQ(ob.met.size(), 1u);
    EXPECT_DOUBLE_EQ(ob.met[0].threshold, 200);
  }
  EXPECT_EQ(r.contested_voxels, 0);
}

// A uniform bar with two equal cores: lock-step layers split it at the middle whatever the scan order, and the
// voxel equidistant from both (an odd gap) goes to neither.
TEST(Grow, GrowthIsFairAndOrderIndependent) {
  for (int64_t gap : {9, 10}) {
    Volume v = blank(gap + 6, 3, 3);  // bar at i = 1 .. n-2, cores of 2 at each end, `gap` between
    const int64_t n = v.grid().size[0];
    box(v, 1, n - 1, 0, 3, 0, 3, 100);
    box(v, 1, 3, 0, 3, 0, 3, 300);
    box(v, n - 3, n - 1, 0, 3, 0, 3, 300);
    GrowOptions o;
    o.start = 200;
    o.stop = 50;
    o.step = 50;
    o.objects = 2;
    const GrowResult r = grow_regions(v, o);
    EXPECT_EQ(r.objects[0].voxels, r.objects[1].voxels) << "gap " << gap;
    EXPECT_EQ(r.objects[0].voxels, 9 * (2 + gap / 2));
    EXPECT_EQ(r.contested_voxels, gap % 2 ? 9 : 0) << "gap " << gap;
    // Mirror image in, mirror image out.
    for (int64_t i = 0; i < n; ++i) {
      const uint16_t a = r.labels[v.grid().linear_index(i, 1, 1)], b = r.labels[v.grid().linear_index(n - 1 - i, 1, 1)];
      EXPECT_EQ(a == 0, b == 0) << i;
    }
  }
}

TEST(Grow, SeedsChooseTheObjects) {
  Volume v = blank(30, 10, 10);
  box(v, 1, 11, 1, 9, 1, 9, 500);
  box(v, 15, 18, 1, 4, 1, 4, 500);
  GrowOptions o;
  o.start = 400;
  o.stop = 400;
  o.step = 1;
  o.seeds = {v.grid().linear_index(16, 2, 2), v.grid().linear_index(17, 3, 3)};
  const GrowResult r = grow_regions(v, o);
  ASSERT_EQ(r.objects.size(), 1u);  // both seeds in the small object
  EXPECT_EQ(r.objects[0].voxels, 27);
  EXPECT_EQ(r.objects[0].seeds.size(), 2u);
  o.seeds = {v.grid().linear_index(0, 0, 0)};
  EXPECT_THROW(grow_regions(v, o), InputError);
}

TEST(Grow, RefusesBadRequests) {
  Volume v = blank(10, 10, 10);
  GrowOptions o;
  o.start = 100;
  o.stop = 200;
  o.step = 10;
  EXPECT_THROW(grow_regions(v, o), UsageError);  // thresholds in the wrong order
  o.stop = 50;
  o.step = 0;
  EXPECT_THROW(grow_regions(v, o), UsageError);
  o.step = 10;
  EXPECT_THROW(grow_regions(v, o, "ct.nrrd"), InputError);  // nothing above 100
  try {
    grow_regions(v, o, "ct.nrrd");
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "ct.nrrd");
  }
}

TEST(Grow, NanVoxelsAreNeverAboveAndANanSeedIsRefused) {
  Grid g;
  g.size = {12, 8, 8};
  Volume v(g, ScalarType::Float32);
  box(v, 1, 11, 1, 7, 1, 7, 500);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  v.set_value(g.linear_index(5, 3, 3), nan);
  for (int64_t j = 0; j < 8; ++j)  // a NaN wall across the box splits it at the start level
    for (int64_t k = 0; k < 8; ++k) v.set_value(g.linear_index(8, j, k), nan);
  GrowOptions o = levels(400, 100, 100, 5);
  const GrowResult r = grow_regions(v, o);
  ASSERT_EQ(r.objects.size(), 2u);
  EXPECT_EQ(r.objects[0].voxels, 7 * 6 * 6 - 1);
  EXPECT_EQ(r.objects[1].voxels, 2 * 6 * 6);
  EXPECT_EQ(r.labels[static_cast<std::size_t>(g.linear_index(5, 3, 3))], 0);
  o.seeds = {g.linear_index(8, 3, 3)};
  EXPECT_THROW(grow_regions(v, o, "ct.nrrd"), InputError);
}

TEST(Grow, CornerContactJoinsStartObjectsOnlyWith26Neighbours) {
  Volume v = blank(10, 10, 10);
  box(v, 1, 4, 1, 4, 1, 4, 500);
  box(v, 4, 7, 4, 7, 4, 7, 500);  // touches the first at one corner only
  GrowOptions o = levels(400, 400, 1, 5);
  EXPECT_EQ(grow_regions(v, o).components_at_start, 2);
  o.connectivity = 26;
  const GrowResult r = grow_regions(v, o);
  EXPECT_EQ(r.components_at_start, 1);
  ASSERT_EQ(r.objects.size(), 1u);
  EXPECT_EQ(r.objects[0].voxels, 54);
}

TEST(Grow, LevelsEndOnTheStopThreshold) {
  Volume v = blank(5, 5, 5);
  box(v, 0, 5, 0, 5, 0, 5, 500);
  GrowOptions o;
  o.start = 400;
  o.stop = 125;
  o.step = 100;
  const GrowResult r = grow_regions(v, o);
  EXPECT_EQ(r.levels, (std::vector<double>{400, 300, 200, 125}));
}

}  // namespace
}  // namespace ve
