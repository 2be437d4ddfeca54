#include "path/route.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

#include "core/error.h"
#include "core/huge_pages.h"
#include "core/vec3_ops.h"
#include "path/centerline.h"
#include "segment/airway.h"
#include "segment/airway_branches.h"
#include "segment/distance_transform.h"

namespace ve {

using vec3::add;
using vec3::dot;
using vec3::norm;
using vec3::scale;
using vec3::sub;
using vec3::unit;

double distance_to_segment(const Vec3& p, const Vec3& a, const Vec3& b, Vec3* nearest) {
  const Vec3 ab = sub(b, a);
  const double len2 = dot(ab, ab);
  const double t = len2 > 0 ? std::clamp(dot(sub(p, a), ab) / len2, 0.0, 1.0) : 0.0;
  const Vec3 q = add(a, scale(ab, t));
  if (nearest) *nearest = q;
  return norm(sub(p, q));
}

namespace {

double min_spacing(const Grid& g) { return std::min({g.spacing[0], g.spacing[1], g.spacing[2]}); }

// The trilinear interpolation of a 0/1 indicator at a world point (0 beyond the grid): its 0.5 level is the mask's
// surface to a fraction of a voxel, where voxel centres alone are off by up to half a voxel.
template <class Inside>
double indicator(const Grid& g, const Vec3& world, Inside&& inside) {
  const Vec3 q = g.world_to_index(world);
  const double fx = std::floor(q[0]), fy = std::floor(q[1]), fz = std::floor(q[2]);
  const double wx = q[0] - fx, wy = q[1] - fy, wz = q[2] - fz;
  double sum = 0;
  for (int c = 0; c < 8; ++c) {
    const int64_t i = static_cast<int64_t>(fx) + (c & 1), j = static_cast<int64_t>(fy) + ((c >> 1) & 1),
                  k = static_cast<int64_t>(fz) + ((c >> 2) & 1);
    if (i < 0 || j < 0 || k < 0 || i >= g.size[0] || j >= g.size[1] || k >= g.size[2]) continue;
    const double w = ((c & 1) ? wx : 1 - wx) * (((c >> 1) & 1) ? wy : 1 - wy) * (((c >> 2) & 1) ? wz : 1 - wz);
    if (w > 0 && inside(g.linear_index(i, j, k))) sum += w;
  }
  return sum;
}

// The first t in (0, max_t] at which inside_at(t) (the indicator at or above 0.5) differs from its value at 0,
// marched in steps and bisected; nothing if it never does.
template <class InsideAt>
std::optional<double> first_crossing(InsideAt&& inside_at, double step, double max_t) {
  const bool start = inside_at(0.0);
  double lo = 0;
  for (double t = step; t <= max_t + step; t += step) {
    const double tt = std::min(t, max_t);
    if (inside_at(tt) != start) {
      double hi = tt;
      while (hi - lo > kCrossingToleranceMm) {
        const double mid = 0.5 * (lo + hi);
        (inside_at(mid) != start ? hi : lo) = mid;
      }
      return 0.5 * (lo + hi);
    }
    lo = tt;
    if (tt >= max_t) break;
  }
  return std::nullopt;
}

// The scan's trilinear value at a world point (clamped to the grid).
double scan_value(const Volume& ct, const Vec3& world) {
  const Grid& g = ct.grid();
  Vec3 q = g.world_to_index(world);
  for (int k = 0; k < 3; ++k) q[k] = std::clamp(q[k], 0.0, static_cast<double>(g.size[static_cast<std::size_t>(k)] - 1));
  const int64_t i0 = static_cast<int64_t>(std::floor(q[0])), j0 = static_cast<int64_t>(std::floor(q[1])),
                k0 = static_cast<int64_t>(std::floor(q[2]));
  double sum = 0;
  for (int c = 0; c < 8; ++c) {
    const int64_t i = std::min(i0 + (c & 1), g.size[0] - 1), j = std::min(j0 + ((c >> 1) & 1), g.size[1] - 1),
                  k = std::min(k0 + ((c >> 2) & 1), g.size[2] - 1);
    const double w = ((c & 1) ? q[0] - static_cast<double>(i0) : 1 - (q[0] - static_cast<double>(i0))) *
                     (((c >> 1) & 1) ? q[1] - static_cast<double>(j0) : 1 - (q[1] - static_cast<double>(j0))) *
                     (((c >> 2) & 1) ? q[2] - static_cast<double>(k0) : 1 - (q[2] - static_cast<double>(k0)));
    if (w > 0) sum += w * ct.value(i, j, k);
  }
  return sum;
}

// A surface point found in a mask at `t0` along from + t u, moved to where the scan crosses `level` within
// kEdgeSearchMm of it (nearest t0 first); unchanged where it does not. A NaN level is the half-maximum of the
// scan kEdgeSearchMm either side.
double scan_edge(const Volume& ct, const Vec3& from, const Vec3& u, double t0, double level) {
  auto at = [&](double t) { return scan_value(ct, add(from, scale(u, t))); };
  if (std::isnan(level)) level = 0.5 * (at(t0 - kEdgeSearchMm) + at(t0 + kEdgeSearchMm));
  const double step = 0.05;
  for (double d = 0; d <= kEdgeSearchMm; d += step)
    for (double sign : {1.0, -1.0}) {
      const double a = t0 + sign * d, b = a + step;
      const double fa = at(a) - level, fb = at(b) - level;
      if (fa == 0) return a;
      if ((fa < 0) != (fb < 0)) {
        double lo = a, hi = b;
        while (hi - lo > kCrossingToleranceMm) {
          const double mid = 0.5 * (lo + hi);
          ((at(mid) - level < 0) == (fa < 0) ? lo : hi) = mid;
        }
        return 0.5 * (lo + hi);
      }
    }
  return t0;
}

std::optional<int64_t> voxel_at(const Grid& g, const Vec3& world) {
  const Vec3 q = g.world_to_index(world);
  return nearest_voxel(g, q);
}

// The lesion: the target object's voxels and centroid, or the point alone.
struct Lesion {
  Vec3 centre{};
  std::vector<uint8_t> mask;  // empty for a point
};

Lesion lesion_of(const Grid& g, const RouteTarget& target, const std::string& file) {
  Lesion out;
  out.centre = target.point;
  if (!target.labels || target.target_label == 0) return out;
  out.mask.assign(static_cast<std::size_t>(g.voxel_count()), 0);
  Vec3 sum{0, 0, 0};
  int64_t n = 0;
  for (int64_t v = 0; v < g.voxel_count(); ++v)
    if (target.labels->value(v) == static_cast<double>(target.target_label)) {
      out.mask[static_cast<std::size_t>(v)] = 1;
      sum = add(sum, g.linear_to_world(v));
      ++n;
    }
  if (n == 0) throw InputError(file, "the target object (label " + std::to_string(target.target_label) + ") has no voxel");
  out.centre = scale(sum, 1.0 / static_cast<double>(n));
  return out;
}

// The airway voxel (of the tree connected to the trachea's top) nearest the lesion: to its voxels, or to the point.
int64_t nearest_airway_voxel(const Grid& g, const AirwayBranches& tree, const Lesion& lesion, const std::string& file) {
  std::vector<float> to_lesion;
  if (!lesion.mask.empty()) {
    std::vector<uint8_t> outside(lesion.mask.size());
    for (std::size_t i = 0; i < outside.size(); ++i) outside[i] = !lesion.mask[i];
    to_lesion = squared_distance_transform(outside, g);
  }
  int64_t best = -1;
  double best_d = std::numeric_limits<double>::infinity();
  for (int64_t v = 0; v < g.voxel_count(); ++v) {
    if (tree.label[static_cast<std::size_t>(v)] == 0) continue;
    double d;
    if (to_lesion.empty()) {
      const Vec3 w = sub(g.linear_to_world(v), lesion.centre);
      d = dot(w, w);
    } else {
      d = static_cast<double>(to_lesion[static_cast<std::size_t>(v)]);
    }
    if (d < best_d) best_d = d, best = v;
  }
  if (best < 0) throw InputError(file, "the airway is empty");
  return best;
}

double lumen_diameter(const Grid& g, double wall_mm) { return std::max(0.0, 2.0 * (wall_mm - 0.5 * min_spacing(g))); }

// Where the centre line leaves the middle of the lumen for the wall nearest the lesion: walking back from the end
// while the lumen widens. Its narrowest lumen and a scope's stop are taken before it.
std::size_t approach_start(const std::vector<double>& wall) {
  std::size_t i = wall.size() - 1;
  while (i > 0 && wall[i - 1] > wall[i]) --i;
  return i;
}

void needle_neighbours(const Grid& g, const RouteTarget& target, Route& r) {
  if (!target.labels) return;
  const Vec3 a = r.exit_point, b = r.lesion_entry;
  const double reach = kNeedleClearanceMm + 2 * std::max({g.spacing[0], g.spacing[1], g.spacing[2]});
  Vec3 lo_i{1e300, 1e300, 1e300}, hi_i{-1e300, -1e300, -1e300};
  for (const Vec3& p : {a, b})
    for (int c = 0; c < 8; ++c) {
      const Vec3 corner{p[0] + ((c & 1) ? reach : -reach), p[1] + ((c & 2) ? reach : -reach), p[2] + ((c & 4) ? reach : -reach)};
      const Vec3 q = g.world_to_index(corner);
      for (int k = 0; k < 3; ++k) lo_i[k] = std::min(lo_i[k], q[k]), hi_i[k] = std::max(hi_i[k], q[k]);
    }
  int64_t lo[3], hi[3];
  for (int k = 0; k < 3; ++k) {
    lo[k] = std::clamp<int64_t>(static_cast<int64_t>(std::floor(lo_i[k])), 0, g.size[static_cast<std::size_t>(k)] - 1);
    hi[k] = std::clamp<int64_t>(static_cast<int64_t>(std::ceil(hi_i[k])), 0, g.size[static_cast<std::size_t>(k)] - 1);
  }
  const Volume& labels = *target.labels;
  struct Best {
    double d = std::numeric_limits<double>::infinity();
    Vec3 surface{}, on_line{};
  };
  std::map<uint32_t, Best> best;
  // The mask's surface as the midpoints of the faces between an object's voxel and a voxel of something else.
  for (int64_t k = lo[2]; k <= hi[2]; ++k)
    for (int64_t j = lo[1]; j <= hi[1]; ++j)
      for (int64_t i = lo[0]; i <= hi[0]; ++i) {
        const int64_t v = g.linear_index(i, j, k);
        const auto l = static_cast<uint32_t>(labels.value(v));
        if (l == 0 || l == target.target_label) continue;
        const Vec3 c = g.linear_to_world(v);
        for_each_neighbour_6(g.size, v, [&](int64_t w) {
          if (static_cast<uint32_t>(labels.value(w)) == l) return;
          const Vec3 m = scale(add(c, g.linear_to_world(w)), 0.5);
          Vec3 s;
          const double d = distance_to_segment(m, a, b, &s);
          Best& e = best[l];
          if (d < e.d) e.d = d, e.surface = m, e.on_line = s;
        });
      }
  // Each object's nearest face refined to the 0.5 level of its trilinear indicator, on the line from the needle.
  for (const auto& entry : best) {
    const uint32_t l = entry.first;
    const Best& e = entry.second;
    if (e.d > kNeedleClearanceMm + min_spacing(g)) continue;
    auto in_object = [&](int64_t v) { return static_cast<uint32_t>(labels.value(v)) == l; };
    NeedleNeighbour n;
    n.label = l;
    for (const RouteObject& o : target.objects)
      if (o.label == l) n.name = o.name;
    const double length = norm(sub(e.surface, e.on_line));
    if (indicator(g, e.on_line, in_object) >= 0.5 || length < 1e-9) {
      n.distance_mm = 0, n.nearest = e.on_line;
    } else {
      const Vec3 u = scale(sub(e.surface, e.on_line), 1.0 / length);
      const auto t = first_crossing([&](double t) { return indicator(g, add(e.on_line, scale(u, t)), in_object) >= 0.5; },
                                    kRayMarchStepVoxels * min_spacing(g), length + min_spacing(g));
      n.distance_mm = t ? *t : e.d;
      if (t && target.ct) n.distance_mm = std::max(0.0, scan_edge(*target.ct, e.on_line, u, n.distance_mm, std::nan("")));
      n.nearest = add(e.on_line, scale(u, n.distance_mm));
    }
    if (n.distance_mm <= kNeedleClearanceMm) r.near_needle.push_back(n);
  }
  std::sort(r.near_needle.begin(), r.near_needle.end(),
            [](const NeedleNeighbour& x, const NeedleNeighbour& y) { return x.distance_mm < y.distance_mm; });
}

// The needle along the last view: from the route's end out of the lumen, then on to the lesion's surface.
void place_needle(const Grid& g, const std::vector<uint8_t>& lumen, const Lesion& lesion, const RouteTarget& target,
                  Route& r) {
  // A lesion (or its centroid) in the lumen itself: the needle looks on along the route's last step.
  const Vec3 towards = sub(r.lesion, r.end);
  const std::size_t n = r.keyframes.size();
  r.view_direction = norm(towards) > 1e-6 * min_spacing(g) ? unit(towards)
                     : n >= 2 && norm(sub(r.keyframes[n - 1], r.keyframes[n - 2])) > 0
                         ? unit(sub(r.keyframes[n - 1], r.keyframes[n - 2]))
                         : Vec3{0, 0, -1};
  const double step = kRayMarchStepVoxels * min_spacing(g);
  auto along = [&](const Vec3& from, double t) { return add(from, scale(r.view_direction, t)); };
  auto in_lumen = [&](int64_t v) { return lumen[static_cast<std::size_t>(v)] != 0; };
  const double to_lesion = norm(sub(r.lesion, r.end));
  const auto out = first_crossing([&](double t) { return indicator(g, along(r.end, t), in_lumen) >= 0.5; }, step, to_lesion);
  double t_exit = out ? *out : 0.0;
  if (out && target.ct) t_exit = std::max(0.0, scan_edge(*target.ct, r.end, r.view_direction, t_exit, kWallCrossingHounsfield + target.hounsfield_offset));
  r.exit_point = along(r.end, t_exit);
  if (lesion.mask.empty()) {
    r.lesion_entry = r.lesion;
  } else {
    auto in_lesion = [&](int64_t v) { return lesion.mask[static_cast<std::size_t>(v)] != 0; };
    const auto in = first_crossing([&](double t) { return indicator(g, along(r.exit_point, t), in_lesion) >= 0.5; }, step,
                                   kMaxNeedleReachMm);
    double t_in = in ? *in : norm(sub(r.lesion, r.exit_point));
    if (in && target.ct) t_in = std::max(0.0, scan_edge(*target.ct, r.exit_point, r.view_direction, t_in, std::nan("")));
    r.lesion_entry = along(r.exit_point, t_in);
  }
  r.needle_reach_mm = norm(sub(r.lesion_entry, r.exit_point));
}

}  // namespace

Route plan_route(const std::vector<uint8_t>& lumen, const Grid& g, const RouteTarget& target, const RouteOptions& options,
                 const std::string& file) {
  std::vector<int32_t> order_scratch = huge_vector<int32_t>(static_cast<std::size_t>(g.voxel_count()), -1);
  const AirwayBranches tree = airway_branches(lumen, g, file, &order_scratch);
  const AirwayTree landmarks = airway_tree(lumen, g, file, &order_scratch);
  std::vector<int32_t>().swap(order_scratch);
  const Lesion lesion = lesion_of(g, target, file);
  Route r;
  r.lesion = lesion.centre;
  const int64_t nearest = nearest_airway_voxel(g, tree, lesion, file);
  r.nearest_airway_point = g.linear_to_world(nearest);
  CenterlineOptions co;
  co.smooth_mm = options.smooth_mm;
  const Vec3 top = g.world_to_index(landmarks.trachea_top);
  Centerline line = lumen_centerline_via(lumen, g, {top, g.world_to_index(r.nearest_airway_point)}, co, file);
  r.end = r.nearest_airway_point;
  const std::size_t approach = approach_start(line.voxel_wall_mm);
  std::size_t narrowest = 0;
  for (std::size_t i = 0; i <= approach; ++i)
    if (line.voxel_wall_mm[i] < line.voxel_wall_mm[narrowest]) narrowest = i;
  if (options.scope_mm > 0) {
    for (std::size_t i = 1; i <= approach; ++i)
      if (lumen_diameter(g, line.voxel_wall_mm[i]) < options.scope_mm) {
        // The scope stops at the last point it fits through.
        r.stopped_by_scope = true;
        r.end = line.voxel_path[i - 1];
        line = lumen_centerline_via(lumen, g, {top, g.world_to_index(r.end)}, co, file);
        narrowest = 0;
        for (std::size_t k = 0; k < line.voxel_wall_mm.size(); ++k)
          if (line.voxel_wall_mm[k] < line.voxel_wall_mm[narrowest]) narrowest = k;
        break;
      }
  }
  r.keyframes = line.keyframes;
  r.length_mm = vec3::polyline_length(r.keyframes);
  r.narrowest_lumen_mm = lumen_diameter(g, line.voxel_wall_mm[narrowest]);
  r.narrowest_at = line.voxel_path[narrowest];
  for (const Vec3& p : line.voxel_path) {
    const auto v = voxel_at(g, p);
    const int label = v ? tree.label[static_cast<std::size_t>(*v)] : 0;
    if (label > 0 && (r.branches.empty() || r.branches.back().id != label - 1))
      r.branches.push_back({label - 1, tree.branches[static_cast<std::size_t>(label - 1)].generation});
  }
  place_needle(g, lumen, lesion, target, r);
  needle_neighbours(g, target, r);
  return r;
}

void turn_towards(std::vector<CameraFrame>& frames, const Vec3& target) {
  const std::size_t n = frames.size();
  if (n == 0) return;
  const std::size_t turning = std::min(n, std::max<std::size_t>(2, static_cast<std::size_t>(std::lround(kTurnShareOfFrames * static_cast<double>(n)))));
  for (std::size_t k = 0; k < turning; ++k) {
    CameraFrame& f = frames[n - turning + k];
    const double w = static_cast<double>(k + 1) / static_cast<double>(turning);
    const double ease = w * w * (3 - 2 * w);
    const Vec3 ahead = sub(f.look_at, f.eye), towards = sub(target, f.eye);
    if (norm(towards) < 1e-9 || norm(ahead) < 1e-9) continue;
    const Vec3 mixed = add(scale(unit(ahead), 1 - ease), scale(unit(towards), ease));
    if (norm(mixed) < 1e-9) continue;
    const Vec3 d = unit(mixed);
    f.look_at = add(f.eye, scale(d, norm(ahead)));
    const Vec3 up = sub(f.up, scale(d, dot(f.up, d)));
    if (norm(up) > 1e-6) f.up = unit(up);
  }
}

}  // namespace ve
