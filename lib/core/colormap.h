// Colour maps for pictures of scalar quantities (difference images, rays-per-pixel maps).
#pragma once
#include <array>
#include <cstdint>

namespace ve {

// A perceptually ordered black -> purple -> red -> orange -> pale yellow ramp in the manner of "inferno":
// lightness rises monotonically, so the picture reads correctly in greyscale and for colour-blind viewers.
// t is clamped to [0, 1]; NaN maps to the top of the ramp, so invalid values stand out instead of hiding.
// Returns 8-bit sRGB.
std::array<uint8_t, 3> heat_color(double t);

}  // namespace ve
