// The pixel rectangles of a cell's sub-cells, for the renderer's footprint (our addition to section 5: only pixels
// under the projection of a place where the interpolant straddles the threshold get a local ray).
//
// A cell split into S^3 sub-cells has (S+1)^3 lattice points. They are projected once per cell, and the rectangle of
// every sub-cell is the extent of its 8 corners, taken as running minima and maxima along x, then y, then z over
// the whole lattice: fixed-stride loops over small arrays that the compiler vectorizes. Looking each sub-cell's 8
// corners up in a lattice shared by the macro-cell took over a fifth of a wall frame with quarter-cells.
#pragma once
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "render/raster.h"

namespace ve {

template <int S>
struct SubcellRects {
  static constexpr int kSide = S + 1;                     // lattice points along an axis
  static constexpr int kPoints = kSide * kSide * kSide;   // lattice points of the cell
  static constexpr int kCorners = S * kSide * kSide;      // lattice points that are a sub-cell's lower corner (z < S)
  static constexpr int kBlocks = (kCorners + 7) / 8 * 8;  // kCorners rounded up to whole blocks of eight
  static constexpr int kPadded = kBlocks + kSide * kSide;  // the lattice arrays, with what the last block reads
  // Sub-cell (sx, sy, sz) of the cell, its lattice index: its lower corner's.
  static constexpr int at(int sx, int sy, int sz) { return sx + kSide * (sy + kSide * sz); }
  // Pixel columns [x0, x1] and rows [y0, y1] (inclusive, relative to the grid origin, clamped to the grid) whose
  // centres lie within `margin` pixels of the sub-cell's projected rectangle; x0 > x1 or y0 > y1 when none.
  alignas(32) int32_t x0[kBlocks], x1[kBlocks], y0[kBlocks], y1[kBlocks];
};

// The rectangles of the sub-cells of the cell with lower corner `cell` (index coordinates). Every lattice point must
// lie in front of the eye (the raster falls back to all pixels before a footprint is made otherwise). The grid is
// gw x gh pixels from (gx0, gy0).
template <int S>
void subcell_rects(const Projection& proj, const int32_t cell[3], float margin, int gx0, int gy0, int gw, int gh,
                   SubcellRects<S>& out) {
  using R = SubcellRects<S>;
  constexpr int P = R::kSide, N = R::kPoints, C = R::kCorners;
  static constexpr auto kOffsets = [] {
    std::array<std::array<double, N>, 3> q{};
    for (int i = 0; i < N; ++i) {
      q[0][static_cast<std::size_t>(i)] = static_cast<double>(i % P) / S;
      q[1][static_cast<std::size_t>(i)] = static_cast<double>(i / P % P) / S;
      q[2][static_cast<std::size_t>(i)] = static_cast<double>(i / (P * P)) / S;
    }
    return q;
  }();
  const double p0[3] = {static_cast<double>(cell[0]), static_cast<double>(cell[1]), static_cast<double>(cell[2])};
  double c0[3];
  proj.to_camera(p0, c0);
  const double* m = proj.m;
  // Screen positions by the raster's own screen_x and screen_y, in double, stored as float; one spare point for the
  // first pass's reads.
  alignas(32) float sx[N + 1], sy[N + 1];
  for (int i = 0; i < N; ++i) {
    const double qx = kOffsets[0][static_cast<std::size_t>(i)], qy = kOffsets[1][static_cast<std::size_t>(i)],
                 qz = kOffsets[2][static_cast<std::size_t>(i)];
    const double c[3] = {c0[0] + m[0] * qx + m[1] * qy + m[2] * qz, c0[1] + m[3] * qx + m[4] * qy + m[5] * qz,
                         c0[2] + m[6] * qx + m[7] * qy + m[8] * qz};
    sx[i] = static_cast<float>(proj.screen_x(c));
    sy[i] = static_cast<float>(proj.screen_y(c));
  }
  sx[N] = sx[N - 1];
  sy[N] = sy[N - 1];
  // Extremes over each lattice point and its neighbour along x, then y, then z: at a lower corner, over the sub-cell.
  // Entries whose neighbour lies in the next row hold a mixture that no sub-cell reads.
  alignas(32) float lox[R::kPadded], hix[R::kPadded], loy[R::kPadded], hiy[R::kPadded];
  for (int i = 0; i < N; ++i) {
    lox[i] = std::min(sx[i], sx[i + 1]);
    hix[i] = std::max(sx[i], sx[i + 1]);
    loy[i] = std::min(sy[i], sy[i + 1]);
    hiy[i] = std::max(sy[i], sy[i + 1]);
  }
  for (int i = N; i < R::kPadded; ++i) lox[i] = hix[i] = loy[i] = hiy[i] = 0;  // read by the last blocks, never used
  for (int i = 0; i < N - P; ++i) {
    lox[i] = std::min(lox[i], lox[i + P]);
    hix[i] = std::max(hix[i], hix[i + P]);
    loy[i] = std::min(loy[i], loy[i + P]);
    hiy[i] = std::max(hiy[i], hiy[i + P]);
  }
  // The z pair and the pixel centres x + 0.5 inside [lo - margin, hi + margin], eight lower corners at a time in
  // vector registers (GCC/Clang vector extensions): the compiler leaves this loop scalar otherwise. Clamped to
  // +-2^30 first, since a point just in front of the eye projects far outside the screen, beyond what an int holds;
  // ceiling and floor by truncation and a correction.
  using F8 = float __attribute__((vector_size(32)));
  using I8 = int32_t __attribute__((vector_size(32)));
  const F8 limit = F8{} + 1073741824.0f, lo_shift = F8{} + (-0.5f - margin), hi_shift = F8{} + (-0.5f + margin);
  const I8 zero = I8{}, x_origin = I8{} + gx0, y_origin = I8{} + gy0, x_last = I8{} + (gw - 1), y_last = I8{} + (gh - 1);
  auto load = [](const float* p) {
    F8 v;
    std::memcpy(&v, p, sizeof v);
    return v;
  };
  auto bounded = [&](F8 v) { return v < -limit ? -limit : (v > limit ? limit : v); };
  auto ceiling = [](F8 v) {
    const I8 t = __builtin_convertvector(v, I8);
    return t - (__builtin_convertvector(t, F8) < v);  // a true comparison is -1
  };
  auto floored = [](F8 v) {
    const I8 t = __builtin_convertvector(v, I8);
    return t + (__builtin_convertvector(t, F8) > v);
  };
  for (int i = 0; i < C; i += 8) {
    const F8 lx = load(lox + i), lx2 = load(lox + i + P * P), hx = load(hix + i), hx2 = load(hix + i + P * P);
    const F8 ly = load(loy + i), ly2 = load(loy + i + P * P), hy = load(hiy + i), hy2 = load(hiy + i + P * P);
    const I8 ax = ceiling(bounded((lx < lx2 ? lx : lx2) + lo_shift)) - x_origin;
    const I8 bx = floored(bounded((hx > hx2 ? hx : hx2) + hi_shift)) - x_origin;
    const I8 ay = ceiling(bounded((ly < ly2 ? ly : ly2) + lo_shift)) - y_origin;
    const I8 by = floored(bounded((hy > hy2 ? hy : hy2) + hi_shift)) - y_origin;
    const I8 r[4] = {ax > zero ? ax : zero, bx < x_last ? bx : x_last, ay > zero ? ay : zero, by < y_last ? by : y_last};
    std::memcpy(out.x0 + i, &r[0], sizeof r[0]);
    std::memcpy(out.x1 + i, &r[1], sizeof r[1]);
    std::memcpy(out.y0 + i, &r[2], sizeof r[2]);
    std::memcpy(out.y1 + i, &r[3], sizeof r[3]);
  }
}

}  // namespace ve
