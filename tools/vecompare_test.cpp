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

namespace fs = std::filesystem;

namespace {

const std::string kImages = std::string(VE_TESTDATA_DIR) + "/images/";
const std::string kVecompare = std::string(VE_TOOLS_DIR) + "/vecompare";

class TempDir {
 public:
  TempDir() {
    path_ = fs::temp_directory_path() /
            ("ve_vecompare_test_" + std::to_string(::getpid()) + "_" + std::to_string(counter_++));
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  std::string file(const std::string& name) const { return (path_ / name).string(); }
  const fs::path& path() const { return path_; }

 private:
  static inline int counter_ = 0;
  fs::path path_;
};

std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

std::string quote(const std::string& s) {
  std::string r = "'";
  for (char c : s) r += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return r + "'";
}

struct RunResult {
  int code = -1;
  std::string out, err;
};

RunResult run(const std::string& command) {
  TempDir tmp;
  const std::string out = tmp.file("out"), err = tmp.file("err");
  const int status = std::system((command + " >" + quote(out) + " 2>" + quote(err) + " </dev/null").c_str());
  RunResult r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}

RunResult vecompare(const std::string& args) { return run(quote(kVecompare) + " " + args); }

bool have_idiff() { return std::system("command -v idiff >/dev/null 2>&1") == 0; }

// The lines idiff -v prints, as text, and the same lines from vecompare.
struct Report {
  std::string mean, rms, psnr, max;
  std::string where;  // "(x, y, C)" or empty
  std::string values;
  std::vector<std::string> counts;  // "N pixels (P%) over T", warn then fail
  std::string verdict;
};

bool is_count_line(const std::string& line) {
  std::size_t i = 2;
  while (i < line.size() && std::isdigit(static_cast<unsigned char>(line[i]))) ++i;
  return line.rfind("  ", 0) == 0 && i > 2 && line.compare(i, 9, " pixels (") == 0 &&
         line.find("%) over ", i) != std::string::npos;
}

Report parse_report(const std::string& text) {
  Report r;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("  Mean error = ", 0) == 0) r.mean = line.substr(15);
    if (line.rfind("  RMS error = ", 0) == 0) r.rms = line.substr(14);
    if (line.rfind("  Peak SNR = ", 0) == 0) r.psnr = line.substr(13);
    if (line.rfind("  Max error  = ", 0) == 0) {
      const std::string rest = line.substr(15);
      const std::size_t at = rest.find(" @ ");
      r.max = rest.substr(0, at);
      if (at != std::string::npos) {
        const std::size_t close = rest.find(")  values are ", at);
        r.where = rest.substr(at + 3, close == std::string::npos ? std::string::npos : close + 1 - (at + 3));
        if (close != std::string::npos) r.values = rest.substr(close + 14);
      }
    }
    if (is_count_line(line)) r.counts.push_back(line);
    if (line == "PASS" || line == "WARNING" || line == "FAILURE") r.verdict = line;
  }
  return r;
}

// `ours` at full precision agrees with idiff's 6-significant-digit `printed` when it rounds to it.
::testing::AssertionResult agrees(const std::string& what, const std::string& printed, const nlohmann::json& ours,
                                  const std::string& ours_printed) {
  if (printed == "inf" || printed == "nan" || printed == "-inf" || printed == "-nan") {
    if (ours_printed == printed || (printed == "-nan" && ours_printed == "nan")) return ::testing::AssertionSuccess();
    return ::testing::AssertionFailure() << what << ": idiff " << printed << ", vecompare " << ours_printed;
  }
  if (!ours.is_number())
    return ::testing::AssertionFailure() << what << ": idiff " << printed << ", vecompare " << ours.dump();
  const double p = std::stod(printed), v = ours.get<double>();
  if (p == 0.0) {
    return v == 0.0 ? ::testing::AssertionSuccess()
                    : ::testing::AssertionFailure() << what << ": idiff 0, vecompare " << v;
  }
  const double unit = std::pow(10.0, std::floor(std::log10(std::abs(p))) - 5);
  if (std::abs(v - p) <= 0.5 * unit * (1 + 1e-9)) return ::testing::AssertionSuccess();
  return ::testing::AssertionFailure() << what << ": idiff " << printed << ", vecompare " << v << " (off by "
                                       << std::abs(v - p) / std::abs(p) << " relative)";
}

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
  ASSERT_GE(idiff.code, 0);
  EXPECT_EQ(ours.code, idiff.code);
  const Report ri = parse_report(idiff.out), rv = parse_report(ours.out);
  ASSERT_FALSE(ri.mean.empty());
  const nlohmann::json j = nlohmann::json::parse(slurp(tmp.file("r.json")));
  EXPECT_TRUE(agrees("mean error", ri.mean, j["mean_error"], rv.mean));
  EXPECT_TRUE(agrees("rms error", ri.rms, j["rms_error"], rv.rms));
  EXPECT_TRUE(agrees("psnr", ri.psnr, j["psnr"], rv.psnr));
  EXPECT_TRUE(agrees("max error", ri.max, j["max_error"], rv.max));
  EXPECT_EQ(rv.where, ri.where);
  EXPECT_EQ(rv.values, ri.values);  // the samples as read: same decoding, same alpha association
  EXPECT_EQ(rv.counts, ri.counts);
  EXPECT_EQ(rv.verdict, ri.verdict);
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
  for (const char* word : {"alpha", "SSIM", "7x7", "Exit codes", "--depth-tolerance-mm", "--exact", "--sheet", "--csv"})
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

TEST(Vecompare, DifferentSizesOrChannels) {
  const RunResult size = vecompare(quote(kImages + "rgb8_ref.png") + " " + quote(kImages + "rgb8_small.png"));
  EXPECT_EQ(size.code, 3);
  EXPECT_NE(size.err.find("rgb8_small.png"), std::string::npos) << size.err;
  EXPECT_NE(size.err.find("64 x 48"), std::string::npos) << size.err;
  EXPECT_EQ(std::count(size.err.begin(), size.err.end(), '\n'), 1) << size.err;
  const RunResult channels = vecompare(quote(kImages + "rgb8_ref.png") + " " + quote(kImages + "rgba8_ref.png"));
  EXPECT_EQ(channels.code, 3);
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
