// scripts/cohort.sh end to end: three small scans through scripts/flythrough.sh by GNU parallel, one of them a
// truncated .nii.gz. The two good ones produce their frames, the broken one does not stop them, and the summary
// table (TSV, Markdown, JSON) gives every scan's outcome with the broken scan's error line.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

const std::string kCohort = std::string(VE_SOURCE_DIR) + "/scripts/cohort.sh";
const std::string kBuild = fs::path(VE_TOOLS_DIR).parent_path().string();
const std::string kTestdata = std::string(VE_TESTDATA_DIR);

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

struct Outcome {
  int code = -1;
  std::string err;
};

class Cohort : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("cohort_test_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "scans");
    // A download cut short: the first 200 kB of chest-cta's 3.6 MB .nii.gz.
    const std::string whole = slurp(kTestdata + "/chest-cta/ct.nii.gz");
    std::ofstream(dir_ / "scans/broken.nii.gz", std::ios::binary) << whole.substr(0, 200000);
  }
  void TearDown() override { fs::remove_all(dir_); }

  Outcome run(const std::string& list, const std::string& extra = "") const {
    const fs::path l = dir_ / "scans/list.txt";
    std::ofstream(l) << list;
    const fs::path err = dir_ / "cohort.err";
    // Tiny fly-throughs: 4 frames of 48 x 48, one ray a pixel, one thread a scan, two scans at a time.
    const int status = std::system((kCohort + " --list " + l.string() + " --output " + (dir_ / "out").string() +
                                    " --jobs 2 --build " + kBuild + extra +
                                    " -- --frames 4 --size 48x48 --samples 1 --threads 1 > /dev/null 2> " + err.string())
                                       .c_str());
    return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(err)};
  }

  fs::path dir_;
};

TEST_F(Cohort, OneBrokenScanFailsAloneAndIsInTheTable) {
  // A relative path is taken from the list's folder; names are given or taken from the file name.
  const Outcome r = run("# three scans, one broken\n" + kTestdata + "/chest-cta/ct.nii.gz\tcta\n\n" + kTestdata +
                        "/lidc-chest/ct.nrrd lidc\nbroken.nii.gz\n");
  EXPECT_EQ(r.code, 1) << r.err;  // documented: 1 when one or more scans failed
  const fs::path out = dir_ / "out";
  for (const char* good : {"cta", "lidc"}) {
    for (int f = 0; f < 4; ++f) {
      char name[32];
      std::snprintf(name, sizeof name, "frame_%04d.png", f);
      EXPECT_TRUE(fs::exists(out / good / "frames" / name)) << good << " " << name << "\n" << slurp(out / good / "flythrough.log");
    }
    EXPECT_TRUE(fs::exists(out / good / "stats.json")) << good;
  }
  EXPECT_FALSE(fs::exists(out / "broken/frames"));

  const json summary = json::parse(slurp(out / "summary.json"));
  EXPECT_EQ(summary["scans"], 3);
  EXPECT_EQ(summary["ok"], 2);
  EXPECT_EQ(summary["failed"], 1);
  ASSERT_EQ(summary["rows"].size(), 3u);
  const json& cta = summary["rows"][0];
  const json& lidc = summary["rows"][1];
  const json& broken = summary["rows"][2];
  EXPECT_EQ(cta["name"], "cta");
  EXPECT_EQ(lidc["name"], "lidc");
  EXPECT_EQ(broken["name"], "broken");
  // The wall's share seen within 20 mm of the path, measured on 2026-12-24 (commit 07158a2): 51.7 % on chest-cta
  // (3169 of 6131 mm2) and 29.8 % on lidc-chest (1251 of 4200 mm2); the same on every run, as every step is
  // deterministic. Within 3 points (3 % of chest-cta's wall is 184 mm2, a patch 14 mm across): a change of the
  // airway, the path or the renderer that moves what the four frames see shows here.
  const std::pair<const json*, double> measured[] = {{&cta, 51.7}, {&lidc, 29.8}};
  for (const auto& [good, expected] : measured) {
    SCOPED_TRACE((*good)["name"].get<std::string>());
    EXPECT_EQ((*good)["status"], "ok") << good->dump();
    EXPECT_EQ((*good)["exit_code"], 0);
    EXPECT_EQ((*good)["frames"], 4);
    EXPECT_EQ((*good)["error"], "");
    ASSERT_TRUE((*good)["coverage"].is_number()) << good->dump();
    const double coverage = (*good)["coverage"].get<double>();
    EXPECT_NEAR(coverage, expected, 3.0);
    // The table's number is the scan's own coverage.json, its seen area over its wall area, to one decimal.
    const json file = json::parse(slurp(out / (*good)["name"].get<std::string>() / "coverage.json"));
    const double percent = 100 * file["seen_area_mm2"].get<double>() / file["wall_area_mm2"].get<double>();
    EXPECT_NEAR(file["coverage_percent"].get<double>(), percent, 1e-9);
    EXPECT_NEAR(coverage, percent, 0.05 + 1e-9);
  }
  EXPECT_EQ(broken["status"], "failed");
  EXPECT_EQ(broken["exit_code"], 1);
  EXPECT_EQ(broken["frames"], 0);
  // The failing tool's own line, naming the file.
  const std::string error = broken["error"];
  EXPECT_NE(error.find((dir_ / "scans/broken.nii.gz").string()), std::string::npos) << error;
  EXPECT_EQ(error.find("== "), std::string::npos) << error;

  // The same rows in the TSV and Markdown tables.
  const auto tsv = lines_of(slurp(out / "summary.tsv"));
  ASSERT_EQ(tsv.size(), 4u);
  EXPECT_EQ(tsv[0], "name\tscan\tstatus\texit_code\tframes\tcoverage\tseconds\terror");
  EXPECT_EQ(tsv[1].rfind("cta\t" + kTestdata + "/chest-cta/ct.nii.gz\tok\t0\t4\t" + cta["coverage"].dump() + "\t", 0), 0u)
      << tsv[1];
  EXPECT_NE(tsv[3].find("\tfailed\t1\t0\t\t"), std::string::npos) << tsv[3];
  EXPECT_NE(tsv[3].find(error), std::string::npos) << tsv[3];
  const auto md = lines_of(slurp(out / "summary.md"));
  ASSERT_EQ(md.size(), 5u);
  EXPECT_EQ(md[4].rfind("| broken | ", 0), 0u) << md[4];
}

TEST_F(Cohort, RefusesABadListBeforeRunningAnything) {
  Outcome r = run(kTestdata + "/chest-cta/ct.nii.gz\tsame\n" + kTestdata + "/lidc-chest/ct.nrrd\tsame\n");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("line 2: name same is also line 1's"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir_ / "out/same"));
  r = run("# nothing\n\n");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("no scans listed"), std::string::npos) << r.err;
  r = run(kTestdata + "/chest-cta/ct.nii.gz\n", " --jobs 0");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--jobs 0"), std::string::npos) << r.err;
}

}  // namespace
