// Part of the cell-based renderer (renderer.cpp includes it once; see render/README.md): the tile's pixel rays, and one
// local ray through a macro-cell's trimmed box, one at a time or eight in a packet (section 5).
#pragma once
#include <algorithm>

#include "render/tile_engine.h"

namespace ve::detail {
namespace {

template <class T, class L>
template <class Real>
inline Ray<Real> Engine<T, L>::ray_at_offsets(double a, double b) const {
  const double inv_length = 1.0 / std::sqrt(1.0 + a * a + b * b);
  double d[3];
  for (int r = 0; r < 3; ++r) d[r] = (F.f_index[r] + a * F.r_index[r] + b * F.u_index[r]) * inv_length;
  return make_ray<Real>(F.eye_index, d);
}

// A tile's pixel rays, made once per tile: a pixel gets local rays from several macro-cells. The column offsets
// are worked out once per tile (each has a division), giving the same rays as pixel_ray.
template <class T, class L>
inline void Engine<T, L>::tile_rays(const PixelRect& rect, Scratch& sc) const {
  sc.ray_rect = rect;
  const int w = rect.x1 - rect.x0;
  sc.rays.resize(static_cast<std::size_t>(w * (rect.y1 - rect.y0)));
  sc.column_offsets.resize(static_cast<std::size_t>(w));
  for (int x = rect.x0; x < rect.x1; ++x) sc.column_offsets[static_cast<std::size_t>(x - rect.x0)] = F.cam.offset_r(x + F.shift_x);
  if (sc.pass_pixels) {  // a sample pass of adaptive anti-aliasing casts only its marked pixels
    for (int32_t k = 0; k < sc.pass_pixel_count; ++k) {
      const int x = sc.pass_pixels[k] % F.width, y = sc.pass_pixels[k] / F.width;
      sc.rays[static_cast<std::size_t>((y - rect.y0) * w + x - rect.x0)] =
          ray_at_offsets<float>(sc.column_offsets[static_cast<std::size_t>(x - rect.x0)], F.cam.offset_u(y + F.shift_y));
    }
    return;
  }
  for (int y = rect.y0; y < rect.y1; ++y) {
    const double b = F.cam.offset_u(y + F.shift_y);
    Ray<float>* row = &sc.rays[static_cast<std::size_t>((y - rect.y0) * w)];
    for (int i = 0; i < w; ++i) row[i] = ray_at_offsets<float>(sc.column_offsets[static_cast<std::size_t>(i)], b);
  }
}

template <class T, class L>
inline const Ray<float>& Engine<T, L>::tile_ray(const Scratch& sc, int x, int y) const {
  return sc.rays[static_cast<std::size_t>((y - sc.ray_rect.y0) * (sc.ray_rect.x1 - sc.ray_rect.x0) + (x - sc.ray_rect.x0))];
}

// One surface's cell on a local ray: its corners, the intersection and, at a hit, the compositing. False ends the
// local ray: the pixel is finished, or has this surface composited, so nothing else here is for it.
template <class T, class L>
template <class Corners>
inline bool Engine<T, L>::single_surface_cell(int px, SurfaceRuntime& s, int si, const Ray<float>& ray,
                                              const int32_t* c, float t_in, float t_out, Corners&& corners,
                                              bool& any_hit) {
  if (!(t_out > t_in)) return true;
  float cc[8];
  corners(c, cc);
  const CellRay<float> cr{{ray.e[0] - c[0], ray.e[1] - c[1], ray.e[2] - c[2]}, {ray.d[0], ray.d[1], ray.d[2]}};
  const auto t = intersect_cell<float>(cc, s.threshold, cr, t_in, t_out, R.options.intersection);
  if (!t) return true;
  any_hit = true;
  composite(px, s, si, *t, c, ray);
  return false;
}

// Returns true when the ray hit anything in this box.
template <class T, class L>
inline bool Engine<T, L>::local_ray(int px, const Ray<float>& ray, const IBox& box, int32_t start[3], const Int3& m,
                                    const ActiveSurface* act, int nact, const uint64_t* combined) {
  PixelState& p = R.pixels[static_cast<std::size_t>(px)];
  bool any_hit = false;
  // The cell's bit in the macro-cell's masks, stepped along with the walk.
  const int32_t strides[3] = {1, n, n * n};
  const int32_t bit0 = (start[0] - m[0] * n) + n * ((start[1] - m[1] * n) + n * (start[2] - m[2] * n));
  if (nact == 1) {
    // The commonest case, one surface in the macro-cell (everywhere in the wall scene): the surface-cell test and
    // the corners in the loop itself, no per-cell call or bookkeeping (10 % fewer instructions a wall frame than
    // going through surface_cell); the arithmetic is surface_cell's and the conventional caster's.
    const int si = act[0].index;
    if (p.done & (1u << si)) return false;
    SurfaceRuntime& s = R.surfaces[static_cast<std::size_t>(si)];
    auto walk = [&](auto&& corners) {
      walk_cells_indexed(ray, box, start, strides, bit0, [&](const int32_t* c, int32_t bit, float t_in, float t_out) {
        if (!((combined[bit >> 6] >> (bit & 63)) & 1)) return true;
        return single_surface_cell(px, s, si, ray, c, t_in, t_out, corners, any_hit);
      });
    };
    if (!s.tree)
      walk([&](const int32_t* c, float* cc) { sampler.organ_corners(c[0], c[1], c[2], cc); });
    else
      walk([&](const int32_t* c, float* cc) { sampler.corners(&s.view, c[0], c[1], c[2], cc); });
    return any_hit;
  }
  // The hot loop only tests the union of the surfaces' cell masks; everything else is out of line.
  walk_cells_indexed(ray, box, start, strides, bit0, [&](const int32_t* c, int32_t bit, float t_in, float t_out) {
    if (!((combined[bit >> 6] >> (bit & 63)) & 1)) return true;
    return surface_cell(px, p, ray, c, t_in, t_out, bit, act, nact, any_hit);
  });
  return any_hit;
}

// Intersects every live surface of cell c and composites the hits in depth order; false ends the local ray. Only
// for macro-cells with several surfaces: local_ray handles one surface in its own loop.
template <class T, class L>
bool Engine<T, L>::surface_cell(int px, PixelState& p, const Ray<float>& ray, const int32_t* c, float t_in, float t_out,
                                int bit, const ActiveSurface* act, int nact, bool& any_hit) {
  if (!(t_out > t_in)) return true;
  struct Hit {
    float t;
    int s;
  } hits[Scene::kMaxSurfaces];
  int nh = 0;
  float corners_organ[8];
  bool have_organ = false, live = false;
  for (int i = 0; i < nact; ++i) {
    const ActiveSurface& as = act[i];
    const int si = as.index;
    if (p.done & (1u << si)) continue;
    live = true;
    if (!((as.bits[bit >> 6] >> (bit & 63)) & 1)) continue;
    SurfaceRuntime& s = R.surfaces[static_cast<std::size_t>(si)];
    float cc[8];
    const float* cp = cc;
    if (!s.tree) {
      if (!have_organ) sampler.corners(nullptr, c[0], c[1], c[2], corners_organ);
      have_organ = true;
      cp = corners_organ;
    } else {
      sampler.corners(&s.view, c[0], c[1], c[2], cc);
    }
    CellRay<float> cr{{ray.e[0] - c[0], ray.e[1] - c[1], ray.e[2] - c[2]}, {ray.d[0], ray.d[1], ray.d[2]}};
    const auto t = intersect_cell<float>(cp, s.threshold, cr, t_in, t_out, R.options.intersection);
    if (t) hits[nh++] = {*t, si};
  }
  if (!live) return false;
  if (nh == 0) return true;
  for (int i = 1; i < nh; ++i)  // a handful at most: insertion sort by depth, then surface order
    for (int j = i; j > 0 && (hits[j].t < hits[j - 1].t || (hits[j].t == hits[j - 1].t && hits[j].s < hits[j - 1].s)); --j)
      std::swap(hits[j], hits[j - 1]);
  any_hit = true;
  for (int h = 0; h < nh; ++h)
    if (composite(px, R.surfaces[static_cast<std::size_t>(hits[h].s)], hits[h].s, hits[h].t, c, ray)) return false;
  for (int i = 0; i < nact; ++i)
    if (!(p.done & (1u << act[i].index))) return true;
  return false;
}

// The packets' view of the macro-cell's surfaces.
template <class T, class L>
inline void Engine<T, L>::packet_surfaces(const ActiveSurface* act, int nact, PacketSurface<T, L>* surfaces) const {
  for (int i = 0; i < nact; ++i) {
    const SurfaceRuntime& s = R.surfaces[static_cast<std::size_t>(act[i].index)];
    PacketSurface<T, L>& ps = surfaces[i];
    ps.mask = act[i].bits;
    ps.iso = s.threshold;
    ps.field.scan = sampler.scan;
    ps.field.sy = sampler.sy;
    ps.field.sz = sampler.sz;
    ps.field.voxels = sampler.size[0] * sampler.size[1] * sampler.size[2];
    if (!s.tree) continue;
    ps.field.object = true;
    ps.field.labels = sampler.labels;
    ps.field.label = s.view.label;
    ps.field.lift = s.view.kind == FieldKind::Lifted ? s.view.offset : 0.0f;
    ps.field.floor = s.view.floor;
  }
}

// The rays of `batch` that entered the box, as bits.
template <class T, class L>
inline uint32_t Engine<T, L>::trace_packet(PacketBatch& batch, const IBox& box, const Int3& m, const ActiveSurface* act,
                                           const PacketSurface<T, L>* surfaces, int nact, const uint64_t* combined) {
  const int32_t origin[3] = {m[0] * n, m[1] * n, m[2] * n}, strides[3] = {1, n, n * n};
  bool any_hit = false;  // the cell visits'; the packet's callers take each pixel's outcome from its state
  const bool roots = R.options.intersection == Intersection::Exact;
  if (nact > 1)
    return walk_packet(
        batch.lanes, batch.count, box, origin, strides, combined, surfaces, nact, false,
        [&](int lane, const int32_t* c, int32_t bit, float t_in, float t_out) {
          PixelState& p = R.pixels[static_cast<std::size_t>(batch.px[lane])];
          return surface_cell(batch.px[lane], p, *batch.lanes[lane].ray, c, t_in, t_out, bit, act, nact, any_hit);
        },
        [](int, const int32_t*, float) {});
  const int si = act[0].index;
  SurfaceRuntime& s = R.surfaces[static_cast<std::size_t>(si)];
  auto trace = [&](auto&& corners) {
    return walk_packet(
        batch.lanes, batch.count, box, origin, strides, combined, surfaces, 1, roots,
        [&](int lane, const int32_t* c, int32_t, float t_in, float t_out) {
          return single_surface_cell(batch.px[lane], s, si, *batch.lanes[lane].ray, c, t_in, t_out, corners, any_hit);
        },
        [&](int lane, const int32_t* c, float t) { composite(batch.px[lane], s, si, t, c, *batch.lanes[lane].ray); });
  };
  if (!s.tree) return trace([&](const int32_t* c, float* cc) { sampler.organ_corners(c[0], c[1], c[2], cc); });
  return trace([&](const int32_t* c, float* cc) { sampler.corners(&s.view, c[0], c[1], c[2], cc); });
}

}  // namespace
}  // namespace ve::detail
