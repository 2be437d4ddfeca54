// Test support for the renderer: agreement between two frames, and small scenes and grids.
#pragma once
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>

#include "render/renderer.h"

namespace ve::testing {

struct Agreement {
  int64_t pixels = 0, id_mismatch = 0, depth_mismatch = 0, color_mismatch = 0;
  double max_depth_diff = 0;
};

inline Agreement compare(const FrameImages& a, const FrameImages& b, double depth_tol, int color_tol) {
  Agreement r;
  r.pixels = static_cast<int64_t>(a.depth.size());
  for (std::size_t i = 0; i < a.depth.size(); ++i) {
    if (a.ids[i] != b.ids[i]) ++r.id_mismatch;
    const bool fa = std::isfinite(a.depth[i]), fb = std::isfinite(b.depth[i]);
    if (fa != fb) {
      ++r.depth_mismatch;
    } else if (fa) {
      const double d = std::abs(double(a.depth[i]) - double(b.depth[i]));
      r.max_depth_diff = std::max(r.max_depth_diff, d);
      if (d > depth_tol) ++r.depth_mismatch;
    }
    for (int c = 0; c < 3; ++c)
      if (std::abs(int(a.rgb[3 * i + c]) - int(b.rgb[3 * i + c])) > color_tol) {
        ++r.color_mismatch;
        break;
      }
  }
  return r;
}

inline void expect_no_nan(const FrameImages& img) {
  for (float d : img.depth) ASSERT_FALSE(std::isnan(d));
}

inline FrameImages render(const Volume& v, const Volume* labels, const Octree& t, const Scene& s, const CameraFrame& c,
                   Method m, Intersection x = Intersection::Exact, int size = 96, FrameStats* stats = nullptr,
                   const RenderOptions& base = {}, int tile_size = 16) {
  RenderOptions o = base;
  o.method = m;
  o.intersection = x;
  o.threads = 2;
  o.tile_size = tile_size;
  Renderer r(v, labels, t, s, o);
  FrameImages img;
  img.width = size;
  img.height = size;
  const FrameStats st = r.render(c, img);
  if (stats) *stats = st;
  return img;
}

// One ray a pixel, the full --samples 4 and --samples adaptive frames of the same scene and camera (the cell method,
// exact intersections), with the adaptive frame's stats: the reference adaptive anti-aliasing is checked against.
struct SampleFrames {
  FrameImages one, full, adaptive;
  FrameStats adaptive_stats;
};
inline SampleFrames render_sample_frames(const Volume& v, const Volume* labels, const Octree& t, const Scene& s,
                                         const CameraFrame& c, int size) {
  RenderOptions one, full, adaptive;
  full.samples = adaptive.samples = 4;
  adaptive.adaptive = true;
  SampleFrames r;
  r.one = render(v, labels, t, s, c, Method::Cell, Intersection::Exact, size, nullptr, one);
  r.full = render(v, labels, t, s, c, Method::Cell, Intersection::Exact, size, nullptr, full);
  r.adaptive = render(v, labels, t, s, c, Method::Cell, Intersection::Exact, size, &r.adaptive_stats, adaptive);
  return r;
}

inline Scene one_surface(double threshold, uint32_t object = 0, float opacity = 1) {
  Scene s;
  Surface f;
  f.object = object;
  f.threshold = threshold;
  f.opacity = opacity;
  s.surfaces.push_back(f);
  return s;
}

// Cell-based and conventional casting visit the same cells with the same intersection arithmetic.
inline void expect_cell_equals_conventional(const Volume& v, const Volume* labels, const Octree& t, const Scene& s,
                                     const CameraFrame& c, int size = 96, const char* what = "") {
  const auto b = render(v, labels, t, s, c, Method::Conventional, Intersection::Exact, size);
  // Every exact setting of the cell method: no footprint, footprints from cells, half- and quarter-cells in every
  // macro-cell, and the default, which picks one of these per macro-cell by its open pixels per surface cell.
  for (int variant = 0; variant < 5; ++variant) {
    RenderOptions o;
    if (variant < 4) {
      o.footprint = variant > 0;
      o.footprint_subcells = variant == 3 ? 4 : variant;
      o.footprint_min_pixels_per_cell = o.subcell_min_pixels_per_cell = 0;
    }
    const auto a = render(v, labels, t, s, c, Method::Cell, Intersection::Exact, size, nullptr, o);
    expect_no_nan(a);
    const Agreement g = compare(a, b, 1e-4, 1);
    EXPECT_EQ(g.id_mismatch, 0) << what << ", footprint variant " << variant;
    EXPECT_EQ(g.depth_mismatch, 0) << what << ", footprint variant " << variant << ": max depth difference " << g.max_depth_diff;
    EXPECT_EQ(g.color_mismatch, 0) << what << ", footprint variant " << variant;
  }
}

inline Grid cube_grid(int64_t n, double spacing = 1.0) {
  Grid g;
  g.size = {n, n, n};
  g.spacing = {spacing, spacing, spacing};
  return g;
}

}  // namespace ve::testing
