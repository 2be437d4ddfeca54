// Part of the cell-based renderer (renderer.cpp includes it once; see render/README.md): shading a hit (Phong with a
// head light, section 5) and compositing it front to back, with the composite view's cues: view-dependent opacity,
// depth cueing, and the distance of opaque objects behind the wall (and their tint by it). All of it is work at
// hits, none of it in the cell walk.
#pragma once
#include <algorithm>
#include <cmath>

#include "render/tile_engine.h"

namespace ve::detail {
namespace {

// The central-difference gradients at the corners of cell c of the surface's field, from the thread's cache.
template <class T, class L>
inline const Float4* Engine<T, L>::cached_corner_gradients(const SurfaceRuntime& s, const int32_t c[3]) {
  const int64_t cell = c[0] + int64_t(cells[0]) * (c[1] + int64_t(cells[1]) * c[2]);
  const int64_t key = cell * 65536 + s.object_id;
  // Neighbouring cells within 16 x 8 x 8 map to distinct entries (kGradientCacheSize).
  const std::size_t slot = static_cast<std::size_t>((c[0] & 15) | ((c[1] & 7) << 4) | ((c[2] & 7) << 7));
  Scratch::CachedGradients& e = scratch->gradient_cache[slot];
  if (e.key != key) {
    float g[8][3];
    sampler.corner_gradients(s.field(), c[0], c[1], c[2], g);
    for (int k = 0; k < 8; ++k) e.g[k] = Float4{g[k][0], g[k][1], g[k][2], 0.f};
    e.key = key;
  }
  return e.g;
}

// Phong with a head light (section 5). The world normal is W^T g for the index gradient g and the world-to-index
// matrix W, and n . d_world = g . (W d_world) = g . d for the ray's index-space direction d (index units per mm
// along a unit world direction), so the world direction itself is never needed.
// Returns the table index of |n . d| (Renderer::Impl::kLut entries), which view-dependent opacity reads too.
template <class T, class L>
inline std::size_t Engine<T, L>::shade(const SurfaceRuntime& s, const float base[3], const int32_t c[3], float fx,
                                       float fy, float fz, const float d[3], float rgb[3]) {
  const Float4* gc = cached_corner_gradients(s, c);
  // Trilinear, as seven lerps of whole gradients: x along the four edges, then y, then z.
  const Float4 x00 = gc[0] + fx * (gc[1] - gc[0]), x10 = gc[2] + fx * (gc[3] - gc[2]);
  const Float4 x01 = gc[4] + fx * (gc[5] - gc[4]), x11 = gc[6] + fx * (gc[7] - gc[6]);
  const Float4 y0 = x00 + fy * (x10 - x00), y1 = x01 + fy * (x11 - x01);
  const Float4 gv = y0 + fz * (y1 - y0);
  const float g[3] = {gv[0], gv[1], gv[2]};
  const float* m = F.w2i_f;
  float nw[3];
  for (int b = 0; b < 3; ++b) nw[b] = m[b] * g[0] + m[3 + b] * g[1] + m[6 + b] * g[2];
  const float len2 = nw[0] * nw[0] + nw[1] * nw[1] + nw[2] * nw[2];
  float ndl = 1.0f;
  if (len2 > 0) ndl = std::min(1.0f, std::abs(g[0] * d[0] + g[1] * d[1] + g[2] * d[2]) / std::sqrt(len2));
  const Light& l = R.scene.light;
  const float diffuse = l.ambient + l.diffuse * ndl;
  const std::size_t at = static_cast<std::size_t>(ndl * (Renderer::Impl::kLut - 1) + 0.5f);
  const float spec = R.specular_lut[at];
  for (int a = 0; a < 3; ++a) rgb[a] = std::min(1.0f, base[a] * diffuse + spec);
  return at;
}

template <class T, class L>
inline bool Engine<T, L>::composite(int px, SurfaceRuntime& s, int sidx, float t, const int32_t c[3],
                                    const Ray<float>& ray) {
  PixelState& p = R.pixels[static_cast<std::size_t>(px)];
  const float fx = ray.e[0] + t * ray.d[0] - c[0], fy = ray.e[1] + t * ray.d[1] - c[1],
              fz = ray.e[2] + t * ray.d[2] - c[2];
  const std::size_t pi = static_cast<std::size_t>(px);
  const bool opaque = s.opaque;
  // The first opaque hit behind the wall: its distance behind it, and the frame's nearest (lowest pixel on ties).
  const float* base = s.color;
  float tinted[3];
  if (opaque && p.crossed_wall) {
    const float behind = t - p.wall_t;
    out.behind_wall[pi] = behind;
    ++scratch->behind_wall_pixels;
    if (scratch->nearest_behind_wall_pixel < 0 || behind < scratch->nearest_behind_wall ||
        (behind == scratch->nearest_behind_wall && px < scratch->nearest_behind_wall_pixel)) {
      scratch->nearest_behind_wall = behind;
      scratch->nearest_behind_wall_pixel = px;
      scratch->nearest_behind_wall_surface = sidx;
    }
    if (R.wall_opening) {
      const float u = std::clamp((behind - R.opening_reach) / R.opening_fade, 0.f, 1.f);
      p.openness = 1 - u * u * (3 - 2 * u);
    }
    if (R.tint && behind < R.tint_far) {
      const float w = std::min(1.0f, (R.tint_far - behind) * R.tint_scale);
      for (int k = 0; k < 3; ++k) tinted[k] = s.color[k] * (1 - w) + R.tint_color[k] * w;
      base = tinted;
    }
  }
  float rgb[3];
  const std::size_t at =
      shade(s, base, c, std::clamp(fx, 0.f, 1.f), std::clamp(fy, 0.f, 1.f), std::clamp(fz, 0.f, 1.f), ray.d, rgb);
  if (R.depth_cue) {
    const float f = std::clamp((t - R.cue_near) * R.cue_scale, 0.f, 1.f);
    for (int k = 0; k < 3; ++k) rgb[k] = rgb[k] * (1 - f) + R.background[k] * f;
  }
  ++scratch->surface_pixels[sidx];
  if (sidx == R.wall_surface) {  // composite() sees each surface's first crossing of a pixel only
    out.wall_cell[pi] = c[0] + int64_t(cells[0]) * (c[1] + int64_t(cells[1]) * c[2]);
    out.wall_t[pi] = t;
    out.wall_facing[pi] = static_cast<uint16_t>(at);
  }
  if (s.tree && s.view.kind == FieldKind::Masked && sampler.labels && on_mask_boundary(s, c))
    ++scratch->mask_boundary_pixels[sidx];
  const float opacity = s.opacity_lut.empty() ? s.opacity : s.opacity_lut[at];
  const float a = opacity * (1 - p.alpha);
  for (int k = 0; k < 3; ++k) p.rgb[k] += a * rgb[k];
  p.alpha += a;
  p.done = static_cast<uint16_t>(p.done | (1u << sidx));
  if (!opaque && !p.crossed_wall) {
    p.crossed_wall = 1;
    p.wall_t = t;
    // Closed, the wall's own lit colour fills all that its opacity left for what lies behind it.
    if (R.wall_opening)
      for (int k = 0; k < 3; ++k) p.closed_rgb[k] = p.rgb[k] + (1 - p.alpha) * rgb[k];
  }
  if (out.ids[pi] == FrameImages::kNoObject) out.ids[pi] = s.object_id;
  if (!std::isfinite(out.depth[pi]) && (opaque || R.options.depth_any)) out.depth[pi] = t;
  if (opaque || p.alpha >= kOpaqueAlpha) {
    p.terminated = 1;
    return true;
  }
  return false;
}

// A masked object's cell whose crossing the mask made: a corner outside the label where the scan itself is at or
// above the threshold (inside the label the field is the scan; outside, the scan clamped to the floor). Where two
// objects genuinely touch this counts too: the statistic says how much of an object the mask drew, not why.
template <class T, class L>
inline bool Engine<T, L>::on_mask_boundary(const SurfaceRuntime& s, const int32_t c[3]) const {
  for (int k = 0; k < 8; ++k) {
    const int64_t idx = sampler.index(c[0] + (k & 1), c[1] + ((k >> 1) & 1), c[2] + ((k >> 2) & 1));
    if (static_cast<uint32_t>(sampler.labels[idx]) != s.view.label && static_cast<float>(sampler.scan[idx]) >= s.threshold)
      return true;
  }
  return false;
}

}  // namespace
}  // namespace ve::detail
