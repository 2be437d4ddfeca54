// The airway found without a seed: on an analytic bifurcation (where the carina and the bronchi are known), with a
// hole in the wall into the lung (the leak must be stopped), on scans with no airway, on the bundled chest CTs
// against landmarks measured on their slices, and on the same scan stored with other axis orders and flips.
#include "segment/airway.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <string>

#include "core/error.h"
#include "core/phantom.h"
#include "io/volume_io.h"

namespace ve {
namespace {

double distance(const Vec3& a, const Vec3& b) { return std::hypot(a[0] - b[0], a[1] - b[1], a[2] - b[2]); }

// A trachea of radius 8 mm down the middle of a 1 mm grid (world z superior, as LPS has it), splitting at
// (40, 35, 55) into two bronchi that run 35.5 degrees off the vertical to the patient's right (-x) and left (+x).
struct Bifurcation {
  Grid grid;
  std::vector<TubeSegment> centre_line;
  double radius = 8, wall = 2;
  Vec3 branch_point{40, 35, 55};
  Bifurcation() {
    grid.size = {80, 80, 100};
    grid.spacing = {1, 1, 1};
    centre_line = {{{40, 35, 99}, branch_point}, {branch_point, {15, 35, 20}}, {branch_point, {65, 35, 20}}};
  }
  // The tube in lung (-850 HU), with a mediastinum of soft tissue in front of and behind the trachea, so that the
  // lung is two, one each side: a tube in one box of lung is no chest (airway_anatomy.h).
  Volume scan() const {
    Volume v = sample_phantom(airway_phantom(centre_line, radius, wall), grid, ScalarType::Int16);
    for (int64_t k = 0; k < grid.size[2]; ++k)
      for (int64_t j = 0; j < grid.size[1]; ++j)
        for (int64_t i = 0; i < grid.size[0]; ++i)
          if (std::abs(static_cast<double>(i) - branch_point[0]) < radius + wall && v.value(i, j, k) == -850)
            v.set_value(grid.linear_index(i, j, k), 40);
    return v;
  }
  // Where the two lumens part: a bronchus's horizontal cross-section is an ellipse r / cos(theta) wide, so they
  // separate r / sin(theta) below the branch point.
  Vec3 expected_carina() const {
    const double theta = std::atan2(25.0, 35.0);
    return {branch_point[0], branch_point[1], branch_point[2] - radius / std::sin(theta)};
  }
};

TEST(Airway, FindsTheTracheaAndTheCarinaOfABifurcation) {
  const Bifurcation b;
  const AirwaySegmentation r = segment_airway(b.scan(), {}, "phantom");
  EXPECT_TRUE(r.hounsfield);
  ASSERT_TRUE(r.tree.carina);
  EXPECT_LT(distance(*r.tree.carina, b.expected_carina()), 3.0)
      << (*r.tree.carina)[0] << " " << (*r.tree.carina)[1] << " " << (*r.tree.carina)[2];
  ASSERT_TRUE(r.tree.left_main_bronchus && r.tree.right_main_bronchus);
  EXPECT_GT((*r.tree.left_main_bronchus)[0], b.branch_point[0] + 5);  // LPS: +x is the patient's left
  EXPECT_LT((*r.tree.right_main_bronchus)[0], b.branch_point[0] - 5);
  EXPECT_GT(r.tree.trachea_top[2], 95.0);
  EXPECT_TRUE(r.warnings.empty());
  // The lumen is the tube: every voxel within the lumen radius (plus the partial-volume half voxel) of the centre
  // line, and most of the tube's voxels found.
  const AnalyticPhantom tube = airway_phantom(b.centre_line, b.radius, b.wall);
  int64_t outside = 0, inside_tube = 0, found = 0;
  const Grid& g = b.grid;
  for (int64_t k = 0; k < g.size[2]; ++k)
    for (int64_t j = 0; j < g.size[1]; ++j)
      for (int64_t i = 0; i < g.size[0]; ++i) {
        const Vec3 p{double(i), double(j), double(k)};
        const bool lumen = r.lumen[static_cast<std::size_t>(g.linear_index(i, j, k))] != 0;
        const double v = tube.value(p);
        if (lumen && v > -600) ++outside;
        if (v < -950) ++inside_tube, found += lumen;
      }
  EXPECT_EQ(outside, 0);
  EXPECT_GT(static_cast<double>(found), 0.97 * static_cast<double>(inside_tube));
}

TEST(Airway, ALeakThroughTheWallIntoTheLungIsStopped) {
  const Bifurcation b;
  Volume v = b.scan();
  // A 4 mm hole through the trachea's wall on its right side, into the lung (-850 HU, air once the threshold
  // passes it).
  for (int64_t k = 70; k < 74; ++k)
    for (int64_t j = 33; j < 37; ++j)
      for (int64_t i = 28; i < 33; ++i) v.set_value(v.grid().linear_index(i, j, k), -1000);
  const AirwaySegmentation r = segment_airway(v, {}, "phantom");
  EXPECT_TRUE(r.leak_stopped);
  int64_t lung = 0;
  const AnalyticPhantom tube = airway_phantom(b.centre_line, b.radius, b.wall);
  const Grid& g = v.grid();
  for (int64_t n = 0; n < g.voxel_count(); ++n) {
    if (!r.lumen[static_cast<std::size_t>(n)]) continue;
    const Vec3 p{double(n % g.size[0]), double((n / g.size[0]) % g.size[1]), double(n / (g.size[0] * g.size[1]))};
    lung += tube.value(p) < -800 && tube.value(p) > -900;  // the lung's own value
  }
  EXPECT_LT(static_cast<double>(lung), 0.02 * static_cast<double>(r.voxels)) << lung << " of " << r.voxels;
  EXPECT_LE(r.threshold, -850);
}

TEST(Airway, AScanWithoutAnAirwayIsRefused) {
  Grid g;
  g.size = {60, 60, 60};
  // Soft tissue with a ball of lung: air-dark, but no tube.
  const AnalyticPhantom ball = sphere_phantom({30, 30, 30}, 20);
  Volume v(g, ScalarType::Int16);
  for (int64_t n = 0; n < g.voxel_count(); ++n) {
    const Vec3 p{double(n % 60), double((n / 60) % 60), double(n / 3600)};
    v.set_value(n, ball.value(p) > 0 ? -1000 : 40);
  }
  try {
    segment_airway(v, {}, "abdomen.nii.gz");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("no trachea found in abdomen.nii.gz: ", 0), 0u) << e.what();
  }
  // The bundled head and pelvis scans show no trachea either.
  for (const char* scan : {"head-ct/ct.nrrd", "pelvis-dicom"}) {
    const std::string path = std::string(VE_TESTDATA_DIR) + "/" + scan;
    EXPECT_THROW(segment_airway(read_volume(path), {}, path), InputError) << scan;
  }
}

// Landmarks measured on chest-cta's axial slices (lumen below -800 HU): the trachea is one region of 111-144
// voxels from the top slice down to k = 120 and two from k = 119, centred at i = 37 and 50 (index 44, 74, 119.5:
// the carina); at k = 116 the right main bronchus is at i = 31, the left at i = 52.
const Vec3 kChestCtaCarina{-71.658 + 1.5 * 44, -255.658 + 1.5 * 74, 540.2 + 1.5 * 119.5};

TEST(AirwayChestCta, TracheaCarinaAndMainBronchiMatchTheMeasuredLandmarks) {
  const std::string path = std::string(VE_TESTDATA_DIR) + "/chest-cta/ct.nii.gz";
  const Volume ct = read_volume(path);
  const AirwaySegmentation r = segment_airway(ct, {}, path);
  ASSERT_TRUE(r.tree.carina);
  EXPECT_LT(distance(*r.tree.carina, kChestCtaCarina), 5.0);
  ASSERT_TRUE(r.tree.left_main_bronchus && r.tree.right_main_bronchus);
  EXPECT_GT((*r.tree.left_main_bronchus)[0], kChestCtaCarina[0] + 5);
  EXPECT_LT((*r.tree.right_main_bronchus)[0], kChestCtaCarina[0] - 5);
  EXPECT_LT((*r.tree.left_main_bronchus)[2], kChestCtaCarina[2]);
  EXPECT_LT((*r.tree.right_main_bronchus)[2], kChestCtaCarina[2]);
  // The trachea reaches the scan's top slice (k = 163) at about i = 46.5, j = 58.7.
  EXPECT_LT(distance(r.tree.trachea_top, {-71.658 + 1.5 * 46.5, -255.658 + 1.5 * 58.7, 540.2 + 1.5 * 163}), 5.0);
  // The volume is the lumen's voxels at 1.5 mm on a side (3.375 mm3 each).
  int64_t voxels = 0;
  for (uint8_t v : r.lumen) voxels += v != 0;
  EXPECT_EQ(r.voxels, voxels);
  EXPECT_NEAR(r.volume_ml, static_cast<double>(voxels) * 3.375 / 1000, 1e-9);
  // The trachea from 8 mm above the carina (k = 119.5), where it stops widening into the two bronchi, to the top
  // slice: a tube 14 to 20 mm across, so each of these 39 slices holds 70 to 140 voxels of 2.25 mm2 (measured 88 to
  // 124 at the threshold chosen, -825 HU).
  const Grid& g = ct.grid();
  for (int64_t k = 125; k < g.size[2]; ++k) {
    int64_t n = 0;
    for (int64_t j = 0; j < g.size[1]; ++j)
      for (int64_t i = 0; i < g.size[0]; ++i) n += r.lumen[static_cast<std::size_t>(g.linear_index(i, j, k))] != 0;
    EXPECT_GE(n, 70) << "slice " << k;
    EXPECT_LE(n, 140) << "slice " << k;
  }
  // The whole airway, measured on 2026-12-24: 30.8 ml (9133 voxels), of which the growth on from the branch ends
  // (airway_extension.h) added 4.2 ml; the single global threshold gave 26.6 ml (7895 voxels), 15.2 ml of it the
  // trachea down to the carina and 5.6 and 5.8 ml the trees of the two main bronchi. Within 10 %: losing a main
  // bronchus's tree takes 18 %, and a leak into a lung adds hundreds of ml.
  EXPECT_NEAR(r.volume_ml, 30.8, 0.1 * 30.8);
}

// CT numbers stored without their rescale (uint16, HU + 1024, below -1024 clamped to 0), as a converter that drops
// the intercept writes them: taken for Hounsfield units 1024 up, the same airway.
TEST(AirwayChestCta, CtNumbersStoredWithoutTheirRescaleGiveTheSameAirway) {
  const std::string path = std::string(VE_TESTDATA_DIR) + "/chest-cta/ct.nii.gz";
  const Volume ct = read_volume(path);
  Volume raw(ct.grid(), ScalarType::UInt16);
  for (int64_t n = 0; n < ct.grid().voxel_count(); ++n) raw.set_value(n, ct.value(n) + 1024);
  EXPECT_EQ(stored_hounsfield_offset(ct), 0.0);
  EXPECT_EQ(stored_hounsfield_offset(raw), 1024.0);
  const AirwaySegmentation ref = segment_airway(ct, {}, path), r = segment_airway(raw, {}, path);
  EXPECT_TRUE(r.hounsfield);
  EXPECT_EQ(r.hounsfield_offset, 1024.0);
  EXPECT_EQ(r.threshold, ref.threshold + 1024);
  ASSERT_TRUE(r.tree.carina && ref.tree.carina);
  EXPECT_LT(distance(*r.tree.carina, *ref.tree.carina), 0.5);
  EXPECT_LT(distance(r.tree.trachea_top, ref.tree.trachea_top), 0.5);
  EXPECT_NEAR(static_cast<double>(r.voxels), static_cast<double>(ref.voxels), 0.005 * static_cast<double>(ref.voxels));
}

// lidc-chest is display-windowed: air, lung and fat are all 0. Its trachea shows as a ring of tissue in the top
// five slices (about voxel 116, 150; k = 0 is the top) and then runs into mediastinal fat of the same value.
TEST(AirwayLidc, TheTracheaIsFoundOnAWindowedScan) {
  const std::string path = std::string(VE_TESTDATA_DIR) + "/lidc-chest/ct.nrrd";
  const AirwaySegmentation r = segment_airway(read_volume(path), {}, path);
  EXPECT_FALSE(r.hounsfield);
  EXPECT_EQ(r.hounsfield_offset, 0.0);
  EXPECT_LT(std::hypot(r.tree.trachea_top[0] - 116 * 1.40625, r.tree.trachea_top[1] + 150 * 1.40625), 8.0);
  EXPECT_GT(r.tree.trachea_top[2], -10.0);
  EXPECT_GT(r.voxels, 500);
}

// The same scan stored with its axes in another order and flipped: the same landmarks in world coordinates.
Volume reoriented(const Volume& in, std::array<int, 3> axis_of, std::array<bool, 3> flip) {
  const Grid& a = in.grid();
  Grid b;
  for (int n = 0; n < 3; ++n) {
    const int o = axis_of[static_cast<std::size_t>(n)];  // new axis n is old axis o
    b.size[static_cast<std::size_t>(n)] = a.size[static_cast<std::size_t>(o)];
    b.spacing[static_cast<std::size_t>(n)] = a.spacing[static_cast<std::size_t>(o)];
    for (int r = 0; r < 3; ++r)
      b.direction[static_cast<std::size_t>(3 * r + n)] =
          (flip[static_cast<std::size_t>(n)] ? -1 : 1) * a.direction[static_cast<std::size_t>(3 * r + o)];
  }
  Vec3 first{0, 0, 0};
  for (int n = 0; n < 3; ++n)
    if (flip[static_cast<std::size_t>(n)])
      first[static_cast<std::size_t>(axis_of[static_cast<std::size_t>(n)])] = static_cast<double>(b.size[static_cast<std::size_t>(n)] - 1);
  b.origin = a.index_to_world(first);
  Volume out(b, in.type());
  for (int64_t k = 0; k < b.size[2]; ++k)
    for (int64_t j = 0; j < b.size[1]; ++j)
      for (int64_t i = 0; i < b.size[0]; ++i) {
        const int64_t nijk[3] = {i, j, k};
        int64_t oijk[3];
        for (int n = 0; n < 3; ++n) {
          const int64_t x = flip[static_cast<std::size_t>(n)] ? b.size[static_cast<std::size_t>(n)] - 1 - nijk[n] : nijk[n];
          oijk[axis_of[static_cast<std::size_t>(n)]] = x;
        }
        out.set_value(b.linear_index(i, j, k), in.value(oijk[0], oijk[1], oijk[2]));
      }
  return out;
}

TEST(AirwayChestCta, OtherAxisOrdersAndFlipsGiveTheSameLandmarks) {
  const std::string path = std::string(VE_TESTDATA_DIR) + "/chest-cta/ct.nii.gz";
  const Volume ct = read_volume(path);
  const AirwaySegmentation ref = segment_airway(ct, {}, path);
  ASSERT_TRUE(ref.tree.carina);
  const std::array<std::array<int, 3>, 3> orders = {{{0, 1, 2}, {2, 0, 1}, {1, 2, 0}}};
  const std::array<std::array<bool, 3>, 3> flips = {{{true, false, true}, {false, true, false}, {true, true, true}}};
  for (std::size_t t = 0; t < orders.size(); ++t) {
    const Volume v = reoriented(ct, orders[t], flips[t]);
    const AirwaySegmentation r = segment_airway(v, {}, path);
    ASSERT_TRUE(r.tree.carina) << t;
    EXPECT_LT(distance(*r.tree.carina, *ref.tree.carina), 1.0) << t;
    EXPECT_LT(distance(r.tree.trachea_top, ref.tree.trachea_top), 1.0) << t;
    EXPECT_LT(distance(*r.tree.left_main_bronchus, *ref.tree.left_main_bronchus), 1.0) << t;
    EXPECT_EQ(r.voxels, ref.voxels) << t;
  }
}

}  // namespace
}  // namespace ve
