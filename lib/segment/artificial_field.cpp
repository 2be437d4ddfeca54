#include "segment/artificial_field.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>

#include "core/error.h"
#include "segment/gradient.h"
#include "core/interrupt.h"

namespace ve {

Volume lift_field(const Volume& scan, const Volume& labels, uint32_t label, double offset, int64_t* clamped) {
  if (!labels.grid().same_geometry(scan.grid())) throw std::invalid_argument("lift_field: grids differ");
  Volume out = scan.converted(scan.type());
  const int64_t n = scan.grid().voxel_count();
  int64_t clamps = 0, hits = 0;
  visit_scalars(labels, [&](const auto* l) {
    visit_scalars(out, [&](auto* p) {
      using T = std::remove_pointer_t<decltype(p)>;
      const double lo = static_cast<double>(std::numeric_limits<T>::lowest());
      const double hi = static_cast<double>(std::numeric_limits<T>::max());
      for (int64_t i = 0; i < n; ++i) {
        if (static_cast<uint32_t>(l[i]) != label) continue;
        ++hits;
        double v = static_cast<double>(p[i]) + offset;
        if (v < lo || v > hi) {
          ++clamps;
          v = std::clamp(v, lo, hi);
        }
        p[i] = std::is_floating_point_v<T> ? static_cast<T>(v) : static_cast<T>(std::lround(v));
      }
    });
  });
  if (clamped) *clamped = clamps;
  (void)hits;
  return out;
}

namespace {

// One line of the separable transform: d[q] = min_p (x_q - x_p)^2 + f[p] with x = index * s.
void distance_line(const double* f, double* d, int64_t n, double s, std::vector<int64_t>& v, std::vector<double>& z) {
  v.resize(static_cast<std::size_t>(n));
  z.resize(static_cast<std::size_t>(n + 1));
  int64_t k = 0;
  v[0] = 0;
  z[0] = -std::numeric_limits<double>::infinity();
  z[1] = std::numeric_limits<double>::infinity();
  auto cross = [&](int64_t q, int64_t p) {
    const double xq = static_cast<double>(q) * s, xp = static_cast<double>(p) * s;
    return ((f[q] + xq * xq) - (f[p] + xp * xp)) / (2.0 * (xq - xp));
  };
  for (int64_t q = 1; q < n; ++q) {
    double c = cross(q, v[k]);
    while (k > 0 && c <= z[k]) {
      --k;
      c = cross(q, v[k]);
    }
    ++k;
    v[k] = q;
    z[k] = c;
    z[k + 1] = std::numeric_limits<double>::infinity();
  }
  k = 0;
  for (int64_t q = 0; q < n; ++q) {
    const double x = static_cast<double>(q) * s;
    while (z[k + 1] < x) ++k;
    const double dx = x - static_cast<double>(v[k]) * s;
    d[q] = dx * dx + f[v[k]];
  }
}

}  // namespace

std::vector<float> squared_distance(const std::vector<uint8_t>& seed, const std::array<int64_t, 3>& size,
                                    const Vec3& spacing) {
  const int64_t stride[3] = {1, size[0], size[0] * size[1]};
  // Far beyond any real distance but finite, so the envelope arithmetic stays exact.
  constexpr double kFar = 1e30;
  std::vector<double> work(seed.size());
  for (std::size_t i = 0; i < seed.size(); ++i) work[i] = seed[i] ? 0.0 : kFar;
  std::vector<double> line, out;
  std::vector<int64_t> v;
  std::vector<double> z;
  for (int a = 0; a < 3; ++a) {
    const int64_t len = size[a];
    line.resize(static_cast<std::size_t>(len));
    out.resize(static_cast<std::size_t>(len));
    const int64_t b = (a + 1) % 3, c = (a + 2) % 3;
    for (int64_t jc = 0; jc < size[c]; ++jc)
      for (int64_t jb = 0; jb < size[b]; ++jb) {
        const int64_t base = jb * stride[b] + jc * stride[c];
        for (int64_t q = 0; q < len; ++q) line[q] = work[base + q * stride[a]];
        distance_line(line.data(), out.data(), len, spacing[a], v, z);
        for (int64_t q = 0; q < len; ++q) work[base + q * stride[a]] = out[q];
      }
  }
  std::vector<float> d(seed.size());
  for (std::size_t i = 0; i < seed.size(); ++i)
    d[i] = work[i] >= kFar / 2 ? std::numeric_limits<float>::infinity() : static_cast<float>(work[i]);
  return d;
}

namespace {

// The level c at which the trilinear interpolant of d encloses `target` voxels' worth of volume: what a renderer's
// iso-surface encloses, measured by 4x4x4 sub-samples in the cells the surface crosses. Counting voxel centres
// instead would be off by the lattice error (3 % on an 8 mm sphere at 1.5 mm).
double volume_preserving_level(const std::vector<float>& d, const std::array<int64_t, 3>& size, double target) {
  const int64_t nx = size[0], ny = size[1], nz = size[2];
  const int64_t cells = std::max<int64_t>(0, nx - 1) * std::max<int64_t>(0, ny - 1) * std::max<int64_t>(0, nz - 1);
  std::vector<float> lo(static_cast<std::size_t>(cells)), hi(static_cast<std::size_t>(cells));
  std::vector<int64_t> base(static_cast<std::size_t>(cells));
  auto corner_offset = [&](int n) { return (n & 1) + nx * ((n >> 1) & 1) + nx * ny * (n >> 2); };
  int64_t c = 0;
  for (int64_t k = 0; k + 1 < nz; ++k)
    for (int64_t j = 0; j + 1 < ny; ++j)
      for (int64_t i = 0; i + 1 < nx; ++i, ++c) {
        const int64_t b = i + nx * (j + ny * k);
        float mn = d[b], mx = d[b];
        for (int n = 1; n < 8; ++n) {
          const float v = d[b + corner_offset(n)];
          mn = std::min(mn, v);
          mx = std::max(mx, v);
        }
        lo[c] = mn;
        hi[c] = mx;
        base[c] = b;
      }
  auto volume = [&](double level) {
    double v = 0;
    for (int64_t e = 0; e < cells; ++e) {
      if (lo[e] > level) {
        v += 1;
      } else if (hi[e] > level) {
        float q[8];
        for (int n = 0; n < 8; ++n) q[n] = d[base[e] + corner_offset(n)];
        int inside = 0;
        for (int s = 0; s < 64; ++s) {
          const double fx = ((s & 3) + 0.5) / 4, fy = (((s >> 2) & 3) + 0.5) / 4, fz = ((s >> 4) + 0.5) / 4;
          const double x00 = q[0] + fx * (q[1] - q[0]), x10 = q[2] + fx * (q[3] - q[2]);
          const double x01 = q[4] + fx * (q[5] - q[4]), x11 = q[6] + fx * (q[7] - q[6]);
          const double y0 = x00 + fy * (x10 - x00), y1 = x01 + fy * (x11 - x01);
          inside += y0 + fz * (y1 - y0) > level;
        }
        v += inside / 64.0;
      }
    }
    return v;
  };
  double a = *std::min_element(d.begin(), d.end()), b = *std::max_element(d.begin(), d.end());
  if (volume(a) <= target) return a;  // the object fills its box: keep all of it
  for (int it = 0; it < 40; ++it) {
    const double mid = 0.5 * (a + b);
    (volume(mid) > target ? a : b) = mid;
  }
  return 0.5 * (a + b);
}

}  // namespace

SdfField sdf_field(const Volume& labels, uint32_t label, const SdfOptions& o, const std::string& file) {
  if (!(o.slope > 0) || !std::isfinite(o.slope)) throw UsageError("--slope must be a positive number");
  if (!std::isfinite(o.iso)) throw UsageError("--iso must be finite");
  if (!(o.smooth_mm >= 0) || !(o.margin_mm >= 0) || !std::isfinite(o.smooth_mm) || !std::isfinite(o.margin_mm))
    throw UsageError("--smooth-mm and --margin-mm must be finite and not negative");
  const Grid& g = labels.grid();
  if (is_float(labels.type())) throw InputError(file, "is no label volume: its voxels are float");
  std::array<int64_t, 3> lo{g.size[0], g.size[1], g.size[2]}, hi{-1, -1, -1};
  int64_t count = 0;
  visit_scalars(labels, [&](const auto* p) {
    int64_t v = 0;
    for (int64_t k = 0; k < g.size[2]; ++k)
      for (int64_t j = 0; j < g.size[1]; ++j)
        for (int64_t i = 0; i < g.size[0]; ++i, ++v)
          if (static_cast<int64_t>(p[v]) == static_cast<int64_t>(label)) {
            ++count;
            lo = {std::min(lo[0], i), std::min(lo[1], j), std::min(lo[2], k)};
            hi = {std::max(hi[0], i), std::max(hi[1], j), std::max(hi[2], k)};
          }
  });
  if (count == 0) throw InputError(file, "holds no voxel with label " + std::to_string(label));

  SdfField r;
  r.object_voxels = count;
  const double mean_spacing = (g.spacing[0] + g.spacing[1] + g.spacing[2]) / 3.0;
  const double max_spacing = std::max({g.spacing[0], g.spacing[1], g.spacing[2]});
  const double sigma = o.smooth_mm > 0 ? o.smooth_mm : mean_spacing;
  const double longest = g.longest_extent_mm();
  if (sigma > longest) {
    std::ostringstream m;
    m << "--smooth-mm " << o.smooth_mm << " is wider than the whole scan " << file << " (" << longest
      << " mm along its longest axis)";
    throw UsageError(m.str());
  }
  // A margin wider than the scan is the whole scan: capped there, so that the box and `far` below stay finite.
  const double extent = std::hypot(g.size[0] * g.spacing[0], g.size[1] * g.spacing[1], g.size[2] * g.spacing[2]);
  const double margin = std::min(extent, o.margin_mm > 0 ? o.margin_mm : 3.0 * sigma + 3.0 * max_spacing);
  std::array<int64_t, 3> size{};
  for (int a = 0; a < 3; ++a) {
    const auto m = static_cast<int64_t>(std::ceil(margin / g.spacing[a]));
    r.box_origin[a] = std::max<int64_t>(0, lo[a] - m);
    size[a] = std::min<int64_t>(g.size[a] - 1, hi[a] + m) - r.box_origin[a] + 1;
  }
  const std::size_t n = static_cast<std::size_t>(size[0] * size[1] * size[2]);
  std::vector<uint8_t> inside(n), outside(n);
  visit_scalars(labels, [&](const auto* p) {
    std::size_t b = 0;
    for (int64_t k = 0; k < size[2]; ++k)
      for (int64_t j = 0; j < size[1]; ++j)
        for (int64_t i = 0; i < size[0]; ++i, ++b) {
          const bool in = static_cast<int64_t>(p[g.linear_index(i + r.box_origin[0], j + r.box_origin[1],
                                                                 k + r.box_origin[2])]) ==
                          static_cast<int64_t>(label);
          inside[b] = in;
          outside[b] = !in;
        }
  });
  check_interrupted();
  // The boundary of a voxel mask lies half a voxel beyond the outermost centres, so each side's distance to the
  // other side's nearest centre is shortened by half a spacing: the zero level passes midway between them.
  const std::vector<float> to_outside = squared_distance(outside, size, g.spacing);
  const std::vector<float> to_inside = squared_distance(inside, size, g.spacing);
  std::vector<float> d(n);
  const float half = static_cast<float>(0.5 * mean_spacing);
  const float far = static_cast<float>(margin + max_spacing);
  for (std::size_t i = 0; i < n; ++i) {
    // A box with no background (an object filling it) or the far side of the margin: clamp to the margin.
    const float din = std::min(far, std::sqrt(to_outside[i])), dout = std::min(far, std::sqrt(to_inside[i]));
    d[i] = inside[i] ? din - half : -(dout - half);
  }
  check_interrupted();
  // A Gaussian leaves a linear field unchanged but rounds the staircase of the voxel boundary away; on a convex
  // object it also moves the zero level inward (by about sigma^2 / r), which the calibration below undoes.
  gaussian_smooth(d, size, g.spacing, sigma);
  const double c = volume_preserving_level(d, size, static_cast<double>(count));
  r.calibration_mm = c;
  // Smoothing the staircase of a voxel mask also flattens the distance a little (|grad d| < 1 near the surface),
  // so the slope is normalised by its mean there: then a threshold step moves the surface by exactly
  // step / slope mm, which the documented range relies on.
  double grad_sum = 0;
  int64_t grad_n = 0;
  for (int64_t k = 1; k + 1 < size[2]; ++k)
    for (int64_t j = 1; j + 1 < size[1]; ++j)
      for (int64_t i = 1; i + 1 < size[0]; ++i) {
        const int64_t b = i + size[0] * (j + size[1] * k);
        if (std::abs(d[b] - c) > 0.5 * mean_spacing) continue;
        const double gx = (d[b + 1] - d[b - 1]) / (2 * g.spacing[0]);
        const double gy = (d[b + size[0]] - d[b - size[0]]) / (2 * g.spacing[1]);
        const double gz = (d[b + size[0] * size[1]] - d[b - size[0] * size[1]]) / (2 * g.spacing[2]);
        grad_sum += std::sqrt(gx * gx + gy * gy + gz * gz);
        ++grad_n;
      }
  const double unit = grad_n > 0 && grad_sum > 0 ? grad_sum / static_cast<double>(grad_n) : 1.0;
  r.distance_gradient = unit;

  Grid box;
  box.size = size;
  box.spacing = g.spacing;
  box.direction = g.direction;
  box.origin = g.index_to_world({double(r.box_origin[0]), double(r.box_origin[1]), double(r.box_origin[2])});
  r.field = Volume(box, ScalarType::Float32);
  float* f = r.field.data<float>();
  for (std::size_t i = 0; i < n; ++i) f[i] = static_cast<float>(o.iso + o.slope * (static_cast<double>(d[i]) - c) / unit);
  r.outside = o.iso - o.slope * margin / unit;
  const double volume = static_cast<double>(count) * g.spacing[0] * g.spacing[1] * g.spacing[2];
  r.equivalent_radius_mm = std::cbrt(3.0 * volume / (4.0 * std::numbers::pi));
  // (1 + dr/r)^3 within [0.95, 1.05]: the surface may move 1.64 % of r outward and 1.70 % inward; 90 % of that
  // leaves room for the residual error of the smoothed surface and of measuring it.
  r.threshold_range_5pct = {o.iso - 0.9 * o.slope * r.equivalent_radius_mm * (std::cbrt(1.05) - 1.0),
                            o.iso + 0.9 * o.slope * r.equivalent_radius_mm * (1.0 - std::cbrt(0.95))};
  return r;
}

namespace {

template <class T>
struct Trilinear {
  const T* p;
  int64_t nx, ny, nz;
  double at(double x, double y, double z) const {
    x = std::clamp(x, 0.0, static_cast<double>(nx - 1));
    y = std::clamp(y, 0.0, static_cast<double>(ny - 1));
    z = std::clamp(z, 0.0, static_cast<double>(nz - 1));
    const int64_t i = std::min<int64_t>(static_cast<int64_t>(x), nx - 2 < 0 ? 0 : nx - 2);
    const int64_t j = std::min<int64_t>(static_cast<int64_t>(y), ny - 2 < 0 ? 0 : ny - 2);
    const int64_t k = std::min<int64_t>(static_cast<int64_t>(z), nz - 2 < 0 ? 0 : nz - 2);
    const double fx = x - i, fy = y - j, fz = z - k;
    auto v = [&](int64_t a, int64_t b, int64_t c) {
      return static_cast<double>(p[std::min(i + a, nx - 1) + nx * (std::min(j + b, ny - 1) + ny * std::min(k + c, nz - 1))]);
    };
    const double c00 = v(0, 0, 0) * (1 - fx) + v(1, 0, 0) * fx, c10 = v(0, 1, 0) * (1 - fx) + v(1, 1, 0) * fx;
    const double c01 = v(0, 0, 1) * (1 - fx) + v(1, 0, 1) * fx, c11 = v(0, 1, 1) * (1 - fx) + v(1, 1, 1) * fx;
    return ((c00 * (1 - fy) + c10 * fy) * (1 - fz)) + ((c01 * (1 - fy) + c11 * fy) * fz);
  }
};

}  // namespace

std::vector<IsoMeasure> measure_iso_surfaces(const Volume& field, const Vec3& centre, double max_radius_mm,
                                             const std::vector<double>& thresholds, int directions) {
  const Grid& g = field.grid();
  const Mat3 w2i = g.world_to_index_linear();
  const double step = 0.1 * std::min({g.spacing[0], g.spacing[1], g.spacing[2]});
  std::vector<Vec3> dirs(static_cast<std::size_t>(directions));
  // A Fibonacci sphere: nearly equal solid angle per ray, so the volume is a plain average of r^3.
  const double golden = std::numbers::pi * (3.0 - std::sqrt(5.0));
  for (int d = 0; d < directions; ++d) {
    const double z = 1.0 - (d + 0.5) * 2.0 / directions, rho = std::sqrt(1.0 - z * z), phi = golden * d;
    dirs[d] = {rho * std::cos(phi), rho * std::sin(phi), z};
  }
  return visit_scalars(field, [&](const auto* p) {
    using T = std::remove_const_t<std::remove_pointer_t<decltype(p)>>;
    const Trilinear<T> f{p, g.size[0], g.size[1], g.size[2]};
    auto sample = [&](const Vec3& w) {
      const Vec3 ijk = g.world_to_index(w);
      return f.at(ijk[0], ijk[1], ijk[2]);
    };
    std::vector<IsoMeasure> out;
    for (double t : thresholds) {
      IsoMeasure m;
      m.threshold = t;
      std::vector<double> dev;
      double r3 = 0, rsum = 0;
      for (const Vec3& dir : dirs) {
        auto at = [&](double r) { return sample({centre[0] + r * dir[0], centre[1] + r * dir[1], centre[2] + r * dir[2]}); };
        double r = 0, hit = -1;
        if (at(0) <= t) hit = 0;  // the centre itself is outside: an empty object along this ray
        for (; hit < 0 && r < max_radius_mm; r += step)
          if (at(r + step) <= t) {
            double a = r, b = r + step;
            for (int it = 0; it < 30; ++it) {
              const double mid = 0.5 * (a + b);
              (at(mid) > t ? a : b) = mid;
            }
            hit = 0.5 * (a + b);
          }
        if (hit < 0) {
          hit = max_radius_mm;
          ++m.escaped;
        }
        r3 += hit * hit * hit;
        rsum += hit;
        if (hit <= 0 || hit >= max_radius_mm) continue;
        // The normal of the interpolated field by central differences in index space, mapped to world.
        const Vec3 w{centre[0] + hit * dir[0], centre[1] + hit * dir[1], centre[2] + hit * dir[2]};
        const Vec3 ijk = g.world_to_index(w);
        const double h = 0.05;
        const double gi = (f.at(ijk[0] + h, ijk[1], ijk[2]) - f.at(ijk[0] - h, ijk[1], ijk[2])) / (2 * h);
        const double gj = (f.at(ijk[0], ijk[1] + h, ijk[2]) - f.at(ijk[0], ijk[1] - h, ijk[2])) / (2 * h);
        const double gk = (f.at(ijk[0], ijk[1], ijk[2] + h) - f.at(ijk[0], ijk[1], ijk[2] - h)) / (2 * h);
        Vec3 gw{};
        for (int a = 0; a < 3; ++a) gw[a] = w2i[0 * 3 + a] * gi + w2i[1 * 3 + a] * gj + w2i[2 * 3 + a] * gk;
        const double len = std::sqrt(gw[0] * gw[0] + gw[1] * gw[1] + gw[2] * gw[2]);
        if (len <= 0) continue;
        const double cosang = std::clamp(-(gw[0] * dir[0] + gw[1] * dir[1] + gw[2] * dir[2]) / len, -1.0, 1.0);
        dev.push_back(std::acos(cosang) * 180.0 / std::numbers::pi);
      }
      m.volume_ml = 4.0 * std::numbers::pi / 3.0 * r3 / directions / 1000.0;
      m.mean_radius_mm = rsum / directions;
      if (dev.empty()) {  // no surface seen: no angle to report
        m.normal_deviation_mean_deg = m.normal_deviation_p95_deg = std::numeric_limits<double>::quiet_NaN();
      } else {
        double s = 0;
        for (double x : dev) s += x;
        m.normal_deviation_mean_deg = s / static_cast<double>(dev.size());
        std::sort(dev.begin(), dev.end());
        m.normal_deviation_p95_deg = dev[static_cast<std::size_t>(0.95 * static_cast<double>(dev.size() - 1))];
      }
      out.push_back(m);
      check_interrupted();
    }
    return out;
  });
}

}  // namespace ve
