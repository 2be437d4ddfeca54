// Part of the cell-based renderer (renderer.cpp includes it once; see render/README.md): a macro-cell: its surfaces,
// the box trimmed to their cells, its projection rasterized, occlusion culling, and the cast of its open pixels with or
// without the footprint and EST (section 5).
#pragma once
#include <bit>
#include <type_traits>

#include "render/tile_engine.h"

namespace ve::detail {
namespace {

template <class T, class L>
inline void Engine<T, L>::macro_cell(const Int3& m, uint32_t mask, const int32_t* cursor, const PixelRect& rect,
                                     Scratch& sc, int32_t& open) {
  ActiveSurface act[Scene::kMaxSurfaces];
  CellEntry locals[Scene::kMaxSurfaces];
  const std::size_t words = static_cast<std::size_t>(R.words_per_cell);
  if (sc.bits.size() < words * (Scene::kMaxSurfaces + 1)) sc.bits.resize(words * (Scene::kMaxSurfaces + 1));
  const std::size_t cells_per_macro = static_cast<std::size_t>(n) * static_cast<std::size_t>(n) * static_cast<std::size_t>(n);
  if (sc.halves.size() < cells_per_macro * Scene::kMaxSurfaces) sc.halves.resize(cells_per_macro * Scene::kMaxSurfaces);
  if (R.options.est && sc.gradients.size() < 3 * cells_per_macro * Scene::kMaxSurfaces)
    sc.gradients.resize(3 * cells_per_macro * Scene::kMaxSurfaces);
  int nact = 0;
  const CellEntry* ents[Scene::kMaxSurfaces];
  for (int si = 0; si < static_cast<int>(R.surfaces.size()); ++si) {
    if (!(mask & (1u << si))) continue;
    SurfaceRuntime& s = R.surfaces[static_cast<std::size_t>(si)];
    const std::size_t slot = s.tree ? static_cast<std::size_t>(cursor[si]) : static_cast<std::size_t>(R.octree.levels()[0].linear(m));
    const uint64_t* bits = nullptr;
    const uint64_t* halves = nullptr;
    const float* gradients = nullptr;
    float* tmp_gradients = R.options.est ? sc.gradients.data() + 3 * cells_per_macro * static_cast<std::size_t>(nact) : nullptr;
    const CellEntry* e = entry(s, slot, m, sc.bits.data() + words * static_cast<std::size_t>(nact),
                               sc.halves.data() + cells_per_macro * static_cast<std::size_t>(nact), tmp_gradients, bits,
                               halves, gradients, locals[nact]);
    if (e->empty()) {
      mask &= ~(1u << si);
      continue;
    }
    act[nact].bits = bits;
    act[nact].halves = halves;
    act[nact].gradients = gradients;
    act[nact].index = si;
    ents[nact] = e;
    ++nact;
  }
  if (nact == 0) return;
  // The union of the active surfaces' cells, and the box trimmed to it, projected.
  uint64_t* combined = sc.bits.data() + words * static_cast<std::size_t>(Scene::kMaxSurfaces);
  IBox box;
  RasterResult rr = RasterResult::Empty;
  auto trim_and_project = [&] {
    uint8_t lo[3] = {255, 255, 255}, hi[3] = {0, 0, 0};
    for (int i = 0; i < nact; ++i)
      for (int a = 0; a < 3; ++a) {
        lo[a] = std::min(lo[a], ents[i]->lo[a]);
        hi[a] = std::max(hi[a], ents[i]->hi[a]);
      }
    for (std::size_t w = 0; w < words; ++w) {
      uint64_t u = 0;
      for (int i = 0; i < nact; ++i) u |= act[i].bits[w];
      combined[w] = u;
    }
    double blo[3], bhi[3];
    for (int a = 0; a < 3; ++a) {
      box.lo[a] = m[a] * n + lo[a];
      box.hi[a] = m[a] * n + hi[a];
      blo[a] = box.lo[a];
      bhi[a] = box.hi[a];
    }
    // The trimmed box's bounding rectangle first, no pixel under it open: no projection (about 20 000 instructions;
    // this test a few hundred). Demo path frames 8-11, callgrind: one ray a pixel 0.6 % fewer instructions, adaptive
    // samples 0.5 %, frames byte-identical.
    rr = RasterResult::Empty;
    const CellBox trimmed{{box.lo[0], box.lo[1], box.lo[2]}, {box.hi[0], box.hi[1], box.hi[2]}};
    if (!open_under_node(trimmed, mask, sc)) return;
    rr = rasterize_box(F.proj, F.eye_index, blo, bhi, rect, 1e-3, sc.rows);
    if (rr == RasterResult::Fallback) {  // the eye in or at the box: the whole tile, as lines with no entry face
      for (int y = rect.y0; y < rect.y1; ++y) {
        RowSpans row;
        row.y = y;
        row.count = 1;
        row.spans[0] = {rect.x0, rect.x1, -1, 0};
        sc.rows.push_back(row);
      }
      rr = RasterResult::Clipped;
    }
    if (rr != RasterResult::Empty) grid_bounds(rect, sc);
  };
  ++sc.macro_cells;
  trim_and_project();
  if (rr == RasterResult::Empty) return;
  // Occlusion culling (front to back, so nothing here shows where a pixel is finished): the pixels under the
  // projection (the whole tile when the eye is inside or near the box) that still need surface(s) `which`.
  auto open_under = [&](uint32_t which) { return count_open(sc, sc.gx0, sc.gx0 + sc.gw, sc.gy0, sc.gy0 + sc.gh, which); };
  if (nact > 1) {  // surfaces composited already at every pixel here leave, and with them their cells
    int kept = 0;
    for (int i = 0; i < nact; ++i) {
      if (open_under(1u << act[i].index) == 0) {
        mask &= ~(1u << act[i].index);
        continue;
      }
      act[kept] = act[i];
      ents[kept++] = ents[i];
    }
    if (kept == 0) return;
    if (kept < nact) {
      nact = kept;
      trim_and_project();
      if (rr == RasterResult::Empty) return;
    }
  }
  const int open_pixels = open_under(mask);
  if (open_pixels == 0) return;
  // A pixel's local ray starts at its entry face, or wherever the ray enters the box (traversal.h); false when the
  // pixel needs none.
  auto begin_ray = [&](int x, int y, int face_axis, int face_side, int32_t start[3]) -> bool {
    const int px = y * F.width + x;
    const PixelState& p = R.pixels[static_cast<std::size_t>(px)];
    if (p.terminated || (p.done & mask) == mask) return false;
    if (!local_ray_start(tile_ray(sc, x, y), box, face_axis, face_side, start)) return false;
    ++sc.local_rays;
    ++out.rays[static_cast<std::size_t>(px)];
    return true;
  };
  // After the local ray: the tile's open bits follow what the pixel got. True when it got something (a hit).
  auto end_ray = [&](int x, int y, uint16_t done_before) {
    const PixelState& p = R.pixels[static_cast<std::size_t>(y * F.width + x)];
    if (p.terminated) {
      --open;
      close_pixel(sc, x, y, 0);
    } else if (p.done != done_before) {
      for (uint32_t d = static_cast<uint32_t>(p.done & ~done_before); d; d &= d - 1)
        close_pixel(sc, x, y, 1 + std::countr_zero(d));
      sc.open_dirty = true;
    }
    return p.done != done_before;
  };
  auto cast = [&](int x, int y, int face_axis, int face_side) -> Visit {
    int32_t start[3];
    if (!begin_ray(x, y, face_axis, face_side, start)) return Visit::NotNeeded;
    const int px = y * F.width + x;
    const uint16_t done_before = R.pixels[static_cast<std::size_t>(px)].done;
    const bool hit = local_ray(px, tile_ray(sc, x, y), box, start, m, act, nact, combined);
    end_ray(x, y, done_before);
    return hit ? Visit::Hit : Visit::Blank;
  };
  // A cast changes only its own pixel, so where the order does not matter (without EST; with it, pixels of
  // different lines) the local rays go in packets of eight (packet_walk.h), through the same cells to the same
  // hits. Not for artificial fields, which are sampled out of line anyway.
  bool packets = R.options.packets;
  for (int i = 0; i < nact; ++i) {
    const SurfaceRuntime& s = R.surfaces[static_cast<std::size_t>(act[i].index)];
    packets = packets && (!s.tree || s.view.kind != FieldKind::Volume);
  }
  PacketBatch batch;
  PacketSurface<T, L> surfaces[Scene::kMaxSurfaces];
  if (packets) packet_surfaces(act, nact, surfaces);
  // RecordHits (std::true_type for EST) also notes in batch.hits the lanes whose pixel got something; without EST
  // that would only cost.
  auto flush = [&]<class RecordHits = std::false_type>(RecordHits = {}) {
    // The packet finds its lanes' start cells itself, and says which rays entered the box. Even a packet of one
    // lane costs fewer instructions than the scalar local ray (its root refinement).
    const uint32_t started = trace_packet(batch, box, m, act, surfaces, nact, combined);
    ++sc.ray_packets;
    for (uint32_t b = started; b; b &= b - 1) {
      ++sc.local_rays;
      ++out.rays[static_cast<std::size_t>(batch.px[std::countr_zero(b)])];
    }
    if constexpr (RecordHits::value) {
      batch.hits = 0;
      for (int l = 0; l < batch.count; ++l)
        if (end_ray(batch.x[l], batch.y[l], batch.done_before[l])) batch.hits |= 1u << l;
    } else {
      for (int l = 0; l < batch.count; ++l) end_ray(batch.x[l], batch.y[l], batch.done_before[l]);
    }
    batch.count = 0;
    return started;
  };
  auto enqueue = [&](int x, int y, int face_axis, int face_side, bool flush_full = true) {
    const int px = y * F.width + x;
    const PixelState& p = R.pixels[static_cast<std::size_t>(px)];
    if (p.terminated || (p.done & mask) == mask) return;
    const int l = batch.count;
    batch.lanes[l] = {&tile_ray(sc, x, y), face_axis, face_side};
    batch.x[l] = x;
    batch.y[l] = y;
    batch.px[l] = px;
    batch.done_before[l] = p.done;
    if (++batch.count == kPacketLanes && flush_full) flush();
  };
  int sub = 0;
  if (R.options.footprint) {
    // Far macro-cells project to a few pixels but hold as many surface cells as near ones: there a local ray per
    // open pixel costs less than projecting every (sub-)cell.
    int surface_cells = 0;
    for (std::size_t w = 0; w < words; ++w) surface_cells += std::popcount(combined[w]);
    const double per_cell = static_cast<double>(open_pixels) / surface_cells;
    sub = per_cell < R.options.footprint_min_pixels_per_cell ? 0
          : per_cell < R.options.subcell_min_pixels_per_cell ? 1
                                                             : R.options.footprint_subcells;
    switch (sub) {
      case 0: break;
      case 1: footprint_rows<1>(m, box, act, nact, rr == RasterResult::Clipped, sc); break;
      case 2: footprint_rows<2>(m, box, act, nact, rr == RasterResult::Clipped, sc); break;
      default: footprint_rows<kSubcells>(m, box, act, nact, rr == RasterResult::Clipped, sc); break;
    }
  }
  ScanOrder order = ScanOrder::LeftToRight;
  // EST asked for; est_setup decides whether this macro-cell may use it.
  if (R.options.est && rr == RasterResult::Spans &&
      est_setup(m, box, act, nact, [&] { return nact == 1 ? ents[0]->one_piece : one_piece(combined, n); }, sub != 0,
                sc, order)) {
    if (packets) {
      // The lanes of the packet being filled; a cast says which lanes' rays entered the box and which of those
      // composited something (a hit).
      auto lanes = est_lanes([&](int x, int y, int axis, int side) { enqueue(x, y, axis, side, false); },
                             [&](uint32_t& hits) {
                               const uint32_t started = flush(std::true_type{});
                               hits = batch.hits;
                               return started;
                             },
                             batch.x, batch.y, batch.count);
      scan_est(order, sub != 0, mask, kPacketLanes, sc, lanes);
    } else {
      int lane_x[1], lane_y[1], count = 0;
      int8_t axis = 0, side = 0;
      auto lanes = est_lanes([&](int x, int y, int a, int sd) {
                               lane_x[0] = x;
                               lane_y[0] = y;
                               axis = static_cast<int8_t>(a);
                               side = static_cast<int8_t>(sd);
                               count = 1;
                             },
                             [&](uint32_t& hits) {
                               count = 0;
                               const Visit v = cast(lane_x[0], lane_y[0], axis, side);
                               hits = v == Visit::Hit ? 1u : 0u;
                               return v == Visit::NotNeeded ? 0u : 1u;
                             },
                             lane_x, lane_y, count);
      scan_est(order, sub != 0, mask, 1, sc, lanes);
    }
  } else if (packets) {
    scan_open_spans(sub != 0, mask, sc, enqueue);
    if (batch.count) flush();
  } else {
    scan_open_spans(sub != 0, mask, sc, cast);
  }
}

// The bounding rows and columns of the projection within the tile: the grid of build_grid().
template <class T, class L>
inline void Engine<T, L>::grid_bounds(const PixelRect& rect, Scratch& sc) {
  int gx0 = rect.x1, gx1 = rect.x0;
  for (const RowSpans& row : sc.rows) {
    gx0 = std::min(gx0, row.spans[0].x_begin);
    gx1 = std::max(gx1, row.spans[row.count - 1].x_end);
  }
  sc.gx0 = gx0;
  sc.gy0 = sc.rows.front().y;
  sc.gw = gx1 - gx0;
  sc.gh = sc.rows.back().y + 1 - sc.gy0;
}

}  // namespace
}  // namespace ve::detail
