#include "render/footprint.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace ve {
namespace {

// A camera looking along a random direction, with an index-to-camera map that scales the axes unequally (voxel
// spacing) as a scan's would.
Projection random_projection(std::mt19937& rng) {
  std::uniform_real_distribution<double> angle(-3.14159, 3.14159), spacing(0.5, 2.5);
  const double a = angle(rng), b = angle(rng), c = angle(rng);
  const double ca = std::cos(a), sa = std::sin(a), cb = std::cos(b), sb = std::sin(b), cc = std::cos(c), sc = std::sin(c);
  const double rot[9] = {cb * cc, -cb * sc, sb, sa * sb * cc + ca * sc, -sa * sb * sc + ca * cc, -sa * cb,
                         -ca * sb * cc + sa * sc, ca * sb * sc + sa * cc, ca * cb};
  const double s[3] = {spacing(rng), spacing(rng), spacing(rng)};
  Projection p{};
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) p.m[3 * r + k] = rot[3 * r + k] * s[k];
  p.width = 512;
  p.height = 384;
  p.sx_scale = 0.5 * p.width / std::tan(0.6) / (512.0 / 384.0);
  p.sy_scale = 0.5 * p.height / std::tan(0.6);
  return p;
}

// The rectangles against the sub-cells' 8 corners projected one by one in double precision: each rectangle holds
// every pixel centre inside the exact extent of the corners (so the footprint stays exact) and none further than
// twice the margin outside it (so it stays tight).
template <int S>
void check_against_corners(uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> lateral(-1.0, 1.0), depth(-2.0, 3.0);
  const int gx0 = 100, gy0 = 50, gw = 300, gh = 250;
  constexpr float margin = 1e-3f;
  int checked = 0, nonempty = 0;
  for (int trial = 0; trial < 400; ++trial) {
    Projection p = random_projection(rng);
    // A cell in front of the eye at a distance from 0.01 to 1000 index units, anywhere across the view; its corner
    // is placed so that the whole cell lies in front (cz > 0 at every corner).
    const double dist = std::pow(10.0, depth(rng));
    const double want[3] = {lateral(rng) * dist * 0.8, lateral(rng) * dist * 0.6, dist};
    // Solve m p + b = want for b with p the cell corner, the corner chosen in index space.
    const int32_t cell[3] = {static_cast<int32_t>(rng() % 200), static_cast<int32_t>(rng() % 200), static_cast<int32_t>(rng() % 200)};
    for (int r = 0; r < 3; ++r)
      p.b[r] = want[r] - (p.m[3 * r] * cell[0] + p.m[3 * r + 1] * cell[1] + p.m[3 * r + 2] * cell[2]);
    bool in_front = true;
    for (int k = 0; k < 8; ++k) {
      const double q[3] = {double(cell[0] + (k & 1)), double(cell[1] + ((k >> 1) & 1)), double(cell[2] + ((k >> 2) & 1))};
      double c[3];
      p.to_camera(q, c);
      in_front = in_front && c[2] > 1e-6;
    }
    if (!in_front) continue;
    SubcellRects<S> rects;
    subcell_rects<S>(p, cell, margin, gx0, gy0, gw, gh, rects);
    for (int sz = 0; sz < S; ++sz)
      for (int sy = 0; sy < S; ++sy)
        for (int sx = 0; sx < S; ++sx) {
          double lo[2] = {1e300, 1e300}, hi[2] = {-1e300, -1e300};
          for (int k = 0; k < 8; ++k) {
            const double q[3] = {cell[0] + double(sx + (k & 1)) / S, cell[1] + double(sy + ((k >> 1) & 1)) / S,
                                 cell[2] + double(sz + ((k >> 2) & 1)) / S};
            double c[3];
            p.to_camera(q, c);
            const double v[2] = {p.screen_x(c), p.screen_y(c)};
            for (int a = 0; a < 2; ++a) {
              lo[a] = std::min(lo[a], v[a]);
              hi[a] = std::max(hi[a], v[a]);
            }
          }
          const int at = SubcellRects<S>::at(sx, sy, sz);
          const int got[2][2] = {{rects.x0[at], rects.x1[at]}, {rects.y0[at], rects.y1[at]}};
          const int origin[2] = {gx0, gy0}, size[2] = {gw, gh};
          for (int a = 0; a < 2; ++a) {
            auto clamp_first = [&](double v) { return static_cast<int>(std::max(0.0, std::ceil(std::max(v, -1e9)) - origin[a])); };
            auto clamp_last = [&](double v) { return static_cast<int>(std::min(size[a] - 1.0, std::floor(std::min(v, 1e9)) - origin[a])); };
            // The pixels whose centres (i + 0.5) lie in the exact extent, and in the extent widened by 2 margins.
            const int inner0 = clamp_first(lo[a] - 0.5), inner1 = clamp_last(hi[a] - 0.5);
            const int outer0 = clamp_first(lo[a] - 0.5 - 2 * margin), outer1 = clamp_last(hi[a] - 0.5 + 2 * margin);
            if (inner0 <= inner1) {
              EXPECT_LE(got[a][0], inner0) << "trial " << trial << " axis " << a;
              EXPECT_GE(got[a][1], inner1) << "trial " << trial << " axis " << a;
            }
            if (got[a][0] <= got[a][1]) {
              EXPECT_GE(got[a][0], outer0) << "trial " << trial << " axis " << a;
              EXPECT_LE(got[a][1], outer1) << "trial " << trial << " axis " << a;
            }
          }
          ++checked;
          nonempty += got[0][0] <= got[0][1] && got[1][0] <= got[1][1];
        }
  }
  // The cameras must have put a good share of the sub-cells on the grid, or the test checked nothing.
  EXPECT_GT(checked, 100 * S * S * S);
  EXPECT_GT(nonempty, checked / 20);
}

TEST(SubcellRects, WholeCellsMatchTheirCornersProjectedOneByOne) { check_against_corners<1>(10); }
TEST(SubcellRects, HalfCellsMatchTheirCornersProjectedOneByOne) { check_against_corners<2>(11); }
TEST(SubcellRects, QuarterCellsMatchTheirCornersProjectedOneByOne) { check_against_corners<4>(12); }

// A cell seen straight on, one pixel per index unit: the sub-cell rectangles are the pixels whose centres they
// cover, known by hand.
TEST(SubcellRects, FrontalCellCoversKnownPixels) {
  Projection p{};
  // Camera x = index x, camera y = -index y (screen y grows downwards with index y), camera z = index z + 10.
  p.m[0] = 1;
  p.m[4] = -1;
  p.m[8] = 1;
  p.b[2] = 10;
  p.width = p.height = 64;
  p.sx_scale = p.sy_scale = 80;  // at z = 10: 8 pixels per index unit
  // The cell [1, 2] x [1, 2] at depth 10..11 spans screen x from 32 + 8 * 1 * 10/11 to 32 + 8 * 2 = 48 (the near
  // face at z = 10 is the largest).
  const int32_t cell[3] = {1, 1, 0};
  SubcellRects<2> rects;
  subcell_rects<2>(p, cell, 1e-3f, 0, 0, 64, 64, rects);
  // Sub-cell (0, 0, 0): index x in [1, 1.5], z in [0, 0.5]: screen x from 32 + 80 / 10.5 = 39.62 to 32 + 120 / 10
  // = 44; pixel centres 39.5 .. 43.5 -> columns 40 .. 43 (39.5 is outside, 43.5 inside).
  const int at = SubcellRects<2>::at(0, 0, 0);
  EXPECT_EQ(rects.x0[at], 40);
  EXPECT_EQ(rects.x1[at], 43);
  // Screen y = 32 + 80 y / z for camera y = -index y: from 32 + 80 / 10.5 = 39.62 to 32 + 120 / 10 = 44 as well.
  EXPECT_EQ(rects.y0[at], 40);
  EXPECT_EQ(rects.y1[at], 43);
}

}  // namespace
}  // namespace ve
