// The seeded chest phantom and the gas-holding non-chest phantoms: reproducibility, the airway tree's anatomy, the
// truth masks against the scan's values, contrast and storage variants.
#include "core/chest_phantom.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <numbers>
#include <vector>

#include "core/vec3_ops.h"

namespace {

using ve::ChestPhantom;
using ve::ChestPhantomOptions;
using ve::Vec3;
using ve::Volume;
namespace v3 = ve::vec3;

constexpr double kNoise = 30;  // the default sigma

double point_segment(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 ab = v3::sub(b, a), ap = v3::sub(p, a);
  const double t = std::clamp(v3::dot(ap, ab) / v3::dot(ab, ab), 0.0, 1.0);
  return v3::norm(v3::sub(ap, v3::scale(ab, t)));
}

Vec3 along(const ve::PhantomBranch& b, double t) { return v3::add(b.from, v3::scale(v3::sub(b.to, b.from), t)); }

// The linear index of the voxel nearest a world point, or -1 outside the grid.
int64_t voxel_at(const Volume& v, const Vec3& world) {
  const Vec3 q = v.grid().world_to_index(world);
  std::array<int64_t, 3> ijk{};
  for (int a = 0; a < 3; ++a) {
    ijk[a] = std::llround(q[a]);
    if (ijk[a] < 0 || ijk[a] >= v.grid().size[a]) return -1;
  }
  return v.grid().linear_index(ijk[0], ijk[1], ijk[2]);
}

double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

bool same_bytes(const Volume& a, const Volume& b) {
  return a.type() == b.type() && a.byte_size() == b.byte_size() &&
         std::equal(a.bytes(), a.bytes() + a.byte_size(), b.bytes());
}

ChestPhantomOptions coarse() {
  ChestPhantomOptions o;
  o.spacing_mm = 2;
  return o;
}

class ChestPhantomTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { phantom_ = new ChestPhantom(ve::make_chest_phantom(ChestPhantomOptions{})); }
  static void TearDownTestSuite() {
    delete phantom_;
    phantom_ = nullptr;
  }
  static const ChestPhantom& p() { return *phantom_; }
  static ChestPhantom* phantom_;
};
ChestPhantom* ChestPhantomTest::phantom_ = nullptr;

TEST_F(ChestPhantomTest, DefaultGridAndVolumes) {
  const ve::Grid& g = p().ct.grid();
  EXPECT_EQ(g.size, (std::array<int64_t, 3>{220, 180, 240}));
  EXPECT_EQ(p().ct.type(), ve::ScalarType::Int16);
  for (const Volume* v : {&p().airway_lumen, &p().labels, &p().lungs}) {
    EXPECT_EQ(v->type(), ve::ScalarType::UInt8);
    EXPECT_TRUE(v->grid().same_geometry(g));
  }
  // Centred on 0.
  for (int a = 0; a < 3; ++a)
    EXPECT_NEAR(g.origin[a] + 0.5 * static_cast<double>(g.size[a] - 1) * g.spacing[a], 0, 1e-9);
}

TEST_F(ChestPhantomTest, TreeReachesEightGenerations) {
  int deepest = 0;
  std::map<int, int> per_generation;
  for (std::size_t i = 0; i < p().branches.size(); ++i) {
    const auto& b = p().branches[i];
    EXPECT_EQ(b.id, static_cast<int>(i));
    if (i == 0) {
      EXPECT_EQ(b.parent, -1);
    } else {
      ASSERT_GE(b.parent, 0);
      ASSERT_LT(b.parent, b.id);
      EXPECT_EQ(b.generation, p().branches[static_cast<std::size_t>(b.parent)].generation + 1);
      EXPECT_LT(b.lumen_radius_mm, p().branches[static_cast<std::size_t>(b.parent)].lumen_radius_mm);
      EXPECT_GE(2 * b.lumen_radius_mm, ChestPhantomOptions{}.min_lumen_diameter_mm);
    }
    deepest = std::max(deepest, b.generation);
    ++per_generation[b.generation];
  }
  EXPECT_GE(deepest, 8);
  EXPECT_EQ(per_generation[1], 2);
  EXPECT_EQ(per_generation[2], 4);
  EXPECT_GE(p().branches.size(), 150u);
  // The trachea: 16-18 mm lumen, from the top of the box down the midline, in the front half, to the carina.
  const auto& trachea = p().branches[0];
  EXPECT_GE(2 * trachea.lumen_radius_mm, 16);
  EXPECT_LE(2 * trachea.lumen_radius_mm, 18);
  EXPECT_GE(trachea.from[2], p().ct.grid().origin[2] + static_cast<double>(p().ct.grid().size[2] - 1));
  EXPECT_NEAR(trachea.from[0], 0, 1e-9);
  EXPECT_LT(trachea.from[1], 0);
  EXPECT_EQ(p().carina, trachea.to);
}

TEST_F(ChestPhantomTest, BranchesStayInTheirLungAndSiblingsApart) {
  for (const auto& b : p().branches) {
    if (b.generation < 2) continue;
    for (int s = 0; s <= 20; ++s) {
      const int64_t v = voxel_at(p().lungs, along(b, s / 20.0));
      ASSERT_GE(v, 0);
      EXPECT_EQ(p().lungs.value(v), b.lung) << "branch " << b.id << " at " << s / 20.0;
    }
  }
  // Siblings start together; past 60 % of their lengths their lumens do not overlap.
  int pairs = 0;
  for (const auto& a : p().branches)
    for (const auto& b : p().branches) {
      if (a.id == b.id || a.parent != b.parent || a.parent < 1) continue;
      ++pairs;
      for (int s = 60; s <= 100; ++s)
        EXPECT_GE(point_segment(along(a, s / 100.0), b.from, b.to), a.lumen_radius_mm + b.lumen_radius_mm - 1e-9)
            << "siblings " << a.id << " and " << b.id;
    }
  EXPECT_GT(pairs, 100);
}

TEST_F(ChestPhantomTest, LumenAndLungValues) {
  std::vector<double> centres;
  const double h = p().ct.grid().spacing[0];
  for (const auto& b : p().branches) {
    if (b.lumen_radius_mm < 2 * h) continue;
    const int64_t v = voxel_at(p().ct, along(b, 0.5));
    if (v < 0) continue;
    EXPECT_EQ(p().airway_lumen.value(v), 1) << b.id;
    EXPECT_LT(std::abs(p().ct.value(v) + 1000), 5 * kNoise) << b.id;
    centres.push_back(p().ct.value(v));
  }
  ASSERT_GT(centres.size(), 20u);
  double mean = 0;
  for (const double c : centres) mean += c / static_cast<double>(centres.size());
  EXPECT_NEAR(mean, -1000, 15);  // clamped at -1024 like a scanner, the mean of N(-1000, 30) is -996
  // Lung parenchyma: the median is the lung's number; two voxels away from anything else (a wall, a vessel, a
  // lumen), the spread is the noise.
  std::vector<double> lung, open_lung;
  const auto* lungs = p().lungs.data<uint8_t>();
  const auto* labels = p().labels.data<uint8_t>();
  const auto* lumen = p().airway_lumen.data<uint8_t>();
  const auto* ct = p().ct.data<int16_t>();
  const ve::Grid& g = p().ct.grid();
  const auto open = [&](int64_t i, int64_t j, int64_t k) {
    for (int64_t dk = -2; dk <= 2; ++dk)
      for (int64_t dj = -2; dj <= 2; ++dj)
        for (int64_t di = -2; di <= 2; ++di) {
          const int64_t w = g.linear_index(i + di, j + dj, k + dk);
          if (!lungs[w] || labels[w] || lumen[w] || ct[w] > -600) return false;
        }
    return true;
  };
  for (int64_t k = 2; k < g.size[2] - 2; k += 3)
    for (int64_t j = 2; j < g.size[1] - 2; j += 3)
      for (int64_t i = 2; i < g.size[0] - 2; i += 3) {
        const int64_t v = g.linear_index(i, j, k);
        if (!lungs[v] || labels[v] || lumen[v]) continue;
        lung.push_back(ct[v]);
        if (open(i, j, k)) open_lung.push_back(ct[v]);
      }
  EXPECT_NEAR(median(lung), -850, 5);
  ASSERT_GT(open_lung.size(), 10000u);
  const double m = median(open_lung);
  EXPECT_NEAR(m, -850, 2);
  std::vector<double> deviation;
  for (const double x : open_lung) deviation.push_back(std::abs(x - m));
  EXPECT_NEAR(1.4826 * median(deviation), kNoise, 1.5);
}

TEST_F(ChestPhantomTest, NoduleBesideABranchAwayFromVessels) {
  ASSERT_GT(p().nodule_radius_mm, 0);
  EXPECT_DOUBLE_EQ(2 * p().nodule_radius_mm, ChestPhantomOptions{}.nodule_diameter_mm);
  ASSERT_GE(p().nodule_branch, 0);
  const auto& b = p().branches[static_cast<std::size_t>(p().nodule_branch)];
  EXPECT_NEAR(b.generation, ChestPhantomOptions{}.nodule_near_generation, 1);
  const double gap =
      point_segment(p().nodule_centre, b.from, b.to) - b.lumen_radius_mm - b.wall_mm - p().nodule_radius_mm;
  EXPECT_GE(gap, 2);
  EXPECT_LE(gap, 6);
  EXPECT_NEAR(gap, p().nodule_wall_gap_mm, 1e-9);
  EXPECT_EQ(p().lungs.value(voxel_at(p().lungs, p().nodule_centre)), b.lung);
  const ve::Grid& g = p().labels.grid();
  const double h = g.spacing[0];
  int64_t count = 0, touching = 0;
  const auto* labels = p().labels.data<uint8_t>();
  for (int64_t v = 0; v < g.voxel_count(); ++v) {
    if (labels[v] != ve::kChestNodule) continue;
    ++count;
    ve::for_each_neighbour_26(g.size, v, [&](int64_t w) { touching += labels[w] == ve::kChestLungVessels; });
  }
  const double expected = 4.0 / 3.0 * std::numbers::pi * std::pow(p().nodule_radius_mm, 3) / (h * h * h);
  EXPECT_NEAR(static_cast<double>(count), expected, 0.05 * expected);
  EXPECT_EQ(touching, 0);
  const int64_t centre = voxel_at(p().ct, p().nodule_centre);
  EXPECT_NEAR(p().ct.value(centre), ve::phantom_hu::kNodule, 5 * kNoise);
}

TEST_F(ChestPhantomTest, ArteriesTouchTheirBronchi) {
  ASSERT_EQ(p().vessels.size(), p().branches.size() - 1);
  int labelled = 0, checked = 0;
  for (const auto& v : p().vessels) {
    const auto& b = p().branches[static_cast<std::size_t>(v.branch)];
    if (b.generation < 2) continue;
    const double outer = b.lumen_radius_mm + b.wall_mm;
    EXPECT_NEAR(v.radius_mm, outer, 1e-9);  // about the bronchus's outer diameter
    ASSERT_GE(v.points.size(), 3u);
    for (std::size_t i = 1; i < v.points.size(); ++i) {
      const double gap = point_segment(v.points[i], b.from, b.to) - outer - v.radius_mm;
      EXPECT_GE(gap, -0.05) << "vessel of branch " << b.id;
      EXPECT_LE(gap, 0.65) << "vessel of branch " << b.id;
    }
    // Its first point is where its parent's artery ends: one tree of vessels.
    const auto& parent_vessel = p().vessels[static_cast<std::size_t>(b.parent - 1)];
    EXPECT_EQ(v.points.front(), parent_vessel.points.back());
    // The truth mask holds it beside the bronchus (unless another airway passes there).
    const int64_t w = voxel_at(p().labels, v.points[v.points.size() / 2]);
    ++checked;
    labelled += w >= 0 && p().labels.value(w) == static_cast<double>(ve::kChestLungVessels);
  }
  EXPECT_GE(labelled, 0.9 * checked);
}

TEST_F(ChestPhantomTest, TruthMasksAgreeWithTheScan) {
  const auto* ct = p().ct.data<int16_t>();
  const auto* labels = p().labels.data<uint8_t>();
  const auto* lumen = p().airway_lumen.data<uint8_t>();
  std::map<int, std::vector<double>> by_label;
  std::vector<double> in_lumen;
  for (int64_t v = 0; v < p().ct.grid().voxel_count(); v += 3) {
    if (labels[v]) by_label[labels[v]].push_back(ct[v]);
    if (lumen[v]) in_lumen.push_back(ct[v]);
  }
  EXPECT_LT(median(in_lumen), -800);  // thin branches are partial-volume averaged with their wall
  EXPECT_NEAR(median(by_label[ve::kChestLungVessels]), ve::phantom_hu::kBlood, 20);
  EXPECT_NEAR(median(by_label[ve::kChestAorta]), ve::phantom_hu::kBlood, 10);
  // Within a voxel of their surface, labelled voxels are averaged with what lies beyond; deeper they are pure.
  std::vector<double> nodule_core;
  const ve::Grid& g = p().ct.grid();
  for (int64_t k = 0; k < g.size[2]; ++k)
    for (int64_t j = 0; j < g.size[1]; ++j)
      for (int64_t i = 0; i < g.size[0]; ++i) {
        const Vec3 w = g.index_to_world({double(i), double(j), double(k)});
        if (v3::norm(v3::sub(w, p().nodule_centre)) < p().nodule_radius_mm - g.spacing[0])
          nodule_core.push_back(ct[g.linear_index(i, j, k)]);
      }
  EXPECT_NEAR(median(nodule_core), ve::phantom_hu::kNodule, 5);
  EXPECT_GT(median(by_label[ve::kChestBone]), 200);
  EXPECT_NEAR(2 * p().aorta_radius_mm, 25, 1);  // about 25 mm across
}

TEST(ChestPhantom, SameSeedSameVolumesOtherSeedsDiffer) {
  const ChestPhantom a = ve::make_chest_phantom(coarse());
  ChestPhantomOptions one_thread = coarse();
  one_thread.threads = 1;
  const ChestPhantom b = ve::make_chest_phantom(one_thread);
  EXPECT_TRUE(same_bytes(a.ct, b.ct));
  EXPECT_TRUE(same_bytes(a.airway_lumen, b.airway_lumen));
  EXPECT_TRUE(same_bytes(a.labels, b.labels));
  EXPECT_TRUE(same_bytes(a.lungs, b.lungs));
  ASSERT_EQ(a.branches.size(), b.branches.size());
  EXPECT_EQ(a.branches.back().to, b.branches.back().to);
  ChestPhantomOptions other = coarse();
  other.seed = 2;
  const ChestPhantom c = ve::make_chest_phantom(other);
  EXPECT_FALSE(same_bytes(a.ct, c.ct));
  EXPECT_FALSE(same_bytes(a.airway_lumen, c.airway_lumen));
  EXPECT_NE(a.branches.back().to, c.branches.back().to);
}

// The tree and the nodule are geometry in mm: the grid does not change them.
TEST(ChestPhantom, TruthDoesNotDependOnTheGrid) {
  const ChestPhantom a = ve::make_chest_phantom(coarse());
  ChestPhantomOptions fine = coarse();
  fine.spacing_mm = 1.5;
  const ChestPhantom b = ve::make_chest_phantom(fine);
  ASSERT_EQ(a.branches.size(), b.branches.size());
  for (std::size_t i = 0; i < a.branches.size(); ++i) EXPECT_EQ(a.branches[i].to, b.branches[i].to);
  EXPECT_EQ(a.nodule_centre, b.nodule_centre);
}

TEST(ChestPhantom, ContrastChangesOnlyBlood) {
  const ChestPhantom plain = ve::make_chest_phantom(coarse());
  ChestPhantomOptions o = coarse();
  o.contrast = true;
  const ChestPhantom enhanced = ve::make_chest_phantom(o);
  EXPECT_TRUE(same_bytes(plain.labels, enhanced.labels));
  EXPECT_TRUE(same_bytes(plain.airway_lumen, enhanced.airway_lumen));
  const ve::Grid& g = plain.ct.grid();
  const auto* a = plain.ct.data<int16_t>();
  const auto* b = enhanced.ct.data<int16_t>();
  const auto* labels = plain.labels.data<uint8_t>();
  int64_t differing = 0, away_from_blood = 0, darker = 0;
  std::vector<double> aorta, arteries;
  for (int64_t v = 0; v < g.voxel_count(); ++v) {
    if (labels[v] == ve::kChestAorta) aorta.push_back(b[v]);
    if (labels[v] == ve::kChestLungVessels) arteries.push_back(b[v]);
    if (a[v] == b[v]) continue;
    ++differing;
    darker += b[v] < a[v];
    bool near_blood = labels[v] == ve::kChestAorta || labels[v] == ve::kChestLungVessels;
    ve::for_each_neighbour_26(g.size, v, [&](int64_t w) {
      near_blood |= labels[w] == ve::kChestAorta || labels[w] == ve::kChestLungVessels;
    });
    away_from_blood += !near_blood;
  }
  EXPECT_GT(differing, 1000);
  EXPECT_EQ(away_from_blood, 0);
  EXPECT_EQ(darker, 0);
  EXPECT_NEAR(median(aorta), ve::phantom_hu::kAortaContrast, 15);
  EXPECT_NEAR(median(arteries), ve::phantom_hu::kPulmonaryContrast, 40);
}

TEST(ChestPhantom, StorageVariantsMapAsDocumented) {
  const ChestPhantom hu = ve::make_chest_phantom(coarse());
  ChestPhantomOptions o = coarse();
  o.storage = ChestPhantomOptions::Storage::StoredWithoutRescale;
  const Volume stored = ve::make_chest_phantom(o).ct;
  o.storage = ChestPhantomOptions::Storage::DisplayWindowed;
  const Volume windowed = ve::make_chest_phantom(o).ct;
  ASSERT_EQ(stored.type(), ve::ScalarType::UInt16);
  ASSERT_EQ(windowed.type(), ve::ScalarType::UInt8);
  const auto* h = hu.ct.data<int16_t>();
  const auto* s = stored.data<uint16_t>();
  const auto* w = windowed.data<uint8_t>();
  const double lo = o.window_level - o.window_width / 2;
  int64_t stored_wrong = 0, windowed_wrong = 0;
  std::vector<double> dark;  // windowed values of air, lung and fat
  const auto [min_hu, max_hu] = hu.ct.value_range();
  EXPECT_GE(min_hu, -1024);
  EXPECT_LE(max_hu, 3071);
  for (int64_t v = 0; v < hu.ct.grid().voxel_count(); ++v) {
    stored_wrong += s[v] != h[v] + 1024;
    windowed_wrong +=
        w[v] != static_cast<uint8_t>(std::floor(std::clamp((h[v] - lo) / o.window_width, 0.0, 1.0) * 255 + 0.5));
    if (h[v] < -150 || (h[v] < -60 && h[v] > -140)) dark.push_back(w[v]);
  }
  EXPECT_EQ(stored_wrong, 0);
  EXPECT_EQ(windowed_wrong, 0);
  EXPECT_EQ(median(dark), 0);
}

// A grid of 0.5 mm works; the anatomy is scaled to a smaller field of view (a small chest), so this stays quick.
TEST(ChestPhantom, HalfMillimetreGrid) {
  ChestPhantomOptions o;
  o.size_mm = {88, 72, 96};
  o.spacing_mm = 0.5;
  const ChestPhantom p = ve::make_chest_phantom(o);
  EXPECT_EQ(p.ct.grid().size, (std::array<int64_t, 3>{176, 144, 192}));
  int deepest = 0;
  for (const auto& b : p.branches) deepest = std::max(deepest, b.generation);
  EXPECT_GE(deepest, 4);
  const int64_t v = voxel_at(p.ct, along(p.branches[0], 0.5));
  EXPECT_EQ(p.airway_lumen.value(v), 1);
}

TEST(ChestPhantom, RefusesBadOptions) {
  ChestPhantomOptions o;
  o.spacing_mm = 0;
  EXPECT_THROW(ve::make_chest_phantom(o), ve::UsageError);
  o = ChestPhantomOptions{};
  o.noise_hu = -1;
  EXPECT_THROW(ve::make_chest_phantom(o), ve::UsageError);
  o = ChestPhantomOptions{};
  o.size_mm = {100, std::nan(""), 100};
  EXPECT_THROW(ve::make_gas_phantom(ve::BodyPart::Head, o), ve::UsageError);
  o.size_mm = {2000, 2000, 2000};  // 8e9 voxels of 1 mm: refused before anything is allocated
  EXPECT_THROW(ve::make_chest_phantom(o), ve::UsageError);
}

// Gas below -900 HU with tissue on both sides along its row: inside the body, not the air around it.
struct GasCount {
  int64_t inside = 0, top = 0;
};
GasCount enclosed_gas(const Volume& ct) {
  const ve::Grid& g = ct.grid();
  const int64_t nx = g.size[0], ny = g.size[1], nz = g.size[2];
  const int64_t top_from = nz - nz / 6;
  GasCount out;
  for (int64_t k = 0; k < nz; ++k)
    for (int64_t j = 0; j < ny; ++j) {
      int64_t first = -1, last = -1;
      for (int64_t i = 0; i < nx; ++i)
        if (ct.value(i, j, k) > -300) {
          if (first < 0) first = i;
          last = i;
        }
      for (int64_t i = first + 1; i < last; ++i)
        if (ct.value(i, j, k) < -900) {
          ++out.inside;
          out.top += k >= top_from;
        }
    }
  return out;
}

TEST(GasPhantom, GasInsideTheBodyButNoTubeFromTheTop) {
  const ChestPhantomOptions o = coarse();
  for (const auto part : {ve::BodyPart::Abdomen, ve::BodyPart::Pelvis, ve::BodyPart::Head}) {
    const Volume ct = ve::make_gas_phantom(part, o);
    EXPECT_TRUE(ct.grid().same_geometry(ve::phantom_grid(o)));
    const GasCount gas = enclosed_gas(ct);
    EXPECT_GT(gas.inside, 200) << static_cast<int>(part);
    EXPECT_EQ(gas.top, 0) << static_cast<int>(part);
    EXPECT_TRUE(same_bytes(ct, ve::make_gas_phantom(part, o))) << static_cast<int>(part);
  }
  // The same count finds the chest's trachea at the top.
  EXPECT_GT(enclosed_gas(ve::make_chest_phantom(o).ct).top, 100);
}

TEST(GasPhantom, StorageAndNoiseOptionsApply) {
  ChestPhantomOptions o = coarse();
  o.noise_hu = 0;
  const Volume quiet = ve::make_gas_phantom(ve::BodyPart::Abdomen, o);
  EXPECT_EQ(quiet.value(0), -1000);  // air outside the body, no noise
  o.storage = ChestPhantomOptions::Storage::StoredWithoutRescale;
  const Volume stored = ve::make_gas_phantom(ve::BodyPart::Abdomen, o);
  ASSERT_EQ(stored.type(), ve::ScalarType::UInt16);
  for (int64_t v = 0; v < quiet.grid().voxel_count(); v += 101) ASSERT_EQ(stored.value(v), quiet.value(v) + 1024);
}

}  // namespace
