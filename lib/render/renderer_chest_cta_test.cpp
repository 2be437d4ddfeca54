// The renderer on the bundled chest CT angiography: cell casting against conventional and the double-precision
// reference along the trachea path, EST with recovery, and the semi-transparent wall over an opaque object.
#include "render/renderer.h"

#include <gtest/gtest.h>

#include <csignal>
#include <cmath>
#include <cstdlib>
#include <random>

#include "core/interrupt.h"
#include "core/phantom.h"
#include "io/scene_data.h"
#include "io/volume_io.h"

#include "render/render_testing.h"

namespace ve {
namespace {

using testing::Agreement;
using testing::compare;
using testing::expect_cell_equals_conventional;
using testing::render;
using testing::expect_no_nan;
using testing::one_surface;

class ChestCta : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    scan_ = new Volume(load_scan(std::string(VE_TESTDATA_DIR) + "/chest-cta/ct.nii.gz"));
    labels_ = new Volume(load_labels(std::string(VE_TESTDATA_DIR) + "/chest-cta/ref-aorta.nii.gz", scan_->grid()));
    octree_ = new Octree(Octree::build(*scan_, labels_, {}, 4));
    path_ = new std::vector<CameraFrame>(
        read_camera_path(std::string(VE_TESTDATA_DIR) + "/chest-cta/trachea-path.json", scan_->grid()));
  }
  static void TearDownTestSuite() {
    delete scan_;
    delete labels_;
    delete octree_;
    delete path_;
  }
  static Volume* scan_;
  static Volume* labels_;
  static Octree* octree_;
  static std::vector<CameraFrame>* path_;
};
Volume* ChestCta::scan_ = nullptr;
Volume* ChestCta::labels_ = nullptr;
Octree* ChestCta::octree_ = nullptr;
std::vector<CameraFrame>* ChestCta::path_ = nullptr;

TEST_F(ChestCta, CellEqualsConventionalAndAgreesWithReferenceAlongTheTracheaPath) {
  Scene s = one_surface(-500);
  int64_t agree = 0, total = 0;
  for (std::size_t f = 0; f < path_->size(); f += 3) {
    const auto cell = render(*scan_, labels_, *octree_, s, (*path_)[f], Method::Cell, Intersection::Exact, 128);
    const auto conv = render(*scan_, labels_, *octree_, s, (*path_)[f], Method::Conventional, Intersection::Exact, 128);
    const auto ref = render(*scan_, labels_, *octree_, s, (*path_)[f], Method::Reference, Intersection::Exact, 128);
    const Agreement a = compare(cell, conv, 1e-4, 1);
    EXPECT_EQ(a.depth_mismatch, 0) << "frame " << f << ": max depth difference " << a.max_depth_diff << " mm";
    EXPECT_EQ(a.id_mismatch, 0) << "frame " << f;
    for (std::size_t i = 0; i < cell.depth.size(); ++i) {
      ++total;
      const bool fa = std::isfinite(cell.depth[i]), fb = std::isfinite(ref.depth[i]);
      if (cell.ids[i] == ref.ids[i] && fa == fb && (!fa || std::abs(cell.depth[i] - ref.depth[i]) < 0.01)) ++agree;
    }
  }
  const double share = double(agree) / double(total);
  std::printf("cell vs reference: %.4f%% of %lld pixels agree (depth within 0.01 mm)\n", 100 * share,
              static_cast<long long>(total));
  EXPECT_GE(share, 0.999);
}

// EST (section 5.2) with hole recovery against EST off, for every footprint setting: fewer local rays, and the
// images agree but for the rare hole that touches no hit of its macro-cell (lib/render/README.md, "Early scan line termination").
TEST_F(ChestCta, EarlyScanLineTerminationWithRecoveryKeepsTheImage) {
  const Scene s = one_surface(-500);
  for (int subcells : {1, 2, 4}) {
    int64_t total = 0, wrong_recovered = 0, wrong_unrecovered = 0, holes_filled = 0;
    double rays_off = 0, rays_est = 0;
    int frames = 0;
    for (std::size_t f = 0; f < path_->size(); f += 3, ++frames) {
      RenderOptions o;
      o.footprint_subcells = subcells;
      FrameStats st_off, st_est, st_bare;
      const auto off = render(*scan_, labels_, *octree_, s, (*path_)[f], Method::Cell, Intersection::Exact, 128, &st_off, o);
      o.est = true;
      o.hole_fill = true;
      const auto est = render(*scan_, labels_, *octree_, s, (*path_)[f], Method::Cell, Intersection::Exact, 128, &st_est, o);
      o.hole_fill = false;
      const auto bare = render(*scan_, labels_, *octree_, s, (*path_)[f], Method::Cell, Intersection::Exact, 128, &st_bare, o);
      const Agreement a = compare(est, off, 1e-4, 1), b = compare(bare, off, 1e-4, 1);
      total += a.pixels;
      wrong_recovered += std::max(a.depth_mismatch, a.id_mismatch);
      wrong_unrecovered += std::max(b.depth_mismatch, b.id_mismatch);
      holes_filled += st_est.holes_filled;
      rays_off += st_off.local_rays_per_pixel;
      rays_est += st_est.local_rays_per_pixel;
      EXPECT_GE(st_est.holes_detected, st_est.holes_filled);
      EXPECT_EQ(st_bare.holes_detected, 0);
    }
    rays_off /= frames;
    rays_est /= frames;
    std::printf("footprint %d: local rays per pixel %.3f -> %.3f with EST; wrong pixels %lld without recovery, %lld with "
                "(%lld holes filled) of %lld\n",
                subcells, rays_off, rays_est, static_cast<long long>(wrong_unrecovered),
                static_cast<long long>(wrong_recovered), static_cast<long long>(holes_filled),
                static_cast<long long>(total));
    EXPECT_LT(rays_est, rays_off) << "footprint " << subcells;
    EXPECT_LE(wrong_recovered, wrong_unrecovered) << "footprint " << subcells;
    EXPECT_LE(wrong_recovered * 100000, total) << "footprint " << subcells;
  }
}

TEST_F(ChestCta, TransparentWallOverAnOpaqueObject) {
  Scene s;
  Surface wall;
  wall.threshold = -500;
  wall.opacity = 0.35f;
  wall.color = {1.0f, 0.85f, 0.75f};
  Surface aorta;
  aorta.object = 1;
  aorta.threshold = 150;
  aorta.color = {0.85f, 0.1f, 0.1f};
  s.surfaces = {wall, aorta};
  for (std::size_t f = 0; f < path_->size(); f += 6)
    expect_cell_equals_conventional(*scan_, labels_, *octree_, s, (*path_)[f], 96, "wall over aorta");
}

}  // namespace
}  // namespace ve
