// libFuzzer target: the camera path JSON parser, in world and index coordinates (an oblique grid, so that the
// index mapping rotates and scales), followed by the per-pixel ray set-up the renderer does with each frame.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "core/error.h"
#include "path/camera.h"

namespace {

ve::Grid oblique_grid() {
  ve::Grid g;
  g.size = {20, 17, 9};
  g.spacing = {0.75, 1.1, 2.5};
  g.origin = {-30.5, 12.25, 400.0};
  const double c = std::cos(0.4), s = std::sin(0.4);
  g.direction = {c, -s, 0, s, c, 0, 0, 0, -1};
  return g;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const ve::Grid grid = oblique_grid();
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    for (const ve::CameraFrame& f : ve::parse_camera_path(text, "fuzz-camera.json", grid)) {
      const ve::PixelCamera cam = ve::make_pixel_camera(f, 7, 5);
      // A frame the parser accepted must give finite, unit rays: the renderer divides by their components.
      for (const ve::Vec3 d : {cam.direction(0, 0), cam.direction(6, 4), cam.direction(3, 2)}) {
        const double n = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        if (!std::isfinite(n) || std::abs(n - 1.0) > 1e-6) __builtin_trap();
      }
    }
  } catch (const ve::InputError&) {
  } catch (const ve::UsageError&) {
  }
  return 0;
}
