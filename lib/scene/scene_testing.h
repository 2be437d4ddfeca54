// Phantoms for the scene stage's tests: volumes built from a per-voxel function with partial volume and seeded
// Gaussian noise, and the masks a segmentation made elsewhere would give (true, shifted, dilated, eroded).
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <random>
#include <vector>

#include "core/vec3_ops.h"
#include "core/volume.h"

namespace ve::scene_testing {

inline Grid cube_grid(int64_t n, double spacing = 1.0) {
  Grid g;
  g.size = {n, n, n};
  g.spacing = {spacing, spacing, spacing};
  return g;
}

inline Vec3 centre_of(const Grid& g, int64_t v) {
  const int64_t x = v % g.size[0], y = (v / g.size[0]) % g.size[1], z = v / (g.size[0] * g.size[1]);
  return g.index_to_world({double(x), double(y), double(z)});
}

// Gaussian noise from the raw bits of a fixed-seed generator (Box-Muller), not std::normal_distribution, whose output
// differs between standard libraries.
struct Noise {
  std::mt19937_64 bits;
  explicit Noise(uint64_t seed) : bits(seed) {}
  double uniform() { return (static_cast<double>(bits() >> 11) + 0.5) * (1.0 / 9007199254740992.0); }
  double gaussian() { return std::sqrt(-2.0 * std::log(uniform())) * std::cos(6.283185307179586 * uniform()); }
};

// value(p) at every voxel centre, plus noise of sigma `noise`, rounded into int16.
inline Volume sampled(const Grid& g, const std::function<double(const Vec3&)>& value, double noise, uint64_t seed) {
  Volume v(g, ScalarType::Int16);
  Noise n(seed);
  for (int64_t i = 0; i < g.voxel_count(); ++i) v.set_value(i, value(centre_of(g, i)) + noise * n.gaussian());
  return v;
}

// The partial-volume mix of `inside` and `outside` across a boundary at signed distance d (mm, positive inside),
// linear over one voxel of size `voxel`: a voxel's mean over a boundary crossing it.
inline double blend(double d, double voxel, double inside, double outside) {
  const double w = std::clamp(0.5 + d / voxel, 0.0, 1.0);
  return outside + w * (inside - outside);
}

// A mask of label `label` where inside(p) holds at the voxel centre, moved by `shift` voxels along x, and grown
// (grow > 0) or shrunk (grow < 0) by |grow| voxels of the 6-neighbourhood.
inline std::vector<uint16_t> mask_of(const Grid& g, const std::function<bool(const Vec3&)>& inside, uint16_t label,
                                     int shift = 0, int grow = 0) {
  const int64_t n = g.voxel_count();
  std::vector<uint16_t> m(static_cast<std::size_t>(n), 0);
  for (int64_t i = 0; i < n; ++i) {
    const int64_t x = i % g.size[0];
    const int64_t from = x - shift;
    if (from < 0 || from >= g.size[0]) continue;
    if (inside(centre_of(g, i - shift))) m[static_cast<std::size_t>(i)] = label;
  }
  const int64_t step[3] = {1, g.size[0], g.size[0] * g.size[1]};
  for (int r = 0; r < std::abs(grow); ++r) {
    std::vector<uint16_t> next = m;
    for (int64_t i = 0; i < n; ++i) {
      const int64_t c[3] = {i % g.size[0], (i / g.size[0]) % g.size[1], i / (g.size[0] * g.size[1])};
      for (int a = 0; a < 3; ++a)
        for (int s = -1; s <= 1; s += 2) {
          const int64_t q = c[a] + s;
          if (q < 0 || q >= g.size[static_cast<std::size_t>(a)]) continue;
          const uint16_t nb = m[static_cast<std::size_t>(i + s * step[a])];
          if (grow > 0 && nb == label) next[static_cast<std::size_t>(i)] = label;
          if (grow < 0 && nb != label) next[static_cast<std::size_t>(i)] = 0;
        }
    }
    m = std::move(next);
  }
  return m;
}

}  // namespace ve::scene_testing
