// vecompare and the real idiff side by side on odd pairs, made here in a temporary folder: sizes that differ in
// width, in height and in both, data windows apart, channel counts 1, 2, 3 and 4 against each other, 8-bit,
// 16-bit, half and float samples, identical pixels of different sizes, and missing and unreadable files. The
// exit codes and every printed number must be idiff's (to its printed precision), and so must the pixel of the
// largest error and the values there.
#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "io/image_io.h"
#include "vecompare_testing.h"

namespace fs = std::filesystem;

namespace {

using namespace ve::vecompare_testing;

// Sample values in file coordinates, so that two images of one pattern agree wherever both have a pixel.
float ramp(int x, int y, int c) {
  return std::fmod(0.013f * static_cast<float>(x) + 0.029f * static_cast<float>(y) + 0.31f * static_cast<float>(c),
                   1.0f);
}
float waves(int x, int y, int c) {
  return 0.5f + 0.45f * std::sin(0.21f * static_cast<float>(x) - 0.17f * static_cast<float>(y) + static_cast<float>(c));
}
float hdr(int x, int y, int c) { return 4.0f * ramp(x, y, c) - 0.75f; }  // negative and above 1: float files only

struct ImageFile {
  std::string name;  // its extension picks the format
  int width, height, channels;
  OIIO::TypeDesc type;
  float (*pattern)(int, int, int);
  int x0 = 0, y0 = 0;  // the data window's first pixel: OpenEXR keeps it
};

void write_image_file(const std::string& path, const ImageFile& f) {
  OIIO::ImageSpec spec(f.width, f.height, f.channels, f.type);
  spec.x = f.x0;
  spec.y = f.y0;
  spec.full_x = spec.full_y = 0;
  std::vector<float> pixels(static_cast<std::size_t>(f.width) * f.height * f.channels);
  for (int y = 0; y < f.height; ++y)
    for (int x = 0; x < f.width; ++x)
      for (int c = 0; c < f.channels; ++c)
        pixels[(static_cast<std::size_t>(y) * f.width + x) * f.channels + c] = f.pattern(x + f.x0, y + f.y0, c);
  auto out = OIIO::ImageOutput::create(path);
  ASSERT_TRUE(out) << path;
  ASSERT_TRUE(out->open(path, spec)) << out->geterror();
  ASSERT_TRUE(out->write_image(OIIO::TypeFloat, pixels.data())) << out->geterror();
  ASSERT_TRUE(out->close());
}

const OIIO::TypeDesc kU8 = OIIO::TypeDesc::UINT8, kU16 = OIIO::TypeDesc::UINT16, kHalf = OIIO::TypeDesc::HALF,
                     kFloat = OIIO::TypeDesc::FLOAT;

struct OddPair {
  const char* name;
  ImageFile a, b;
  const char* thresholds = "";
};

const OddPair kOddPairs[] = {
    // Sizes (the issue's own case first: B lower than A)
    {"height", {"base.png", 128, 96, 3, kU8, ramp}, {"short.png", 128, 50, 3, kU8, waves}},
    {"height_a_smaller", {"short.png", 128, 50, 3, kU8, waves}, {"base.png", 128, 96, 3, kU8, ramp}},
    {"width", {"base.png", 128, 96, 3, kU8, ramp}, {"narrow.png", 100, 96, 3, kU8, waves}},
    {"both", {"base.png", 128, 96, 3, kU8, ramp}, {"small.png", 90, 70, 3, kU8, waves}},
    {"crossing", {"wide.png", 160, 40, 3, kU8, waves}, {"base.png", 128, 96, 3, kU8, ramp}},
    {"identical_pixels_b_cropped", {"base.png", 128, 96, 3, kU8, ramp}, {"base_top.png", 128, 50, 3, kU8, ramp}},
    {"identical_pixels_a_cropped", {"base_corner.png", 64, 48, 3, kU8, ramp}, {"base.png", 128, 96, 3, kU8, ramp}},
    {"identical_same_size", {"base.png", 128, 96, 3, kU8, ramp}, {"base_again.png", 128, 96, 3, kU8, ramp}},
    // Channel counts
    {"grey_rgb", {"grey.png", 64, 48, 1, kU8, ramp}, {"rgb.png", 64, 48, 3, kU8, ramp}},
    {"rgb_grey", {"rgb.png", 64, 48, 3, kU8, ramp}, {"grey.png", 64, 48, 1, kU8, ramp}},
    {"grey_rgba", {"grey.png", 64, 48, 1, kU8, ramp}, {"rgba.png", 64, 48, 4, kU8, waves}},
    {"rgba_grey", {"rgba.png", 64, 48, 4, kU8, waves}, {"grey.png", 64, 48, 1, kU8, ramp}},
    {"rgb_rgba", {"rgb.png", 64, 48, 3, kU8, ramp}, {"rgba_ramp.png", 64, 48, 4, kU8, ramp}},
    {"rgba_rgb_smaller", {"rgba.png", 64, 48, 4, kU8, waves}, {"rgb_small.png", 40, 30, 3, kU8, ramp}},
    {"grey_alpha_rgba", {"grey_alpha.png", 64, 48, 2, kU8, waves}, {"rgba.png", 64, 48, 4, kU8, waves}},
    // Sample types
    {"grey16_rgb16", {"grey16.png", 64, 48, 1, kU16, waves}, {"rgb16_small.png", 50, 40, 3, kU16, waves}},
    {"rgb16_tif_rgb8", {"rgb16.tif", 64, 48, 3, kU16, ramp}, {"rgb.png", 64, 48, 3, kU8, ramp}},
    {"rgb16_rgba8", {"rgb16_png.png", 64, 48, 3, kU16, waves}, {"rgba8_wide.png", 80, 40, 4, kU8, waves}},
    {"float_rgb_rgba", {"rgb_float.exr", 64, 48, 3, kFloat, hdr}, {"rgba_float.exr", 48, 60, 4, kFloat, hdr}},
    {"half_float", {"half.exr", 64, 48, 3, kHalf, waves}, {"float_small.exr", 64, 30, 3, kFloat, waves}},
    {"float_grey_rgb8", {"grey_float.exr", 70, 50, 1, kFloat, hdr}, {"rgb.png", 64, 48, 3, kU8, ramp}},
    // Data windows (OpenEXR): the images lie where their windows say
    {"window_offset", {"offset.exr", 64, 48, 3, kFloat, ramp, 10, 5}, {"at_zero.exr", 64, 48, 3, kFloat, ramp}},
    {"windows_apart", {"negative.exr", 64, 48, 3, kHalf, waves, -3, -2},
     {"offset.exr", 64, 48, 3, kFloat, ramp, 10, 5}},
    {"same_window_off_zero", {"offset.exr", 64, 48, 3, kFloat, ramp, 10, 5},
     {"offset_waves.exr", 64, 48, 3, kFloat, waves, 10, 5}},
    {"window_inside", {"at_zero.exr", 64, 48, 3, kFloat, ramp}, {"inside.exr", 32, 16, 3, kFloat, ramp, 16, 8}},
    // Thresholds, with percentages of A's pixels that pass 100%
    {"a_smaller_failpercent_150", {"short.png", 128, 50, 3, kU8, waves}, {"base.png", 128, 96, 3, kU8, ramp},
     "-failpercent 150"},
    {"a_smaller_failpercent_250", {"short.png", 128, 50, 3, kU8, waves}, {"base.png", 128, 96, 3, kU8, ramp},
     "-failpercent 250 -warnpercent 100"},
    {"cropped_allowfailures", {"base.png", 128, 96, 3, kU8, ramp}, {"base_top.png", 128, 50, 3, kU8, ramp},
     "-allowfailures 5888"},
    {"cropped_lenient", {"base.png", 128, 96, 3, kU8, ramp}, {"base_top.png", 128, 50, 3, kU8, ramp},
     "-fail 0.9 -warn 0.1 -warnpercent 10"},
    {"channels_hardfail", {"rgb.png", 64, 48, 3, kU8, ramp}, {"rgba_ramp.png", 64, 48, 4, kU8, ramp},
     "-fail 0.5 -failpercent 100 -hardfail 0.9"},
};

class OddPairs : public ::testing::TestWithParam<int> {
 protected:
  static void SetUpTestSuite() { dir_ = new TempDir(); }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  // Each pair its own folder: the same name may stand for different images in different pairs.
  static std::string make(const std::string& pair, const ImageFile& f) {
    const fs::path folder = dir_->path() / pair;
    fs::create_directories(folder);
    const std::string path = (folder / f.name).string();
    if (!fs::exists(path)) write_image_file(path, f);
    return path;
  }
  static TempDir* dir_;
};

TempDir* OddPairs::dir_ = nullptr;

TEST_P(OddPairs, SameReportAndExitCodeAsIdiff) {
  if (!have_idiff()) GTEST_SKIP() << "idiff (openimageio-tools, installed by make deps) is not on PATH";
  const OddPair& p = kOddPairs[GetParam()];
  const std::string a = make(p.name, p.a), b = make(p.name, p.b);
  if (::testing::Test::HasFatalFailure()) return;
  // Relative names, as a user types them: both tools print them.
  const std::string folder = quote((dir_->path() / p.name).string());
  const std::string names = quote(p.a.name) + " " + quote(p.b.name);
  const RunResult idiff = run("cd " + folder + " && idiff -v " + p.thresholds + " " + names);
  const RunResult ours = run("cd " + folder + " && " + quote(kVecompare) + " " + p.thresholds +
                             " --json report.json " + names);
  SCOPED_TRACE(std::string(p.name) + " [" + p.thresholds + "]\nidiff:\n" + idiff.out + idiff.err + "\nvecompare:\n" +
               ours.out + ours.err);
  const nlohmann::json j = nlohmann::json::parse(slurp((dir_->path() / p.name / "report.json").string()));
  fs::remove(dir_->path() / p.name / "report.json");
  expect_same_report(idiff, ours, j);
  EXPECT_TRUE(ours.err.empty());
  const bool differ = p.a.width != p.b.width || p.a.height != p.b.height || p.a.channels != p.b.channels ||
                      p.a.x0 != p.b.x0 || p.a.y0 != p.b.y0;
  EXPECT_EQ(j["size_mismatch"], differ);
  EXPECT_EQ(ours.out.find("sizes differ") != std::string::npos, differ);
}

std::string odd_pair_name(const ::testing::TestParamInfo<int>& info) { return kOddPairs[info.param].name; }

INSTANTIATE_TEST_SUITE_P(Idiff, OddPairs, ::testing::Range(0, static_cast<int>(std::size(kOddPairs))),
                         odd_pair_name);

// Files that cannot be compared: the same exit code as idiff (4), no report, and one line naming the file.
TEST(OddFiles, MissingAndUnreadableAsIdiff) {
  if (!have_idiff()) GTEST_SKIP() << "idiff is not on PATH";
  TempDir tmp;
  write_image_file(tmp.file("good.png"), {"good.png", 32, 24, 3, kU8, ramp});
  { std::ofstream(tmp.file("not-an-image.png")) << "this is not a PNG"; }
  { std::ofstream(tmp.file("empty.exr")); }
  struct FileCase {
    const char *a, *b, *culprit;
  };
  const FileCase cases[] = {
      {"good.png", "missing.png", "missing.png"},
      {"missing.png", "good.png", "missing.png"},
      {"good.png", "not-an-image.png", "not-an-image.png"},
      {"not-an-image.png", "good.png", "not-an-image.png"},
      {"good.png", "empty.exr", "empty.exr"},
  };
  for (const FileCase& c : cases) {
    const std::string names = quote(tmp.file(c.a)) + " " + quote(tmp.file(c.b));
    const RunResult idiff = run("idiff -v " + names);
    const RunResult ours = vecompare(names);
    SCOPED_TRACE(std::string(c.a) + " vs " + c.b + "\nidiff:\n" + idiff.out + idiff.err + "\nvecompare:\n" + ours.out +
                 ours.err);
    EXPECT_EQ(idiff.code, 4);
    EXPECT_EQ(ours.code, idiff.code);
    EXPECT_TRUE(parse_report(ours.out).mean.empty());
    EXPECT_NE(ours.err.find(c.culprit), std::string::npos);
    EXPECT_EQ(std::count(ours.err.begin(), ours.err.end(), '\n'), 1);
  }
}

// A multi-part OpenEXR file: both compare its first part and say so in the same words.
TEST(OddFiles, MultiPartFileComparesItsFirstPartAsIdiff) {
  if (!have_idiff()) GTEST_SKIP() << "idiff is not on PATH";
  TempDir tmp;
  write_image_file(tmp.file("single.exr"), {"single.exr", 32, 24, 3, kFloat, ramp});
  write_image_file(tmp.file("second.exr"), {"second.exr", 32, 24, 1, kHalf, waves});  // one display window
  // oiiotool comes with idiff (openimageio-tools).
  const RunResult made = run("oiiotool " + quote(tmp.file("single.exr")) + " " + quote(tmp.file("second.exr")) +
                             " --siappend -o " + quote(tmp.file("multi.exr")));
  ASSERT_EQ(made.code, 0) << made.err;
  const auto note = [](const std::string& text) {
    const std::size_t at = text.find("Only compared the first subimage");
    return at == std::string::npos ? std::string() : text.substr(at, text.find('\n', at) - at);
  };
  for (const std::string& names : {quote(tmp.file("multi.exr")) + " " + quote(tmp.file("single.exr")),
                                  quote(tmp.file("single.exr")) + " " + quote(tmp.file("multi.exr"))}) {
    const RunResult idiff = run("idiff -v " + names), ours = vecompare(names);
    SCOPED_TRACE("idiff:\n" + idiff.out + "\nvecompare:\n" + ours.out + ours.err);
    EXPECT_EQ(idiff.code, 0);
    EXPECT_EQ(ours.code, idiff.code);
    EXPECT_FALSE(note(idiff.out).empty());
    EXPECT_EQ(note(ours.out), note(idiff.out));
  }
}

// Where vecompare parts from idiff on purpose: a damaged file that OpenImageIO opens but cannot decode. idiff
// (through its ImageCache) reads the missing pixels as black, so a truncated frame passes against a black
// reference; vecompare refuses the file, as for any unreadable one.
TEST(OddFiles, DamagedFileIsUnreadableNotBlack) {
  TempDir tmp;
  write_image_file(tmp.file("black.png"), {"black.png", 128, 96, 3, kU8, [](int, int, int) { return 0.0f; }});
  write_image_file(tmp.file("frame.png"), {"frame.png", 128, 96, 3, kU8, waves});
  const std::string whole = slurp(tmp.file("frame.png"));
  { std::ofstream(tmp.file("cut.png"), std::ios::binary) << whole.substr(0, whole.size() / 2); }
  const RunResult r = vecompare(quote(tmp.file("black.png")) + " " + quote(tmp.file("cut.png")));
  EXPECT_EQ(r.code, 4) << r.out << r.err;
  EXPECT_NE(r.err.find("cut.png"), std::string::npos) << r.err;
}

// The difference pictures cover the union, heat map and raw A - B alike.
TEST(OddFiles, DifferencePicturesCoverTheUnion) {
  TempDir tmp;
  write_image_file(tmp.file("a.png"), {"a.png", 40, 30, 3, kU8, ramp});
  write_image_file(tmp.file("b.png"), {"b.png", 30, 36, 4, kU8, ramp});
  const std::string pair = quote(tmp.file("a.png")) + " " + quote(tmp.file("b.png"));
  ASSERT_EQ(vecompare("-q -o " + quote(tmp.file("heat.png")) + " " + pair).code, 2);
  ASSERT_EQ(vecompare("-q -o " + quote(tmp.file("raw.exr")) + " " + pair).code, 2);
  const ve::Image heat = ve::read_image(tmp.file("heat.png")), raw = ve::read_image(tmp.file("raw.exr"));
  EXPECT_EQ(heat.width, 40);
  EXPECT_EQ(heat.height, 36);
  EXPECT_EQ(raw.width, 40);
  EXPECT_EQ(raw.height, 36);
  EXPECT_EQ(raw.channels, 4);
  const ve::Image a = ve::read_image(tmp.file("a.png"));
  EXPECT_FLOAT_EQ(raw.at(35, 5, 1), a.at(35, 5, 1));  // B has no pixel there: A - 0
  EXPECT_EQ(raw.at(35, 33, 0), 0.0f);                 // neither has
}

// A sequence compares each frame as a pair does; --strict-size counts the frames it refuses.
TEST(OddFiles, SequencesWithAFrameOfAnotherSize) {
  TempDir tmp;
  fs::create_directories(tmp.path() / "a");
  fs::create_directories(tmp.path() / "b");
  for (const char* name : {"f_0001.png", "f_0002.png"})
    write_image_file((tmp.path() / "a" / name).string(), {name, 32, 24, 3, kU8, ramp});
  write_image_file((tmp.path() / "b" / "f_0001.png").string(), {"f_0001.png", 32, 24, 3, kU8, ramp});
  write_image_file((tmp.path() / "b" / "f_0002.png").string(), {"f_0002.png", 32, 20, 3, kU8, ramp});
  const std::string folders = quote(tmp.file("a")) + " " + quote(tmp.file("b"));
  const RunResult loose = vecompare("--json " + quote(tmp.file("loose.json")) + " " + folders);
  EXPECT_EQ(loose.code, 2) << loose.out << loose.err;
  const auto lj = nlohmann::json::parse(slurp(tmp.file("loose.json")));
  EXPECT_EQ(lj["frames"][0]["result"], "ok");
  EXPECT_EQ(lj["frames"][1]["result"], "failure");
  EXPECT_EQ(lj["frames"][1]["size_mismatch"], true);
  EXPECT_EQ(lj["frames"][1]["fail_pixels"], 32 * 4);
  const RunResult strict = vecompare("--strict-size --json " + quote(tmp.file("strict.json")) + " " + folders);
  EXPECT_EQ(strict.code, 3) << strict.out << strict.err;
  const auto sj = nlohmann::json::parse(slurp(tmp.file("strict.json")));
  EXPECT_EQ(sj["counts"]["size_mismatch"], 1);
  EXPECT_EQ(sj["frames"][1]["result"], "size_mismatch");
}

}  // namespace
