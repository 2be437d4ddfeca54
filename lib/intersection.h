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

// The trilinear interpolant of corners c (x fastest) along the ray from parameter t0, minus iso.
template <class Real>
Cubic<Real> cell_cubic(const float c[8], Real iso, const CellRay<Real>& ray, Real t0) {
  const Real x0 = ray.a[0] + t0 * ray.d[0], y0 = ray.a[1] + t0 * ray.d[1], z0 = ray.a[2] + t0 * ray.d[2];
  const Real dx = ray.d[0], dy = ray.d[1], dz = ray.d[2];
  const Real A = c[0], B = Real(c[1]) - c[0], C = Real(c[2]) - c[0], D = Real(c[4]) - c[0];
  const Real E = Real(c[3]) - c[1] - c[2] + c[0];           // xy
  const Real F = Real(c[6]) - c[2] - c[4] + c[0];           // yz
  const Real G = Real(c[5]) - c[1] - c[4] + c[0];           // xz
  const Real H = Real(c[7]) - c[3] - c[5] - c[6] + c[1] + c[2] + c[4] - c[0];
  Cubic<Real> g;
  g.k0 = A + B * x0 + C * y0 + D * z0 + E * x0 * y0 + F * y0 * z0 + G * x0 * z0 + H * x0 * y0 * z0 - iso;
  g.k1 = B * dx + C * dy + D * dz + E * (x0 * dy + y0 * dx) + F * (y0 * dz + z0 * dy) + G * (x0 * dz + z0 * dx) +
         H * (x0 * y0 * dz + x0 * z0 * dy + y0 * z0 * dx);
  g.k2 = E * dx * dy + F * dy * dz + G * dx * dz + H * (x0 * dy * dz + y0 * dx * dz + z0 * dx * dy);
  g.k3 = H * dx * dy * dz;
  return g;
}

// The crossing inside [lo, hi], given that g(lo) and g(hi) differ in inside-ness (g > 0) and g is monotonic there:
// regula falsi with the Illinois modification, which converges superlinearly where bisection would need ~22 steps.
template <class Real>
Real refine_root(const Cubic<Real>& g, Real lo, Real hi, Real glo) {
  Real ghi = g(hi);
  const Real tol = (hi - lo) * (sizeof(Real) == 8 ? Real(1e-12) : Real(2e-6));
  int stale = 0;  // which end was kept twice in a row: -1 lo, +1 hi
  Real s = lo;
  for (int i = 0; i < 40; ++i) {
    const Real den = glo - ghi;
    s = den != 0 ? lo + (hi - lo) * glo / den : Real(0.5) * (lo + hi);
    if (!(s > lo && s < hi)) s = Real(0.5) * (lo + hi);
    const Real gs = g(s);
    if ((gs > 0) == (glo > 0)) {
      lo = s;
      glo = gs;
      if (stale == -1) ghi *= Real(0.5);
      stale = -1;
    } else {
      hi = s;
      ghi = gs;
      if (stale == 1) glo *= Real(0.5);
      stale = 1;
    }
    if (hi - lo <= tol || gs == 0) break;
  }
  return s;
}

// The ray parameter of the first crossing of the iso-surface inside [t0, t1], if any.
template <class Real>
std::optional<Real> intersect_cell(const float c[8], Real iso, const CellRay<Real>& ray, Real t0, Real t1,
                                   Intersection method) {
  if (!(t1 > t0)) return std::nullopt;
  const Cubic<Real> g = cell_cubic(c, iso, ray, t0);
  const Real len = t1 - t0;
  const Real g0 = g.k0, g1 = g(len);
  if (method == Intersection::Linear || method == Intersection::Neubauer) {
    if ((g0 > 0) == (g1 > 0)) return std::nullopt;  // a double crossing inside the cell is missed by design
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
  // Exact: split [0, len] at the extrema of the cubic so that each piece is monotonic, then take the first piece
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

}  // namespace ve
