// The scene of a chest phantom whose objects are known (issue 38; lib/core/chest_phantom.h): without a segmentation,
// its lung vessels on the scan without contrast and its blood pool on the one with contrast; with its segmentation,
// every object at its own level and shown, from cameras in the airway, with at most 2 % mask-boundary pixels.
#include <gtest/gtest.h>

#include <cstdio>

#include "core/chest_phantom.h"
#include "core/vec3_ops.h"
#include "io/segmentation_io.h"
#include "octree/octree.h"
#include "render/renderer.h"
#include "render/scene.h"
#include "scene/scene_plan.h"
#include "segment/segmentation_report.h"

namespace ve {
namespace {

ChestPhantomOptions small_chest(bool contrast) {
  ChestPhantomOptions o;
  o.spacing_mm = 1.5;  // 147 x 120 x 160: a few seconds for everything below
  o.generations = 6;
  o.contrast = contrast;
  o.seed = 3;
  return o;
}

std::vector<uint8_t> bytes_of(const Volume& v) {
  std::vector<uint8_t> out(static_cast<std::size_t>(v.grid().voxel_count()));
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = static_cast<uint8_t>(v.value(static_cast<int64_t>(i)));
  return out;
}

TEST(ScenePhantom, WithoutContrastTheDefaultObjectIsTheLungVessels) {
  const ChestPhantom ph = make_chest_phantom(small_chest(false));
  const std::vector<uint8_t> airway = bytes_of(ph.airway_lumen), truth = bytes_of(ph.labels);
  const ScenePlan plan = plan_default_scene(ph.ct, &airway, {}, "phantom");
  EXPECT_EQ(plan.kind, "non-contrast");
  ASSERT_EQ(plan.objects.size(), 1u);
  EXPECT_EQ(plan.objects[0].name, "lung vessels");
  int64_t vessels = 0, found = 0, both = 0;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    const bool t = truth[i] == kChestLungVessels, f = plan.labels[i] != 0;
    vessels += t, found += f, both += t && f;
  }
  const double recall = double(both) / double(vessels), precision = double(both) / double(found);
  std::printf("lung vessels: %lld true voxels, %lld found, recall %.3f, precision %.3f, level %.1f\n",
              static_cast<long long>(vessels), static_cast<long long>(found), recall, precision, plan.objects[0].level);
  // Measured 2026-12-24 (seed 3, 1.5 mm): recall 0.43, precision 0.56. A third of the phantom's artery voxels lie
  // outside its lungs (at the hilum, where they join the mediastinum), and the rest must be a hole of the lungs in an
  // axial, coronal or sagittal slice; what is found besides them is tissue inside the lungs all the same (bronchial
  // walls the lumen's exclusion does not reach, the nodule). The bounds keep a margin below the measured values.
  EXPECT_GT(recall, 0.38);
  EXPECT_GT(precision, 0.45);
}

TEST(ScenePhantom, WithContrastTheDefaultObjectIsTheBloodPool) {
  const ChestPhantom ph = make_chest_phantom(small_chest(true));
  const ScenePlan plan = plan_default_scene(ph.ct, nullptr, {}, "phantom");
  EXPECT_EQ(plan.kind, "contrast");
  ASSERT_FALSE(plan.objects.empty());
  EXPECT_EQ(plan.objects[0].name, "contrast blood pool");
  const std::vector<uint8_t> truth = bytes_of(ph.labels);
  int64_t aorta = 0, in_pool = 0, bone = 0, bone_in_scene = 0;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    aorta += truth[i] == kChestAorta;
    in_pool += truth[i] == kChestAorta && plan.labels[i] == 1;
    bone += truth[i] == kChestBone;
    bone_in_scene += truth[i] == kChestBone && plan.labels[i] != 0;
  }
  std::printf("aorta in the pool %.3f, bone in the scene %.3f\n", double(in_pool) / double(aorta), double(bone_in_scene) / double(bone));
  EXPECT_GT(double(in_pool) / double(aorta), 0.9) << "the enhanced aorta is in the blood pool";
  // Bone competes, then is left out; but where the phantom's descending aorta lies against the spine their partial
  // volume joins them at the start level, and the pool takes that bone (measured: 9.2 % of the bone voxels, the vertebrae
  // beside the descending aorta).
  EXPECT_LT(double(bone_in_scene) / double(bone), 0.12);
}

// The phantom's segmentation (its true masks, as a segmentation made elsewhere would give them).
Segmentation truth_segmentation(const ChestPhantom& ph) {
  Segmentation s;
  s.layers.push_back(ph.labels);
  for (int l = 1; l <= 4; ++l) {
    Segment seg;
    seg.label = static_cast<uint32_t>(l);
    seg.name = chest_label_name(l);
    seg.color = {0.2f * l, 0.8f - 0.15f * l, 0.5f};
    s.segments.push_back(seg);
  }
  return s;
}

std::vector<ObjectField> fields_of(const ScenePlan& plan) {
  std::vector<ObjectField> fields;
  for (const auto& o : plan.objects) {
    ObjectField f;
    f.label = o.label;
    f.name = o.name;
    if (o.field) {
      f.kind = FieldKind::Volume;
      f.field = o.field->field;
      f.box_origin = o.field->box_origin;
      f.outside = static_cast<float>(o.field->outside);
    }
    fields.push_back(f);
  }
  return fields;
}

Vec3 centroid(const Volume& labels, uint8_t label) {
  Vec3 sum{0, 0, 0};
  int64_t n = 0;
  const Grid& g = labels.grid();
  for (int64_t i = 0; i < g.voxel_count(); ++i)
    if (labels.value(i) == label) {
      const Vec3 p = g.index_to_world({double(i % g.size[0]), double((i / g.size[0]) % g.size[1]), double(i / (g.size[0] * g.size[1]))});
      sum = vec3::add(sum, p);
      ++n;
    }
  return vec3::scale(sum, 1.0 / double(n));
}

TEST(ScenePhantom, EverySegmentIsShownAtItsOwnLevelWithoutMaskSteps) {
  const ChestPhantom ph = make_chest_phantom(small_chest(false));
  const ScenePlan plan = plan_segmentation_scene(ph.ct, truth_segmentation(ph), {}, "objects.seg.nrrd");
  ASSERT_EQ(plan.objects.size(), 4u);
  for (const auto& o : plan.objects)
    std::printf("%s: level %.1f, %s, %s\n", o.name.c_str(), o.level, object_surface_name(o.surface),
                o.field ? (o.capped_share >= 0 ? "capped scan" : "smooth mask") : "masked");
  // The nodule (30 HU) in lung (-850 HU): half way between them.
  EXPECT_NEAR(plan.objects[1].level, 0.5 * (30 - 850), 60);
  EXPECT_EQ(plan.objects[1].surface, ObjectSurface::ScanIsoSurface);
  // The arteries (blood, 40 HU) in lung: half way too, a little higher for their partial-volume shell.
  EXPECT_NEAR(plan.objects[0].level, 0.5 * (40 - 850), 80);

  Volume labels = label_volume(plan.labels, ph.ct.grid());
  const Octree tree = Octree::build(ph.ct, &labels, fields_of(plan), 4);
  const Scene scene = parse_scene(scene_json(plan, SceneView::Background).dump(), "background.json");
  RenderOptions ro;
  ro.threads = 2;
  Renderer r(ph.ct, &labels, tree, scene, ro);
  FrameImages img;
  img.width = img.height = 160;
  std::vector<int64_t> pixels(scene.surfaces.size(), 0), steps(scene.surfaces.size(), 0);
  // From the carina, in the lumen, towards each object.
  for (uint8_t l = 1; l <= 4; ++l) {
    CameraFrame c;
    c.eye = vec3::add(ph.carina, {0, 0, 5});
    c.look_at = centroid(ph.labels, l);
    c.up = {0, 1, 0};
    c.fov_deg = 70;
    const FrameStats st = r.render(c, img);
    for (std::size_t s = 0; s < pixels.size(); ++s) pixels[s] += st.surface_pixels[s], steps[s] += st.mask_boundary_pixels[s];
  }
  for (std::size_t s = 0; s < pixels.size(); ++s) {
    std::printf("%s: %lld pixels, %lld drawn by the mask\n", scene.surfaces[s].name.c_str(),
                static_cast<long long>(pixels[s]), static_cast<long long>(steps[s]));
    EXPECT_GT(pixels[s], 20) << scene.surfaces[s].name;  // the nodule, 12 mm across, is the smallest
    EXPECT_LE(double(steps[s]), 0.02 * double(pixels[s])) << scene.surfaces[s].name;
  }
}

}  // namespace
}  // namespace ve
