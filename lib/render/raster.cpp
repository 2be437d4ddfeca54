#include "render/raster.h"

#include <algorithm>
#include <cmath>

namespace ve {

namespace {

// Pixel rows or columns as ints: a point just in front of the eye projects far beyond what an int holds.
int bounded_int(double v, int lo, int hi) { return static_cast<int>(std::clamp(v, lo - 1.0, hi + 1.0)); }

struct Point2 {
  double x, y;
};

// The pixels of `rect` whose centres lie within `margin` of [a, b]: rows [first_row, last_row], columns
// [first_column, end_column).
int first_row(double a, double margin, const PixelRect& rect) {
  return std::max(rect.y0, bounded_int(std::ceil(a - 0.5 - margin), rect.y0, rect.y1));
}
int last_row(double b, double margin, const PixelRect& rect) {
  return std::min(rect.y1 - 1, bounded_int(std::floor(b - 0.5 + margin), rect.y0, rect.y1));
}
int first_column(double a, double margin, const PixelRect& rect) {
  return bounded_int(std::ceil(a - 0.5 - margin), rect.x0, rect.x1);
}
int end_column(double b, double margin, const PixelRect& rect) {
  return std::min(rect.x1, bounded_int(std::floor(b - 0.5 + margin), rect.x0, rect.x1) + 1);
}

// Widens [xa, xb] to where edge p-q meets the line y = yc (within `margin`); false when the edge is not that near.
bool widen_by_edge(const Point2& p, const Point2& q, double yc, double margin, double& xa, double& xb) {
  if (yc < std::min(p.y, q.y) - margin || yc > std::max(p.y, q.y) + margin) return false;
  if (std::abs(q.y - p.y) < 1e-12) {
    xa = std::min({xa, p.x, q.x});
    xb = std::max({xb, p.x, q.x});
    return true;
  }
  const double x = p.x + std::clamp((yc - p.y) / (q.y - p.y), 0.0, 1.0) * (q.x - p.x);
  xa = std::min(xa, x);
  xb = std::max(xb, x);
  return true;
}

// The rows of `rect` whose centres lie within `margin` of convex polygon `hull` (vertices in order), each as one
// span with no entry face.
void rasterize_convex(const Point2* hull, int n, const PixelRect& rect, double margin, std::vector<RowSpans>& rows) {
  double ymin = 1e300, ymax = -1e300;
  for (int i = 0; i < n; ++i) {
    ymin = std::min(ymin, hull[i].y);
    ymax = std::max(ymax, hull[i].y);
  }
  const int row1 = last_row(ymax, margin, rect);
  for (int y = first_row(ymin, margin, rect); y <= row1; ++y) {
    const double yc = y + 0.5;
    double xa = 1e300, xb = -1e300;
    for (int e = 0; e < n; ++e) widen_by_edge(hull[e], hull[(e + 1) % n], yc, margin, xa, xb);
    if (xa > xb) continue;
    const int x0 = std::max(rect.x0, first_column(xa, margin, rect)), x1 = end_column(xb, margin, rect);
    if (x0 >= x1) continue;
    RowSpans row;
    row.y = y;
    row.count = 1;
    row.spans[0] = {x0, x1, -1, 0};
    rows.push_back(row);
  }
}

// A box that crosses the eye plane, the eye outside it (our addition to section 5, which leaves such boxes to a
// per-pixel test): the rays of `rect` that meet the box meet it at camera depth z >= 2 eps, with eps half the eye's
// distance to a face plane that separates it from the box times the cosine of the widest ray of `rect`. So the box
// cut at z = eps, a convex polyhedron entirely in front of the eye, projects to a convex polygon that holds every
// such pixel: the hull of the projected corners in front and of the points where the box's edges cross z = eps.
RasterResult rasterize_clipped(const Projection& proj, const double eye[3], const double lo[3], const double hi[3],
                               const double cam[8][3], const PixelRect& rect, double margin,
                               std::vector<RowSpans>& rows) {
  double separation = 0;
  for (int a = 0; a < 3; ++a) {
    if (eye[a] >= lo[a] && eye[a] <= hi[a]) continue;
    const int side = eye[a] > hi[a] ? 1 : 0, b = (a + 1) % 3, c = (a + 2) % 3;
    const double* p0 = cam[side << a];
    const double* p1 = cam[(side << a) | (1 << b)];
    const double* p2 = cam[(side << a) | (1 << c)];
    const double u[3] = {p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]}, v[3] = {p2[0] - p0[0], p2[1] - p0[1], p2[2] - p0[2]};
    const double nrm[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
    const double len = std::sqrt(nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]);
    if (len > 0) separation = std::max(separation, std::abs(nrm[0] * p0[0] + nrm[1] * p0[1] + nrm[2] * p0[2]) / len);
  }
  // The widest ray of the rectangle (a pixel's edge, beyond its centre, and the margin): its slopes X/Z and Y/Z.
  const double cx = 0.5 * proj.width - proj.shift_x, cy = 0.5 * proj.height - proj.shift_y;
  const double sx = std::max(std::abs(rect.x0 - margin - cx), std::abs(rect.x1 + margin - cx)) / proj.sx_scale;
  const double sy = std::max(std::abs(rect.y0 - margin - cy), std::abs(rect.y1 + margin - cy)) / proj.sy_scale;
  const double eps = 0.5 * separation / std::sqrt(1 + sx * sx + sy * sy);
  if (!(eps > kNearEyeDepth)) return RasterResult::Fallback;  // the eye all but on the box: every pixel's ray is tested
  Point2 pts[20];
  int n = 0;
  auto add = [&](const double c[3]) { pts[n++] = {proj.screen_x(c), proj.screen_y(c)}; };
  for (int k = 0; k < 8; ++k)
    if (cam[k][2] >= eps) add(cam[k]);
  for (int a = 0; a < 3; ++a)
    for (int k = 0; k < 8; ++k) {
      if (k & (1 << a)) continue;
      const double *p = cam[k], *q = cam[k | (1 << a)];
      if ((p[2] < eps) == (q[2] < eps)) continue;
      const double f = (eps - p[2]) / (q[2] - p[2]);
      const double x[3] = {p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1]), eps};
      add(x);
    }
  if (n == 0) return RasterResult::Empty;
  // Andrew's monotone chain: the hull counter-clockwise, collinear points dropped.
  std::sort(pts, pts + n, [](const Point2& l, const Point2& r) { return l.x < r.x || (l.x == r.x && l.y < r.y); });
  auto turn = [](const Point2& o, const Point2& a, const Point2& b) {
    return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
  };
  Point2 hull[40];
  int h = 0;
  for (int i = 0; i < n; ++i) {
    while (h >= 2 && turn(hull[h - 2], hull[h - 1], pts[i]) <= 0) --h;
    hull[h++] = pts[i];
  }
  for (int i = n - 2, lower = h + 1; i >= 0; --i) {
    while (h >= lower && turn(hull[h - 2], hull[h - 1], pts[i]) <= 0) --h;
    hull[h++] = pts[i];
  }
  if (h > 1) --h;  // the last point repeats the first
  rasterize_convex(hull, h, rect, margin, rows);
  return rows.empty() ? RasterResult::Empty : RasterResult::Clipped;
}
}  // namespace

RasterResult rasterize_box(const Projection& proj, const double eye[3], const double lo[3], const double hi[3],
                           const PixelRect& rect, double margin, std::vector<RowSpans>& rows) {
  rows.clear();
  bool inside = true;
  for (int a = 0; a < 3; ++a)
    if (eye[a] < lo[a] || eye[a] > hi[a]) inside = false;
  if (inside) return RasterResult::Fallback;

  // Corners: bit a of the index selects hi on axis a.
  double cam[8][3];
  bool crosses = false;
  for (int c = 0; c < 8; ++c) {
    const double p[3] = {(c & 1) ? hi[0] : lo[0], (c & 2) ? hi[1] : lo[1], (c & 4) ? hi[2] : lo[2]};
    proj.to_camera(p, cam[c]);
    crosses = crosses || cam[c][2] <= kNearEyeDepth;
  }
  if (crosses) return rasterize_clipped(proj, eye, lo, hi, cam, rect, margin, rows);
  Point2 screen[8];
  double ymin = 1e300, ymax = -1e300;
  for (int c = 0; c < 8; ++c) {
    screen[c] = {proj.screen_x(cam[c]), proj.screen_y(cam[c])};
    ymin = std::min(ymin, screen[c].y);
    ymax = std::max(ymax, screen[c].y);
  }
  const int row0 = first_row(ymin, margin, rect), row1 = last_row(ymax, margin, rect);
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
      for (int e = 0; e < 4; ++e)
        any = widen_by_edge(screen[faces[f].corner[e]], screen[faces[f].corner[(e + 1) & 3]], yc, margin, xa, xb) || any;
      if (any) iv[niv++] = {xa, xb, f};
    }
    for (int i = 1; i < niv; ++i)  // at most three faces: insertion sort by left end
      for (int j = i; j > 0 && iv[j].a < iv[j - 1].a; --j) std::swap(iv[j], iv[j - 1]);
    int next_x = rect.x0;
    for (int i = 0; i < niv; ++i) {
      const int xb = std::max(next_x, first_column(iv[i].a, margin, rect)), xe = end_column(iv[i].b, margin, rect);
      if (xb >= xe) continue;
      row.spans[row.count++] = {xb, xe, faces[iv[i].face].axis, faces[iv[i].face].side};
      next_x = xe;
    }
    if (row.count) rows.push_back(row);
  }
  return rows.empty() ? RasterResult::Empty : RasterResult::Spans;
}

}  // namespace ve
