#include "scene/capped_field.h"

#include <algorithm>
#include <cmath>

#include "scene/scene_constants.h"

namespace ve {

namespace {

// Counts the box's cells that straddle the level, and those whose crossing the cap makes: the scan alone lies at or
// above the level at all eight corners, so without the cap the cell would hold no surface.
void count_cells(const std::vector<float>& f, const std::vector<uint8_t>& scan_above, const std::array<int64_t, 3>& n,
                 float level, CappedField& out) {
  const int64_t sx = 1, sy = n[0], sz = n[0] * n[1];
  for (int64_t z = 0; z + 1 < n[2]; ++z)
    for (int64_t y = 0; y + 1 < n[1]; ++y)
      for (int64_t x = 0; x + 1 < n[0]; ++x) {
        const int64_t i = x * sx + y * sy + z * sz;
        bool above = false, below = false, cap = true;
        for (int k = 0; k < 8; ++k) {
          const std::size_t c = static_cast<std::size_t>(i + (k & 1) * sx + ((k >> 1) & 1) * sy + ((k >> 2) & 1) * sz);
          (f[c] >= level ? above : below) = true;
          cap &= scan_above[c] != 0;
        }
        if (above && below) {
          ++out.surface_cells;
          out.capped_cells += cap;
        }
      }
}

}  // namespace

CappedField capped_field(const Volume& ct, const Volume& labels, uint32_t label, double level,
                         const std::string& file) {
  using scene_constants::kCapOffsetVoxels;
  SdfOptions so;
  so.iso = level;
  CappedField out;
  out.field = sdf_field(labels, label, so, file);
  Volume& f = out.field.field;
  const Grid& g = ct.grid();
  const std::array<int64_t, 3> n = f.grid().size;
  const double offset = so.slope * kCapOffsetVoxels * std::min({g.spacing[0], g.spacing[1], g.spacing[2]});
  float* v = f.data<float>();
  std::vector<uint8_t> scan_above(static_cast<std::size_t>(f.grid().voxel_count()), 0);
  const float at = static_cast<float>(level);
  const std::array<int64_t, 3> o = out.field.box_origin;
  visit_scalars(ct, [&](const auto* scan) {
    for (int64_t z = 0, i = 0; z < n[2]; ++z)
      for (int64_t y = 0; y < n[1]; ++y)
        for (int64_t x = 0; x < n[0]; ++x, ++i) {
          const float s = static_cast<float>(scan[g.linear_index(o[0] + x, o[1] + y, o[2] + z)]);
          const float cap = static_cast<float>(v[i] + offset);
          scan_above[static_cast<std::size_t>(i)] = s >= at;
          v[i] = std::min(s, cap);
        }
  });
  count_cells(std::vector<float>(v, v + f.grid().voxel_count()), scan_above, n, at, out);
  return out;
}

}  // namespace ve
