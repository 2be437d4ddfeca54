// libFuzzer target: the markers / seeds JSON parser, then what vesegment does with the markers: each one located
// on an oblique grid and all of them painted as balls.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "core/error.h"
#include "segment/markers.h"

namespace {

ve::Grid oblique_grid() {
  ve::Grid g;
  g.size = {13, 11, 6};
  g.spacing = {0.6, 0.9, 2.0};
  g.origin = {10.0, -20.0, 55.5};
  const double c = std::cos(0.3), s = std::sin(0.3);
  g.direction = {c, 0, s, 0, -1, 0, -s, 0, c};
  return g;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const ve::Grid grid = oblique_grid();
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const ve::MarkerSet set = ve::parse_markers(text, "fuzz-markers.json");
    for (std::size_t m = 0; m < set.markers.size(); ++m) {
      try {
        (void)ve::marker_voxel(set, m, grid);
      } catch (const ve::InputError&) {
        return 0;  // outside the volume: painting would refuse the set in the same way
      }
    }
    const ve::PaintedMarkers painted = ve::paint_markers(set, grid);
    if (painted.labels.size() != static_cast<std::size_t>(grid.voxel_count())) __builtin_trap();
  } catch (const ve::InputError&) {
  } catch (const ve::UsageError&) {
  }
  return 0;
}
