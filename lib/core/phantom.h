// Analytic phantoms: continuous fields whose iso-surfaces are known exactly, and their sampling onto grids.
// Later tests measure the renderers' geometric error against them.
#pragma once
#include <functional>
#include <vector>

#include "core/volume.h"

namespace ve {

struct AnalyticPhantom {
  // The continuous field at a world point (LPS mm).
  std::function<double(const Vec3&)> value;
  // Signed distance in mm from a world point to the true iso-surface value(p) == iso; positive inside
  // (where value > iso). Exact for sphere, torus and tubes; for the trilinear field it is the
  // first-order estimate (value - iso) / |gradient|, exact on the surface itself.
  std::function<double(const Vec3&)> distance;
  double iso = 0.0;
};

// value = slope * (radius - |p - centre|), clamped to +-limit: a cone profile whose iso-0 surface is the sphere.
AnalyticPhantom sphere_phantom(const Vec3& centre, double radius_mm, double slope_per_mm = 100.0,
                               double limit = 1000.0);

// Torus in the plane through `centre` spanned by the world x and y axes.
AnalyticPhantom torus_phantom(const Vec3& centre, double major_mm, double minor_mm, double slope_per_mm = 100.0,
                              double limit = 1000.0);

// An airway-like branching tube: air (-1000) inside the lumen, a wall of soft tissue (0 HU) of the given thickness,
// lung (-850) around it; iso -500 is the inner wall surface (distance to the centre line == lumen radius).
struct TubeSegment {
  Vec3 from, to;
};
AnalyticPhantom airway_phantom(const std::vector<TubeSegment>& centre_line, double lumen_radius_mm,
                               double wall_mm, double ramp_mm = 1.0);
// A straight tube from `from` to `to` whose lumen narrows smoothly, a stenosis: the lumen radius is radius_mm except
// within length_mm of the point at centre_fraction of the way, where it dips as a raised cosine to narrowest_mm.
struct StenosisTube {
  Vec3 from, to;
  double radius_mm = 6, narrowest_mm = 3, centre_fraction = 0.5, length_mm = 20;
  double radius_at(double along_mm) const;  // the lumen radius at a distance along the axis from `from`
};
// Air (-1000) in the lumen, a wall of soft tissue (0 HU) wall_mm thick, lung (-850) beyond, with the same ramps as
// airway_phantom: iso -500 is the lumen's wall. `distance` is the radial one (exact where the radius is constant,
// within a few per cent of it in the narrowing's slopes).
AnalyticPhantom stenosis_phantom(const StenosisTube& tube, double wall_mm, double ramp_mm = 1.0);

// A trachea splitting into two bronchi, fitted into the world box [lo, hi].
std::vector<TubeSegment> bifurcation_centre_line(const Vec3& lo, const Vec3& hi);

// f(x,y,z) = sum c[a+2b+4c] x^a y^b z^c in index coordinates: trilinear interpolation of its samples is the
// field itself, so the iso-surface of the sampled volume is known exactly.
AnalyticPhantom trilinear_phantom(const std::array<double, 8>& coefficients, const Grid& grid, double iso);

// Samples the phantom at every voxel centre (rounded and clamped for integer types).
Volume sample_phantom(const AnalyticPhantom& phantom, const Grid& grid, ScalarType type);

}  // namespace ve
