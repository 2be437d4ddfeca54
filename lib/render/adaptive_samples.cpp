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
  // Each pair of neighbours (right, down, and both diagonals) is compared once; a pair that differs marks both.
  const int offsets[4][2] = {{1, 0}, {0, 1}, {1, 1}, {-1, 1}};
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const std::size_t i = at(x, y);
      for (const auto& o : offsets) {
        const int xx = x + o[0], yy = y + o[1];
        if (xx < 0 || xx >= w || yy >= h) continue;
        const std::size_t j = at(xx, yy);
        bool differ = centre.ids[i] != centre.ids[j] || depth_step(centre.depth[i], centre.depth[j], levels);
        for (int c = 0; c < 3 && !differ; ++c)
          differ = std::abs(int(centre.rgb[3 * i + static_cast<std::size_t>(c)]) - int(centre.rgb[3 * j + static_cast<std::size_t>(c)])) >
                   levels.colour_levels;
        if (differ) need[i] = need[j] = 1;
      }
    }
  return need;
}

}  // namespace ve
