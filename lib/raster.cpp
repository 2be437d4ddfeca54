#include "raster.h"

#include <algorithm>
#include <cmath>

namespace ve {

namespace {
constexpr double kNearZ = 1e-6;  // mm in front of the eye below which a corner counts as crossing the eye plane
}

RasterResult rasterize_box(const Projection& proj, const double eye[3], const double lo[3], const double hi[3],
                           const PixelRect& rect, double margin, std::vector<RowSpans>& rows) {
  rows.clear();
  bool inside = true;
  for (int a = 0; a < 3; ++a)
    if (eye[a] < lo[a] || eye[a] > hi[a]) inside = false;
  if (inside) return RasterResult::Fallback;

  // Corners: bit a of the index selects hi on axis a.
  double sx[8], sy[8];
  double ymin = 1e300, ymax = -1e300;
  for (int c = 0; c < 8; ++c) {
    const double p[3] = {(c & 1) ? hi[0] : lo[0], (c & 2) ? hi[1] : lo[1], (c & 4) ? hi[2] : lo[2]};
    double cam[3];
    proj.to_camera(p, cam);
    if (cam[2] <= kNearZ) return RasterResult::Fallback;
    sx[c] = proj.screen_x(cam);
    sy[c] = proj.screen_y(cam);
    ymin = std::min(ymin, sy[c]);
    ymax = std::max(ymax, sy[c]);
  }
  const int row0 = std::max(rect.y0, static_cast<int>(std::ceil(ymin - 0.5 - margin)));
  const int row1 = std::min(rect.y1 - 1, static_cast<int>(std::floor(ymax - 0.5 + margin)));
  if (row0 > row1) return RasterResult::Empty;

  // The visible faces: at most one per axis, on the side of the eye. Each face's quad is listed in cyclic order.
  struct Face {
    int8_t axis, side;
    int corner[4];
  };
  Face faces[3];
  int nfaces = 0;
  for (int a = 0; a < 3; ++a) {
    int side;
    if (eye[a] < lo[a]) {
      side = 0;
    } else if (eye[a] > hi[a]) {
      side = 1;
    } else {
      continue;
    }
    const int b = (a + 1) % 3, c = (a + 2) % 3;
    const int base = side << a;
    Face f{static_cast<int8_t>(a), static_cast<int8_t>(side), {base, base | (1 << b), base | (1 << b) | (1 << c), base | (1 << c)}};
    faces[nfaces++] = f;
  }

  for (int y = row0; y <= row1; ++y) {
    const double yc = y + 0.5;
    RowSpans row;
    row.y = y;
    row.count = 0;
    struct Interval {
      double a, b;
      int face;
    } iv[3];
    int niv = 0;
    for (int f = 0; f < nfaces; ++f) {
      double xa = 1e300, xb = -1e300;
      bool any = false;
      for (int e = 0; e < 4; ++e) {
        const int p = faces[f].corner[e], q = faces[f].corner[(e + 1) & 3];
        const double y0 = sy[p], y1 = sy[q];
        const double ylo = std::min(y0, y1) - margin, yhi = std::max(y0, y1) + margin;
        if (yc < ylo || yc > yhi) continue;
        double x;
        if (std::abs(y1 - y0) < 1e-12) {
          xa = std::min({xa, sx[p], sx[q]});
          xb = std::max({xb, sx[p], sx[q]});
          any = true;
          continue;
        }
        const double u = std::clamp((yc - y0) / (y1 - y0), 0.0, 1.0);
        x = sx[p] + u * (sx[q] - sx[p]);
        xa = std::min(xa, x);
        xb = std::max(xb, x);
        any = true;
      }
      if (any) iv[niv++] = {xa, xb, f};
    }
    for (int i = 1; i < niv; ++i)  // at most three faces: insertion sort by left end
      for (int j = i; j > 0 && iv[j].a < iv[j - 1].a; --j) std::swap(iv[j], iv[j - 1]);
    int next_x = rect.x0;
    for (int i = 0; i < niv; ++i) {
      const int xb = std::max(next_x, static_cast<int>(std::ceil(iv[i].a - 0.5 - margin)));
      const int xe = std::min(rect.x1, static_cast<int>(std::floor(iv[i].b - 0.5 + margin)) + 1);
      if (xb >= xe) continue;
      row.spans[row.count++] = {xb, xe, faces[iv[i].face].axis, faces[iv[i].face].side};
      next_x = xe;
    }
    if (row.count) rows.push_back(row);
  }
  return rows.empty() ? RasterResult::Empty : RasterResult::Spans;
}

}  // namespace ve
