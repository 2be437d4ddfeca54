#include "core/chest_phantom.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <string>

#include "core/parallel.h"
#include "core/vec3_ops.h"

namespace ve {
namespace {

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
double radians(double degrees) { return degrees * kPi / 180.0; }

// ---- Random numbers ---------------------------------------------------------------------------------------------
// std::*_distribution differ between standard libraries; the engine's raw 64-bit output does not. Each purpose
// draws from its own stream, so that (for one) the noise does not change when the airway tree changes.

uint64_t splitmix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

enum Stream : uint64_t { kStreamTree = 1, kStreamNodule = 2, kStreamGas = 3, kStreamNoiseSlice0 = 1000 };
uint64_t stream_seed(uint64_t seed, uint64_t stream) { return splitmix64(splitmix64(seed) ^ splitmix64(stream)); }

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

Vec3 lerp3(const Vec3& a, const Vec3& b, double t) { return add(a, scale(sub(b, a), t)); }

double point_segment_distance(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 ab = sub(b, a), ap = sub(p, a);
  const double len2 = dot(ab, ab);
  const double t = len2 > 0 ? std::clamp(dot(ap, ab) / len2, 0.0, 1.0) : 0.0;
  return norm(sub(ap, scale(ab, t)));
}

// Ericson, Real-Time Collision Detection, 5.1.9.
double segment_segment_distance(const Vec3& p1, const Vec3& q1, const Vec3& p2, const Vec3& q2) {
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

double ellipse_sdf(double x, double y, double a, double b) {
  const double ia = 1 / a, ib = 1 / b;
  const double k0 = std::sqrt(x * x * ia * ia + y * y * ib * ib);
  const double k1 = std::sqrt(x * x * ia * ia * ia * ia + y * y * ib * ib * ib * ib);
  if (k1 < 1e-12) return std::min(a, b);
  return -k0 * (k0 - 1.0) / k1;
}

double ellipsoid_sdf(const Vec3& p, const Vec3& c, const Vec3& r) {
  const double x = (p[0] - c[0]) / r[0], y = (p[1] - c[1]) / r[1], z = (p[2] - c[2]) / r[2];
  const double k0 = std::sqrt(x * x + y * y + z * z);
  const double k1 = std::sqrt(x * x / (r[0] * r[0]) + y * y / (r[1] * r[1]) + z * z / (r[2] * r[2]));
  if (k1 < 1e-12) return std::min({r[0], r[1], r[2]});
  return -k0 * (k0 - 1.0) / k1;
}

double disc_sdf(const Vec3& p, double cx, double cy, double r) {
  const double x = p[0] - cx, y = p[1] - cy;
  return r - std::sqrt(x * x + y * y);
}
double slab_sdf(double z, double lo, double hi) { return std::min(z - lo, hi - z); }

// Rodrigues' rotation of v about the unit axis k.
Vec3 rotate(const Vec3& v, const Vec3& k, double angle) {
  const double c = std::cos(angle), s = std::sin(angle);
  return add(add(scale(v, c), scale(cross(k, v), s)), scale(k, dot(k, v) * (1 - c)));
}

// The part of v perpendicular to the unit d, normalised (any perpendicular when v is parallel to d).
Vec3 perpendicular(const Vec3& v, const Vec3& d) {
  Vec3 p = sub(v, scale(d, dot(v, d)));
  if (norm(p) < 1e-9)
    p = sub(std::abs(d[0]) < 0.9 ? Vec3{1, 0, 0} : Vec3{0, 1, 0}, scale(d, d[std::abs(d[0]) < 0.9 ? 0 : 1]));
  return unit(p);
}

Vec3 slerp(const Vec3& a, const Vec3& b, double t) {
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

void paint_tubes(Canvas& canvas, const std::vector<Capsule>& capsules, const Layer& outer, const Layer* inner) {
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
void append_polyline(std::vector<Capsule>& out, const std::vector<Vec3>& points, double outer, double inner) {
  for (std::size_t i = 0; i + 1 < points.size(); ++i) out.push_back({points[i], points[i + 1], outer, inner});
}

double polyline_distance(const Vec3& p, const std::vector<Vec3>& points) {
  double d = kInf;
  for (std::size_t i = 0; i + 1 < points.size(); ++i)
    d = std::min(d, point_segment_distance(p, points[i], points[i + 1]));
  return d;
}

// ---- The chest's anatomy ----------------------------------------------------------------------------------------
// A reference chest in mm for the default 220 x 180 x 240 mm field of view, scaled as a whole by the smallest ratio
// of the field of view to it, so that it keeps its proportions (and its organs their clearances) in any box. LPS:
// +x is the patient's left, +y the back, +z the head. The body is centred on the box.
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

double capsule2d_sdf(const Vec3& p, double ax, double ay, double bx, double by, double r) {
  return r - point_segment_distance({p[0], p[1], 0}, {ax, ay, 0}, {bx, by, 0});
}

double vertebral_body_sdf(const Vec3& p, double s) {
  return disc_sdf(p, 0, s * ref::kSpineY, s * ref::kVertebralBodyRadius);
}

// The vertebrae of the reference chest scaled by s: body, arch, spinous and transverse processes, in slabs with
// discs between.
double vertebra_sdf(const Vec3& p, double s) {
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
void paint_spine(Canvas& c, double s, double z_lo, double z_hi, int bone_label) {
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
double reference_scale(const ChestPhantomOptions& o) {
  return std::min({o.size_mm[0] / ref::kSize[0], o.size_mm[1] / ref::kSize[1], o.size_mm[2] / ref::kSize[2]});
}

class ChestAnatomy {
 public:
  static constexpr double kFarOutside = -4;  // mm: a lung distance below this is not refined
  // From the field of view alone, not the grid: the anatomy, and so the truth, is the same on any grid.
  explicit ChestAnatomy(const ChestPhantomOptions& o) {
    s = reference_scale(o);
    for (int a = 0; a < 3; ++a) {
      box_lo[a] = -0.5 * o.size_mm[a];
      box_hi[a] = 0.5 * o.size_mm[a];
    }
    trachea_x = 0;
    trachea_y = mm(ref::kTracheaY);
    carina_z = mm(ref::kCarinaZ);
    build_aorta();
    build_ribs();
    trunk_split = add(at(ref::kTrunkSplit), {0, 0, carina_z});
    trunk_root = add(at(ref::kTrunkRoot), {0, 0, carina_z});
  }

  double mm(double reference_mm) const { return s * reference_mm; }
  Vec3 at(const Vec3& reference) const { return scale(reference, s); }

  double body_sdf(const Vec3& p) const { return ellipse_sdf(p[0], p[1], mm(ref::kBodySemiX), mm(ref::kBodySemiY)); }
  double muscle_sdf(const Vec3& p) const {
    return ellipse_sdf(p[0], p[1], mm(ref::kBodySemiX - ref::kFat), mm(ref::kBodySemiY - ref::kFat));
  }
  double cavity_sdf(const Vec3& p) const {
    return ellipse_sdf(p[0], p[1], mm(ref::kBodySemiX - ref::kChestWall), mm(ref::kBodySemiY - ref::kChestWall));
  }
  double heart_sdf(const Vec3& p) const { return ellipsoid_sdf(p, at(ref::kHeartCentre), at(ref::kHeartSemi)); }
  double liver_sdf(const Vec3& p) const { return ellipsoid_sdf(p, at(ref::kLiverCentre), at(ref::kLiverSemi)); }
  double esophagus_sdf(const Vec3& p) const {
    return disc_sdf(p, mm(ref::kEsophagusX), mm(ref::kEsophagusY), mm(ref::kEsophagusRadius));
  }

  // Lung 1 is the right one (x < 0), 2 the left: an ellipsoid inside the chest cavity, kept off the mediastinum,
  // the heart with its fat, the spine and the oesophagus.
  double lung_base_sdf(const Vec3& p, int lung) const {
    const double side = lung == 1 ? -1.0 : 1.0;
    const Vec3 c = at({side * ref::kLungCentre[0], ref::kLungCentre[1], ref::kLungCentre[2]});
    double d = std::min(ellipsoid_sdf(p, c, at(ref::kLungSemi)), side * p[0] - mm(ref::kMediastinumHalfWidth));
    if (d < kFarOutside) return d;  // no need for the rest: the painter skips it either way
    d = std::min(d, cavity_sdf(p));
    d = std::min(d, -heart_sdf(p) - mm(ref::kPericardialFat));
    d = std::min(d, -vertebral_body_sdf(p, s) - mm(ref::kLungMarginSpine));
    return std::min(d, -esophagus_sdf(p) - mm(ref::kLungMarginEsophagus));
  }
  // The lung as the airway tree sees it: also clear of the aorta with its fat and of the pulmonary trunk, which are
  // laid over the lung afterwards.
  double lung_sdf(const Vec3& p, int lung) const {
    double d = lung_base_sdf(p, lung);
    d = std::min(d, polyline_distance(p, aorta) - mm(ref::kAortaRadius + ref::kAortaSleeve));
    return std::min(d,
                    point_segment_distance(p, trunk_split, trunk_root) - mm(ref::kTrunkRadius + ref::kTrunkLungMargin));
  }

  double sternum_sdf(const Vec3& p) const {
    return std::min(ellipse_sdf(p[0], p[1] - mm(ref::kSternumY), mm(ref::kSternumSemiX), mm(ref::kSternumSemiY)),
                    slab_sdf(p[2], mm(ref::kSternumBottom), mm(ref::kSternumTop)));
  }

  double s = 1;             // the reference chest's scale
  Vec3 box_lo{}, box_hi{};  // the field of view
  double trachea_x = 0, trachea_y = 0, carina_z = 0;
  std::vector<Vec3> aorta;
  Vec3 trunk_split{}, trunk_root{};
  std::vector<std::vector<Vec3>> ribs;

 private:
  // Up from the heart in front and to the right of the trachea, over the left main bronchus round the trachea's
  // left side, and down beside the spine: the arch is a spiral about the trachea's axis rising and falling as a sine.
  void build_aorta() {
    const double ax = mm(ref::kAscendingX), ay = mm(ref::kAscendingY), dx = mm(ref::kDescendingX),
                 dy = mm(ref::kDescendingY);
    const double base = carina_z + mm(ref::kArchBaseAboveCarina), rise = mm(ref::kArchRise);
    const double a0 = std::atan2(ay - trachea_y, ax - trachea_x), a1 = std::atan2(dy - trachea_y, dx - trachea_x);
    const double r0 = std::hypot(ax - trachea_x, ay - trachea_y), r1 = std::hypot(dx - trachea_x, dy - trachea_y);
    aorta.push_back({ax, ay, mm(ref::kAscendingStartZ)});
    for (int i = 0; i <= ref::kArchPoints; ++i) {
      const double t = static_cast<double>(i) / ref::kArchPoints, a = a0 + t * (a1 - a0), r = r0 + t * (r1 - r0);
      aorta.push_back({trachea_x + r * std::cos(a), trachea_y + r * std::sin(a), base + rise * std::sin(kPi * t)});
    }
    aorta.push_back({dx, dy, box_lo[2] - mm(ref::kAortaRadius)});
  }
  // Arcs from beside the spine round the chest wall to the front, falling towards the front as ribs do.
  void build_ribs() {
    const double a = mm(ref::kBodySemiX - ref::kRibDepth), b = mm(ref::kBodySemiY - ref::kRibDepth);
    const double p0 = radians(ref::kRibStartDegrees), p1 = radians(ref::kRibEndDegrees);
    for (int level = 0; level < ref::kRibLevels; ++level)
      for (const double side : {-1.0, 1.0}) {
        std::vector<Vec3> rib;
        for (int i = 0; i < ref::kRibPoints; ++i) {
          const double t = static_cast<double>(i) / (ref::kRibPoints - 1), psi = p0 + t * (p1 - p0);
          rib.push_back({side * a * std::sin(psi), b * std::cos(psi),
                         mm(ref::kTopRibZ - ref::kRibStep * level - ref::kRibDrop * t)});
        }
        ribs.push_back(std::move(rib));
      }
  }
};

// ---- The airway tree --------------------------------------------------------------------------------------------
// The trachea splits at the carina into the main bronchi; from there every branch splits into a major and a minor
// child with random radius ratios (Murray-like, 0.78-0.85 and 0.70-0.78) and lengths of 2.5-3.5 diameters. Where
// they go comes from the lung they have to fill, as in Kitaoka's space-filling airway model: each branch owns a
// territory (sample points of its lung), which a plane through its axis divides in the ratio of the children's flows
// (r^3, Murray), and each child heads for the centre of its part on its own side of the plane, its angle to the
// parent kept within 25-40 (major) or 35-45 (minor) degrees. The dividing plane is preferred at right angles to the
// parent's own, as in real airways. A child runs at most 60 % of the way to its lung's surface, so that its own
// children have room, and must fit: its centre line inside its lung and its wall too beyond its first half, clear
// of every other branch, its lumen apart from its sibling's over its last 40 %. What does not fit is turned about
// the parent's axis, tried at the ends of its angle range and shorter, and, with the dividing plane turned in 16
// steps, not made at all; nor is a child thinner than min_lumen_diameter_mm. The lobar split (generation 2) is the
// anatomical exception: its minor child, the upper-lobe bronchus, leaves at 45-80 degrees, and the lower-lobe one
// may continue its main bronchus within 10 degrees, so that the tree reaches the lung above and below the hilum.
namespace tree {
constexpr double kMajorRatio[2] = {0.78, 0.85}, kMinorRatio[2] = {0.70, 0.78};
constexpr double kMajorAngle[2] = {25, 40}, kMinorAngle[2] = {35, 45};
constexpr double kLobarMajorAngle[2] = {10, 40}, kLobarMinorAngle[2] = {45, 80};
constexpr double kAngleJitter = 5;  // degrees added to the angle towards the territory's centre
constexpr double kLengthPerDiameter[2] = {2.5, 3.5};
constexpr double kShortened = 0.65;  // a child that does not fit is tried this much shorter before it is dropped
constexpr double kReach = 0.6;       // a child runs at most this share of the way to its lung's surface
constexpr double kMinLengthPerDiameter = 1.2;  // shorter than this it is not made
constexpr double kTraceStep = 0.5;             // mm, the least step when tracing the way to the lung's surface
constexpr double kPlaneJitterDegrees = 20;
constexpr int kRotations = 16;
constexpr double kLungClearance = 1.0;       // lung around a branch's axis, in its outer radii: its wall is inside
constexpr double kCollisionClearance = 1.5;  // per branch, in outer radii, between two unrelated branches' axes:
                                             // room for the arteries
constexpr int kFitSamples = 6;
constexpr int kAzimuthSteps = 7;  // a child is tried turned about its parent's axis by 0, +-1, +-2, +-3 steps
constexpr double kAzimuthStepDegrees = 20;
constexpr std::size_t kWays = 8;            // ways a child may go that are tried against its sibling's
constexpr double kSiblingsApartFrom = 0.6;  // of their lengths: beyond it siblings' lumens do not overlap
constexpr double kRampIn = 0.5;             // of a child's length, over which its lung clearance grows to the full
constexpr double kLobarRampIn = 1.0;        // the same for the lobar bronchi, which start on the lung's surface
constexpr double kMinDepth = 1.0;           // mm: every centre line stays inside its lung
constexpr double kTerritoryStep = 3.0;      // mm between the territory's sample points (reference chest)
constexpr double kTerritoryMargin = 2.0;    // mm inside the lung
constexpr std::size_t kMinTerritory = 4;    // sample points below which a branch does not split
constexpr double kVesselRatio = 1.0;        // artery radius per bronchial outer radius
constexpr double kVesselGap = 0.6;          // mm between artery and bronchial wall: drawn in [0, this]
constexpr double kRightMainAngle[2] = {28, 34}, kLeftMainAngle[2] = {42, 48};  // from the vertical
constexpr double kRightMainTilt[2] = {8, 14}, kLeftMainTilt[2] = {6, 12};      // backwards
constexpr double kRightMainRatio[2] = {0.76, 0.82}, kLeftMainRatio[2] = {0.70, 0.76};
constexpr double kMainGrowth = 3.0;  // a main bronchus may grow to this many times its drawn length to reach the hilum
constexpr double kHilumDepth[2] = {1.0, 2.0};  // a main bronchus ends this many outer radii inside its lung
                                               // (right, left: the left one passes the aorta and the heart)
constexpr Vec3 kLeftArterySide{0, -0.6, 0.8};  // the left pulmonary artery runs over the left main bronchus
}  // namespace tree

struct TreeNode {
  Vec3 dir{};
  double length = 0, outer = 0;
  Vec3 side_start{}, side_end{};                // unit, perpendicular to dir: where the artery lies at either end
  double vessel_radius = 0, vessel_offset = 0;  // the artery's radius; its axis's distance from the bronchus's
};

class AirwayTree {
 public:
  AirwayTree(const ChestAnatomy& anatomy, const ChestPhantomOptions& options)
      : an_(anatomy), o_(options), rng_(stream_seed(options.seed, kStreamTree)) {
    sample_lungs();
    make_trachea_and_main_bronchi();
    // Breadth first: children are appended behind every branch of their parent's generation.
    for (std::size_t b = 1; b < branches.size(); ++b) split(static_cast<int>(b));
  }

  std::vector<PhantomBranch> branches;
  std::vector<TreeNode> nodes;

 private:
  using Territory = std::vector<uint32_t>;  // indices into lung_points_[lung]

  double draw(const double (&range)[2]) { return rng_.uniform(range[0], range[1]); }

  void sample_lungs() {
    const double step = an_.mm(tree::kTerritoryStep), margin = an_.mm(tree::kTerritoryMargin);
    for (const int lung : {1, 2}) {
      auto& points = lung_points_[lung];
      // A lattice at odd multiples of half a step, symmetric about the midline.
      const auto first = [&](int a) { return static_cast<int64_t>(std::floor(an_.box_lo[a] / step)); };
      const auto last = [&](int a) { return static_cast<int64_t>(std::ceil(an_.box_hi[a] / step)); };
      for (int64_t k = first(2); k < last(2); ++k)
        for (int64_t j = first(1); j < last(1); ++j)
          for (int64_t i = lung == 1 ? first(0) : 0; i < (lung == 1 ? 0 : last(0)); ++i) {
            const Vec3 p{(static_cast<double>(i) + 0.5) * step, (static_cast<double>(j) + 0.5) * step,
                         (static_cast<double>(k) + 0.5) * step};
            if (an_.lung_base_sdf(p, lung) > margin && an_.lung_sdf(p, lung) > margin) points.push_back(p);
          }
    }
  }

  void append(int parent, const Vec3& from, const Vec3& dir, double length, double lumen, double wall, int lung,
              const Vec3& side, double gap, Territory territory) {
    PhantomBranch b;
    b.id = static_cast<int>(branches.size());
    b.parent = parent;
    b.generation = parent < 0 ? 0 : branches[static_cast<std::size_t>(parent)].generation + 1;
    b.from = from;
    b.to = vec3::add(from, scale(dir, length));
    b.lumen_radius_mm = lumen;
    b.wall_mm = wall;
    b.lung = lung;
    TreeNode n;
    n.dir = dir;
    n.length = length;
    n.outer = lumen + wall;
    n.side_start = n.side_end = perpendicular(side, dir);
    n.vessel_radius = tree::kVesselRatio * n.outer;
    n.vessel_offset = n.outer + n.vessel_radius + gap;
    branches.push_back(b);
    nodes.push_back(n);
    territories_.push_back(std::move(territory));
  }

  void make_trachea_and_main_bronchi() {
    const double lumen = an_.mm(ref::kTracheaLumen), wall = an_.mm(ref::kTracheaWall);
    const Vec3 top{an_.trachea_x, an_.trachea_y, an_.box_hi[2] + wall};
    const Vec3 carina{an_.trachea_x, an_.trachea_y, an_.carina_z};
    append(-1, top, {0, 0, -1}, top[2] - carina[2], lumen, wall, 0, {0, -1, 0}, 0, {});
    for (const int lung : {1, 2}) {
      const bool right = lung == 1;
      const double angle = radians(draw(right ? tree::kRightMainAngle : tree::kLeftMainAngle));
      const double tilt = radians(draw(right ? tree::kRightMainTilt : tree::kLeftMainTilt));
      const double r = lumen * draw(right ? tree::kRightMainRatio : tree::kLeftMainRatio);
      const double drawn = 2 * r * draw(tree::kLengthPerDiameter), gap = rng_.uniform(0, tree::kVesselGap);
      const Vec3 dir = unit({(right ? -1 : 1) * std::sin(angle), std::sin(tilt), -std::cos(angle)});
      // Grown until its end, the hilum, lies inside the lung.
      const double need = tree::kHilumDepth[right ? 0 : 1] * (r + o_.wall_mm);
      double length = drawn;
      while (an_.lung_sdf(vec3::add(carina, scale(dir, length)), lung) < need && length < tree::kMainGrowth * drawn)
        length += 0.5 * an_.s;
      const Vec3 side = perpendicular(right ? Vec3{0, -1, 0} : unit(tree::kLeftArterySide), dir);
      Territory all(lung_points_[lung].size());
      for (std::size_t i = 0; i < all.size(); ++i) all[i] = static_cast<uint32_t>(i);
      append(0, carina, dir, length, r, o_.wall_mm, lung, side, gap, std::move(all));
    }
  }

  // How far the centre line can run from start along dir before it comes within `outer` of its lung's surface
  // (sphere tracing), up to `limit`.
  double distance_to_surface(const Vec3& start, const Vec3& dir, double outer, int lung, double limit) const {
    double t = 0;
    while (t < limit) {
      const double d = an_.lung_sdf(vec3::add(start, scale(dir, t)), lung) - outer;
      if (d < 0 && t > 0) return t;
      t += std::max(d, tree::kTraceStep * an_.s);
    }
    return limit;
  }

  // Inside the lung with room for the artery, the room growing over the first half of the child from its start (the
  // hilum, for the lobar bronchi, lies on the lung's surface); clear of every other branch.
  bool fits(const Vec3& start, const Vec3& dir, double length, double outer, int lung, int parent) const {
    for (int s = 1; s <= tree::kFitSamples; ++s) {
      const double t = static_cast<double>(s) / tree::kFitSamples;
      const double ramp =
          branches[static_cast<std::size_t>(parent)].generation == 1 ? tree::kLobarRampIn : tree::kRampIn;
      const double need = std::max(tree::kMinDepth, tree::kLungClearance * outer * std::min(1.0, t / ramp));
      if (an_.lung_sdf(vec3::add(start, scale(dir, length * t)), lung) < need) return false;
    }
    const Vec3 end = vec3::add(start, scale(dir, length)), mid = lerp3(start, end, 0.5);
    const int grandparent = branches[static_cast<std::size_t>(parent)].parent;
    for (std::size_t e = 0; e < branches.size(); ++e) {
      if (static_cast<int>(e) == parent) continue;
      const PhantomBranch& other = branches[e];
      // The grandparent and the parent's sibling meet where the parent starts: there only the child's far half must
      // not overlap them.
      const bool near_relative =
          static_cast<int>(e) == grandparent || (other.parent == grandparent && grandparent >= 0);
      const double need = near_relative ? outer + nodes[e].outer : tree::kCollisionClearance * (outer + nodes[e].outer);
      const double reach = 0.5 * (length + nodes[e].length) + need;
      if (norm(sub(mid, lerp3(other.from, other.to, 0.5))) > reach) continue;
      if (segment_segment_distance(near_relative ? mid : start, end, other.from, other.to) < need) return false;
    }
    return true;
  }

  struct Split {
    std::array<double, 2> ratio{}, lumen{}, outer{}, length{}, jitter{};
    std::array<bool, 2> wanted{};
    double minor_share = 0;  // of the territory, by Murray's flow r^3
    bool lobar = false;
  };

  struct Choice {
    double score = -kInf;
    Vec3 m{};  // the dividing plane's normal: the minor child lies on its + side
    std::array<Vec3, 2> dir{};
    std::array<double, 2> length{0, 0};
    std::array<bool, 2> made{false, false};
    std::array<Territory, 2> part;
  };

  // Siblings share their start, so their tubes overlap near it: over their last 40 % their lumens must be apart,
  // and their ends a septum's width apart.
  bool siblings_apart(const Vec3& start, const Choice& c, const Split& s) const {
    const std::array<Vec3, 2> end{vec3::add(start, scale(c.dir[0], c.length[0])),
                                  vec3::add(start, scale(c.dir[1], c.length[1]))};
    const double lumens = s.lumen[0] + s.lumen[1];
    for (int i = 0; i < 2; ++i) {
      if (segment_segment_distance(lerp3(start, end[i], tree::kSiblingsApartFrom), end[i], start, end[1 - i]) < lumens)
        return false;
      if (point_segment_distance(end[i], start, end[1 - i]) < lumens + o_.wall_mm) return false;
    }
    return true;
  }

  // The ways child i may go on its own side of the dividing plane (normal m) that fit, in order of preference: aimed
  // at its part's centre within its angle range, then at the range's ends, each turned about the parent's axis by
  // growing steps; no longer than a fraction of the way to the lung's surface, so that its own children have room.
  struct Way {
    Vec3 dir{};
    double length = 0;
  };
  std::vector<Way> ways(int b, int i, const Vec3& m, const Vec3& towards, const Split& s) const {
    const PhantomBranch& parent = branches[static_cast<std::size_t>(b)];
    const Vec3 d = nodes[static_cast<std::size_t>(b)].dir, start = parent.to;
    const double(&range)[2] = s.lobar ? (i == 0 ? tree::kLobarMajorAngle : tree::kLobarMinorAngle)
                                      : (i == 0 ? tree::kMajorAngle : tree::kMinorAngle);
    const double lo = radians(range[0]), hi = radians(range[1]);
    const double raw = norm(towards) > 1e-9 ? std::acos(std::clamp(dot(unit(towards), d), -1.0, 1.0)) : lo;
    const double aimed = std::clamp(raw + s.jitter[i], lo, hi);
    std::vector<Way> out;
    for (int k = 0; k < tree::kAzimuthSteps && out.size() < tree::kWays; ++k) {
      const int step = (k + 1) / 2 * (k % 2 ? 1 : -1);
      const Vec3 side = rotate(scale(m, i == 0 ? -1 : 1), d, radians(tree::kAzimuthStepDegrees * step));
      for (const double angle : {aimed, lo, hi}) {
        const Vec3 dir = vec3::add(scale(d, std::cos(angle)), scale(side, std::sin(angle)));
        const double reach =
            tree::kReach * distance_to_surface(start, dir, s.outer[i], parent.lung, s.length[i] / tree::kReach);
        const double length = std::min(s.length[i], reach);
        if (length < tree::kMinLengthPerDiameter * 2 * s.lumen[i]) continue;
        for (const double l : {length, tree::kShortened * length})
          if (fits(start, dir, l, s.outer[i], parent.lung, b)) {
            out.push_back({dir, l});
            break;
          }
      }
    }
    return out;
  }

  // The territory divided by the plane through the branch's axis with normal m, in the children's flow ratio, and
  // the children aimed at their parts' centres.
  Choice try_plane(int b, const Vec3& m, const Split& s) const {
    const PhantomBranch& parent = branches[static_cast<std::size_t>(b)];
    const Vec3 start = parent.to;
    const auto& points = lung_points_[parent.lung];
    Territory order = territories_[static_cast<std::size_t>(b)];
    const auto along = [&](uint32_t i) { return dot(sub(points[i], start), m); };
    const std::size_t cut = order.size() - static_cast<std::size_t>(s.minor_share * static_cast<double>(order.size()));
    std::nth_element(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(cut), order.end(),
                     [&](uint32_t a, uint32_t c) { return along(a) < along(c); });
    Choice c;
    c.m = m;
    c.part[0].assign(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(cut));
    c.part[1].assign(order.begin() + static_cast<std::ptrdiff_t>(cut), order.end());
    std::array<std::vector<Way>, 2> options;
    for (int i = 0; i < 2; ++i) {
      if (!s.wanted[i] || c.part[i].size() < tree::kMinTerritory / 2) continue;
      Vec3 centre{0, 0, 0};
      for (const uint32_t p : c.part[i]) centre = vec3::add(centre, points[p]);
      options[i] = ways(b, i, m, sub(scale(centre, 1.0 / static_cast<double>(c.part[i].size())), start), s);
    }
    // The most preferred pair whose siblings lie apart; else the major child alone, else the minor.
    for (const Way& w0 : options[0])
      for (const Way& w1 : options[1]) {
        c.dir = {w0.dir, w1.dir};
        c.length = {w0.length, w1.length};
        if (siblings_apart(start, c, s)) {
          c.made = {true, true};
          c.score = 2;
          return c;
        }
      }
    for (int i = 0; i < 2; ++i)
      if (!options[i].empty()) {
        c.dir[i] = options[i][0].dir;
        c.length[i] = options[i][0].length;
        c.made[i] = true;
        break;
      }
    c.score = (c.made[0] ? 1 : 0) + (c.made[1] ? 1 : 0);
    return c;
  }

  void split(int b) {
    const PhantomBranch parent = branches[static_cast<std::size_t>(b)];
    const TreeNode node = nodes[static_cast<std::size_t>(b)];
    if (parent.generation + 1 > o_.generations ||
        territories_[static_cast<std::size_t>(b)].size() < tree::kMinTerritory)
      return;
    Split s;
    s.lobar = parent.generation + 1 == 2;
    // The same draws whatever becomes of the children, so that one branch's fate does not shift the others'.
    s.ratio = {draw(tree::kMajorRatio), draw(tree::kMinorRatio)};
    const std::array<double, 2> per_diameter{draw(tree::kLengthPerDiameter), draw(tree::kLengthPerDiameter)};
    const std::array<double, 2> gap{rng_.uniform(0, tree::kVesselGap), rng_.uniform(0, tree::kVesselGap)};
    s.jitter = {radians(rng_.uniform(-tree::kAngleJitter, tree::kAngleJitter)),
                radians(rng_.uniform(-tree::kAngleJitter, tree::kAngleJitter))};
    const double plane_jitter = radians(rng_.uniform(-tree::kPlaneJitterDegrees, tree::kPlaneJitterDegrees));
    const bool flip = rng_.coin();
    for (int i = 0; i < 2; ++i) {
      s.lumen[i] = s.ratio[i] * parent.lumen_radius_mm;
      s.outer[i] = s.lumen[i] + o_.wall_mm;
      s.length[i] = 2 * s.lumen[i] * per_diameter[i];
      s.wanted[i] = 2 * s.lumen[i] >= o_.min_lumen_diameter_mm;
    }
    if (!s.wanted[0] && !s.wanted[1]) return;
    s.minor_share = std::pow(s.ratio[1], 3) / (std::pow(s.ratio[0], 3) + std::pow(s.ratio[1], 3));
    // At right angles to the parent's own plane, whose normal is where the parent's artery starts; the lobar split
    // divides its lung into an upper and a lower part.
    Vec3 m0 = s.lobar ? perpendicular({0, 0, 1}, node.dir) : (flip ? scale(node.side_start, -1) : node.side_start);
    m0 = rotate(m0, node.dir, plane_jitter);
    Choice best;
    for (int r = 0; r < tree::kRotations; ++r) {
      const int step = (r + 1) / 2 * (r % 2 ? 1 : -1);
      const double phi = 2 * kPi * step / tree::kRotations;
      Choice c = try_plane(b, rotate(m0, node.dir, phi), s);
      if (c.score > best.score) best = std::move(c);
      if (best.made[0] && best.made[1]) break;
    }
    if (!best.made[0] && !best.made[1]) return;
    // The artery beside this branch ends on the side normal to its children's plane, clear of both of them.
    const Vec3 across = best.made[0] && best.made[1] ? cross(best.dir[0], best.dir[1])
                                                     : cross(best.dir[best.made[0] ? 0 : 1], node.dir);
    Vec3 normal = perpendicular(across, node.dir);
    if (dot(normal, node.side_start) < 0) normal = scale(normal, -1);
    nodes[static_cast<std::size_t>(b)].side_end = normal;
    territories_[static_cast<std::size_t>(b)].clear();
    territories_[static_cast<std::size_t>(b)].shrink_to_fit();
    for (int i = 0; i < 2; ++i)
      if (best.made[i])
        append(b, parent.to, best.dir[i], best.length[i], s.lumen[i], o_.wall_mm, parent.lung, normal, gap[i],
               std::move(best.part[i]));
  }

  const ChestAnatomy& an_;
  const ChestPhantomOptions& o_;
  Rng rng_;
  std::array<std::vector<Vec3>, 3> lung_points_;  // [1] right, [2] left
  std::vector<Territory> territories_;
};

// The pulmonary artery beside every bronchus: it starts where its parent's ends (beside the parent's end, on the
// side normal to the split, away from both children), turns about its bronchus to the side normal to its own split,
// and keeps its distance, bronchial outer radius + artery radius + a gap of at most kVesselGap, everywhere past its
// first fifth. The main bronchi's arteries start at the pulmonary trunk's bifurcation.
std::vector<PhantomVessel> pulmonary_arteries(const AirwayTree& t, const ChestAnatomy& an) {
  std::vector<PhantomVessel> out;
  for (std::size_t b = 1; b < t.branches.size(); ++b) {
    const PhantomBranch& br = t.branches[b];
    const TreeNode& n = t.nodes[b];
    PhantomVessel v;
    v.branch = br.id;
    v.radius_mm = n.vessel_radius;
    const auto beside = [&](double along, double side_t, double offset) {
      return vec3::add(vec3::add(br.from, scale(n.dir, n.length * along)),
                       scale(slerp(n.side_start, n.side_end, side_t), offset));
    };
    if (br.generation == 1) {
      constexpr double kJoin = 0.3;  // where the pulmonary artery meets its main bronchus
      v.points.push_back(an.trunk_split);
      for (const double along : {kJoin, 0.5, 0.75, 1.0})
        v.points.push_back(beside(along, (along - kJoin) / (1 - kJoin), n.vessel_offset));
    } else {
      v.points.push_back(out[static_cast<std::size_t>(br.parent - 1)].points.back());  // the trachea has none
      for (const double along : {0.2, 0.4, 0.6, 0.8, 1.0}) v.points.push_back(beside(along, along, n.vessel_offset));
    }
    out.push_back(std::move(v));
  }
  return out;
}

// ---- The nodule -------------------------------------------------------------------------------------------------
// Beside a branch of the asked generation (then of the nearest generations), at the middle of its length or a third
// of the way from either end, on whichever side around it has room: in the lung, clear of every other branch and
// of every artery by a few voxels, so that its mask never touches a vessel's.
namespace nodule {
constexpr double kWallGap[2] = {2.5, 5.5};  // mm from its surface to the branch's outer wall (2-6 mm asked)
constexpr double kBranchClearance = 2.0;    // mm from any other bronchial wall
constexpr double kVesselClearance = 2.0;    // mm from any artery's surface, and at least two voxels
constexpr double kLungClearance = 2.0;      // mm of lung around it
constexpr int kDirections = 12;
constexpr double kAlong[3] = {0.5, 0.35, 0.65};
}  // namespace nodule

struct NodulePlace {
  int branch = -1;
  Vec3 centre{};
  double gap = 0;
};

bool nodule_fits(const Vec3& centre, double r, int branch, const AirwayTree& t, const std::vector<Capsule>& arteries,
                 const ChestAnatomy& an, double vessel_margin) {
  const PhantomBranch& own = t.branches[static_cast<std::size_t>(branch)];
  if (an.lung_sdf(centre, own.lung) < r + nodule::kLungClearance) return false;
  for (std::size_t e = 0; e < t.branches.size(); ++e) {
    if (static_cast<int>(e) == branch) continue;
    const PhantomBranch& b = t.branches[e];
    if (point_segment_distance(centre, b.from, b.to) - t.nodes[e].outer < r + nodule::kBranchClearance) return false;
  }
  for (const auto& a : arteries)
    if (point_segment_distance(centre, a.a, a.b) - a.outer < r + vessel_margin) return false;
  return true;
}

NodulePlace place_nodule(const AirwayTree& t, const std::vector<Capsule>& arteries, const ChestAnatomy& an,
                         const ChestPhantomOptions& o, double spacing) {
  Rng rng(stream_seed(o.seed, kStreamNodule));
  const double r = o.nodule_diameter_mm / 2, gap = rng.uniform(nodule::kWallGap[0], nodule::kWallGap[1]);
  const double vessel_margin = std::max(nodule::kVesselClearance, 2 * spacing);
  int deepest = 0;
  for (const auto& b : t.branches) deepest = std::max(deepest, b.generation);
  for (int delta = 0; delta <= deepest; ++delta)
    for (const int sign : {-1, 1}) {
      if (delta == 0 && sign > 0) continue;
      const int generation = o.nodule_near_generation + sign * delta;
      if (generation < 2 || generation > deepest) continue;
      std::vector<int> candidates;
      for (const auto& b : t.branches)
        if (b.generation == generation) candidates.push_back(b.id);
      for (std::size_t i = candidates.size(); i > 1; --i) std::swap(candidates[i - 1], candidates[rng.index(i)]);
      for (const int b : candidates) {
        const PhantomBranch& br = t.branches[static_cast<std::size_t>(b)];
        const TreeNode& n = t.nodes[static_cast<std::size_t>(b)];
        const double first = rng.uniform(0, 2 * kPi);
        for (const double along : nodule::kAlong)
          for (int k = 0; k < nodule::kDirections; ++k) {
            const Vec3 side =
                rotate(n.side_start, n.dir, first + 2 * kPi * k / nodule::kDirections);  // both unit, perpendicular
            const Vec3 centre = vec3::add(lerp3(br.from, br.to, along), scale(side, n.outer + gap + r));
            if (nodule_fits(centre, r, b, t, arteries, an, vessel_margin))
              return {b, centre, point_segment_distance(centre, br.from, br.to) - n.outer - r};
          }
      }
    }
  return {};
}

// ---- Painting the chest -----------------------------------------------------------------------------------------

void paint_soft_tissues(Canvas& c, const ChestAnatomy& an) {
  const Vec3 lo = an.box_lo, hi = an.box_hi;
  const auto ellipsoid_box = [&](const Vec3& centre, const Vec3& semi, double margin) {
    return c.box(sub(an.at(centre), an.at(vec3::add(semi, {margin, margin, margin}))),
                 vec3::add(an.at(centre), an.at(vec3::add(semi, {margin, margin, margin}))));
  };
  c.paint_columns(c.all(), {hu::kFat}, [&](const Vec3& p) { return an.body_sdf(p); });
  c.paint_columns(c.all(), {hu::kSoftTissue}, [&](const Vec3& p) { return an.muscle_sdf(p); });
  c.paint(ellipsoid_box(ref::kLiverCentre, ref::kLiverSemi, 0), {hu::kLiver},
          [&](const Vec3& p) { return std::min(an.liver_sdf(p), an.cavity_sdf(p)); });
  // Mediastinal fat: about the trachea above the carina, in front of the great vessels, round the heart.
  const double fat_r = an.mm(ref::kParatrachealFat), fat_bottom = an.carina_z - an.mm(ref::kParatrachealFatBelowCarina);
  c.paint(c.box({an.trachea_x - fat_r, an.trachea_y - fat_r, fat_bottom},
                {an.trachea_x + fat_r, an.trachea_y + fat_r, hi[2]}),
          {hu::kFat}, [&](const Vec3& p) {
            return std::min({disc_sdf(p, an.trachea_x, an.trachea_y, fat_r), p[2] - fat_bottom, an.cavity_sdf(p)});
          });
  const double ty = an.mm(ref::kThymicFatY), tx = an.mm(ref::kThymicFatSemiX), tyr = an.mm(ref::kThymicFatSemiY);
  const double tz0 = an.mm(ref::kThymicFatBottom), tz1 = an.mm(ref::kThymicFatTop);
  c.paint(c.box({-tx, ty - tyr, tz0}, {tx, ty + tyr, tz1}), {hu::kFat}, [&](const Vec3& p) {
    return std::min({ellipse_sdf(p[0], p[1] - ty, tx, tyr), slab_sdf(p[2], tz0, tz1), an.cavity_sdf(p)});
  });
  const auto heart_box = ellipsoid_box(ref::kHeartCentre, ref::kHeartSemi, ref::kPericardialFat);
  c.paint(heart_box, {hu::kFat},
          [&](const Vec3& p) { return std::min(an.heart_sdf(p) + an.mm(ref::kPericardialFat), an.cavity_sdf(p)); });
  c.paint(heart_box, {hu::kSoftTissue}, [&](const Vec3& p) { return std::min(an.heart_sdf(p), an.cavity_sdf(p)); });
  for (const int lung : {1, 2}) {
    const Vec3 centre{(lung == 1 ? -1 : 1) * ref::kLungCentre[0], ref::kLungCentre[1], ref::kLungCentre[2]};
    c.paint(ellipsoid_box(centre, ref::kLungSemi, 0), {hu::kLung, kChestNone, lung},
            [&](const Vec3& p) { return an.lung_base_sdf(p, lung); });
  }
  const double ex = an.mm(ref::kEsophagusX), ey = an.mm(ref::kEsophagusY), er = an.mm(ref::kEsophagusRadius);
  c.paint_columns(c.box({ex - er, ey - er, lo[2]}, {ex + er, ey + er, hi[2]}), {hu::kSoftTissue},
                  [&](const Vec3& p) { return std::min(an.esophagus_sdf(p), an.cavity_sdf(p)); });
}

void paint_bones(Canvas& c, const ChestAnatomy& an) {
  paint_spine(c, an.s, an.box_lo[2], an.box_hi[2], kChestBone);
  const double stx = an.mm(ref::kSternumSemiX), sty = an.mm(ref::kSternumSemiY), stc = an.mm(ref::kSternumY);
  const IndexBox sternum =
      c.box({-stx, stc - sty, an.mm(ref::kSternumBottom)}, {stx, stc + sty, an.mm(ref::kSternumTop)});
  c.paint(sternum, {hu::kCorticalBone, kChestBone}, [&](const Vec3& p) { return an.sternum_sdf(p); });
  c.paint(sternum, {hu::kMarrow, kChestBone},
          [&](const Vec3& p) { return an.sternum_sdf(p) - an.mm(ref::kSternumCortex); });
  std::vector<Capsule> ribs;
  for (const auto& rib : an.ribs)
    append_polyline(ribs, rib, an.mm(ref::kRibRadius), an.mm(ref::kRibRadius - ref::kRibCortex));
  const Layer marrow{hu::kMarrow, kChestBone};
  paint_tubes(c, ribs, {hu::kCorticalBone, kChestBone}, &marrow);
}

std::vector<Capsule> artery_capsules(const std::vector<PhantomVessel>& vessels) {
  std::vector<Capsule> out;
  for (const auto& v : vessels) append_polyline(out, v.points, v.radius_mm, 0);
  return out;
}

void paint_vessels_and_airways(Canvas& c, const ChestAnatomy& an, const AirwayTree& t,
                               const std::vector<Capsule>& arteries, const ChestPhantomOptions& o) {
  const double aorta_blood = o.contrast ? hu::kAortaContrast : hu::kBlood;
  const double artery_blood = o.contrast ? hu::kPulmonaryContrast : hu::kBlood;
  std::vector<Capsule> aorta;
  append_polyline(aorta, an.aorta, an.mm(ref::kAortaRadius + ref::kAortaSleeve), an.mm(ref::kAortaRadius));
  const Layer aorta_blood_layer{aorta_blood, kChestAorta, 0};
  paint_tubes(c, aorta, {hu::kFat, kChestNone, 0}, &aorta_blood_layer);
  paint_tubes(c, {{an.trunk_split, an.trunk_root, an.mm(ref::kTrunkRadius), 0}}, {artery_blood, kChestLungVessels, 0},
              nullptr);
  paint_tubes(c, arteries, {artery_blood, kChestLungVessels}, nullptr);
  std::vector<Capsule> airway;
  for (const auto& b : t.branches) airway.push_back({b.from, b.to, b.lumen_radius_mm + b.wall_mm, b.lumen_radius_mm});
  const Layer lumen{hu::kAir, kChestNone, kKeep, true};
  paint_tubes(c, airway, {hu::kSoftTissue, kChestNone}, &lumen);
}

// ---- Noise and storage ------------------------------------------------------------------------------------------
// Gaussian noise of noise_hu on every voxel, each slice from its own stream (so any thread count gives the same
// bytes), then clamped to the scanner's range and stored as asked.

Volume finish_scan(const std::vector<float>& values, const Grid& grid, const ChestPhantomOptions& o) {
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

// ---- Gas-holding scans without an airway ------------------------------------------------------------------------
// An abdomen, a pelvis and a head, on the reference field of view of the chest and scaled the same way, for the
// "no trachea here" tests: each holds gas (bowel, sinuses) inside the body, none of it in the top sixth of the box,
// and no air tube runs down from the top. Gas pockets have a soft-tissue wall (bowel) or a thin bony one (sinuses).
namespace gas {
constexpr double kTopFreeShare = 1.0 / 6;  // of the box's height, free of gas at the top
constexpr double kBowelWall = 3, kSinusWall = 1.5;
// Abdomen
constexpr double kAbdomenSemiX = 102, kAbdomenSemiY = 80, kAbdomenFat = 15, kAbdomenWall = 25;
constexpr Vec3 kLiverCentre{-40, -5, 30}, kLiverSemi{62, 55, 75};
constexpr Vec3 kSpleenCentre{58, 30, 45}, kSpleenSemi{20, 26, 35};
constexpr Vec3 kKidneyCentre{48, 40, -10}, kKidneySemi{20, 15, 45};  // the left one; the right one mirrored
constexpr double kAortaX = 8, kAortaY = 14, kAortaRadius = 10, kCavaX = -18, kCavaY = 14, kCavaRadius = 11;
constexpr Vec3 kBowelCentre{0, -25, -30}, kBowelSemi{60, 35, 60};  // small-bowel loops, fluid and wall as one
constexpr Vec3 kStomachCentre{35, -30, 50}, kStomachSemi{32, 25, 28};
constexpr double kStomachFluidTop = 48;  // z of the air-fluid level
constexpr double kColonRadius = 18;
constexpr Vec3 kColon[] = {{-68, -5, -80}, {-68, -5, 15}, {-60, -25, 22}, {-20, -50, 2},
                           {20, -50, 2},   {60, -25, 18}, {68, -5, 10},   {68, -5, -80}};
constexpr int kPockets = 6;
constexpr Vec3 kPocketRegionCentre{0, -25, -35}, kPocketRegionSemi{40, 22, 40};
constexpr double kPocketRadius[2] = {5, 12};
// Pelvis
constexpr double kPelvisSemiX = 105, kPelvisSemiY = 82, kPelvisFat = 20;
constexpr double kPelvicFatSemiX = 72, kPelvicFatSemiY = 52;
constexpr double kRingY = 5, kRingSemiX = 88, kRingSemiY = 62, kRingThickness = 12, kRingBottom = -45, kRingTop = 55;
constexpr double kPelvisCortex = 2.5;
constexpr double kSacrumY = 60, kSacrumSemiX = 40, kSacrumSemiY = 14, kSacrumBottom = -20;
constexpr Vec3 kFemoralHead{80, 0, -70}, kFemoralShaftEnd{100, 10, -150};
constexpr double kFemoralHeadRadius = 24, kFemoralShaftRadius = 14;
constexpr Vec3 kBladderCentre{0, -35, -50}, kBladderSemi{40, 30, 30};
constexpr Vec3 kRectalGasCentre{0, 45, -55}, kRectalGasSemi{16, 14, 24};
constexpr Vec3 kSigmoidGas[] = {{-22, 15, 8}, {18, 5, 22}};
constexpr double kSigmoidGasRadius[2] = {8, 14};
constexpr Vec3 kIliacTop{12, 22, 60}, kIliacBottom{45, 0, -60};
constexpr double kIliacRadius = 7;
// Head
constexpr Vec3 kHeadCentre{0, 5, 15}, kHeadSemi{72, 86, 100};
constexpr double kScalp = 5, kOuterTable = 2, kDiploe = 3, kInnerTable = 2;  // skull layers from the scalp inwards
constexpr double kSkullBaseZ = -30, kSkullBaseThickness = 6;
constexpr Vec3 kVentricle{9, 5, 30}, kVentricleSemi{6, 22, 12};
constexpr Vec3 kEye{32, -52, -5};
constexpr double kEyeRadius = 12, kOrbitRadius = 16;
constexpr Vec3 kFrontalSinus{0, -70, 40}, kFrontalSinusSemi{18, 7, 12};
constexpr Vec3 kMaxillarySinus{28, -52, -52}, kMaxillarySinusSemi{14, 17, 18};
constexpr Vec3 kSphenoidSinus{0, -25, -42}, kSphenoidSinusSemi{12, 10, 9};
constexpr Vec3 kEthmoidCells[] = {{10, -55, -22}, {14, -48, -26}, {8, -60, -30}};
constexpr double kEthmoidRadius = 4.5;
constexpr Vec3 kMastoid{55, 25, -42};
constexpr double kMastoidRadius = 8;
constexpr Vec3 kNasalCavity{0, -62, -52}, kNasalCavitySemi{7, 18, 14};
constexpr double kNeckY = 15, kNeckSemiX = 55, kNeckSemiY = 50, kNeckTop = -55, kNeckFat = 6;
constexpr double kCervicalY = 30, kCervicalRadius = 9, kCervicalTop = -45;
}  // namespace gas

struct GasPainter {
  Canvas& c;
  double s;
  const ChestPhantomOptions& o;

  double mm(double reference_mm) const { return s * reference_mm; }
  Vec3 at(const Vec3& reference) const { return scale(reference, s); }
  Vec3 mirrored(const Vec3& v) const { return {-v[0], v[1], v[2]}; }
  double blood() const { return o.contrast ? hu::kAortaContrast : hu::kBlood; }

  IndexBox box_around(const Vec3& centre, const Vec3& semi, double margin) const {
    const Vec3 m{margin, margin, margin};
    return c.box(sub(sub(centre, semi), m), vec3::add(vec3::add(centre, semi), m));
  }
  // Body: fat under the skin, muscle within.
  void body(double semi_x, double semi_y, double fat) {
    const double a = mm(semi_x), b = mm(semi_y), f = mm(fat);
    c.paint_columns(c.all(), {hu::kFat}, [&](const Vec3& p) { return ellipse_sdf(p[0], p[1], a, b); });
    c.paint_columns(c.all(), {hu::kSoftTissue}, [&](const Vec3& p) { return ellipse_sdf(p[0], p[1], a - f, b - f); });
  }
  void ellipsoid(const Vec3& centre_ref, const Vec3& semi_ref, double value, double shrink = 0) {
    const Vec3 centre = at(centre_ref), semi = at(semi_ref);
    c.paint(box_around(centre, semi, 0), {value},
            [&](const Vec3& p) { return ellipsoid_sdf(p, centre, semi) - shrink; });
  }
  // A pocket of `inside` (gas, fluid) in a wall of `wall_value` wall_mm thick.
  void pocket(const Vec3& centre, const Vec3& semi, double wall_mm, double wall_value, double inside) {
    c.paint(box_around(centre, semi, wall_mm), {wall_value},
            [&](const Vec3& p) { return ellipsoid_sdf(p, centre, semi) + wall_mm; });
    c.paint(box_around(centre, semi, 0), {inside}, [&](const Vec3& p) { return ellipsoid_sdf(p, centre, semi); });
  }
  void tube(const std::vector<Vec3>& points, double radius, double wall_mm, double wall_value, double inside) {
    std::vector<Capsule> caps;
    append_polyline(caps, points, radius + wall_mm, radius);
    const Layer lumen{inside};
    paint_tubes(c, caps, {wall_value}, &lumen);
  }
  void bone_ellipsoid(const Vec3& centre, const Vec3& semi, double cortex) {
    c.paint(box_around(centre, semi, 0), {hu::kCorticalBone},
            [&](const Vec3& p) { return ellipsoid_sdf(p, centre, semi); });
    c.paint(box_around(centre, semi, 0), {hu::kMarrow},
            [&](const Vec3& p) { return ellipsoid_sdf(p, centre, semi) - cortex; });
  }
};

void paint_abdomen(GasPainter& g, Rng& rng) {
  Canvas& c = g.c;
  g.body(gas::kAbdomenSemiX, gas::kAbdomenSemiY, gas::kAbdomenFat);
  const double ca = g.mm(gas::kAbdomenSemiX - gas::kAbdomenWall), cb = g.mm(gas::kAbdomenSemiY - gas::kAbdomenWall);
  c.paint_columns(c.all(), {hu::kFat}, [&](const Vec3& p) { return ellipse_sdf(p[0], p[1], ca, cb); });
  paint_spine(c, g.s, -kInf, kInf, kKeep);
  g.ellipsoid(gas::kLiverCentre, gas::kLiverSemi, hu::kLiver);
  g.ellipsoid(gas::kSpleenCentre, gas::kSpleenSemi, hu::kLiver - 10);
  g.ellipsoid(gas::kKidneyCentre, gas::kKidneySemi, hu::kSoftTissue - 10);
  g.ellipsoid(g.mirrored(gas::kKidneyCentre), gas::kKidneySemi, hu::kSoftTissue - 10);
  for (const auto& [x, y, r] : {std::array<double, 3>{gas::kAortaX, gas::kAortaY, gas::kAortaRadius},
                                std::array<double, 3>{gas::kCavaX, gas::kCavaY, gas::kCavaRadius}}) {
    const double cx = g.mm(x), cy = g.mm(y), cr = g.mm(r);
    c.paint_columns(c.box({cx - cr, cy - cr, -kInf}, {cx + cr, cy + cr, kInf}), {g.blood()},
                    [&](const Vec3& p) { return disc_sdf(p, cx, cy, cr); });
  }
  g.ellipsoid(gas::kBowelCentre, gas::kBowelSemi, hu::kSoftTissue - 5);
  // The stomach: fluid below its air-fluid level, gas above.
  const Vec3 sc = g.at(gas::kStomachCentre), ss = g.at(gas::kStomachSemi);
  g.pocket(sc, ss, g.mm(gas::kBowelWall), hu::kSoftTissue, hu::kFluid);
  const double level = g.mm(gas::kStomachFluidTop);
  c.paint(g.box_around(sc, ss, 0), {hu::kAir},
          [&](const Vec3& p) { return std::min(ellipsoid_sdf(p, sc, ss), p[2] - level); });
  std::vector<Vec3> colon;
  for (const auto& p : gas::kColon) colon.push_back(g.at(p));
  g.tube(colon, g.mm(gas::kColonRadius), g.mm(gas::kBowelWall), hu::kSoftTissue, hu::kAir);
  for (int i = 0; i < gas::kPockets; ++i) {
    // Uniform in the pocket region's ellipsoid, by rejection.
    Vec3 u{2, 2, 2};
    while (dot(u, u) > 1) u = {rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)};
    const Vec3 centre = vec3::add(g.at(gas::kPocketRegionCentre),
                                  {u[0] * g.mm(gas::kPocketRegionSemi[0]), u[1] * g.mm(gas::kPocketRegionSemi[1]),
                                   u[2] * g.mm(gas::kPocketRegionSemi[2])});
    const double r = g.mm(rng.uniform(gas::kPocketRadius[0], gas::kPocketRadius[1]));
    g.pocket(centre, {r, r, r}, g.mm(gas::kBowelWall), hu::kSoftTissue, hu::kAir);
  }
}

void paint_pelvis(GasPainter& g, Rng& rng) {
  Canvas& c = g.c;
  g.body(gas::kPelvisSemiX, gas::kPelvisSemiY, gas::kPelvisFat);
  const double fa = g.mm(gas::kPelvicFatSemiX), fb = g.mm(gas::kPelvicFatSemiY);
  c.paint_columns(c.all(), {hu::kFat}, [&](const Vec3& p) { return ellipse_sdf(p[0], p[1], fa, fb); });
  // The bony ring: an elliptic annulus of the iliac bones and the pubis, cortex over marrow.
  const double ry = g.mm(gas::kRingY), ra = g.mm(gas::kRingSemiX), rb = g.mm(gas::kRingSemiY),
               rt = g.mm(gas::kRingThickness);
  const double z0 = g.mm(gas::kRingBottom), z1 = g.mm(gas::kRingTop), cortex = g.mm(gas::kPelvisCortex);
  const auto ring = [&](const Vec3& p) {
    return std::min({ellipse_sdf(p[0], p[1] - ry, ra, rb), -ellipse_sdf(p[0], p[1] - ry, ra - rt, rb - rt),
                     slab_sdf(p[2], z0, z1)});
  };
  const IndexBox ring_box = c.box({-ra, ry - rb, z0}, {ra, ry + rb, z1});
  c.paint(ring_box, {hu::kCorticalBone}, ring);
  c.paint(ring_box, {hu::kMarrow}, [&](const Vec3& p) { return ring(p) - cortex; });
  const double sy = g.mm(gas::kSacrumY), sa = g.mm(gas::kSacrumSemiX), sb = g.mm(gas::kSacrumSemiY);
  const double sz = g.mm(gas::kSacrumBottom);
  const auto sacrum = [&](const Vec3& p) { return std::min(ellipse_sdf(p[0], p[1] - sy, sa, sb), p[2] - sz); };
  const IndexBox sacrum_box = c.box({-sa, sy - sb, sz}, {sa, sy + sb, kInf});
  c.paint(sacrum_box, {hu::kCorticalBone}, sacrum);
  c.paint(sacrum_box, {hu::kMarrow}, [&](const Vec3& p) { return sacrum(p) - cortex; });
  for (const double side : {-1.0, 1.0}) {
    const Vec3 head = g.at({side * gas::kFemoralHead[0], gas::kFemoralHead[1], gas::kFemoralHead[2]});
    const Vec3 shaft = g.at({side * gas::kFemoralShaftEnd[0], gas::kFemoralShaftEnd[1], gas::kFemoralShaftEnd[2]});
    const Layer marrow{hu::kMarrow};
    paint_tubes(c, {{head, shaft, g.mm(gas::kFemoralShaftRadius), g.mm(gas::kFemoralShaftRadius) - cortex}},
                {hu::kCorticalBone}, &marrow);
    const double hr = g.mm(gas::kFemoralHeadRadius);
    g.bone_ellipsoid(head, {hr, hr, hr}, cortex);
    const Vec3 top = g.at({side * gas::kIliacTop[0], gas::kIliacTop[1], gas::kIliacTop[2]});
    const Vec3 bottom = g.at({side * gas::kIliacBottom[0], gas::kIliacBottom[1], gas::kIliacBottom[2]});
    paint_tubes(c, {{top, bottom, g.mm(gas::kIliacRadius), 0}}, {g.blood()}, nullptr);
  }
  g.pocket(g.at(gas::kBladderCentre), g.at(gas::kBladderSemi), g.mm(gas::kBowelWall), hu::kSoftTissue, hu::kFluid);
  g.pocket(g.at(gas::kRectalGasCentre), g.at(gas::kRectalGasSemi), g.mm(gas::kBowelWall), hu::kSoftTissue, hu::kAir);
  for (const auto& centre : gas::kSigmoidGas) {
    const double r = g.mm(rng.uniform(gas::kSigmoidGasRadius[0], gas::kSigmoidGasRadius[1]));
    g.pocket(g.at(centre), {r, r, r}, g.mm(gas::kBowelWall), hu::kSoftTissue, hu::kAir);
  }
}

void paint_head(GasPainter& g) {
  Canvas& c = g.c;
  // The neck below the head: soft tissue in a thin fat layer, the cervical spine; no pharynx, so no air tube.
  const double ny = g.mm(gas::kNeckY), na = g.mm(gas::kNeckSemiX), nb = g.mm(gas::kNeckSemiY), nt = g.mm(gas::kNeckTop);
  const double nf = g.mm(gas::kNeckFat);
  const IndexBox neck = c.box({-na, ny - nb, -kInf}, {na, ny + nb, nt});
  c.paint(neck, {hu::kFat}, [&](const Vec3& p) { return std::min(ellipse_sdf(p[0], p[1] - ny, na, nb), nt - p[2]); });
  c.paint(neck, {hu::kSoftTissue},
          [&](const Vec3& p) { return std::min(ellipse_sdf(p[0], p[1] - ny, na - nf, nb - nf), nt - p[2]); });
  const double cy = g.mm(gas::kCervicalY), cr = g.mm(gas::kCervicalRadius), ct = g.mm(gas::kCervicalTop);
  const IndexBox cervical = c.box({-cr, cy - cr, -kInf}, {cr, cy + cr, ct});
  c.paint(cervical, {hu::kCorticalBone}, [&](const Vec3& p) { return std::min(disc_sdf(p, 0, cy, cr), ct - p[2]); });
  c.paint(cervical, {hu::kMarrow},
          [&](const Vec3& p) { return std::min(disc_sdf(p, 0, cy, cr), ct - p[2]) - g.mm(gas::kPelvisCortex); });
  // Scalp, the skull's outer table, diploe and inner table, the brain above the skull base, the face below it.
  const Vec3 hc = g.at(gas::kHeadCentre), hs = g.at(gas::kHeadSemi);
  const IndexBox head = g.box_around(hc, hs, 0);
  const auto h = [&](const Vec3& p) { return ellipsoid_sdf(p, hc, hs); };
  double depth = 0;
  for (const auto& [thickness, value] :
       {std::pair{0.0, hu::kSoftTissue}, std::pair{gas::kScalp, hu::kSkull},
        std::pair{gas::kOuterTable, hu::kMarrow + 250}, std::pair{gas::kDiploe, hu::kSkull}}) {
    depth += g.mm(thickness);
    c.paint(head, {value}, [&](const Vec3& p) { return h(p) - depth; });
  }
  depth += g.mm(gas::kInnerTable);
  const double base = g.mm(gas::kSkullBaseZ), base_t = g.mm(gas::kSkullBaseThickness);
  c.paint(head, {hu::kBrain}, [&](const Vec3& p) { return std::min(h(p) - depth, p[2] - base); });
  c.paint(head, {hu::kSoftTissue}, [&](const Vec3& p) { return std::min(h(p) - depth, base - base_t - p[2]); });
  for (const double side : {-1.0, 1.0}) {
    const Vec3 v = g.at({side * gas::kVentricle[0], gas::kVentricle[1], gas::kVentricle[2]});
    const Vec3 vs = g.at(gas::kVentricleSemi);
    c.paint(g.box_around(v, vs, 0), {hu::kFluid}, [&](const Vec3& p) { return ellipsoid_sdf(p, v, vs); });
    const Vec3 eye = g.at({side * gas::kEye[0], gas::kEye[1], gas::kEye[2]});
    const double er = g.mm(gas::kEyeRadius), orr = g.mm(gas::kOrbitRadius);
    g.pocket(eye, {er, er, er}, orr - er, hu::kFat, hu::kFluid);
    g.pocket(g.at({side * gas::kMaxillarySinus[0], gas::kMaxillarySinus[1], gas::kMaxillarySinus[2]}),
             g.at(gas::kMaxillarySinusSemi), g.mm(gas::kSinusWall), hu::kCorticalBone, hu::kAir);
    const double mr = g.mm(gas::kMastoidRadius);
    g.pocket(g.at({side * gas::kMastoid[0], gas::kMastoid[1], gas::kMastoid[2]}), {mr, mr, mr}, g.mm(gas::kSinusWall),
             hu::kCorticalBone, hu::kAir);
    for (const auto& cell : gas::kEthmoidCells) {
      const double r = g.mm(gas::kEthmoidRadius);
      g.pocket(g.at({side * cell[0], cell[1], cell[2]}), {r, r, r}, g.mm(gas::kSinusWall), hu::kCorticalBone, hu::kAir);
    }
  }
  c.paint(head, {hu::kCorticalBone},
          [&](const Vec3& p) { return std::min(h(p) - depth, slab_sdf(p[2], base - base_t, base)); });
  for (const auto& [centre, semi] :
       {std::pair{gas::kFrontalSinus, gas::kFrontalSinusSemi}, std::pair{gas::kSphenoidSinus, gas::kSphenoidSinusSemi},
        std::pair{gas::kNasalCavity, gas::kNasalCavitySemi}})
    g.pocket(g.at(centre), g.at(semi), g.mm(gas::kSinusWall), hu::kCorticalBone, hu::kAir);
}

// Its canvas alone takes 4 bytes a voxel, and more than a billion voxels is surely a slip of a unit.
constexpr double kMaxVoxels = 1e9;

void check_options(const ChestPhantomOptions& o) {
  const auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  if (!positive(o.spacing_mm)) throw UsageError("phantom: the spacing must be a positive number of mm");
  for (const double s : o.size_mm)
    if (!positive(s) || s / o.spacing_mm > 1e5) throw UsageError("phantom: each side must be a positive size in mm");
  double voxels = 1;
  for (const double s : o.size_mm) voxels *= std::round(s / o.spacing_mm);
  if (voxels > kMaxVoxels)
    throw UsageError("phantom: " + std::to_string(static_cast<long long>(voxels)) + " voxels, more than the " +
                     std::to_string(static_cast<long long>(kMaxVoxels)) + " a phantom may have");
  if (!(std::isfinite(o.noise_hu) && o.noise_hu >= 0)) throw UsageError("phantom: the noise must be >= 0 HU");
  if (o.generations < 0) throw UsageError("phantom: the generations must be >= 0");
  if (!positive(o.min_lumen_diameter_mm) || !positive(o.wall_mm) || !positive(o.window_width))
    throw UsageError("phantom: diameters, wall and window width must be positive");
  if (o.nodule && !positive(o.nodule_diameter_mm)) throw UsageError("phantom: the nodule diameter must be positive");
}

}  // namespace

const char* chest_label_name(int label) {
  switch (label) {
    case kChestLungVessels:
      return "lung vessels";
    case kChestNodule:
      return "nodule";
    case kChestAorta:
      return "aorta";
    case kChestBone:
      return "bone";
    default:
      return "";
  }
}

Grid phantom_grid(const ChestPhantomOptions& o) {
  check_options(o);
  Grid g;
  for (int a = 0; a < 3; ++a) {
    g.size[a] = std::max<int64_t>(1, static_cast<int64_t>(std::llround(o.size_mm[a] / o.spacing_mm)));
    g.spacing[a] = o.spacing_mm;
    g.origin[a] = -0.5 * static_cast<double>(g.size[a] - 1) * o.spacing_mm;
  }
  return g;
}

ChestPhantom make_chest_phantom(const ChestPhantomOptions& o) {
  const Grid grid = phantom_grid(o);
  const ChestAnatomy an(o);
  const AirwayTree tree(an, o);
  ChestPhantom out;
  out.branches = tree.branches;
  out.vessels = pulmonary_arteries(tree, an);
  out.aorta_centre_line = an.aorta;
  out.aorta_radius_mm = an.mm(ref::kAortaRadius);
  out.carina = tree.branches[0].to;
  const std::vector<Capsule> arteries = artery_capsules(out.vessels);
  NodulePlace nodule;
  if (o.nodule) nodule = place_nodule(tree, arteries, an, o, o.spacing_mm);

  Canvas canvas(grid, o.threads, true);
  paint_soft_tissues(canvas, an);
  paint_bones(canvas, an);
  paint_vessels_and_airways(canvas, an, tree, arteries, o);
  if (nodule.branch >= 0) {
    const double r = o.nodule_diameter_mm / 2;
    const Vec3 c = nodule.centre;
    canvas.paint(canvas.box(sub(c, {r, r, r}), vec3::add(c, {r, r, r})), {hu::kNodule, kChestNodule},
                 [&](const Vec3& p) { return r - norm(sub(p, c)); });
    out.nodule_centre = c;
    out.nodule_radius_mm = r;
    out.nodule_branch = nodule.branch;
    out.nodule_wall_gap_mm = nodule.gap;
  }
  out.ct = finish_scan(canvas.hu(), grid, o);
  out.airway_lumen = canvas.lumen;
  out.labels = canvas.labels;
  out.lungs = canvas.lungs;
  return out;
}

Volume make_gas_phantom(BodyPart part, const ChestPhantomOptions& o) {
  const Grid grid = phantom_grid(o);
  Canvas canvas(grid, o.threads, false);
  GasPainter painter{canvas, reference_scale(o), o};
  Rng rng(stream_seed(o.seed, kStreamGas));
  switch (part) {
    case BodyPart::Abdomen:
      paint_abdomen(painter, rng);
      break;
    case BodyPart::Pelvis:
      paint_pelvis(painter, rng);
      break;
    case BodyPart::Head:
      paint_head(painter);
      break;
  }
  return finish_scan(canvas.hu(), grid, o);
}

}  // namespace ve
