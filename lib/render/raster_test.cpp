#include "render/raster.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

namespace ve {
namespace {

// A camera at `eye` (index coordinates) looking along a random direction, with an index-to-camera map that scales the
// axes unequally (voxel spacing) as a scan's would; `inverse` maps camera directions back to index space.
struct Camera {
  Projection proj{};
  double inverse[9];
};

Camera random_camera(std::mt19937& rng, const double eye[3], int width, int height) {
  std::uniform_real_distribution<double> angle(-3.14159, 3.14159), spacing(0.5, 2.5), fov(0.3, 1.2);
  const double a = angle(rng), b = angle(rng), c = angle(rng);
  const double ca = std::cos(a), sa = std::sin(a), cb = std::cos(b), sb = std::sin(b), cc = std::cos(c), sc = std::sin(c);
  const double rot[9] = {cb * cc, -cb * sc, sb, sa * sb * cc + ca * sc, -sa * sb * sc + ca * cc, -sa * cb,
                         -ca * sb * cc + sa * sc, ca * sb * sc + sa * cc, ca * cb};
  const double s[3] = {spacing(rng), spacing(rng), spacing(rng)};
  Camera cam;
  Projection& p = cam.proj;
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) {
      p.m[3 * r + k] = rot[3 * r + k] * s[k];
      cam.inverse[3 * k + r] = rot[3 * r + k] / s[k];
    }
  for (int r = 0; r < 3; ++r) p.b[r] = -(p.m[3 * r] * eye[0] + p.m[3 * r + 1] * eye[1] + p.m[3 * r + 2] * eye[2]);
  p.width = width;
  p.height = height;
  const double tan_half = std::tan(fov(rng)), aspect = static_cast<double>(width) / height;
  p.sx_scale = 0.5 * width / (tan_half * aspect);
  p.sy_scale = 0.5 * height / tan_half;
  return cam;
}

// The length of the stretch of pixel (x, y)'s ray inside the box, in the ray's parameter (negative: a miss), by the
// slab test in double precision.
double inside_length(const Camera& cam, const double eye[3], const double lo[3], const double hi[3], int x, int y) {
  const double c[3] = {(x + 0.5 - 0.5 * cam.proj.width) / cam.proj.sx_scale,
                       (0.5 * cam.proj.height - (y + 0.5)) / cam.proj.sy_scale, 1.0};
  double t0 = 0, t1 = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    const double d = cam.inverse[3 * a] * c[0] + cam.inverse[3 * a + 1] * c[1] + cam.inverse[3 * a + 2] * c[2];
    if (d == 0) {
      if (eye[a] < lo[a] || eye[a] > hi[a]) return -1;
      continue;
    }
    double ta = (lo[a] - eye[a]) / d, tb = (hi[a] - eye[a]) / d;
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  return t1 - t0;
}

struct Coverage {
  long hits = 0, missed_hits = 0, spans_without_hit = 0;
  int results[4] = {0, 0, 0, 0};  // by RasterResult
};

// Rasterizes random boxes around random eyes and checks the rows against every pixel's ray: each ray that passes
// through the box lies in a row's span (the renderer would lose its hit otherwise), and spans hold few pixels whose
// rays miss the box by more than rounding.
Coverage check_random_boxes(double box_near_eye, int trials, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(0, 1);
  const int width = 96, height = 64;
  Coverage cov;
  std::vector<RowSpans> rows;
  for (int trial = 0; trial < trials; ++trial) {
    const double eye[3] = {10 * unit(rng), 10 * unit(rng), 10 * unit(rng)};
    const Camera cam = random_camera(rng, eye, width, height);
    double lo[3], hi[3];
    for (int a = 0; a < 3; ++a) {
      const double size = 0.5 + 3.5 * unit(rng);
      lo[a] = eye[a] + (unit(rng) - 0.5) * 2 * (box_near_eye + size) - 0.5 * size;
      hi[a] = lo[a] + size;
    }
    const PixelRect rect = unit(rng) < 0.5 ? PixelRect{0, 0, width, height} : PixelRect{32, 16, 64, 48};
    const RasterResult rr = rasterize_box(cam.proj, eye, lo, hi, rect, 1e-3, rows);
    ++cov.results[static_cast<int>(rr)];
    if (rr == RasterResult::Fallback) continue;
    for (int y = rect.y0; y < rect.y1; ++y)
      for (int x = rect.x0; x < rect.x1; ++x) {
        bool covered = false;
        for (const RowSpans& row : rows)
          for (int k = 0; k < row.count && row.y == y; ++k)
            covered = covered || (x >= row.spans[k].x_begin && x < row.spans[k].x_end);
        const double length = inside_length(cam, eye, lo, hi, x, y);
        if (length > 1e-9) {
          ++cov.hits;
          if (!covered) ++cov.missed_hits;
        } else if (covered && length < -1e-6) {
          ++cov.spans_without_hit;
        }
      }
  }
  return cov;
}

// No ray through the box outside the rows, and hardly a span pixel whose ray misses it by more than rounding.
void expect_exact_rows(const Coverage& cov, RasterResult kind, int min_results, long min_hits) {
  EXPECT_GT(cov.results[static_cast<int>(kind)], min_results);
  EXPECT_GT(cov.hits, min_hits);
  EXPECT_EQ(cov.missed_hits, 0);
  EXPECT_LE(cov.spans_without_hit, cov.hits / 1000);
}

TEST(Raster, BoxesInFrontOfTheEyeCoverEveryRayThroughThem) {
  expect_exact_rows(check_random_boxes(12.0, 3000, 7), RasterResult::Spans, 300, 20000);
}

// Boxes next to the eye cross its plane: their rows come from the part in front of the eye, so they must still hold
// every ray through the box, and hardly more (the whole rectangle was cast before).
TEST(Raster, BoxesAcrossTheEyePlaneAreClippedNotCastWhole) {
  expect_exact_rows(check_random_boxes(1.0, 4000, 11), RasterResult::Clipped, 400, 50000);
}

// Box [lo, hi] through a random 64 x 64 camera at `eye`.
RasterResult raster_from(uint32_t seed, const double eye[3], const double lo[3], const double hi[3],
                         const PixelRect& rect, std::vector<RowSpans>& rows) {
  std::mt19937 rng(seed);
  const Camera cam = random_camera(rng, eye, 64, 64);
  return rasterize_box(cam.proj, eye, lo, hi, rect, 1e-3, rows);
}

// The eye inside the box or on its boundary: every pixel's ray is tested.
TEST(Raster, EyeInsideOrOnTheBoxFallsBack) {
  const double eye[3] = {2, 3, 4};
  std::vector<RowSpans> rows;
  const double in_lo[3] = {1, 2, 3}, in_hi[3] = {3, 4, 5};
  EXPECT_EQ(raster_from(3, eye, in_lo, in_hi, {0, 0, 64, 64}, rows), RasterResult::Fallback);
  const double on_lo[3] = {2, 2, 3}, on_hi[3] = {3, 4, 5};  // the eye on the face x = 2
  EXPECT_EQ(raster_from(3, eye, on_lo, on_hi, {0, 0, 64, 64}, rows), RasterResult::Fallback);
}

// A box just in front of the eye projects far beyond the screen: the rows are clamped to the rectangle.
TEST(Raster, HugeProjectionsStayInsideTheRectangle) {
  const double eye[3] = {0, 0, 0};
  std::vector<RowSpans> rows;
  const PixelRect rect{16, 8, 48, 40};
  for (double gap : {1e-3, 1e-5, 1e-7}) {
    const double lo[3] = {gap, -50, -50}, hi[3] = {50, 50, 50};
    if (raster_from(5, eye, lo, hi, rect, rows) == RasterResult::Fallback) continue;
    for (const RowSpans& row : rows) {
      EXPECT_GE(row.y, rect.y0);
      EXPECT_LT(row.y, rect.y1);
      for (int k = 0; k < row.count; ++k) {
        EXPECT_GE(row.spans[k].x_begin, rect.x0);
        EXPECT_LE(row.spans[k].x_end, rect.x1);
      }
    }
  }
}

}  // namespace
}  // namespace ve
