#include "io/scene_data.h"

#include <cmath>

#include "io/volume_io.h"

namespace ve {

Volume load_scan(const std::string& path) {
  Volume v = read_volume(path);
  if (v.type() == ScalarType::Int32 || v.type() == ScalarType::Float64) v = v.converted(ScalarType::Float32);
  for (int a = 0; a < 3; ++a)
    if (v.grid().size[a] < 2) throw InputError(path, "the volume needs at least 2 voxels on every axis");
  return v;
}

Volume load_labels(const std::string& path, const Grid& scan_grid) {
  Volume v = read_volume(path);
  if (!v.grid().same_geometry(scan_grid))
    throw InputError(path, "label volume is on another grid (" + v.grid().describe() + ") than the scan (" +
                               scan_grid.describe() + ")");
  if (v.type() == ScalarType::UInt8) return v;
  double hi = 0;
  bool bad = false;
  const int64_t n = v.grid().voxel_count();
  visit_scalars(v, [&](const auto* p) {
    for (int64_t i = 0; i < n; ++i) {
      const double x = static_cast<double>(p[i]);
      if (!(x >= 0) || x > 65535 || x != std::floor(x)) bad = true;
      if (x > hi) hi = x;
    }
  });
  if (bad) throw InputError(path, "labels must be whole numbers from 0 to 65535");
  const ScalarType want = hi <= 255 ? ScalarType::UInt8 : ScalarType::UInt16;
  // converted() always copies: a uint16 label volume that needs uint16 is kept as it is.
  return v.type() == want ? v : v.converted(want);
}

}  // namespace ve
