// vephantom end to end: the binary writes the phantom's scan, lumen, Slicer segmentation and truth, which read back
// as the library makes them; gas phantoms write a scan alone; bad command lines exit 2.
#include <gtest/gtest.h>

#include "tool_testing.h"
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "core/chest_phantom.h"
#include "io/segmentation_io.h"
#include "io/volume_io.h"

namespace fs = std::filesystem;

namespace {

const std::string kTool = std::string(VE_TOOLS_DIR) + "/vephantom";

struct Outcome {
  int code = -1;
  std::string err;
};

class Vephantom : public ve_tool_testing::ToolTest {
 protected:
  Outcome run(const std::string& args) const {
    Outcome r;
    r.code = ToolTest::run(kTool + " " + args, &r.err);
    return r;
  }
};

bool same_voxels(const ve::Volume& a, const ve::Volume& b) {
  return a.type() == b.type() && a.grid().same_geometry(b.grid()) && a.byte_size() == b.byte_size() &&
         std::equal(a.bytes(), a.bytes() + a.byte_size(), b.bytes());
}

TEST_F(Vephantom, ChestWritesScanLumenSegmentationAndTruth) {
  const Outcome r = run("chest --output " + path("chest") + " --seed 7 --spacing 2 --contrast --storage stored");
  ASSERT_EQ(r.code, 0) << r.err;
  ve::ChestPhantomOptions o;
  o.seed = 7;
  o.spacing_mm = 2;
  o.contrast = true;
  o.storage = ve::ChestPhantomOptions::Storage::StoredWithoutRescale;
  const ve::ChestPhantom expected = ve::make_chest_phantom(o);

  const ve::Volume ct = ve::read_volume(path("chest/ct.nrrd"));
  EXPECT_TRUE(same_voxels(ct, expected.ct));
  EXPECT_EQ(ct.type(), ve::ScalarType::UInt16);
  EXPECT_TRUE(same_voxels(ve::read_volume(path("chest/airway-lumen.nrrd")), expected.airway_lumen));

  const ve::Segmentation seg = ve::read_segmentation(path("chest/objects.seg.nrrd"));
  EXPECT_EQ(seg.source_format, "slicer");
  ASSERT_EQ(seg.segments.size(), 4u);
  const std::vector<std::string> names{"lung vessels", "nodule", "aorta", "bone"};
  for (std::size_t i = 0; i < names.size(); ++i) {
    EXPECT_EQ(seg.segments[i].name, names[i]);
    EXPECT_EQ(seg.segments[i].label, i + 1);
    const ve::Volume mask = seg.mask(i);
    int64_t differ = 0;
    for (int64_t v = 0; v < mask.grid().voxel_count(); ++v)
      differ += (mask.value(v) != 0) != (expected.labels.value(v) == static_cast<double>(i + 1));
    EXPECT_EQ(differ, 0) << names[i];
  }
  EXPECT_NE(seg.segments[0].color, seg.segments[2].color);

  std::ifstream f(path("chest/truth.json"));
  const nlohmann::json truth = nlohmann::json::parse(f);
  EXPECT_EQ(truth["coordinates"], "world LPS mm");
  ASSERT_EQ(truth["branches"].size(), expected.branches.size());
  for (std::size_t i = 0; i < expected.branches.size(); ++i) {
    const auto& b = expected.branches[i];
    const auto& j = truth["branches"][i];
    EXPECT_EQ(j["id"], b.id);
    EXPECT_EQ(j["parent"], b.parent);
    EXPECT_EQ(j["generation"], b.generation);
    for (int a = 0; a < 3; ++a) {
      EXPECT_DOUBLE_EQ(j["from"][a].get<double>(), b.from[a]);
      EXPECT_DOUBLE_EQ(j["to"][a].get<double>(), b.to[a]);
    }
    EXPECT_DOUBLE_EQ(j["lumen_radius_mm"].get<double>(), b.lumen_radius_mm);
  }
  for (int a = 0; a < 3; ++a) {
    EXPECT_DOUBLE_EQ(truth["carina"][a].get<double>(), expected.carina[a]);
    EXPECT_DOUBLE_EQ(truth["nodule"]["centre"][a].get<double>(), expected.nodule_centre[a]);
  }
  EXPECT_DOUBLE_EQ(truth["nodule"]["radius_mm"].get<double>(), expected.nodule_radius_mm);
  EXPECT_EQ(truth["vessels"].size(), expected.vessels.size());
}

TEST_F(Vephantom, NoNoduleLeavesTheSegmentOut) {
  const Outcome r = run("chest --output " + path("c") + " --spacing 3 --no-nodule --generations 4 --noise 0");
  ASSERT_EQ(r.code, 0) << r.err;
  const ve::Segmentation seg = ve::read_segmentation(path("c/objects.seg.nrrd"));
  ASSERT_EQ(seg.segments.size(), 3u);
  for (const auto& s : seg.segments) EXPECT_NE(s.name, "nodule");
  std::ifstream f(path("c/truth.json"));
  const nlohmann::json truth = nlohmann::json::parse(f);
  EXPECT_TRUE(truth["nodule"].is_null());
  int deepest = 0;
  for (const auto& b : truth["branches"]) deepest = std::max(deepest, b["generation"].get<int>());
  EXPECT_EQ(deepest, 4);
}

TEST_F(Vephantom, GasPhantomsWriteAScan) {
  for (const std::string part : {"abdomen", "pelvis", "head"}) {
    const Outcome r = run(part + " --output " + path(part) + " --spacing 3 --size 200,160,200 --storage windowed");
    ASSERT_EQ(r.code, 0) << part << ": " << r.err;
    const ve::Volume ct = ve::read_volume(path(part + "/ct.nrrd"));
    EXPECT_EQ(ct.type(), ve::ScalarType::UInt8);
    ve::ChestPhantomOptions o;
    o.spacing_mm = 3;
    o.size_mm = {200, 160, 200};
    o.storage = ve::ChestPhantomOptions::Storage::DisplayWindowed;
    const ve::BodyPart bp = part == "abdomen"  ? ve::BodyPart::Abdomen
                            : part == "pelvis" ? ve::BodyPart::Pelvis
                                               : ve::BodyPart::Head;
    EXPECT_TRUE(same_voxels(ct, ve::make_gas_phantom(bp, o))) << part;
    EXPECT_FALSE(fs::exists(path(part + "/truth.json")));
  }
}

TEST_F(Vephantom, BadCommandLinesExitTwo) {
  EXPECT_EQ(run("chest --output " + path("x") + " --storage raw").code, 2);
  EXPECT_EQ(run("chest --output " + path("x") + " --size 1,2").code, 2);
  EXPECT_EQ(run("chest --output " + path("x") + " --spacing 0").code, 2);
  EXPECT_EQ(run("chest --output " + path("x") + " --noise nan").code, 2);
  EXPECT_EQ(run("head --output " + path("x") + " --generations 3").code, 2);  // no airway options for gas phantoms
  EXPECT_EQ(run("chest").code, 2);
  EXPECT_EQ(run("").code, 2);
  EXPECT_EQ(run("--help").code, 0);
  EXPECT_FALSE(fs::exists(path("x/ct.nrrd")));
}

TEST_F(Vephantom, AnOutputThatCannotBeWrittenExitsOne) {
  std::ofstream(path("file")) << "not a folder";
  const Outcome r = run("chest --output " + path("file") + " --spacing 3");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find(path("file")), std::string::npos) << r.err;
}

}  // namespace
