#include "octree/field.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

namespace {

// The direct paths (interior cells, organ and labelled objects read straight from the scan and the labels) against
// the per-sample ones: corner_gradients() against gradient() at each corner, corners() against value().
TEST(FieldSampler, CornerGradientsAndCornersMatchThePerSampleDefinition) {
  const std::array<int64_t, 3> n{7, 6, 8};
  const std::size_t voxels = static_cast<std::size_t>(n[0] * n[1] * n[2]);
  std::vector<int16_t> scan(voxels);
  std::vector<uint8_t> labels(voxels);
  uint32_t state = 12345;
  for (std::size_t v = 0; v < voxels; ++v) {
    state = state * 1664525u + 1013904223u;
    scan[v] = static_cast<int16_t>(static_cast<int>(state >> 20) - 2048);
    labels[v] = static_cast<uint8_t>((state >> 8) % 3);
  }
  const ve::FieldSampler<int16_t, uint8_t> s(scan.data(), labels.data(), n);
  ve::ObjectFieldView masked, lifted;
  masked.label = 1;
  masked.kind = ve::FieldKind::Masked;
  masked.floor = -100;
  lifted.label = 2;
  lifted.kind = ve::FieldKind::Lifted;
  lifted.offset = 300;
  lifted.floor = 50;
  for (const ve::ObjectFieldView* o : std::vector<const ve::ObjectFieldView*>{nullptr, &masked, &lifted})
    for (int64_t k = 0; k + 1 < n[2]; ++k)
      for (int64_t j = 0; j + 1 < n[1]; ++j)
        for (int64_t i = 0; i + 1 < n[0]; ++i) {
          float gc[8][3], c[8];
          s.corner_gradients(o, i, j, k, gc);
          s.corners(o, i, j, k, c);
          for (int q = 0; q < 8; ++q) {
            const int64_t x = i + (q & 1), y = j + ((q >> 1) & 1), z = k + (q >> 2);
            const auto g = s.gradient(o, x, y, z);
            for (int a = 0; a < 3; ++a) EXPECT_EQ(gc[q][a], g[static_cast<std::size_t>(a)]) << i << " " << j << " " << k << " corner " << q;
            EXPECT_EQ(c[q], s.value(o, x, y, z));
          }
        }
}

}  // namespace
