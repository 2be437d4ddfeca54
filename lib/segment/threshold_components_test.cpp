#include "segment/threshold_components.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "core/error.h"
#include "segment/watershed.h"

namespace ve {
namespace {

// The slow, obvious labelling to check the run-based one against: breadth-first floods in scan order.
std::vector<int64_t> flood_labels(const Volume& v, double threshold, int connectivity, std::vector<int64_t>& sizes) {
  const int64_t n = v.grid().voxel_count();
  const Neighbourhood nb(v.grid().size, connectivity);
  std::vector<int64_t> label(static_cast<std::size_t>(n), -1);
  sizes.clear();
  for (int64_t s = 0; s < n; ++s) {
    if (label[static_cast<std::size_t>(s)] >= 0 || !(v.value(s) >= threshold)) continue;
    const auto id = static_cast<int64_t>(sizes.size());
    std::vector<int64_t> queue{s};
    label[static_cast<std::size_t>(s)] = id;
    for (std::size_t h = 0; h < queue.size(); ++h)
      nb.for_each(queue[h], [&](int64_t w) {
        if (label[static_cast<std::size_t>(w)] < 0 && v.value(w) >= threshold) {
          label[static_cast<std::size_t>(w)] = id;
          queue.push_back(w);
        }
      });
    sizes.push_back(static_cast<int64_t>(queue.size()));
  }
  return label;
}

Volume random_volume(std::array<int64_t, 3> size, double density, uint32_t seed) {
  Grid g;
  g.size = size;
  Volume v(g, ScalarType::Float32);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  for (int64_t i = 0; i < g.voxel_count(); ++i) v.set_value(i, u(rng) < density ? 1.0 : 0.0);
  return v;
}

void expect_same_as_flood(const Volume& v, double threshold, int connectivity) {
  std::vector<int64_t> sizes;
  const std::vector<int64_t> reference = flood_labels(v, threshold, connectivity, sizes);
  const ThresholdComponents tc = threshold_components(v, threshold, connectivity);
  ASSERT_EQ(tc.components.size(), sizes.size());
  for (std::size_t c = 0; c < sizes.size(); ++c) EXPECT_EQ(tc.components[c].size, sizes[c]) << "component " << c;
  for (int64_t i = 0; i < v.grid().voxel_count(); ++i) {
    const int64_t got = tc.component_of(i);
    ASSERT_EQ(got, reference[static_cast<std::size_t>(i)]) << "voxel " << i << ", connectivity " << connectivity;
    if (got >= 0 && (i == 0 || reference[static_cast<std::size_t>(i - 1)] != got)) {
      // The first voxel of each component is the first voxel of the flood that found it.
      bool earlier = false;
      for (int64_t e = 0; e < i && !earlier; ++e) earlier = reference[static_cast<std::size_t>(e)] == got;
      if (!earlier) {
        EXPECT_EQ(tc.components[static_cast<std::size_t>(got)].first, i);
      }
    }
  }
  // Runs are maximal, in scan order, inside one row.
  const int64_t nx = v.grid().size[0];
  for (std::size_t r = 0; r < tc.runs.size(); ++r) {
    const auto& run = tc.runs[r];
    ASSERT_LT(run.begin, run.end);
    EXPECT_EQ(run.begin / nx, (run.end - 1) / nx);
    if (r == 0) continue;
    EXPECT_LE(tc.runs[r - 1].end, run.begin);
    if (tc.runs[r - 1].end == run.begin) {
      EXPECT_EQ(run.begin % nx, 0u);
    }
  }
}

TEST(ThresholdComponents, MatchesABreadthFirstFloodOnRandomVolumes) {
  // Densities around the percolation thresholds give long, branching components that join late.
  const std::array<int64_t, 3> sizes[] = {{17, 13, 11}, {1, 20, 20}, {20, 1, 20}, {20, 20, 1}, {1, 1, 50}, {50, 1, 1}, {9, 31, 4}};
  uint32_t seed = 1;
  for (const auto& size : sizes)
    for (double density : {0.1, 0.3, 0.5, 0.7})
      for (int connectivity : {6, 26}) expect_same_as_flood(random_volume(size, density, seed++), 0.5, connectivity);
}

TEST(ThresholdComponents, SpiralsAndCombsJoinAcrossManyRows) {
  // A comb whose teeth only join at the far end: every tooth starts as its own run set and merges last.
  Grid g;
  g.size = {24, 24, 6};
  Volume v(g, ScalarType::Int16);
  for (int64_t k = 0; k < 6; ++k)
    for (int64_t j = 0; j < 24; ++j)
      for (int64_t i = 0; i < 24; ++i)
        if ((i % 3 == 0 && j < 23) || (j == 23 && k == 5)) v.set_value(g.linear_index(i, j, k), 100);
  expect_same_as_flood(v, 100, 6);
  expect_same_as_flood(v, 100, 26);
  const ThresholdComponents tc = threshold_components(v, 100, 6);
  EXPECT_EQ(tc.components.size(), 1u);
  EXPECT_EQ(tc.components[0].size, 8 * 23 * 6 + 24);
}

TEST(ThresholdComponents, DiagonalNeighboursJoinOnlyWith26) {
  Grid g;
  g.size = {4, 4, 4};
  Volume v(g, ScalarType::UInt8);
  v.set_value(g.linear_index(0, 0, 0), 1);
  v.set_value(g.linear_index(1, 1, 1), 1);  // corner contact
  v.set_value(g.linear_index(3, 0, 3), 1);
  v.set_value(g.linear_index(2, 1, 3), 1);  // edge contact, within one slice
  EXPECT_EQ(threshold_components(v, 1, 6).components.size(), 4u);
  EXPECT_EQ(threshold_components(v, 1, 26).components.size(), 2u);
}

TEST(ThresholdComponents, NanIsNeverAboveAndBadOptionsAreRefused) {
  Grid g;
  g.size = {3, 1, 1};
  Volume v(g, ScalarType::Float32);
  v.set_value(0, std::numeric_limits<double>::quiet_NaN());
  v.set_value(1, 5);
  v.set_value(2, std::numeric_limits<double>::infinity());
  const ThresholdComponents tc = threshold_components(v, -1e30, 6);
  ASSERT_EQ(tc.components.size(), 1u);
  EXPECT_EQ(tc.components[0].size, 2);
  EXPECT_EQ(tc.component_of(0), -1);
  EXPECT_EQ(tc.component_of(2), 0);
  EXPECT_EQ(tc.component_of(3), -1);
  EXPECT_EQ(tc.component_of(-1), -1);
  EXPECT_THROW(threshold_components(v, 0, 18), UsageError);
}

}  // namespace
}  // namespace ve
