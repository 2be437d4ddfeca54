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

// Labelled run by run along the rows (a run of a row joins the runs of the row before that it overlaps), so that
// the union-find works on runs, not pixels. A component's root is its first pixel in row order, its components in
// the order their first pixels come.
inline std::vector<SliceComponent> label_slice(const std::vector<uint8_t>& inside, int64_t nu, int64_t nv,
                                        std::vector<int32_t>& labels, DisjointSets& sets) {
  const std::size_t n = inside.size();
  labels.assign(n, -1);
  struct Run {
    int64_t v, u0, u1;  // u1 inclusive
  };
  std::vector<Run> runs;
  std::vector<std::size_t> row_start(static_cast<std::size_t>(nv) + 1, 0);
  for (int64_t v = 0; v < nv; ++v) {
    row_start[static_cast<std::size_t>(v)] = runs.size();
    const uint8_t* row = inside.data() + v * nu;
    for (int64_t u = 0; u < nu;) {
      if (!row[u]) {
        ++u;
        continue;
      }
      const int64_t u0 = u;
      while (u < nu && row[u]) ++u;
      runs.push_back({v, u0, u - 1});
    }
  }
  row_start[static_cast<std::size_t>(nv)] = runs.size();
  sets.reset(runs.size());
  for (int64_t v = 1; v < nv; ++v) {
    std::size_t a = row_start[static_cast<std::size_t>(v - 1)], b = row_start[static_cast<std::size_t>(v)];
    const std::size_t a_end = b, b_end = row_start[static_cast<std::size_t>(v) + 1];
    while (a < a_end && b < b_end) {
      if (runs[a].u0 <= runs[b].u1 && runs[b].u0 <= runs[a].u1) sets.unite(static_cast<int32_t>(a), static_cast<int32_t>(b));
      // Move on from the run that ends first; on a tie both are done.
      if (runs[a].u1 < runs[b].u1) ++a;
      else if (runs[b].u1 < runs[a].u1) ++b;
      else ++a, ++b;
    }
  }
  std::vector<SliceComponent> comps;
  std::vector<int32_t> index_of(runs.size(), -1);
  for (std::size_t r = 0; r < runs.size(); ++r) {
    const Run& run = runs[r];
    const auto root_run = static_cast<std::size_t>(sets.find(static_cast<int32_t>(r)));
    const auto root = static_cast<int32_t>(runs[root_run].v * nu + runs[root_run].u0);
    int32_t& ci = index_of[root_run];
    if (ci < 0) {
      ci = static_cast<int32_t>(comps.size());
      SliceComponent c;
      c.root = root;
      c.u0 = run.u0, c.u1 = run.u1;
      c.v0 = c.v1 = run.v;
      comps.push_back(c);
    }
    SliceComponent& c = comps[static_cast<std::size_t>(ci)];
    const int64_t len = run.u1 - run.u0 + 1;
    c.pixels += len;
    c.su += static_cast<double>(len * (run.u0 + run.u1) / 2);  // len * (u0 + u1) is even
    c.sv += static_cast<double>(len * run.v);
    c.u0 = std::min(c.u0, run.u0), c.u1 = std::max(c.u1, run.u1);
    c.v0 = std::min(c.v0, run.v), c.v1 = std::max(c.v1, run.v);
    if (run.v == 0 || run.v == nv - 1 || run.u0 == 0 || run.u1 == nu - 1) c.touches_border = true;
    std::fill(labels.begin() + run.v * nu + run.u0, labels.begin() + run.v * nu + run.u1 + 1, root);
  }
  return comps;
}


}  // namespace ve::airway_internal
