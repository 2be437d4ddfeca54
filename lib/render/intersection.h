// Ray and trilinear-cell intersection (paper section 5: "within these surface cells, a ray-surface intersection
// test is performed"). Along a ray the trilinear interpolant is a cubic in the ray parameter; the exact method
// isolates its first root after the cubic's extrema (Marmitt et al. 2004), the approximate ones interpolate
// linearly between the cell's entry and exit (once, or repeatedly as Neubauer proposed).
#pragma once
#include <algorithm>
#include <cmath>
#include <optional>

namespace ve {

enum class Intersection { Exact, Neubauer, Linear };

template <class Real>
struct CellRay {
  // Position relative to the cell's lower corner at ray parameter t: a + t d (index units; t in mm).
  Real a[3], d[3];
};

template <class Real>
struct Cubic {
  Real k0, k1, k2, k3;  // g(s) = k3 s^3 + k2 s^2 + k1 s + k0, s measured from the interval start
  Real operator()(Real s) const { return ((k3 * s + k2) * s + k1) * s + k0; }
};

// The trilinear interpolant of corners c (x fastest) along the ray from parameter t0, minus iso. Built as the
// interpolation itself, with polynomials in s for weights: four lines along x, two quadratics along y, one cubic
// along z. About 35 multiply-adds, half of expanding the eight trilinear coefficients, and every step is a lerp, so
// the rounding stays that of the corner values.
template <class Real>
[[gnu::always_inline]] inline Cubic<Real> cell_cubic(const float c[8], Real iso, const CellRay<Real>& ray, Real t0) {
  const Real x0 = ray.a[0] + t0 * ray.d[0], y0 = ray.a[1] + t0 * ray.d[1], z0 = ray.a[2] + t0 * ray.d[2];
  const Real dx = ray.d[0], dy = ray.d[1], dz = ray.d[2];
  // Along x: l(s) = l0 + l1 s for the edges (y, z) = (0,0), (1,0), (0,1), (1,1).
  Real l0[4], l1[4];
  for (int e = 0; e < 4; ++e) {
    const Real lo = c[2 * e], diff = Real(c[2 * e + 1]) - lo;
    l0[e] = lo + diff * x0;
    l1[e] = diff * dx;
  }
  // Along y: q(s) = q0 + q1 s + q2 s^2 for the faces z = 0 and z = 1.
  Real q[2][3];
  for (int f = 0; f < 2; ++f) {
    const Real a0 = l0[2 * f], a1 = l1[2 * f];
    const Real e0 = l0[2 * f + 1] - a0, e1 = l1[2 * f + 1] - a1;
    q[f][0] = a0 + e0 * y0;
    q[f][1] = a1 + e0 * dy + e1 * y0;
    q[f][2] = e1 * dy;
  }
  // Along z: the cubic.
  const Real f0 = q[1][0] - q[0][0], f1 = q[1][1] - q[0][1], f2 = q[1][2] - q[0][2];
  Cubic<Real> g;
  g.k0 = q[0][0] + f0 * z0 - iso;
  g.k1 = q[0][1] + f0 * dz + f1 * z0;
  g.k2 = q[0][2] + f1 * dz + f2 * z0;
  g.k3 = f2 * dz;
  return g;
}

// True when g certainly has no crossing of 0 on [0, len]: its Bernstein coefficients on the interval all lie on one
// side, and a cubic stays inside the convex hull of its Bernstein control points. Most surface cells a ray passes
// without hitting the surface end here, before the extrema are sought.
template <class Real>
[[gnu::always_inline]] inline bool no_crossing(const Cubic<Real>& g, Real len, Real g_end) {
  const Real h = len * Real(1.0 / 3.0);
  const Real b1 = g.k0 + g.k1 * h;
  const Real b2 = b1 + (g.k1 + g.k2 * len) * h;
  if (g.k0 > 0) return b1 > 0 && b2 > 0 && g_end > 0;
  return b1 <= 0 && b2 <= 0 && g_end <= 0;
}

// The crossing inside [lo, hi], given that g(lo) and g(hi) differ in inside-ness (g > 0) and g is monotonic there:
// Newton's method from the regula falsi point, kept inside the shrinking bracket (bisection where a step would leave
// it). On a monotonic piece Newton converges quadratically: about 3 steps to the tolerance, where regula falsi with
// the Illinois modification took about 10.
template <class Real>
Real refine_root(const Cubic<Real>& g, Real lo, Real hi, Real glo) {
  const Real ghi = g(hi);
  const Real tol = (hi - lo) * (sizeof(Real) == 8 ? Real(1e-12) : Real(2e-6));
  const bool lo_inside = glo > 0;
  const Real den = glo - ghi;
  Real s = den != 0 ? lo + (hi - lo) * glo / den : Real(0.5) * (lo + hi);
  if (!(s > lo && s < hi)) s = Real(0.5) * (lo + hi);
  for (int i = 0; i < 40; ++i) {
    const Real gs = g(s);
    if (gs == 0) return s;
    if ((gs > 0) == lo_inside) {
      lo = s;
    } else {
      hi = s;
    }
    const Real slope = (Real(3) * g.k3 * s + Real(2) * g.k2) * s + g.k1;
    const Real step = slope != 0 ? gs / slope : Real(0);
    Real next = s - step;
    if (slope == 0 || !(next > lo && next < hi)) {
      next = Real(0.5) * (lo + hi);
    } else {
      // Newton's error after this step is about |g'' / (2 g')| step^2: below a quarter of the tolerance, the step
      // just taken is the last one needed (on most rays the second, where waiting for a step below the tolerance
      // took a third).
      const Real curvature = Real(6) * g.k3 * s + Real(2) * g.k2;
      if (std::abs(curvature) * step * step <= Real(0.5) * tol * std::abs(slope)) return next;
    }
    if (std::abs(next - s) <= tol || hi - lo <= tol) return next;
    s = next;
  }
  return s;
}

// The crossing inside [0, len] of a cubic that the rejection tests in intersect_cell could not rule out, as a ray
// parameter (t0 added), if any: about a third of the surface cells a ray visits get here.
template <class Real>
[[gnu::always_inline]] inline std::optional<Real> cell_crossing(const Cubic<Real>& g, Real len, Real g1, Real t0,
                                                                Intersection method) {
  const Real g0 = g.k0;
  if (method == Intersection::Linear || method == Intersection::Neubauer) {
    Real lo = 0, hi = len, glo = g0, ghi = g1;
    Real s = lo + (hi - lo) * glo / (glo - ghi);
    if (method == Intersection::Neubauer) {
      for (int i = 0; i < 2; ++i) {  // repeated linear interpolation on the bracketing sub-interval
        const Real gs = g(s);
        if ((gs > 0) == (glo > 0)) {
          lo = s;
          glo = gs;
        } else {
          hi = s;
          ghi = gs;
        }
        if (glo == ghi) break;
        s = lo + (hi - lo) * glo / (glo - ghi);
      }
    }
    return t0 + std::clamp(s, Real(0), len);
  }
  // Exact. Mostly the cubic is monotonic over the cell, which its Bernstein control points show when they are in
  // order (the derivative's control points are their differences): then its one crossing is refined at once,
  // without the square root and divisions of the extrema.
  {
    const Real h = len * Real(1.0 / 3.0);
    const Real b1 = g0 + g.k1 * h;
    const Real b2 = b1 + (g.k1 + g.k2 * len) * h;
    const bool rising = g0 <= b1 && b1 <= b2 && b2 <= g1, falling = g0 >= b1 && b1 >= b2 && b2 >= g1;
    if ((rising || falling) && (g0 > 0) != (g1 > 0)) return t0 + refine_root(g, Real(0), len, g0);
  }
  // Otherwise split [0, len] at the extrema of the cubic so that each piece is monotonic, then take the first piece
  // whose ends differ in inside-ness. This also finds a surface entered and left within one cell.
  Real cuts[4] = {0, 0, 0, len};
  int n = 1;
  const Real qa = 3 * g.k3, qb = 2 * g.k2, qc = g.k1;
  if (qa != 0) {
    const Real disc = qb * qb - 4 * qa * qc;
    if (disc >= 0) {
      const Real sq = std::sqrt(disc);
      // The numerically stable pair of quadratic roots.
      const Real q = qb >= 0 ? Real(-0.5) * (qb + sq) : Real(-0.5) * (qb - sq);
      Real r1 = q / qa, r2 = q != 0 ? qc / q : r1;
      if (r1 > r2) std::swap(r1, r2);
      if (r1 > 0 && r1 < len) cuts[n++] = r1;
      if (r2 > 0 && r2 < len && r2 != r1) cuts[n++] = r2;
    }
  } else if (qb != 0) {
    const Real r = -qc / qb;
    if (r > 0 && r < len) cuts[n++] = r;
  }
  cuts[n++] = len;
  Real prev = cuts[0], gprev = g0;
  for (int i = 1; i < n; ++i) {
    const Real s = cuts[i];
    const Real gs = i == n - 1 ? g1 : g(s);
    if ((gs > 0) != (gprev > 0)) return t0 + refine_root(g, prev, s, gprev);
    prev = s;
    gprev = gs;
  }
  return std::nullopt;
}

// The ray parameter of the first crossing of the iso-surface inside [t0, t1], if any. Inline in the cell-based
// caster's loops, where a call per surface cell cost about 10 % of a wall frame's instructions.
template <class Real>
[[gnu::always_inline]] inline std::optional<Real> intersect_cell(const float c[8], Real iso, const CellRay<Real>& ray,
                                                                 Real t0, Real t1, Intersection method) {
  if (!(t1 > t0)) return std::nullopt;
  const Cubic<Real> g = cell_cubic(c, iso, ray, t0);
  const Real len = t1 - t0;
  const Real g1 = g(len);
  if (method == Intersection::Linear || method == Intersection::Neubauer) {
    if ((g.k0 > 0) == (g1 > 0)) return std::nullopt;  // a double crossing inside the cell is missed by design
  } else if (no_crossing(g, len, g1)) {
    return std::nullopt;
  }
  return cell_crossing(g, len, g1, t0, method);
}

// The same as one call, for the conventional caster's loop (every cell along the ray, for every surface), where
// inlining it took 6 % more instructions a frame.
template <class Real>
[[gnu::noinline]] std::optional<Real> intersect_cell_call(const float c[8], Real iso, const CellRay<Real>& ray, Real t0,
                                                          Real t1, Intersection method) {
  return intersect_cell(c, iso, ray, t0, t1, method);
}

}  // namespace ve
