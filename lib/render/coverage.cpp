// Wall coverage (render/coverage.h): the wall's cells and their areas, the seen cells of a sequence, the unseen
// patches. The JSON form and the merge of shards are in coverage_record.cpp.
#include "render/coverage.h"

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>

#include "octree/field.h"

namespace ve {
namespace {

Vec3 apply(const Mat3& m, const Vec3& v) {
  return {m[0] * v[0] + m[1] * v[1] + m[2] * v[2], m[3] * v[0] + m[4] * v[1] + m[5] * v[2],
          m[6] * v[0] + m[7] * v[1] + m[8] * v[2]};
}

double triangle_area(const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 u{b[0] - a[0], b[1] - a[1], b[2] - a[2]}, v{c[0] - a[0], c[1] - a[1], c[2] - a[2]};
  const Vec3 x{u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
  return 0.5 * std::sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]);
}

}  // namespace

double cell_isosurface_area(const float corners[8], double threshold, const Mat3& index_to_world) {
  // The six tetrahedra around the 0-7 diagonal: 0, a, b, 7 for the paths 0 -> a -> b -> 7 along the cube's edges.
  static constexpr int kTets[6][4] = {{0, 1, 3, 7}, {0, 1, 5, 7}, {0, 2, 3, 7}, {0, 2, 6, 7}, {0, 4, 5, 7}, {0, 4, 6, 7}};
  Vec3 p[8];
  for (int k = 0; k < 8; ++k)
    p[k] = apply(index_to_world, {double(k & 1), double((k >> 1) & 1), double((k >> 2) & 1)});
  auto cut = [&](int a, int b) {
    const double va = corners[a], vb = corners[b], s = (threshold - va) / (vb - va);
    return Vec3{p[a][0] + s * (p[b][0] - p[a][0]), p[a][1] + s * (p[b][1] - p[a][1]), p[a][2] + s * (p[b][2] - p[a][2])};
  };
  double area = 0;
  for (const auto& t : kTets) {
    int above[4], below[4], na = 0, nb = 0;
    for (int v : t) (corners[v] > threshold ? above[na++] : below[nb++]) = v;
    if (na == 0 || nb == 0) continue;
    if (na == 1 || nb == 1) {
      const int lone = na == 1 ? above[0] : below[0];
      const int* rest = na == 1 ? below : above;
      area += triangle_area(cut(lone, rest[0]), cut(lone, rest[1]), cut(lone, rest[2]));
    } else {  // a quadrilateral, its corners in order round the cycle a0 b0 a1 b1
      const Vec3 q0 = cut(above[0], below[0]), q1 = cut(above[0], below[1]), q2 = cut(above[1], below[1]),
                 q3 = cut(above[1], below[0]);
      area += triangle_area(q0, q1, q2) + triangle_area(q0, q2, q3);
    }
  }
  return area;
}

double Wall::total_area_mm2() const {
  double a = 0;
  for (float x : area_mm2) a += x;
  return a;
}

int64_t Wall::find(int64_t linear_cell) const {
  const auto it = std::lower_bound(cell.begin(), cell.end(), linear_cell);
  return it != cell.end() && *it == linear_cell ? it - cell.begin() : -1;
}

Vec3 Wall::centre(std::size_t w) const {
  const int64_t c = cell[w];
  const int64_t i = c % cells[0], j = (c / cells[0]) % cells[1], k = c / (cells[0] * cells[1]);
  return grid.index_to_world({double(i) + 0.5, double(j) + 0.5, double(k) + 0.5});
}

Wall find_wall(const Volume& scan, double threshold, const Volume& lumen, int reach, const std::string& lumen_path) {
  const Grid& g = scan.grid();
  if (!g.same_geometry(lumen.grid()))
    throw InputError(lumen_path, "the lumen is " + lumen.grid().describe() + ", not on the scan's grid (" +
                                     g.describe() + ")");
  Wall wall;
  wall.grid = g;
  wall.threshold = static_cast<float>(threshold);
  for (int a = 0; a < 3; ++a) wall.cells[static_cast<std::size_t>(a)] = std::max<int64_t>(0, g.size[static_cast<std::size_t>(a)] - 1);
  const int64_t nx = g.size[0], ny = g.size[1], nz = g.size[2];
  if (wall.cells[0] == 0 || wall.cells[1] == 0 || wall.cells[2] == 0) return wall;
  // Lumen voxels dilated by `reach` (a cube), so that a cell borders the lumen when a corner lies in the dilation.
  std::vector<uint8_t> near(static_cast<std::size_t>(g.voxel_count()), 0);
  visit_scalars(lumen, [&](const auto* l) {
    for (int64_t v = 0; v < g.voxel_count(); ++v) near[static_cast<std::size_t>(v)] = l[v] != 0;
  });
  for (int axis = 0; axis < 3 && reach > 0; ++axis) {  // separable: a running maximum along each axis
    const int64_t stride = axis == 0 ? 1 : axis == 1 ? nx : nx * ny, len = g.size[static_cast<std::size_t>(axis)];
    std::vector<uint8_t> line(static_cast<std::size_t>(len));
    for (int64_t v = 0; v < g.voxel_count(); ++v) {
      const int64_t pos = (v / stride) % len;
      if (pos != 0) continue;  // v starts a line along the axis
      for (int64_t p = 0; p < len; ++p) line[static_cast<std::size_t>(p)] = near[static_cast<std::size_t>(v + p * stride)];
      for (int64_t p = 0; p < len; ++p) {
        uint8_t m = 0;
        for (int64_t q = std::max<int64_t>(0, p - reach); q <= std::min(len - 1, p + reach); ++q) m |= line[static_cast<std::size_t>(q)];
        near[static_cast<std::size_t>(v + p * stride)] = m;
      }
    }
  }
  const Mat3 a = g.index_to_world_linear();
  const float thr = static_cast<float>(threshold);
  visit_scalars(scan, [&](const auto* s) {
    const int64_t offsets[8] = {0, 1, nx, nx + 1, nx * ny, nx * ny + 1, nx * ny + nx, nx * ny + nx + 1};
    for (int64_t k = 0; k + 1 < nz; ++k)
      for (int64_t j = 0; j + 1 < ny; ++j)
        for (int64_t i = 0; i + 1 < nx; ++i) {
          const int64_t v = g.linear_index(i, j, k);
          float c[8];
          bool lumen_near = false;
          for (int n = 0; n < 8; ++n) {
            c[n] = static_cast<float>(s[v + offsets[n]]);
            lumen_near |= near[static_cast<std::size_t>(v + offsets[n])] != 0;
          }
          if (!lumen_near || !is_surface_cell(c, thr)) continue;
          // A cell whose only crossing is a corner at the threshold has no area, and no ray's crossing lies in it.
          const double area = cell_isosurface_area(c, thr, a);
          if (!(area > 0)) continue;
          uint8_t air = 0;
          for (int n = 0; n < 8; ++n)
            if (c[n] <= thr) air = static_cast<uint8_t>(air | (1u << n));
          wall.cell.push_back(i + wall.cells[0] * (j + wall.cells[1] * k));
          wall.area_mm2.push_back(static_cast<float>(area));
          wall.air_corners.push_back(air);
        }
  });
  return wall;
}

Wall wall_near(const Wall& wall, const std::vector<Vec3>& points, double radius_mm) {
  Wall near = wall;
  near.cell.clear();
  near.area_mm2.clear();
  near.air_corners.clear();
  const double r2 = radius_mm * radius_mm;
  for (std::size_t w = 0; w < wall.cell.size(); ++w) {
    const Vec3 c = wall.centre(w);
    const bool keep = std::any_of(points.begin(), points.end(), [&](const Vec3& p) {
      return (p[0] - c[0]) * (p[0] - c[0]) + (p[1] - c[1]) * (p[1] - c[1]) + (p[2] - c[2]) * (p[2] - c[2]) <= r2;
    });
    if (!keep) continue;
    near.cell.push_back(wall.cell[w]);
    near.area_mm2.push_back(wall.area_mm2[w]);
    near.air_corners.push_back(wall.air_corners[w]);
  }
  return near;
}

CoverageTracker::CoverageTracker(const Wall& wall, const CoverageLimits& limits)
    : wall_(wall),
      max_t_(static_cast<float>(limits.max_distance_mm)),
      first_seen_(wall.cell.size(), -1) {
  // |n . v| >= cos(angle), on the renderer's grid of |n . v| (rounded there, so compared rounded here).
  const double c = std::cos(limits.max_angle_deg * M_PI / 180.0);
  min_facing_ = static_cast<uint16_t>(std::clamp(std::lround(c * FrameImages::kFacingScale), 0L, long{FrameImages::kFacingScale}));
}

CoverageTracker::FrameArea CoverageTracker::add_frame(int frame, const FrameImages& images) {
  if (images.wall_cell.size() != images.wall_t.size() || images.wall_cell.size() != images.wall_facing.size())
    throw std::invalid_argument("coverage: the frame has no wall hits (RenderOptions::record_wall_hits)");
  FrameArea area;
  if (seen_in_frame_.size() != first_seen_.size()) seen_in_frame_.assign(first_seen_.size(), -1);
  // Neighbouring pixels mostly hit the same cell: one search a run of them, and once the run's cell is marked (or is
  // no wall cell) the rest of the run is passed over without reading its distances and facings.
  int64_t last_cell = -1, last_w = -1;
  bool last_done = false;
  for (std::size_t i = 0; i < images.wall_cell.size(); ++i) {
    const int64_t c = images.wall_cell[i];
    if (c < 0 || (c == last_cell && last_done)) continue;
    if (!(images.wall_t[i] <= max_t_) || images.wall_facing[i] < min_facing_) continue;
    if (c != last_cell) {
      last_cell = c;
      // Cells near in the image are near in the volume: a direct-mapped cache by the low bits of the index saves
      // most binary searches where cells are a pixel or two across.
      auto& slot = find_cache_[static_cast<std::size_t>(c) & (kFindCache - 1)];
      if (slot.first != c) slot = {c, wall_.find(c)};
      last_w = slot.second;
    }
    last_done = true;
    if (last_w < 0) continue;
    const auto w = static_cast<std::size_t>(last_w);
    if (seen_in_frame_[w] != frame) {
      seen_in_frame_[w] = frame;
      area.seen_mm2 += wall_.area_mm2[w];
    }
    int32_t& seen = first_seen_[w];
    if (seen < 0 || frame < seen) {
      if (seen < 0) area.first_seen_mm2 += wall_.area_mm2[w];
      seen = frame;
    }
  }
  return area;
}

double CoverageRecord::seen_area_mm2() const {
  double a = 0;
  for (std::size_t w = 0; w < first_seen.size(); ++w)
    if (first_seen[w] >= 0) a += wall.area_mm2[w];
  return a;
}

std::vector<double> CoverageRecord::cumulative_percent() const {
  // Area first seen at each rendered frame, then running sums (in frame order, the same in a merged record).
  std::vector<double> at(frames.size(), 0.0);
  for (std::size_t w = 0; w < first_seen.size(); ++w) {
    if (first_seen[w] < 0) continue;
    const auto it = std::lower_bound(frames.begin(), frames.end(), first_seen[w]);
    if (it != frames.end() && *it == first_seen[w]) at[static_cast<std::size_t>(it - frames.begin())] += wall.area_mm2[w];
  }
  const double total = wall.total_area_mm2();
  std::vector<double> out(frames.size());
  double sum = 0;
  for (std::size_t f = 0; f < frames.size(); ++f) {
    sum += at[f];
    out[f] = total > 0 ? 100.0 * sum / total : 0.0;
  }
  return out;
}

std::vector<UnseenPatch> CoverageRecord::unseen_patches(std::vector<int>* cell_patch) const {
  const std::size_t n = wall.cell.size();
  std::vector<int> component(n, 0);
  std::vector<UnseenPatch> patches;
  std::vector<std::vector<std::size_t>> members;
  const int64_t cx = wall.cells[0], cy = wall.cells[1], cz = wall.cells[2];
  std::deque<std::size_t> queue;
  for (std::size_t seed = 0; seed < n; ++seed) {
    if (first_seen[seed] >= 0 || component[seed] != 0) continue;
    const int id = static_cast<int>(patches.size()) + 1;
    patches.emplace_back();
    members.emplace_back();
    component[seed] = id;
    queue.push_back(seed);
    while (!queue.empty()) {
      const std::size_t w = queue.front();
      queue.pop_front();
      members.back().push_back(w);
      const int64_t c = wall.cell[w];
      const int64_t i = c % cx, j = (c / cx) % cy, k = c / (cx * cy);
      for (int dz = -1; dz <= 1; ++dz)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            const int64_t a = i + dx, b = j + dy, e = k + dz;
            if ((dx | dy | dz) == 0 || a < 0 || b < 0 || e < 0 || a >= cx || b >= cy || e >= cz) continue;
            const int64_t q = wall.find(a + cx * (b + cy * e));
            if (q < 0 || first_seen[static_cast<std::size_t>(q)] >= 0 || component[static_cast<std::size_t>(q)] != 0) continue;
            component[static_cast<std::size_t>(q)] = id;
            queue.push_back(static_cast<std::size_t>(q));
          }
    }
  }
  for (std::size_t p = 0; p < patches.size(); ++p) {
    UnseenPatch& u = patches[p];
    std::sort(members[p].begin(), members[p].end());
    u.label = static_cast<int>(p) + 1;  // the component id for now
    u.cells = static_cast<int64_t>(members[p].size());
    Vec3 sum{0, 0, 0};
    for (std::size_t w : members[p]) {
      const double a = wall.area_mm2[w];
      const Vec3 c = wall.centre(w);
      u.area_mm2 += a;
      for (int d = 0; d < 3; ++d) sum[static_cast<std::size_t>(d)] += a * c[static_cast<std::size_t>(d)];
    }
    for (int d = 0; d < 3; ++d)
      u.centroid[static_cast<std::size_t>(d)] = u.area_mm2 > 0 ? sum[static_cast<std::size_t>(d)] / u.area_mm2 : wall.centre(members[p][0])[static_cast<std::size_t>(d)];
    double best = std::numeric_limits<double>::infinity();
    for (std::size_t f = 0; f < eyes.size(); ++f) {
      double d2 = 0;
      for (int d = 0; d < 3; ++d) d2 += std::pow(eyes[f][static_cast<std::size_t>(d)] - u.centroid[static_cast<std::size_t>(d)], 2);
      if (d2 < best) best = d2, u.nearest_frame = static_cast<int>(f);
    }
  }
  // Components were numbered in order of their lowest cell, so a stable sort by area breaks ties by it.
  std::vector<int> order(patches.size());
  for (std::size_t p = 0; p < order.size(); ++p) order[p] = static_cast<int>(p);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return patches[static_cast<std::size_t>(a)].area_mm2 > patches[static_cast<std::size_t>(b)].area_mm2;
  });
  std::vector<int> relabel(patches.size() + 1, 0);
  std::vector<UnseenPatch> sorted;
  for (std::size_t r = 0; r < order.size(); ++r) {
    sorted.push_back(patches[static_cast<std::size_t>(order[r])]);
    sorted.back().label = static_cast<int>(r) + 1;
    relabel[static_cast<std::size_t>(order[r]) + 1] = static_cast<int>(r) + 1;
  }
  if (cell_patch) {
    cell_patch->assign(n, 0);
    for (std::size_t w = 0; w < n; ++w) (*cell_patch)[w] = relabel[static_cast<std::size_t>(component[w])];
  }
  return sorted;
}

Volume CoverageRecord::unseen_volume() const {
  std::vector<int> patch;
  unseen_patches(&patch);
  Volume v(wall.grid, ScalarType::UInt16);
  uint16_t* out = v.data<uint16_t>();
  const int64_t nx = wall.grid.size[0], ny = wall.grid.size[1];
  for (std::size_t w = 0; w < patch.size(); ++w) {
    if (patch[w] == 0) continue;
    const uint16_t label = static_cast<uint16_t>(std::min(patch[w], 65535));
    const int64_t c = wall.cell[w];
    const int64_t i = c % wall.cells[0], j = (c / wall.cells[0]) % wall.cells[1], k = c / (wall.cells[0] * wall.cells[1]);
    for (int n = 0; n < 8; ++n) {
      if (!(wall.air_corners[w] & (1u << n))) continue;
      uint16_t& o = out[(k + ((n >> 2) & 1)) * nx * ny + (j + ((n >> 1) & 1)) * nx + i + (n & 1)];
      if (o == 0 || label < o) o = label;  // the larger patch (the lower label) where two meet
    }
  }
  return v;
}

}  // namespace ve
