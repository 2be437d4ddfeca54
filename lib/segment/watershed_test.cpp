#include "segment/watershed.h"

#include <gtest/gtest.h>
#include <malloc.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <new>
#include <random>

#include "segment/gradient.h"
#include "segment/region_growing.h"
#include "segment/segmentation_report.h"

// Live heap bytes and their peak, to hold the floods to their memory budget (12 bytes a voxel beyond the input).
// Sizes come from malloc_usable_size, so no header is needed and every replaced form pairs with every other.
namespace {
std::atomic<int64_t> g_live{0}, g_peak{0};
void* counted_alloc(std::size_t n, bool nothrow) {
  void* p = std::malloc(n ? n : 1);
  if (!p) {
    if (nothrow) return nullptr;
    throw std::bad_alloc();
  }
  const int64_t live = g_live += static_cast<int64_t>(malloc_usable_size(p));
  int64_t peak = g_peak.load();
  while (live > peak && !g_peak.compare_exchange_weak(peak, live)) {
  }
  return p;
}
void counted_free(void* p) {
  if (!p) return;
  g_live -= static_cast<int64_t>(malloc_usable_size(p));
  std::free(p);
}
}  // namespace
void* operator new(std::size_t n) { return counted_alloc(n, false); }
void* operator new[](std::size_t n) { return counted_alloc(n, false); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept { return counted_alloc(n, true); }
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept { return counted_alloc(n, true); }
void operator delete(void* p) noexcept { counted_free(p); }
void operator delete[](void* p) noexcept { counted_free(p); }
void operator delete(void* p, std::size_t) noexcept { counted_free(p); }
void operator delete[](void* p, std::size_t) noexcept { counted_free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { counted_free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { counted_free(p); }

namespace ve {
namespace {

Grid cube(int64_t n, double s = 1.0) {
  Grid g;
  g.size = {n, n, n};
  g.spacing = {s, s, s};
  return g;
}

TEST(Neighbourhood, CountsNeighboursInsideTheVolume) {
  const Neighbourhood six({4, 4, 4}, 6), all({4, 4, 4}, 26);
  int corner = 0, inner = 0, corner26 = 0;
  six.for_each(0, [&](int64_t) { ++corner; });
  six.for_each(1 + 4 + 16, [&](int64_t) { ++inner; });
  all.for_each(0, [&](int64_t) { ++corner26; });
  EXPECT_EQ(corner, 3);
  EXPECT_EQ(inner, 6);
  EXPECT_EQ(corner26, 7);
  EXPECT_THROW(Neighbourhood({4, 4, 4}, 18), UsageError);
}

TEST(HierarchicalQueue, LowestLevelFirstThenFirstInFirstOut) {
  HierarchicalQueue q(10);
  q.push(3, 5);
  q.push(1, 2);
  q.push(7, 5);
  q.push(2, 2);
  uint32_t v;
  uint16_t l;
  ASSERT_TRUE(q.pop(v, l));
  EXPECT_EQ(v, 1u);
  EXPECT_EQ(l, 2);
  q.push(9, 0);  // below the level being served: served at it, after those already waiting there
  ASSERT_TRUE(q.pop(v, l));
  EXPECT_EQ(v, 2u);
  ASSERT_TRUE(q.pop(v, l));
  EXPECT_EQ(v, 9u);
  EXPECT_EQ(l, 2);
  ASSERT_TRUE(q.pop(v, l));
  EXPECT_EQ(v, 3u);
  ASSERT_TRUE(q.pop(v, l));
  EXPECT_EQ(v, 7u);
  EXPECT_FALSE(q.pop(v, l));
  EXPECT_TRUE(q.popped(7));
}

TEST(WatershedFromMarkers, StopsAtTheRidge) {
  Grid g;
  g.size = {30, 5, 5};
  std::vector<uint16_t> grad(static_cast<std::size_t>(g.voxel_count()), 10);
  for (int64_t k = 0; k < 5; ++k)
    for (int64_t j = 0; j < 5; ++j) grad[g.linear_index(20, j, k)] = 1000;
  std::vector<uint16_t> labels(grad.size(), 0);
  labels[g.linear_index(2, 2, 2)] = 1;
  labels[g.linear_index(27, 2, 2)] = 2;
  watershed_from_markers(grad, g, labels);
  for (int64_t i = 0; i < 30; ++i) EXPECT_EQ(labels[g.linear_index(i, 1, 3)], i < 20 ? 1 : 2) << i;
}

TEST(WatershedFromMarkers, SplitsAPlateauByArrivalNotScanOrder) {
  Grid g;
  g.size = {21, 1, 1};
  std::vector<uint16_t> grad(21, 7);
  std::vector<uint16_t> labels(21, 0);
  labels[0] = 1;
  labels[20] = 2;
  watershed_from_markers(grad, g, labels);
  int ones = 0;
  for (auto l : labels) ones += l == 1;
  // The voxel equidistant from both goes to whichever was served first; the rest split evenly.
  EXPECT_GE(ones, 10);
  EXPECT_LE(ones, 11);
  // Mirrored: the same split mirrored.
  std::vector<uint16_t> mirrored(21, 0);
  mirrored[0] = 2;
  mirrored[20] = 1;
  watershed_from_markers(grad, g, mirrored);
  int twos = 0;
  for (auto l : mirrored) twos += l == 2;
  EXPECT_GE(twos, 10);
  EXPECT_LE(twos, 11);
}

// An analytic sphere of 8 mm touching a slab of the same intensity: no gradient separates them where they touch,
// but markers in each do (the paper's case for watershed-from-markers).
TEST(WatershedFromMarkers, RecoversASphereTouchingTissueOfTheSameIntensity) {
  const Grid g = cube(48, 1.0);
  Volume v(g, ScalarType::Int16);
  std::vector<uint8_t> truth(static_cast<std::size_t>(g.voxel_count()), 0);
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0, 10);
  const double c[3] = {24, 24, 20}, r = 8.0;
  for (int64_t k = 0; k < 48; ++k)
    for (int64_t j = 0; j < 48; ++j)
      for (int64_t i = 0; i < 48; ++i) {
        const double d = std::sqrt((i - c[0]) * (i - c[0]) + (j - c[1]) * (j - c[1]) + (k - c[2]) * (k - c[2]));
        const bool sphere = d <= r, slab = k >= 28;  // the slab starts where the sphere ends (z = 28)
        truth[g.linear_index(i, j, k)] = sphere;
        v.set_value(g.linear_index(i, j, k), (sphere || slab ? 60.0 : -800.0) + noise(rng));
      }
  const QuantizedGradient q = quantized_gradient(v, 1.0);
  std::vector<uint16_t> labels(truth.size(), 0);
  labels[g.linear_index(24, 24, 20)] = 1;  // the sphere
  labels[g.linear_index(24, 24, 36)] = 2;  // the slab, behind the contact
  labels[g.linear_index(3, 3, 3)] = 3;     // the background
  labels[g.linear_index(44, 44, 3)] = 3;
  watershed_from_markers(q.level, g, labels);
  const double d = dice(labels, 1, truth);
  EXPECT_GE(d, 0.95);
}

TEST(Watershed, PlateauMinimaAreOneBasinAndTheLevelMergesShallowOnes) {
  // Two deep pits in a bowl-shaped field with small ripples: many minima, two of them deep.
  const Grid g = cube(32);
  std::vector<uint16_t> grad(static_cast<std::size_t>(g.voxel_count()));
  for (int64_t k = 0; k < 32; ++k)
    for (int64_t j = 0; j < 32; ++j)
      for (int64_t i = 0; i < 32; ++i) {
        const double d1 = std::hypot(i - 8.0, j - 16.0, k - 16.0), d2 = std::hypot(i - 24.0, j - 16.0, k - 16.0);
        const double ripple = 400.0 * (1 + std::sin(i * 1.7) * std::sin(j * 1.3) * std::sin(k * 1.1));
        grad[g.linear_index(i, j, k)] = static_cast<uint16_t>(std::min(d1, d2) * 300.0 + ripple);
      }
  const PlainWatershed fine = watershed(grad, g, 0);
  EXPECT_GT(fine.basins, 10u);
  EXPECT_EQ(fine.basins, fine.minima);
  const PlainWatershed merged = watershed(grad, g, 1200);
  EXPECT_EQ(merged.basins, 2u);
  // The two halves, split at the mid-plane i = 16.
  EXPECT_NE(merged.labels[g.linear_index(8, 16, 16)], merged.labels[g.linear_index(24, 16, 16)]);
  for (auto l : merged.labels) EXPECT_GE(l, 1u);

  // A flat plateau is one minimum.
  std::vector<uint16_t> flat(grad.size(), 5);
  const PlainWatershed one = watershed(flat, g, 0);
  EXPECT_EQ(one.minima, 1u);
  EXPECT_EQ(one.basins, 1u);
}

TEST(MemoryBudget, FloodsStayWithin12BytesAVoxelBeyondTheInput) {
  // CT-like: blobs of three densities with noise, large enough that the queue's fixed 512 KiB of level heads
  // (0.2 bytes a voxel on chest-cta) does not dominate.
  const Grid g = cube(112);
  const int64_t n = g.voxel_count();
  Volume v(g, ScalarType::Int16);
  std::mt19937 rng(1);
  std::normal_distribution<double> noise(0, 20);
  int64_t idx = 0;
  for (int64_t k = 0; k < 112; ++k)
    for (int64_t j = 0; j < 112; ++j)
      for (int64_t i = 0; i < 112; ++i, ++idx) {
        const double blob = std::sin(i * 0.15) * std::sin(j * 0.11) * std::sin(k * 0.13);
        v.set_value(idx, (blob > 0.3 ? 350 : blob > -0.2 ? 40 : -800) + noise(rng));
      }
  auto measure = [&](auto&& run) {
    const int64_t before = g_live.load();
    g_peak = before;
    run();
    return static_cast<double>(g_peak.load() - before) / static_cast<double>(n);
  };
  const double markers = measure([&] {
    std::vector<uint16_t> labels(static_cast<std::size_t>(n), 0);
    labels[0] = 1;
    labels[static_cast<std::size_t>(n - 1)] = 2;
    {
      const QuantizedGradient q = quantized_gradient(v, 1.0);
      watershed_from_markers(q.level, g, labels);
    }
    const Volume out = label_volume(labels, g);
  });
  EXPECT_LE(markers, 12.0);
  const double plain = measure([&] {
    const QuantizedGradient q = quantized_gradient(v, 1.0);
    PlainWatershed w = watershed(q.level, g, 2000);
  });
  EXPECT_LE(plain, 12.0);
  const double grow = measure([&] {
    GrowOptions o;
    o.start = 250;
    o.stop = 0;
    o.step = 50;
    o.objects = 3;
    const GrowResult r = grow_regions(v, o);
    const Volume out = label_volume(r.labels, g);
  });
  EXPECT_LE(grow, 12.0);
  std::printf("working memory per voxel: markers %.2f, watershed %.2f, grow %.2f bytes\n", markers, plain, grow);
}

}  // namespace
}  // namespace ve
