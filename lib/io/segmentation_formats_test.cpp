// TotalSegmentator's folder of masks and its multilabel file, plain label maps with a names JSON, our colours, and
// placing a segmentation on the scan's grid: every mask's voxels exactly, with its name and colour.
#include <filesystem>

#include "io/segment_colors.h"
#include "io/segmentation_detail.h"
#include "io/segmentation_io.h"
#include "io/segmentation_testing.h"
#include "io/volume_io_detail.h"

namespace ve {
namespace {

using namespace ve::testing;
namespace fs = std::filesystem;

// A mask of the voxels whose linear index `pick` selects.
template <class Pick>
Volume mask_where(const Grid& g, Pick pick) {
  Volume m(g, ScalarType::UInt8);
  for (int64_t i = 0; i < g.voxel_count(); ++i) m.set_value(i, pick(i) ? 1 : 0);
  return m;
}

struct Masks {
  Volume aorta, heart, trachea, empty;
};

// Three masks as TotalSegmentator writes them (uint8 0/1 .nii.gz on the scan's grid); the heart overlaps the aorta.
Masks write_folder(const std::string& folder, const Grid& g) {
  fs::create_directories(folder);
  Masks m;
  m.aorta = mask_where(g, [](int64_t i) { return i % 5 == 0; });
  m.heart = mask_where(g, [](int64_t i) { return i % 7 == 0; });
  m.trachea = mask_where(g, [](int64_t i) { return i % 5 == 1 && i % 7 != 0; });
  m.empty = mask_where(g, [](int64_t) { return false; });
  write_volume(m.aorta, folder + "/aorta.nii.gz");
  write_volume(m.heart, folder + "/heart.nii.gz");
  write_volume(m.trachea, folder + "/trachea.nii");
  write_volume(m.empty, folder + "/kidney_left.nii.gz");
  write_bytes(folder + "/statistics.json", "{}");  // TotalSegmentator's other outputs are no masks
  return m;
}

TEST(TotalSegmentator, FolderGivesEveryMaskExactlyWithItsName) {
  TempDir dir;
  const std::string folder = dir.file("segmentations");
  const Grid g = oblique_grid({9, 8, 7});
  const Masks m = write_folder(folder, g);
  const Segmentation seg = read_segmentation(folder);
  EXPECT_EQ(seg.source_format, "totalsegmentator-folder");
  ASSERT_EQ(seg.segments.size(), 3u);  // by name; the empty mask is left out
  EXPECT_EQ(seg.segments[0].name, "aorta");
  EXPECT_EQ(seg.segments[1].name, "heart");
  EXPECT_EQ(seg.segments[2].name, "trachea");
  expect_same_mask(seg.mask(0), m.aorta);
  expect_same_mask(seg.mask(1), m.heart);
  expect_same_mask(seg.mask(2), m.trachea);
  // The heart overlaps the aorta: it keeps its voxels in a layer of its own; the trachea fits the first.
  EXPECT_EQ(seg.layers.size(), 2u);
  EXPECT_EQ(seg.segments[1].layer, 1);
  EXPECT_EQ(seg.segments[2].layer, 0);
  EXPECT_EQ(seg.segments[0].color, segment_color("aorta"));
  EXPECT_TRUE(seg.segments[0].color_auto_generated);
  EXPECT_FALSE(seg.segments[0].name_auto_generated);
  expect_same_geometry(g, seg.grid(), 1e-5);
  ASSERT_EQ(seg.warnings.size(), 1u);
  EXPECT_NE(seg.warnings[0].find("1 masks without a voxel were left out: kidney_left"), std::string::npos);

  // --structures: those files only, in that order; an empty one asked for is kept (and said to be empty).
  SegmentationReadOptions o;
  o.structures = {"trachea", "kidney_left", "aorta"};
  const Segmentation picked = read_segmentation(folder, o);
  ASSERT_EQ(picked.segments.size(), 3u);
  EXPECT_EQ(picked.segments[0].name, "trachea");
  EXPECT_EQ(picked.segments[0].label, 1u);
  EXPECT_EQ(picked.voxel_count(1), 0);
  expect_same_mask(picked.mask(2), m.aorta);
  EXPECT_EQ(picked.layers.size(), 1u);

  // Written as a layered .seg.nrrd and read back: the same masks, names and colours.
  write_segmentation(seg, dir.file("ts.seg.nrrd"));
  const Segmentation back = read_segmentation(dir.file("ts.seg.nrrd"));
  for (std::size_t s = 0; s < 3; ++s) {
    expect_same_mask(seg.mask(s), back.mask(s));
    EXPECT_EQ(back.segments[s].name, seg.segments[s].name);
  }

  // For the scene: one label volume, the later heart losing what it shares with the aorta.
  const FlatSegmentation flat = flatten(seg);
  int64_t shared = 0;
  for (int64_t i = 0; i < g.voxel_count(); ++i) shared += m.aorta.value(i) != 0 && m.heart.value(i) != 0;
  EXPECT_EQ(flat.overlapped, (std::vector<int64_t>{0, shared, 0}));
  expect_same_mask(flat.segmentation.mask(0), m.aorta);
}

TEST(TotalSegmentator, FolderRefusals) {
  TempDir dir;
  const std::string folder = dir.file("segmentations");
  write_folder(folder, oblique_grid({9, 8, 7}));
  SegmentationReadOptions o;
  o.structures = {"aorta", "liver"};
  expect_input_error([&] { read_segmentation(folder, o); }, folder,
                     "has no liver.nii.gz (it has aorta, heart, kidney_left, trachea)");
  o.structures = {"aorta", "aorta"};
  EXPECT_THROW(read_segmentation(folder, o), UsageError);
  // A mask on another grid names its file.
  write_volume(mask_where(oblique_grid({9, 8, 6}), [](int64_t i) { return i == 3; }), folder + "/heart.nii.gz");
  expect_input_error([&] { read_segmentation(folder); }, folder + "/heart.nii.gz", "lies on another grid");
  const std::string nothing = dir.file("nothing");
  fs::create_directories(nothing);
  expect_input_error([&] { read_segmentation(nothing); }, nothing, "not a TotalSegmentator output folder");
}

// A label map with TotalSegmentator's multilabel extension: labels 1 (spleen), 3 (aorta) present, 2 (liver) named but
// absent, 9 present but unnamed.
Volume multilabel_volume() {
  const Grid g = oblique_grid({6, 5, 4});
  Volume v(g, ScalarType::UInt8);
  for (int64_t i = 0; i < g.voxel_count(); ++i) v.set_value(i, i % 4 == 1 ? 1 : i % 4 == 3 ? 3 : 0);
  v.set_value(7, 9);
  return v;
}

std::string write_multilabel(const TempDir& dir, const std::string& name, const std::string& xml) {
  const Volume v = multilabel_volume();
  write_volume(v, dir.file("plain.nii"));
  const std::string nii = with_nifti_extension(read_bytes(dir.file("plain.nii")), 0, xml);
  const std::string path = dir.file(name);
  write_bytes(path, name.ends_with(".gz") ? gzipped(nii) : nii);
  return path;
}

TEST(TotalSegmentator, MultilabelFileNamesItsLabelsInTheHeaderExtension) {
  TempDir dir;
  const Volume v = multilabel_volume();
  for (const char* name : {"ml.nii.gz", "ml.nii"}) {
    SCOPED_TRACE(name);
    const std::string p = write_multilabel(dir, name, caret_label_table({{1, "spleen"}, {2, "liver"}, {3, "aorta"}}));
    SegmentationReadOptions o;
    o.multilabel = true;
    const Segmentation seg = read_segmentation(p, o);
    EXPECT_EQ(seg.source_format, "totalsegmentator-multilabel");
    ASSERT_EQ(seg.segments.size(), 3u);
    EXPECT_EQ(seg.segments[0].name, "spleen");
    EXPECT_EQ(seg.segments[1].name, "aorta");
    EXPECT_EQ(seg.segments[2].name, "label 9");
    EXPECT_TRUE(seg.segments[2].name_auto_generated);
    EXPECT_EQ(seg.segments[1].label, 3u);
    // The colours the file carries (TotalSegmentator cycles through a fixed list by label).
    EXPECT_EQ(seg.segments[0].color, (std::array<float, 3>{0, 1, 0}));
    EXPECT_NEAR(seg.segments[1].color[1], 128 / 255.0, 1e-7);
    EXPECT_FALSE(seg.segments[1].color_auto_generated);
    for (std::size_t s = 0; s < 3; ++s) expect_same_mask(seg.mask(s), mask_of(v, seg.segments[s].label));
    ASSERT_EQ(seg.warnings.size(), 2u);
    EXPECT_NE(seg.warnings[0].find("1 named labels have no voxel and were left out: liver"), std::string::npos);
    EXPECT_NE(seg.warnings[1].find("1 label values have no name and are called 'label N': 9"), std::string::npos);
    // Read as a plain label map the names come from the same extension.
    EXPECT_EQ(read_segmentation(p).segments[0].name, "spleen");
  }
  // Without the extension: "label N", and a warning.
  write_volume(v, dir.file("bare.nii.gz"));
  SegmentationReadOptions o;
  o.multilabel = true;
  const Segmentation bare = read_segmentation(dir.file("bare.nii.gz"), o);
  ASSERT_EQ(bare.segments.size(), 3u);
  EXPECT_EQ(bare.segments[1].name, "label 3");
  EXPECT_EQ(bare.segments[1].color, segment_color("label 3"));
  ASSERT_EQ(bare.warnings.size(), 1u);
  EXPECT_NE(bare.warnings[0].find("no label table"), std::string::npos);
}

TEST(TotalSegmentator, LabelTableTextIsDecodedAndMalformedTablesRefused) {
  const std::string p = "ml.nii.gz";
  const auto table = io::parse_caret_label_table(
      "<LabelTable><Label Key='0'>unassigned</Label>\n<Label Key=\"4\" Red=\"0.25\" Green=\"1\" Blue=\"0\">"
      "  rib &amp; &#x4E2D; &lt;left&gt; </Label><Label Key=\"5\"><![CDATA[a <b> & c]]></Label></LabelTable>",
      p);
  ASSERT_EQ(table.size(), 2u);
  EXPECT_EQ(table[0].name, "rib & \xE4\xB8\xAD <left>");
  EXPECT_TRUE(table[0].has_color);
  EXPECT_EQ(table[0].color, (std::array<float, 3>{0.25f, 1, 0}));
  EXPECT_EQ(table[1].name, "a <b> & c");
  EXPECT_FALSE(table[1].has_color);
  const auto refused = [&](const std::string& xml, const std::string& what) {
    SCOPED_TRACE(what);
    expect_input_error([&] { io::parse_caret_label_table(xml, p); }, p, what);
  };
  refused("<CaretExtension/>", "holds no <LabelTable>");
  refused("<LabelTable><Label Key=\"1\">a</Label>", "<LabelTable> is not closed");
  refused("<LabelTable><Label Key=\"1\">a</LabelTable>", "without a name and </Label>");
  refused("<LabelTable><Label>a</Label></LabelTable>", "without a Key from 0 to 65535");
  refused("<LabelTable><Label Key=\"70000\">a</Label></LabelTable>", "without a Key from 0 to 65535");
  refused("<LabelTable><Label Key=\"1\" Red=\"2\">a</Label></LabelTable>", "has Red '2', not a number in [0, 1]");
  refused("<LabelTable><Label Key=1>a</Label></LabelTable>", "is not quoted");
  refused("<LabelTable><Label Key=\"1\">a</Label><Label Key=\"1\">b</Label></LabelTable>", "Key 1 appears twice");
}

TEST(LabelMap, NamesJsonInBothShapes) {
  TempDir dir;
  const Volume v = multilabel_volume();
  write_volume(v, dir.file("labels.nrrd"));
  write_bytes(dir.file("names.json"), R"({"1": "spleen", "3": "aorta", "9": "tumour", "description": "ours"})");
  SegmentationReadOptions o;
  o.names_json = dir.file("names.json");
  const Segmentation a = read_segmentation(dir.file("labels.nrrd"), o);
  EXPECT_EQ(a.source_format, "label-map");
  ASSERT_EQ(a.segments.size(), 3u);
  EXPECT_EQ(a.segments[2].name, "tumour");
  EXPECT_EQ(a.segments[2].color, segment_color("tumour"));
  EXPECT_TRUE(a.warnings.empty());
  for (std::size_t s = 0; s < 3; ++s) expect_same_mask(a.mask(s), mask_of(v, a.segments[s].label));

  // What merge and import write beside their label maps reads back, colours included.
  nlohmann::json labels = segments_json(a);
  labels["labels"][0]["color"] = {0.1, 0.2, 0.3};
  labels["labels"][0]["overlapped_by_earlier"] = 0;
  write_bytes(dir.file("labels.json"), labels.dump());
  o.names_json = dir.file("labels.json");
  const Segmentation b = read_segmentation(dir.file("labels.nrrd"), o);
  EXPECT_EQ(b.segments[0].color, (std::array<float, 3>{0.1f, 0.2f, 0.3f}));
  EXPECT_EQ(b.segments[1].name, "aorta");

  // --structures picks by name for any format.
  o.structures = {"tumour", "spleen"};
  const Segmentation c = read_segmentation(dir.file("labels.nrrd"), o);
  ASSERT_EQ(c.segments.size(), 2u);
  EXPECT_EQ(c.segments[0].name, "tumour");
  EXPECT_EQ(count_of(mask_of(c.layers[0], 3)), 0);  // the aorta's voxels are cleared
  o.structures = {"liver"};
  expect_input_error([&] { read_segmentation(dir.file("labels.nrrd"), o); }, dir.file("labels.nrrd"),
                     "has no segment named 'liver' (it has spleen, aorta, tumour)");
}

TEST(LabelMap, HostileNamesAndLabelMapsAreRefused) {
  TempDir dir;
  write_volume(multilabel_volume(), dir.file("labels.nrrd"));
  const std::string names = dir.file("names.json");
  SegmentationReadOptions o;
  o.names_json = names;
  const auto refused = [&](const std::string& json, const std::string& blame, const std::string& what) {
    SCOPED_TRACE(what);
    write_bytes(names, json);
    expect_input_error([&] { read_segmentation(dir.file("labels.nrrd"), o); }, blame, what);
  };
  // A label the names promise but the data lack.
  refused(R"({"1": "spleen", "7": "liver"})", names, "names label 7 ('liver'), which no voxel of");
  refused(R"({"one": "spleen"})", names, "key 'one' is no label");
  refused(R"({"0": "background"})", names, "a label is an integer from 1 to 65535");
  refused(R"({"1": ""})", names, "a name is a non-empty string");
  refused(R"({"labels": [{"label": 1, "name": "a", "colour": [1, 0, 0]}]})", names, "unknown key \"colour\"");
  refused(R"({"labels": [{"label": 1, "name": "a", "color": [2, 0, 0]}]})", names, "components lie in [0, 1]");
  refused(R"({"labels": [{"label": 1, "name": "a"}, {"label": 1, "name": "b"}]})", names, "label 1 is named twice");
  // Label maps hold whole numbers from 0 to 65535.
  Volume f(small_grid(), ScalarType::Float32);
  f.set_value(3, 1.5);
  write_volume(f, dir.file("float.nrrd"));
  expect_input_error([&] { read_segmentation(dir.file("float.nrrd")); }, dir.file("float.nrrd"), "holds 1.5");
  Volume neg(small_grid(), ScalarType::Int16);
  neg.set_value(2, -4);
  write_volume(neg, dir.file("neg.nrrd"));
  expect_input_error([&] { read_segmentation(dir.file("neg.nrrd")); }, dir.file("neg.nrrd"), "whole numbers from 0");
  SegmentationReadOptions ml;
  ml.multilabel = true;
  ml.names_json = names;
  EXPECT_THROW(read_segmentation(dir.file("labels.nrrd"), ml), UsageError);
}

TEST(SegmentationGrid, SameGridSubBoxOrRefused) {
  const Grid scan = small_grid({8, 7, 6});
  Segmentation seg;
  Grid box = scan;
  box.size = {3, 2, 2};
  box.origin = scan.index_to_world({2, 4, 3});  // Slicer's cropped file: a box of the scan's lattice
  seg.layers.emplace_back(box, ScalarType::UInt8);
  seg.layers[0].set_value(box.linear_index(2, 1, 1), 1);
  seg.segments.push_back(make_segment("a", "a", 1, 0, {1, 0, 0}));
  const Segmentation placed = on_grid(seg, scan, "box.seg.nrrd");
  EXPECT_EQ(placed.grid().size, scan.size);
  EXPECT_EQ(placed.voxel_count(0), 1);
  EXPECT_EQ(placed.layers[0].value(scan.linear_index(4, 5, 4)), 1);
  EXPECT_EQ(on_grid(placed, scan, "same").voxel_count(0), 1);

  Grid shifted = box;
  shifted.origin[0] += 0.2;
  seg.layers[0].grid() = shifted;
  expect_input_error([&] { on_grid(seg, scan, "box.seg.nrrd"); }, "box.seg.nrrd", "lies on another grid");
  Grid finer = box;
  finer.spacing[1] = 0.5;
  seg.layers[0].grid() = finer;
  expect_input_error([&] { on_grid(seg, scan, "box.seg.nrrd"); }, "box.seg.nrrd", "resample it onto the scan first");
  Grid outside = box;
  outside.origin = scan.index_to_world({6, 4, 3});
  seg.layers[0].grid() = outside;
  expect_input_error([&] { on_grid(seg, scan, "box.seg.nrrd"); }, "box.seg.nrrd",
                     "has segment voxels outside the scan");
}

TEST(SegmentColors, AnatomyTableThenTheNamesHash) {
  const auto rgb = [](int r, int g, int b) {
    return std::array<float, 3>{r / 255.0f, g / 255.0f, b / 255.0f};
  };
  EXPECT_EQ(segment_color("aorta"), rgb(224, 97, 76));
  EXPECT_EQ(segment_color("Aorta"), rgb(224, 97, 76));
  EXPECT_EQ(segment_color("heart"), rgb(206, 110, 84));
  EXPECT_EQ(segment_color("rib_left_3"), rgb(253, 232, 158));
  EXPECT_EQ(segment_color("vertebrae_T7"), rgb(226, 202, 134));
  EXPECT_EQ(segment_color("common_carotid_artery_left"), rgb(216, 101, 79));
  EXPECT_EQ(segment_color("brachiocephalic_trunk"), rgb(216, 101, 79));
  EXPECT_EQ(segment_color("inferior_vena_cava"), rgb(0, 151, 206));
  EXPECT_EQ(segment_color("lung_upper_lobe_left"), rgb(172, 138, 115));
  EXPECT_EQ(segment_color("kidney_cyst_right"), rgb(185, 102, 83));
  EXPECT_EQ(segment_color("gluteus_maximus_left"), rgb(192, 104, 88));
  EXPECT_EQ(segment_color("blood pool"), hashed_color("blood_pool"));
  EXPECT_NE(segment_color("blood pool"), segment_color("object 2"));
  for (float c : segment_color("object 2")) EXPECT_TRUE(c >= 0 && c <= 1);
}

}  // namespace
}  // namespace ve
