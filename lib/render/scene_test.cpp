// The scene JSON's composite-view keys: view-dependent opacity beside the plain number, depth cueing and the
// behind-wall tint, and the refusal of values out of range or keys misspelt.
#include "render/scene.h"

#include <gtest/gtest.h>

#include <string>

#include "core/error.h"

namespace ve {
namespace {

Scene parse(const std::string& surface_extra, const std::string& scene_extra = "") {
  return parse_scene(R"({"surfaces": [{"threshold": -500)" + surface_extra + "}]" + scene_extra + "}", "scene.json");
}

TEST(SceneJson, APlainOpacityKeepsItsMeaning) {
  const Scene s = parse(R"(, "opacity": 0.35)");
  EXPECT_FLOAT_EQ(s.surfaces[0].opacity, 0.35f);
  EXPECT_FALSE(s.surfaces[0].view_opacity);
  EXPECT_FALSE(s.surfaces[0].opaque());
  EXPECT_TRUE(parse("").surfaces[0].opaque());
  EXPECT_FALSE(s.depth_cue);
  EXPECT_FALSE(s.behind_wall_tint);
}

TEST(SceneJson, ViewDependentOpacity) {
  const Scene s = parse(R"(, "opacity": {"facing": 0.1, "edge": 0.8, "exponent": 2})");
  ASSERT_TRUE(s.surfaces[0].view_opacity);
  EXPECT_FLOAT_EQ(s.surfaces[0].view_opacity->facing, 0.1f);
  EXPECT_FLOAT_EQ(s.surfaces[0].view_opacity->edge, 0.8f);
  EXPECT_FLOAT_EQ(s.surfaces[0].view_opacity->exponent, 2.0f);
  EXPECT_FALSE(s.surfaces[0].opaque());
  // The exponent may be left out; facing and edge may not.
  EXPECT_FLOAT_EQ(parse(R"(, "opacity": {"facing": 0.2, "edge": 0.9})").surfaces[0].view_opacity->exponent, 2.0f);
  EXPECT_TRUE(parse(R"(, "opacity": {"facing": 1, "edge": 1})").surfaces[0].opaque());
}

TEST(SceneJson, DepthCueAndTint) {
  const Scene s = parse("", R"(, "depth_cue": {"near_mm": 5, "far_mm": 120},
                              "behind_wall_tint": {"color": [1, 0, 0], "near_mm": 5, "far_mm": 20})");
  ASSERT_TRUE(s.depth_cue);
  EXPECT_FLOAT_EQ(s.depth_cue->near_mm, 5);
  EXPECT_FLOAT_EQ(s.depth_cue->far_mm, 120);
  ASSERT_TRUE(s.behind_wall_tint);
  EXPECT_EQ(s.behind_wall_tint->color, (std::array<float, 3>{1, 0, 0}));
  EXPECT_FLOAT_EQ(s.behind_wall_tint->near_mm, 5);
  EXPECT_FLOAT_EQ(s.behind_wall_tint->far_mm, 20);
}

TEST(SceneJson, RefusesBadCompositeSettings) {
  const char* bad_surfaces[] = {
      R"(, "opacity": {"facing": 0.1, "edge": 1.5})",
      R"(, "opacity": {"facing": -0.1, "edge": 0.5})",
      R"(, "opacity": {"facing": 0, "edge": 0})",
      R"(, "opacity": {"facing": 0.1, "edge": 0.8, "exponent": 0})",
      R"(, "opacity": {"facing": 0.1, "edge": 0.8, "exponent": 100})",
      R"(, "opacity": {"facing": 0.1})",
      R"(, "opacity": {"facing": 0.1, "edge": 0.8, "power": 2})",
      R"(, "opacity": "half")",
  };
  for (const char* extra : bad_surfaces) EXPECT_THROW(parse(extra), InputError) << extra;
  const char* bad_scenes[] = {
      R"(, "depth_cue": {"near_mm": 20, "far_mm": 20})",
      R"(, "depth_cue": {"near_mm": -1, "far_mm": 20})",
      R"(, "depth_cue": {"near_mm": 5})",
      R"(, "depth_cue": {"near_mm": 5, "far_mm": 1e999})",
      R"(, "depth_cue": {"near": 5, "far_mm": 20})",
      R"(, "depth_cue": 5)",
      R"(, "behind_wall_tint": {"color": [2, 0, 0], "near_mm": 5, "far_mm": 20})",
      R"(, "behind_wall_tint": {"color": [1, 0, 0], "near_mm": 30, "far_mm": 20})",
      R"(, "behind_wall_tint": {"colour": [1, 0, 0], "near_mm": 5, "far_mm": 20})",
      R"(, "behind_wall_tint": [1, 0, 0])",
  };
  for (const char* extra : bad_scenes) EXPECT_THROW(parse("", extra), InputError) << extra;
}

}  // namespace
}  // namespace ve
