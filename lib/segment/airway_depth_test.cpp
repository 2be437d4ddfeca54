// The airway tree as deep as the scan shows it (airway_extension.h, airway_branches.h), scored against the chest
// phantom's known tree (vephantom's generator: 8 generations, lumen down to 1.5 mm, a 1.2 mm wall, partial volume,
// noise, lung at -850 HU) with the EXACT'09 / ATM'22 measures: the share of the tree's centre-line length inside the
// segmentation, the share of branches with at least 80 % of their centre line inside, and the leak (segmented
// voxels outside the true lumen dilated by 1.5 mm, over all segmented voxels).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "core/chest_phantom.h"
#include "core/vec3_ops.h"
#include "segment/airway.h"
#include "segment/airway_branches.h"
#include "segment/distance_transform.h"

namespace ve {
namespace {

using vec3::add;
using vec3::norm;
using vec3::scale;
using vec3::sub;

// A branch counts as detected when this share of its centre line lies in the segmentation (ATM'22).
constexpr double kDetectedShare = 0.8;
constexpr double kLeakMarginMm = 1.5;

struct TreeScore {
  double length_share = 0, branch_share = 0, leak_share = 0;
};

TreeScore score(const std::vector<uint8_t>& seg, const ChestPhantom& p) {
  const Grid& g = p.ct.grid();
  auto inside = [&](const Vec3& w) {
    const auto v = g.world_to_index(w);
    const int64_t i = std::llround(v[0]), j = std::llround(v[1]), k = std::llround(v[2]);
    if (i < 0 || j < 0 || k < 0 || i >= g.size[0] || j >= g.size[1] || k >= g.size[2]) return false;
    return seg[static_cast<std::size_t>(g.linear_index(i, j, k))] != 0;
  };
  double total = 0, found = 0;
  int detected = 0;
  for (const PhantomBranch& b : p.branches) {
    const double length = norm(sub(b.to, b.from));
    const int n = std::max(2, static_cast<int>(length / 0.5));
    int in = 0;
    for (int s = 0; s < n; ++s) in += inside(add(b.from, scale(sub(b.to, b.from), (s + 0.5) / n)));
    const double share = static_cast<double>(in) / n;
    total += length, found += share * length;
    detected += share >= kDetectedShare;
  }
  // The leak: segmented voxels farther than 1.5 mm from the true lumen (the distance to it, by the transform of
  // its complement).
  std::vector<uint8_t> outside(seg.size());
  for (std::size_t i = 0; i < seg.size(); ++i) outside[i] = p.airway_lumen.value(static_cast<int64_t>(i)) == 0;
  const std::vector<float> to_lumen = squared_distance_transform(outside, g);
  int64_t segmented = 0, leaked = 0;
  for (std::size_t i = 0; i < seg.size(); ++i)
    if (seg[i]) ++segmented, leaked += to_lumen[i] > kLeakMarginMm * kLeakMarginMm + 1e-6;
  return {found / total, static_cast<double>(detected) / static_cast<double>(p.branches.size()),
          segmented ? static_cast<double>(leaked) / static_cast<double>(segmented) : 0.0};
}

ChestPhantom phantom(uint64_t seed, ChestPhantomOptions::Storage storage, double noise_hu) {
  ChestPhantomOptions o;
  o.seed = seed;
  o.storage = storage;
  o.noise_hu = noise_hu;
  o.threads = 2;
  return make_chest_phantom(o);
}

struct DepthCase {
  const char* name;
  uint64_t seed;
  ChestPhantomOptions::Storage storage;
  double noise_hu;
};

class AirwayDepth : public ::testing::TestWithParam<DepthCase> {};

// The bounds (tree length >= 85 %, branches >= 70 %, leak <= 2 %), and the branch-by-branch growth
// against the single global threshold on the same scan.
TEST_P(AirwayDepth, ReachesTheBoundsOnPhantomsWithKnownTrees) {
  const DepthCase& c = GetParam();
  const ChestPhantom p = phantom(c.seed, c.storage, c.noise_hu);
  AirwayOptions o;
  o.threads = 2;
  const TreeScore local = score(segment_airway(p.ct, o, c.name).lumen, p);
  o.extend_ends = false;
  const TreeScore global = score(segment_airway(p.ct, o, c.name).lumen, p);
  std::printf("%s: local thresholds length %.1f %% branches %.1f %% leak %.2f %%; single threshold %.1f %% %.1f %% %.2f %%\n",
              c.name, 100 * local.length_share, 100 * local.branch_share, 100 * local.leak_share,
              100 * global.length_share, 100 * global.branch_share, 100 * global.leak_share);
  EXPECT_GE(local.length_share, 0.85);
  EXPECT_GE(local.branch_share, 0.70);
  EXPECT_LE(local.leak_share, 0.02);
  // Measured 2026-12-24: the single threshold stops near the lobar bronchi, at 50 to 60 % of the length.
  EXPECT_GE(local.length_share, global.length_share + 0.2);
}

INSTANTIATE_TEST_SUITE_P(
    Phantoms, AirwayDepth,
    ::testing::Values(DepthCase{"hounsfield-seed1", 1, ChestPhantomOptions::Storage::Hounsfield, 30},
                      DepthCase{"hounsfield-seed2-noise40", 2, ChestPhantomOptions::Storage::Hounsfield, 40},
                      DepthCase{"hounsfield-seed3-noise20", 3, ChestPhantomOptions::Storage::Hounsfield, 20},
                      DepthCase{"stored-seed4", 4, ChestPhantomOptions::Storage::StoredWithoutRescale, 30}),
    [](const auto& info) {
      std::string n = info.param.name;
      for (char& ch : n) ch = std::isalnum(static_cast<unsigned char>(ch)) ? ch : '_';
      return n;
    });

// The branches of the segmented tree against the phantom's: the trachea is generation 0 and as long and as wide as
// the phantom's (its top is the scan's top slice, its end the split), every branch's parent comes first and is one
// generation up, the labels cover every segmented voxel connected to the trachea, and the generations reach 6.
TEST(AirwayBranches, MatchThePhantomsTree) {
  const ChestPhantom p = phantom(1, ChestPhantomOptions::Storage::Hounsfield, 30);
  AirwayOptions o;
  o.threads = 2;
  const AirwaySegmentation seg = segment_airway(p.ct, o, "phantom");
  const AirwayBranches tree = airway_branches(seg.lumen, p.ct.grid(), "phantom");
  ASSERT_GE(tree.branches.size(), 3u);
  const AirwayBranch& trachea = tree.branches[0];
  const PhantomBranch& true_trachea = p.branches[0];
  EXPECT_EQ(trachea.generation, 0);
  EXPECT_EQ(trachea.children.size(), 2u);
  // The phantom's trachea runs from above the scan (z = 122) to the carina (z = 25); in the scan from z = 119.5.
  const double true_length = 119.5 - true_trachea.to[2];
  EXPECT_NEAR(trachea.length_mm, true_length, 0.12 * true_length);
  EXPECT_NEAR(trachea.mean_diameter_mm, 2 * true_trachea.lumen_radius_mm, 0.12 * 2 * true_trachea.lumen_radius_mm);
  int deepest = 0;
  for (const AirwayBranch& b : tree.branches) {
    if (b.parent >= 0) {
      ASSERT_LT(b.parent, b.id);
      EXPECT_EQ(tree.branches[static_cast<std::size_t>(b.parent)].generation + 1, b.generation);
    }
    EXPECT_GT(b.length_mm, 0);
    deepest = std::max(deepest, b.generation);
  }
  EXPECT_GE(deepest, 6);
  int64_t labelled = 0, lumen = 0;
  for (std::size_t i = 0; i < seg.lumen.size(); ++i) lumen += seg.lumen[i], labelled += tree.label[i] > 0;
  EXPECT_GE(static_cast<double>(labelled), 0.99 * static_cast<double>(lumen));
  // The main bronchi: the two children of the trachea, each as wide as the phantom's within 20 %.
  for (int child : trachea.children) {
    const AirwayBranch& b = tree.branches[static_cast<std::size_t>(child)];
    EXPECT_EQ(b.generation, 1);
    EXPECT_NEAR(b.mean_diameter_mm, 2 * p.branches[1].lumen_radius_mm, 0.2 * 2 * p.branches[1].lumen_radius_mm);
  }
}

// A lung window (W1500 L-600), the window airways are read in, is read back as Hounsfield units
// (window_inversion.h) and reaches the same bounds.
TEST(AirwayDepthLungWindow, ReachesTheBounds) {
  ChestPhantomOptions po;
  po.storage = ChestPhantomOptions::Storage::DisplayWindowed;
  po.window_level = -600;
  po.window_width = 1500;
  po.threads = 2;
  const ChestPhantom p = make_chest_phantom(po);
  AirwayOptions o;
  o.threads = 2;
  const AirwaySegmentation seg = segment_airway(p.ct, o, "lung-windowed phantom");
  EXPECT_NE(seg.window_air_value, seg.window_tissue_value);
  const TreeScore s = score(seg.lumen, p);
  std::printf("lung window: length %.1f %% branches %.1f %% leak %.2f %%\n", 100 * s.length_share, 100 * s.branch_share,
              100 * s.leak_share);
  EXPECT_GE(s.length_share, 0.85);
  EXPECT_GE(s.branch_share, 0.70);
  EXPECT_LE(s.leak_share, 0.02);
}

// On a display-windowed scan the fat round the trachea is as dark as its air, and the ring of fat outside its wall
// is as round and as wide as a trachea: before the candidates had to hold their own centre (trachea_finder.h), the
// windowed phantom's airway was that ring, with none of the trachea's lumen in it. Its tree beyond the trachea is out
// of reach there (airway_extension.h), but the trachea is the trachea.
TEST(AirwayWindowed, IsTheTracheaNotTheRingOfFatRoundIt) {
  const ChestPhantom p = phantom(6, ChestPhantomOptions::Storage::DisplayWindowed, 30);
  AirwayOptions o;
  o.threads = 2;
  const AirwaySegmentation seg = segment_airway(p.ct, o, "windowed phantom");
  EXPECT_FALSE(seg.hounsfield);
  const PhantomBranch& trachea = p.branches[0];
  EXPECT_LT(std::hypot(seg.tree.trachea_top[0] - trachea.from[0], seg.tree.trachea_top[1] - trachea.from[1]),
            trachea.lumen_radius_mm);
  // The true trachea's voxels from 20 mm below the top to 20 mm above the carina: nearly all segmented.
  const Grid& g = p.ct.grid();
  int64_t lumen = 0, found = 0;
  for (int64_t v = 0; v < g.voxel_count(); ++v) {
    if (p.airway_lumen.value(v) == 0) continue;
    const double z = g.index_to_world({0, 0, static_cast<double>(v / (g.size[0] * g.size[1]))})[2];
    if (z > 99.5 || z < trachea.to[2] + 20) continue;
    ++lumen, found += seg.lumen[static_cast<std::size_t>(v)] != 0;
  }
  ASSERT_GT(lumen, 10000);
  EXPECT_GT(static_cast<double>(found), 0.9 * static_cast<double>(lumen));
}

}  // namespace
}  // namespace ve
