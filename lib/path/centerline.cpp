#include "path/centerline.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <deque>
#include <limits>
#include <queue>
#include <stdexcept>

#include "segment/distance_transform.h"
#include "core/error.h"
#include "core/interrupt.h"

namespace ve {

namespace {

Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
double norm(const Vec3& a) { return std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]); }

Vec3 voxel_index(const Grid& g, int64_t linear) {
  const int64_t i = linear % g.size[0], j = (linear / g.size[0]) % g.size[1], k = linear / (g.size[0] * g.size[1]);
  return {static_cast<double>(i), static_cast<double>(j), static_cast<double>(k)};
}

std::string describe_point(const Grid& g, const Vec3& index) {
  const Vec3 w = g.index_to_world(index);
  char buf[160];
  std::snprintf(buf, sizeof buf, "(%.4g, %.4g, %.4g) mm = voxel (%.4g, %.4g, %.4g)", w[0], w[1], w[2], index[0],
                index[1], index[2]);
  return buf;
}

// Polyline samples every `step` mm of arc length (the last one at the very end).
std::vector<Vec3> resample_polyline(const std::vector<Vec3>& p, double step) {
  std::vector<Vec3> out{p.front()};
  double carried = 0;  // arc length since the last sample
  for (std::size_t i = 1; i < p.size(); ++i) {
    const Vec3 d = sub(p[i], p[i - 1]);
    const double len = norm(d);
    double at = step - carried;
    while (at < len) {
      const double t = at / len;
      out.push_back({p[i - 1][0] + t * d[0], p[i - 1][1] + t * d[1], p[i - 1][2] + t * d[2]});
      at += step;
    }
    carried = len - (at - step);
  }
  if (norm(sub(out.back(), p.back())) > 1e-9 * step) {
    // A last sample closer than half a step would make the end too dense for the spline; move it to the end.
    if (out.size() > 1 && carried < 0.5 * step) out.back() = p.back();
    else out.push_back(p.back());
  }
  return out;
}

Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
Vec3 unit(const Vec3& a) {
  const double n = norm(a);
  return {a[0] / n, a[1] / n, a[2] / n};
}

// Moves each inner point of a smooth path to the centroid of the lumen's cross-section perpendicular to the path
// there. A voxel path cannot lie between voxel centres, so on its own it is off by up to half a voxel on each axis;
// the centroid of a voxelised section is far closer to the true centre. The section is sampled on a disk reaching
// a little beyond the nearest wall and only its part connected to the point counts, so a neighbouring branch seen
// in the same plane does not pull; the shift is capped at one voxel so that a bifurcation, whose section is no
// tube's, cannot drag the path off the least-cost route.
std::vector<Vec3> centre_in_sections(const std::vector<Vec3>& p, const std::vector<uint8_t>& lumen,
                                     const std::vector<float>& dist2, const Grid& g) {
  const double min_spacing = std::min({g.spacing[0], g.spacing[1], g.spacing[2]});
  const double max_spacing = std::max({g.spacing[0], g.spacing[1], g.spacing[2]});
  const Mat3 w2i = g.world_to_index_linear();
  auto lumen_at = [&](const Vec3& world) -> std::optional<int64_t> {
    const Vec3 d = sub(world, g.origin);
    const Vec3 index{w2i[0] * d[0] + w2i[1] * d[1] + w2i[2] * d[2], w2i[3] * d[0] + w2i[4] * d[1] + w2i[5] * d[2],
                     w2i[6] * d[0] + w2i[7] * d[1] + w2i[8] * d[2]};
    const auto v = nearest_voxel(g, index);
    if (v && lumen[static_cast<std::size_t>(*v)]) return v;
    return std::nullopt;
  };
  std::vector<Vec3> out = p;
  std::vector<uint8_t> state;  // per disk sample: 0 outside, 1 lumen, 2 reached
  std::vector<int64_t> stack;
  for (std::size_t i = 1; i + 1 < p.size(); ++i) {
    const auto here = lumen_at(p[i]);
    if (!here) continue;
    const double d2 = dist2[static_cast<std::size_t>(*here)];
    if (!std::isfinite(d2)) continue;  // no wall anywhere: nothing to centre between
    const Vec3 t = unit(sub(p[i + 1], p[i - 1]));
    const Vec3 axis = std::abs(t[0]) < 0.6 ? Vec3{1, 0, 0} : Vec3{0, 1, 0};
    const Vec3 e1 = unit(cross(t, axis)), e2 = cross(t, e1);
    const double reach = std::sqrt(d2) + 2.0 * max_spacing;
    // Samples at half-step offsets, so that a point on a symmetric section sees a symmetric sample set.
    const double h = std::max(0.25 * min_spacing, reach / 64.0);
    const int64_t m = static_cast<int64_t>(std::ceil(reach / h)), side = 2 * m;
    state.assign(static_cast<std::size_t>(side * side), 0);
    auto offset = [&](int64_t a) { return (static_cast<double>(a - m) + 0.5) * h; };
    for (int64_t b = 0; b < side; ++b)
      for (int64_t a = 0; a < side; ++a) {
        const double x = offset(a), y = offset(b);
        if (x * x + y * y > reach * reach) continue;
        const Vec3 q{p[i][0] + x * e1[0] + y * e2[0], p[i][1] + x * e1[1] + y * e2[1], p[i][2] + x * e1[2] + y * e2[2]};
        if (lumen_at(q)) state[static_cast<std::size_t>(b * side + a)] = 1;
      }
    stack.clear();
    for (int64_t b = m - 1; b <= m; ++b)
      for (int64_t a = m - 1; a <= m; ++a)
        if (state[static_cast<std::size_t>(b * side + a)] == 1) {
          state[static_cast<std::size_t>(b * side + a)] = 2;
          stack.push_back(b * side + a);
        }
    double sx = 0, sy = 0, count = 0;
    while (!stack.empty()) {
      const int64_t c = stack.back();
      stack.pop_back();
      const int64_t a = c % side, b = c / side;
      sx += offset(a);
      sy += offset(b);
      count += 1;
      const int64_t next[4][2] = {{a - 1, b}, {a + 1, b}, {a, b - 1}, {a, b + 1}};
      for (const auto& n : next) {
        if (n[0] < 0 || n[1] < 0 || n[0] >= side || n[1] >= side) continue;
        auto& st = state[static_cast<std::size_t>(n[1] * side + n[0])];
        if (st == 1) {
          st = 2;
          stack.push_back(n[1] * side + n[0]);
        }
      }
    }
    if (count == 0) continue;
    double x = sx / count, y = sy / count;
    const double shift = std::hypot(x, y);
    if (shift > max_spacing) {
      x *= max_spacing / shift;
      y *= max_spacing / shift;
    }
    for (int a = 0; a < 3; ++a) out[i][a] = p[i][a] + x * e1[a] + y * e2[a];
  }
  return out;
}

}  // namespace

std::optional<int64_t> nearest_voxel(const Grid& g, const Vec3& index) {
  int64_t ijk[3];
  for (int a = 0; a < 3; ++a) {
    if (!std::isfinite(index[a])) return std::nullopt;
    double r = std::round(index[a]);
    // Half-way between two voxels (a centroid of a symmetric front), take the one lower in world coordinates along
    // the axis's main world direction, not the one with the larger index: flipping or reordering the grid's axes
    // then picks the same voxel.
    if (std::abs(index[a] - std::floor(index[a]) - 0.5) < 1e-9) {
      int main = 0;
      for (int w = 1; w < 3; ++w)
        if (std::abs(g.direction[static_cast<std::size_t>(3 * w + a)]) > std::abs(g.direction[static_cast<std::size_t>(3 * main + a)])) main = w;
      r = g.direction[static_cast<std::size_t>(3 * main + a)] > 0 ? std::floor(index[a]) : std::ceil(index[a]);
    }
    if (r < 0 || r > static_cast<double>(g.size[a] - 1)) return std::nullopt;
    ijk[a] = static_cast<int64_t>(r);
  }
  return g.linear_index(ijk[0], ijk[1], ijk[2]);
}

std::vector<uint8_t> flood_fill_below(const Volume& volume, double threshold, int64_t seed, const std::string& file) {
  const Grid& g = volume.grid();
  const double at_seed = volume.value(seed);
  if (!(at_seed < threshold)) {
    char buf[96];
    std::snprintf(buf, sizeof buf, " is not in the lumen: value %g, not below %g", at_seed, threshold);
    throw InputError(file, "the start point " + describe_point(g, voxel_index(g, seed)) + buf);
  }
  std::vector<uint8_t> lumen(static_cast<std::size_t>(g.voxel_count()), 0);
  visit_scalars(volume, [&](const auto* v) {
    const int64_t nx = g.size[0], ny = g.size[1], nz = g.size[2], plane = nx * ny;
    std::deque<int64_t> queue{seed};
    lumen[static_cast<std::size_t>(seed)] = 1;
    auto visit = [&](int64_t n) {
      if (!lumen[static_cast<std::size_t>(n)] && static_cast<double>(v[n]) < threshold) {
        lumen[static_cast<std::size_t>(n)] = 1;
        queue.push_back(n);
      }
    };
    int64_t done = 0;
    while (!queue.empty()) {
      if ((++done & 0xFFFFF) == 0) check_interrupted();
      const int64_t c = queue.front();
      queue.pop_front();
      const int64_t i = c % nx, j = (c / nx) % ny, k = c / plane;
      if (i > 0) visit(c - 1);
      if (i + 1 < nx) visit(c + 1);
      if (j > 0) visit(c - nx);
      if (j + 1 < ny) visit(c + nx);
      if (k > 0) visit(c - plane);
      if (k + 1 < nz) visit(c + plane);
    }
  });
  return lumen;
}

std::vector<uint8_t> lumen_from_mask(const Volume& mask, std::optional<double> label) {
  std::vector<uint8_t> lumen(static_cast<std::size_t>(mask.grid().voxel_count()));
  visit_scalars(mask, [&](const auto* v) {
    for (std::size_t i = 0; i < lumen.size(); ++i) {
      const double x = static_cast<double>(v[i]);
      lumen[i] = label ? x == *label : x != 0;
    }
  });
  return lumen;
}

std::vector<int64_t> minimal_path(const std::vector<uint8_t>& lumen, const std::vector<float>& dist2, const Grid& g,
                                  int64_t from, int64_t to, double eps_mm2) {
  const int64_t count = g.voxel_count();
  if (static_cast<int64_t>(lumen.size()) != count || static_cast<int64_t>(dist2.size()) != count)
    throw std::invalid_argument("minimal_path: mask sizes do not match the grid");
  if (from < 0 || from >= count || to < 0 || to >= count) throw std::invalid_argument("minimal_path: bad end voxel");
  if (!lumen[static_cast<std::size_t>(from)] || !lumen[static_cast<std::size_t>(to)]) return {};

  // Without any wall in the grid every d^2 is infinite; capping at the grid's squared diagonal turns the cost into
  // plain length there instead of zero, so the path is still the shortest one.
  double cap = 0;
  for (int a = 0; a < 3; ++a) cap += std::pow(g.spacing[a] * static_cast<double>(g.size[a]), 2);
  auto cost = [&](int64_t v) {
    return 1.0 / (eps_mm2 + std::min(static_cast<double>(dist2[static_cast<std::size_t>(v)]), cap));
  };
  double min_cost = std::numeric_limits<double>::infinity();
  for (int64_t v = 0; v < count; ++v)
    if (lumen[static_cast<std::size_t>(v)]) min_cost = std::min(min_cost, cost(v));

  struct Step {
    int di, dj, dk;
    int64_t offset;
    double mm;
  };
  std::vector<Step> steps;
  for (int dk = -1; dk <= 1; ++dk)
    for (int dj = -1; dj <= 1; ++dj)
      for (int di = -1; di <= 1; ++di) {
        if (!di && !dj && !dk) continue;
        const double mm = std::sqrt(std::pow(di * g.spacing[0], 2) + std::pow(dj * g.spacing[1], 2) +
                                    std::pow(dk * g.spacing[2], 2));
        steps.push_back({di, dj, dk, (dk * g.size[1] + dj) * g.size[0] + di, mm});
      }

  const Mat3 m = g.index_to_world_linear();
  const Vec3 target = voxel_index(g, to);
  auto estimate = [&](int64_t v) {
    const Vec3 d = sub(voxel_index(g, v), target);
    const Vec3 w{m[0] * d[0] + m[1] * d[1] + m[2] * d[2], m[3] * d[0] + m[4] * d[1] + m[5] * d[2],
                 m[6] * d[0] + m[7] * d[1] + m[8] * d[2]};
    return norm(w) * min_cost;
  };

  constexpr uint8_t kNone = 255;
  std::vector<double> best(static_cast<std::size_t>(count), std::numeric_limits<double>::infinity());
  std::vector<uint8_t> came(static_cast<std::size_t>(count), kNone);  // index into `steps` that reached the voxel
  std::vector<uint8_t> closed(static_cast<std::size_t>(count), 0);
  using Entry = std::pair<double, int64_t>;
  std::priority_queue<Entry, std::vector<Entry>, std::greater<>> open;
  best[static_cast<std::size_t>(from)] = 0;
  open.push({estimate(from), from});
  int64_t popped = 0;
  while (!open.empty()) {
    const int64_t v = open.top().second;
    open.pop();
    if (closed[static_cast<std::size_t>(v)]) continue;
    closed[static_cast<std::size_t>(v)] = 1;
    if (v == to) break;
    if ((++popped & 0xFFFF) == 0) check_interrupted();
    const int64_t i = v % g.size[0], j = (v / g.size[0]) % g.size[1], k = v / (g.size[0] * g.size[1]);
    const double cv = cost(v), gv = best[static_cast<std::size_t>(v)];
    for (std::size_t s = 0; s < steps.size(); ++s) {
      const Step& st = steps[s];
      if (i + st.di < 0 || i + st.di >= g.size[0] || j + st.dj < 0 || j + st.dj >= g.size[1] || k + st.dk < 0 ||
          k + st.dk >= g.size[2])
        continue;
      const int64_t n = v + st.offset;
      if (!lumen[static_cast<std::size_t>(n)] || closed[static_cast<std::size_t>(n)]) continue;
      const double gn = gv + st.mm * 0.5 * (cv + cost(n));
      if (gn < best[static_cast<std::size_t>(n)]) {
        best[static_cast<std::size_t>(n)] = gn;
        came[static_cast<std::size_t>(n)] = static_cast<uint8_t>(s);
        open.push({gn + estimate(n), n});
      }
    }
  }
  if (!closed[static_cast<std::size_t>(to)]) return {};
  std::vector<int64_t> path{to};
  for (int64_t v = to; v != from;) {
    v -= steps[came[static_cast<std::size_t>(v)]].offset;
    path.push_back(v);
  }
  std::reverse(path.begin(), path.end());
  return path;
}

std::vector<Vec3> smooth_polyline(const std::vector<Vec3>& points, double sigma_mm, double step_mm) {
  if (points.size() < 2 || !(step_mm > 0)) return points;
  const std::vector<Vec3> p = resample_polyline(points, step_mm);
  const int64_t last = static_cast<int64_t>(p.size()) - 1;
  if (!(sigma_mm > 0) || last < 2) return p;
  // Three sigma hold all but 0.3% of the weight; a path shorter than that uses what it has.
  const int64_t radius = std::min<int64_t>(last, static_cast<int64_t>(std::ceil(3.0 * sigma_mm / step_mm)));
  std::vector<double> w(static_cast<std::size_t>(radius) + 1);
  for (int64_t r = 0; r <= radius; ++r) {
    const double x = static_cast<double>(r) * step_mm / sigma_mm;
    w[static_cast<std::size_t>(r)] = std::exp(-0.5 * x * x);
  }
  auto at = [&](int64_t j) -> Vec3 {
    if (j >= 0 && j <= last) return p[static_cast<std::size_t>(j)];
    const auto& e = j < 0 ? p.front() : p.back();
    const auto& q = p[static_cast<std::size_t>(j < 0 ? -j : 2 * last - j)];
    return {2 * e[0] - q[0], 2 * e[1] - q[1], 2 * e[2] - q[2]};
  };
  std::vector<Vec3> out(p.size());
  for (int64_t i = 0; i <= last; ++i) {
    Vec3 sum{0, 0, 0};
    double total = 0;
    for (int64_t r = -radius; r <= radius; ++r) {
      const double wr = w[static_cast<std::size_t>(std::abs(r))];
      const Vec3 q = at(i + r);
      for (int a = 0; a < 3; ++a) sum[a] += wr * q[a];
      total += wr;
    }
    for (int a = 0; a < 3; ++a) out[static_cast<std::size_t>(i)][a] = sum[a] / total;
  }
  // Odd reflection makes the smoothed ends equal the originals up to rounding; make that exact.
  out.front() = p.front();
  out.back() = p.back();
  return out;
}

Centerline lumen_centerline(const std::vector<uint8_t>& lumen, const Grid& g, const Vec3& from_index,
                            const Vec3& to_index, const CenterlineOptions& options, const std::string& file) {
  return lumen_centerline_via(lumen, g, {from_index, to_index}, options, file);
}

Centerline lumen_centerline_via(const std::vector<uint8_t>& lumen, const Grid& g, const std::vector<Vec3>& points_index,
                                const CenterlineOptions& options, const std::string& file) {
  if (static_cast<int64_t>(lumen.size()) != g.voxel_count())
    throw std::invalid_argument("lumen_centerline: mask size does not match the grid");
  if (points_index.size() < 2) throw std::invalid_argument("lumen_centerline: fewer than two points");
  const std::string extent = " lies outside the volume (" + g.describe() + ")";
  std::vector<int64_t> point_voxels;
  for (std::size_t n = 0; n < points_index.size(); ++n) {
    const std::string what = n == 0 ? "the start point " : n + 1 == points_index.size() ? "the end point " : "the way point ";
    auto v = nearest_voxel(g, points_index[n]);
    if (!v) throw InputError(file, what + describe_point(g, points_index[n]) + extent);
    const bool way_point = n > 0 && n + 1 < points_index.size();
    if (!lumen[static_cast<std::size_t>(*v)] && way_point) {
      // A way point is a landmark of the lumen found to within a voxel (the carina, a front's centroid): a point in
      // the lumen whose nearest voxel is wall takes the nearest lumen voxel of the 27 around it instead.
      const Vec3 at = g.index_to_world(points_index[n]);
      const Vec3 c = voxel_index(g, *v);
      double best = std::numeric_limits<double>::infinity();
      for (int dk = -1; dk <= 1; ++dk)
        for (int dj = -1; dj <= 1; ++dj)
          for (int di = -1; di <= 1; ++di) {
            const Vec3 q{c[0] + di, c[1] + dj, c[2] + dk};
            const auto u = nearest_voxel(g, q);
            if (!u || !lumen[static_cast<std::size_t>(*u)]) continue;
            const double d = norm(sub(g.index_to_world(q), at));
            if (d < best) best = d, v = u;
          }
    }
    if (!lumen[static_cast<std::size_t>(*v)])
      throw InputError(file, what + describe_point(g, points_index[n]) + " lies outside the lumen");
    point_voxels.push_back(*v);
  }
  const Vec3& from_index = points_index.front();
  const Vec3& to_index = points_index.back();
  const Vec3 from_world = g.index_to_world(from_index), to_world = g.index_to_world(to_index);
  if (norm(sub(from_world, to_world)) < 1e-6) throw InputError(file, "the start and end points coincide");

  const double min_spacing = std::min({g.spacing[0], g.spacing[1], g.spacing[2]});
  const double max_spacing = std::max({g.spacing[0], g.spacing[1], g.spacing[2]});
  const double eps = options.eps_mm2 > 0 ? options.eps_mm2 : 0.01 * min_spacing * min_spacing;
  const double sigma = options.smooth_mm > 0 ? options.smooth_mm : 2.0 * max_spacing;

  // Work on the lumen's bounding box widened by one voxel of wall: the distance transform and the search then cost
  // what the lumen needs, not what the scan holds. The distances stay the same, because a wall voxel outside the
  // box is never nearer than its projection onto the box's outer layer, which is wall too.
  int64_t lo[3] = {g.size[0], g.size[1], g.size[2]}, hi[3] = {-1, -1, -1};
  int64_t lumen_voxels = 0;
  for (int64_t k = 0, v = 0; k < g.size[2]; ++k)
    for (int64_t j = 0; j < g.size[1]; ++j)
      for (int64_t i = 0; i < g.size[0]; ++i, ++v)
        if (lumen[static_cast<std::size_t>(v)]) {
          ++lumen_voxels;
          const int64_t ijk[3] = {i, j, k};
          for (int a = 0; a < 3; ++a) {
            lo[a] = std::min(lo[a], ijk[a]);
            hi[a] = std::max(hi[a], ijk[a]);
          }
        }
  Grid box = g;
  for (int a = 0; a < 3; ++a) {
    lo[a] = std::max<int64_t>(0, lo[a] - 1);
    hi[a] = std::min(g.size[a] - 1, hi[a] + 1);
    box.size[a] = hi[a] - lo[a] + 1;
  }
  box.origin = g.index_to_world({static_cast<double>(lo[0]), static_cast<double>(lo[1]), static_cast<double>(lo[2])});
  std::vector<uint8_t> inside(static_cast<std::size_t>(box.voxel_count()));
  for (int64_t k = 0; k < box.size[2]; ++k)
    for (int64_t j = 0; j < box.size[1]; ++j)
      for (int64_t i = 0; i < box.size[0]; ++i)
        inside[static_cast<std::size_t>(box.linear_index(i, j, k))] =
            lumen[static_cast<std::size_t>(g.linear_index(i + lo[0], j + lo[1], k + lo[2]))];
  auto in_box = [&](int64_t v) {
    const Vec3 ijk = voxel_index(g, v);
    return box.linear_index(static_cast<int64_t>(ijk[0]) - lo[0], static_cast<int64_t>(ijk[1]) - lo[1],
                            static_cast<int64_t>(ijk[2]) - lo[2]);
  };

  const std::vector<float> dist2 = squared_distance_transform(inside, box);
  // One least-cost search a leg; only the voxel path passes through the way points. The smoothing below runs over
  // the whole path, so that a way point (the carina, found to within a voxel) steers the route without pinning it.
  std::vector<int64_t> voxels;
  for (std::size_t n = 0; n + 1 < point_voxels.size(); ++n) {
    const std::vector<int64_t> leg =
        minimal_path(inside, dist2, box, in_box(point_voxels[n]), in_box(point_voxels[n + 1]), eps);
    if (leg.empty())
      throw InputError(file, (n + 2 == point_voxels.size() ? "the end point " : "the way point ") +
                                 describe_point(g, points_index[n + 1]) + " is not connected to the " +
                                 (n == 0 ? "start point" : "way point before it") + " through the lumen");
    voxels.insert(voxels.end(), leg.begin() + (voxels.empty() ? 0 : 1), leg.end());
  }

  Centerline out;
  out.lumen_voxels = lumen_voxels;
  out.min_wall_mm = std::numeric_limits<double>::infinity();
  for (int64_t v : voxels) {
    out.voxel_path.push_back(box.index_to_world(voxel_index(box, v)));
    out.voxel_wall_mm.push_back(std::sqrt(static_cast<double>(dist2[static_cast<std::size_t>(v)])));
    out.min_wall_mm = std::min(out.min_wall_mm, out.voxel_wall_mm.back());
  }
  // The user's points replace the centres of their own voxels, so the path starts and ends exactly there.
  std::vector<Vec3> line = out.voxel_path;
  if (line.size() == 1) line.push_back(to_world);
  line.front() = from_world;
  line.back() = to_world;

  const double step = 0.5 * min_spacing;
  // Smoothing first, so that the sections are cut across the path rather than across the staircase; then again,
  // because the section centroids wobble a little with the voxelisation of the wall.
  std::vector<Vec3> smooth =
      smooth_polyline(centre_in_sections(smooth_polyline(line, sigma, step), inside, dist2, box), sigma, step);
  // Each way point pulls the smoothed curve back towards itself by `way_point_pull` of the gap, spread over the
  // smoothing's own width, so that it still steers a bend (the carina) while its own uncertainty (about a voxel)
  // is only partly passed on to the path (lib/path/README.md, "Down the airway", measures the trade-off).
  const double pull = std::clamp(options.way_point_pull, 0.0, 1.0);
  for (std::size_t n = 1; n + 1 < points_index.size() && pull > 0 && smooth.size() > 2; ++n) {
    const Vec3 via = g.index_to_world(points_index[n]);
    std::size_t nearest = 0;
    for (std::size_t i = 1; i < smooth.size(); ++i)
      if (norm(sub(smooth[i], via)) < norm(sub(smooth[nearest], via))) nearest = i;
    const Vec3 gap = sub(via, smooth[nearest]);
    for (std::size_t i = 1; i + 1 < smooth.size(); ++i) {
      const double x = (static_cast<double>(i) - static_cast<double>(nearest)) * step / sigma;
      const double w = pull * std::exp(-0.5 * x * x);
      for (int a = 0; a < 3; ++a) smooth[i][a] += w * gap[a];
    }
  }
  // Keyframes about one sigma apart: the smoothed curve has no detail finer than that for the spline to follow.
  const std::size_t every = std::max<std::size_t>(1, static_cast<std::size_t>(std::floor(sigma / step)));
  for (std::size_t i = 0; i < smooth.size(); i += every) out.keyframes.push_back(smooth[i]);
  if (smooth.size() > 1 && (smooth.size() - 1) % every != 0) {
    // The end lies between two regular picks; a pick closer than half the spacing would crowd it.
    if (out.keyframes.size() > 1 && (smooth.size() - 1) % every < every / 2) out.keyframes.back() = smooth.back();
    else out.keyframes.push_back(smooth.back());
  }
  return out;
}

Centerline centerline_through_air(const Volume& ct, double below, const Vec3& from_index, const Vec3& to_index,
                                  const CenterlineOptions& options, const std::string& file) {
  const Grid& g = ct.grid();
  const std::string extent = " lies outside the volume (" + g.describe() + ")";
  const auto from = nearest_voxel(g, from_index), to = nearest_voxel(g, to_index);
  if (!from) throw InputError(file, "the start point " + describe_point(g, from_index) + extent);
  if (!to) throw InputError(file, "the end point " + describe_point(g, to_index) + extent);
  const std::vector<uint8_t> lumen = flood_fill_below(ct, below, *from, file);
  if (!lumen[static_cast<std::size_t>(*to)]) {
    char buf[96];
    const double v = ct.value(*to);
    if (!(v < below)) std::snprintf(buf, sizeof buf, " is not in the lumen: value %g, not below %g", v, below);
    else std::snprintf(buf, sizeof buf, " is not connected to the start point through voxels below %g", below);
    throw InputError(file, "the end point " + describe_point(g, to_index) + buf);
  }
  return lumen_centerline(lumen, g, from_index, to_index, options, file);
}

}  // namespace ve
