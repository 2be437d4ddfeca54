// Part of the cell-based renderer (renderer.cpp includes it once; see render/README.md): conventional first-hit ray
// casting, the baseline of section 6: each pixel's ray through the whole volume, cell by cell, without the octree.
#pragma once
#include <algorithm>
#include <type_traits>

#include "render/tile_engine.h"

namespace ve::detail {
namespace {

template <class T, class L>
template <class Real>
inline void Engine<T, L>::conventional_tile(const PixelRect& rect, Scratch& sc) {
  const IBox volume{{0, 0, 0}, {cells[0], cells[1], cells[2]}};
  const Intersection method = std::is_same_v<Real, double> ? Intersection::Exact : R.options.intersection;
  const int ns = static_cast<int>(R.surfaces.size());
  for (int y = rect.y0; y < rect.y1; ++y)
    for (int x = rect.x0; x < rect.x1; ++x) {
      const int px = y * F.width + x;
      if (R.pass_mask && !(*R.pass_mask)[static_cast<std::size_t>(px)]) continue;
      PixelState& p = R.pixels[static_cast<std::size_t>(px)];
      const Ray<Real> ray = pixel_ray<Real>(x, y);
      const Ray<float> fray = pixel_ray<float>(x, y);
      Real t_entry;
      int axis;
      int32_t c[3];
      if (!box_entry(ray, volume, t_entry, axis) || !start_cell(ray, volume, t_entry, axis, c)) continue;
      ++sc.local_rays;
      ++out.rays[static_cast<std::size_t>(px)];
      walk_cells(ray, volume, c, [&](const int32_t* cell, Real t_in, Real t_out) {
        struct Hit {
          Real t;
          int s;
        } hits[Scene::kMaxSurfaces];
        int nh = 0;
        float organ[8];
        bool have_organ = false;
        for (int si = 0; si < ns; ++si) {
          if (p.done & (1u << si)) continue;
          SurfaceRuntime& s = R.surfaces[static_cast<std::size_t>(si)];
          float cc[8];
          const float* cp = cc;
          if (!s.tree) {
            if (!have_organ) sampler.corners(nullptr, cell[0], cell[1], cell[2], organ);
            have_organ = true;
            cp = organ;
          } else {
            sampler.corners(&s.view, cell[0], cell[1], cell[2], cc);
          }
          if (!is_surface_cell(cp, s.threshold)) continue;
          CellRay<Real> cr{{ray.e[0] - cell[0], ray.e[1] - cell[1], ray.e[2] - cell[2]}, {ray.d[0], ray.d[1], ray.d[2]}};
          const auto t = intersect_cell_call<Real>(cp, static_cast<Real>(s.threshold), cr, t_in, t_out, method);
          if (t) hits[nh++] = {*t, si};
        }
        if (nh == 0) return true;
        std::sort(hits, hits + nh, [](const Hit& a, const Hit& b) { return a.t < b.t || (a.t == b.t && a.s < b.s); });
        for (int h = 0; h < nh; ++h)
          if (composite(px, R.surfaces[static_cast<std::size_t>(hits[h].s)], hits[h].s, static_cast<float>(hits[h].t),
                        cell, fray))
            return false;
        return true;
      });
    }
}

}  // namespace
}  // namespace ve::detail
