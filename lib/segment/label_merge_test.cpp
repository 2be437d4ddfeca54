#include "segment/label_merge.h"

#include <gtest/gtest.h>

#include "core/error.h"

namespace ve {
namespace {

TEST(LabelMerge, ParsesSources) {
  EXPECT_EQ(parse_merge_source("a.nrrd:3").path, "a.nrrd");
  EXPECT_EQ(parse_merge_source("a.nrrd:3").label, 3u);
  EXPECT_EQ(parse_merge_source("a.nrrd").label, 0u);
  EXPECT_EQ(parse_merge_source("C:/x/a.nrrd").path, "C:/x/a.nrrd");  // a colon inside the path
  EXPECT_THROW(parse_merge_source("a.nrrd:"), UsageError);
  EXPECT_THROW(parse_merge_source("a.nrrd:0"), UsageError);
  EXPECT_THROW(parse_merge_source(":2"), UsageError);
  EXPECT_EQ(names_side_file("out/scene-labels.nrrd"), "out/scene-labels.json");
  EXPECT_EQ(names_side_file("x.nii.gz"), "x.json");
  EXPECT_EQ(names_side_file("out/labels.seg.nrrd"), "out/labels.json");
}

TEST(LabelMerge, EarlierSourcesWinAndNamesFollow) {
  Grid g;
  g.size = {4, 1, 1};
  Volume a(g, ScalarType::UInt8), b(g, ScalarType::UInt16);
  a.set_value(0, 1);
  a.set_value(1, 1);
  b.set_value(1, 7);
  b.set_value(2, 7);
  b.set_value(3, 2);
  const MergeResult r = merge_labels({{"a.nrrd", 1}, {"b.nrrd", 7}}, {&a, &b}, {"aorta", "tumour"});
  EXPECT_EQ(r.labels.value(0), 1);
  EXPECT_EQ(r.labels.value(1), 1);
  EXPECT_EQ(r.labels.value(2), 2);
  EXPECT_EQ(r.labels.value(3), 0);
  EXPECT_EQ(r.entries[1].overlapped, 1);
  const auto j = merge_names_json(r);
  EXPECT_EQ(j["labels"][1]["name"], "tumour");
  EXPECT_EQ(j["labels"][1]["source_label"], 7);
  // The colours a scene takes: Slicer's aorta red for the aorta, the name's own hue for the tumour.
  EXPECT_NEAR(j["labels"][0]["color"][0].get<double>(), 224 / 255.0, 1e-6);
  EXPECT_NEAR(j["labels"][0]["color"][1].get<double>(), 97 / 255.0, 1e-6);
  EXPECT_EQ(j["labels"][1]["color"].size(), 3u);
  const Segmentation seg = merged_segmentation(r, true);
  ASSERT_EQ(seg.segments.size(), 2u);
  EXPECT_EQ(seg.segments[1].name, "tumour");
  EXPECT_EQ(seg.segments[1].label, 2u);
  EXPECT_EQ(seg.voxel_count(1), 1);
}

TEST(LabelMerge, RefusesMissingLabelsAndOtherGrids) {
  Grid g;
  g.size = {4, 1, 1};
  Volume a(g, ScalarType::UInt8);
  a.set_value(0, 1);
  try {
    merge_labels({{"a.nrrd", 5}}, {&a}, {});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "a.nrrd");
  }
  Grid h = g;
  h.spacing = {2, 1, 1};
  Volume b(h, ScalarType::UInt8);
  b.set_value(0, 1);
  EXPECT_THROW(merge_labels({{"a.nrrd", 1}, {"b.nrrd", 1}}, {&a, &b}, {}), InputError);
  EXPECT_THROW(merge_labels({{"a.nrrd", 1}}, {&a}, {"x", "y"}), UsageError);
}

}  // namespace
}  // namespace ve
