// Axial slices of a scan read the way a radiologist reads them, and 4-connected components within one slice: the
// pieces the airway's detection (trachea_finder.h) and its hole closing work on.
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <vector>

#include "core/volume.h"

namespace ve::airway_internal {

inline constexpr double kPi = 3.14159265358979323846;

// The scan's axes as a radiologist reads them: the index axis closest to the body's long axis (world z, superior
// in LPS) is the axial one, and the other two span the axial slices. So a scan stored sagittally, flipped or
// oblique is read the same way.
struct AxialFrame {
  int axial = 2, u = 0, v = 1;
  bool superior_at_high = true;  // world z grows with the axial index
  int64_t slices = 0;
};

inline AxialFrame axial_frame(const Grid& g) {
  AxialFrame f;
  double best = -1;
  for (int a = 0; a < 3; ++a) {
    const double z = std::abs(g.direction[6 + a]);
    if (z > best) best = z, f.axial = a;
  }
  f.superior_at_high = g.direction[6 + f.axial] > 0;
  f.u = f.axial == 0 ? 1 : 0;
  f.v = f.axial == 2 ? 1 : 2;
  f.slices = g.size[static_cast<std::size_t>(f.axial)];
  return f;
}

// The axial index of the s-th slice from the top (the most superior first).
inline int64_t slice_from_top(const AxialFrame& f, int64_t s) { return f.superior_at_high ? f.slices - 1 - s : s; }

inline int64_t linear(const Grid& g, const AxialFrame& f, int64_t u, int64_t v, int64_t k) {
  int64_t ijk[3];
  ijk[f.u] = u;
  ijk[f.v] = v;
  ijk[f.axial] = k;
  return g.linear_index(ijk[0], ijk[1], ijk[2]);
}

// Union-find with path halving, for the 2D labelling of slices and the 3D labelling of fronts.
struct DisjointSets {
  std::vector<int32_t> parent;
  void reset(std::size_t n) {
    parent.resize(n);
    std::iota(parent.begin(), parent.end(), 0);
  }
  int32_t find(int32_t x) {
    while (parent[static_cast<std::size_t>(x)] != x) {
      parent[static_cast<std::size_t>(x)] = parent[static_cast<std::size_t>(parent[static_cast<std::size_t>(x)])];
      x = parent[static_cast<std::size_t>(x)];
    }
    return x;
  }
  void unite(int32_t a, int32_t b) {
    a = find(a), b = find(b);
    if (a != b) parent[static_cast<std::size_t>(std::max(a, b))] = std::min(a, b);
  }
};

// 4-connected components of `inside` on an nu x nv slice; labels[p] is the component's root, -1 outside.
struct SliceComponent {
  int32_t root = -1;
  int64_t pixels = 0;
  double su = 0, sv = 0;
  int64_t u0 = 0, u1 = -1, v0 = 0, v1 = -1;
  bool touches_border = false;
};

inline std::vector<SliceComponent> label_slice(const std::vector<uint8_t>& inside, int64_t nu, int64_t nv,
                                        std::vector<int32_t>& labels, DisjointSets& sets) {
  const std::size_t n = inside.size();
  sets.reset(n);
  labels.assign(n, -1);
  for (int64_t v = 0; v < nv; ++v)
    for (int64_t u = 0; u < nu; ++u) {
      const std::size_t p = static_cast<std::size_t>(v * nu + u);
      if (!inside[p]) continue;
      labels[p] = static_cast<int32_t>(p);
      if (u > 0 && inside[p - 1]) sets.unite(static_cast<int32_t>(p), static_cast<int32_t>(p - 1));
      if (v > 0 && inside[p - static_cast<std::size_t>(nu)])
        sets.unite(static_cast<int32_t>(p), static_cast<int32_t>(p - static_cast<std::size_t>(nu)));
    }
  std::vector<SliceComponent> comps;
  std::vector<int32_t> index_of(n, -1);
  for (int64_t v = 0; v < nv; ++v)
    for (int64_t u = 0; u < nu; ++u) {
      const std::size_t p = static_cast<std::size_t>(v * nu + u);
      if (labels[p] < 0) continue;
      const int32_t r = sets.find(static_cast<int32_t>(p));
      labels[p] = r;
      int32_t& ci = index_of[static_cast<std::size_t>(r)];
      if (ci < 0) {
        ci = static_cast<int32_t>(comps.size());
        SliceComponent c;
        c.root = r;
        c.u0 = c.u1 = u;
        c.v0 = c.v1 = v;
        comps.push_back(c);
      }
      SliceComponent& c = comps[static_cast<std::size_t>(ci)];
      ++c.pixels;
      c.su += static_cast<double>(u);
      c.sv += static_cast<double>(v);
      c.u0 = std::min(c.u0, u), c.u1 = std::max(c.u1, u);
      c.v0 = std::min(c.v0, v), c.v1 = std::max(c.v1, v);
      if (u == 0 || v == 0 || u == nu - 1 || v == nv - 1) c.touches_border = true;
    }
  return comps;
}


}  // namespace ve::airway_internal
