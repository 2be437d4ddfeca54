// Part of the cell-based renderer (renderer.cpp includes it once; see render/README.md): early scan line termination
// (section 5.2): each macro-cell's scan order and critical region, the line scan, and hole recovery.
#pragma once
#include <algorithm>
#include <bit>
#include <cmath>
#include <utility>
#include <vector>

#include "render/tile_engine.h"

namespace ve::detail {
namespace {

// Decides the scan order and the critical region of a macro-cell; false when EST must not be used in it.
// is_one_piece() is asked only once the cheap pixel gate has passed: with several surfaces it is a flood fill.
template <class T, class L>
template <class IsOnePiece>
inline bool Engine<T, L>::est_setup(const Int3& m, const IBox& box, const ActiveSurface* act, int nact,
                                    IsOnePiece&& is_one_piece, bool footprint, Scratch& sc, ScanOrder& order) {
  const EstParameters prm;
  sc.critical.clear();
  int64_t surface_cells = 0;
  for (int i = 0; i < nact; ++i)
    for (int wi = 0; wi < R.words_per_cell; ++wi) surface_cells += std::popcount(act[i].bits[wi]);
  const double min_pixels = R.options.est_min_pixels_per_cell * static_cast<double>(surface_cells);
  // The projection's bounding grid holds at least its pixels: most far macro-cells fail the gate on it alone.
  if (static_cast<double>(sc.gw) * static_cast<double>(sc.gh) < min_pixels) return false;
  int64_t pixels = 0;
  for (const RowSpans& row : sc.rows) {
    int lo, hi;
    if (!row_limits(sc, row, footprint, lo, hi)) continue;
    for (int k = 0; k < row.count; ++k) pixels += std::max(0, std::min(row.spans[k].x_end, hi) - std::max(row.spans[k].x_begin, lo));
  }
  if (static_cast<double>(pixels) < min_pixels) return false;
  if (!is_one_piece()) return false;  // several sheets
  double sum[3] = {0, 0, 0};
  int count = 0;
  struct CellNormal {
    int32_t c[3];
    double n[3];
  };
  CellNormal cells_n[64];
  int ncells = 0;
  bool overflow = false;
  const int32_t ox = m[0] * n, oy = m[1] * n, oz = m[2] * n;
  // Normals and view directions are compared in camera space: an index-space gradient's camera components are its
  // dot products with the camera's axes in index space (the world normal is w2i^T g, and r, u, f are orthonormal).
  auto camera_normal = [&](const float* g, double nc[3]) {
    nc[0] = F.r_index[0] * g[0] + F.r_index[1] * g[1] + F.r_index[2] * g[2];
    nc[1] = F.u_index[0] * g[0] + F.u_index[1] * g[1] + F.u_index[2] * g[2];
    nc[2] = F.f_index[0] * g[0] + F.f_index[1] * g[1] + F.f_index[2] * g[2];
  };
  // Each surface's cells in the order of their bits (x fastest), all inside the box trimmed to them.
  auto for_each_cell = [&](const ActiveSurface& a, auto&& f) {
    for (int wi = 0; wi < R.words_per_cell; ++wi)
      for (uint64_t b = a.bits[wi]; b; b &= b - 1) {
        const int bit = 64 * wi + std::countr_zero(b);
        if (!f(bit, ox + bit % n, oy + (bit / n) % n, oz + bit / (n * n))) return false;
      }
    return true;
  };
  for (int i = 0; i < nact; ++i) {
    const bool ok = for_each_cell(act[i], [&](int bit, int32_t x, int32_t y, int32_t z) {
      double nc[3];
      camera_normal(act[i].gradients + 3 * bit, nc);
      const double len = std::sqrt(nc[0] * nc[0] + nc[1] * nc[1] + nc[2] * nc[2]);
      if (!(len > 0)) return false;  // no normal to judge by: no EST here
      for (int b = 0; b < 3; ++b) nc[b] /= len;
      // Orient each normal away from the eye so that sheets seen from either side compare alike.
      const double cc[3] = {x + 0.5, y + 0.5, z + 0.5};
      double v[3];
      F.proj.to_camera(cc, v);
      const double vl = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
      double ndv = (nc[0] * v[0] + nc[1] * v[1] + nc[2] * v[2]) / vl;
      if (ndv < 0) {
        for (double& q : nc) q = -q;
        ndv = -ndv;
      }
      for (int b = 0; b < 3; ++b) sum[b] += nc[b];
      ++count;
      if (ncells < 64) {
        cells_n[ncells++] = {{x, y, z}, {nc[0], nc[1], nc[2]}};
      } else {
        overflow = true;
      }
      return !(ndv < prm.grazing_cos) || add_critical(x, y, z, sc, prm);
    });
    if (!ok) return false;
  }
  if (count == 0) return false;
  const double sl = std::sqrt(sum[0] * sum[0] + sum[1] * sum[1] + sum[2] * sum[2]);
  if (sl < prm.coherence * count) return false;
  const double mean[3] = {sum[0] / sl, sum[1] / sl, sum[2] / sl};
  if (overflow) {
    // Large macro-cells: check the deviation in a second pass over all surface cells.
    for (int i = 0; i < nact; ++i) {
      const bool ok = for_each_cell(act[i], [&](int bit, int32_t x, int32_t y, int32_t z) {
        double nc[3];
        camera_normal(act[i].gradients + 3 * bit, nc);
        const double len = std::sqrt(nc[0] * nc[0] + nc[1] * nc[1] + nc[2] * nc[2]);
        const double d = std::abs(nc[0] * mean[0] + nc[1] * mean[1] + nc[2] * mean[2]) / len;
        return !(d < prm.deviation_cos) || add_critical(x, y, z, sc, prm);
      });
      if (!ok) return false;
    }
  } else {
    for (int i = 0; i < ncells; ++i) {
      const double d = cells_n[i].n[0] * mean[0] + cells_n[i].n[1] * mean[1] + cells_n[i].n[2] * mean[2];
      if (d < prm.deviation_cos && !add_critical(cells_n[i].c[0], cells_n[i].c[1], cells_n[i].c[2], sc, prm)) return false;
    }
  }
  // The screen direction from the foot of the perpendicular (the direction `mean` from the eye) to the box.
  const double bc[3] = {0.5 * (box.lo[0] + box.hi[0]), 0.5 * (box.lo[1] + box.hi[1]), 0.5 * (box.lo[2] + box.hi[2])};
  double cam_box[3];
  F.proj.to_camera(bc, cam_box);
  if (cam_box[2] <= 0) return false;
  double dx, dy;
  const double bx = F.proj.screen_x(cam_box), by = F.proj.screen_y(cam_box);
  if (mean[2] > 1e-3) {  // `mean` is in camera space: its point one unit from the eye is the foot's direction
    dx = bx - F.proj.screen_x(mean);
    dy = by - F.proj.screen_y(mean);
  } else {  // the foot lies behind the eye: the sheet recedes against its normal's screen direction
    dx = -mean[0];
    dy = mean[1];
  }
  order = scan_order_from(dx, dy);
  return true;
}

template <class T, class L>
inline bool Engine<T, L>::add_critical(int32_t x, int32_t y, int32_t z, Scratch& sc, const EstParameters& prm) {
  if (static_cast<int>(sc.critical.size()) >= prm.max_critical_rects) return false;
  Scratch::Rect r{1e300, 1e300, -1e300, -1e300};
  // The corners from the lowest one by the projection's columns (index axes in camera space).
  const double p0[3] = {double(x), double(y), double(z)};
  double c0[3];
  F.proj.to_camera(p0, c0);
  const double* m = F.proj.m;
  for (int k = 0; k < 8; ++k) {
    double c[3] = {c0[0], c0[1], c0[2]};
    for (int a = 0; a < 3; ++a)
      if ((k >> a) & 1)
        for (int row = 0; row < 3; ++row) c[row] += m[3 * row + a];
    if (c[2] <= 1e-6) return false;
    const double sx = F.proj.screen_x(c), sy = F.proj.screen_y(c);
    r.x0 = std::min(r.x0, sx);
    r.y0 = std::min(r.y0, sy);
    r.x1 = std::max(r.x1, sx);
    r.y1 = std::max(r.y1, sy);
  }
  // One pixel of slack on every side: a pixel whose centre is near the cell's projection is treated as inside.
  sc.critical.push_back({r.x0 - 1, r.y0 - 1, r.x1 + 1, r.y1 + 1});
  return true;
}

// Spelled out: clang before 17 deduces no template arguments for an aggregate (the fuzzers are built with clang).
template <class T, class L>
template <class Add, class Cast>
inline auto Engine<T, L>::est_lanes(Add add, Cast cast, const int* x, const int* y, const int& count)
    -> EstLanes<Add, Cast> {
  return {std::move(add), std::move(cast), x, y, count};
}

// EST's scan (section 5.2): the projection's open pixels line by line in `order`; a line stops at a blank pixel
// outside the critical region once it has had a hit, and hole recovery then revisits skipped pixels next to hits.
// Pixels no surface needs any more are neither cast nor counted: they cannot hit, so they neither start a line's
// hits nor stop it. The open pixels stream row after row, as without EST, through lanes of `batch_lanes` (a
// packet, or one ray at a time): every order reads the raster's spans and the open bits word by word, as
// scan_open_spans() does, and a row's pixels share packets with the next row's. A line learns its pixels'
// outcomes only when their packet is cast, so it stops up to batch_lanes - 1 pixels late, and those pixels are
// cast rather than skipped; in exchange the packets stay as full as without EST, and each pixel EST skips takes a
// lane off the frame's packets. With one lane this is the line-by-line scan of the paper exactly.
template <class T, class L>
template <class Lanes>
inline void Engine<T, L>::scan_est(ScanOrder order, bool footprint, uint32_t surfaces, int batch_lanes, Scratch& sc,
                                   Lanes& lanes) {
  const PixelRect& tile = sc.ray_rect;
  const int words = sc.open_words;
  const std::size_t grid_words = static_cast<std::size_t>(sc.gh) * static_cast<std::size_t>(words);
  const bool record = R.options.hole_fill, after_hit = R.options.est_after_hit;
  // The planes of open_bits a hit here can clear: plane 0 (a finished pixel) and those of `surfaces`.
  int planes[1 + Scene::kMaxSurfaces], nplanes = 0;
  planes[nplanes++] = 0;
  for (uint32_t m = surfaces; m; m &= m - 1) planes[nplanes++] = 1 + std::countr_zero(m);
  const std::size_t first_word = static_cast<std::size_t>((sc.gy0 - tile.y0) * words);
  if (record) {
    sc.est_hit.resize(grid_words);  // update_hits() writes it whole before recovery first reads it
    sc.est_skipped.assign(grid_words, 0);
    sc.est_open_before.resize(grid_words * static_cast<std::size_t>(nplanes));
    for (int p = 0; p < nplanes; ++p)
      std::copy_n(sc.open_bits.begin() + static_cast<std::ptrdiff_t>(sc.open_plane * static_cast<std::size_t>(planes[p]) + first_word),
                  grid_words, sc.est_open_before.begin() + static_cast<std::ptrdiff_t>(grid_words * static_cast<std::size_t>(p)));
  }
  // est_hit from the open bits: the pixels of the projection whose bit an EST cast has cleared in any plane.
  auto update_hits = [&] {
    for (std::size_t at = 0; at < grid_words; ++at) {
      uint64_t hit = 0;
      for (int p = 0; p < nplanes; ++p)
        hit |= sc.est_open_before[grid_words * static_cast<std::size_t>(p) + at] &
               ~sc.open_bits[sc.open_plane * static_cast<std::size_t>(planes[p]) + first_word + at];
      sc.est_hit[at] = hit;
    }
  };
  const bool rows = order == ScanOrder::LeftToRight || order == ScanOrder::RightToLeft;
  const bool forward = order == ScanOrder::LeftToRight || order == ScanOrder::TopToBottom;
  // A line may stop at pixel (x, y) only when no critical cell's projection lies on the rest of the line: the part
  // of the surface EST could miss lies beyond a silhouette, and the blank pixel before it is outside the
  // silhouette's own cells (a fold seen edge-on, whose far layer starts a few pixels further on).
  auto critical_ahead = [&](int x, int y) {
    const double cx = x + 0.5, cy = y + 0.5;
    for (const auto& r : sc.critical) {
      if (rows ? (cy < r.y0 || cy > r.y1) : (cx < r.x0 || cx > r.x1)) continue;
      const double at = rows ? cx : cy, lo = rows ? r.x0 : r.y0, hi = rows ? r.x1 : r.y1;
      if (forward ? hi >= at : lo <= at) return true;
    }
    return false;
  };
  // A line stops at a blank pixel with no critical cell ahead once it has had a hit: blanks before the first hit
  // are where the line enters the projection beside the sheet, not past it.
  bool any_hit = false, any_skipped = false;
  auto skip = [&](std::size_t at, uint64_t bits) {
    if (!record || !bits) return;
    sc.est_skipped[at] |= bits;
    any_skipped = true;
  };
  // Casts the filled lanes; returns the lanes that hit, and the blank ones through `blank`.
  auto cast_lanes = [&](uint32_t& blank) {
    uint32_t hits = 0;
    const uint32_t started = lanes.cast(hits);
    blank = started & ~hits;
    if (hits) any_hit = true;
    return hits;
  };
  if (rows) {
    // Only the row the stream is in when a packet fills has pixels left, so only it decides whether to stop: when
    // a blank pixel it may stop at follows its last hit. Its lanes are the packet's last ones, from `first`.
    bool row_hit = false, row_stopped = false;
    int first = 0;
    auto cast_row = [&] {
      uint32_t blank;
      const uint32_t hits = cast_lanes(blank);
      const uint32_t mine = ~((1u << first) - 1);
      first = 0;
      uint32_t after = mine;
      if (const uint32_t h = hits & mine) {
        row_hit = true;
        after = ~((2u << (31 - std::countl_zero(h))) - 1);
      }
      const uint32_t candidates = blank & mine & after;
      if (!candidates || (after_hit && !row_hit)) return;
      // The last candidate: a critical cell ahead of it is ahead of the earlier ones too.
      const int l = 31 - std::countl_zero(candidates);
      row_stopped = !critical_ahead(lanes.x[l], lanes.y[l]);
    };
    for (const RowSpans& row : sc.rows) {
      const std::size_t at = static_cast<std::size_t>((row.y - sc.gy0) * words);
      row_hit = row_stopped = false;
      first = lanes.count;
      open_words_of_row(sc, row, footprint, surfaces, !forward, [&](const Span& span, int w, uint64_t bits) {
        if (row_stopped) return skip(at + static_cast<std::size_t>(w), bits);
        while (bits) {
          const int b = forward ? std::countr_zero(bits) : 63 - std::countl_zero(bits);
          bits &= ~(uint64_t{1} << b);
          lanes.add(tile.x0 + 64 * w + b, row.y, span.axis, span.side);
          if (lanes.count == batch_lanes) {
            cast_row();
            if (row_stopped) return skip(at + static_cast<std::size_t>(w), bits);
          }
        }
      });
    }
    if (lanes.count) cast_row();
  } else {
    // Each column is a line, with a hit and a stop bit per column. A pixel is cast unless its column had stopped
    // when the pixel joined its packet, so a packet may hold a column's pixels of two rows, and a stop there is
    // again noticed late, never early.
    sc.column_hit.assign(static_cast<std::size_t>(words), 0);
    sc.column_stopped.assign(static_cast<std::size_t>(words), 0);
    auto cast_columns = [&] {
      const int count = lanes.count;
      uint32_t blank;
      const uint32_t hits = cast_lanes(blank);
      for (int l = 0; l < count; ++l) {
        if (!(((hits | blank) >> l) & 1)) continue;
        const int lx = lanes.x[l] - tile.x0;
        const uint64_t bit = uint64_t{1} << (lx & 63);
        uint64_t& column_hit = sc.column_hit[static_cast<std::size_t>(lx >> 6)];
        uint64_t& column_stopped = sc.column_stopped[static_cast<std::size_t>(lx >> 6)];
        if ((hits >> l) & 1) {
          column_hit |= bit;
          column_stopped &= ~bit;  // a hit after a stop noticed late: the line goes on, as a line cast alone would
        } else if (((column_hit & bit) || !after_hit) && !(column_stopped & bit) &&
                   !critical_ahead(lanes.x[l], lanes.y[l])) {
          column_stopped |= bit;
        }
      }
    };
    for (std::size_t ri = 0; ri < sc.rows.size(); ++ri) {
      const RowSpans& row = sc.rows[forward ? ri : sc.rows.size() - 1 - ri];
      const std::size_t at = static_cast<std::size_t>((row.y - sc.gy0) * words);
      open_words_of_row(sc, row, footprint, surfaces, false, [&](const Span& span, int w, uint64_t bits) {
        const uint64_t& stopped = sc.column_stopped[static_cast<std::size_t>(w)];
        skip(at + static_cast<std::size_t>(w), bits & stopped);
        for (bits &= ~stopped; bits; bits &= bits - 1) {
          lanes.add(tile.x0 + 64 * w + std::countr_zero(bits), row.y, span.axis, span.side);
          if (lanes.count == batch_lanes) {
            cast_columns();
            const uint64_t later = bits & (bits - 1);  // the word's pixels not yet in a packet
            skip(at + static_cast<std::size_t>(w), later & stopped);
            bits &= ~(later & stopped);
          }
        }
      });
    }
    if (lanes.count) cast_columns();
  }
  if (!record || !any_skipped) return;
  // Hole recovery: a pixel EST skipped next to one that hit this macro-cell may hide a hit of its own. Casting
  // such pixels, and again those next to every recovered hit until no new hit appears, finds each missed region
  // connected to a hit; each round's pixels go in packets. Under the first-blank rule a macro-cell without a
  // single hit may have stopped every line before its sheet: nothing to grow from, so its skipped pixels are all
  // cast.
  if (!any_hit && after_hit) return;
  sc.row_of.assign(static_cast<std::size_t>(sc.gh), -1);
  for (std::size_t ri = 0; ri < sc.rows.size(); ++ri) sc.row_of[static_cast<std::size_t>(sc.rows[ri].y - sc.gy0)] = static_cast<int>(ri);
  const bool everything = !any_hit;
  std::vector<Scratch::PixelRef>& round = sc.est_pixels;
  for (bool grew = true; grew;) {
    grew = false;
    if (!everything) update_hits();
    round.clear();
    for (int gy = 0; gy < sc.gh; ++gy)
      for (int w = 0; w < words; ++w) {
        const std::size_t at = static_cast<std::size_t>(gy * words + w);
        const uint64_t skipped = sc.est_skipped[at];
        if (!skipped) continue;
        uint64_t near = ~uint64_t{0};
        if (!everything) {  // the 8-neighbourhood of the hits
          near = 0;
          for (int r = std::max(0, gy - 1); r <= std::min(sc.gh - 1, gy + 1); ++r) {
            const std::size_t rat = static_cast<std::size_t>(r * words + w);
            const uint64_t h = sc.est_hit[rat];
            near |= h | (h << 1) | (h >> 1);
            if (w > 0) near |= sc.est_hit[rat - 1] >> 63;
            if (w + 1 < words) near |= sc.est_hit[rat + 1] << 63;
          }
        }
        uint64_t c = skipped & near;
        if (!c) continue;
        sc.est_skipped[at] &= ~c;
        const RowSpans& row = sc.rows[static_cast<std::size_t>(sc.row_of[static_cast<std::size_t>(gy)])];
        for (int k = 0; c; c &= c - 1) {
          const int x = tile.x0 + 64 * w + std::countr_zero(c);
          while (k + 1 < row.count && x >= row.spans[k].x_end) ++k;
          round.push_back({x, row.y, row.spans[k].axis, row.spans[k].side});
        }
      }
    sc.holes_detected += static_cast<int64_t>(round.size());
    auto recover = [&] {
      uint32_t blank;
      if (const uint32_t hits = cast_lanes(blank)) {
        sc.holes_filled += std::popcount(hits);
        grew = true;
      }
    };
    for (const Scratch::PixelRef& px : round) {
      lanes.add(px.x, px.y, px.axis, px.side);
      if (lanes.count == batch_lanes) recover();
    }
    if (lanes.count) recover();
  }
}

}  // namespace
}  // namespace ve::detail
