#include "render/adaptive_samples.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>

namespace ve {

namespace {

bool depth_step(float a, float b, const AdaptiveSampleLevels& l) {
  const bool fa = std::isfinite(a), fb = std::isfinite(b);
  if (fa != fb) return true;
  if (!fa) return false;
  return std::abs(a - b) > l.depth_step_share * std::min(a, b) + l.depth_step_mm;
}

}  // namespace

std::vector<uint8_t> pixels_needing_samples(const FrameImages& centre, const AdaptiveSampleLevels& levels) {
  const int w = centre.width, h = centre.height;
  std::vector<uint8_t> need(static_cast<std::size_t>(w) * static_cast<std::size_t>(h), 0);
  auto at = [w](int x, int y) { return static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x); };
  // Another object or a depth step between neighbours (right, down, and both diagonals, each pair once) marks both.
  const int offsets[4][2] = {{1, 0}, {0, 1}, {1, 1}, {-1, 1}};
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const std::size_t i = at(x, y);
      for (const auto& o : offsets) {
        const int xx = x + o[0], yy = y + o[1];
        if (xx < 0 || xx >= w || yy >= h) continue;
        const std::size_t j = at(xx, yy);
        if (centre.ids[i] != centre.ids[j] || depth_step(centre.depth[i], centre.depth[j], levels)) need[i] = need[j] = 1;
      }
    }
  // A colour contrast: the colour's second difference across the pixel along a row, a column or a diagonal. Shading
  // that changes smoothly (a linear ramp across the pixel) averages to the centre's colour over the samples, so only
  // its curvature, an edge or a line, needs them.
  for (int y = 1; y + 1 < h; ++y)
    for (int x = 1; x + 1 < w; ++x) {
      const std::size_t i = at(x, y);
      if (need[i]) continue;
      for (const auto& o : offsets) {
        const std::size_t a = at(x - o[0], y - o[1]), b = at(x + o[0], y + o[1]);
        for (int c = 0; c < 3 && !need[i]; ++c) {
          const auto k = static_cast<std::size_t>(c);
          const int curvature = int(centre.rgb[3 * a + k]) + int(centre.rgb[3 * b + k]) - 2 * int(centre.rgb[3 * i + k]);
          if (std::abs(curvature) > levels.colour_levels) need[i] = 1;
        }
      }
    }
  return need;
}

}  // namespace ve
