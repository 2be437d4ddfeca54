// Part of the cell-based renderer (renderer.cpp includes it once; see render/README.md): the octree traversed per tile,
// front to back, culled by the tile's frustum and by the pixels already finished (section 5).
#pragma once
#include <bit>
#include <cmath>
#include <limits>

#include "render/tile_engine.h"

namespace ve::detail {
namespace {

template <class T, class L>
inline void Engine<T, L>::cell_tile(const PixelRect& rect, Scratch& sc, int32_t& open) {
  tile_rays(rect, sc);
  reset_open(rect, static_cast<int>(R.surfaces.size()), sc);
  if (sc.pass_pixels) {
    // A sample pass of adaptive anti-aliasing: only the marked pixels are open (the others were finished before the
    // passes, list_pass_pixels), so occlusion culling leaves every macro-cell that covers none of them.
    std::fill_n(sc.open_bits.begin(), sc.open_plane, uint64_t{0});
    for (int32_t k = 0; k < sc.pass_pixel_count; ++k) {
      const int32_t px = sc.pass_pixels[k];
      const int lx = px % F.width - rect.x0, ly = px / F.width - rect.y0;
      sc.open_bits[static_cast<std::size_t>(ly * sc.open_words + lx / 64)] |= uint64_t{1} << (lx % 64);
    }
    open = sc.pass_pixel_count;
  }
  Plane planes[5];
  tile_planes(rect, planes);
  uint32_t mask = 0;
  int32_t cursor[Scene::kMaxSurfaces];
  for (int si = 0; si < static_cast<int>(R.surfaces.size()); ++si) {
    const SurfaceRuntime& s = R.surfaces[static_cast<std::size_t>(si)];
    if (s.tree && s.tree->nodes.empty()) continue;
    mask |= 1u << si;
    cursor[si] = 0;
  }
  if (mask) traverse(R.octree.top_level(), {0, 0, 0}, mask, cursor, planes, rect, sc, open);
}

template <class T, class L>
inline void Engine<T, L>::tile_planes(const PixelRect& rect, Plane planes[5]) const {
  const PixelCamera& cam = F.cam;
  // The tile's edges where this pass's rays go (FrameContext::shift_x, shift_y).
  const double kx0 = (2.0 * (rect.x0 + F.shift_x) / F.width - 1.0) * cam.tan_half * cam.aspect;
  const double kx1 = (2.0 * (rect.x1 + F.shift_x) / F.width - 1.0) * cam.tan_half * cam.aspect;
  const double ky0 = (1.0 - 2.0 * (rect.y0 + F.shift_y) / F.height) * cam.tan_half;
  const double ky1 = (1.0 - 2.0 * (rect.y1 + F.shift_y) / F.height) * cam.tan_half;
  // Camera-space half-spaces (X, Y, Z along r, u, f) that contain the tile's rays.
  const double cp[5][3] = {{1, 0, -kx0}, {-1, 0, kx1}, {0, -1, ky0}, {0, 1, -ky1}, {0, 0, 1}};
  for (int p = 0; p < 5; ++p) {
    // camera coordinate = proj.m * index + proj.b  =>  plane in index space: (cp . m) . index + cp . b
    const double* m = F.proj.m;
    for (int a = 0; a < 3; ++a) planes[p].n[a] = cp[p][0] * m[a] + cp[p][1] * m[3 + a] + cp[p][2] * m[6 + a];
    planes[p].d = cp[p][0] * F.proj.b[0] + cp[p][1] * F.proj.b[1] + cp[p][2] * F.proj.b[2];
    // A small slack so that boxes touching a tile edge are never culled by rounding.
    const double nl = std::sqrt(planes[p].n[0] * planes[p].n[0] + planes[p].n[1] * planes[p].n[1] + planes[p].n[2] * planes[p].n[2]);
    planes[p].d += 1e-6 * nl;
  }
}

template <class T, class L>
inline void Engine<T, L>::traverse(int level, const Int3& c, uint32_t mask, const int32_t* parent_cursor,
                                   const Plane* planes, const PixelRect& rect, Scratch& sc, int32_t& open) {
  // Surfaces that every pixel of the tile has finished with (a semi-transparent wall composited everywhere, say)
  // leave the traversal: their macro-cells are not even projected.
  if (sc.open_dirty) update_open_mask(sc);
  mask &= sc.open_mask;
  if (open <= 0 || !mask) return;
  const CellBox cb = R.octree.node_cells(level, c);
  if (cb.empty()) return;
  // Frustum culling: the box entirely behind one of the tile's planes.
  const double cx[3] = {0.5 * (cb.lo[0] + cb.hi[0]), 0.5 * (cb.lo[1] + cb.hi[1]), 0.5 * (cb.lo[2] + cb.hi[2])};
  const double hx[3] = {0.5 * (cb.hi[0] - cb.lo[0]), 0.5 * (cb.hi[1] - cb.lo[1]), 0.5 * (cb.hi[2] - cb.lo[2])};
  for (int p = 0; p < 5; ++p) {
    const Plane& pl = planes[p];
    const double dist = pl.n[0] * cx[0] + pl.n[1] * cx[1] + pl.n[2] * cx[2] + pl.d;
    const double rad = std::abs(pl.n[0]) * hx[0] + std::abs(pl.n[1]) * hx[1] + std::abs(pl.n[2]) * hx[2];
    if (dist + rad < 0) return;
  }
  const auto& lv = R.octree.levels()[static_cast<std::size_t>(level)];
  const int64_t node = lv.offset + lv.linear(c);
  const float omin = static_cast<float>(organ_ranges[2 * node]), omax = static_cast<float>(organ_ranges[2 * node + 1]);
  int32_t cursor[Scene::kMaxSurfaces];
  for (int si = 0; si < static_cast<int>(R.surfaces.size()); ++si) {
    if (!(mask & (1u << si))) continue;
    const SurfaceRuntime& s = R.surfaces[static_cast<std::size_t>(si)];
    bool active;
    if (!s.tree) {
      active = omin <= s.threshold && s.threshold < omax;
    } else {
      cursor[si] = parent_cursor[si];
      const ObjectNode& on = s.tree->nodes[static_cast<std::size_t>(cursor[si])];
      active = on.min <= s.threshold && s.threshold < on.max;
    }
    if (!active) mask &= ~(1u << si);
  }
  if (!mask) return;
  if (!open_under_node(cb, mask, sc)) return;
  if (level == 0) {
    macro_cell(c, mask, cursor, rect, sc, open);
    return;
  }
  const int32_t half = n << (level - 1);
  int eye_side = 0;
  for (int a = 0; a < 3; ++a)
    if (F.eye_index[a] >= static_cast<double>((2 * c[a] + 1) * half)) eye_side |= 1 << a;
  const auto& down = R.octree.levels()[static_cast<std::size_t>(level - 1)];
  for (int i = 0; i < 8; ++i) {
    const int b = i ^ eye_side;
    const Int3 cc{2 * c[0] + (b & 1), 2 * c[1] + ((b >> 1) & 1), 2 * c[2] + ((b >> 2) & 1)};
    if (cc[0] >= down.dims[0] || cc[1] >= down.dims[1] || cc[2] >= down.dims[2]) continue;
    uint32_t child_mask = mask;
    int32_t child_cursor[Scene::kMaxSurfaces];
    for (int si = 0; si < static_cast<int>(R.surfaces.size()); ++si) {
      if (!(mask & (1u << si))) continue;
      const SurfaceRuntime& s = R.surfaces[static_cast<std::size_t>(si)];
      if (!s.tree) continue;
      const ObjectNode& on = s.tree->nodes[static_cast<std::size_t>(cursor[si])];
      if (!(on.child_mask & (1u << b))) {
        child_mask &= ~(1u << si);
        continue;
      }
      child_cursor[si] = static_cast<int32_t>(on.first_child + std::popcount(static_cast<unsigned>(on.child_mask & ((1u << b) - 1))));
    }
    if (child_mask) traverse(level - 1, cc, child_mask, child_cursor, planes, rect, sc, open);
  }
}

// Hierarchical occlusion culling: false when no pixel under the node's projection still needs one of `surfaces`
// (everything there finished in front of it), so that neither the node's macro-cells nor their projections are
// made. In the background scene four in ten macro-cells that reach the raster turned out to lie wholly behind
// finished pixels. The bounding rectangle of the projected corners holds the projection of a box in front of the
// eye; a node reaching behind the eye plane is kept.
template <class T, class L>
inline bool Engine<T, L>::open_under_node(const CellBox& cb, uint32_t surfaces, const Scratch& sc) const {
  double x0 = std::numeric_limits<double>::infinity(), y0 = x0, x1 = -x0, y1 = -x0;
  for (int k = 0; k < 8; ++k) {
    const double p[3] = {double((k & 1) ? cb.hi[0] : cb.lo[0]), double((k & 2) ? cb.hi[1] : cb.lo[1]),
                         double((k & 4) ? cb.hi[2] : cb.lo[2])};
    double q[3];
    F.proj.to_camera(p, q);
    if (!(q[2] > 1e-6)) return true;
    const double sx = F.proj.screen_x(q), sy = F.proj.screen_y(q);
    x0 = std::min(x0, sx);
    x1 = std::max(x1, sx);
    y0 = std::min(y0, sy);
    y1 = std::max(y1, sy);
  }
  // Pixels whose centres fall inside, and one more on every side for rounding.
  const auto first = [](double v) { return static_cast<int>(std::max(-1e6, std::ceil(v - 0.5))) - 1; };
  const auto last = [](double v) { return static_cast<int>(std::min(1e6, std::floor(v - 0.5))) + 1; };
  return count_open(sc, first(x0), last(x1) + 1, first(y0), last(y1) + 1, surfaces, 1) > 0;
}

}  // namespace
}  // namespace ve::detail
