// Early scan line termination (paper section 5.2): the per-macro-cell scan direction and critical region.
//
// The paper leaves the criterion to a thesis we do not have; this is our design. A macro-cell's iso-surface is
// treated as one sheet seen from the eye. Rays through the cell's projection that miss the sheet inside the cell
// pass in front of it, towards where the sheet recedes from the eye; so scan lines run from the side of the
// projection nearest the foot of the perpendicular from the eye to the sheet, and a line stops at its first blank
// pixel. A surface cell breaks that picture, and so enters the critical region (where EST is not applied), when
//   - its representative normal (the gradient of the trilinear interpolant at the cell's centre) is seen at a
//     grazing angle: there the sheet folds over in screen space and hits can lie beyond a blank pixel, or
//   - the normal deviates strongly from the cell's mean normal: a second sheet or a tight bend in the cell.
// A macro-cell whose surface cells fall apart into several 26-connected pieces holds several sheets (two vessels
// side by side, the two walls of a bronchus): a line that has crossed one and found a blank pixel may still have the
// next ahead, with normals as calm as the first's, so such a macro-cell gets no EST.
// A macro-cell whose normals do not agree at all, with too many critical cells, or whose projection is small for
// its number of surface cells (RenderOptions::est_min_pixels_per_cell), gets no EST. What the representative
// normals miss is caught afterwards by hole recovery (est_scan.h).
#pragma once
#include <bit>
#include <cmath>
#include <cstdint>

namespace ve {

struct EstParameters {
  double grazing_cos = 0.26;      // |n . v| below this (about 75 degrees from the view) makes a cell critical
  double deviation_cos = 0.5;     // angle to the mean normal above 60 degrees makes a cell critical
  double coherence = 0.6;         // |sum of unit normals| / count below this: no EST in the macro-cell
  int max_critical_rects = 24;    // more critical cells than this: no EST in the macro-cell
};

enum class ScanOrder : uint8_t { LeftToRight, RightToLeft, TopToBottom, BottomToTop };

// The scan order from the screen-space direction in which the sheet recedes (dx right, dy down).
inline ScanOrder scan_order_from(double dx, double dy) {
  if (std::abs(dx) >= std::abs(dy)) return dx >= 0 ? ScanOrder::LeftToRight : ScanOrder::RightToLeft;
  return dy >= 0 ? ScanOrder::TopToBottom : ScanOrder::BottomToTop;
}

// True when the set cells of an n x n x n bitset (bit x + n (y + n z)) form one 26-connected piece, or none.
inline bool one_piece(const uint64_t* cells, int n) {
  if (n < 1 || n > 16) return false;  // beyond the octree's largest macro-cell: treated as several sheets (no EST)
  const int total = n * n * n, words = (total + 63) / 64;
  int first = -1, count = 0;
  for (int w = 0; w < words; ++w) {
    const int c = std::popcount(cells[w]);
    if (c && first < 0) first = 64 * w + std::countr_zero(cells[w]);
    count += c;
  }
  if (count <= 1) return true;
  // Flood from the first cell over a copy of the bitset; cells are cleared as they are reached.
  uint64_t left[64];  // n <= 16: 4096 bits
  for (int w = 0; w < words; ++w) left[w] = cells[w];
  int16_t stack[4096];
  int top = 0, reached = 1;
  left[first >> 6] &= ~(uint64_t{1} << (first & 63));
  stack[top++] = static_cast<int16_t>(first);
  while (top > 0) {
    const int b = stack[--top];
    const int x = b % n, y = (b / n) % n, z = b / (n * n);
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int nx = x + dx, ny = y + dy, nz = z + dz;
          if (nx < 0 || ny < 0 || nz < 0 || nx >= n || ny >= n || nz >= n) continue;
          const int nb = nx + n * (ny + n * nz);
          if (!((left[nb >> 6] >> (nb & 63)) & 1)) continue;
          left[nb >> 6] &= ~(uint64_t{1} << (nb & 63));
          stack[top++] = static_cast<int16_t>(nb);
          ++reached;
        }
  }
  return reached == count;
}

// Index-space gradient of the trilinear interpolant of corners c (x fastest) at the cell's centre.
inline void centre_gradient(const float c[8], float g[3]) {
  g[0] = 0.25f * ((c[1] - c[0]) + (c[3] - c[2]) + (c[5] - c[4]) + (c[7] - c[6]));
  g[1] = 0.25f * ((c[2] - c[0]) + (c[3] - c[1]) + (c[6] - c[4]) + (c[7] - c[5]));
  g[2] = 0.25f * ((c[4] - c[0]) + (c[5] - c[1]) + (c[6] - c[2]) + (c[7] - c[3]));
}

}  // namespace ve
