#include "segment/segmentation_report.h"

#include <gtest/gtest.h>

namespace ve {
namespace {

TEST(SegmentationReport, StatisticsPerLabel) {
  Grid g;
  g.size = {5, 4, 3};
  g.spacing = {2, 2, 2.5};
  std::vector<uint16_t> l(60, 0);
  l[g.linear_index(1, 2, 0)] = 4;
  l[g.linear_index(3, 1, 2)] = 4;
  l[g.linear_index(0, 0, 1)] = 1;
  const auto s = label_statistics(l, g);
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s[0].label, 1u);
  EXPECT_EQ(s[1].label, 4u);
  EXPECT_EQ(s[1].voxels, 2);
  EXPECT_DOUBLE_EQ(s[1].volume_ml, 2 * 10.0 / 1000.0);
  EXPECT_EQ(s[1].box_min, (std::array<int64_t, 3>{1, 1, 0}));
  EXPECT_EQ(s[1].box_max, (std::array<int64_t, 3>{3, 2, 2}));
  const auto j = label_json(s[1], g);
  EXPECT_EQ(j["voxels"], 2);
  EXPECT_EQ(j["bounding_box"]["index_max"][2], 2);
  EXPECT_DOUBLE_EQ(j["bounding_box"]["world_max"][2].get<double>(), 5.0);
  const Volume v = label_volume(l, g);
  EXPECT_EQ(v.type(), ScalarType::UInt8);
  EXPECT_EQ(label_statistics(v).size(), 2u);
  l[0] = 300;
  EXPECT_EQ(label_volume(l, g).type(), ScalarType::UInt16);
}

TEST(SegmentationReport, DiceAndResources) {
  std::vector<uint16_t> a{1, 1, 0, 2};
  std::vector<uint8_t> m{1, 0, 0, 1};
  EXPECT_DOUBLE_EQ(dice(a, 1, m), 0.5);
  RunClock clock;
  const auto j = clock.json();
  EXPECT_GE(j["wall_seconds"].get<double>(), 0.0);
  EXPECT_GT(j["peak_memory_mib"].get<double>(), 0.0);
}

}  // namespace
}  // namespace ve
