// verender's wall coverage end to end on an analytic tube: the outputs of a run, shards merged by `verender
// merge-coverage` into the single run's file byte for byte, and the refusals with their exit codes.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "core/phantom.h"
#include "io/volume_io.h"
#include "path/camera.h"

namespace fs = std::filesystem;

namespace {

const std::string kBin = std::string(VE_TOOLS_DIR);

std::string slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

class VerenderCoverage : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("verender_coverage_test_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    ve::Grid g;
    g.size = {33, 33, 90};
    const ve::Volume scan =
        ve::sample_phantom(ve::airway_phantom({{{16, 16, -10}, {16, 16, 100}}}, 7.0, 3.0, 2.0), g, ve::ScalarType::Int16);
    ve::Volume lumen(g, ve::ScalarType::UInt8);
    for (int64_t v = 0; v < g.voxel_count(); ++v) lumen.set_value(v, scan.value(v) < -900 ? 1 : 0);
    ve::write_volume(scan, path("ct.nrrd"));
    ve::write_volume(lumen, path("lumen.nrrd"));
    ve::Grid other = g;
    other.size = {33, 33, 80};
    ve::write_volume(ve::Volume(other, ve::ScalarType::UInt8), path("other.nrrd"));
    std::ofstream(path("scene.json")) << R"({"surfaces": [{"name": "wall", "object": 0, "threshold": -500}]})";
    std::vector<ve::CameraFrame> frames;
    for (int i = 0; i < 12; ++i) {
      ve::CameraFrame c;
      c.eye = {16, 16, 10.0 + 5 * i};
      c.look_at = {16, 16, 20.0 + 5 * i};
      c.up = {0, 1, 0};
      c.fov_deg = 80;
      frames.push_back(c);
    }
    ve::write_camera_path(path("path.json"), frames);
    ASSERT_EQ(run("vebuild-octree --volume " + path("ct.nrrd") + " --output " + path("ct.veoct")), 0) << err_;
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  int run(const std::string& args) {
    const std::string err = path("stderr.txt");
    const int status = std::system((kBin + "/" + args + " > /dev/null 2> " + err).c_str());
    err_ = slurp(err);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  std::string render(const std::string& extra) const {
    return "verender --volume " + path("ct.nrrd") + " --octree " + path("ct.veoct") + " --scene " + path("scene.json") +
           " --camera " + path("path.json") + " --size 96x96 --output " + path("frame_%04d.png") + " " + extra;
  }

  fs::path dir_;
  std::string err_;
};

TEST_F(VerenderCoverage, OutputsAndShardsMergedAsTheSingleRun) {
  ASSERT_EQ(run(render("--lumen " + path("lumen.nrrd") + " --coverage " + path("all.json") + " --unseen " +
                       path("unseen.nrrd") + " --coverage-chart " + path("chart.png") + " --stats " + path("stats.json"))),
            0)
      << err_;
  const auto all = nlohmann::json::parse(slurp(path("all.json")));
  // The share of the wall seen, from the geometry: the wall is the tube's lumen surface, radius 7 mm, over the grid's
  // 89 mm. The eyes, 5 mm apart on the axis from z = 10 to 65, look along it with 40 degrees each side of the view
  // in x and in y; each sees the wall from where it enters the view, r max(|cos phi|, |sin phi|) / tan 40 ahead at
  // azimuth phi, to where the ray meets it 75 degrees off face-on (r tan 75 = 26 mm ahead, under the 50 mm limit), so
  // that the eyes' views overlap and only the wall behind the first one's view is missed: the first 10 mm and, on
  // average over phi, r (2 sqrt 2 / pi) / tan 40 = 7.5 mm more, 80.3 % seen (80.5 % measured on 2026-12-24). The
  // cells are 1 mm: the two ends of the seen wall each move by up to a cell, 1.1 % of the wall.
  const double r = 7, tan40 = std::tan(40 * M_PI / 180);
  const double predicted = 100 * (1 - (10 + r * 2 * std::sqrt(2.0) / M_PI / tan40) / 89);
  const double seen = all["coverage_percent"].get<double>();
  std::printf("wall seen %.2f %%, %.2f %% predicted\n", seen, predicted);
  EXPECT_NEAR(seen, predicted, 2.2);
  EXPECT_EQ(all["frames"].size(), 12u);
  const auto stats = nlohmann::json::parse(slurp(path("stats.json")));
  // Each frame's own share: no frame sees more than all frames together, and some frame sees something.
  double most = 0;
  for (const auto& fr : stats["frames"]) {
    const double p = fr["coverage"]["frame_seen_percent"].get<double>();
    EXPECT_LE(p, all["coverage_percent"].get<double>() + 1e-9);
    most = std::max(most, p);
  }
  EXPECT_GT(most, 0);
  EXPECT_TRUE(fs::file_size(path("chart.png")) > 0);
  const ve::Volume unseen = ve::read_volume(path("unseen.nrrd"));
  EXPECT_GT(unseen.value_range().second, 0);

  for (int s = 0; s < 3; ++s)
    ASSERT_EQ(run(render("--shard " + std::to_string(s) + "/3 --lumen " + path("lumen.nrrd") + " --coverage " +
                         path("shard" + std::to_string(s) + ".json"))),
              0)
        << err_;
  ASSERT_EQ(run("verender merge-coverage --output " + path("merged.json") + " " + path("shard0.json") + " " +
                path("shard1.json") + " " + path("shard2.json")),
            0)
      << err_;
  EXPECT_EQ(slurp(path("merged.json")), slurp(path("all.json")));
}

TEST_F(VerenderCoverage, Refusals) {
  EXPECT_EQ(run(render("--coverage " + path("c.json"))), 2) << err_;  // no --lumen
  EXPECT_EQ(run(render("--unseen " + path("u.nrrd"))), 2) << err_;    // no --coverage
  EXPECT_EQ(run(render("--lumen " + path("other.nrrd") + " --coverage " + path("c.json"))), 1) << err_;
  EXPECT_NE(err_.find("other.nrrd"), std::string::npos) << err_;
  EXPECT_EQ(run(render("--lumen " + path("lumen.nrrd") + " --coverage " + path("lumen.nrrd"))), 2) << err_;
  ASSERT_EQ(run(render("--shard 0/2 --lumen " + path("lumen.nrrd") + " --coverage " + path("s0.json"))), 0) << err_;
  EXPECT_EQ(run("verender merge-coverage --output " + path("m.json") + " " + path("s0.json") + " " + path("s0.json")), 1);
  EXPECT_NE(err_.find("also in an earlier shard"), std::string::npos) << err_;
  EXPECT_EQ(run("verender merge-coverage --output " + path("m.json") + " " + path("path.json")), 1);
  EXPECT_NE(err_.find("path.json"), std::string::npos) << err_;
  EXPECT_EQ(run("verender merge-coverage --output " + path("s0.json") + " " + path("s0.json")), 2);
  EXPECT_EQ(run("verender merge-coverage " + path("s0.json")), 2);  // no --output
}

}  // namespace
