// Hostile inputs through the real binaries: truncated, mislabelled, oversized, NaN-laden, mismatched and malformed
// files, and command lines that ask for the impossible. Each case must end with the documented exit code (1 bad
// input, 2 usage; vecompare keeps idiff's 4 for an unreadable image), without a signal or a sanitizer report, and
// with one line on stderr that names the culprit, so that a user can tell which of several inputs to fix. A fault in
// a file that another refers to (a header's data file, a series' slice, a fields file's volume) names the file the
// user gave first and then the referred one.
#include "hostile_input_testing.h"

namespace {


// A command line of good options with some replaced: `changes` is "--option value ..." pairs; an option already
// there gets the new value, others are added (CLI11 refuses an option given twice).
std::string with_changes(const std::string& tool, const std::string& base, const std::string& changes) {
  const auto words = [](const std::string& text) {
    std::vector<std::string> w;
    std::istringstream in(text);
    for (std::string x; in >> x;) w.push_back(x);
    return w;
  };
  std::vector<std::string> args = words(base);
  const std::vector<std::string> c = words(changes);
  for (std::size_t i = 0; i + 1 < c.size(); i += 2) {
    auto it = std::find(args.begin(), args.end(), c[i]);
    if (it != args.end()) {
      *(it + 1) = c[i + 1];
    } else {
      args.push_back(c[i]);
      args.push_back(c[i + 1]);
    }
  }
  std::string out = tool;
  for (const auto& a : args) out += " " + a;
  return out;
}

std::string render(const std::string& changes) {
  return with_changes("verender",
                      "--volume ct.nrrd --labels labels.nrrd --octree scene.veoct --scene scene.json "
                      "--camera camera.json --size 32x24 --output out/frame_%04d.png",
                      changes);
}

std::string octree(const std::string& changes) {
  return with_changes("vebuild-octree", "--volume ct.nrrd --labels labels.nrrd --macro-cell 4 --output built.veoct",
                      changes);
}

std::vector<Case> volume_cases() {
  return {
      // NIfTI
      {"nifti truncated header", octree("--volume truncated-header.nii"), 1, "truncated-header.nii"},
      {"nifti truncated data", render("--volume truncated-data.nii"), 1, "truncated-data.nii"},
      {"nifti wrong magic", octree("--volume wrong-magic.nii"), 1, "wrong-magic.nii"},
      {"nifti wrong header size", octree("--volume wrong-header-size.nii"), 1, "wrong-header-size.nii"},
      {"nifti RGB datatype", octree("--volume rgb.nii"), 1, "rgb.nii"},
      {"nifti 4-D with two volumes", octree("--volume two-volumes.nii"), 1, "two-volumes.nii"},
      {"nifti-2 of 100000^3 voxels", octree("--volume huge.nii"), 1, "huge.nii"},
      {"nifti NaN voxel", octree("--volume nan.nii"), 1, "nan.nii"},
      {"nifti gzip truncated", octree("--volume truncated.nii.gz"), 1, "truncated.nii.gz"},
      {"nifti empty file", render("--volume empty.nii"), 1, "empty.nii"},
      {"nifti labels truncated", render("--labels truncated-data.nii"), 1, "truncated-data.nii"},
      // NRRD
      {"nrrd truncated data", octree("--volume truncated.nrrd"), 1, "truncated.nrrd"},
      {"nrrd wrong magic", octree("--volume wrong-magic.nrrd"), 1, "wrong-magic.nrrd"},
      {"nrrd 100000^3 voxels", render("--volume huge.nrrd"), 1, "huge.nrrd"},
      {"nrrd gzip bomb", octree("--volume bomb.nrrd"), 1, "bomb.nrrd"},
      {"nrrd block type", octree("--volume block-type.nrrd"), 1, "block-type.nrrd"},
      {"nrrd NaN voxel", octree("--volume nan.nrrd"), 1, "nan.nrrd"},
      {"nrrd detached data file missing", octree("--volume missing-data.nhdr"), 1, "missing-data.nhdr",
       {"nowhere.raw"}},
      {"nrrd detached data file truncated", octree("--volume short-data.nhdr"), 1, "short-data.nhdr",
       {"short-data.raw"}},
      {"nrrd detached data file a folder", octree("--volume folder-data.nhdr"), 1, "folder-data.nhdr",
       {"data-folder"}},
      {"nrrd detached gzip data garbage", octree("--volume bad-gzip-data.nhdr"), 1, "bad-gzip-data.nhdr",
       {"bad-gzip-data.raw.gz"}},
      {"nrrd labels' data file missing", render("--labels missing-data.nhdr"), 1, "missing-data.nhdr",
       {"nowhere.raw"}},
      {"nrrd gzip garbage", octree("--volume bad-gzip.nrrd"), 1, "bad-gzip.nrrd"},
      {"nrrd 2-D image", octree("--volume two-d.nrrd"), 1, "two-d.nrrd"},
      {"nrrd zero spacing", octree("--volume zero-spacing.nrrd"), 1, "zero-spacing.nrrd"},
      {"scan one voxel thick", octree("--volume flat.nrrd"), 1, "flat.nrrd"},
      // MetaImage
      {"metaimage truncated", octree("--volume truncated.mha"), 1, "truncated.mha"},
      {"metaimage array type", octree("--volume array-type.mha"), 1, "array-type.mha"},
      {"metaimage 100000^3 voxels", octree("--volume huge.mha"), 1, "huge.mha"},
      {"metaimage binary garbage", octree("--volume garbage.mha"), 1, "garbage.mha"},
      {"metaimage infinite voxel", octree("--volume inf.mha"), 1, "inf.mha"},
      {"metaimage data file missing", octree("--volume nodata.mhd"), 1, "nodata.mhd", {"missing.raw"}},
      {"metaimage data file truncated", octree("--volume short.mhd"), 1, "short.mhd", {"short.raw"}},
      {"metaimage data file a FIFO", octree("--volume fifo-data.mhd"), 1, "fifo-data.mhd", {"fifo.raw"}},
      // DICOM
      {"dicom slice without a position", octree("--volume broken-series"), 1, "broken-series", {"slice-2.dcm"}},
      {"dicom slice cut inside its header", octree("--volume cut-series"), 1, "cut-series", {"slice-2.dcm"}},
      {"dicom file GDCM asserts on", octree("--volume gdcm-assert"), 1, "gdcm-assert", {"odd.dcm"}},
      // Other volume inputs
      {"volume missing", octree("--volume no-such-scan.nrrd"), 1, "no-such-scan.nrrd"},
      {"volume folder without DICOM", octree("--volume not-dicom"), 1, "not-dicom"},
      {"volume unknown format", octree("--volume ct.xyz"), 1, "ct.xyz"},
      {"volume a device", octree("--volume /dev/zero"), 1, "/dev/zero"},
      {"nrrd data file a FIFO", octree("--volume fifo-data.nhdr"), 1, "fifo-data.nhdr", {"fifo.raw"}},
      {"vesegment truncated input",
       "vesegment grow --input truncated.nrrd --start 100 --stop 0 --step 10 --objects 1 --output g.nrrd", 1,
       "truncated.nrrd"},
  };
}

std::vector<Case> labels_and_octree_cases() {
  return {
      // Labels on another grid, or no labels at all
      {"labels on a smaller grid (octree)", octree("--labels labels-smaller-grid.nrrd"), 1, "labels-smaller-grid.nrrd"},
      {"labels on a shifted grid (render)", render("--labels labels-shifted-grid.nrrd"), 1, "labels-shifted-grid.nrrd"},
      {"labels fractional", octree("--labels labels-fractional.nrrd"), 1, "labels-fractional.nrrd"},
      {"labels negative", octree("--labels labels-negative.nrrd"), 1, "labels-negative.nrrd"},
      {"marker volume on another grid",
       "vesegment markers --input ct.nrrd --markers labels-smaller-grid.nrrd --output m.nrrd", 1,
       "labels-smaller-grid.nrrd"},
      // Octree files
      {"octree truncated", render("--octree truncated.veoct"), 1, "truncated.veoct"},
      {"octree wrong magic", render("--octree wrong-magic.veoct"), 1, "wrong-magic.veoct"},
      {"octree bit flip", render("--octree bit-flip.veoct"), 1, "bit-flip.veoct"},
      {"octree version 2", render("--octree version-2.veoct"), 1, "version-2.veoct"},
      {"octree empty", render("--octree empty.veoct"), 1, "empty.veoct"},
      {"octree missing", render("--octree no-such.veoct"), 1, "no-such.veoct"},
      {"octree a FIFO", render("--octree fifo.veoct"), 1, "fifo.veoct"},
      {"octree a folder", render("--octree folder.veoct"), 1, "folder.veoct"},
      {"octree of another scan", render("--octree other.veoct"), 1, "other.veoct"},
      {"octree without labels, labels given", render("--octree organ-only.veoct"), 1, "organ-only.veoct"},
  };
}

std::vector<Case> json_cases() {
  return {
      // Scene JSON
      {"scene broken JSON", render("--scene scene-broken.json"), 1, "scene-broken.json"},
      {"scene 17 surfaces", render("--scene scene-17-surfaces.json"), 1, "scene-17-surfaces.json"},
      {"scene colour out of range", render("--scene scene-colour.json"), 1, "scene-colour.json"},
      {"scene opacity 0", render("--scene scene-opacity.json"), 1, "scene-opacity.json"},
      {"scene threshold a string", render("--scene scene-string-threshold.json"), 1, "scene-string-threshold.json"},
      {"scene view-dependent edge opacity 2", render("--scene scene-view-opacity.json"), 1, "scene-view-opacity.json"},
      {"scene view-dependent opacity key misspelt", render("--scene scene-view-opacity-key.json"), 1,
       "scene-view-opacity-key.json"},
      {"scene depth cue far before near", render("--scene scene-depth-cue.json"), 1, "scene-depth-cue.json"},
      {"scene tint distance NaN", render("--scene scene-tint-nan.json"), 1, "scene-tint-nan.json"},
      {"scene key misspelt (colour)", render("--scene scene-misspelt-key.json"), 1, "scene-misspelt-key.json"},
      {"scene threshold beyond float", render("--scene scene-huge-threshold.json"), 1, "scene-huge-threshold.json"},
      {"camera key misspelt (fov)", render("--camera camera-misspelt-key.json"), 1, "camera-misspelt-key.json"},
      {"scene nested 200 deep", render("--scene scene-deep.json"), 1, "scene-deep.json"},
      {"scene a FIFO", render("--scene fifo.json"), 1, "fifo.json"},
      {"scene a folder", render("--scene folder.json"), 1, "folder.json"},
      {"scene an array", render("--scene scene-array.json"), 1, "scene-array.json"},
      // Camera path JSON
      {"camera broken JSON", render("--camera camera-broken.json"), 1, "camera-broken.json"},
      {"camera eye NaN", render("--camera camera-nan.json"), 1, "camera-nan.json"},
      {"camera eye infinite", render("--camera camera-inf.json"), 1, "camera-inf.json"},
      {"camera eye on look_at", render("--camera camera-same.json"), 1, "camera-same.json"},
      {"camera eye 1e300 mm away", render("--camera camera-far.json"), 1, "camera-far.json"},
      {"camera no frames", render("--camera camera-empty.json"), 1, "camera-empty.json"},
      {"camera up along the view", render("--camera camera-up.json"), 1, "camera-up.json"},
      {"camera fov 180", render("--camera camera-fov.json"), 1, "camera-fov.json"},
      {"camera unknown coordinates", render("--camera camera-coordinates.json"), 1, "camera-coordinates.json"},
      {"camera eye a string", render("--camera camera-eye-string.json"), 1, "camera-eye-string.json"},
      {"camera missing", render("--camera no-such-camera.json"), 1, "no-such-camera.json"},
      // Numeric options: NaN passes CLI11's range checks unless refused
      {"EST gate NaN", render("--est-min-pixels nan"), 2, "--est-min-pixels"},
      {"footprint gate NaN", render("--footprint-min-pixels nan"), 2, "--footprint-min-pixels"},
      {"sub-cell gate NaN", render("--subcell-min-pixels NaN"), 2, "--subcell-min-pixels"},
      // Markers and seeds
      {"markers outside the volume", "vesegment markers --input ct.nrrd --markers markers-outside.json --output m.nrrd",
       1, "markers-outside.json"},
      {"markers world point outside",
       "vesegment markers --input ct.nrrd --markers markers-world-outside.json --output m.nrrd", 1,
       "markers-world-outside.json"},
      {"markers broken JSON", "vesegment markers --input ct.nrrd --markers markers-broken.json --output m.nrrd", 1,
       "markers-broken.json"},
      {"markers of one label inside another's",
       "vesegment markers --input ct.nrrd --markers markers-swallowed.json --output m.nrrd", 1,
       "markers-swallowed.json"},
      {"markers label 0", "vesegment markers --input ct.nrrd --markers markers-label-0.json --output m.nrrd", 1,
       "markers-label-0.json"},
      {"markers infinite point", "vesegment markers --input ct.nrrd --markers markers-inf.json --output m.nrrd", 1,
       "markers-inf.json"},
      {"seeds outside the volume",
       "vesegment grow --input ct.nrrd --start 500 --stop 0 --step 100 --seeds seeds-outside.json --output g.nrrd", 1,
       "seeds-outside.json"},
      // Keyframes and Slicer markups
      {"keyframes one distinct point", "vepath --keyframes keyframes-one-point.json --frames 10 --output p.json", 1,
       "keyframes-one-point.json"},
      {"keyframes broken JSON", "vepath --keyframes keyframes-broken.json --frames 10 --output p.json", 1,
       "keyframes-broken.json"},
      {"markups unknown coordinate system", "vepath --keyframes markups-system.mrk.json --frames 10 --output p.json", 1,
       "markups-system.mrk.json"},
      // Object fields
      {"fields volume file missing", octree("--fields fields-missing-volume.json"), 1, "fields-missing-volume.json",
       {"no-such-field.nrrd"}},
      {"fields volume's data file missing", octree("--fields fields-chain.json"), 1, "fields-chain.json",
       {"missing-data.nhdr", "nowhere.raw"}},
      {"fields broken JSON", octree("--fields fields-broken.json"), 1, "fields-broken.json"},
      {"fields label 0", octree("--fields fields-label-0.json"), 1, "fields-label-0.json"},
      {"fields unknown kind", octree("--fields fields-kind.json"), 1, "fields-kind.json"},
      {"fields box outside the scan", octree("--fields fields-box-outside.json"), 1, "fields-box-outside.json",
       {"field-outside.nrrd"}},
  };
}

std::vector<Case> command_line_cases() {
  return {
      // Frames, sizes and other command-line mistakes
      {"frames beyond the path", render("--frames 5-9"), 2, "--frames 5-9"},
      {"frames reversed", render("--frames 2-1"), 2, "--frames 2-1"},
      {"frames not a range", render("--frames first"), 2, "--frames first"},
      {"shard index beyond count", render("--shard 3/2"), 2, "--shard"},
      {"size zero", render("--size 0x10"), 2, "--size 0x10"},
      {"size not WxH", render("--size big"), 2, "--size big"},
      {"size 100000 square", render("--size 100000x100000"), 2, "--size 100000x100000"},
      {"size 16384 square, 11 GB of buffers", render("--size 16384x16384"), 2, "--size 16384x16384"},
      {"size negative", render("--size 64x-64"), 2, "--size 64x-64"},
      {"several frames, no pattern", render("--output out/frame.png"), 2, "out/frame.png"},
      {"output pattern with %s", render("--output out/frame_%s.png"), 2, "out/frame_%s.png"},
      {"unknown method", render("--method magic"), 2, "--method"},
      {"samples 3", render("--samples 3"), 2, "--samples"},
      {"samples NaN", render("--samples nan"), 2, "--samples"},
      {"behind-wall pattern with %s", render("--behind-wall out/behind_%s.exr"), 2, "out/behind_%s.exr"},
      {"behind-wall image over the scene", render("--frames 1 --behind-wall scene.json"), 2, "scene.json"},
      {"unknown option", render("--colour red"), 2, "--colour"},
      {"macro-cell 1", octree("--macro-cell 1"), 2, "--macro-cell"},
      {"required option missing", "vebuild-octree --output x.veoct", 2, "--volume"},
      {"frames into a file, not a folder", render("--frames 0 --output ct.nrrd/frame_%04d.png"), 1, "ct.nrrd"},
      // Outputs that would replace an input
      {"render stats over the scene", render("--stats scene.json"), 2, "scene.json"},
      {"render frame over the camera path", render("--frames 1 --output camera.json"), 2, "camera.json"},
      {"octree over the scan", octree("--output ct.nrrd"), 2, "ct.nrrd"},
      {"octree over the scan via ..", octree("--output out/../ct.nrrd"), 2, "ct.nrrd"},
      {"octree report over the labels", octree("--report labels.nrrd"), 2, "labels.nrrd"},
      {"segmentation over its input", "vesegment grow --input ct.nrrd --start 500 --stop 0 --step 100 --output ct.nrrd",
       2, "ct.nrrd"},
      {"path over its keyframes", "vepath --keyframes keyframes.json --frames 10 --output keyframes.json", 2,
       "keyframes.json"},
      // Segmentation and path parameters that are not numbers, or absurd (CLI::Range and plain comparisons let NaN
      // through; a Gaussian of 1e6 mm used to run for minutes, one of 1e300 to overflow its radius)
      {"grow threshold NaN",
       "vesegment grow --input ct.nrrd --objects 1 --start nan --stop 0 --step 100 --output g.nrrd", 2, "--start"},
      {"watershed sigma wider than the scan", "vesegment watershed --input ct.nrrd --sigma-mm 1e6 --output g.nrrd", 2,
       "--sigma-mm"},
      {"markers sigma NaN", "vesegment markers --input ct.nrrd --markers markers.json --sigma-mm nan --output m.nrrd",
       2, "--sigma-mm"},
      {"field smoothing wider than the scan",
       "vesegment field --input ct.nrrd --labels labels.nrrd --label 1 --smooth-mm 1e300 --output g.nrrd", 2,
       "--smooth-mm"},
      {"field margin NaN",
       "vesegment field --input ct.nrrd --labels labels.nrrd --label 1 --margin-mm nan --output g.nrrd", 2,
       "--margin-mm"},
      {"synth lesion value NaN", "vesegment synth --input ct.nrrd --sphere 2,2,2 --hu nan --output g.nrrd", 2, "--hu"},
      {"sweep threshold NaN", "vesegment sweep --field ct.nrrd --centre 2,2,2 --from nan --to 100", 2, "--from"},
      {"path look-ahead NaN", "vepath --keyframes keyframes.json --frames 10 --look-ahead-mm nan --output p.json", 2,
       "--look-ahead-mm"},
      // vecompare keeps idiff's codes: 4 for a file that cannot be read
      {"vecompare unreadable image", "vecompare not-an-image.png not-an-image.png", 4, "not-an-image.png"},
  };
}

// Runs a table; the groups are separate tests so that each stays well inside ctest's timeout under sanitizers.
void HostileInput::check(const std::vector<Case>& table) {
  const ::testing::TestResult& result = *::testing::UnitTest::GetInstance()->current_test_info()->result();
  int passed = 0;
  for (const Case& c : table) {
    SCOPED_TRACE(c.name + ": " + c.command);
    const int parts_before = result.total_part_count();
    const Result r = run(c.command);
    ASSERT_TRUE(r.exited) << "killed by signal " << r.signal << "\n" << r.err;
    EXPECT_EQ(r.code, c.code) << r.err;
    EXPECT_EQ(r.err.find("Sanitizer"), std::string::npos) << r.err;
    EXPECT_EQ(r.err.find("runtime error"), std::string::npos) << r.err;
    ASSERT_FALSE(r.err.empty());
    std::string line = r.err;
    if (line.back() == '\n') line.pop_back();
    EXPECT_EQ(line.find('\n'), std::string::npos) << "more than one line:\n" << r.err;
    EXPECT_NE(line.find(c.culprit), std::string::npos) << "'" << line << "' does not name " << c.culprit;
    std::size_t after = line.find(c.culprit);
    for (const std::string& other : c.referred) {
      after = line.find(other, after == std::string::npos ? 0 : after + 1);
      EXPECT_NE(after, std::string::npos) << "'" << line << "' does not name " << other << " after " << c.culprit;
    }
    if (result.total_part_count() == parts_before) ++passed;
  }
  // A refused run writes nothing.
  for (const char* name : {"built.veoct", "g.nrrd", "m.nrrd", "p.json", "x.veoct"})
    EXPECT_FALSE(fs::exists(at(name))) << name << " was written by a failing run";
  EXPECT_FALSE(fs::exists(at("out")) && !fs::is_empty(at("out"))) << "a refused render wrote frames";
  std::printf("hostile inputs: %d of %zu cases passed\n", passed, table.size());
}

TEST(HostileInputTable, HoldsAtLeastFortyCases) {
  const std::size_t n = volume_cases().size() + labels_and_octree_cases().size() + json_cases().size() +
                        command_line_cases().size();
  EXPECT_GE(n, 40u);
  std::printf("hostile inputs: %zu cases in all\n", n);
}

// The control: the good inputs the cases start from do work, so each refusal is the changed input's doing.
TEST_F(HostileInput, TheGoodInputsWork) {
  for (const std::string& command :
       {octree("--output ok.veoct"), render("--output ok/frame_%04d.png"),
        render("--output ok/aa_%04d.png --samples 4 --behind-wall ok/behind_%04d.exr --scene scene-composite.json"),
        std::string("vesegment markers --input ct.nrrd --markers markers.json --output ok-markers.nrrd"),
        std::string("vepath --keyframes keyframes.json --frames 10 --output ok-path.json")}) {
    const Result r = run(command);
    EXPECT_EQ(r.code, 0) << command << "\n" << r.err;
  }
  EXPECT_TRUE(fs::exists(at("ok/frame_0002.png")));
  EXPECT_TRUE(fs::exists(at("ok/aa_0002.png")));
  EXPECT_TRUE(fs::exists(at("ok/behind_0002.exr")));
}

TEST_F(HostileInput, MalformedVolumes) { check(volume_cases()); }
TEST_F(HostileInput, MismatchedLabelsAndDamagedOctrees) { check(labels_and_octree_cases()); }
TEST_F(HostileInput, MalformedAndOutOfRangeJson) { check(json_cases()); }
TEST_F(HostileInput, CommandLineMistakesAndOverwrites) { check(command_line_cases()); }

}  // namespace
