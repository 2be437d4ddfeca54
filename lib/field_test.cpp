#include "field.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

namespace {

// The direct interior path of interpolated_gradient() against the slower one through the corner gradients.
TEST(FieldSampler, InterpolatedGradientMatchesTheCornerGradients) {
  const std::array<int64_t, 3> n{7, 6, 8};
  std::vector<int16_t> scan(static_cast<std::size_t>(n[0] * n[1] * n[2]));
  uint32_t state = 12345;
  for (auto& v : scan) {
    state = state * 1664525u + 1013904223u;
    v = static_cast<int16_t>(static_cast<int>(state >> 20) - 2048);
  }
  const ve::FieldSampler<int16_t, uint8_t> s(scan.data(), nullptr, n);
  for (int64_t k = 0; k + 1 < n[2]; ++k)
    for (int64_t j = 0; j + 1 < n[1]; ++j)
      for (int64_t i = 0; i + 1 < n[0]; ++i) {
        const float f[3] = {0.25f, 0.5f, 0.875f};
        float fast[3];
        s.interpolated_gradient(nullptr, i, j, k, f[0], f[1], f[2], fast);
        float gc[8][3];
        s.corner_gradients(nullptr, i, j, k, gc);
        for (int a = 0; a < 3; ++a) {
          float slow = 0;
          for (int q = 0; q < 8; ++q)
            slow += ((q & 1) ? f[0] : 1 - f[0]) * ((q & 2) ? f[1] : 1 - f[1]) * ((q & 4) ? f[2] : 1 - f[2]) * gc[q][a];
          EXPECT_NEAR(fast[a], slow, 1e-3f * (1 + std::abs(slow))) << i << " " << j << " " << k << " axis " << a;
        }
      }
}

}  // namespace
