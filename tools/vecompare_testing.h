// What the vecompare tests share: running a command, and reading idiff's report (and vecompare's, which prints
// the same lines) to hold the two side by side.
#pragma once
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cctype>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "io/image_testing.h"

namespace ve::vecompare_testing {

inline const std::string kImages = std::string(VE_TESTDATA_DIR) + "/images/";
inline const std::string kVecompare = std::string(VE_TOOLS_DIR) + "/vecompare";

// A temporary folder removed at the end (the image tests' own).
using ve::testing::TempDir;

inline std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

inline std::string quote(const std::string& s) {
  std::string r = "'";
  for (char c : s) r += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return r + "'";
}

struct RunResult {
  int code = -1;
  std::string out, err;
};

inline RunResult run(const std::string& command) {
  TempDir tmp;
  const std::string out = tmp.file("out"), err = tmp.file("err");
  const int status = std::system((command + " >" + quote(out) + " 2>" + quote(err) + " </dev/null").c_str());
  RunResult r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}

inline RunResult vecompare(const std::string& args) { return run(quote(kVecompare) + " " + args); }

inline bool have_idiff() { return std::system("command -v idiff >/dev/null 2>&1") == 0; }

// The lines idiff -v prints, as text, and the same lines from vecompare.
struct Report {
  std::string mean, rms, psnr, max;
  std::string where;  // "(x, y, C)" or empty
  std::string values;
  std::vector<std::string> counts;  // "N pixels (P%) over T", warn then fail
  std::string verdict;
};

inline bool is_count_line(const std::string& line) {
  std::size_t i = 2;
  while (i < line.size() && std::isdigit(static_cast<unsigned char>(line[i]))) ++i;
  return line.rfind("  ", 0) == 0 && i > 2 && line.compare(i, 9, " pixels (") == 0 &&
         line.find("%) over ", i) != std::string::npos;
}

inline Report parse_report(const std::string& text) {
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
inline ::testing::AssertionResult agrees(const std::string& what, const std::string& printed, const nlohmann::json& ours,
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

// idiff's report and exit code against vecompare's for one run each: the code, every printed number to idiff's
// precision (vecompare's JSON `ours` at full precision), where the largest error is and the values there, the
// counts and the verdict.
inline void expect_same_report(const RunResult& idiff, const RunResult& vecompare, const nlohmann::json& ours) {
  ASSERT_GE(idiff.code, 0);
  EXPECT_EQ(vecompare.code, idiff.code);
  const Report ri = parse_report(idiff.out), rv = parse_report(vecompare.out);
  ASSERT_FALSE(ri.mean.empty());
  EXPECT_TRUE(agrees("mean error", ri.mean, ours["mean_error"], rv.mean));
  EXPECT_TRUE(agrees("rms error", ri.rms, ours["rms_error"], rv.rms));
  EXPECT_TRUE(agrees("psnr", ri.psnr, ours["psnr"], rv.psnr));
  EXPECT_TRUE(agrees("max error", ri.max, ours["max_error"], rv.max));
  EXPECT_EQ(rv.where, ri.where);
  EXPECT_EQ(rv.values, ri.values);  // the samples as read: same decoding, same alpha association
  EXPECT_EQ(rv.counts, ri.counts);
  EXPECT_EQ(rv.verdict, ri.verdict);
}

}  // namespace ve::vecompare_testing
