// Part of the cell-based renderer (renderer.cpp includes it once; see render/README.md): the footprint: only pixels
// under the projections of straddling (sub-)cells get a local ray (exact; our addition).
#pragma once
#include <algorithm>
#include <bit>

#include "render/tile_engine.h"

namespace ve::detail {
namespace {

// Every point of cell [c, c + 1] lies in front of the eye, where subcell_rects can project it: the camera depth is
// linear, so its least value over the cell is at the corner that each axis's coefficient points away from.
template <class T, class L>
inline bool Engine<T, L>::in_front_of_eye(const int32_t c[3]) const {
  const double* m = F.proj.m;
  double z = m[6] * c[0] + m[7] * c[1] + m[8] * c[2] + F.proj.b[2];
  for (int a = 0; a < 3; ++a) z += std::min(0.0, m[6 + a]);
  return z > kNearEyeDepth;
}

// A local ray can only hit the surface where the trilinear interpolant straddles the threshold, so pixels outside
// the projections of such places need no local ray in this macro-cell. Exact, unlike EST: each surface cell is
// split into kSubcells^3 sub-cells (straddling_subcells, cached with the cell mask), and only the straddling
// ones are projected, each as the rectangle around its 8 projected corners. Finer sub-cells shrink the
// footprint's overhang around a sheet seen at an angle in proportion.
// The cached kSubcells^3 mask coarsened to S^3 sub-cells: a coarse sub-cell straddles exactly when one of the
// fine ones inside it does (they tile it, and the interpolant is continuous).
template <class T, class L>
template <int S>
inline uint64_t Engine<T, L>::coarsen_subcells(uint64_t fine) {
  if constexpr (S == kSubcells) {
    return fine;
  } else {
    constexpr int r = kSubcells / S;
    uint64_t coarse = 0;
    for (; fine; fine &= fine - 1) {
      const int f = std::countr_zero(fine);
      const int cx = (f % kSubcells) / r, cy = (f / kSubcells % kSubcells) / r, cz = (f / (kSubcells * kSubcells)) / r;
      coarse |= uint64_t{1} << (cx + S * (cy + S * cz));
    }
    return coarse;
  }
}

// `crosses`: the box crosses the eye plane, so some of its cells may too; such a cell counts with its own
// projection's part in front of the eye (rasterize_box), or the whole grid when it holds the eye.
template <class T, class L>
template <int S>
inline void Engine<T, L>::footprint_rows(const Int3& m, const IBox& box, const ActiveSurface* act, int nact,
                                         bool crosses, Scratch& sc) {
  // Per grid row, the hull [row_lo, row_hi] of the (sub-)cell rectangles on it: a superset of their union, so still
  // exact, and two stores per row and rectangle instead of filling every pixel of heavily overlapping rectangles.
  sc.row_lo.assign(static_cast<std::size_t>(sc.gh), sc.gw);
  sc.row_hi.assign(static_cast<std::size_t>(sc.gh), -1);
  auto add_rect = [&](int px0, int px1, int py0, int py1) {
    if (px0 > px1) return;
    for (int py = py0; py <= py1; ++py) {
      sc.row_lo[static_cast<std::size_t>(py)] = std::min(sc.row_lo[static_cast<std::size_t>(py)], px0);
      sc.row_hi[static_cast<std::size_t>(py)] = std::max(sc.row_hi[static_cast<std::size_t>(py)], px1);
    }
  };
  const int32_t ox = m[0] * n, oy = m[1] * n, oz = m[2] * n;
  constexpr float margin = 1e-3f;
  // The cell's whole sub-cell lattice is projected and every rectangle made at once (footprint.h).
  SubcellRects<S> rects;
  for (int32_t z = box.lo[2]; z < box.hi[2]; ++z)
    for (int32_t y = box.lo[1]; y < box.hi[1]; ++y)
      for (int32_t x = box.lo[0]; x < box.hi[0]; ++x) {
        const int bit = (x - ox) + n * ((y - oy) + n * (z - oz));
        uint64_t subs = 0;
        if constexpr (S == 1) {  // the cell itself; no sub-cell masks are made for this setting
          for (int i = 0; i < nact && !subs; ++i) subs = (act[i].bits[bit >> 6] >> (bit & 63)) & 1;
        } else {
          for (int i = 0; i < nact; ++i)
            if ((act[i].bits[bit >> 6] >> (bit & 63)) & 1) subs |= act[i].halves[bit];
          subs = coarsen_subcells<S>(subs);
        }
        if (!subs) continue;
        const int32_t cell[3] = {x, y, z};
        if (crosses && !in_front_of_eye(cell)) {
          const double lo[3] = {double(x), double(y), double(z)}, hi[3] = {x + 1.0, y + 1.0, z + 1.0};
          const PixelRect grid{sc.gx0, sc.gy0, sc.gx0 + sc.gw, sc.gy0 + sc.gh};
          const RasterResult cr = rasterize_box(F.proj, F.eye_index, lo, hi, grid, margin, sc.cell_rows);
          if (cr == RasterResult::Fallback) {
            add_rect(0, sc.gw - 1, 0, sc.gh - 1);
          } else {
            for (const RowSpans& row : sc.cell_rows)
              for (int k = 0; k < row.count; ++k)
                add_rect(row.spans[k].x_begin - sc.gx0, row.spans[k].x_end - 1 - sc.gx0, row.y - sc.gy0, row.y - sc.gy0);
          }
          continue;
        }
        subcell_rects<S>(F.proj, cell, margin, sc.gx0, sc.gy0, sc.gw, sc.gh, rects);
        for (; subs; subs &= subs - 1) {
          const int h = std::countr_zero(subs);
          const int at = SubcellRects<S>::at(h % S, (h / S) % S, h / (S * S));
          add_rect(rects.x0[at], rects.x1[at], rects.y0[at], rects.y1[at]);
        }
      }
}

}  // namespace
}  // namespace ve::detail
