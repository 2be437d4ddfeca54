// vesegment end to end: the binary on real data (chest-cta) and phantoms, its reports and its refusals.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "io/segmentation_io.h"
#include "io/segmentation_testing.h"
#include "render/scene.h"
#include "segment/segmentation_report.h"
#include "io/volume_io.h"

namespace fs = std::filesystem;

namespace {

const std::string kTool = std::string(VE_TOOLS_DIR) + "/vesegment";
const std::string kCt = std::string(VE_TESTDATA_DIR) + "/chest-cta/ct.nii.gz";
const std::string kAorta = std::string(VE_TESTDATA_DIR) + "/chest-cta/ref-aorta.nii.gz";
const std::string kAortaMarkers = std::string(VE_TESTDATA_DIR) + "/chest-cta/aorta-markers.json";
// Placed by hand from the scan alone, with no reference mask in view (how: the file's description).
const std::string kAortaMarkersHand = std::string(VE_TESTDATA_DIR) + "/chest-cta/aorta-markers-hand.json";

struct Outcome {
  int code = -1;
  std::string err, out;
};

class Vesegment : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("vesegment_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string path(const std::string& name) const { return (dir_ / name).string(); }

  Outcome run(const std::string& args) const {
    const std::string err = path("stderr.txt"), out = path("stdout.txt");
    const int status = std::system((kTool + " " + args + " > " + out + " 2> " + err).c_str());
    Outcome r;
    r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    r.err = slurp(err);
    r.out = slurp(out);
    return r;
  }

  static std::string slurp(const std::string& p) {
    std::ifstream f(p);
    std::stringstream s;
    s << f.rdbuf();
    return s.str();
  }

  void write(const std::string& name, const std::string& text) const { std::ofstream(path(name)) << text; }

  fs::path dir_;
};

double dice_of(const ve::Volume& labels, uint32_t label, const ve::Volume& ref) {
  return ve::dice(labels, label, ref, 1);
}

// A regression test, not agreement with an independent reference: aorta-markers.json was derived from ref-aorta
// itself (its description says how), so a high Dice against ref-aorta is circular and says only that the markers
// still give back the mask they came from. Agreement with the reference is the hand-placed markers' test below.
// Measured on 2026-12-24: Dice 0.890, 82325 voxels (277.8 ml, against ref-aorta's 72810).
TEST_F(Vesegment, RegressionMarkersDerivedFromRefAortaStillGiveItBack) {
  const Outcome r = run("markers --input " + kCt + " --markers " + kAortaMarkers + " --keep 1 --output " +
                    path("aorta.nrrd") + " --report " + path("aorta.json"));
  ASSERT_EQ(r.code, 0) << r.err;
  const ve::Volume labels = ve::read_volume(path("aorta.nrrd"));
  EXPECT_EQ(labels.type(), ve::ScalarType::UInt8);
  const double d = dice_of(labels, 1, ve::read_volume(kAorta));
  std::printf("aorta Dice against ref-aorta (markers derived from it): %.4f\n", d);
  EXPECT_GE(d, 0.88);  // 0.890 measured: a drop of a hundredth is a change in the watershed, not noise
  int64_t voxels = 0;
  for (int64_t i = 0; i < labels.grid().voxel_count(); ++i) voxels += labels.value(i) == 1;
  const auto rep = nlohmann::json::parse(slurp(path("aorta.json")));
  ASSERT_EQ(rep["objects"].size(), 1u);  // --keep 1
  EXPECT_EQ(rep["objects"][0]["label"], 1);
  // The report's volume is the label's voxels at 1.5 mm on a side, 3.375 mm3 each, and within 3 % of the 277.8 ml
  // measured: for a tube 25 to 30 mm across, as the aorta is, one voxel more or less all round is 20 to 25 %.
  const double ml = rep["objects"][0]["volume_ml"].get<double>();
  EXPECT_NEAR(ml, static_cast<double>(voxels) * 3.375 / 1000, 1e-6);
  EXPECT_NEAR(ml, 277.8, 0.03 * 277.8);
  EXPECT_TRUE(rep["objects"][0]["bounding_box"].contains("world_min"));
  EXPECT_GT(rep["resources"]["peak_memory_mib"].get<double>(), 0.0);
  EXPECT_TRUE(rep["resources"].contains("wall_seconds"));
}

// Issue #3: markers a user places by looking at the scan only (aorta-markers.json is derived from ref-aorta itself,
// which flatters it). ITK's MorphologicalWatershedFromMarkers reaches 0.83 here with 50 hand-placed markers.
TEST_F(Vesegment, AortaFromHandPlacedMarkersMatchesTheReference) {
  const Outcome r = run("markers --input " + kCt + " --markers " + kAortaMarkersHand + " --keep 1 --output " +
                        path("aorta.nrrd") + " --report " + path("aorta.json"));
  ASSERT_EQ(r.code, 0) << r.err;
  const double d = dice_of(ve::read_volume(path("aorta.nrrd")), 1, ve::read_volume(kAorta));
  std::printf("aorta Dice against ref-aorta, hand-placed markers: %.4f\n", d);
  EXPECT_GE(d, 0.85);
  const auto rep = nlohmann::json::parse(slurp(path("aorta.json")));
  EXPECT_EQ(rep["marker_count"], 120);
  EXPECT_EQ(rep["marker_conflict_voxels"], 0);
  ASSERT_EQ(rep["objects"].size(), 1u);  // --keep 1
  EXPECT_EQ(rep["objects"][0]["label"], 1);
}

// A sparse marker set of the kind ITK's MorphologicalWatershedFromMarkers is used with (15 aorta points, 35
// competitors; aorta-markers-sparse.json), beside the 120 hand-placed points: both pass 0.85 against ref-aorta, and
// so do both with the boundary moved onto the 150 HU iso-contour the aorta is rendered at (which grows the mask past
// TotalSegmentator's, so its Dice falls a little while its surface becomes the scan's).
TEST_F(Vesegment, SparseAndHandPlacedMarkersWithAndWithoutRefinementPassTheReference) {
  const std::string sparse = std::string(VE_TESTDATA_DIR) + "/chest-cta/aorta-markers-sparse.json";
  const ve::Volume ref = ve::read_volume(kAorta);
  for (const std::string& markers : {sparse, kAortaMarkersHand})
    for (const std::string refine : {"", " --refine-threshold 150"}) {
      const Outcome r = run("markers --input " + kCt + " --markers " + markers + " --keep 1" + refine + " --output " +
                            path("aorta.nrrd") + " --report " + path("aorta.json"));
      ASSERT_EQ(r.code, 0) << r.err;
      const ve::Volume labels = ve::read_volume(path("aorta.nrrd"));
      const double d = dice_of(labels, 1, ref);
      std::printf("aorta Dice, %s%s: %.4f\n", fs::path(markers).filename().c_str(), refine.c_str(), d);
      EXPECT_GE(d, 0.85) << markers << refine;
      if (refine.empty()) continue;
      const auto rep = nlohmann::json::parse(slurp(path("aorta.json")));
      EXPECT_GT(rep["refinement"]["gained"][1].get<int64_t>(), 0);
    }
}

// A tumour of radius 8 mm and 60 HU with noise, inserted in the right lung touching the chest wall (muscle of
// 50-60 HU): markers (tumour, lung around it, a competitor in the chest wall) recover it; grow from a seed in it
// leaks into the chest wall and on through the body.
TEST_F(Vesegment, SyntheticTumourIsRecoveredByMarkersWhileGrowLeaks) {
  Outcome r = run("synth --input " + kCt + " --sphere 16,84,42 --radius-mm 8 --hu 60 --sphere-noise-hu 15 --seed 3 "
              "--output " + path("ct.nrrd") + " --truth " + path("truth.nrrd"));
  ASSERT_EQ(r.code, 0) << r.err;
  // Lung markers 14 mm out from the centre in the directions that stay in lung; competitors in the wall beside the
  // contact (four, so that the stability study can move them by 2 voxels without losing the wall).
  write("tumour.json", R"({"coordinates": "index", "markers": [
    {"label": 1, "point": [16, 84, 42], "radius_mm": 2},
    {"label": 2, "point": [11, 79, 47], "radius_mm": 1.5}, {"label": 2, "point": [7, 84, 42], "radius_mm": 1.5},
    {"label": 2, "point": [9, 84, 49], "radius_mm": 1.5}, {"label": 2, "point": [11, 89, 37], "radius_mm": 1.5},
    {"label": 2, "point": [9, 91, 42], "radius_mm": 1.5}, {"label": 2, "point": [11, 89, 47], "radius_mm": 1.5},
    {"label": 2, "point": [16, 77, 49], "radius_mm": 1.5}, {"label": 2, "point": [16, 84, 51], "radius_mm": 1.5},
    {"label": 2, "point": [16, 91, 35], "radius_mm": 1.5}, {"label": 2, "point": [16, 93, 42], "radius_mm": 1.5},
    {"label": 2, "point": [16, 91, 49], "radius_mm": 1.5}, {"label": 2, "point": [21, 79, 37], "radius_mm": 1.5},
    {"label": 2, "point": [23, 77, 42], "radius_mm": 1.5}, {"label": 2, "point": [21, 79, 47], "radius_mm": 1.5},
    {"label": 2, "point": [23, 84, 35], "radius_mm": 1.5}, {"label": 2, "point": [23, 84, 49], "radius_mm": 1.5},
    {"label": 2, "point": [21, 89, 37], "radius_mm": 1.5}, {"label": 2, "point": [21, 89, 47], "radius_mm": 1.5},
    {"label": 3, "point": [12, 79, 37], "radius_mm": 1.5},
    {"label": 3, "point": [13, 82, 34], "radius_mm": 1.5}, {"label": 3, "point": [9, 80, 38], "radius_mm": 1.5},
    {"label": 3, "point": [16, 78, 36], "radius_mm": 1.5}]})");
  r = run("markers --input " + path("ct.nrrd") + " --markers " + path("tumour.json") + " --keep 1 --output " +
          path("tumour.nrrd"));
  ASSERT_EQ(r.code, 0) << r.err;
  const ve::Volume truth = ve::read_volume(path("truth.nrrd"));
  const double d_markers = dice_of(ve::read_volume(path("tumour.nrrd")), 1, truth);
  std::printf("tumour Dice, markers: %.4f\n", d_markers);
  EXPECT_GE(d_markers, 0.90);

  write("seed.json", R"({"coordinates": "index", "seeds": [{"point": [16, 84, 42]}]})");
  r = run("grow --input " + path("ct.nrrd") + " --seeds " + path("seed.json") +
          " --start 30 --stop 0 --step 10 --output " + path("grown.nrrd") + " --report " + path("grown.json"));
  ASSERT_EQ(r.code, 0) << r.err;
  const double d_grow = dice_of(ve::read_volume(path("grown.nrrd")), 1, truth);
  std::printf("tumour Dice, grow: %.4f\n", d_grow);
  EXPECT_LT(d_grow, 0.2);
  const auto rep = nlohmann::json::parse(slurp(path("grown.json")));
  int64_t truth_voxels = 0;
  for (int64_t i = 0; i < truth.grid().voxel_count(); ++i) truth_voxels += truth.value(i) != 0;
  EXPECT_GT(rep["objects"][0]["voxels"].get<int64_t>(), 20 * truth_voxels);  // it leaked
}

// A phantom through the command line: three bright objects, the two biggest kept, growing until they meet.
TEST_F(Vesegment, GrowKeepsTheBiggestAndReportsWhomTheyMet) {
  ve::Grid g;
  g.size = {30, 12, 12};
  g.spacing = {1.5, 1.5, 2.0};
  ve::Volume v(g, ve::ScalarType::Int16);
  for (int64_t k = 1; k < 11; ++k)
    for (int64_t j = 1; j < 11; ++j) {
      for (int64_t i = 2; i < 14; ++i) v.set_value(g.linear_index(i, j, k), 500 - 50 * std::abs(i - 7));
      for (int64_t i = 14; i < 26; ++i) v.set_value(g.linear_index(i, j, k), 400 - 33 * std::abs(i - 20));
    }
  v.set_value(g.linear_index(28, 5, 5), 900);  // a one-voxel object, the smallest: deleted
  ve::write_volume(v, path("phantom.nrrd"));
  const Outcome r = run("grow --input " + path("phantom.nrrd") + " --start 350 --stop 100 --step 10 --objects 2 --output " +
                    path("labels.nii.gz") + " --report " + path("report.json"));
  ASSERT_EQ(r.code, 0) << r.err;
  const ve::Volume labels = ve::read_volume(path("labels.nii.gz"));
  EXPECT_TRUE(labels.grid().same_geometry(g));
  EXPECT_EQ(labels.value(g.linear_index(28, 5, 5)), 0);
  const auto rep = nlohmann::json::parse(slurp(path("report.json")));
  EXPECT_EQ(rep["components_at_start"], 3);
  ASSERT_EQ(rep["objects"].size(), 2u);
  for (const auto& o : rep["objects"]) {
    EXPECT_EQ(o["voxels"], 1200);
    EXPECT_EQ(o["stopped_by"], "contact");
    EXPECT_EQ(o["stopped_at_threshold"], 200.0);
    ASSERT_EQ(o["met"].size(), 1u);
    EXPECT_NEAR(o["volume_ml"].get<double>(), 1200 * 4.5e-3, 1e-9);
  }
}

// The paper's plain watershed on real data gives many basins, none of them the aorta.
TEST_F(Vesegment, PlainWatershedOverSegmentsButNeverGivesTheAortaAsOneBasin) {
  const Outcome r = run("watershed --input " + kCt + " --sigma-mm 1.5 --level 0.05 --output " + path("ws.nrrd") +
                    " --report " + path("ws.json"));
  ASSERT_EQ(r.code, 0) << r.err;
  const auto rep = nlohmann::json::parse(slurp(path("ws.json")));
  EXPECT_GT(rep["regional_minima"].get<int64_t>(), rep["basins"].get<int64_t>());
  EXPECT_LT(rep["basins"].get<int64_t>(), 5000);
  const ve::Volume ws = ve::read_volume(path("ws.nrrd")), ref = ve::read_volume(kAorta);
  std::vector<int64_t> overlap(70000, 0), size(70000, 0);
  int64_t ref_n = 0;
  for (int64_t i = 0; i < ws.grid().voxel_count(); ++i) {
    const auto b = static_cast<std::size_t>(ws.value(i));
    ++size[b];
    if (ref.value(i) != 0) {
      ++overlap[b];
      ++ref_n;
    }
  }
  double best = 0;
  for (std::size_t b = 1; b < size.size(); ++b)
    if (size[b]) best = std::max(best, 2.0 * overlap[b] / static_cast<double>(size[b] + ref_n));
  std::printf("best single basin against the aorta: Dice %.3f\n", best);
  EXPECT_LT(best, 0.85);
}

TEST_F(Vesegment, MergeWritesLabelsAndNames) {
  ve::Grid g;
  g.size = {6, 5, 4};
  ve::Volume a(g, ve::ScalarType::UInt8), b(g, ve::ScalarType::UInt16);
  a.set_value(3, 1);
  b.set_value(3, 9);
  b.set_value(7, 9);
  ve::write_volume(a, path("a.nrrd"));
  ve::write_volume(b, path("b.nrrd"));
  Outcome r = run("merge " + path("a.nrrd") + ":1 " + path("b.nrrd") + ":9 --names aorta,tumour --output " +
              path("scene-labels.nrrd"));
  ASSERT_EQ(r.code, 0) << r.err;
  const ve::Volume s = ve::read_volume(path("scene-labels.nrrd"));
  EXPECT_EQ(s.value(3), 1);
  EXPECT_EQ(s.value(7), 2);
  const auto names = nlohmann::json::parse(slurp(path("scene-labels.json")));
  EXPECT_EQ(names["labels"][1]["name"], "tumour");
  // A label that is not there: exit 1, the file named, nothing written.
  r = run("merge " + path("a.nrrd") + ":4 --output " + path("other.nrrd"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find(path("a.nrrd")), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(path("other.nrrd")));
  EXPECT_FALSE(fs::exists(path("other.json")));
}

// TotalSegmentator's masks of the chest CT as its output folder: imported, each mask's voxels exactly, under its name
// and in its colour, in the label volume, the names file, the .seg.nrrd Slicer opens and the scene.
TEST_F(Vesegment, ImportTotalSegmentatorFolderGivesTheMasksWithNamesAndColours) {
  const std::vector<std::string> structures = {"aorta", "brachiocephalic_trunk", "common_carotid_artery_left",
                                               "subclavian_artery_left"};
  fs::create_directories(path("ts"));
  for (const auto& s : structures)
    fs::copy_file(std::string(VE_TESTDATA_DIR) + "/chest-cta/ref-" + s + ".nii.gz", path("ts/" + s + ".nii.gz"));
  write("ts/statistics.json", "{}");
  Outcome r = run("import --input " + path("ts") + " --reference " + kCt + " --output " + path("labels.seg.nrrd") +
                  " --scene-json " + path("scene.json") + " --report " + path("report.json"));
  ASSERT_EQ(r.code, 0) << r.err;
  const ve::Segmentation seg = ve::read_segmentation(path("labels.seg.nrrd"));
  const auto names = nlohmann::json::parse(slurp(path("labels.json")));
  const ve::Scene scene = ve::read_scene(path("scene.json"));
  ASSERT_EQ(seg.segments.size(), 4u);
  ASSERT_EQ(names["labels"].size(), 4u);
  ASSERT_EQ(scene.surfaces.size(), 4u);
  const ve::Volume ct = ve::read_volume(kCt);
  EXPECT_TRUE(seg.grid().same_geometry(ct.grid(), 1e-9));
  for (std::size_t s = 0; s < 4; ++s) {
    SCOPED_TRACE(structures[s]);
    const ve::Volume mask =
        ve::read_volume(std::string(VE_TESTDATA_DIR) + "/chest-cta/ref-" + structures[s] + ".nii.gz");
    ve::testing::expect_same_mask(seg.mask(s), mask);
    EXPECT_EQ(seg.segments[s].name, structures[s]);
    EXPECT_EQ(names["labels"][s]["name"], structures[s]);
    EXPECT_EQ(names["labels"][s]["label"], s + 1);
    EXPECT_EQ(names["labels"][s]["voxels"], ve::testing::count_of(mask));
    EXPECT_EQ(scene.surfaces[s].name, structures[s]);
    EXPECT_EQ(scene.surfaces[s].object, s + 1);
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(scene.surfaces[s].color[c], seg.segments[s].color[c], 1e-6);
      EXPECT_NEAR(names["labels"][s]["color"][c].get<double>(), seg.segments[s].color[c], 1e-6);
    }
  }
  EXPECT_NEAR(scene.surfaces[0].color[0], 224 / 255.0, 1e-6);  // Slicer's aorta red
  const auto rep = nlohmann::json::parse(slurp(path("report.json")));
  EXPECT_EQ(rep["format"], "totalsegmentator-folder");

  // --structures picks and orders; a plain label volume, readable by the octree builder, with the same names file.
  r = run("import --input " + path("ts") + " --structures subclavian_artery_left,aorta --reference " + kCt +
          " --output " + path("two.nrrd"));
  ASSERT_EQ(r.code, 0) << r.err;
  const ve::Volume two = ve::read_volume(path("two.nrrd"));
  ve::testing::expect_same_mask(ve::testing::mask_of(two, 2),
                                ve::read_volume(std::string(VE_TESTDATA_DIR) + "/chest-cta/ref-aorta.nii.gz"));
  EXPECT_EQ(nlohmann::json::parse(slurp(path("two.json")))["labels"][0]["name"], "subclavian_artery_left");

  // Refusals: another grid, a structure the folder lacks, more segments than a scene holds.
  r = run("import --input " + path("ts") + " --reference " + std::string(VE_TESTDATA_DIR) + "/head-ct/ct.nrrd" +
          " --output " + path("o.nrrd"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("lies on another grid"), std::string::npos) << r.err;
  r = run("import --input " + path("ts") + " --structures liver --reference " + kCt + " --output " + path("o.nrrd"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("has no liver.nii.gz"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(path("o.nrrd")));
  EXPECT_FALSE(fs::exists(path("o.json")));
}

// A layered .seg.nrrd with overlapping segments, and TotalSegmentator's multilabel file, on the chest CT's grid.
TEST_F(Vesegment, ImportLayeredSlicerFileAndMultilabelFile) {
  const ve::Volume aorta = ve::read_volume(kAorta);
  const ve::Grid& g = aorta.grid();
  ve::Segmentation seg;
  seg.layers = {aorta.converted(ve::ScalarType::UInt8), ve::Volume(g, ve::ScalarType::UInt8)};
  int64_t shared = 0, ball = 0;
  for (int64_t k = 0; k < g.size[2]; ++k)
    for (int64_t j = 0; j < g.size[1]; ++j)
      for (int64_t i = 0; i < g.size[0]; ++i)
        if (std::hypot(i - 60.0, j - 60.0, k - 100.0) < 12) {
          seg.layers[1].set_value(g.linear_index(i, j, k), 1);
          ++ball;
          shared += aorta.value(i, j, k) != 0;
        }
  ASSERT_GT(shared, 0);
  seg.segments = {ve::testing::make_segment("Segment_1", "aorta", 1, 0, {0.9f, 0.2f, 0.1f}),
                  ve::testing::make_segment("Segment_2", "tumour", 1, 1, {0.2f, 0.9f, 0.3f})};
  ve::write_slicer_segmentation(seg, path("in.seg.nrrd"));
  Outcome r = run("import --input " + path("in.seg.nrrd") + " --reference " + kCt + " --output " + path("flat.nrrd") +
                  " --scene-json " + path("scene.json"));
  ASSERT_EQ(r.code, 0) << r.err;
  // The tumour, listed second, keeps what it does not share; the file's colours reach the scene.
  EXPECT_NE(r.err.find("'tumour' overlaps earlier ones and keeps " + std::to_string(ball - shared)), std::string::npos)
      << r.err;
  const auto names = nlohmann::json::parse(slurp(path("flat.json")));
  EXPECT_EQ(names["labels"][1]["overlapped_by_earlier"], shared);
  EXPECT_EQ(names["labels"][1]["source_layer"], 1);
  EXPECT_NEAR(ve::read_scene(path("scene.json")).surfaces[1].color[1], 0.9, 1e-6);
  // With the tumour first it keeps all its voxels.
  r = run("import --input " + path("in.seg.nrrd") + " --structures tumour,aorta --reference " + kCt + " --output " +
          path("flat2.nrrd"));
  ASSERT_EQ(r.code, 0) << r.err;
  ve::testing::expect_same_mask(ve::testing::mask_of(ve::read_volume(path("flat2.nrrd")), 1), seg.mask(1));

  // TotalSegmentator's --ml file: the aorta as label 52 with its name in the header extension.
  ve::Volume ml = aorta.converted(ve::ScalarType::UInt8);
  for (int64_t i = 0; i < g.voxel_count(); ++i) ml.set_value(i, ml.value(i) != 0 ? 52 : 0);
  ve::write_volume(ml, path("plain.nii"));
  const std::string table = ve::testing::caret_label_table({{7, "aorta_typo"}, {52, "aorta"}});
  write("ml.nii", ve::testing::with_nifti_extension(slurp(path("plain.nii")), 0, table));
  r = run("import --ml --input " + path("ml.nii") + " --reference " + kCt + " --output " + path("ml.seg.nrrd"));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("left out: aorta_typo"), std::string::npos) << r.err;
  const ve::Segmentation back = ve::read_segmentation(path("ml.seg.nrrd"));
  ASSERT_EQ(back.segments.size(), 1u);
  EXPECT_EQ(back.segments[0].name, "aorta");
  EXPECT_EQ(back.segments[0].label, 52u);
  ve::testing::expect_same_mask(back.mask(0), aorta);
}

TEST_F(Vesegment, MergeWritesSlicersSegmentationWithNamesAndColours) {
  ve::Grid g;
  g.size = {6, 5, 4};
  ve::Volume a(g, ve::ScalarType::UInt8);
  a.set_value(3, 1);
  a.set_value(8, 2);
  ve::write_volume(a, path("a.nrrd"));
  const Outcome r = run("merge " + path("a.nrrd") + ":1 " + path("a.nrrd") + ":2 --names aorta,tumour --output " +
                        path("scene.seg.nrrd"));
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string header = ve::testing::nrrd_header(path("scene.seg.nrrd"));
  EXPECT_NE(header.find("Segment0_Name:=aorta\n"), std::string::npos) << header;
  EXPECT_NE(header.find("Segment0_Color:=0.878431 0.380392 0.298039\n"), std::string::npos) << header;
  EXPECT_NE(header.find("Segment1_Name:=tumour\n"), std::string::npos) << header;
  const ve::Segmentation seg = ve::read_segmentation(path("scene.seg.nrrd"));
  EXPECT_EQ(seg.voxel_count(1), 1);
  EXPECT_EQ(ve::read_volume(path("scene.seg.nrrd")).value(8), 2);
  const auto names = nlohmann::json::parse(slurp(path("scene.json")));
  EXPECT_NEAR(names["labels"][0]["color"][0].get<double>(), 224 / 255.0, 1e-6);
}

TEST_F(Vesegment, FieldWritesLiftAndSdfWithTheirConventions) {
  ve::Grid g;
  g.size = {40, 40, 40};
  g.spacing = {1.5, 1.5, 1.5};
  g.origin = {10, -20, 30};
  ve::Volume ct(g, ve::ScalarType::Int16), labels(g, ve::ScalarType::UInt8);
  for (int64_t k = 0; k < 40; ++k)
    for (int64_t j = 0; j < 40; ++j)
      for (int64_t i = 0; i < 40; ++i) {
        const bool in = std::hypot(i - 20.0, j - 19.0, k - 21.0) * 1.5 <= 8;
        ct.set_value(g.linear_index(i, j, k), in ? 60 : 40);
        labels.set_value(g.linear_index(i, j, k), in ? 2 : 0);
      }
  ve::write_volume(ct, path("ct.nrrd"));
  ve::write_volume(labels, path("labels.nrrd"));
  Outcome r = run("field --input " + path("ct.nrrd") + " --labels " + path("labels.nrrd") + " --label 2 --output " +
              path("sdf.nrrd") + " --report " + path("sdf.json"));
  ASSERT_EQ(r.code, 0) << r.err;
  const auto rep = nlohmann::json::parse(slurp(path("sdf.json")));
  EXPECT_EQ(rep["method"], "sdf");  // the default
  EXPECT_EQ(rep["true_boundary_threshold"], 0.0);
  const auto range = rep["threshold_range_volume_within_5pct"];
  EXPECT_LT(range[0].get<double>(), -100.0);
  EXPECT_GT(range[1].get<double>(), 100.0);
  const ve::Volume f = ve::read_volume(path("sdf.nrrd"));
  EXPECT_EQ(f.type(), ve::ScalarType::Float32);
  EXPECT_LT(f.grid().voxel_count(), g.voxel_count() / 4);  // only the box
  // Origin at an integer voxel of the scan.
  const ve::Vec3 idx = g.world_to_index(f.grid().origin);
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(idx[a], std::round(idx[a]), 1e-6);
  EXPECT_EQ(idx[0], rep["box_origin_index"][0].get<double>());

  r = run("field --input " + path("ct.nrrd") + " --labels " + path("labels.nrrd") +
          " --label 2 --method lift --offset 500 --output " + path("lift.nrrd"));
  ASSERT_EQ(r.code, 0) << r.err;
  const ve::Volume l = ve::read_volume(path("lift.nrrd"));
  EXPECT_EQ(l.value(g.linear_index(20, 19, 21)), 560);
  EXPECT_EQ(l.value(0), 40);

  r = run("field --input " + path("ct.nrrd") + " --labels " + path("labels.nrrd") + " --label 5 --output " +
          path("none.nrrd"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("label 5"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(path("none.nrrd")));
}

TEST_F(Vesegment, BadInputGivesOneLineNamingTheFileAndWritesNothing) {
  auto one_line = [](const Outcome& r) { return !r.err.empty() && r.err.find('\n') == r.err.size() - 1; };
  // A marker outside the volume.
  write("outside.json", R"({"coordinates": "index", "markers": [{"label": 1, "point": [500, 10, 10]}]})");
  Outcome r = run("markers --input " + kCt + " --markers " + path("outside.json") + " --output " + path("o.nrrd"));
  EXPECT_EQ(r.code, 1);
  EXPECT_TRUE(one_line(r)) << r.err;
  EXPECT_NE(r.err.find(path("outside.json") + ": "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("outside the volume"), std::string::npos) << r.err;
  // A world marker outside, NaN and wrong types.
  write("world.json", R"({"coordinates": "world", "markers": [{"label": 1, "point": [0, 0, 0]}]})");
  r = run("markers --input " + kCt + " --markers " + path("world.json") + " --output " + path("o.nrrd"));
  EXPECT_EQ(r.code, 1) << r.err;
  write("nan.json", R"({"coordinates": "index", "markers": [{"label": 1, "point": [NaN, 1, 1]}]})");
  r = run("markers --input " + kCt + " --markers " + path("nan.json") + " --output " + path("o.nrrd"));
  EXPECT_EQ(r.code, 1) << r.err;
  write("type.json", R"({"coordinates": "index", "markers": [{"label": "aorta", "point": [1, 1, 1]}]})");
  r = run("markers --input " + kCt + " --markers " + path("type.json") + " --output " + path("o.nrrd"));
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_NE(r.err.find("label"), std::string::npos) << r.err;
  // --keep names a label no marker has.
  r = run("markers --input " + kCt + " --markers " + kAortaMarkers + " --keep 1,7 --output " + path("o.nrrd"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("label 7"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(kAortaMarkers), std::string::npos) << r.err;
  // A marker label volume on another grid.
  ve::Grid small;
  small.size = {10, 10, 10};
  ve::Volume mk(small, ve::ScalarType::UInt8);
  mk.set_value(0, 1);
  ve::write_volume(mk, path("mk.nrrd"));
  r = run("markers --input " + kCt + " --markers " + path("mk.nrrd") + " --output " + path("o.nrrd"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find(path("mk.nrrd") + ": "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("another grid"), std::string::npos) << r.err;
  // A label volume on another grid for field.
  r = run("field --input " + kCt + " --labels " + path("mk.nrrd") + " --label 1 --output " + path("o.nrrd"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("another grid"), std::string::npos) << r.err;
  // An empty result: nothing above the start threshold.
  r = run("grow --input " + kCt + " --start 9000 --stop 100 --step 100 --objects 1 --output " + path("o.nrrd"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find(kCt + ": "), std::string::npos) << r.err;
  // Thresholds in the wrong order: a usage error.
  r = run("grow --input " + kCt + " --start 100 --stop 300 --step 10 --objects 1 --output " + path("o.nrrd"));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("wrong order"), std::string::npos) << r.err;
  EXPECT_TRUE(one_line(r)) << r.err;
  // A seed below the start threshold: the seed file is named.
  write("seed.json", R"({"coordinates": "index", "seeds": [{"point": [0, 0, 0]}]})");
  r = run("grow --input " + kCt + " --start 300 --stop 100 --step 10 --seeds " + path("seed.json") + " --output " +
          path("o.nrrd"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find(path("seed.json") + ": "), std::string::npos) << r.err;
  // Writing over the input.
  ve::write_volume(mk, path("in.nrrd"));
  r = run("watershed --input " + path("in.nrrd") + " --sigma-mm 1 --output " + path("in.nrrd"));
  EXPECT_EQ(r.code, 2);
  // A missing input.
  r = run("watershed --input " + path("missing.nrrd") + " --sigma-mm 1 --output " + path("o.nrrd"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find(path("missing.nrrd")), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(path("o.nrrd")));
  // No stray temporary files either.
  for (const auto& e : fs::directory_iterator(dir_))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
}

}  // namespace
