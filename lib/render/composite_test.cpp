// The composite view on analytic phantoms: view-dependent opacity against its formula on a sphere, depth cueing
// against its formula, the distance behind the wall against the analytic one on a tube with a sphere outside it
// (and the tint by it), and the samples of --samples against single-ray frames through the same sub-pixel points.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <random>

#include "core/phantom.h"
#include "render/render_testing.h"
#include "render/adaptive_samples.h"
#include "render/renderer.h"

namespace ve {
namespace {

using testing::compare;
using testing::cube_grid;
using testing::one_surface;
using testing::render;

double dot3(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
Vec3 minus(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }

// Front root of the ray e + t d (unit d) against the sphere, or NaN; `miss` is the ray's distance from the centre.
double sphere_entry(const Vec3& e, const Vec3& d, const Vec3& centre, double radius, double& miss) {
  const Vec3 oc = minus(e, centre);
  const double b = dot3(oc, d);
  const double miss2 = std::max(0.0, dot3(oc, oc) - b * b);
  miss = std::sqrt(miss2);
  if (miss2 > radius * radius) return std::numeric_limits<double>::quiet_NaN();
  return -b - std::sqrt(radius * radius - miss2);
}

double view_opacity(const ViewOpacity& v, double ndl) {
  return v.facing + (v.edge - v.facing) * std::pow(1.0 - ndl, v.exponent);
}

uint8_t channel(const FrameImages& img, std::size_t i, int c) { return img.rgb[3 * i + static_cast<std::size_t>(c)]; }

class SphereScene : public ::testing::Test {
 protected:
  void SetUp() override {
    g_ = cube_grid(48, 0.5);
    centre_ = {11.75, 11.75, 11.75};
    v_ = sample_phantom(sphere_phantom(centre_, radius_, 100.0, 1000.0), g_, ScalarType::Int16);
    t_ = Octree::build(v_, nullptr, {}, 4);
    camera_.eye = {11.75, -14, 15};
    camera_.look_at = centre_;
    camera_.up = {0, 0, 1};
    camera_.fov_deg = 50;
  }
  Grid g_;
  Vec3 centre_;
  double radius_ = 9.0;
  Volume v_;
  Octree t_;
  CameraFrame camera_;
  static constexpr int kSize = 128;
};

// Over a black and a white background the colours differ by (1 - opacity) * 255 exactly, whatever the shading: so
// each pixel's opacity is read off two renders and compared with the formula at the analytic angle between the
// sphere's normal and the ray.
TEST_F(SphereScene, ViewDependentOpacityMatchesItsFormulaPixelByPixel) {
  const ViewOpacity vo{0.15f, 0.85f, 2.0f};
  Scene s = one_surface(0);
  s.surfaces[0].view_opacity = vo;
  RenderOptions o;
  o.depth_any = true;  // the depth of the semi-transparent crossing, for the analytic normal
  const auto black = render(v_, nullptr, t_, s, camera_, Method::Cell, Intersection::Exact, kSize, nullptr, o);
  s.background = {1, 1, 1};
  const auto white = render(v_, nullptr, t_, s, camera_, Method::Cell, Intersection::Exact, kSize, nullptr, o);
  const PixelCamera cam = make_pixel_camera(camera_, kSize, kSize);
  constexpr int kBins = 10;
  double sum[kBins] = {}, expected_sum[kBins] = {};
  int count[kBins] = {}, checked = 0;
  double worst = 0;
  for (int y = 0; y < kSize; ++y)
    for (int x = 0; x < kSize; ++x) {
      const std::size_t i = static_cast<std::size_t>(y * kSize + x);
      const Vec3 d = cam.direction(x, y);
      double miss = 0;
      const double t = sphere_entry(camera_.eye, d, centre_, radius_, miss);
      // Rays within 0.3 mm of the silhouette may go either way: sampling rounds the rim.
      if (!(miss < radius_ - 0.3)) continue;
      ASSERT_TRUE(std::isfinite(black.depth[i])) << x << ", " << y;
      EXPECT_NEAR(black.depth[i], t, 0.05) << x << ", " << y;
      Vec3 n = minus({camera_.eye[0] + t * d[0], camera_.eye[1] + t * d[1], camera_.eye[2] + t * d[2]}, centre_);
      const double ndl = std::abs(dot3(n, d)) / radius_;
      double opacity = 0;
      for (int c = 0; c < 3; ++c) opacity += 1.0 - (channel(white, i, c) - channel(black, i, c)) / 255.0;
      opacity /= 3;
      const double want = view_opacity(vo, ndl);
      worst = std::max(worst, std::abs(opacity - want));
      // 8-bit colours give the opacity to 1/255; the sampled sphere's gradient tilts the normal by a fraction of a
      // degree, which moves the formula most at grazing angles (its slope there is (edge - facing) * exponent).
      EXPECT_NEAR(opacity, want, 0.006 + 0.03 * (1 - ndl)) << "pixel " << x << ", " << y << " at |n.v| " << ndl;
      const int bin = std::min(kBins - 1, static_cast<int>(std::acos(std::min(1.0, ndl)) / (std::numbers::pi / 2) * kBins));
      sum[bin] += opacity;
      expected_sum[bin] += want;
      ++count[bin];
      ++checked;
    }
  EXPECT_GT(checked, kSize * kSize / 4);
  std::printf("view-dependent opacity (facing %.2f, edge %.2f, exponent %.0f) over %d pixels, worst %.4f off:\n",
              vo.facing, vo.edge, vo.exponent, checked, worst);
  for (int b = 0; b < kBins; ++b)
    if (count[b])
      std::printf("  angle %2d-%2d deg: %5d pixels, opacity %.4f, formula %.4f\n", b * 9, b * 9 + 9, count[b],
                  sum[b] / count[b], expected_sum[b] / count[b]);
}

// A plain number keeps its meaning: a view-dependent opacity with facing == edge renders the same frame.
TEST_F(SphereScene, AConstantViewDependentOpacityIsThePlainOne) {
  Scene plain = one_surface(0, 0, 0.35f);
  Scene view = plain;
  view.surfaces[0].view_opacity = ViewOpacity{0.35f, 0.35f, 3.0f};
  const auto a = render(v_, nullptr, t_, plain, camera_, Method::Cell, Intersection::Exact, kSize);
  const auto b = render(v_, nullptr, t_, view, camera_, Method::Cell, Intersection::Exact, kSize);
  EXPECT_EQ(a.rgb, b.rgb);
  EXPECT_EQ(a.ids, b.ids);
}

// c (1 - f) + background f with f = clamp((t - near) / (far - near), 0, 1), t the depth in mm: against the frame
// without the cue, pixel by pixel, within a level of 8-bit rounding (each frame rounds once).
TEST_F(SphereScene, DepthCueingMatchesItsFormula) {
  Scene s = one_surface(0);
  s.background = {0.2f, 0.4f, 0.6f};
  const auto plain = render(v_, nullptr, t_, s, camera_, Method::Cell, Intersection::Exact, kSize);
  const DepthCue cue{20.0f, 27.0f};
  s.depth_cue = cue;
  const auto cued = render(v_, nullptr, t_, s, camera_, Method::Cell, Intersection::Exact, kSize);
  EXPECT_EQ(plain.depth, cued.depth);
  int checked = 0, faded = 0, worst = 0;
  for (std::size_t i = 0; i < plain.depth.size(); ++i) {
    const double t = plain.depth[i];
    if (!std::isfinite(t)) {
      for (int c = 0; c < 3; ++c) EXPECT_EQ(channel(cued, i, c), channel(plain, i, c));
      continue;
    }
    const double f = std::clamp((t - cue.near_mm) / (cue.far_mm - cue.near_mm), 0.0, 1.0);
    for (int c = 0; c < 3; ++c) {
      const double want = channel(plain, i, c) * (1 - f) + 255.0 * s.background[static_cast<std::size_t>(c)] * f;
      const int off = static_cast<int>(std::lround(std::abs(channel(cued, i, c) - want)));
      worst = std::max(worst, off);
      EXPECT_LE(std::abs(channel(cued, i, c) - want), 1.0) << "pixel " << i << " at " << t << " mm";
    }
    ++checked;
    if (f > 0 && f < 1) ++faded;
  }
  EXPECT_GT(checked, kSize * kSize / 4);
  EXPECT_GT(faded, checked / 4) << "the cue's range misses the sphere";
  std::printf("depth cue: %d pixels, %d within the fade, at most %d level off the formula\n", checked, faded, worst);
}

// A straight tube (the wall, semi-transparent) with a sphere outside it: the sphere's field is added so that its
// 150 iso-surface is the sphere and the tube's -500 surface stays the lumen's cylinder.
class TubeAndSphere : public ::testing::Test {
 protected:
  void SetUp() override {
    Grid g;
    g.size = {96, 96, 96};
    g.spacing = {0.4, 0.4, 0.4};
    g_ = g;
    axis_from_ = {12, 12, -5};
    axis_to_ = {12, 12, 45};
    const AnalyticPhantom tube = airway_phantom({{axis_from_, axis_to_}}, lumen_, 2.5, 2.0);
    // The sphere's surface 5 mm outside the lumen's: its field, 200 a mm, stays below the tube's ramp inside the
    // lumen, so the -500 surface is the tube's own. On 0.4 mm voxels the trilinear interpolants of the sphere and
    // the cylinder lie within h^2 / 8 (2 / 5 + 1 / 6) mm = 0.011 mm of the true surfaces.
    sphere_centre_ = {12 + lumen_ + 5 + sphere_radius_, 12, 20};
    const Vec3 sc = sphere_centre_;
    const double r = sphere_radius_;
    AnalyticPhantom both;
    both.value = [tube, sc, r](const Vec3& p) {
      const double d = std::sqrt(dot3(minus(p, sc), minus(p, sc)));
      return std::max(tube.value(p), std::clamp(150.0 + 200.0 * (r - d), -1000.0, 1000.0));
    };
    v_ = sample_phantom(both, g_, ScalarType::Int16);
    t_ = Octree::build(v_, nullptr, {}, 4);
    camera_.eye = {12, 12, 8};
    camera_.look_at = sphere_centre_;
    camera_.up = {0, 0, 1};
    camera_.fov_deg = 40;
    scene_ = one_surface(-500, 0, 0.5f);
    scene_.surfaces.push_back(one_surface(150).surfaces[0]);
    scene_.surfaces[1].color = {0.9f, 0.9f, 0.2f};
  }
  // The analytic distance behind the wall along pixel (x, y)'s ray through (x + dx, y + dy), or NaN where the ray
  // passes within `margin` of the sphere's silhouette, and +inf where it misses the sphere by more.
  double analytic_behind(const PixelCamera& cam, double x, double y, double margin) const {
    const Vec3 d = cam.direction(x, y);
    double miss = 0;
    const double ts = sphere_entry(camera_.eye, d, sphere_centre_, sphere_radius_, miss);
    if (miss > sphere_radius_ + margin) return std::numeric_limits<double>::infinity();
    if (!(miss < sphere_radius_ - margin)) return std::numeric_limits<double>::quiet_NaN();
    // The ray leaves the lumen's cylinder (axis along z through (12, 12)) at |(e + t d) - axis|_xy = lumen.
    const double ex = camera_.eye[0] - 12, ey = camera_.eye[1] - 12;
    const double a = d[0] * d[0] + d[1] * d[1], b = ex * d[0] + ey * d[1], c = ex * ex + ey * ey - lumen_ * lumen_;
    const double tw = (-b + std::sqrt(b * b - a * c)) / a;
    return ts - tw;
  }
  Grid g_;
  Vec3 axis_from_, axis_to_, sphere_centre_;
  double lumen_ = 6.0, sphere_radius_ = 5.0;
  Volume v_;
  Octree t_;
  CameraFrame camera_;
  Scene scene_;
  static constexpr int kSize = 96;
};

TEST_F(TubeAndSphere, BehindWallDistanceMatchesTheAnalyticOne) {
  for (const Method m : {Method::Cell, Method::Conventional}) {
    FrameStats st;
    const auto img = render(v_, nullptr, t_, scene_, camera_, m, Intersection::Exact, kSize, &st);
    const PixelCamera cam = make_pixel_camera(camera_, kSize, kSize);
    int checked = 0, behind = 0;
    double worst = 0, nearest = std::numeric_limits<double>::infinity();
    for (int y = 0; y < kSize; ++y)
      for (int x = 0; x < kSize; ++x) {
        const std::size_t i = static_cast<std::size_t>(y * kSize + x);
        const float got = img.behind_wall[i];
        if (std::isfinite(got)) {
          ++behind;
          nearest = std::min(nearest, double(got));
        }
        const double want = analytic_behind(cam, x, y, 0.3);
        if (std::isnan(want)) continue;
        ++checked;
        if (!std::isfinite(want)) {
          EXPECT_FALSE(std::isfinite(got)) << "pixel " << x << ", " << y << " misses the sphere";
          continue;
        }
        ASSERT_TRUE(std::isfinite(got)) << "pixel " << x << ", " << y << " should see the sphere behind the wall";
        worst = std::max(worst, std::abs(got - want));
        EXPECT_NEAR(got, want, 0.05) << "pixel " << x << ", " << y;
      }
    EXPECT_GT(checked, kSize * kSize / 2);
    EXPECT_GT(behind, 200) << "the sphere covers too little of the frame";
    // The stats name the nearest pixel, its distance and the sphere's surface.
    EXPECT_EQ(st.behind_wall_pixels, behind);
    ASSERT_EQ(st.nearest_behind_wall_surface, 1);
    EXPECT_EQ(st.nearest_behind_wall_mm, nearest);
    ASSERT_GE(st.nearest_behind_wall_x, 0);
    EXPECT_EQ(img.behind_wall[static_cast<std::size_t>(st.nearest_behind_wall_y * kSize + st.nearest_behind_wall_x)],
              st.nearest_behind_wall_mm);
    std::printf("%s: behind-wall distance on %d pixels, at most %.4f mm off the analytic one; nearest %.3f mm at "
                "(%d, %d)\n",
                m == Method::Cell ? "cell" : "conventional", checked, worst, st.nearest_behind_wall_mm,
                st.nearest_behind_wall_x, st.nearest_behind_wall_y);
  }
}

// Nothing is behind a wall the ray never crosses: the sphere alone, opaque, seen from outside the tube. (With the
// -500 surface in the scene the sphere's own field would cross -500 around it and make a wall of its own.)
TEST_F(TubeAndSphere, NoWallNoDistance) {
  CameraFrame c;
  c.eye = {sphere_centre_[0] + 12, 12, 20};
  c.look_at = sphere_centre_;
  c.up = {0, 0, 1};
  c.fov_deg = 30;
  FrameStats st;
  const auto img = render(v_, nullptr, t_, one_surface(150), c, Method::Cell, Intersection::Exact, 64, &st);
  for (float d : img.behind_wall) EXPECT_FALSE(std::isfinite(d));
  EXPECT_EQ(st.behind_wall_pixels, 0);
  EXPECT_EQ(st.nearest_behind_wall_surface, -1);
  EXPECT_GT(st.surface_pixels[0], 100) << "the sphere is not in view";
}

// The tint's fade, read off the colours: with a black wall at opacity 0.5, a black sphere tinted white and light that
// is all ambient (a surface's colour is its base colour), a sphere pixel is 0.5 * w * 255 for the tint's weight w.
TEST_F(TubeAndSphere, BehindWallTintFadesAsItsFormula) {
  Scene s = scene_;
  s.surfaces[0].color = {0, 0, 0};
  s.surfaces[1].color = {0, 0, 0};
  s.light = {1.0f, 0.0f, 0.0f, 24.0f};
  const auto plain = render(v_, nullptr, t_, s, camera_, Method::Cell, Intersection::Exact, kSize);
  double lo = 1e9, hi = 0;
  for (float d : plain.behind_wall)
    if (std::isfinite(d)) lo = std::min(lo, double(d)), hi = std::max(hi, double(d));
  ASSERT_LT(lo, hi);
  const BehindWallTint tint{{1, 1, 1}, static_cast<float>(lo + 0.25 * (hi - lo)), static_cast<float>(lo + 0.75 * (hi - lo))};
  s.behind_wall_tint = tint;
  const auto tinted = render(v_, nullptr, t_, s, camera_, Method::Cell, Intersection::Exact, kSize);
  EXPECT_EQ(plain.behind_wall, tinted.behind_wall);
  int full = 0, fading = 0, none = 0;
  for (std::size_t i = 0; i < tinted.behind_wall.size(); ++i) {
    const double d = tinted.behind_wall[i];
    const double w = std::isfinite(d) ? std::clamp((tint.far_mm - d) / (tint.far_mm - tint.near_mm), 0.0, 1.0) : 0.0;
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(channel(tinted, i, c), 0.5 * w * 255, 0.51) << "pixel " << i << " at " << d;
    if (!std::isfinite(d)) continue;
    (w == 1 ? full : w == 0 ? none : fading) += 1;
  }
  EXPECT_GT(full, 20);
  EXPECT_GT(fading, 20);
  EXPECT_GT(none, 20);
  // A tint with every distance under near_mm is the object drawn in the tint's colour.
  Scene all = scene_;
  all.behind_wall_tint = BehindWallTint{{1, 0, 0}, 100.0f, 200.0f};
  Scene red = scene_;
  red.surfaces[1].color = {1, 0, 0};
  const auto a = render(v_, nullptr, t_, all, camera_, Method::Cell, Intersection::Exact, kSize);
  const auto b = render(v_, nullptr, t_, red, camera_, Method::Cell, Intersection::Exact, kSize);
  EXPECT_EQ(a.rgb, b.rgb);
}

// --samples N: the colour is the rounded average of the N single-ray frames through the pattern's points; depth,
// ids, the behind-wall distance and the rays map are the centre ray's frame, and the stats count every pass.
TEST_F(TubeAndSphere, SamplesAverageTheSingleRayFramesAtTheirOffsets) {
  for (const int n : {4, 9}) {
    RenderOptions o;
    FrameStats centre_stats;
    const auto centre = render(v_, nullptr, t_, scene_, camera_, Method::Cell, Intersection::Exact, kSize, &centre_stats, o);
    std::vector<unsigned> sum(centre.rgb.size(), 0);
    int64_t local_rays = centre_stats.local_rays;
    const auto pattern = sample_pattern(n);
    ASSERT_EQ(pattern.size(), static_cast<std::size_t>(n));
    bool has_centre = false;
    for (const auto& offset : pattern) {
      RenderOptions one = o;
      one.pixel_offset = offset;
      FrameStats st;
      const auto img = render(v_, nullptr, t_, scene_, camera_, Method::Cell, Intersection::Exact, kSize, &st, one);
      for (std::size_t i = 0; i < sum.size(); ++i) sum[i] += img.rgb[i];
      if (offset[0] == 0 && offset[1] == 0)
        has_centre = true;
      else
        local_rays += st.local_rays;
    }
    o.samples = n;
    FrameStats st;
    const auto many = render(v_, nullptr, t_, scene_, camera_, Method::Cell, Intersection::Exact, kSize, &st, o);
    int differ = 0;
    for (std::size_t i = 0; i < sum.size(); ++i) {
      EXPECT_EQ(many.rgb[i], (sum[i] + static_cast<unsigned>(n) / 2) / static_cast<unsigned>(n)) << "value " << i;
      differ += many.rgb[i] != centre.rgb[i];
    }
    EXPECT_GT(differ, 100) << "the samples changed no edge";
    EXPECT_EQ(many.depth, centre.depth);
    EXPECT_EQ(many.ids, centre.ids);
    EXPECT_EQ(many.behind_wall, centre.behind_wall);
    EXPECT_EQ(many.rays, centre.rays);
    EXPECT_EQ(st.samples, n);
    EXPECT_EQ(st.passes, n + (has_centre ? 0 : 1));
    EXPECT_EQ(st.pixel_rays, int64_t{kSize} * kSize * st.passes);
    EXPECT_EQ(st.local_rays, local_rays);
    EXPECT_EQ(st.pixels_hit, centre_stats.pixels_hit);
    EXPECT_EQ(st.nearest_behind_wall_mm, centre_stats.nearest_behind_wall_mm);
    std::printf("%d samples: %d passes, %d of %zu colour values differ from the centre ray's\n", n, st.passes, differ,
                sum.size());
  }
}

// A sub-pixel offset moves the rays and the raster together: cell casting (its frustum culling, raster, footprint
// and packets all work in the moved screen) equals conventional casting through the same points, and the behind-wall
// distance is still the analytic one along the moved rays.
TEST_F(TubeAndSphere, OffsetRaysAgreeWithConventionalAndTheAnalyticDistance) {
  std::vector<std::array<double, 2>> offsets = sample_pattern(16);
  offsets.push_back({0.5, -0.5});
  offsets.push_back({-0.5, 0.5});
  const PixelCamera cam = make_pixel_camera(camera_, kSize, kSize);
  for (const auto& offset : offsets) {
    RenderOptions o;
    o.pixel_offset = offset;
    const auto cell = render(v_, nullptr, t_, scene_, camera_, Method::Cell, Intersection::Exact, kSize, nullptr, o);
    const auto conv = render(v_, nullptr, t_, scene_, camera_, Method::Conventional, Intersection::Exact, kSize, nullptr, o);
    const auto a = compare(cell, conv, 1e-4, 1);
    EXPECT_EQ(a.depth_mismatch, 0) << offset[0] << ", " << offset[1];
    EXPECT_EQ(a.id_mismatch, 0) << offset[0] << ", " << offset[1];
    EXPECT_EQ(a.color_mismatch, 0) << offset[0] << ", " << offset[1];
    for (int y = 0; y < kSize; ++y)
      for (int x = 0; x < kSize; ++x) {
        const double want = analytic_behind(cam, x + offset[0], y + offset[1], 0.3);
        if (std::isnan(want)) continue;
        const float got = cell.behind_wall[static_cast<std::size_t>(y * kSize + x)];
        if (std::isfinite(want))
          EXPECT_NEAR(got, want, 0.05) << x << ", " << y << " at offset " << offset[0] << ", " << offset[1];
        else
          EXPECT_FALSE(std::isfinite(got)) << x << ", " << y << " at offset " << offset[0] << ", " << offset[1];
      }
  }
}

TEST(SamplePattern, IsTheDocumentedOne) {
  EXPECT_EQ(sample_pattern(1), (std::vector<std::array<double, 2>>{{0, 0}}));
  EXPECT_EQ(sample_pattern(4),
            (std::vector<std::array<double, 2>>{{-0.125, -0.375}, {0.375, -0.125}, {-0.375, 0.125}, {0.125, 0.375}}));
  const auto nine = sample_pattern(9);
  ASSERT_EQ(nine.size(), 9u);
  EXPECT_EQ(nine[4], (std::array<double, 2>{0, 0}));
  EXPECT_NEAR(nine[0][0], -1.0 / 3, 1e-15);
  const auto sixteen = sample_pattern(16);
  ASSERT_EQ(sixteen.size(), 16u);
  EXPECT_EQ(sixteen[0], (std::array<double, 2>{-0.375, -0.375}));
  EXPECT_EQ(sixteen[15], (std::array<double, 2>{0.375, 0.375}));
  for (const int n : {1, 4, 9, 16}) {
    double mx = 0, my = 0;
    for (const auto& p : sample_pattern(n)) mx += p[0], my += p[1];
    EXPECT_NEAR(mx, 0, 1e-12) << n << " samples are not centred";
    EXPECT_NEAR(my, 0, 1e-12) << n << " samples are not centred";
  }
  for (const int n : {0, 2, 3, 8, 25}) EXPECT_THROW(sample_pattern(n), std::invalid_argument) << n;
}

}  // namespace
}  // namespace ve

namespace ve {
namespace {

// Pixels at least `margin` pixels from any pixel whose behind-wall state differs from their own: away from the soft
// edge the wall's opening puts around what lies behind it.
std::vector<char> away_from_edges(const FrameImages& img, int size, int margin) {
  std::vector<char> ok(img.behind_wall.size(), 1);
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      const bool behind = std::isfinite(img.behind_wall[static_cast<std::size_t>(y * size + x)]);
      for (int dy = -margin; dy <= margin; ++dy)
        for (int dx = -margin; dx <= margin; ++dx) {
          const int xx = std::clamp(x + dx, 0, size - 1), yy = std::clamp(y + dy, 0, size - 1);
          if (std::isfinite(img.behind_wall[static_cast<std::size_t>(yy * size + xx)]) != behind)
            ok[static_cast<std::size_t>(y * size + x)] = 0;
        }
    }
  return ok;
}

// The wall opens where an object lies within reach behind it (there the frame is the composite view's as before) and
// is the lit, opaque wall everywhere else (there the frame is the opaque wall's).
TEST_F(TubeAndSphere, TheWallOpensOnlyWhereAnObjectLiesWithinReachBehindIt) {
  const auto before = render(v_, nullptr, t_, scene_, camera_, Method::Cell, Intersection::Exact, kSize);
  Scene opening = scene_;
  opening.wall_opening = WallOpening{30.0f, 10.0f};  // the sphere lies 5 to 12 mm behind the wall: within reach
  const auto open = render(v_, nullptr, t_, opening, camera_, Method::Cell, Intersection::Exact, kSize);
  Scene wall = one_surface(-500);
  const auto opaque = render(v_, nullptr, t_, wall, camera_, Method::Cell, Intersection::Exact, kSize);
  EXPECT_EQ(open.behind_wall, before.behind_wall);
  const auto ok = away_from_edges(before, kSize, 2);
  int behind = 0, closed = 0;
  for (std::size_t i = 0; i < ok.size(); ++i) {
    if (!ok[i] || !std::isfinite(opaque.depth[i])) continue;
    const FrameImages& want = std::isfinite(before.behind_wall[i]) ? before : opaque;
    (std::isfinite(before.behind_wall[i]) ? behind : closed) += 1;
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(channel(open, i, c), channel(want, i, c), 1) << "pixel " << i;
  }
  EXPECT_GT(behind, 200);
  EXPECT_GT(closed, 1000);
  // Out of reach (1 mm, closing by 2 mm), the sphere 5 mm or more behind the wall is hidden: the opaque wall's frame.
  opening.wall_opening = WallOpening{1.0f, 1.0f};
  const auto shut = render(v_, nullptr, t_, opening, camera_, Method::Cell, Intersection::Exact, kSize);
  for (std::size_t i = 0; i < ok.size(); ++i) {
    if (!std::isfinite(opaque.depth[i])) continue;
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(channel(shut, i, c), channel(opaque, i, c), 1) << "pixel " << i;
  }
}

// The target: drawn where the wall hides it, and measured from the eye and from the wall against the analytic
// distances along the centre ray (the pixel at size / 2, size / 2).
TEST_F(TubeAndSphere, TheTargetIsDrawnWhereItIsHiddenAndMeasuredAlongTheCentreRay) {
  const PixelCamera cam = make_pixel_camera(camera_, kSize, kSize);
  const Vec3 d = cam.direction(kSize / 2, kSize / 2);
  double miss = 0;
  const double eye_to_sphere = sphere_entry(camera_.eye, d, sphere_centre_, sphere_radius_, miss);
  ASSERT_LT(miss, sphere_radius_ - 0.5) << "the centre ray passes through the sphere";
  Scene target = scene_;
  target.surfaces[1].target = true;
  FrameStats st;
  const auto seen = render(v_, nullptr, t_, target, camera_, Method::Cell, Intersection::Exact, kSize, &st);
  ASSERT_TRUE(st.target.present);
  EXPECT_TRUE(st.target.centre_hit);
  EXPECT_NEAR(st.target.centre_eye_mm, eye_to_sphere, 0.05);
  EXPECT_NEAR(st.target.centre_wall_mm, analytic_behind(cam, kSize / 2, kSize / 2, 0.3), 0.05);
  EXPECT_EQ(st.target.hidden_pixels, 0) << "seen through the semi-transparent wall, nothing hides it";
  EXPECT_GT(st.target.pixels, 200);
  EXPECT_LE(st.target.nearest_eye_mm, eye_to_sphere + 0.05);
  // Behind an opaque wall the same target is all hidden, drawn as an x-ray where the plain frame shows only wall.
  Scene hidden = target;
  hidden.surfaces[0].opacity = 1;
  Scene plain = hidden;
  plain.surfaces[1].target = false;
  FrameStats hs;
  const auto xray = render(v_, nullptr, t_, hidden, camera_, Method::Cell, Intersection::Exact, kSize, &hs);
  const auto wall_only = render(v_, nullptr, t_, plain, camera_, Method::Cell, Intersection::Exact, kSize);
  EXPECT_EQ(hs.target.pixels, st.target.pixels);
  EXPECT_EQ(hs.target.hidden_pixels, hs.target.pixels);
  EXPECT_FALSE(std::isfinite(hs.target.centre_wall_mm)) << "an opaque wall is no wall crossing";
  int changed = 0, interior = 0, same_elsewhere = 0;
  for (int y = 0; y < kSize; ++y)
    for (int x = 0; x < kSize; ++x) {
      const std::size_t i = static_cast<std::size_t>(y * kSize + x);
      double m = 0;
      const bool on = !std::isnan(sphere_entry(camera_.eye, cam.direction(x, y), sphere_centre_, sphere_radius_, m));
      const bool differs = xray.rgb[3 * i] != wall_only.rgb[3 * i] || xray.rgb[3 * i + 1] != wall_only.rgb[3 * i + 1] ||
                           xray.rgb[3 * i + 2] != wall_only.rgb[3 * i + 2];
      if (m < sphere_radius_ - 0.3) changed += differs, ++interior;
      if (!on && m > sphere_radius_ + 0.3) {
        EXPECT_FALSE(differs) << "pixel " << x << ", " << y << " lies off the target";
        ++same_elsewhere;
      }
    }
  EXPECT_EQ(changed, interior) << "every pixel well inside the target's silhouette shows it";
  EXPECT_GT(interior, 200);
  EXPECT_GT(same_elsewhere, kSize * kSize / 2);
}

}  // namespace
}  // namespace ve

namespace ve {
namespace {

// --samples adaptive: the centre ray's frame, and the rotated grid's average only where pixels_needing_samples marks
// a pixel; depth, ids and behind-wall stay the centre ray's. Thin vessels (sub-voxel tubes) behind the wall are where
// the centre ray misses what a sample sees.
TEST_F(TubeAndSphere, AdaptiveSamplesAreTheFullSamplesWhereMarkedAndTheCentreRayElsewhere) {
  const testing::SampleFrames frames = testing::render_sample_frames(v_, nullptr, t_, scene_, camera_, kSize);
  const FrameImages &c = frames.one, &f = frames.full, &a = frames.adaptive;
  const FrameStats& sa = frames.adaptive_stats;
  const std::vector<uint8_t> marked = pixels_needing_samples(c);
  EXPECT_EQ(sa.sampled_pixels, std::count(marked.begin(), marked.end(), uint8_t{1}));
  EXPECT_GT(sa.sampled_pixels, 0);
  EXPECT_LT(sa.sampled_pixels, kSize * kSize / 2);
  EXPECT_EQ(a.depth, c.depth);
  EXPECT_EQ(a.ids, c.ids);
  EXPECT_EQ(a.behind_wall, c.behind_wall);
  int within2 = 0, worst = 0;
  for (std::size_t i = 0; i < marked.size(); ++i)
    for (int k = 0; k < 3; ++k) {
      const FrameImages& want = marked[i] ? f : c;
      EXPECT_EQ(channel(a, i, k), channel(want, i, k)) << "pixel " << i;
    }
  for (std::size_t i = 0; i < marked.size(); ++i) {
    int d = 0;
    for (int k = 0; k < 3; ++k) d = std::max(d, std::abs(int(channel(a, i, k)) - int(channel(f, i, k))));
    within2 += d <= 2;
    worst = std::max(worst, d);
  }
  std::printf("adaptive samples: %lld of %d pixels sampled, %.3f %% within 2/255 of 4 samples, worst %d/255\n",
              static_cast<long long>(sa.sampled_pixels), kSize * kSize, 100.0 * within2 / (kSize * kSize), worst);
  // Against the full samples: the pixels no neighbourhood marks keep the centre ray, a level or two off theirs.
  EXPECT_GE(within2, static_cast<int>(0.995 * kSize * kSize));
  EXPECT_LE(worst, 16);
}

}  // namespace
}  // namespace ve
