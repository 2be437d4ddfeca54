// vesegment scene end to end (issue 38): masks made elsewhere, right and off by a voxel, drawn where the scan's own
// iso-surface lies (the rendered depth against the analytic sphere), with no mask voxel steps; TotalSegmentator's
// arteries on chest-cta each with pixels and at most 2 % mask-boundary pixels; the default scene of the demo scan and
// the refusals.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "core/vec3_ops.h"
#include "io/image_io.h"
#include "io/volume_io.h"
#include "tool_testing.h"
#include "path/camera.h"
#include "scene/scene_testing.h"

namespace fs = std::filesystem;

namespace {

const std::string kBin = std::string(VE_TOOLS_DIR);
const std::string kData = std::string(VE_TESTDATA_DIR);

class VesegmentScene : public ve_tool_testing::ToolTest {
 protected:
  // Runs a tool of build/bin; returns its exit code, with stderr in `err`.
  int run(const std::string& tool, const std::string& args, std::string* err = nullptr) const {
    return ToolTest::run(kBin + "/" + tool + " " + args, err);
  }
  static nlohmann::json json_of(const std::string& p) {
    std::ifstream f(p);
    return nlohmann::json::parse(f);
  }
  // scene, octree and a render of background.json from `camera`; returns verender's stats.
  nlohmann::json scene_and_render(const std::string& ct, const std::string& seg, const std::string& camera,
                                  const std::string& size, const std::string& extra = "") const {
    const std::string d = path("scene");
    EXPECT_EQ(run("vesegment", "scene --input " + ct + " --segmentation " + seg + " --output-dir " + d + " " + extra), 0);
    EXPECT_EQ(run("vebuild-octree", "--volume " + ct + " --labels " + d + "/scene-labels.nrrd --fields " + d +
                                        "/fields.json --macro-cell 4 --output " + d + "/scene.veoct"), 0);
    std::string err;
    EXPECT_EQ(run("verender", "--volume " + ct + " --labels " + d + "/scene-labels.nrrd --octree " + d +
                                  "/scene.veoct --scene " + d + "/background.json --camera " + camera + " --size " +
                                  size + " --threads 2 --output " + d + "/f_%04d.png --depth " + d +
                                  "/depth_%04d.exr --stats " + d + "/stats.json", &err), 0) << err;
    return json_of(d + "/stats.json");
  }
};

using ve::scene_testing::blend;
using ve::scene_testing::cube_grid;
using ve::scene_testing::mask_of;
using ve::scene_testing::sampled;

TEST_F(VesegmentScene, MasksOffByAVoxelAreDrawnWhereTheScansIsoSurfaceLies) {
  // A nodule (30 HU, radius 6 mm) in lung (-860 HU, noise 30), 1 mm voxels. Seen from 30 mm away, every pixel inside
  // its silhouette must lie on the scan's iso-surface at the level half way between the two (the partial-volume
  // ramp puts it within 0.2 mm of the true sphere), whatever the mask: right, shifted, dilated or eroded by a voxel.
  const ve::Grid g = cube_grid(40);
  const ve::Vec3 c{19.5, 20.0, 20.5};
  const double radius = 6;
  const ve::Volume ct = sampled(g, [&](const ve::Vec3& p) { return blend(radius - ve::vec3::norm(ve::vec3::sub(p, c)), 1.0, 30, -860); }, 30, 7);
  ve::write_volume(ct, path("ct.nrrd"));
  ve::CameraFrame cam;
  cam.eye = {c[0], c[1] - 30, c[2]};
  cam.look_at = c;
  cam.up = {0, 0, 1};
  cam.fov_deg = 30;
  {
    std::ofstream f(path("camera.json"));
    f << nlohmann::json{{"coordinates", "world"},
                        {"frames", {{{"eye", cam.eye}, {"look_at", cam.look_at}, {"up", cam.up}, {"fov_deg", 30}}}}}.dump();
  }
  constexpr int kSize = 96;
  const ve::PixelCamera pc = ve::make_pixel_camera(cam, kSize, kSize);
  for (const auto& [shift, grow] : std::vector<std::pair<int, int>>{{0, 0}, {1, 0}, {0, 1}, {0, -1}}) {
    SCOPED_TRACE("shift " + std::to_string(shift) + ", grow " + std::to_string(grow));
    const auto mask = mask_of(g, [&](const ve::Vec3& p) { return ve::vec3::norm(ve::vec3::sub(p, c)) <= radius; }, 1, shift, grow);
    ve::Volume m(g, ve::ScalarType::UInt8);
    for (std::size_t i = 0; i < mask.size(); ++i) m.set_value(static_cast<int64_t>(i), mask[i]);
    ve::write_volume(m, path("mask.nrrd"));
    const nlohmann::json stats = scene_and_render(path("ct.nrrd"), path("mask.nrrd"), path("camera.json"),
                                                  std::to_string(kSize) + "x" + std::to_string(kSize));
    const auto& surface = stats["summary"]["surfaces"][0];
    EXPECT_GT(surface["pixels"].get<int64_t>(), 1000);
    EXPECT_LE(surface["mask_boundary_fraction"].get<double>(), 0.02);
    const ve::Image depth = ve::read_image(path("scene/depth_0000.exr"));
    int checked = 0;
    double worst = 0;
    for (int y = 0; y < kSize; ++y)
      for (int x = 0; x < kSize; ++x) {
        const ve::Vec3 d = pc.direction(x, y);
        const ve::Vec3 oc = ve::vec3::sub(cam.eye, c);
        const double b = ve::vec3::dot(oc, d), miss2 = ve::vec3::dot(oc, oc) - b * b;
        if (miss2 > (radius - 1) * (radius - 1)) continue;  // the rim, where sampling rounds the sphere
        const double want = -b - std::sqrt(radius * radius - miss2);
        const float got = depth.pixels[static_cast<std::size_t>(y * kSize + x)];
        ASSERT_TRUE(std::isfinite(got)) << x << ", " << y;
        worst = std::max(worst, std::abs(got - want));
        ++checked;
      }
    EXPECT_GT(checked, 500);
    // Noise of 30 HU over a 890 HU step a voxel wide moves the iso-surface by up to about 0.1 voxel; a mask's step
    // would put it a whole voxel off.
    EXPECT_LT(worst, 0.35) << "the surface is the mask's, not the scan's";
  }
}

TEST_F(VesegmentScene, TotalSegmentatorsArteriesOnChestCtaShowWithoutMaskSteps) {
  // TotalSegmentator's own output folder layout: one <structure>.nii.gz a class.
  fs::create_directories(path("ts"));
  for (const char* name : {"aorta", "brachiocephalic_trunk", "common_carotid_artery_left", "subclavian_artery_left"})
    fs::copy_file(kData + "/chest-cta/ref-" + name + ".nii.gz", path("ts") + "/" + name + ".nii.gz");
  const std::string ct = kData + "/chest-cta/ct.nii.gz";
  ASSERT_EQ(run("vesegment", "airway --input " + ct + " --output " + path("airway.nrrd")), 0);
  ASSERT_EQ(run("vepath", "--airway " + path("airway.nrrd") + " --to left --frames 12 --output " + path("path.json")), 0);
  const nlohmann::json stats = scene_and_render(ct, path("ts"), path("path.json"), "192x192");
  const nlohmann::json report = json_of(path("scene/scene-report.json"));
  ASSERT_EQ(report["objects"].size(), 4u);
  for (const auto& o : report["objects"]) {
    EXPECT_EQ(o["surface"], "scan iso-surface") << o.dump();
    // Contrast-filled: the level lies well above the surroundings (fat, lung) and below the blood (about 450 HU).
    EXPECT_GT(o["level"].get<double>(), 100);
    EXPECT_LT(o["level"].get<double>(), 350);
  }
  for (const auto& s : stats["summary"]["surfaces"]) {
    if (s["name"] != "aorta") continue;  // the arch's branches lie above the airway path's view
    EXPECT_GT(s["pixels"].get<int64_t>(), 1000) << s.dump();
    EXPECT_LE(s["mask_boundary_fraction"].get<double>(), 0.02) << s.dump();
  }
}

TEST_F(VesegmentScene, TheDemoScansDefaultSceneIsItsContrastBloodPool) {
  const std::string ct = kData + "/chest-cta/ct.nii.gz";
  ASSERT_EQ(run("vesegment", "scene --input " + ct + " --output-dir " + path("s")), 0);
  const nlohmann::json r = json_of(path("s/scene-report.json"));
  EXPECT_EQ(r["kind"], "contrast");
  ASSERT_EQ(r["objects"].size(), 1u);
  EXPECT_EQ(r["objects"][0]["name"], "contrast blood pool");
  // Grown to 150 HU; the two bones (90th percentiles 613 and 691 HU over medians of 290 and 306) left out.
  EXPECT_EQ(r["objects"][0]["level"], 150.0);
  int bones = 0;
  for (const auto& v : r["found"]["contrast_growing"]["objects"]) bones += v["verdict"] == "bone (left out)";
  EXPECT_EQ(bones, 2);
  const nlohmann::json both = json_of(path("s/both.json"));
  EXPECT_TRUE(both.contains("wall_opening"));
  EXPECT_TRUE(fs::exists(path("s/scene-labels.nrrd")));
}

TEST_F(VesegmentScene, RefusalsNameTheFileOrTheOption) {
  const std::string ct = kData + "/chest-cta/ct.nii.gz";
  std::string err;
  EXPECT_EQ(run("vesegment", "scene --input " + ct + " --output-dir " + path("s") + " --target-object tumour", &err), 2);
  EXPECT_NE(err.find("contrast blood pool"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(path("s/both.json"))) << "nothing is written when a run fails";
  EXPECT_EQ(run("vesegment", "scene --input " + path("missing.nii.gz") + " --output-dir " + path("s"), &err), 1);
  EXPECT_NE(err.find("missing.nii.gz"), std::string::npos) << err;
  // A segmentation on another grid than the scan's.
  ve::Volume small(cube_grid(8), ve::ScalarType::UInt8);
  small.set_value(0, 1);
  ve::write_volume(small, path("small.nrrd"));
  EXPECT_EQ(run("vesegment", "scene --input " + ct + " --segmentation " + path("small.nrrd") + " --output-dir " + path("s"), &err), 1);
  EXPECT_NE(err.find("small.nrrd"), std::string::npos) << err;
}

}  // namespace
