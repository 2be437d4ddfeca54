// verender's measurements along the path and its slices, end to end: a flight down a stenosis tube phantom with
// --lumen, --target and --mpr, its shards, and the refusals.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "io/image_io.h"
#include "io/volume_io.h"
#include "octree/octree.h"
#include "path/camera.h"
#include "path/lumen_measure_testing.h"

namespace fs = std::filesystem;

namespace {

const std::string kTool = std::string(VE_TOOLS_DIR) + "/verender";
constexpr double kFirst = 10, kStep = 2;
constexpr int kFrames = 23;

class VerenderPath : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("verender_path_test_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    tube_ = new ve::StenosisMask({1, 1, 1});
    const ve::Volume scan = tube_->scan();
    ve::write_volume(scan, path("ct.nrrd"));
    ve::write_volume(tube_->mask, path("lumen.nrrd"));
    ve::Octree::build(scan, nullptr, {}, 4).write(path("ct.veoct"));
    std::ofstream(path("scene.json")) << R"({"surfaces": [{"name": "wall", "object": 0, "threshold": -500,
      "color": [1, 0.8, 0.7]}]})";
    std::vector<ve::CameraFrame> frames;
    for (int f = 0; f < kFrames; ++f) {
      ve::CameraFrame c;
      c.eye = tube_->on_axis(kFirst + kStep * f);
      c.look_at = tube_->on_axis(kFirst + kStep * f + 10);
      c.up = {0, -1, 0};
      frames.push_back(c);
    }
    ve::write_camera_path(path("path.json"), frames);
    // A lumen on another grid, for the refusal.
    ve::Grid other = tube_->grid;
    other.size[2] -= 1;
    ve::write_volume(ve::Volume(other, ve::ScalarType::UInt8), path("small.nrrd"));
  }
  static void TearDownTestSuite() {
    // VE_KEEP_TEST_OUTPUT=1 keeps the flight's stats, for scripts/path-profile.sh (the README's stenosis chart).
    if (!std::getenv("VE_KEEP_TEST_OUTPUT")) fs::remove_all(dir_);
    delete tube_;
  }

  static std::string path(const std::string& name) { return (dir_ / name).string(); }

  static int run(const std::string& args, std::string* err = nullptr) {
    const std::string e = path("stderr.txt");
    const std::string base = "--volume " + path("ct.nrrd") + " --octree " + path("ct.veoct") + " --scene " +
                             path("scene.json") + " --camera " + path("path.json") + " --size 48x32 --threads 1 ";
    const int status = std::system((kTool + " " + base + args + " > /dev/null 2> " + e).c_str());
    if (err) {
      std::ifstream f(e);
      std::stringstream s;
      s << f.rdbuf();
      *err = s.str();
    }
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }

  static nlohmann::json stats(const std::string& name) {
    std::ifstream f(path(name));
    return nlohmann::json::parse(f);
  }

  static inline fs::path dir_;
  static inline ve::StenosisMask* tube_ = nullptr;
};

TEST_F(VerenderPath, MeasuresTheNarrowingAndDrawsTheSlices) {
  const ve::Vec3 target = tube_->on_axis(50);
  const std::string t = std::to_string(target[0]) + "," + std::to_string(target[1]) + "," + std::to_string(target[2]);
  std::string err;
  ASSERT_EQ(run("--output " + path("f_%02d.png") + " --stats " + path("s.json") + " --lumen " + path("lumen.nrrd") +
                    " --target " + t + " --mpr " + path("m_%02d.png") + " --mpr-layout grid",
                &err),
            0)
      << err;
  const nlohmann::json s = stats("s.json");
  ASSERT_EQ(s["frames"].size(), static_cast<std::size_t>(kFrames));
  int narrowest = -1;
  double least = 1e300;
  for (int f = 0; f < kFrames; ++f) {
    const auto& fr = s["frames"][static_cast<std::size_t>(f)];
    const double along = kFirst + kStep * f;
    EXPECT_NEAR(fr["distance_along_path_mm"].get<double>(), kStep * f, 1e-6);
    EXPECT_NEAR(fr["target_distance_mm"].get<double>(), std::abs(50 - along), 1e-3);
    ASSERT_TRUE(fr["lumen"]["eye_in_lumen"].get<bool>());
    const double d = fr["lumen"]["diameter_mm"].get<double>();
    EXPECT_NEAR(d, tube_->inscribed_diameter(along), 0.5) << "frame " << f;
    const double r = tube_->tube.radius_at(along);
    EXPECT_NEAR(2 * std::sqrt(fr["lumen"]["area_mm2"].get<double>() / M_PI), 2 * r, 0.5) << "frame " << f;
    EXPECT_GE(fr["mpr_ms"].get<double>(), 0);
    if (d < least) least = d, narrowest = f;
  }
  // The throat: 0.45 of the tube's length from its start.
  EXPECT_NEAR(kFirst + kStep * narrowest, 0.45 * tube_->length, kStep / 2 + 1e-9);
  EXPECT_EQ(s["summary"]["narrowest_lumen"]["frame"].get<int>(), narrowest);
  // Over the lumen's box only: the tube's 12 mm across, its slant and a voxel's margin, not the scan's 34 voxels.
  EXPECT_EQ(s["lumen_distance_transform"]["box"][0].get<int>(), 18);
  const ve::Image mpr = ve::read_image(path("m_05.png"));
  EXPECT_EQ(mpr.width, 48 + 32);
  EXPECT_EQ(mpr.height, 64);
}

// Shards report the distance from frame 0 of the whole path, so they compose.
TEST_F(VerenderPath, ShardsAgreeOnTheDistanceAlongThePath) {
  ASSERT_EQ(run("--output " + path("a_%02d.png") + " --stats " + path("shard.json") + " --shard 1/3"), 0);
  const nlohmann::json s = stats("shard.json");
  ASSERT_EQ(s["frames"].size(), static_cast<std::size_t>((kFrames - 1 + 2) / 3));  // frames 1, 4, 7, ...
  for (const auto& fr : s["frames"])
    EXPECT_NEAR(fr["distance_along_path_mm"].get<double>(), kStep * fr["index"].get<int>(), 1e-6);
}

TEST_F(VerenderPath, RefusesBadMeasurementOptions) {
  std::string err;
  EXPECT_EQ(run("--output " + path("r_%02d.png") + " --lumen " + path("small.nrrd"), &err), 1);
  EXPECT_NE(err.find("small.nrrd"), std::string::npos) << err;
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
  EXPECT_EQ(run("--output " + path("r_%02d.png") + " --target 1,2", &err), 2);
  EXPECT_NE(err.find("--target 1,2"), std::string::npos) << err;
  EXPECT_EQ(run("--output " + path("r_%02d.png") + " --mpr " + path("one.png"), &err), 2);
  EXPECT_NE(err.find("--mpr"), std::string::npos) << err;
  EXPECT_EQ(run("--output " + path("r_%02d.png") + " --target-coordinates index", &err), 2);
  EXPECT_EQ(run("--output " + path("r_%02d.png") + " --mpr " + path("m_%02d.png") + " --mpr-width 0", &err), 2);
  // An MPR output that would replace an input.
  EXPECT_EQ(run("--output " + path("r_%02d.png") + " --frames 0-0 --mpr " + path("scene.json"), &err), 2);
  EXPECT_GT(fs::file_size(path("scene.json")), 0u);
}

}  // namespace
