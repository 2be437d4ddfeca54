#include "core/phantom.h"

#include <algorithm>
#include <cmath>

namespace ve {

static double norm(const Vec3& v) { return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }
static Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }

AnalyticPhantom sphere_phantom(const Vec3& centre, double radius, double slope, double limit) {
  AnalyticPhantom p;
  p.distance = [=](const Vec3& x) { return radius - norm(sub(x, centre)); };
  p.value = [=, d = p.distance](const Vec3& x) { return std::clamp(slope * d(x), -limit, limit); };
  p.iso = 0.0;
  return p;
}

AnalyticPhantom torus_phantom(const Vec3& centre, double major, double minor, double slope, double limit) {
  AnalyticPhantom p;
  p.distance = [=](const Vec3& x) {
    const Vec3 q = sub(x, centre);
    const double ring = std::sqrt(q[0] * q[0] + q[1] * q[1]) - major;
    return minor - std::sqrt(ring * ring + q[2] * q[2]);
  };
  p.value = [=, d = p.distance](const Vec3& x) { return std::clamp(slope * d(x), -limit, limit); };
  return p;
}

static double distance_to_segment(const Vec3& x, const TubeSegment& s) {
  const Vec3 ab = sub(s.to, s.from), ax = sub(x, s.from);
  const double len2 = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2];
  double u = len2 > 0 ? (ax[0] * ab[0] + ax[1] * ab[1] + ax[2] * ab[2]) / len2 : 0.0;
  u = std::clamp(u, 0.0, 1.0);
  const Vec3 c{s.from[0] + u * ab[0], s.from[1] + u * ab[1], s.from[2] + u * ab[2]};
  return norm(sub(x, c));
}

// An airway-like tube whose lumen radius may vary: `radial(x)` gives the distance from x to the centre line and the
// lumen's radius there.
template <class Radial>
static AnalyticPhantom tube_phantom(Radial radial, double wall, double ramp) {
  AnalyticPhantom p;
  p.iso = -500.0;
  // The inner ramp runs linearly from -1000 (air) to 0 (wall tissue) across [lumen - ramp/2, lumen + ramp/2], so
  // -500 lies exactly at the lumen radius; the outer ramp from 0 down to the lung's -850 ends the wall.
  const double h = ramp / 2;
  p.value = [=](const Vec3& x) {
    const auto [r, lumen] = radial(x);
    const double outer = lumen + wall;
    if (r <= lumen - h) return -1000.0;
    if (r < lumen + h) return -1000.0 + 1000.0 * (r - (lumen - h)) / ramp;
    if (r <= outer - h) return 0.0;
    if (r < outer + h) return -850.0 * (r - (outer - h)) / ramp;
    return -850.0;
  };
  // Positive inside tissue (value > -500): between the inner wall and the outer -500 crossing.
  p.distance = [=](const Vec3& x) {
    const auto [r, lumen] = radial(x);
    const double outer_iso = lumen + wall - h + ramp * 500.0 / 850.0;
    return std::min(r - lumen, outer_iso - r);
  };
  return p;
}

AnalyticPhantom airway_phantom(const std::vector<TubeSegment>& line, double lumen, double wall, double ramp) {
  return tube_phantom(
      [line, lumen](const Vec3& x) {
        double d = 1e300;
        for (const auto& s : line) d = std::min(d, distance_to_segment(x, s));
        return std::pair{d, lumen};
      },
      wall, ramp);
}

double StenosisTube::radius_at(double along) const {
  const Vec3 axis = sub(to, from);
  const double centre = centre_fraction * norm(axis), t = (along - centre) / (length_mm / 2);
  if (std::abs(t) >= 1) return radius_mm;
  return radius_mm - (radius_mm - narrowest_mm) * 0.5 * (1 + std::cos(3.14159265358979323846 * t));
}

AnalyticPhantom stenosis_phantom(const StenosisTube& tube, double wall, double ramp) {
  const Vec3 axis = sub(tube.to, tube.from);
  const double length = norm(axis);
  const Vec3 unit{axis[0] / length, axis[1] / length, axis[2] / length};
  return tube_phantom(
      [tube, unit, length](const Vec3& x) {
        const Vec3 q = sub(x, tube.from);
        const double along = q[0] * unit[0] + q[1] * unit[1] + q[2] * unit[2];
        const double a = std::clamp(along, 0.0, length);
        const Vec3 foot{tube.from[0] + a * unit[0], tube.from[1] + a * unit[1], tube.from[2] + a * unit[2]};
        return std::pair{norm(sub(x, foot)), tube.radius_at(a)};
      },
      wall, ramp);
}

std::vector<TubeSegment> bifurcation_centre_line(const Vec3& lo, const Vec3& hi) {
  const Vec3 c{(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2};
  const double h = hi[2] - lo[2], w = hi[0] - lo[0];
  const Vec3 top{c[0], c[1], hi[2] - 0.05 * h};
  const Vec3 carina{c[0], c[1], lo[2] + 0.5 * h};
  const Vec3 left{c[0] + 0.3 * w, c[1], lo[2] + 0.1 * h};
  const Vec3 right{c[0] - 0.3 * w, c[1], lo[2] + 0.1 * h};
  return {{top, carina}, {carina, left}, {carina, right}};
}

AnalyticPhantom trilinear_phantom(const std::array<double, 8>& c, const Grid& grid, double iso) {
  auto f = [c, grid](const Vec3& w, Vec3* gradient) {
    const Vec3 q = grid.world_to_index(w);
    const double x = q[0], y = q[1], z = q[2];
    const double v = c[0] + c[1] * x + c[2] * y + c[3] * x * y + c[4] * z + c[5] * x * z + c[6] * y * z +
                     c[7] * x * y * z;
    if (gradient) {
      const Vec3 gi{c[1] + c[3] * y + c[5] * z + c[7] * y * z, c[2] + c[3] * x + c[6] * z + c[7] * x * z,
                    c[4] + c[5] * x + c[6] * y + c[7] * x * y};
      // d/dworld = (d index / d world)^T d/dindex
      const Mat3 m = grid.world_to_index_linear();
      *gradient = {m[0] * gi[0] + m[3] * gi[1] + m[6] * gi[2], m[1] * gi[0] + m[4] * gi[1] + m[7] * gi[2],
                   m[2] * gi[0] + m[5] * gi[1] + m[8] * gi[2]};
    }
    return v;
  };
  AnalyticPhantom p;
  p.iso = iso;
  p.value = [f](const Vec3& w) { return f(w, nullptr); };
  p.distance = [f, iso](const Vec3& w) {
    Vec3 g;
    const double v = f(w, &g);
    const double gn = norm(g);
    return gn > 0 ? (v - iso) / gn : (v - iso);
  };
  return p;
}

Volume sample_phantom(const AnalyticPhantom& phantom, const Grid& grid, ScalarType type) {
  Volume v(grid, type);
  for (int64_t k = 0; k < grid.size[2]; ++k)
    for (int64_t j = 0; j < grid.size[1]; ++j)
      for (int64_t i = 0; i < grid.size[0]; ++i) {
        const Vec3 w = grid.index_to_world({double(i), double(j), double(k)});
        v.set_value(grid.linear_index(i, j, k), phantom.value(w));
      }
  return v;
}

}  // namespace ve
