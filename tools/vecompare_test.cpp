// vecompare end to end: every number and exit code against idiff on the committed pairs, and the modes,
// sequences, outputs and error paths.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "io/image_io.h"
#include "vecompare_testing.h"

namespace fs = std::filesystem;

namespace {

using namespace ve::vecompare_testing;

struct PairCase {
  const char* a;
  const char* b;
};

const PairCase kPairs[] = {
    {"rgb8_ref.png", "rgb8_same.png"},
    {"rgb8_ref.png", "rgb8_onepixel.png"},
    {"rgb8_ref.png", "rgb8_noisy.png"},
    {"rgb8_ref.png", "rgb8_shifted.png"},
    {"rgba8_ref.png", "rgba8_noisy.png"},
    {"grey16_ref.png", "grey16_noisy.png"},
    {"rgb16_ref.tif", "rgb16_noisy.tif"},
    {"hdr_ref.exr", "hdr_noisy.exr"},
    {"hdr_rgba_ref.exr", "hdr_rgba_shifted.exr"},
    {"nonfinite_a.exr", "nonfinite_b.exr"},
    {"depth_ref.exr", "depth_near.exr"},
    {"depth_ref.exr", "depth_holes.exr"},
    {"ids_ref.png", "ids_changed.png"},
    {"seq_a/frame_0003.png", "seq_b/frame_0003.png"},
};

// idiff's spellings; vecompare takes them as they are.
const char* const kThresholds[] = {
    "",
    "-fail 0.004",
    "-fail 0.00392156884",
    "-fail 0.02 -warn 0.004 -failpercent 1",
    "-warn 0.001 -fail 0.1",
    "-fail 0.004 -warn 0.002 -failpercent 50 -warnpercent 10",
    "-allowfailures 5",
    "-fail 0.001 -failpercent 100 -hardfail 0.05",
    "-fail 0.001 -failpercent 100 -warnpercent 100 -hardwarn 0.01",
    "-failrelative 0.02 -warnrelative 0.01 -failpercent 20",
    "-fail 0.05 -warn 0.01 -failpercent 30 -warnpercent 5 -allowfailures 2",
};

class AgainstIdiff : public ::testing::TestWithParam<std::tuple<int, int>> {};

TEST_P(AgainstIdiff, SameNumbersAndExitCode) {
  if (!have_idiff()) GTEST_SKIP() << "idiff (openimageio-tools, installed by make deps) is not on PATH";
  const PairCase& pc = kPairs[std::get<0>(GetParam())];
  const std::string thresholds = kThresholds[std::get<1>(GetParam())];
  const std::string a = quote(kImages + pc.a), b = quote(kImages + pc.b);
  TempDir tmp;
  const RunResult idiff = run("idiff -v " + thresholds + " " + a + " " + b);
  const RunResult ours = vecompare(thresholds + " --json " + quote(tmp.file("r.json")) + " " + a + " " + b);
  SCOPED_TRACE(std::string(pc.a) + " vs " + pc.b + " [" + thresholds + "]\nidiff:\n" + idiff.out + "\nvecompare:\n" +
               ours.out + ours.err);
  expect_same_report(idiff, ours, nlohmann::json::parse(slurp(tmp.file("r.json"))));
}

std::string case_name(const ::testing::TestParamInfo<std::tuple<int, int>>& info) {
  std::string name = kPairs[std::get<0>(info.param)].b;
  for (char& c : name)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return name + "_t" + std::to_string(std::get<1>(info.param));
}

// Every pair with idiff's defaults; every threshold set on pairs that between them cover 8 and 16 bit, alpha,
// float and non-finite values (each run starts two processes, and OpenImageIO takes a while to load).
INSTANTIATE_TEST_SUITE_P(AllPairs, AgainstIdiff,
                         ::testing::Combine(::testing::Range(0, static_cast<int>(std::size(kPairs))),
                                            ::testing::Values(0)),
                         case_name);
INSTANTIATE_TEST_SUITE_P(AllThresholds, AgainstIdiff,
                         ::testing::Combine(::testing::Values(2, 4, 6, 7, 9),
                                            ::testing::Range(1, static_cast<int>(std::size(kThresholds)))),
                         case_name);

nlohmann::json json_of(const std::string& args) {
  TempDir tmp;
  const RunResult r = vecompare("-q --json " + quote(tmp.file("r.json")) + " " + args);
  EXPECT_TRUE(r.out.empty()) << r.out;
  return nlohmann::json::parse(slurp(tmp.file("r.json")));
}

}  // namespace

TEST(Vecompare, HelpAndVersion) {
  const RunResult help = vecompare("--help");
  EXPECT_EQ(help.code, 0);
  for (const char* word : {"alpha", "SSIM", "7x7", "Exit codes", "--depth-tolerance-mm", "--exact", "--sheet", "--csv",
                           "--strict-size", "union", "data window"})
    EXPECT_NE(help.out.find(word), std::string::npos) << word;
  const RunResult version = vecompare("--version");
  EXPECT_EQ(version.code, 0);
  EXPECT_NE(version.out.find(VE_VERSION), std::string::npos);
}

TEST(Vecompare, CommandLineErrorsNeverPass) {
  EXPECT_EQ(vecompare("--bogus a b").code, 2);
  EXPECT_EQ(vecompare(quote(kImages + "rgb8_ref.png")).code, 2);
  EXPECT_EQ(vecompare("--exact --depth-tolerance-mm 1 " + quote(kImages + "ids_ref.png") + " " +
                      quote(kImages + "ids_ref.png"))
                .code,
            2);
}

TEST(Vecompare, MissingAndUnreadableFiles) {
  TempDir tmp;
  const RunResult missing = vecompare(quote(kImages + "rgb8_ref.png") + " " + quote(tmp.file("nope.png")));
  EXPECT_EQ(missing.code, 4);
  EXPECT_NE(missing.err.find(tmp.file("nope.png")), std::string::npos) << missing.err;
  EXPECT_EQ(std::count(missing.err.begin(), missing.err.end(), '\n'), 1) << missing.err;
  { std::ofstream(tmp.file("junk.png")) << "this is not a PNG"; }
  const RunResult junk = vecompare(quote(tmp.file("junk.png")) + " " + quote(kImages + "rgb8_ref.png"));
  EXPECT_EQ(junk.code, 4);
  EXPECT_NE(junk.err.find(tmp.file("junk.png")), std::string::npos) << junk.err;
  EXPECT_EQ(std::count(junk.err.begin(), junk.err.end(), '\n'), 1) << junk.err;
}

// As idiff: compared over the union and failed (vecompare_mismatch_test holds the numbers against idiff's); with
// --strict-size, refused with exit 3.
TEST(Vecompare, DifferentSizesOrChannels) {
  const std::string sizes = quote(kImages + "rgb8_ref.png") + " " + quote(kImages + "rgb8_small.png");
  const RunResult size = vecompare(sizes);
  EXPECT_EQ(size.code, 2) << size.err;
  EXPECT_TRUE(size.err.empty()) << size.err;
  EXPECT_NE(size.out.find("sizes differ"), std::string::npos) << size.out;
  const auto j = json_of(sizes);
  EXPECT_EQ(j["size_mismatch"], true);
  EXPECT_EQ(j["result"], "failure");
  EXPECT_EQ(j["width"], 96);
  EXPECT_EQ(j["b_window"]["width"], 64);
  EXPECT_EQ(j["b_window"]["height"], 48);
  EXPECT_EQ(json_of(quote(kImages + "rgb8_ref.png") + " " + quote(kImages + "rgb8_same.png"))["size_mismatch"], false);

  const RunResult strict = vecompare("--strict-size " + sizes);
  EXPECT_EQ(strict.code, 3);
  EXPECT_TRUE(strict.out.empty()) << strict.out;
  EXPECT_NE(strict.err.find("rgb8_small.png"), std::string::npos) << strict.err;
  EXPECT_NE(strict.err.find("64 x 48"), std::string::npos) << strict.err;
  EXPECT_EQ(std::count(strict.err.begin(), strict.err.end(), '\n'), 1) << strict.err;
  const std::string channels = quote(kImages + "rgb8_ref.png") + " " + quote(kImages + "rgba8_ref.png");
  EXPECT_EQ(vecompare("-q " + channels).code, 2);
  EXPECT_EQ(vecompare("-q --strict-size " + channels).code, 3);
  EXPECT_EQ(vecompare("-q --strict-size " + quote(kImages + "rgb8_ref.png") + " " + quote(kImages + "rgb8_same.png"))
                .code,
            0);
}

TEST(Vecompare, JsonHasTheDocumentedKeys) {
  const auto j = json_of(quote(kImages + "rgb8_ref.png") + " " + quote(kImages + "rgb8_onepixel.png"));
  for (const char* key : {"mean_error", "rms_error", "psnr", "max_error", "max_error_pixel", "max_error_channel",
                          "warn_pixels", "warn_percent", "fail_pixels", "fail_percent", "ssim", "result"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_EQ(j["max_error_pixel"], nlohmann::json::array({37, 21}));
  EXPECT_EQ(j["max_error_channel"], 1);
  EXPECT_EQ(j["max_error_channel_name"], "G");
  EXPECT_EQ(j["fail_pixels"], 1);
  EXPECT_EQ(j["result"], "failure");
  EXPECT_GT(j["ssim"].get<double>(), 0.99);
  EXPECT_LT(j["ssim"].get<double>(), 1.0);
  const auto same = json_of(quote(kImages + "rgb8_ref.png") + " " + quote(kImages + "rgb8_same.png"));
  EXPECT_EQ(same["result"], "ok");
  EXPECT_TRUE(same["psnr"].is_null());
  EXPECT_EQ(same["ssim"], 1.0);
}

TEST(Vecompare, DoubleDashAndIdiffSpellingsAgree) {
  const std::string pair = quote(kImages + "rgb8_ref.png") + " " + quote(kImages + "rgb8_noisy.png");
  const RunResult one = vecompare("-fail 0.01 -failpercent 10 " + pair);
  const RunResult two = vecompare("--fail 0.01 --failpercent 10 " + pair);
  EXPECT_EQ(one.code, two.code);
  EXPECT_EQ(one.out, two.out);
  EXPECT_NE(one.out.find("over 0.01"), std::string::npos);
}

TEST(Vecompare, DifferencePictures) {
  TempDir tmp;
  const std::string pair = quote(kImages + "rgb8_ref.png") + " " + quote(kImages + "rgb8_onepixel.png");
  ASSERT_EQ(vecompare("-q --diff " + quote(tmp.file("d.png")) + " " + pair).code, 2);
  const ve::Image d = ve::read_image(tmp.file("d.png"));
  ASSERT_EQ(d.width, 96);
  ASSERT_EQ(d.height, 64);
  ASSERT_EQ(d.channels, 3);
  EXPECT_FLOAT_EQ(d.at(37, 21, 0), 252 / 255.0f);  // the largest difference: top of the ramp
  EXPECT_FLOAT_EQ(d.at(37, 21, 2), 164 / 255.0f);
  EXPECT_FLOAT_EQ(d.at(0, 0, 2), 4 / 255.0f);  // no difference: bottom
  // A float format gets idiff's raw difference, A - B, times --scale.
  ASSERT_EQ(vecompare("-q --scale 2 -o " + quote(tmp.file("d.exr")) + " " + pair).code, 2);
  const ve::Image raw = ve::read_image(tmp.file("d.exr"));
  const ve::Image ra = ve::read_image(kImages + "rgb8_ref.png"), rb = ve::read_image(kImages + "rgb8_onepixel.png");
  EXPECT_FLOAT_EQ(raw.at(37, 21, 1), 2 * (ra.at(37, 21, 1) - rb.at(37, 21, 1)));
  EXPECT_EQ(raw.at(5, 5, 0), 0.0f);
  ASSERT_EQ(vecompare("-q --abs -o " + quote(tmp.file("abs.exr")) + " " + pair).code, 2);
  EXPECT_GT(ve::read_image(tmp.file("abs.exr")).at(37, 21, 1), 0.0f);
}

TEST(Vecompare, RefusesToOverwriteAnInput) {
  TempDir tmp;
  fs::copy_file(kImages + "rgb8_ref.png", tmp.file("a.png"));
  const std::string before = slurp(tmp.file("a.png"));
  const RunResult r = vecompare("--diff " + quote(tmp.file("a.png")) + " " + quote(tmp.file("a.png")) + " " +
                                quote(kImages + "rgb8_noisy.png"));
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(slurp(tmp.file("a.png")), before);
}

TEST(Vecompare, DepthMode) {
  const std::string ref = quote(kImages + "depth_ref.exr");
  const auto near_ok = json_of("--depth-tolerance-mm 0.05 " + ref + " " + quote(kImages + "depth_near.exr"));
  EXPECT_EQ(near_ok["result"], "ok");
  EXPECT_EQ(near_ok["fail_pixels"], 0);
  EXPECT_TRUE(near_ok["ssim"].is_null());
  const auto near_tight = json_of("--depth-tolerance-mm 0.01 " + ref + " " + quote(kImages + "depth_near.exr"));
  EXPECT_EQ(near_tight["result"], "failure");
  const auto holes = json_of("--depth-tolerance-mm 0.05 " + ref + " " + quote(kImages + "depth_holes.exr"));
  EXPECT_EQ(holes["result"], "failure");
  EXPECT_EQ(holes["fail_pixels"], 8);  // 5 lost hits and 3 new ones
  EXPECT_EQ(holes["nonfinite_mismatch_pixels"], 8);
  EXPECT_TRUE(holes["max_error"].is_null());  // infinite
  const RunResult allowed =
      vecompare("-q --allowfailures 8 --depth-tolerance-mm 0.05 " + ref + " " + quote(kImages + "depth_holes.exr"));
  EXPECT_EQ(allowed.code, 0);
}

TEST(Vecompare, ExactMode) {
  const std::string ids = quote(kImages + "ids_ref.png");
  const auto changed = json_of("--exact --allowfailures 10 " + ids + " " + quote(kImages + "ids_changed.png"));
  EXPECT_EQ(changed["result"], "failure");
  EXPECT_EQ(changed["fail_pixels"], 3);
  EXPECT_EQ(vecompare("-q --exact " + ids + " " + ids).code, 0);
}

TEST(Vecompare, SequencesOfFolders) {
  TempDir tmp;
  const RunResult r =
      vecompare("--json " + quote(tmp.file("s.json")) + " --csv " + quote(tmp.file("s.csv")) + " --sheet " +
                quote(tmp.file("sheet.png")) + " " + quote(kImages + "seq_a") + " " + quote(kImages + "seq_b"));
  EXPECT_EQ(r.code, 2) << r.out << r.err;  // frame 3 is shifted
  for (const char* name : {"frame_0001.png", "frame_0002.png", "frame_0003.png", "frame_0004.png"})
    EXPECT_NE(r.out.find(name), std::string::npos) << name;
  EXPECT_NE(r.out.find("4 frames"), std::string::npos) << r.out;
  const auto j = nlohmann::json::parse(slurp(tmp.file("s.json")));
  EXPECT_EQ(j["result"], "failure");
  ASSERT_EQ(j["frames"].size(), 4u);
  EXPECT_EQ(j["frames"][0]["frame"], "frame_0001.png");
  EXPECT_EQ(j["frames"][0]["result"], "ok");
  EXPECT_EQ(j["frames"][1]["fail_pixels"], 1);
  // Each frame's numbers are exactly those of comparing that pair alone.
  for (int i = 0; i < 4; ++i) {
    const std::string name = j["frames"][i]["frame"];
    auto alone = json_of(quote(kImages + "seq_a/" + name) + " " + quote(kImages + "seq_b/" + name));
    auto frame = j["frames"][i];
    for (const char* key : {"mean_error", "rms_error", "psnr", "max_error", "max_error_pixel", "fail_pixels",
                            "warn_pixels", "ssim", "result"})
      EXPECT_EQ(frame[key], alone[key]) << name << " " << key;
  }
  const std::string csv = slurp(tmp.file("s.csv"));
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 5) << csv;
  EXPECT_EQ(csv.rfind("frame,a,b,result,mean_error", 0), 0u) << csv;
  const ve::Image sheet = ve::read_image(tmp.file("sheet.png"));
  EXPECT_EQ(sheet.width, 3 * 192 + 4 * 4);
  EXPECT_GT(sheet.height, 4 * (192 * 32 / 48));  // four frames, worst first, each A | B | difference
}

TEST(Vecompare, SequencesOfPatterns) {
  TempDir tmp;
  const RunResult r =
      vecompare("-q --json " + quote(tmp.file("p.json")) + " " + quote(kImages + "seq_a/frame_%04d.png") + " " +
                quote(kImages + "seq_b/frame_%04d.png"));
  EXPECT_EQ(r.code, 2) << r.err;
  const auto j = nlohmann::json::parse(slurp(tmp.file("p.json")));
  ASSERT_EQ(j["frames"].size(), 4u);
  EXPECT_EQ(j["frames"][2]["result"], "failure");
  // Lenient thresholds: worst frame becomes OK, so does the whole run.
  EXPECT_EQ(vecompare("-q --fail 1 " + quote(kImages + "seq_a/frame_%04d.png") + " " +
                      quote(kImages + "seq_b/frame_%04d.png"))
                .code,
            0);
}

TEST(Vecompare, SequenceWithAMissingFrame) {
  TempDir tmp;
  fs::create_directories(tmp.path() / "b");
  for (const char* n : {"frame_0001.png", "frame_0002.png", "frame_0003.png"})
    fs::copy_file(kImages + "seq_a/" + n, tmp.path() / "b" / n);
  const RunResult r = vecompare("--json " + quote(tmp.file("m.json")) + " --diff " + quote(tmp.file("diffs")) + " " +
                                quote(kImages + "seq_a") + " " + quote(tmp.file("b")));
  EXPECT_EQ(r.code, 4);
  EXPECT_NE(r.out.find("missing in"), std::string::npos) << r.out;
  const auto j = nlohmann::json::parse(slurp(tmp.file("m.json")));
  EXPECT_EQ(j["frames"][3]["result"], "file_error");
  EXPECT_EQ(j["frames"][0]["result"], "ok");
  EXPECT_TRUE(fs::exists(tmp.file("diffs/frame_0001.png")));
  EXPECT_FALSE(fs::exists(tmp.file("diffs/frame_0004.png")));
}

TEST(Vecompare, FileAgainstFolderUsesTheSameName) {
  const RunResult r = vecompare("-q " + quote(kImages + "seq_a/frame_0002.png") + " " + quote(kImages + "seq_b"));
  EXPECT_EQ(r.code, 2);
  const RunResult ok = vecompare("-q " + quote(kImages + "seq_a/frame_0001.png") + " " + quote(kImages + "seq_b"));
  EXPECT_EQ(ok.code, 0);
}
