// Rasterization of a macro-cell's projection (paper section 5.1): the visible faces of the box, the silhouette
// bounding each scan line, and the frontier lines splitting it into the faces through which the local rays enter.
#pragma once
#include <cstdint>
#include <vector>

namespace ve {

// index -> camera coordinates (along r, u, f): cam = m * p + b, and the screen mapping of camera coordinates.
struct Projection {
  double m[9], b[3];
  double sx_scale, sy_scale;  // screen_x = (X / Z) * sx_scale + width / 2, screen_y = height / 2 - (Y / Z) * sy_scale
  int width, height;
  // A sub-pixel sample's offset (pixels, x right, y down): the screen moves by -shift so that pixel centres x + 0.5
  // stay where this pass's rays go. In brackets, so that the sum is loop-invariant and shift 0 changes no bit.
  double shift_x = 0, shift_y = 0;
  void to_camera(const double p[3], double out[3]) const {
    for (int r = 0; r < 3; ++r) out[r] = m[3 * r] * p[0] + m[3 * r + 1] * p[1] + m[3 * r + 2] * p[2] + b[r];
  }
  double screen_x(const double c[3]) const { return c[0] / c[2] * sx_scale + (0.5 * width - shift_x); }
  double screen_y(const double c[3]) const { return (0.5 * height - shift_y) - c[1] / c[2] * sy_scale; }
};

// Camera depth (mm) at or below which a point counts as on or behind the eye plane: the raster (and the
// renderer's footprint) project only points deeper than this.
constexpr double kNearEyeDepth = 1e-6;

struct PixelRect {
  int x0, y0, x1, y1;  // [x0, x1) x [y0, y1)
};

// A run of pixels on one scan line whose rays enter the box through one face (axis, side 0 = lower plane).
struct Span {
  int x_begin, x_end;  // [x_begin, x_end)
  int8_t axis, side;
};

struct RowSpans {
  int y;
  int count;
  Span spans[3];
};

enum class RasterResult {
  Empty,     // the projection covers no pixel centre of the rectangle
  Spans,     // rows filled in
  Clipped,   // the box crosses the eye plane: rows filled in, one span each, with no entry face (axis -1)
  Fallback,  // the eye is inside the box or all but on it: test every pixel's ray instead
};

// Projects box [lo, hi] (index coordinates) seen from `eye` (index coordinates) and fills `rows` with the pixels of
// `rect` whose centres fall inside the projection, each tagged with its entry face (none for a box across the eye
// plane, whose projection is that of its part in front of the eye). `margin` widens every span
// by that many pixels to absorb rounding (the caster rejects rays that then miss the box).
RasterResult rasterize_box(const Projection& proj, const double eye[3], const double lo[3], const double hi[3],
                           const PixelRect& rect, double margin, std::vector<RowSpans>& rows);

}  // namespace ve
