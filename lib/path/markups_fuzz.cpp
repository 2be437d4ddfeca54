// libFuzzer target: vepath's keyframe parser (3D Slicer .mrk.json markups, or our own points list in world or
// index coordinates), then the spline and camera path vepath builds from what the parser accepted. The spline
// trusts its caller to have refused bad points (it throws std::invalid_argument, which names no file), so an
// exception from it here is a gap in the parser and is left to crash the target.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "core/error.h"
#include "path/camera_path.h"

namespace {

ve::Grid oblique_grid() {
  ve::Grid g;
  g.size = {40, 30, 20};
  g.spacing = {0.8, 0.8, 1.5};
  g.origin = {-100.0, 50.0, -20.0};
  const double c = std::cos(0.2), s = std::sin(0.2);
  g.direction = {1, 0, 0, 0, c, -s, 0, s, c};
  return g;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const ve::Grid grid = oblique_grid();
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const std::vector<ve::Vec3> points = ve::parse_keyframes(text, "fuzz.mrk.json", &grid);
    const ve::CatmullRomSpline spline(points);
    ve::PathOptions options;
    options.frames = 6;
    for (const ve::CameraFrame& f : ve::make_camera_path(spline, options))
      for (const ve::Vec3& v : {f.eye, f.look_at, f.up})
        for (double x : v)
          if (!std::isfinite(x)) __builtin_trap();  // verender would refuse the path vepath wrote
  } catch (const ve::InputError&) {
  } catch (const ve::UsageError&) {
  }
  return 0;
}
