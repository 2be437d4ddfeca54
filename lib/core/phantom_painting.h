// Internal to lib/core's phantoms (chest_phantom.cpp, gas_phantom.cpp): seeded random numbers, geometry, the
// partial-volume canvas and its tubes, the reference anatomy's scale, and the noise and storage of a finished scan.
#pragma once
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "core/chest_phantom.h"
#include "core/error.h"
#include "core/parallel.h"
#include "core/vec3_ops.h"

namespace ve::phantom_detail {

using vec3::add;
using vec3::cross;
using vec3::dot;
using vec3::norm;
using vec3::scale;
using vec3::sub;
using vec3::unit;
namespace hu = phantom_hu;

constexpr double kPi = std::numbers::pi;
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr float kInfF = std::numeric_limits<float>::infinity();
inline double radians(double degrees) { return degrees * kPi / 180.0; }

// ---- Random numbers ---------------------------------------------------------------------------------------------
// std::*_distribution differ between standard libraries; the engine's raw 64-bit output does not. Each purpose
// draws from its own stream, so that (for one) the noise does not change when the airway tree changes.

inline uint64_t splitmix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

enum Stream : uint64_t { kStreamTree = 1, kStreamNodule = 2, kStreamGas = 3, kStreamNoiseSlice0 = 1000 };
inline uint64_t stream_seed(uint64_t seed, uint64_t stream) { return splitmix64(splitmix64(seed) ^ splitmix64(stream)); }

class Rng {
 public:
  explicit Rng(uint64_t seed) : engine_(seed) {}
  // In (0, 1): the top 53 bits, centred in their interval, so that log() below never sees 0.
  double uniform() { return (static_cast<double>(engine_() >> 11) + 0.5) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  bool coin() { return (engine_() >> 63) != 0; }
  // Box-Muller: two independent standard normal variates.
  std::pair<double, double> normal_pair() {
    const double r = std::sqrt(-2.0 * std::log(uniform()));
    const double a = 2.0 * kPi * uniform();
    return {r * std::cos(a), r * std::sin(a)};
  }
  std::size_t index(std::size_t n) { return static_cast<std::size_t>(uniform() * static_cast<double>(n)) % n; }

 private:
  std::mt19937_64 engine_;
};

// ---- Geometry ---------------------------------------------------------------------------------------------------
// Signed distances are positive inside. Where an exact distance is costly (ellipses, ellipsoids) a first-order one
// stands in: exact on the surface and close to it within the one-voxel ramp, which is all partial volume uses.

inline Vec3 lerp3(const Vec3& a, const Vec3& b, double t) { return add(a, scale(sub(b, a), t)); }

inline double point_segment_distance(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 ab = sub(b, a), ap = sub(p, a);
  const double len2 = dot(ab, ab);
  const double t = len2 > 0 ? std::clamp(dot(ap, ab) / len2, 0.0, 1.0) : 0.0;
  return norm(sub(ap, scale(ab, t)));
}

// Ericson, Real-Time Collision Detection, 5.1.9.
inline double segment_segment_distance(const Vec3& p1, const Vec3& q1, const Vec3& p2, const Vec3& q2) {
  constexpr double kEps = 1e-12;
  const Vec3 d1 = sub(q1, p1), d2 = sub(q2, p2), r = sub(p1, p2);
  const double a = dot(d1, d1), e = dot(d2, d2), f = dot(d2, r);
  double s = 0, t = 0;
  if (a <= kEps && e <= kEps) return norm(r);
  if (a <= kEps) {
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = dot(d1, r);
    if (e <= kEps) {
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = dot(d1, d2), denom = a * e - b * b;
      s = denom > kEps ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0) {
        t = 0;
        s = std::clamp(-c / a, 0.0, 1.0);
      } else if (t > 1) {
        t = 1;
        s = std::clamp((b - c) / a, 0.0, 1.0);
      }
    }
  }
  return norm(sub(add(p1, scale(d1, s)), add(p2, scale(d2, t))));
}

inline double ellipse_sdf(double x, double y, double a, double b) {
  const double ia = 1 / a, ib = 1 / b;
  const double k0 = std::sqrt(x * x * ia * ia + y * y * ib * ib);
  const double k1 = std::sqrt(x * x * ia * ia * ia * ia + y * y * ib * ib * ib * ib);
  if (k1 < 1e-12) return std::min(a, b);
  return -k0 * (k0 - 1.0) / k1;
}

inline double ellipsoid_sdf(const Vec3& p, const Vec3& c, const Vec3& r) {
  const double x = (p[0] - c[0]) / r[0], y = (p[1] - c[1]) / r[1], z = (p[2] - c[2]) / r[2];
  const double k0 = std::sqrt(x * x + y * y + z * z);
  const double k1 = std::sqrt(x * x / (r[0] * r[0]) + y * y / (r[1] * r[1]) + z * z / (r[2] * r[2]));
  if (k1 < 1e-12) return std::min({r[0], r[1], r[2]});
  return -k0 * (k0 - 1.0) / k1;
}

inline double disc_sdf(const Vec3& p, double cx, double cy, double r) {
  const double x = p[0] - cx, y = p[1] - cy;
  return r - std::sqrt(x * x + y * y);
}
inline double slab_sdf(double z, double lo, double hi) { return std::min(z - lo, hi - z); }

// Rodrigues' rotation of v about the unit axis k.
inline Vec3 rotate(const Vec3& v, const Vec3& k, double angle) {
  const double c = std::cos(angle), s = std::sin(angle);
  return add(add(scale(v, c), scale(cross(k, v), s)), scale(k, dot(k, v) * (1 - c)));
}

// The part of v perpendicular to the unit d, normalised (any perpendicular when v is parallel to d).
inline Vec3 perpendicular(const Vec3& v, const Vec3& d) {
  Vec3 p = sub(v, scale(d, dot(v, d)));
  if (norm(p) < 1e-9)
    p = sub(std::abs(d[0]) < 0.9 ? Vec3{1, 0, 0} : Vec3{0, 1, 0}, scale(d, d[std::abs(d[0]) < 0.9 ? 0 : 1]));
  return unit(p);
}

inline Vec3 slerp(const Vec3& a, const Vec3& b, double t) {
  const double c = std::clamp(dot(a, b), -1.0, 1.0), angle = std::acos(c);
  if (angle < 1e-6) return a;
  const double s = std::sin(angle);
  return add(scale(a, std::sin((1 - t) * angle) / s), scale(b, std::sin(t * angle) / s));
}

// ---- The canvas: HU as float, partial-volume painting -----------------------------------------------------------
// Partial volume is analytic, not supersampled: a voxel's share of a tissue is its signed distance d to the tissue's
// surface ramped linearly across one voxel, clamp(0.5 + d / spacing, 0, 1): the voxel's average for a surface
// parallel to a voxel face, and for an oblique one the same share at the centre with a ramp somewhat narrower than
// the true one. Tissues are laid over each other in anatomical order, each blending the value below towards its
// own by its share. Truth masks take the voxel centre: d > 0.

constexpr int kKeep = -1;

struct Layer {
  double value = 0;
  int label = kKeep;  // written where the voxel centre is inside, kKeep leaves the label below
  int lung = kKeep;
  bool lumen = false;
};

struct IndexBox {
  std::array<int64_t, 3> lo{0, 0, 0}, hi{0, 0, 0};  // hi exclusive
  bool empty() const { return hi[0] <= lo[0] || hi[1] <= lo[1] || hi[2] <= lo[2]; }
};

class Canvas {
 public:
  Canvas(const Grid& grid, int threads, bool chest_masks)
      : grid_(grid),
        h_(grid.spacing[0]),
        threads_(resolve_threads(threads)),
        hu_(static_cast<std::size_t>(grid.voxel_count()), static_cast<float>(hu::kAir)) {
    if (chest_masks) {
      labels = Volume(grid, ScalarType::UInt8);
      lungs = Volume(grid, ScalarType::UInt8);
      lumen = Volume(grid, ScalarType::UInt8);
      labels_ = labels.data<uint8_t>();
      lungs_ = lungs.data<uint8_t>();
      lumen_ = lumen.data<uint8_t>();
    }
  }

  const Grid& grid() const { return grid_; }
  double h() const { return h_; }
  int threads() const { return threads_; }
  std::vector<float>& hu() { return hu_; }
  Vec3 world(int64_t i, int64_t j, int64_t k) const {
    return {grid_.origin[0] + h_ * static_cast<double>(i), grid_.origin[1] + h_ * static_cast<double>(j),
            grid_.origin[2] + h_ * static_cast<double>(k)};
  }
  int64_t linear(int64_t i, int64_t j, int64_t k) const { return grid_.linear_index(i, j, k); }

  // The voxels whose centres lie within one voxel of the world box [lo, hi].
  IndexBox box(const Vec3& lo, const Vec3& hi) const {
    IndexBox b;
    for (int a = 0; a < 3; ++a) {
      // Clamped before the conversion, so that an open side (+-infinity) reaches the grid's end.
      const double n = static_cast<double>(grid_.size[a]);
      b.lo[a] = static_cast<int64_t>(std::clamp(std::ceil((lo[a] - h_ - grid_.origin[a]) / h_), 0.0, n));
      b.hi[a] = static_cast<int64_t>(std::clamp(std::floor((hi[a] + h_ - grid_.origin[a]) / h_) + 1, 0.0, n));
    }
    return b;
  }
  IndexBox all() const { return IndexBox{{0, 0, 0}, grid_.size}; }

  // The tissue of `layer` over what is there, by its share of each voxel; masks where the centre is inside.
  void blend(int64_t v, double d, const Layer& layer) {
    const double share = std::min(1.0, 0.5 + d / h_);
    hu_[static_cast<std::size_t>(v)] += static_cast<float>(share * (layer.value - hu_[static_cast<std::size_t>(v)]));
    if (d > 0 && labels_) {
      if (layer.label != kKeep) labels_[v] = static_cast<uint8_t>(layer.label);
      if (layer.lung != kKeep) lungs_[v] = static_cast<uint8_t>(layer.lung);
      if (layer.lumen) lumen_[v] = 1;
    }
  }

  template <class Sdf>
  void paint(const IndexBox& b, const Layer& layer, const Sdf& sdf) {
    if (b.empty()) return;
    const double skip = -0.5 * h_;
    parallel_blocks(b.hi[2] - b.lo[2], 1, threads_, [&](int64_t k0, int64_t k1) {
      for (int64_t k = b.lo[2] + k0; k < b.lo[2] + k1; ++k)
        for (int64_t j = b.lo[1]; j < b.hi[1]; ++j)
          for (int64_t i = b.lo[0]; i < b.hi[0]; ++i) {
            const double d = sdf(world(i, j, k));
            if (d > skip) blend(linear(i, j, k), d, layer);
          }
    });
  }

  // The same for a tissue that does not change along z (an elliptic cylinder, a disc): its distance is computed
  // once a column.
  template <class Sdf>
  void paint_columns(const IndexBox& b, const Layer& layer, const Sdf& sdf) {
    if (b.empty()) return;
    const int64_t nx = b.hi[0] - b.lo[0], ny = b.hi[1] - b.lo[1];
    std::vector<double> column(static_cast<std::size_t>(nx * ny));
    for (int64_t j = b.lo[1]; j < b.hi[1]; ++j)
      for (int64_t i = b.lo[0]; i < b.hi[0]; ++i)
        column[static_cast<std::size_t>((j - b.lo[1]) * nx + (i - b.lo[0]))] = sdf(world(i, j, 0));
    const double skip = -0.5 * h_;
    parallel_blocks(b.hi[2] - b.lo[2], 1, threads_, [&](int64_t k0, int64_t k1) {
      for (int64_t k = b.lo[2] + k0; k < b.lo[2] + k1; ++k)
        for (int64_t j = b.lo[1]; j < b.hi[1]; ++j)
          for (int64_t i = b.lo[0]; i < b.hi[0]; ++i) {
            const double d = column[static_cast<std::size_t>((j - b.lo[1]) * nx + (i - b.lo[0]))];
            if (d > skip) blend(linear(i, j, k), d, layer);
          }
    });
  }

  Volume labels, lungs, lumen;

 private:
  Grid grid_;
  double h_;
  int threads_;
  std::vector<float> hu_;
  uint8_t* labels_ = nullptr;
  uint8_t* lungs_ = nullptr;
  uint8_t* lumen_ = nullptr;
};

// ---- Tubes: unions of capsules, rasterised box by box -----------------------------------------------------------
// A tree of tubes must be one surface: where two capsules overlap, a voxel's share is that of their union (the
// larger signed distance), not the two shares blended twice. So each group keeps the largest signed distance of
// its outer and inner surfaces in buffers over the group's box, each capsule touching only its own box, and then
// lays the outer tissue and the inner one over the canvas.

struct Capsule {
  Vec3 a{}, b{};
  double outer = 0;  // radius of the outer surface
  double inner = 0;  // radius of the inner surface (<= 0: none)
};

inline void paint_tubes(Canvas& canvas, const std::vector<Capsule>& capsules, const Layer& outer, const Layer* inner) {
  if (capsules.empty()) return;
  const double h = canvas.h();
  Vec3 lo{kInf, kInf, kInf}, hi{-kInf, -kInf, -kInf};
  std::vector<IndexBox> boxes;
  for (const auto& c : capsules) {
    Vec3 clo, chi;
    for (int a = 0; a < 3; ++a) {
      clo[a] = std::min(c.a[a], c.b[a]) - c.outer;
      chi[a] = std::max(c.a[a], c.b[a]) + c.outer;
      lo[a] = std::min(lo[a], clo[a]);
      hi[a] = std::max(hi[a], chi[a]);
    }
    boxes.push_back(canvas.box(clo, chi));
  }
  const IndexBox g = canvas.box(lo, hi);
  if (g.empty()) return;
  const int64_t nx = g.hi[0] - g.lo[0], ny = g.hi[1] - g.lo[1], nz = g.hi[2] - g.lo[2];
  const auto local = [&](int64_t i, int64_t j, int64_t k) {
    return static_cast<std::size_t>(((k - g.lo[2]) * ny + (j - g.lo[1])) * nx + (i - g.lo[0]));
  };
  std::vector<float> out(static_cast<std::size_t>(nx * ny * nz), -kInfF), in;
  if (inner) in.assign(out.size(), -kInfF);
  constexpr int64_t kSlab = 4;  // slices a block: each block owns its slices, so capsules never race
  parallel_blocks(nz, kSlab, canvas.threads(), [&](int64_t z0, int64_t z1) {
    for (std::size_t c = 0; c < capsules.size(); ++c) {
      const IndexBox& b = boxes[c];
      const int64_t k_lo = std::max(b.lo[2], g.lo[2] + z0), k_hi = std::min(b.hi[2], g.lo[2] + z1);
      if (b.empty() || k_lo >= k_hi) continue;
      const Capsule& cap = capsules[c];
      const Vec3 ab = sub(cap.b, cap.a);
      const double len2 = dot(ab, ab), inv = len2 > 0 ? 1.0 / len2 : 0.0;
      const double reach2 = (cap.outer + h) * (cap.outer + h);
      for (int64_t k = k_lo; k < k_hi; ++k)
        for (int64_t j = b.lo[1]; j < b.hi[1]; ++j)
          for (int64_t i = b.lo[0]; i < b.hi[0]; ++i) {
            const Vec3 ap = sub(canvas.world(i, j, k), cap.a);
            const double t = std::clamp(dot(ap, ab) * inv, 0.0, 1.0);
            const Vec3 q = sub(ap, scale(ab, t));
            const double d2 = dot(q, q);
            if (d2 > reach2) continue;
            const double d = std::sqrt(d2);
            const std::size_t l = local(i, j, k);
            out[l] = std::max(out[l], static_cast<float>(cap.outer - d));
            if (inner && cap.inner > 0) in[l] = std::max(in[l], static_cast<float>(cap.inner - d));
          }
    }
  });
  const double skip = -0.5 * h;
  parallel_blocks(nz, 1, canvas.threads(), [&](int64_t z0, int64_t z1) {
    for (int64_t k = g.lo[2] + z0; k < g.lo[2] + z1; ++k)
      for (int64_t j = g.lo[1]; j < g.hi[1]; ++j)
        for (int64_t i = g.lo[0]; i < g.hi[0]; ++i) {
          const std::size_t l = local(i, j, k);
          if (out[l] > skip) canvas.blend(canvas.linear(i, j, k), out[l], outer);
          if (inner && in[l] > skip) canvas.blend(canvas.linear(i, j, k), in[l], *inner);
        }
  });
}

// A polyline as capsules of one radius pair.
inline void append_polyline(std::vector<Capsule>& out, const std::vector<Vec3>& points, double outer, double inner) {
  for (std::size_t i = 0; i + 1 < points.size(); ++i) out.push_back({points[i], points[i + 1], outer, inner});
}

inline double polyline_distance(const Vec3& p, const std::vector<Vec3>& points) {
  double d = kInf;
  for (std::size_t i = 0; i + 1 < points.size(); ++i)
    d = std::min(d, point_segment_distance(p, points[i], points[i + 1]));
  return d;
}

// The chest's reference anatomy in mm (chest_phantom.cpp paints it; the gas phantoms share its scale).
namespace ref {
constexpr Vec3 kSize{220, 180, 240};
constexpr double kBodySemiX = 100, kBodySemiY = 78;
constexpr double kFat = 10;                                      // subcutaneous fat
constexpr double kChestWall = 18;                                // skin to pleura: fat, muscle, the ribs
constexpr Vec3 kLungCentre{49, 0, -10}, kLungSemi{42, 62, 100};  // the left lung's; the right one mirrored
constexpr double kMediastinumHalfWidth = 12;                     // no lung nearer the midline
constexpr double kLungMarginSpine = 4, kLungMarginEsophagus = 3;
constexpr Vec3 kHeartCentre{12, -28, -55}, kHeartSemi{44, 32, 42};
constexpr double kPericardialFat = 4;
constexpr Vec3 kLiverCentre{-30, 0, -165}, kLiverSemi{75, 58, 100};
constexpr double kTracheaY = -12, kTracheaLumen = 8.5, kTracheaWall = 2.0, kCarinaZ = 25;
constexpr double kParatrachealFat = 20, kParatrachealFatBelowCarina = 20;
constexpr double kThymicFatY = -50, kThymicFatSemiX = 25, kThymicFatSemiY = 9, kThymicFatBottom = 0, kThymicFatTop = 70;
constexpr double kEsophagusX = 5, kEsophagusY = 6, kEsophagusRadius = 7;
constexpr double kSpineY = 36, kVertebralBodyRadius = 14, kCanalY = 56, kCanalRadius = 6, kArchRadius = 10.5;
constexpr double kSpinousEndY = 70, kTransverseX = 18, kTransverseY = 54, kProcessRadius = 3;
constexpr double kVertebraPeriod = 28, kDisc = 6, kVertebraCortex = 2;
constexpr double kAortaRadius = 12.5, kAortaSleeve = 3;  // the sleeve: mediastinal fat around the aorta
constexpr double kAscendingX = -12, kAscendingY = -42, kAscendingStartZ = -40;
constexpr double kArchBaseAboveCarina = 2, kArchRise = 20;
constexpr double kDescendingX = 29, kDescendingY = 24;
constexpr int kArchPoints = 24;
constexpr Vec3 kTrunkSplit{10, -30, -10}, kTrunkRoot{14, -34, -55};  // z relative to the carina
constexpr double kTrunkRadius = 11, kTrunkLungMargin = 2;
constexpr int kRibLevels = 6, kRibPoints = 14;
constexpr double kTopRibZ = 85, kRibStep = 30, kRibDrop = 30, kRibDepth = 14, kRibRadius = 3.5, kRibCortex = 1.5;
constexpr double kRibStartDegrees = 18, kRibEndDegrees = 145;  // from the back, round the side to the front
constexpr double kSternumY = -64, kSternumSemiX = 13, kSternumSemiY = 4, kSternumTop = 65, kSternumBottom = -55;
constexpr double kSternumCortex = 1.5;
}  // namespace ref

// The spine, in the chest and in the abdomen.
inline double capsule2d_sdf(const Vec3& p, double ax, double ay, double bx, double by, double r) {
  return r - point_segment_distance({p[0], p[1], 0}, {ax, ay, 0}, {bx, by, 0});
}

inline double vertebral_body_sdf(const Vec3& p, double s) {
  return disc_sdf(p, 0, s * ref::kSpineY, s * ref::kVertebralBodyRadius);
}

// The vertebrae of the reference chest scaled by s: body, arch, spinous and transverse processes, in slabs with
// discs between.
inline double vertebra_sdf(const Vec3& p, double s) {
  const double cy = s * ref::kCanalY, pr = s * ref::kProcessRadius, ar = s * ref::kArchRadius;
  double d = vertebral_body_sdf(p, s);
  d = std::max(d, disc_sdf(p, 0, cy, ar));
  d = std::max(d, capsule2d_sdf(p, 0, cy + ar - pr, 0, s * ref::kSpinousEndY, pr));
  d = std::max(d, capsule2d_sdf(p, s * ref::kTransverseX, s * ref::kTransverseY, -s * ref::kTransverseX,
                                s * ref::kTransverseY, pr));
  const double period = s * ref::kVertebraPeriod, bone = period - s * ref::kDisc;
  double u = std::fmod(p[2], period);
  if (u < 0) u += period;
  const double slab = u <= bone ? std::min(u, bone - u) : -std::min(u - bone, period - u);
  return std::min(d, slab);
}

// The spine from z_lo to z_hi: discs, then the vertebrae's cortex and marrow, then the canal's fluid.
inline void paint_spine(Canvas& c, double s, double z_lo, double z_hi, int bone_label) {
  const double sy = s * ref::kSpineY, vr = s * ref::kVertebralBodyRadius;
  c.paint_columns(c.box({-vr, sy - vr, z_lo}, {vr, sy + vr, z_hi}), {hu::kDisc},
                  [&](const Vec3& p) { return vertebral_body_sdf(p, s); });
  const double wx = s * (ref::kTransverseX + ref::kProcessRadius);
  const IndexBox spine = c.box({-wx, sy - vr, z_lo}, {wx, s * (ref::kSpinousEndY + ref::kProcessRadius), z_hi});
  const double cortex = s * ref::kVertebraCortex;
  c.paint(spine, {hu::kCorticalBone, bone_label}, [&](const Vec3& p) { return vertebra_sdf(p, s); });
  c.paint(spine, {hu::kMarrow, bone_label}, [&](const Vec3& p) { return vertebra_sdf(p, s) - cortex; });
  c.paint_columns(spine, {hu::kFluid, kChestNone},
                  [&](const Vec3& p) { return disc_sdf(p, 0, s * ref::kCanalY, s * ref::kCanalRadius); });
}

// The scale of the reference anatomy in the field of view: as large as fits.
inline double reference_scale(const ChestPhantomOptions& o) {
  return std::min({o.size_mm[0] / ref::kSize[0], o.size_mm[1] / ref::kSize[1], o.size_mm[2] / ref::kSize[2]});
}

// ---- Noise and storage ------------------------------------------------------------------------------------------
// Gaussian noise of noise_hu on every voxel, each slice from its own stream (so any thread count gives the same
// bytes), then clamped to the scanner's range and stored as asked.

inline Volume finish_scan(const std::vector<float>& values, const Grid& grid, const ChestPhantomOptions& o) {
  using Storage = ChestPhantomOptions::Storage;
  const ScalarType type = o.storage == Storage::Hounsfield             ? ScalarType::Int16
                          : o.storage == Storage::StoredWithoutRescale ? ScalarType::UInt16
                                                                       : ScalarType::UInt8;
  Volume out(grid, type);
  const int64_t slice = grid.size[0] * grid.size[1];
  const double window_lo = o.window_level - o.window_width / 2;
  visit_scalars(out, [&](auto* data) {
    using T = std::remove_pointer_t<decltype(data)>;
    parallel_blocks(grid.size[2], 1, resolve_threads(o.threads), [&](int64_t k0, int64_t k1) {
      for (int64_t k = k0; k < k1; ++k) {
        Rng rng(stream_seed(o.seed, kStreamNoiseSlice0 + static_cast<uint64_t>(k)));
        for (int64_t v = k * slice; v < (k + 1) * slice; v += 2) {
          const auto [n0, n1] = rng.normal_pair();
          for (int64_t w = v; w < std::min(v + 2, (k + 1) * slice); ++w) {
            const double noisy = values[static_cast<std::size_t>(w)] + o.noise_hu * (w == v ? n0 : n1);
            const double h = std::clamp(std::floor(noisy + 0.5), hu::kMinimum, hu::kMaximum);
            double stored = h;
            if (o.storage == Storage::StoredWithoutRescale) stored = h + 1024;
            if (o.storage == Storage::DisplayWindowed)
              stored = std::floor(std::clamp((h - window_lo) / o.window_width, 0.0, 1.0) * 255 + 0.5);
            data[w] = static_cast<T>(stored);
          }
        }
      }
    });
  });
  return out;
}

}  // namespace ve::phantom_detail
