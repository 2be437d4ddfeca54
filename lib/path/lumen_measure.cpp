#include "path/lumen_measure.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <deque>
#include <limits>
#include <unordered_set>

#include "segment/distance_transform.h"
#include "core/vec3_ops.h"

namespace ve {

namespace {

using namespace vec3;

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr uint8_t kBackground = 0, kLumen = 1, kWall = 2;


// Two unit vectors spanning the plane normal to n.
std::pair<Vec3, Vec3> plane_basis(const Vec3& n) {
  const Vec3 helper = std::abs(n[0]) < 0.9 ? Vec3{1, 0, 0} : Vec3{0, 1, 0};
  const Vec3 u = unit(cross(n, helper));
  return {u, cross(n, u)};
}

}  // namespace

std::vector<double> distance_along_path(const std::vector<CameraFrame>& path) {
  std::vector<double> s(path.size(), 0.0);
  for (std::size_t i = 1; i < path.size(); ++i) s[i] = s[i - 1] + norm(sub(path[i].eye, path[i - 1].eye));
  return s;
}

Vec3 path_tangent(const std::vector<CameraFrame>& path, std::size_t i) {
  const std::size_t a = i > 0 ? i - 1 : i, b = i + 1 < path.size() ? i + 1 : i;
  const Vec3 d = sub(path[b].eye, path[a].eye);
  if (norm(d) > 1e-9) return unit(d);
  return unit(sub(path[i].look_at, path[i].eye));
}

LumenMeasure::LumenMeasure(const Volume& lumen) {
  const Grid& g = lumen.grid();
  std::array<int64_t, 3> lo{g.size[0], g.size[1], g.size[2]}, hi{-1, -1, -1};
  for (int64_t k = 0; k < g.size[2]; ++k)
    for (int64_t j = 0; j < g.size[1]; ++j)
      for (int64_t i = 0; i < g.size[0]; ++i)
        if (lumen.value(i, j, k) != 0) {
          const std::array<int64_t, 3> p{i, j, k};
          for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], p[a]), hi[a] = std::max(hi[a], p[a]);
        }
  if (hi[0] < 0) return;  // no lumen: nothing to measure
  // One voxel of margin, where the grid has it, so that the wall around the lumen lies inside the box.
  for (int a = 0; a < 3; ++a) lo[a] = std::max<int64_t>(0, lo[a] - 1), hi[a] = std::min(g.size[a] - 1, hi[a] + 1);
  box_ = g;
  for (int a = 0; a < 3; ++a) box_.size[a] = hi[a] - lo[a] + 1;
  box_.origin = g.index_to_world({static_cast<double>(lo[0]), static_cast<double>(lo[1]), static_cast<double>(lo[2])});
  inside_.assign(static_cast<std::size_t>(box_.voxel_count()), kBackground);
  for (int64_t k = 0; k < box_.size[2]; ++k)
    for (int64_t j = 0; j < box_.size[1]; ++j)
      for (int64_t i = 0; i < box_.size[0]; ++i)
        if (lumen.value(i + lo[0], j + lo[1], k + lo[2]) != 0)
          inside_[static_cast<std::size_t>(box_.linear_index(i, j, k))] = kLumen;
  for (int64_t k = 0; k < box_.size[2]; ++k)
    for (int64_t j = 0; j < box_.size[1]; ++j)
      for (int64_t i = 0; i < box_.size[0]; ++i) {
        auto& v = inside_[static_cast<std::size_t>(box_.linear_index(i, j, k))];
        if (v == kLumen) continue;
        if (lumen_voxel(i - 1, j, k) || lumen_voxel(i + 1, j, k) || lumen_voxel(i, j - 1, k) ||
            lumen_voxel(i, j + 1, k) || lumen_voxel(i, j, k - 1) || lumen_voxel(i, j, k + 1))
          v = kWall;
      }
  std::vector<uint8_t> is_lumen(inside_.size());
  for (std::size_t v = 0; v < inside_.size(); ++v) is_lumen[v] = inside_[v] == kLumen;
  dist2_ = squared_distance_transform(is_lumen, box_);
  // A quarter of the finest spacing: the area's error is of the order of the boundary's length times the step
  // squared over the spacing, well under a per cent for a lumen a few voxels wide.
  step_mm_ = 0.25 * std::min({g.spacing[0], g.spacing[1], g.spacing[2]});
  wall_offset_mm_ = 0.125 * std::cbrt(g.spacing[0] * g.spacing[1] * g.spacing[2]);
}

bool LumenMeasure::lumen_voxel(int64_t i, int64_t j, int64_t k) const {
  if (i < 0 || j < 0 || k < 0 || i >= box_.size[0] || j >= box_.size[1] || k >= box_.size[2]) return false;
  return inside_[static_cast<std::size_t>(box_.linear_index(i, j, k))] == kLumen;
}

double LumenMeasure::mask_at(const Vec3& p) const {
  const double fi = std::floor(p[0]), fj = std::floor(p[1]), fk = std::floor(p[2]);
  const auto i = static_cast<int64_t>(fi), j = static_cast<int64_t>(fj), k = static_cast<int64_t>(fk);
  const double a = p[0] - fi, b = p[1] - fj, c = p[2] - fk;
  double m = 0;
  for (int corner = 0; corner < 8; ++corner) {
    const int di = corner & 1, dj = (corner >> 1) & 1, dk = corner >> 2;
    if (!lumen_voxel(i + di, j + dj, k + dk)) continue;
    m += (di ? a : 1 - a) * (dj ? b : 1 - b) * (dk ? c : 1 - c);
  }
  return m;
}

std::vector<Vec3> LumenMeasure::walls_near(const Vec3& world, double reach) const {
  std::vector<Vec3> out;
  if (empty()) return out;
  const Vec3 p = box_.world_to_index(world);
  std::array<int64_t, 3> lo{}, hi{};
  for (int a = 0; a < 3; ++a) {
    const double r = reach / box_.spacing[a];
    lo[a] = static_cast<int64_t>(std::clamp(std::floor(p[a] - r), 0.0, static_cast<double>(box_.size[a] - 1)));
    hi[a] = static_cast<int64_t>(std::clamp(std::ceil(p[a] + r), 0.0, static_cast<double>(box_.size[a] - 1)));
  }
  const Vec3& s = box_.spacing;
  for (int64_t k = lo[2]; k <= hi[2]; ++k)
    for (int64_t j = lo[1]; j <= hi[1]; ++j)
      for (int64_t i = lo[0]; i <= hi[0]; ++i) {
        if (inside_[static_cast<std::size_t>(box_.linear_index(i, j, k))] != kWall) continue;
        // In the box's own axes, scaled to mm: distances are those of the world (the direction is a rotation).
        const Vec3 w{(static_cast<double>(i) - p[0]) * s[0], (static_cast<double>(j) - p[1]) * s[1],
                     (static_cast<double>(k) - p[2]) * s[2]};
        if (dot(w, w) <= reach * reach) out.push_back(w);
      }
  return out;
}

double LumenMeasure::distance_to_wall(const Vec3& world, double reach) const {
  double best = kInf;
  for (const Vec3& w : walls_near(world, reach)) best = std::min(best, dot(w, w));
  return std::sqrt(best);
}

LumenSection LumenMeasure::measure(const Vec3& eye, const Vec3& normal) const {
  LumenSection out;
  if (empty() || mask_at(box_.world_to_index(eye)) < 0.5) return out;
  out.eye_in_lumen = true;
  const auto [u, v] = plane_basis(unit(normal));
  const double h = step_mm_;
  auto point = [&, u = u, v = v](int64_t a, int64_t b) {
    return add(eye, add(scale(u, static_cast<double>(a) * h), scale(v, static_cast<double>(b) * h)));
  };

  // The cross-section: the plane's samples, h apart, 4-connected to the eye's where the mask's interpolant is at
  // least 0.5 (the wall half-way between a lumen and a background voxel centre). The box bounds the search.
  Vec3 ext{};
  for (int a = 0; a < 3; ++a) ext[a] = static_cast<double>(box_.size[a]) * box_.spacing[a];
  const auto limit = static_cast<int64_t>(std::ceil(norm(ext) / h));
  auto key = [limit](int64_t a, int64_t b) { return (a + limit) * (2 * limit + 1) + (b + limit); };
  std::unordered_set<int64_t> seen{key(0, 0)};
  std::deque<std::pair<int64_t, int64_t>> queue{{0, 0}};
  int64_t count = 0;
  // The sample with the largest distance transform (nearest voxel) starts the search for the sphere's centre.
  double best_d2 = -1, best_offset = kInf;
  Vec3 start = eye;
  while (!queue.empty()) {
    const auto [a, b] = queue.front();
    queue.pop_front();
    ++count;
    const Vec3 p = point(a, b);
    const Vec3 q = box_.world_to_index(p);
    const auto i = std::clamp<int64_t>(std::llround(q[0]), 0, box_.size[0] - 1),
               j = std::clamp<int64_t>(std::llround(q[1]), 0, box_.size[1] - 1),
               k = std::clamp<int64_t>(std::llround(q[2]), 0, box_.size[2] - 1);
    const double d2 = dist2_[static_cast<std::size_t>(box_.linear_index(i, j, k))];
    const double offset = static_cast<double>(a * a + b * b);
    if (d2 > best_d2 || (d2 == best_d2 && offset < best_offset)) best_d2 = d2, best_offset = offset, start = p;
    static constexpr std::array<std::array<int64_t, 2>, 4> kSides{{{1, 0}, {-1, 0}, {0, 1}, {0, -1}}};
    for (const auto& [da, db] : kSides) {
      const int64_t na = a + da, nb = b + db;
      if (std::abs(na) > limit || std::abs(nb) > limit || !seen.insert(key(na, nb)).second) continue;
      if (mask_at(box_.world_to_index(point(na, nb))) >= 0.5) queue.emplace_back(na, nb);
    }
  }
  out.area_mm2 = static_cast<double>(count) * h * h;
  if (!std::isfinite(best_d2)) return out;  // no wall anywhere in the scan

  // The sphere's centre, refined in the plane by a pattern search on the exact distance to the wall voxels' centres:
  // the distance transform at the voxels only gives it to within a voxel. The search stays within two voxels of
  // the start, so every wall voxel it can need lies within `reach` of the start.
  const double voxel = std::max({box_.spacing[0], box_.spacing[1], box_.spacing[2]});
  const double reach = std::sqrt(best_d2) + 5 * voxel;
  // The wall voxels within reach of the start, once, relative to it in the box's axes (mm): each trial centre is
  // then a few multiply-adds a wall voxel.
  const std::vector<Vec3> walls = walls_near(start, reach);
  const Mat3 to_box = box_.world_to_index_linear();
  auto radius = [&](const Vec3& c) {
    const Vec3 d = sub(c, start);
    Vec3 o{};
    for (int a = 0; a < 3; ++a)
      o[a] = (to_box[3 * a] * d[0] + to_box[3 * a + 1] * d[1] + to_box[3 * a + 2] * d[2]) * box_.spacing[a];
    double best = kInf;
    for (const Vec3& w : walls) {
      const Vec3 e = sub(w, o);
      best = std::min(best, dot(e, e));
    }
    return std::sqrt(best);
  };
  Vec3 centre = start;
  double r = radius(centre);
  for (double step = voxel / 2; step > voxel / 256; step /= 2) {
    for (bool moved = true; moved;) {
      moved = false;
      static constexpr double kD = 0.70710678118654752;
      static constexpr std::array<std::array<double, 2>, 8> kMoves{
          {{1, 0}, {-1, 0}, {0, 1}, {0, -1}, {kD, kD}, {-kD, kD}, {kD, -kD}, {-kD, -kD}}};
      for (const auto& [du, dv] : kMoves) {
        const Vec3 c = add(centre, add(scale(u, du * step), scale(v, dv * step)));
        if (norm(sub(c, start)) > 2 * voxel) continue;
        const double rc = radius(c);
        if (rc > r) {
          centre = c, r = rc, moved = true;
          break;
        }
      }
    }
  }
  out.sphere_centre = centre;
  // The wall voxels' centres lie beyond the true wall: the nearest by next to nothing where many of them ring the
  // sphere, by up to a third of a voxel where few do (lib/path/README.md). An eighth of a voxel back splits the
  // difference.
  out.diameter_mm = 2 * std::max(0.0, r - wall_offset_mm_);
  return out;
}

}  // namespace ve
