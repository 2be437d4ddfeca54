// A stenosis tube phantom's lumen as a mask on a grid, and the diameters it should measure: shared by the lumen
// measurements' tests and verender's end-to-end test.
#pragma once
#include <algorithm>
#include <cmath>

#include "core/phantom.h"
#include "core/volume.h"

namespace ve {

// The stenosis phantom's lumen as a mask: voxel centres nearer the axis than the radius there.
struct StenosisMask {
  StenosisTube tube;
  Grid grid;
  Volume mask;
  Vec3 axis;
  double length = 0;

  explicit StenosisMask(const Vec3& spacing) {
    tube.from = {14, 13, 3};
    tube.to = {19, 16, 67};
    tube.radius_mm = 6;
    tube.narrowest_mm = 2.5;
    tube.length_mm = 24;
    tube.centre_fraction = 0.45;
    const Vec3 d{tube.to[0] - tube.from[0], tube.to[1] - tube.from[1], tube.to[2] - tube.from[2]};
    length = std::hypot(d[0], d[1], d[2]);
    axis = {d[0] / length, d[1] / length, d[2] / length};
    grid.spacing = spacing;
    for (int a = 0; a < 3; ++a) grid.size[a] = static_cast<int64_t>(std::ceil((a == 2 ? 70 : 34) / spacing[a]));
    mask = Volume(grid, ScalarType::UInt8);
    for (int64_t k = 0; k < grid.size[2]; ++k)
      for (int64_t j = 0; j < grid.size[1]; ++j)
        for (int64_t i = 0; i < grid.size[0]; ++i) {
          const Vec3 p = grid.index_to_world({double(i), double(j), double(k)});
          const Vec3 q{p[0] - tube.from[0], p[1] - tube.from[1], p[2] - tube.from[2]};
          const double along = q[0] * axis[0] + q[1] * axis[1] + q[2] * axis[2];
          if (along < 0 || along > length) continue;
          const Vec3 r{q[0] - along * axis[0], q[1] - along * axis[1], q[2] - along * axis[2]};
          if (std::hypot(r[0], r[1], r[2]) < tube.radius_at(along)) mask.set_value(grid.linear_index(i, j, k), 1);
        }
  }
  // The phantom's CT: air in the lumen, a soft-tissue wall, lung around it.
  Volume scan(double wall_mm = 3) const {
    return sample_phantom(stenosis_phantom(tube, wall_mm), grid, ScalarType::Int16);
  }
  Vec3 on_axis(double along) const {
    return {tube.from[0] + along * axis[0], tube.from[1] + along * axis[1], tube.from[2] + along * axis[2]};
  }
  // The largest sphere centred on the axis at `along` inside the tube: its nearest wall point may lie up or down
  // the axis where the tube narrows (found by a fine scan of the profile).
  double inscribed_diameter(double along) const {
    double best = 1e300;
    for (double t = 0; t <= length; t += 0.001)
      best = std::min(best, std::hypot(t - along, tube.radius_at(t)));
    return 2 * best;
  }
};

}  // namespace ve
