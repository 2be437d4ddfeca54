// Scene composition on phantoms whose objects are known: the default objects of a contrast scan (the blood pool kept,
// bone competing and then left out), of a scan without contrast (the lung vessels), of a scan with neither (the wall
// alone, with a warning); the same scan stored without its rescale and display-windowed; a segmentation's objects at
// their own levels with the scan's iso-surface under their masks; the tint's colour rule; the target.
#include "scene/scene_plan.h"

#include <gtest/gtest.h>

#include "core/error.h"
#include "scene/scene_testing.h"

namespace ve {
namespace {

using namespace scene_testing;
using vec3::norm;
using vec3::sub;

Grid chest_grid() {
  Grid g;
  g.size = {80, 64, 40};
  g.spacing = {2, 2, 2};
  return g;
}

// A body (40 HU) in air, 2 mm voxels. Contrast: a blood pool (a ball of 450 HU, 20 mm) and a vertebra (a cylinder of
// marrow at 250 HU inside 2 mm of cortex at 700 HU). Without contrast: two lungs (-850 HU) with vessels (blood at 40 HU,
// tubes of 3 mm radius running head to foot) and a trachea of air (-1000) between them.
struct Chest {
  bool contrast = true;
  Vec3 pool{60, 64, 40};
  Vec3 spine{100, 100, 0};  // the cylinder's axis runs along z
  Vec3 left_lung{45, 60, 40}, right_lung{115, 60, 40};
  std::vector<Vec3> vessels{{40, 55, 0}, {52, 68, 0}, {110, 55, 0}, {122, 66, 0}};
  Vec3 trachea{80, 50, 0};
  bool in_body(const Vec3& p) const { return std::hypot((p[0] - 80) / 74, (p[1] - 64) / 58) <= 1; }
  bool in_lung(const Vec3& p) const {
    for (const Vec3& c : {left_lung, right_lung})
      if (std::hypot((p[0] - c[0]) / 26, (p[1] - c[1]) / 30, (p[2] - c[2]) / 34) <= 1) return true;
    return false;
  }
  bool in_vessel(const Vec3& p) const {
    for (const Vec3& v : vessels)
      if (std::hypot(p[0] - v[0], p[1] - v[1]) <= 3 && in_lung(p)) return true;
    return false;
  }
  double hu(const Vec3& p) const {
    if (!in_body(p)) return -1000;
    if (contrast) {
      if (norm(sub(p, pool)) <= 20) return 450;
      const double r = std::hypot(p[0] - spine[0], p[1] - spine[1]);
      if (r <= 14) return r >= 12 ? 700 : 250;
      return 40;
    }
    if (std::hypot(p[0] - trachea[0], p[1] - trachea[1]) <= 7) return -1000;
    if (in_vessel(p)) return 40;
    return in_lung(p) ? -850 : 40;
  }
  Volume scan() const { return sampled(chest_grid(), [&](const Vec3& p) { return hu(p); }, 20, 13); }
};

TEST(ScenePlan, AContrastScanShowsItsBloodPoolAndLeavesBoneOut) {
  const Chest ch;
  const Volume ct = ch.scan();
  const ScenePlan plan = plan_default_scene(ct, nullptr, {}, "chest");
  EXPECT_EQ(plan.kind, "contrast");
  ASSERT_EQ(plan.objects.size(), 1u);
  const SceneObject& pool = plan.objects[0];
  EXPECT_EQ(pool.name, "contrast blood pool");
  EXPECT_DOUBLE_EQ(pool.level, 150);
  // The grown pool holds the ball (4/3 pi 20^3 mm^3 in 8 mm^3 voxels), give or take its rim; the vertebra (bone: its
  // 90th percentile far above its median) grew too but is left out of the scene's labels.
  EXPECT_NEAR(static_cast<double>(pool.voxels), 4.18879 * 8000 / 8, 0.1 * 4189);
  int64_t spine_labelled = 0;
  for (int64_t i = 0; i < ct.grid().voxel_count(); ++i) {
    const Vec3 p = centre_of(ct.grid(), i);
    if (std::hypot(p[0] - ch.spine[0], p[1] - ch.spine[1]) <= 13) spine_labelled += plan.labels[static_cast<std::size_t>(i)] != 0;
  }
  EXPECT_EQ(spine_labelled, 0);
  const auto& verdicts = plan.found["contrast_growing"]["objects"];
  bool bone = false;
  for (const auto& v : verdicts) bone |= v["verdict"].get<std::string>().rfind("bone", 0) == 0;
  EXPECT_TRUE(bone) << verdicts.dump();
}

TEST(ScenePlan, StoredWithoutItsRescaleTheSameScanGetsTheSameObjectsAndLevelsMovedBy1024) {
  const Chest ch;
  const Volume hu = ch.scan();
  Volume stored(hu.grid(), ScalarType::UInt16);
  for (int64_t i = 0; i < hu.grid().voxel_count(); ++i) stored.set_value(i, hu.value(i) + 1024);
  const ScenePlan a = plan_default_scene(hu, nullptr, {}, "hu"), b = plan_default_scene(stored, nullptr, {}, "stored");
  EXPECT_DOUBLE_EQ(b.units.hounsfield_offset, 1024);
  ASSERT_EQ(b.objects.size(), a.objects.size());
  EXPECT_DOUBLE_EQ(b.objects[0].level, a.objects[0].level + 1024);
  EXPECT_DOUBLE_EQ(b.wall_level, a.wall_level + 1024);
  EXPECT_EQ(b.labels, a.labels);
}

TEST(ScenePlan, ADisplayWindowedScanTakesItsLevelsAsFractionsOfItsRange) {
  const Chest ch;
  const Volume hu = ch.scan();
  Volume win(hu.grid(), ScalarType::UInt8);  // a soft-tissue window, L 40 W 400: air, lung and fat at 0
  for (int64_t i = 0; i < hu.grid().voxel_count(); ++i) win.set_value(i, (hu.value(i) + 160) / 400 * 255);
  const ScenePlan plan = plan_default_scene(win, nullptr, {}, "windowed");
  EXPECT_FALSE(plan.units.hounsfield);
  EXPECT_DOUBLE_EQ(plan.wall_level, 0.08 * 255);
  ASSERT_FALSE(plan.objects.empty());
  EXPECT_EQ(plan.objects[0].name.rfind("bright object", 0), 0u) << "no Hounsfield unit: no claim about contrast";
  EXPECT_NEAR(plan.objects[0].level, 0.43 * 255, 1e-9);
}

TEST(ScenePlan, AScanWithoutContrastShowsItsLungVessels) {
  Chest ch;
  ch.contrast = false;
  const Volume ct = ch.scan();
  const Grid& g = ct.grid();
  std::vector<uint8_t> airway(static_cast<std::size_t>(g.voxel_count()));
  for (int64_t i = 0; i < g.voxel_count(); ++i) {
    const Vec3 p = centre_of(g, i);
    airway[static_cast<std::size_t>(i)] = std::hypot(p[0] - ch.trachea[0], p[1] - ch.trachea[1]) <= 7 && ch.in_body(p);
  }
  const ScenePlan plan = plan_default_scene(ct, &airway, {}, "chest");
  EXPECT_EQ(plan.kind, "non-contrast");
  ASSERT_EQ(plan.objects.size(), 1u);
  const SceneObject& v = plan.objects[0];
  EXPECT_EQ(v.name, "lung vessels");
  // Half way between the lungs' median (-850) and blood (40).
  EXPECT_NEAR(v.level, 0.5 * (-850 + 40), 15);
  EXPECT_EQ(plan.found["lungs"]["components"], 2);
  int64_t both = 0, truth = 0, found = 0;
  for (int64_t i = 0; i < g.voxel_count(); ++i) {
    const bool t = ch.in_vessel(centre_of(g, i)), f = plan.labels[static_cast<std::size_t>(i)] == 1;
    both += t && f, truth += t, found += f;
  }
  // The vessels' own voxels (partial volume at 2 mm puts the half-way level a little inside or outside the tubes).
  EXPECT_GT(2.0 * both / double(truth + found), 0.8);
}

TEST(ScenePlan, AScanWithNeitherShowsTheWallAloneWithAWarning) {
  const Grid g = chest_grid();
  const Volume ct = sampled(g, [](const Vec3& p) { return std::hypot(p[0] - 80, p[1] - 64) < 56 ? 40.0 : -1000.0; }, 20, 1);
  const ScenePlan plan = plan_default_scene(ct, nullptr, {}, "plain");
  EXPECT_EQ(plan.kind, "wall only");
  EXPECT_TRUE(plan.objects.empty());
  ASSERT_FALSE(plan.warnings.empty());
  EXPECT_TRUE(scene_json(plan, SceneView::Background).is_null());
  const auto both = scene_json(plan, SceneView::Composite);
  ASSERT_EQ(both["surfaces"].size(), 1u);
  EXPECT_EQ(both["surfaces"][0]["opacity"], 1.0);
}

Segmentation one_segment(const Grid& g, const std::vector<uint16_t>& mask, const std::string& name) {
  Segmentation s;
  Volume layer(g, ScalarType::UInt8);
  for (std::size_t i = 0; i < mask.size(); ++i) layer.set_value(static_cast<int64_t>(i), mask[i]);
  s.layers.push_back(layer);
  Segment seg;
  seg.name = name;
  seg.label = 1;
  seg.color = {0.9f, 0.8f, 0.1f};
  s.segments.push_back(seg);
  return s;
}

TEST(ScenePlan, AnErodedNoduleMaskIsShownAtTheScansOwnIsoSurface) {
  // A nodule (30 HU, 6 mm) in lung (-860), its mask one voxel too small: the object's field is the scan wherever the
  // scan's iso-surface lies, so the surface at its level is the scan's, not the mask's.
  const Grid g = cube_grid(40);
  const Vec3 c{19.5, 20.0, 20.5};
  const Volume ct = sampled(g, [&](const Vec3& p) { return blend(6 - norm(sub(p, c)), 1.0, 30, -860); }, 30, 7);
  const auto mask = mask_of(g, [&](const Vec3& p) { return norm(sub(p, c)) <= 6; }, 1, 0, -1);
  SceneOptions options;
  options.target_object = "Nodule";  // names match whatever their case
  const ScenePlan plan = plan_segmentation_scene(ct, one_segment(g, mask, "nodule"), options, "seg");
  ASSERT_EQ(plan.objects.size(), 1u);
  const SceneObject& o = plan.objects[0];
  EXPECT_TRUE(o.target);
  ASSERT_TRUE(o.field.has_value());
  EXPECT_LT(o.capped_share, 0.02) << "an isolated nodule's surface is the scan's everywhere";
  const Volume& f = o.field->field;
  int64_t differ = 0, inside = 0;
  for (int64_t z = 0; z < f.grid().size[2]; ++z)
    for (int64_t y = 0; y < f.grid().size[1]; ++y)
      for (int64_t x = 0; x < f.grid().size[0]; ++x) {
        const int64_t gi = g.linear_index(x + o.field->box_origin[0], y + o.field->box_origin[1], z + o.field->box_origin[2]);
        const bool by_field = f.value(x, y, z) >= o.level, by_scan = ct.value(gi) >= o.level;
        differ += by_field != by_scan;
        inside += by_scan;
      }
  EXPECT_LE(differ, inside / 100) << "of " << inside;
}

TEST(ScenePlan, AMaskCutOffInsideABrightTubeIsCappedSmoothlyWhereItEnds) {
  // A vessel (300 HU, radius 4 mm) in fat (-100) running the whole box along x, its mask stopping half way: past the
  // mask the scan stays bright, so the cap, a voxel beyond the mask, ends the object there.
  const Grid g = cube_grid(40);
  const Volume ct = sampled(g, [](const Vec3& p) { return blend(4 - std::hypot(p[1] - 20, p[2] - 20), 1.0, 300, -100); }, 10, 2);
  const auto mask = mask_of(g, [](const Vec3& p) { return std::hypot(p[1] - 20, p[2] - 20) <= 4 && p[0] <= 20; }, 1);
  const ScenePlan plan = plan_segmentation_scene(ct, one_segment(g, mask, "vessel"), {}, "seg");
  ASSERT_EQ(plan.objects.size(), 1u);
  const SceneObject& o = plan.objects[0];
  ASSERT_TRUE(o.field.has_value());
  EXPECT_GT(o.capped_share, 0.02);
  // Along the axis the field falls below the level between one and four voxels past the mask's last voxel (x = 20).
  double end = -1;
  for (int64_t x = 0; x < g.size[0]; ++x) {
    const int64_t bx = x - o.field->box_origin[0];
    const double v = bx >= 0 && bx < o.field->field.grid().size[0]
                         ? o.field->field.value(bx, 20 - o.field->box_origin[1], 20 - o.field->box_origin[2])
                         : o.field->outside;
    if (v >= o.level) end = double(x);
  }
  EXPECT_GE(end, 20);
  EXPECT_LE(end, 24);
}

TEST(ScenePlan, ATargetTheSceneLacksIsRefusedNamingTheObjects) {
  const Chest ch;
  SceneOptions o;
  o.target_object = "tumour";
  try {
    plan_default_scene(ch.scan(), nullptr, o, "chest");
    FAIL();
  } catch (const UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("contrast blood pool"), std::string::npos) << e.what();
  }
}

TEST(ScenePlan, TheTintIsYellowUnlessAnObjectLooksYellow) {
  EXPECT_EQ(behind_wall_tint_color({{0.85f, 0.12f, 0.1f}}), (std::array<float, 3>{1.0f, 0.9f, 0.2f}));
  // A yellow segment: the candidate furthest from every object's colour (cyan, far from yellow and from red).
  const auto t = behind_wall_tint_color({{0.9f, 0.8f, 0.1f}, {0.85f, 0.12f, 0.1f}});
  EXPECT_EQ(t, (std::array<float, 3>{0.2f, 0.9f, 1.0f}));
  EXPECT_EQ(behind_wall_tint_color({}), (std::array<float, 3>{1.0f, 0.9f, 0.2f}));
}

TEST(ScenePlan, TheCompositeSceneOpensTheWallOnlyWithinItsReach) {
  const Chest ch;
  SceneOptions o;
  o.wall_opening_reach_mm = 25;
  const ScenePlan plan = plan_default_scene(ch.scan(), nullptr, o, "chest");
  const auto both = scene_json(plan, SceneView::Composite);
  EXPECT_EQ(both["wall_opening"]["reach_mm"], 25.0);
  EXPECT_TRUE(both["surfaces"][0]["opacity"].is_object());
  o.wall_opening_reach_mm = 0;
  EXPECT_FALSE(scene_json(plan_default_scene(ch.scan(), nullptr, o, "chest"), SceneView::Composite).contains("wall_opening"));
}

}  // namespace
}  // namespace ve
