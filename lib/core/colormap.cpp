#include "core/colormap.h"

#include <cmath>
#include <cstddef>

namespace ve {

namespace {

// Nine evenly spaced control points chosen by eye along the inferno ramp; between them the map is linear in
// sRGB, which the spacing keeps visually smooth and, checked in the tests, monotonic in lightness.
constexpr std::array<std::array<double, 3>, 9> kControl{{
    {0, 0, 4},
    {31, 12, 72},
    {85, 15, 109},
    {136, 34, 106},
    {186, 54, 85},
    {227, 89, 51},
    {249, 140, 10},
    {249, 201, 50},
    {252, 255, 164},
}};

}  // namespace

std::array<uint8_t, 3> heat_color(double t) {
  if (std::isnan(t)) t = 1.0;
  t = t < 0.0 ? 0.0 : (t > 1.0 ? 1.0 : t);
  const double pos = t * static_cast<double>(kControl.size() - 1);
  std::size_t i = static_cast<std::size_t>(pos);
  if (i >= kControl.size() - 1) i = kControl.size() - 2;
  const double f = pos - static_cast<double>(i);
  std::array<uint8_t, 3> rgb{};
  for (std::size_t c = 0; c < 3; ++c) {
    const double v = kControl[i][c] + (kControl[i + 1][c] - kControl[i][c]) * f;
    rgb[c] = static_cast<uint8_t>(std::lround(v));
  }
  return rgb;
}

}  // namespace ve
