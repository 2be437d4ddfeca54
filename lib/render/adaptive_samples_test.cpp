// Adaptive anti-aliasing (--samples adaptive, issue 40) against its reference, the full --samples 4 frame, on a
// phantom with thin vessels: sub-voxel tubes behind a semi-transparent airway wall, and the same vessels alone on the
// background, where the centre rays meet them only in pieces.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "core/phantom.h"
#include "render/adaptive_samples.h"
#include "render/render_testing.h"
#include "render/renderer.h"

namespace ve {
namespace {

using testing::one_surface;

// Issue 40's done-when: this share of the pixels within 2/255 of the full samples, and none more than 16/255 off.
constexpr double kWithinShare = 0.999;
constexpr int kNearLevels = 2, kWorstLevels = 16;
constexpr int kSize = 96;

struct Vessel {
  Vec3 through, direction;  // direction: unit
  double radius_mm;
};

class ThinVessels : public ::testing::Test {
 protected:
  void SetUp() override {
    Grid g;
    g.size = {96, 96, 96};
    g.spacing = {0.4, 0.4, 0.4};
    const AnalyticPhantom tube = airway_phantom({{{12, 12, -5}, {12, 12, 45}}}, 3.0, 2.5, 2.0);
    // Vessels 0.2 to 0.6 mm across on 0.4 mm voxels, outside the wall (5.5 mm from the axis) and across the view, about
    // 20 mm from the eye, where a pixel is 0.15 mm wide: their trilinear surfaces break into slivers a pixel or two
    // wide, and pieces the centre rays miss.
    auto unit = [](Vec3 v) {
      const double n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
      return Vec3{v[0] / n, v[1] / n, v[2] / n};
    };
    const std::vector<Vessel> vessels{{{19, 12, 20}, unit({0, 1, 0.3}), 0.12},
                                      {{20, 10, 17}, unit({0.2, 0.5, 1}), 0.2},
                                      {{21, 12, 22}, unit({0, 1, -1}), 0.1},
                                      {{18.5, 15, 25}, unit({0.1, 1, 0.6}), 0.3}};
    AnalyticPhantom both;
    both.value = [tube, vessels](const Vec3& p) {
      double v = tube.value(p);
      for (const Vessel& s : vessels) {
        const Vec3 d{p[0] - s.through[0], p[1] - s.through[1], p[2] - s.through[2]};
        const double along = d[0] * s.direction[0] + d[1] * s.direction[1] + d[2] * s.direction[2];
        const Vec3 off{d[0] - along * s.direction[0], d[1] - along * s.direction[1], d[2] - along * s.direction[2]};
        const double r = std::sqrt(off[0] * off[0] + off[1] * off[1] + off[2] * off[2]);
        v = std::max(v, std::clamp(150.0 + 400.0 * (s.radius_mm - r), -1000.0, 1000.0));
      }
      return v;
    };
    v_ = sample_phantom(both, g, ScalarType::Int16);
    t_ = Octree::build(v_, nullptr, {}, 4);
    camera_.eye = {12, 12, 3};
    camera_.look_at = {19.5, 12, 20};
    camera_.up = {0, 0, 1};
    camera_.fov_deg = 40;
  }

  // Renders one ray a pixel, the full 4 samples and adaptive samples, and checks the adaptive frame against the full
  // one; returns the worst error of the one-ray frame against the full samples, to show the scene has what they fix.
  int check_against_full_samples(const Scene& scene, const char* what) {
    const testing::SampleFrames frames = testing::render_sample_frames(v_, nullptr, t_, scene, camera_, kSize);
    const FrameImages &c = frames.one, &f = frames.full, &a = frames.adaptive;
    const FrameStats& sa = frames.adaptive_stats;
    EXPECT_EQ(a.depth, c.depth) << what;
    EXPECT_EQ(a.ids, c.ids) << what;
    EXPECT_EQ(a.behind_wall, c.behind_wall) << what;
    auto worst_channel = [](const FrameImages& x, const FrameImages& y, std::size_t i) {
      int d = 0;
      for (std::size_t k = 0; k < 3; ++k) d = std::max(d, std::abs(int(x.rgb[3 * i + k]) - int(y.rgb[3 * i + k])));
      return d;
    };
    int near = 0, worst = 0, worst_one_ray = 0;
    for (std::size_t i = 0; i < c.depth.size(); ++i) {
      const int d = worst_channel(a, f, i);
      near += d <= kNearLevels;
      worst = std::max(worst, d);
      worst_one_ray = std::max(worst_one_ray, worst_channel(c, f, i));
    }
    const int pixels = kSize * kSize;
    std::printf("%s: %lld of %d pixels sampled; against 4 samples %.3f %% within %d/255, worst %d/255 (one ray a "
                "pixel: worst %d/255)\n",
                what, static_cast<long long>(sa.sampled_pixels), pixels, 100.0 * near / pixels, kNearLevels, worst,
                worst_one_ray);
    EXPECT_GE(near, static_cast<int>(std::ceil(kWithinShare * pixels))) << what;
    EXPECT_LE(worst, kWorstLevels) << what;
    EXPECT_LT(sa.sampled_pixels, pixels / 4) << what << ": the samples go to a minority of the pixels";
    return worst_one_ray;
  }

  Volume v_;
  Octree t_;
  CameraFrame camera_;
};

TEST_F(ThinVessels, AdaptiveSamplesMatchTheFullSamplesBehindTheWall) {
  Scene scene = one_surface(-500, 0, 0.5f);
  scene.surfaces.push_back(one_surface(150).surfaces[0]);
  scene.surfaces[1].color = {0.9f, 0.2f, 0.2f};
  EXPECT_GT(check_against_full_samples(scene, "vessels behind the wall"), kWorstLevels);
}

TEST_F(ThinVessels, AdaptiveSamplesMatchTheFullSamplesOnTheBackground) {
  Scene scene = one_surface(150);
  scene.surfaces[0].color = {0.9f, 0.2f, 0.2f};
  EXPECT_GT(check_against_full_samples(scene, "vessels alone"), kWorstLevels);
}

}  // namespace
}  // namespace ve
