// The tree and the route from the command line, on the chest phantom (vephantom chest): `vesegment airway` writes the
// branches (report, labels for 3D Slicer, the tree's picture), and `vepath --airway --target-object nodule` (or --to
// a point inside it) writes the route's report and its line on stderr, the last frame looking at the nodule. Wrong
// requests get one line and their exit code.
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "io/volume_io.h"
#include "tool_testing.h"

namespace {

using json = nlohmann::json;
using ve_tool_testing::kTools;
using ve_tool_testing::slurp;

class RouteTool : public ve_tool_testing::ToolTest {
 protected:
  void SetUp() override {
    ToolTest::SetUp();
    ASSERT_EQ(run(kTools + "/vephantom chest --threads 2 --output " + path("chest")), 0);
    std::string err;
    ASSERT_EQ(run(kTools + "/vesegment airway --threads 2 --input " + path("chest/ct.nrrd") + " --output " +
                      path("airway.nrrd") + " --report " + path("airway.json") + " --branch-labels " +
                      path("branches.nrrd") + " --tree-image " + path("tree.png"),
                  &err),
              0)
        << err;
  }
  std::string vepath(const std::string& args) const {
    return kTools + "/vepath --airway " + path("airway.nrrd") + " --frames 20 --output " + path("path.json") + " " + args;
  }
};

TEST_F(RouteTool, TheAirwayReportListsItsBranchesAndTheirLabels) {
  const json report = json::parse(slurp(path("airway.json")));
  const json& branches = report["branches"];
  ASSERT_GT(branches.size(), 100u);
  EXPECT_TRUE(branches[0]["parent"].is_null());
  EXPECT_EQ(branches[0]["generation"], 0);
  int deepest = 0;
  for (const json& b : branches) {
    deepest = std::max(deepest, b["generation"].get<int>());
    EXPECT_GT(b["length_mm"].get<double>(), 0);
    EXPECT_GT(b["mean_diameter_mm"].get<double>(), 0);
    EXPECT_EQ(b["end"].size(), 3u);
  }
  EXPECT_GE(deepest, 6);
  EXPECT_TRUE(report["local_growth"]["enabled"]);
  EXPECT_GT(report["local_growth"]["voxels_added"].get<int>(), 0);
  // The labels: one value a branch, the largest the last branch's.
  const ve::Volume labels = ve::read_volume(path("branches.nrrd"));
  EXPECT_EQ(labels.type(), ve::ScalarType::UInt16);
  EXPECT_EQ(labels.value_range().second, static_cast<double>(branches.size()));
  EXPECT_TRUE(std::filesystem::file_size(path("tree.png")) > 1000);
}

TEST_F(RouteTool, ARouteToTheNoduleWritesItsReport) {
  std::string err;
  ASSERT_EQ(run(vepath("--target-object nodule --segmentation " + path("chest/objects.seg.nrrd") + " --ct " +
                       path("chest/ct.nrrd") + " --route-report " + path("route.json")),
                &err),
            0)
      << err;
  EXPECT_NE(err.find("vepath: route to nodule: "), std::string::npos) << err;
  const json r = json::parse(slurp(path("route.json")));
  const json truth = json::parse(slurp(path("chest/truth.json")));
  // The nodule's centre, within half a voxel of the segment's centroid.
  for (int k = 0; k < 3; ++k)
    EXPECT_NEAR(r["lesion_centre"][k].get<double>(), truth["nodule"]["centre"][k].get<double>(), 0.5);
  EXPECT_GE(r["branches"].size(), 3u);
  EXPECT_EQ(r["branches"][0]["generation"], 0);
  // The phantom's nodule lies 2 to 6 mm from a bronchus's outer wall (1.2 mm thick): a reach of 3 to 8 mm.
  EXPECT_GT(r["needle_reach_mm"].get<double>(), 3.0);
  EXPECT_LT(r["needle_reach_mm"].get<double>(), 8.0);
  // The camera's last frame looks at the nodule.
  const json frames = json::parse(slurp(path("path.json")))["frames"];
  const json& last = frames.back();
  double dot = 0, n1 = 0, n2 = 0;
  for (int k = 0; k < 3; ++k) {
    const double a = last["look_at"][k].get<double>() - last["eye"][k].get<double>();
    const double b = r["lesion_centre"][k].get<double>() - last["eye"][k].get<double>();
    dot += a * b, n1 += a * a, n2 += b * b;
  }
  EXPECT_GT(dot / std::sqrt(n1 * n2), 0.9999);
  // A point inside the nodule routes to the nodule too, with the same needle.
  const std::string point = std::to_string(truth["nodule"]["centre"][0].get<double>()) + "," +
                            std::to_string(truth["nodule"]["centre"][1].get<double>()) + "," +
                            std::to_string(truth["nodule"]["centre"][2].get<double>());
  ASSERT_EQ(run(vepath("--to=" + point + " --segmentation " + path("chest/objects.seg.nrrd") + " --ct " +
                       path("chest/ct.nrrd") + " --route-report " + path("route-point.json")),
                &err),
            0)
      << err;
  const json rp = json::parse(slurp(path("route-point.json")));
  EXPECT_NEAR(rp["needle_reach_mm"].get<double>(), r["needle_reach_mm"].get<double>(), 1e-9);
  for (const json& o : rp["objects_near_needle"]) EXPECT_NE(o["name"], "nodule");
}

TEST_F(RouteTool, WrongRequestsGetOneLineAndTheirExitCode) {
  std::string err;
  EXPECT_EQ(run(vepath("--target-object tumour --segmentation " + path("chest/objects.seg.nrrd")), &err), 1);
  EXPECT_NE(err.find(path("chest/objects.seg.nrrd")), std::string::npos) << err;
  EXPECT_NE(err.find("tumour"), std::string::npos) << err;
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
  EXPECT_EQ(run(vepath("--to carina --scope-mm 4"), &err), 2) << err;
  EXPECT_EQ(run(vepath("--to 1,2,3 --target-object nodule --segmentation " + path("chest/objects.seg.nrrd")), &err), 2)
      << err;
  EXPECT_FALSE(std::filesystem::exists(path("path.json")));
  // The report may not replace an input.
  EXPECT_EQ(run(vepath("--to 1,2,3 --route-report " + path("airway.nrrd")), &err), 2) << err;
}

}  // namespace
