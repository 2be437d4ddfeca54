#include "scene/lung_vessels.h"

#include <algorithm>
#include <cmath>

#include "scene/scene_constants.h"
#include "segment/axial_slices.h"
#include "segment/threshold_components.h"

namespace ve {

namespace {

using namespace scene_constants;
using airway_internal::AxialFrame;

double voxel_ml(const Grid& g) { return g.spacing[0] * g.spacing[1] * g.spacing[2] / 1000.0; }

// A run of the labelling lies along index axis 0; does it reach a side of its axial slice?
bool run_touches_slice_side(const ThresholdComponents::Run& r, const Grid& g, const AxialFrame& f) {
  const int64_t nx = g.size[0], ny = g.size[1];
  const int64_t row = r.begin / nx, y = row % ny, z = row / ny;
  const int64_t coord[3] = {-1, y, z};
  for (const int axis : {f.u, f.v}) {
    if (axis == 0) {
      if (r.begin % nx == 0 || (r.end - 1) % nx == nx - 1) return true;
    } else if (coord[axis] == 0 || coord[axis] == g.size[static_cast<std::size_t>(axis)] - 1) {
      return true;
    }
  }
  return false;
}

// The lungs' air: 1 in the kept components.
std::vector<uint8_t> lung_air(const Volume& ct, double air_level, LungVessels& out) {
  const Grid& g = ct.grid();
  const int64_t n = g.voxel_count();
  Volume air(g, ScalarType::UInt8);
  uint8_t* a = air.data<uint8_t>();
  visit_scalars(ct, [&](const auto* s) {
    for (int64_t i = 0; i < n; ++i) a[i] = static_cast<double>(s[i]) < air_level;
  });
  const ThresholdComponents comps = threshold_components(air, 1, 6);
  const AxialFrame f = airway_internal::axial_frame(g);
  std::vector<uint8_t> outside(comps.components.size(), 0);
  for (const auto& r : comps.runs)
    if (run_touches_slice_side(r, g, f)) outside[r.component] = 1;
  std::vector<uint8_t> keep(comps.components.size(), 0);
  for (std::size_t c = 0; c < comps.components.size(); ++c)
    if (!outside[c] && static_cast<double>(comps.components[c].size) * voxel_ml(g) >= kLungMinMl) {
      keep[c] = 1;
      ++out.lungs;
      out.lung_ml += static_cast<double>(comps.components[c].size) * voxel_ml(g);
    }
  std::vector<uint8_t> lungs(static_cast<std::size_t>(n), 0);
  for (const auto& r : comps.runs)
    if (keep[r.component]) std::fill(lungs.begin() + r.begin, lungs.begin() + r.end, uint8_t{1});
  return lungs;
}

// 2 where a voxel is no lung air but lies inside the lungs in its slice across `axis` (a hole of their cross-section).
void mark_holes(std::vector<uint8_t>& lungs, const Grid& g, int axis) {
  AxialFrame f;
  f.axial = axis;
  f.u = axis == 0 ? 1 : 0;
  f.v = axis == 2 ? 1 : 2;
  f.slices = g.size[static_cast<std::size_t>(axis)];
  const int64_t nu = g.size[static_cast<std::size_t>(f.u)], nv = g.size[static_cast<std::size_t>(f.v)];
  std::vector<uint8_t> other(static_cast<std::size_t>(nu * nv));
  std::vector<int32_t> labels;
  airway_internal::DisjointSets sets;
  for (int64_t k = 0; k < f.slices; ++k) {
    bool any_lung = false;
    for (int64_t v = 0; v < nv; ++v)
      for (int64_t u = 0; u < nu; ++u) {
        const uint8_t l = lungs[static_cast<std::size_t>(airway_internal::linear(g, f, u, v, k))];
        other[static_cast<std::size_t>(v * nu + u)] = l != 1;
        any_lung |= l == 1;
      }
    if (!any_lung) continue;
    const auto comps = airway_internal::label_slice(other, nu, nv, labels, sets);
    std::vector<uint8_t> hole(other.size(), 0);
    for (const auto& c : comps)
      if (!c.touches_border) hole[static_cast<std::size_t>(c.root)] = 1;
    for (int64_t v = 0; v < nv; ++v)
      for (int64_t u = 0; u < nu; ++u) {
        const std::size_t p = static_cast<std::size_t>(v * nu + u);
        if (labels[p] >= 0 && hole[static_cast<std::size_t>(labels[p])])
          lungs[static_cast<std::size_t>(airway_internal::linear(g, f, u, v, k))] = 2;
      }
  }
}

// The median of the scan over the voxels where lungs == 1, from a histogram of 4096 bins over [lo, hi].
double lung_median(const Volume& ct, const std::vector<uint8_t>& lungs, double lo, double hi) {
  constexpr int kBins = 4096;
  const double width = hi > lo ? (hi - lo) / kBins : 1.0;
  std::vector<int64_t> hist(kBins, 0);
  int64_t count = 0;
  visit_scalars(ct, [&](const auto* s) {
    for (std::size_t i = 0; i < lungs.size(); ++i)
      if (lungs[i] == 1) {
        ++hist[static_cast<std::size_t>(std::clamp(static_cast<int>((static_cast<double>(s[i]) - lo) / width), 0, kBins - 1))];
        ++count;
      }
  });
  int64_t sum = 0;
  for (int b = 0; b < kBins; ++b)
    if ((sum += hist[static_cast<std::size_t>(b)]) * 2 >= count) return lo + (b + 0.5) * width;
  return hi;
}

// Clears the mask within a box of kAirwayWallMm around every airway voxel (a separable running maximum: a box, not a
// ball, which is enough to leave the wall out).
void clear_airway_wall(std::vector<uint8_t>& mask, const std::vector<uint8_t>& airway, const Grid& g) {
  std::vector<uint8_t> near = airway;
  const int64_t nx = g.size[0], ny = g.size[1], nz = g.size[2];
  for (int a = 0; a < 3; ++a) {
    const int64_t r = std::max<int64_t>(1, std::lround(kAirwayWallMm / g.spacing[static_cast<std::size_t>(a)]));
    const int64_t n = g.size[static_cast<std::size_t>(a)];
    const int64_t stride = a == 0 ? 1 : a == 1 ? nx : nx * ny;
    // The lines along axis a start at the voxels whose coordinate on it is 0.
    const int64_t outer = a == 2 ? ny : nz, inner = a == 0 ? ny : nx;
    const int64_t outer_step = a == 2 ? nx : nx * ny, inner_step = a == 0 ? nx : 1;
    std::vector<uint8_t> line(static_cast<std::size_t>(n)), grown(static_cast<std::size_t>(n));
    for (int64_t o = 0; o < outer; ++o)
      for (int64_t q = 0; q < inner; ++q) {
        const int64_t start = o * outer_step + q * inner_step;
        for (int64_t i = 0; i < n; ++i) line[static_cast<std::size_t>(i)] = near[static_cast<std::size_t>(start + i * stride)];
        std::fill(grown.begin(), grown.end(), uint8_t{0});
        int64_t last = -(r + 1);  // the nearest airway voxel before i
        for (int64_t i = 0; i < n; ++i) {
          if (line[static_cast<std::size_t>(i)]) last = i;
          if (i - last <= r) grown[static_cast<std::size_t>(i)] = 1;
        }
        last = n + r + 1;  // and after it
        for (int64_t i = n - 1; i >= 0; --i) {
          if (line[static_cast<std::size_t>(i)]) last = i;
          if (last - i <= r) grown[static_cast<std::size_t>(i)] = 1;
        }
        for (int64_t i = 0; i < n; ++i) near[static_cast<std::size_t>(start + i * stride)] = grown[static_cast<std::size_t>(i)];
      }
  }
  for (std::size_t i = 0; i < mask.size(); ++i)
    if (near[i]) mask[i] = 0;
}

void drop_small_components(std::vector<uint8_t>& mask, const Grid& g) {
  Volume v(g, ScalarType::UInt8);
  std::copy(mask.begin(), mask.end(), v.data<uint8_t>());
  const ThresholdComponents comps = threshold_components(v, 1, 26);
  const double min_voxels = kMinVesselComponentMm3 / (g.spacing[0] * g.spacing[1] * g.spacing[2]);
  for (const auto& r : comps.runs)
    if (static_cast<double>(comps.components[r.component].size) < min_voxels)
      std::fill(mask.begin() + r.begin, mask.begin() + r.end, uint8_t{0});
}

}  // namespace

LungVessels find_lung_vessels(const Volume& ct, const ScanUnits& units, const std::vector<uint8_t>* airway_lumen) {
  LungVessels out;
  const Grid& g = ct.grid();
  std::vector<uint8_t> lungs = lung_air(ct, units.level(kLungAirHU, kLungAirWindowedFraction), out);
  if (out.lungs == 0) {
    out.warnings.push_back("no lungs found (no air region of " + std::to_string(static_cast<int>(kLungMinMl)) +
                           " ml or more inside the body): no lung vessels");
    return out;
  }
  out.lung_median = lung_median(ct, lungs, units.lo, units.hi);
  out.level = 0.5 * (out.lung_median + units.level(kBloodHU, kBloodWindowedFraction));
  // A vessel running in the plane of an axial slice to the hilum is no hole of that slice, but of a coronal or a
  // sagittal one: the holes of all three (on the chest phantom the axial slices alone found a third of its arteries).
  for (int axis = 0; axis < 3; ++axis) mark_holes(lungs, g, axis);
  const double level = out.level;
  visit_scalars(ct, [&](const auto* s) {
    for (std::size_t i = 0; i < lungs.size(); ++i) lungs[i] = lungs[i] == 2 && static_cast<double>(s[i]) >= level;
  });
  if (airway_lumen && airway_lumen->size() == lungs.size()) clear_airway_wall(lungs, *airway_lumen, g);
  drop_small_components(lungs, g);
  out.voxels = std::count(lungs.begin(), lungs.end(), uint8_t{1});
  if (out.voxels == 0) out.warnings.push_back("no tissue above the vessel level inside the lungs: no lung vessels");
  out.mask = std::move(lungs);
  return out;
}

}  // namespace ve
