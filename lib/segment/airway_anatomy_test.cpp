// No airway where there is none (airway_anatomy.h): the synthetic chest gives its trachea in every storage, scans
// with gas but no airway (an abdomen, a pelvis, a head) are refused, and each anatomical check refuses a chest
// phantom altered to fail it alone: the lungs filled, the trachea's top filled (a tube starting inside the chest),
// its bottom filled (a tube ending blind). A chest cut above the carina still gives its trachea, with a warning.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "core/chest_phantom.h"
#include "core/error.h"
#include "segment/airway.h"
#include "segment/airway_anatomy.h"

namespace ve {
namespace {

using airway_internal::bronchi_leave_the_carina;

double distance(const Vec3& a, const Vec3& b) { return std::hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]); }

// One chest phantom (220 x 180 x 240 mm at 1 mm, Hounsfield), made once: its trachea runs from the top slice
// (z = 119.5) to the carina at z = 25, between lungs from about z = 80 down.
const ChestPhantom& chest() {
  static const ChestPhantom p = [] {
    ChestPhantomOptions o;
    o.threads = 2;
    return make_chest_phantom(o);
  }();
  return p;
}

// The chest phantom with every voxel where `fill(world, lumen, lung)` holds set to soft tissue.
template <class Fill>
Volume filled(Fill&& fill) {
  const ChestPhantom& p = chest();
  Volume v(p.ct.grid(), p.ct.type());  // a copy would share the voxels
  std::copy(p.ct.bytes(), p.ct.bytes() + p.ct.byte_size(), v.bytes());
  const Grid& g = v.grid();
  for (int64_t k = 0; k < g.size[2]; ++k)
    for (int64_t j = 0; j < g.size[1]; ++j)
      for (int64_t i = 0; i < g.size[0]; ++i) {
        const int64_t n = g.linear_index(i, j, k);
        const Vec3 w = g.index_to_world({static_cast<double>(i), static_cast<double>(j), static_cast<double>(k)});
        if (fill(w, p.airway_lumen.value(n) != 0, p.lungs.value(n) != 0)) v.set_value(n, phantom_hu::kSoftTissue);
      }
  return v;
}

// `segment_airway` refuses the scan, with `reason` in its one line.
void expect_refused(const Volume& v, const std::string& file, const std::string& reason) {
  try {
    segment_airway(v, {}, file);
    ADD_FAILURE() << file << ": no error";
  } catch (const InputError& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind("no trachea found in " + file + ": ", 0), 0u) << what;
    EXPECT_NE(what.find(reason), std::string::npos) << what;
    EXPECT_EQ(what.find('\n'), std::string::npos) << what;
  }
}

TEST(AirwayAnatomy, TheChestPhantomGivesItsTracheaInEveryStorage) {
  const ChestPhantom& p = chest();
  const AirwaySegmentation r = segment_airway(p.ct, {}, "chest");
  ASSERT_TRUE(r.tree.carina);
  // The lumens part below the centre lines' split point (measured 8.7 mm on 2026-12-24).
  EXPECT_LT(distance(*r.tree.carina, p.carina), 12.0);
  EXPECT_LT((*r.tree.carina)[2], p.carina[2]);
  EXPECT_GT(r.tree.trachea_top[2], 110.0);
  EXPECT_TRUE(r.warnings.empty());
  for (const auto storage : {ChestPhantomOptions::Storage::StoredWithoutRescale, ChestPhantomOptions::Storage::DisplayWindowed}) {
    ChestPhantomOptions o;
    o.threads = 2;
    o.storage = storage;
    const AirwaySegmentation s = segment_airway(make_chest_phantom(o).ct, {}, "chest");
    EXPECT_LT(distance(s.tree.trachea_top, r.tree.trachea_top), 12.0);
    if (storage == ChestPhantomOptions::Storage::StoredWithoutRescale) {
      ASSERT_TRUE(s.tree.carina);
      EXPECT_LT(distance(*s.tree.carina, *r.tree.carina), 0.5);
      EXPECT_EQ(s.voxels, r.voxels);
    } else {
      // Windowed: the mediastinal fat is as dark as air, the carina is not seen (as before these checks).
      EXPECT_FALSE(s.tree.carina);
      EXPECT_FALSE(s.warnings.empty());
    }
  }
}

TEST(AirwayAnatomy, ScansWithGasButNoAirwayAreRefused) {
  const std::pair<BodyPart, const char*> parts[] = {
      {BodyPart::Abdomen, "abdomen"}, {BodyPart::Pelvis, "pelvis"}, {BodyPart::Head, "head"}};
  for (const auto& [part, name] : parts)
    for (const auto storage : {ChestPhantomOptions::Storage::Hounsfield, ChestPhantomOptions::Storage::StoredWithoutRescale,
                               ChestPhantomOptions::Storage::DisplayWindowed}) {
      ChestPhantomOptions o;
      o.threads = 2;
      o.storage = storage;
      expect_refused(make_gas_phantom(part, o), name, "");
    }
}

// The lung test: the same trachea with soft tissue where the lungs were has no lung either side of it.
TEST(AirwayAnatomy, ATubeWithoutLungsBesideItIsNoTrachea) {
  expect_refused(filled([](const Vec3&, bool lumen, bool lung) { return lung && !lumen; }), "no-lungs",
                 "no lungs beside it");
}

// The tube must enter the chest from above: the trachea filled down to z = 60 leaves a tube that starts between
// the lungs, 60 mm below the scan's top.
TEST(AirwayAnatomy, ATubeStartingInsideTheChestIsNoTrachea) {
  expect_refused(filled([](const Vec3& w, bool lumen, bool) { return lumen && w[2] > 60; }), "top-filled",
                 "does not enter the chest from above");
}

// It must branch into the lungs (or leave the scan): the airway filled below z = 45, 20 mm above the carina,
// leaves a trachea that ends blind.
TEST(AirwayAnatomy, ATubeEndingBlindIsNoTrachea) {
  expect_refused(filled([](const Vec3& w, bool lumen, bool) { return lumen && w[2] < 45; }), "bottom-filled",
                 "ends blind");
}

// A scan cut above the carina (z >= 50 kept): the trachea runs to the scan's last slice; it is given, with the
// warning that the carina is not in the scan.
TEST(AirwayAnatomy, AScanCutAboveTheCarinaGivesTheTracheaWithAWarning) {
  const Volume& ct = chest().ct;
  const Grid& g = ct.grid();
  const int64_t k0 = std::llround(g.world_to_index({0, 0, 50})[2]);
  Grid c = g;
  c.size[2] = g.size[2] - k0;
  c.origin = g.index_to_world({0, 0, static_cast<double>(k0)});
  Volume cut(c, ct.type());
  for (int64_t n = 0; n < c.voxel_count(); ++n) cut.set_value(n, ct.value(n + k0 * g.size[0] * g.size[1]));
  const AirwaySegmentation r = segment_airway(cut, {}, "cut");
  EXPECT_FALSE(r.tree.carina);
  ASSERT_EQ(r.warnings.size(), 1u);
  EXPECT_NE(r.warnings[0].find("no carina"), std::string::npos);
  EXPECT_GT(r.tree.trachea_top[2], 110.0);
  // The trachea, 16 mm across, over the 70 mm kept: 14 ml or so.
  EXPECT_GT(r.volume_ml, 8.0);
  EXPECT_LT(r.volume_ml, 30.0);
}

// The main bronchi leave the carina: chest-cta's (15.8 and 20.5 mm from it, 7 and 12 mm below) do; a sinus's
// floor parting round its bottom (6 mm beside the "carina", level with it) does not.
TEST(AirwayAnatomy, TheMainBronchiLeaveTheCarina) {
  AirwayTree t;
  t.carina = Vec3{-4.93, -144.49, 722.45};
  t.left_main_bronchus = Vec3{9.93, -137.16, 710.29};
  t.right_main_bronchus = Vec3{-19.11, -144.84, 715.47};
  EXPECT_TRUE(bronchi_leave_the_carina(t));
  AirwayTree sinus;
  sinus.carina = Vec3{0, -25, -45.0};
  sinus.left_main_bronchus = Vec3{6.2, -25, -45.3};
  sinus.right_main_bronchus = Vec3{-6.2, -25, -45.3};
  EXPECT_FALSE(bronchi_leave_the_carina(sinus));
  AirwayTree none;
  EXPECT_FALSE(bronchi_leave_the_carina(none));
}

}  // namespace
}  // namespace ve
