// Sampling the scene's fields at voxels: object 0 is the scan itself (the organ field), object k label k's field.
// Templated on the scan type T and the label type L so that hot loops read the data in its own type.
#pragma once
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>

#include "octree/object_field.h"
#include "core/volume.h"

namespace ve {

// Per-object parameters in the form the inner loops want them.
struct ObjectFieldView {
  uint32_t label = 0;
  FieldKind kind = FieldKind::Masked;
  float offset = 0, floor = 0;
  const float* field = nullptr;
  std::array<int64_t, 3> box_lo{0, 0, 0}, box_size{0, 0, 0};
  float outside = 0;
};

inline ObjectFieldView make_field_view(const ObjectField& f) {
  ObjectFieldView v;
  v.label = f.label;
  v.kind = f.kind;
  v.offset = static_cast<float>(f.offset);
  v.floor = static_cast<float>(f.floor);
  if (f.kind == FieldKind::Volume && !f.field.empty()) {
    v.field = f.field.data<float>();
    v.box_lo = f.box_origin;
    v.box_size = f.field.grid().size;
    v.outside = f.outside;
  }
  return v;
}

template <class T, class L>
struct FieldSampler {
  const T* scan = nullptr;
  const L* labels = nullptr;  // may be null when the scene has no label volume
  std::array<int64_t, 3> size{0, 0, 0};
  int64_t sy = 0, sz = 0;  // strides

  FieldSampler() = default;
  FieldSampler(const T* s, const L* l, const std::array<int64_t, 3>& n)
      : scan(s), labels(l), size(n), sy(n[0]), sz(n[0] * n[1]) {}

  int64_t index(int64_t i, int64_t j, int64_t k) const { return i + j * sy + k * sz; }

  float organ(int64_t idx) const { return static_cast<float>(scan[idx]); }

  float object(const ObjectFieldView& o, int64_t i, int64_t j, int64_t k) const {
    if (o.kind == FieldKind::Volume) {
      const int64_t a = i - o.box_lo[0], b = j - o.box_lo[1], c = k - o.box_lo[2];
      if (a < 0 || b < 0 || c < 0 || a >= o.box_size[0] || b >= o.box_size[1] || c >= o.box_size[2])
        return o.outside;
      return o.field[a + o.box_size[0] * (b + o.box_size[1] * c)];
    }
    return labelled(o, index(i, j, k));
  }

  // A masked or lifted object at voxel idx: the scan where the label is the object's (raised by the offset when
  // lifted), elsewhere the scan clamped to the floor.
  float labelled(const ObjectFieldView& o, int64_t idx) const {
    const float s = static_cast<float>(scan[idx]);
    if (labels && static_cast<uint32_t>(labels[idx]) == o.label) return o.kind == FieldKind::Lifted ? s + o.offset : s;
    return std::min(s, o.floor);
  }

  // object < 0 means the organ field.
  float value(const ObjectFieldView* o, int64_t i, int64_t j, int64_t k) const {
    return o ? object(*o, i, j, k) : organ(index(i, j, k));
  }

  // The organ field's corners of cell (i,j,k), as corners(nullptr, ...) gives them; inlined into the renderer's
  // commonest loop.
  [[gnu::always_inline]] void organ_corners(int64_t i, int64_t j, int64_t k, float c[8]) const {
    const int64_t idx = index(i, j, k);
    c[0] = static_cast<float>(scan[idx]);
    c[1] = static_cast<float>(scan[idx + 1]);
    c[2] = static_cast<float>(scan[idx + sy]);
    c[3] = static_cast<float>(scan[idx + sy + 1]);
    c[4] = static_cast<float>(scan[idx + sz]);
    c[5] = static_cast<float>(scan[idx + sz + 1]);
    c[6] = static_cast<float>(scan[idx + sz + sy]);
    c[7] = static_cast<float>(scan[idx + sz + sy + 1]);
  }

  // The 8 corners of cell (i,j,k) in the order x fastest: c[a + 2b + 4c] at (i+a, j+b, k+c).
  // Inline in the renderer's loops (a call per surface cell was 6 % of a background frame); artificial fields, with
  // their bounds tests, go out of line.
  [[gnu::always_inline]] void corners(const ObjectFieldView* o, int64_t i, int64_t j, int64_t k, float c[8]) const {
    if (!o) {
      organ_corners(i, j, k, c);
      return;
    }
    if (o->kind != FieldKind::Volume) {  // a cell's corners are always inside the scan: no bounds to test
      const int64_t idx = index(i, j, k);
      const int64_t offsets[8] = {0, 1, sy, sy + 1, sz, sz + 1, sz + sy, sz + sy + 1};
      if (!labels) {
        for (int n = 0; n < 8; ++n) c[n] = std::min(static_cast<float>(scan[idx + offsets[n]]), o->floor);
        return;
      }
      // labelled() for the eight, with the lift hoisted: adding 0 leaves a masked object's values as they are.
      const float lift = o->kind == FieldKind::Lifted ? o->offset : 0.0f;
      for (int n = 0; n < 8; ++n) {
        const float v = static_cast<float>(scan[idx + offsets[n]]);
        c[n] = static_cast<uint32_t>(labels[idx + offsets[n]]) == o->label ? v + lift : std::min(v, o->floor);
      }
      return;
    }
    volume_corners(*o, i, j, k, c);
  }
  [[gnu::noinline]] void volume_corners(const ObjectFieldView& o, int64_t i, int64_t j, int64_t k, float c[8]) const {
    for (int n = 0; n < 8; ++n) c[n] = object(o, i + (n & 1), j + ((n >> 1) & 1), k + ((n >> 2) & 1));
  }

  // Central differences (one-sided at the volume's border), in index units.
  std::array<float, 3> gradient(const ObjectFieldView* o, int64_t i, int64_t j, int64_t k) const {
    std::array<float, 3> g{};
    const int64_t p[3] = {i, j, k};
    for (int a = 0; a < 3; ++a) {
      int64_t lo[3] = {i, j, k}, hi[3] = {i, j, k};
      lo[a] = std::max<int64_t>(p[a] - 1, 0);
      hi[a] = std::min<int64_t>(p[a] + 1, size[a] - 1);
      const float span = static_cast<float>(hi[a] - lo[a]);
      g[a] = span > 0 ? (value(o, hi[0], hi[1], hi[2]) - value(o, lo[0], lo[1], lo[2])) / span : 0.0f;
    }
    return g;
  }

  // The 32 voxels of the 4x4x4 neighbourhood at `base` that central differences at its inner 2x2x2 corners use
  // (those with at most one coordinate on the rim), into b[z][y][x].
  template <class Sample>
  void gather_neighbourhood(int64_t base, float b[4][4][4], Sample&& sample) const {
    struct At {
      int8_t x, y, z;
    };
    static constexpr auto kAt = [] {
      std::array<At, 32> at{};
      int n = 0;
      for (int8_t z = 0; z < 4; ++z)
        for (int8_t y = 0; y < 4; ++y)
          for (int8_t x = 0; x < 4; ++x)
            if ((x == 0 || x == 3) + (y == 0 || y == 3) + (z == 0 || z == 3) <= 1) at[static_cast<std::size_t>(n++)] = {x, y, z};
      return at;
    }();
#pragma GCC unroll 32
    for (int q = 0; q < 32; ++q) {
      const At a = kAt[static_cast<std::size_t>(q)];
      b[a.z][a.y][a.x] = sample(base + a.x + a.y * sy + a.z * sz);
    }
  }

  // The central-difference gradient at the 8 corners of cell (i,j,k), from one read of its 4x4x4 neighbourhood
  // (clamped at the border exactly as gradient() does).
  void corner_gradients(const ObjectFieldView* o, int64_t i, int64_t j, int64_t k, float g[8][3]) const {
    int64_t xs[4], ys[4], zs[4];
    for (int q = 0; q < 4; ++q) {
      xs[q] = std::clamp<int64_t>(i - 1 + q, 0, size[0] - 1);
      ys[q] = std::clamp<int64_t>(j - 1 + q, 0, size[1] - 1);
      zs[q] = std::clamp<int64_t>(k - 1 + q, 0, size[2] - 1);
    }
    float b[4][4][4];  // [z][y][x]
    const bool interior = i >= 1 && j >= 1 && k >= 1 && i + 2 < size[0] && j + 2 < size[1] && k + 2 < size[2];
    if (interior && (!o || o->kind != FieldKind::Volume)) {
      // The common case, without clamping: the 32 samples the central differences use, straight from the scan (and
      // the labels, for an object).
      const int64_t base = index(i - 1, j - 1, k - 1);
      if (o) {
        gather_neighbourhood(base, b, [&](int64_t idx) { return labelled(*o, idx); });
      } else {
        gather_neighbourhood(base, b, [&](int64_t idx) { return organ(idx); });
      }
      for (int c = 0; c < 8; ++c) {
        const int x = 1 + (c & 1), y = 1 + ((c >> 1) & 1), z = 1 + ((c >> 2) & 1);
        g[c][0] = 0.5f * (b[z][y][x + 1] - b[z][y][x - 1]);
        g[c][1] = 0.5f * (b[z][y + 1][x] - b[z][y - 1][x]);
        g[c][2] = 0.5f * (b[z + 1][y][x] - b[z - 1][y][x]);
      }
      return;
    }
    for (int z = 0; z < 4; ++z)
      for (int y = 0; y < 4; ++y)
        for (int x = 0; x < 4; ++x) {
          if ((x == 0 || x == 3) + (y == 0 || y == 3) + (z == 0 || z == 3) >= 2) continue;  // never used
          b[z][y][x] = o ? object(*o, xs[x], ys[y], zs[z]) : organ(index(xs[x], ys[y], zs[z]));
        }
    for (int c = 0; c < 8; ++c) {
      const int x = 1 + (c & 1), y = 1 + ((c >> 1) & 1), z = 1 + ((c >> 2) & 1);
      const float sx = static_cast<float>(xs[x + 1] - xs[x - 1]), sy = static_cast<float>(ys[y + 1] - ys[y - 1]),
                  sz = static_cast<float>(zs[z + 1] - zs[z - 1]);
      g[c][0] = sx > 0 ? (b[z][y][x + 1] - b[z][y][x - 1]) / sx : 0.0f;
      g[c][1] = sy > 0 ? (b[z][y + 1][x] - b[z][y - 1][x]) / sy : 0.0f;
      g[c][2] = sz > 0 ? (b[z + 1][y][x] - b[z - 1][y][x]) / sz : 0.0f;
    }
  }
};

// The cell split into kSubcells^3 sub-cells: which of them the trilinear interpolant of corners c (x fastest) can
// cross the threshold in, bit sx + kSubcells (sy + kSubcells sz). Exact, since the interpolant restricted to an
// axis-aligned sub-box is trilinear again and takes its extremes at the sub-box's corners, whose values are
// interpolated here at fractions i / kSubcells, exact in binary.
constexpr int kSubcells = 4;
inline uint64_t straddling_subcells(const float c[8], float threshold) {
  constexpr int S = kSubcells;
  float v[S + 1][S + 1][S + 1];  // [z][y][x]
  for (int z = 0; z <= S; ++z) {
    const float wz = static_cast<float>(z) / S;
    float e[4];  // the four x-edges interpolated to this z: (y, x) = (0,0), (0,1), (1,0), (1,1)
    for (int q = 0; q < 4; ++q) e[q] = c[q] + wz * (c[q + 4] - c[q]);
    for (int y = 0; y <= S; ++y) {
      const float wy = static_cast<float>(y) / S;
      const float a = e[0] + wy * (e[2] - e[0]), b = e[1] + wy * (e[3] - e[1]);
      for (int x = 0; x <= S; ++x) v[z][y][x] = a + (static_cast<float>(x) / S) * (b - a);
    }
  }
  // Per row of sub-cells, the min and max over each pair of lattice rows first, then across x.
  uint64_t mask = 0;
  for (int z = 0; z < S; ++z)
    for (int y = 0; y < S; ++y) {
      float lo[S + 1], hi[S + 1];
      for (int x = 0; x <= S; ++x) {
        const float q0 = v[z][y][x], q1 = v[z][y + 1][x], q2 = v[z + 1][y][x], q3 = v[z + 1][y + 1][x];
        lo[x] = std::min(std::min(q0, q1), std::min(q2, q3));
        hi[x] = std::max(std::max(q0, q1), std::max(q2, q3));
      }
      for (int x = 0; x < S; ++x)
        if (std::min(lo[x], lo[x + 1]) <= threshold && threshold < std::max(hi[x], hi[x + 1]))
          mask |= uint64_t{1} << (x + S * (y + S * z));
    }
  return mask;
}

// A cell contains the iso-surface at `threshold` when some corner is inside (> threshold) and some is not.
inline bool is_surface_cell(const float c[8], float threshold) {
  float lo = c[0], hi = c[0];
  for (int n = 1; n < 8; ++n) {
    lo = std::min(lo, c[n]);
    hi = std::max(hi, c[n]);
  }
  return lo <= threshold && threshold < hi;
}

}  // namespace ve
