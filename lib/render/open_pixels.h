// Part of the cell-based renderer (renderer.cpp includes it once; see render/README.md): the tile's open pixels, one
// bit a pixel per surface: what occlusion culling and the casts read and clear.
#pragma once
#include <algorithm>
#include <bit>
#include <limits>

#include "render/tile_engine.h"

namespace ve::detail {
namespace {

template <class T, class L>
inline void Engine<T, L>::reset_open(const PixelRect& rect, int surfaces, Scratch& sc) {
  const int w = rect.x1 - rect.x0, h = rect.y1 - rect.y0;
  sc.open_words = (w + 63) / 64;
  sc.open_surfaces = surfaces;
  sc.open_plane = static_cast<std::size_t>(sc.open_words) * static_cast<std::size_t>(h);
  sc.open_bits.assign(sc.open_plane * static_cast<std::size_t>(surfaces + 1), ~uint64_t{0});
  if (w % 64)
    for (std::size_t plane = 0; plane < sc.open_bits.size(); plane += sc.open_plane)
      for (int y = 0; y < h; ++y)
        sc.open_bits[plane + static_cast<std::size_t>(y * sc.open_words + sc.open_words - 1)] = (uint64_t{1} << (w % 64)) - 1;
  sc.open_mask = (1u << surfaces) - 1;
  sc.open_dirty = false;
}

// Clears pixel (x, y) in plane `plane` (0: terminated; 1 + s: surface s composited).
template <class T, class L>
inline void Engine<T, L>::close_pixel(Scratch& sc, int x, int y, int plane) {
  const int lx = x - sc.ray_rect.x0, ly = y - sc.ray_rect.y0;
  sc.open_bits[sc.open_plane * static_cast<std::size_t>(plane) + static_cast<std::size_t>(ly * sc.open_words + lx / 64)] &=
      ~(uint64_t{1} << (lx % 64));
}

// The pixels of open word `at` (row-major, plane 0) that still need one of `surfaces`.
template <class T, class L>
inline uint64_t Engine<T, L>::open_word(const Scratch& sc, std::size_t at, uint32_t surfaces) {
  uint64_t need = 0;
  for (uint32_t s = surfaces; s; s &= s - 1)
    need |= sc.open_bits[sc.open_plane * static_cast<std::size_t>(1 + std::countr_zero(s)) + at];
  return sc.open_bits[at] & need;
}

// The bits of row word w that lie in [x0, x1) (tile columns, x0 < x1).
template <class T, class L>
inline uint64_t Engine<T, L>::word_range(int w, int x0, int x1) {
  uint64_t bits = ~uint64_t{0};
  if (w == x0 / 64) bits &= ~uint64_t{0} << (x0 % 64);
  if (w == (x1 - 1) / 64 && x1 % 64) bits &= (uint64_t{1} << (x1 % 64)) - 1;
  return bits;
}

// How many pixels of [x0, x1) x [y0, y1) (screen pixels, clipped to the tile) still need one of `surfaces`, or
// `enough` once that many are found.
template <class T, class L>
inline int Engine<T, L>::count_open(const Scratch& sc, int x0, int x1, int y0, int y1, uint32_t surfaces, int enough) {
  const PixelRect& t = sc.ray_rect;
  x0 = std::max(x0, t.x0) - t.x0;
  x1 = std::min(x1, t.x1) - t.x0;
  y0 = std::max(y0, t.y0) - t.y0;
  y1 = std::min(y1, t.y1) - t.y0;
  if (x0 >= x1 || y0 >= y1 || !surfaces) return 0;
  const int w0 = x0 / 64, w1 = (x1 - 1) / 64;
  int count = 0;
  for (int y = y0; y < y1; ++y)
    for (int w = w0; w <= w1; ++w) {
      const uint64_t bits = open_word(sc, static_cast<std::size_t>(y * sc.open_words + w), surfaces) & word_range(w, x0, x1);
      count += std::popcount(bits);
      if (count >= enough) return count;
    }
  return count;
}

// Drops from open_mask the surfaces that no pixel of the tile needs any more.
template <class T, class L>
inline void Engine<T, L>::update_open_mask(Scratch& sc) {
  sc.open_dirty = false;
  for (uint32_t s = sc.open_mask; s; s &= s - 1) {
    const uint32_t one = s & (~s + 1);
    bool needed = false;
    for (std::size_t at = 0; at < sc.open_plane && !needed; ++at) needed = open_word(sc, at, one) != 0;
    if (!needed) sc.open_mask &= ~one;
  }
}

// The columns [lo, hi) (screen pixels) of `row` that the footprint rows of footprint_rows() leave (the grid's
// columns without a footprint); false when none.
template <class T, class L>
inline bool Engine<T, L>::row_limits(const Scratch& sc, const RowSpans& row, bool footprint, int& lo, int& hi) {
  lo = sc.gx0;
  hi = sc.gx0 + sc.gw;
  if (footprint) {
    const std::size_t gy = static_cast<std::size_t>(row.y - sc.gy0);
    lo = sc.gx0 + sc.row_lo[gy];
    hi = sc.gx0 + sc.row_hi[gy] + 1;
  }
  return lo < hi;
}

// Calls f(span, w, bits) for each word w of the tile's row `row` holding pixels of a span (cut to the footprint
// rows when `footprint`) that still need one of `surfaces`, as bits of tile columns; spans and words from the
// right when `reverse`. A cast only changes its own pixel's bits, so a word read before its first cast stays
// right for the rest.
template <class T, class L>
template <class OnWord>
inline void Engine<T, L>::open_words_of_row(const Scratch& sc, const RowSpans& row, bool footprint, uint32_t surfaces,
                                            bool reverse, OnWord&& f) {
  int lo, hi;
  if (!row_limits(sc, row, footprint, lo, hi)) return;
  const PixelRect& tile = sc.ray_rect;
  const std::size_t line = static_cast<std::size_t>((row.y - tile.y0) * sc.open_words);
  for (int kk = 0; kk < row.count; ++kk) {
    const Span& span = row.spans[reverse ? row.count - 1 - kk : kk];
    const int x0 = std::max(span.x_begin, lo) - tile.x0, x1 = std::min(span.x_end, hi) - tile.x0;
    if (x0 >= x1) continue;
    const int w0 = x0 / 64, w1 = (x1 - 1) / 64;
    for (int i = 0; i <= w1 - w0; ++i) {
      const int w = reverse ? w1 - i : w0 + i;
      if (const uint64_t bits = open_word(sc, line + static_cast<std::size_t>(w), surfaces) & word_range(w, x0, x1))
        f(span, w, bits);
    }
  }
}

// Without EST every pixel of the projection is cast, in any order: straight from the raster's spans, cut to the
// footprint rows when `footprint`, and only where the tile's open bits say a pixel still needs one of `surfaces`
// (a macro-cell's projection mostly lies over pixels finished in front of it).
template <class T, class L>
template <class Cast>
inline void Engine<T, L>::scan_open_spans(bool footprint, uint32_t surfaces, const Scratch& sc, Cast&& cast) {
  for (const RowSpans& row : sc.rows)
    open_words_of_row(sc, row, footprint, surfaces, false, [&](const Span& span, int w, uint64_t bits) {
      for (; bits; bits &= bits - 1)
        cast(sc.ray_rect.x0 + 64 * w + std::countr_zero(bits), row.y, static_cast<int>(span.axis), static_cast<int>(span.side));
    });
}

}  // namespace
}  // namespace ve::detail
