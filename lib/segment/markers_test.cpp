#include "segment/markers.h"

#include <gtest/gtest.h>

#include "core/error.h"

namespace ve {
namespace {

Grid grid(int64_t n = 20, double s = 1.0) {
  Grid g;
  g.size = {n, n, n};
  g.spacing = {s, s, s};
  g.origin = {-10, 5, 100};
  return g;
}

std::string error_of(const std::string& json) {
  try {
    parse_markers(json, "m.json");
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(Markers, ParsesIndexAndWorldFiles) {
  const MarkerSet s = parse_markers(
      R"({"coordinates": "index", "description": "x", "markers": [{"label": 2, "point": [1, 2.5, 3], "radius_mm": 2}]})",
      "m.json");
  ASSERT_EQ(s.markers.size(), 1u);
  EXPECT_FALSE(s.world);
  EXPECT_EQ(s.markers[0].label, 2u);
  EXPECT_DOUBLE_EQ(s.markers[0].point[1], 2.5);
  EXPECT_DOUBLE_EQ(s.markers[0].radius_mm, 2.0);
  const MarkerSet w = parse_markers(R"({"coordinates": "world", "seeds": [{"point": [0, 0, 0]}]})", "m.json");
  EXPECT_TRUE(w.world);
  EXPECT_EQ(w.markers[0].label, 1u);  // seeds default to label 1
}

TEST(Markers, RefusesWrongTypesWithTheFileName) {
  EXPECT_NE(error_of(R"({"coordinates": "voxel", "markers": [{"label": 1, "point": [1, 2, 3]}]})"), "");
  EXPECT_NE(error_of(R"({"coordinates": "index", "markers": [{"label": 1.5, "point": [1, 2, 3]}]})"), "");
  EXPECT_NE(error_of(R"({"coordinates": "index", "markers": [{"label": 0, "point": [1, 2, 3]}]})"), "");
  EXPECT_NE(error_of(R"({"coordinates": "index", "markers": [{"label": "1", "point": [1, 2, 3]}]})"), "");
  // A misspelt key would leave its default in place (radius 0: a single voxel) without a word.
  const std::string misspelt =
      error_of(R"({"coordinates": "index", "markers": [{"label": 1, "point": [1, 2, 3], "radius": 4}]})");
  EXPECT_NE(misspelt.find("m.json"), std::string::npos) << misspelt;
  EXPECT_NE(misspelt.find("markers[0]: unknown key \"radius\""), std::string::npos) << misspelt;
  EXPECT_NE(misspelt.find("radius_mm"), std::string::npos) << misspelt;  // the known keys are listed
  EXPECT_NE(error_of(R"({"coordinates": "index", "marker": [{"label": 1, "point": [1, 2, 3]}]})"), "");
  EXPECT_NE(error_of(R"({"coordinates": "index", "markers": [{"label": 1, "point": [1, 2]}]})"), "");
  EXPECT_NE(error_of(R"({"coordinates": "index", "markers": [{"label": 1, "point": [1, "a", 3]}]})"), "");
  EXPECT_NE(error_of(R"({"coordinates": "index", "markers": [{"label": 1, "point": [1, 2, 3], "radius_mm": -1}]})"), "");
  EXPECT_NE(error_of(R"({"coordinates": "index", "markers": [{"label": 1, "point": [NaN, 2, 3]}]})"), "");
  EXPECT_NE(error_of(R"({"coordinates": "index", "markers": []})"), "");
  EXPECT_NE(error_of(R"({"coordinates": "index"})"), "");
  EXPECT_NE(error_of(R"([1, 2])"), "");
  const std::string e = error_of(R"({"coordinates": "index", "markers": [{"label": 1, "point": [1, 2]}]})");
  EXPECT_EQ(e.rfind("m.json: ", 0), 0u) << e;
  EXPECT_EQ(e.find('\n'), std::string::npos);
}

TEST(Markers, RefusesPointsOutsideTheVolume) {
  const Grid g = grid();
  const MarkerSet in = parse_markers(R"({"coordinates": "index", "markers": [{"label": 1, "point": [19.4, 0, -0.4]}]})", "m.json");
  EXPECT_NO_THROW(paint_markers(in, g));
  const MarkerSet out = parse_markers(R"({"coordinates": "index", "markers": [{"label": 1, "point": [20, 0, 0]}]})", "m.json");
  EXPECT_THROW(paint_markers(out, g), InputError);
  // World: the origin is at (-10, 5, 100), so (0, 0, 0) mm lies outside.
  const MarkerSet w = parse_markers(R"({"coordinates": "world", "markers": [{"label": 1, "point": [0, 0, 0]}]})", "m.json");
  try {
    paint_markers(w, g);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "m.json");
    EXPECT_NE(std::string(e.what()).find("outside the volume"), std::string::npos);
  }
  const MarkerSet w2 = parse_markers(R"({"coordinates": "world", "markers": [{"label": 1, "point": [-5, 10, 105]}]})", "m.json");
  const PaintedMarkers p = paint_markers(w2, g);
  EXPECT_EQ(p.labels[g.linear_index(5, 5, 5)], 1);
}

TEST(Markers, PaintsBallsInMillimetres) {
  const Grid g = grid(20, 1.0);
  const MarkerSet s = parse_markers(R"({"coordinates": "index", "markers": [{"label": 3, "point": [10, 10, 10], "radius_mm": 3}]})", "m.json");
  const PaintedMarkers p = paint_markers(s, g);
  int64_t n = 0;
  for (auto l : p.labels) n += l == 3;
  EXPECT_EQ(n, 123);  // lattice points within radius 3
  Grid coarse = grid(20, 2.0);
  const PaintedMarkers q = paint_markers(s, coarse);
  n = 0;
  for (auto l : q.labels) n += l == 3;
  EXPECT_EQ(n, 19);  // radius 3 mm at 2 mm spacing: the centre, 6 face and 12 edge neighbours (2.83 mm)
  ASSERT_EQ(p.present.size(), 1u);
  EXPECT_EQ(p.present[0], 3u);
}

TEST(Markers, OverlapOfDifferentLabelsIsLeftToTheFlood) {
  const Grid g = grid();
  const MarkerSet s = parse_markers(R"({"coordinates": "index", "markers": [
      {"label": 1, "point": [10, 10, 10], "radius_mm": 2}, {"label": 2, "point": [12, 10, 10], "radius_mm": 2}]})",
                                    "m.json");
  const PaintedMarkers p = paint_markers(s, g);
  EXPECT_GT(p.conflicts, 0);
  EXPECT_EQ(p.labels[g.linear_index(11, 10, 10)], 0);
  EXPECT_EQ(p.labels[g.linear_index(9, 10, 10)], 1);
  EXPECT_EQ(p.labels[g.linear_index(13, 10, 10)], 2);
}

TEST(Markers, ALabelSwallowedByAnothersBallIsRefused) {
  const MarkerSet s = parse_markers(R"({"coordinates": "index", "markers": [
      {"label": 1, "point": [10, 10, 10], "radius_mm": 1}, {"label": 2, "point": [10, 10, 10], "radius_mm": 3}]})",
                                    "m.json");
  try {
    paint_markers(s, grid());
    FAIL() << "label 1 has no voxel left";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("m.json"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("label 1 keeps no marker voxel"), std::string::npos) << e.what();
  }
}

TEST(Markers, LabelVolumeMustShareTheGrid) {
  const Grid g = grid();
  Volume v(g, ScalarType::UInt8);
  v.set_value(5, 2);
  const PaintedMarkers p = markers_from_volume(v, g, "mk.nrrd");
  EXPECT_EQ(p.labels[5], 2);
  Grid other = g;
  other.spacing = {1, 1, 2};
  EXPECT_THROW(markers_from_volume(v, other, "mk.nrrd"), InputError);
  Volume empty(g, ScalarType::UInt8);
  EXPECT_THROW(markers_from_volume(empty, g, "mk.nrrd"), InputError);
  Volume neg(g, ScalarType::Int16);
  neg.set_value(0, -1);
  EXPECT_THROW(markers_from_volume(neg, g, "mk.nrrd"), InputError);
  EXPECT_TRUE(is_volume_path("a/b.NII.GZ"));
  EXPECT_FALSE(is_volume_path("a/b.json"));
}

}  // namespace
}  // namespace ve
