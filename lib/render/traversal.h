// Fast voxel traversal (Amanatides and Woo 1987, the paper's reference [1]) through a box of cells, with the
// cell-membership rules that make the cell-based and the conventional caster visit the same cells.
#pragma once
#include <cmath>
#include <cstdint>
#include <limits>

namespace ve {

template <class Real>
struct Ray {
  Real e[3];     // origin (the eye) in continuous voxel index coordinates
  Real d[3];     // direction in index units per mm of world distance, so that t is in mm
  Real inv[3];   // 1 / d, +-inf for axis-parallel components
};

template <class Real>
Ray<Real> make_ray(const double e[3], const double d[3]) {
  Ray<Real> r;
  for (int a = 0; a < 3; ++a) {
    r.e[a] = static_cast<Real>(e[a]);
    r.d[a] = static_cast<Real>(d[a]);
    r.inv[a] = r.d[a] != 0 ? Real(1) / r.d[a] : std::numeric_limits<Real>::infinity();
  }
  return r;
}

// A box of cells [lo, hi) on each axis (cell i spans index coordinates [i, i+1]).
struct IBox {
  int32_t lo[3], hi[3];
};

// The parameter range in which the ray is inside cell c (clamped to t >= 0). Computed from the cell's planes
// alone, so every caster gets bit-identical bounds for the same cell.
template <class Real>
inline void cell_interval(const Ray<Real>& r, const int32_t c[3], Real& t_in, Real& t_out) {
  t_in = 0;
  t_out = std::numeric_limits<Real>::infinity();
  for (int a = 0; a < 3; ++a) {
    if (r.d[a] == 0) continue;
    const Real p0 = (Real(c[a]) - r.e[a]) * r.inv[a], p1 = (Real(c[a] + 1) - r.e[a]) * r.inv[a];
    const Real lo = r.d[a] > 0 ? p0 : p1, hi = r.d[a] > 0 ? p1 : p0;
    if (lo > t_in) t_in = lo;
    if (hi < t_out) t_out = hi;
  }
}

// The cell a ray occupies just after point p on axis a: a ray lying exactly on a cell plane while moving
// downwards belongs to the lower cell; otherwise (upwards or parallel) to the upper one.
template <class Real>
inline int32_t cell_on_axis(Real p, Real d) {
  // floor and ceil by truncation: without SSE4.1 the library calls cost more than the rest of a ray's set-up.
  // Coordinates beyond +-2^30 (and NaN) are clamped, which keeps them outside every box.
  constexpr Real kLimit = Real(1 << 30);
  p = !(p >= -kLimit) ? -kLimit : (p > kLimit ? kLimit : p);  // NaN too
  const int32_t i = static_cast<int32_t>(p);  // rounds towards zero
  if (d < 0) return (static_cast<Real>(i) < p ? i + 1 : i) - 1;
  return static_cast<Real>(i) > p ? i - 1 : i;
}

// Slab test against box b: entry parameter (>= 0) and the axis through whose plane the ray enters (-1 when it
// starts inside). False when the ray misses the box.
template <class Real>
inline bool box_entry(const Ray<Real>& r, const IBox& b, Real& t_entry, int& axis) {
  Real t0 = 0, t1 = std::numeric_limits<Real>::infinity();
  axis = -1;
  for (int a = 0; a < 3; ++a) {
    if (r.d[a] == 0) {
      if (r.e[a] < Real(b.lo[a]) || r.e[a] > Real(b.hi[a])) return false;
      continue;
    }
    Real ta = (Real(b.lo[a]) - r.e[a]) * r.inv[a], tb = (Real(b.hi[a]) - r.e[a]) * r.inv[a];
    if (ta > tb) std::swap(ta, tb);
    if (ta > t0) {
      t0 = ta;
      axis = a;
    }
    if (tb < t1) t1 = tb;
  }
  if (!(t0 < t1)) return false;
  t_entry = t0;
  return true;
}

// The first cell of the walk: on the entry axis the box's boundary cell, elsewhere the cell at the entry point.
// False when that cell lies outside the box (the ray only grazes its boundary).
template <class Real>
inline bool start_cell(const Ray<Real>& r, const IBox& b, Real t_entry, int entry_axis, int32_t c[3]) {
  for (int a = 0; a < 3; ++a) {
    if (a == entry_axis) {
      c[a] = r.d[a] > 0 ? b.lo[a] : b.hi[a] - 1;
    } else {
      c[a] = cell_on_axis<Real>(r.e[a] + t_entry * r.d[a], r.d[a]);
    }
    if (c[a] < b.lo[a] || c[a] >= b.hi[a]) return false;
  }
  return true;
}

// The first cell of a local ray into box b, where the raster says it enters through the face on axis `face_axis`
// (-1: not known) at the box's lower (side 0) or upper (1) end: one plane intersection. Where that fails (the eye
// inside the box or across the eye plane, or a pixel the raster's margin put on the wrong face) the slab test finds
// the entry. False when the ray misses the box.
template <class Real>
inline bool local_ray_start(const Ray<Real>& r, const IBox& b, int face_axis, int face_side, int32_t c[3]) {
  if (face_axis >= 0 && r.d[face_axis] != 0 && ((face_side == 0) == (r.d[face_axis] > 0))) {
    const Real plane = face_side == 0 ? Real(b.lo[face_axis]) : Real(b.hi[face_axis]);
    const Real t_entry = (plane - r.e[face_axis]) * r.inv[face_axis];
    if (t_entry >= 0 && start_cell(r, b, t_entry, face_axis, c)) return true;
  }
  Real t_entry;
  int axis;
  return box_entry(r, b, t_entry, axis) && start_cell(r, b, t_entry, axis, c);
}

// Walks the cells of box b from cell c along the ray; visit(cell, index, t_in, t_out) returns false to stop. The
// cell's parameter range comes from the planes the walk steps across anyway, computed with exactly the expressions
// of cell_interval(), so every caster still gets bit-identical bounds for the same cell. `index` is the cell's
// linear index for the given strides, starting at `index0` for c and stepped with the cell, so that a caller
// looking the cell up in a mask needs no multiplications per cell.
template <class Real, class Visit>
inline void walk_cells_indexed(const Ray<Real>& r, const IBox& b, int32_t c[3], const int32_t stride[3], int32_t index0,
                               Visit&& visit) {
  constexpr Real kInf = std::numeric_limits<Real>::infinity();
  int32_t step[3], index_step[3];
  Real t_next[3];
  // The cell's entry parameter: the largest of the planes crossed last on each axis, at least 0, as cell_interval()
  // has it. Each axis's last crossing only grows along the walk, so it is kept as a running maximum.
  Real t_in = 0;
  for (int a = 0; a < 3; ++a) {
    step[a] = r.d[a] > 0 ? 1 : (r.d[a] < 0 ? -1 : 0);
    index_step[a] = step[a] * stride[a];
    t_next[a] = step[a] ? (Real(c[a] + (step[a] > 0 ? 1 : 0)) - r.e[a]) * r.inv[a] : kInf;
    if (step[a]) {
      const Real t_prev = (Real(c[a] + (step[a] > 0 ? 0 : 1)) - r.e[a]) * r.inv[a];
      if (t_prev > t_in) t_in = t_prev;
    }
  }
  int32_t index = index0;
  while (true) {
    const int a = t_next[0] < t_next[1] ? (t_next[0] < t_next[2] ? 0 : 2) : (t_next[1] < t_next[2] ? 1 : 2);
    const Real t_out = t_next[a];
    if (!visit(static_cast<const int32_t*>(c), index, t_in, t_out)) return;
    if (!(t_out < kInf)) return;
    c[a] += step[a];
    index += index_step[a];
    if (c[a] < b.lo[a] || c[a] >= b.hi[a]) return;
    if (t_out > t_in) t_in = t_out;
    t_next[a] = (Real(c[a] + (step[a] > 0 ? 1 : 0)) - r.e[a]) * r.inv[a];
  }
}

// The same walk for callers that need no index: visit(cell, t_in, t_out).
template <class Real, class Visit>
inline void walk_cells(const Ray<Real>& r, const IBox& b, int32_t c[3], Visit&& visit) {
  constexpr int32_t kNoStride[3] = {0, 0, 0};
  walk_cells_indexed(r, b, c, kNoStride, 0,
                     [&](const int32_t* cell, int32_t, Real t_in, Real t_out) { return visit(cell, t_in, t_out); });
}

}  // namespace ve
