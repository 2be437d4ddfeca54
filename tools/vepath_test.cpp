// vepath end to end: the binary on analytic tubes, keyframe files (ours and 3D Slicer's), the chest CT's trachea,
// and its refusals.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>

#include "path/camera.h"
#include "io/volume_io.h"

namespace fs = std::filesystem;

namespace {

using ve::Vec3;

const std::string kTool = std::string(VE_TOOLS_DIR) + "/vepath";
const std::string kCt = std::string(VE_TESTDATA_DIR) + "/chest-cta/ct.nii.gz";
const std::string kTracheaPath = std::string(VE_TESTDATA_DIR) + "/chest-cta/trachea-lumen-path.json";
// How trachea-lumen-path.json was made (with --lumen-from-ct testdata/chest-cta/ct.nii.gz): from high in the
// trachea, down past the carina into the right main bronchus.
const std::string kTracheaArgs = "--air-below -900 --coordinates index --from 46,59,160 --to 30,76,110 --frames 100";

Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
double norm(const Vec3& a) { return std::sqrt(dot(a, a)); }

struct Outcome {
  int code = -1;
  std::string err, out;
};

class Vepath : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("vepath_test_" + std::to_string(::getpid()) + "_" +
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

  // A failure: the expected exit code, one line on stderr naming `file`, and no output written.
  void expect_refusal(const std::string& args, int code, const std::string& file, const std::string& what) {
    const Outcome r = run(args + " --output " + path("refused.json"));
    EXPECT_EQ(r.code, code) << args << "\n" << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_NE(r.err.find(file), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(what), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(path("refused.json")));
  }

  fs::path dir_;
};

// Relative spread (max - min) / mean of the distances between consecutive eyes.
double spacing_spread(const std::vector<ve::CameraFrame>& frames) {
  double lo = std::numeric_limits<double>::infinity(), hi = 0, sum = 0;
  for (std::size_t i = 1; i < frames.size(); ++i) {
    const double d = norm(sub(frames[i].eye, frames[i - 1].eye));
    lo = std::min(lo, d);
    hi = std::max(hi, d);
    sum += d;
  }
  return (hi - lo) / (sum / static_cast<double>(frames.size() - 1));
}

void expect_steady_up(const std::vector<ve::CameraFrame>& frames) {
  for (std::size_t i = 0; i < frames.size(); ++i) {
    Vec3 f = sub(frames[i].look_at, frames[i].eye);
    const double n = norm(f);
    f = {f[0] / n, f[1] / n, f[2] / n};
    EXPECT_NEAR(dot(frames[i].up, f), 0.0, 1e-6) << "frame " << i;
    if (i > 0) {
      EXPECT_GT(dot(frames[i].up, frames[i - 1].up), 0.5) << "frame " << i;
    }
  }
}

// An int16 "CT" of tissue (40 HU) holding an air tube (-1000 HU) whose centre line is `centre` (voxel indices).
template <class Distance>
ve::Volume tube_ct(const ve::Grid& g, double radius, Distance&& distance) {
  ve::Volume v(g, ve::ScalarType::Int16);
  auto* p = v.data<int16_t>();
  for (int64_t k = 0; k < g.size[2]; ++k)
    for (int64_t j = 0; j < g.size[1]; ++j)
      for (int64_t i = 0; i < g.size[0]; ++i)
        p[g.linear_index(i, j, k)] =
            distance(Vec3{static_cast<double>(i), static_cast<double>(j), static_cast<double>(k)}) < radius ? -1000
                                                                                                              : 40;
  return v;
}

ve::Volume as_mask(const ve::Volume& ct) {
  ve::Volume m(ct.grid(), ve::ScalarType::UInt8);
  for (int64_t i = 0; i < ct.grid().voxel_count(); ++i) m.set_value(i, ct.value(i) < -900 ? 1 : 0);
  return m;
}

ve::Grid oblique_grid(std::array<int64_t, 3> size) {
  ve::Grid g;
  g.size = size;
  g.spacing = {1.2, 1.0, 1.5};
  g.origin = {-40, 25, -300};
  // Rotated 30 degrees about k: world coordinates are not a scaled copy of the indices.
  const double c = std::cos(M_PI / 6), s = std::sin(M_PI / 6);
  g.direction = {c, -s, 0, s, c, 0, 0, 0, 1};
  return g;
}

TEST_F(Vepath, StraightTubeFromAMaskStaysOnItsAxis) {
  const ve::Grid g = oblique_grid({23, 21, 40});
  auto distance = [](const Vec3& p) { return std::hypot((p[0] - 11) * 1.2, (p[1] - 10) * 1.0); };  // mm
  write_volume(as_mask(tube_ct(g, 6.0, distance)), path("tube.nrrd"));
  const Outcome r = run("--lumen " + path("tube.nrrd") +
                        " --coordinates index --from 11,10,1 --to 11,10,38 --frames 60 --output " + path("tube.json"));
  ASSERT_EQ(r.code, 0) << r.err;
  const auto frames = ve::read_camera_path(path("tube.json"), g);
  ASSERT_EQ(frames.size(), 60u);
  for (const auto& f : frames) {
    const Vec3 idx = g.world_to_index(f.eye);
    EXPECT_LT(std::hypot(idx[0] - 11, idx[1] - 10), 0.5) << idx[0] << " " << idx[1] << " " << idx[2];
  }
  EXPECT_LT(spacing_spread(frames), 0.01);
  expect_steady_up(frames);
  EXPECT_NE(r.out.find("60 frames"), std::string::npos) << r.out;
}

TEST_F(Vepath, BentTubeThroughTheAirOfACtInWorldCoordinates) {
  // An S-bend in the i-k plane: centre line i = 15 + 8 sin(k pi / 40), from k = 3 to k = 57.
  const ve::Grid g = oblique_grid({34, 15, 61});
  auto centre_i = [](double k) { return 15 + 8 * std::sin(k * M_PI / 40); };
  // Distance to the curve (voxels) by a coarse then a fine search along it. Only distances below the tube radius
  // matter, and the curve is never steeper than 0.63 voxel a slice, so its nearest point lies within 6 slices.
  auto distance = [&](const Vec3& p) {
    auto at = [&](double k) { return std::hypot(p[0] - centre_i(k), p[1] - 7.2, p[2] - k); };
    double best = 1e9, best_k = p[2];
    for (int s = -120; s <= 120; ++s)
      if (at(p[2] + 0.05 * s) < best) best = at(best_k = p[2] + 0.05 * s);
    const double around = best_k;
    for (int s = -50; s <= 50; ++s) best = std::min(best, at(around + 0.001 * s));
    return best;
  };
  const ve::Volume ct = tube_ct(g, 4.2, distance);
  write_volume(ct, path("ct.nrrd"));
  const Vec3 a = g.index_to_world({centre_i(3), 7.2, 3}), b = g.index_to_world({centre_i(57), 7.2, 57});
  char from[128], to[128];
  std::snprintf(from, sizeof from, "%.9g,%.9g,%.9g", a[0], a[1], a[2]);
  std::snprintf(to, sizeof to, "%.9g,%.9g,%.9g", b[0], b[1], b[2]);
  // --from=... because a world coordinate may start with a minus sign.
  const Outcome r = run("--lumen-from-ct " + path("ct.nrrd") + " --air-below -900 --from=" + from + " --to=" + to +
                        " --frames 80 --output " + path("bent.json"));
  ASSERT_EQ(r.code, 0) << r.err;
  const auto frames = ve::read_camera_path(path("bent.json"), g);
  ASSERT_EQ(frames.size(), 80u);
  double worst = 0;
  for (const auto& f : frames) worst = std::max(worst, distance(g.world_to_index(f.eye)));
  std::printf("S-bend: worst distance from the centre line %.3f voxels\n", worst);
  EXPECT_LT(worst, 0.5);
  EXPECT_LT(norm(sub(frames.front().eye, a)), 1e-6);
  EXPECT_LT(norm(sub(frames.back().eye, b)), 1e-6);
  EXPECT_LT(spacing_spread(frames), 0.01);
  expect_steady_up(frames);
}

TEST_F(Vepath, KeyframesInWorldAndIndexCoordinates) {
  const ve::Grid g = oblique_grid({30, 30, 30});
  write_volume(ve::Volume(g, ve::ScalarType::UInt8), path("grid.nrrd"));
  write(path("index.json"),
        R"({"coordinates": "index", "points": [[2, 3, 4], [10, 12, 9], [20, 15, 20], [25, 25, 28]]})");
  const Outcome r = run("--keyframes " + path("index.json") + " --volume " + path("grid.nrrd") +
                        " --frames 40 --look-ahead-mm 4 --fov-deg 60 --up 0,0,1 --output " + path("a.json"));
  ASSERT_EQ(r.code, 0) << r.err;
  // The same points in world coordinates, without a volume.
  std::ostringstream world;
  world.precision(17);
  world << R"({"coordinates": "world", "points": [)";
  const Vec3 idx[] = {{2, 3, 4}, {10, 12, 9}, {20, 15, 20}, {25, 25, 28}};
  for (int i = 0; i < 4; ++i) {
    const Vec3 w = g.index_to_world(idx[i]);
    world << (i ? "," : "") << "[" << w[0] << "," << w[1] << "," << w[2] << "]";
  }
  world << "]}";
  write(path("world.json"), world.str());
  ASSERT_EQ(run("--keyframes " + path("world.json") +
                " --frames 40 --look-ahead-mm 4 --fov-deg 60 --up 0,0,1 --output " + path("b.json"))
                .code,
            0);
  const auto fa = ve::read_camera_path(path("a.json"), g), fb = ve::read_camera_path(path("b.json"), g);
  ASSERT_EQ(fa.size(), 40u);
  ASSERT_EQ(fb.size(), 40u);
  for (std::size_t i = 0; i < fa.size(); ++i) {
    EXPECT_LT(norm(sub(fa[i].eye, fb[i].eye)), 1e-6);
    EXPECT_LT(norm(sub(fa[i].up, fb[i].up)), 1e-6);
    EXPECT_EQ(fa[i].fov_deg, 60.0);
  }
  EXPECT_LT(spacing_spread(fa), 0.01);
  expect_steady_up(fa);
  EXPECT_LT(norm(sub(fa.front().eye, g.index_to_world(idx[0]))), 1e-9);
  EXPECT_LT(norm(sub(fa.back().eye, g.index_to_world(idx[3]))), 1e-9);
}

// The longest path vepath writes is one the camera-path reader (and so verender) accepts: a million frames made a
// 194 MB file that the 64 MB JSON limit refused.
TEST_F(Vepath, TheLongestPathItWritesCanBeRead) {
  write("k.json", R"({"points": [[0, 0, 0], [0, 0, 500]]})");
  ASSERT_EQ(run("--keyframes " + path("k.json") + " --frames 100000 --up 0,1,0 --output " + path("long.json")).code, 0);
  ve::Grid g;
  g.size = {2, 2, 2};
  EXPECT_EQ(ve::read_camera_path(path("long.json"), g).size(), 100000u);
}

TEST_F(Vepath, SlicerMarkupsInRasAndLpsGiveTheSameWorldPath) {
  const double lps[4][3] = {{12.5, -30.25, 80.0}, {15.0, -28.0, 60.5}, {9.75, -20.0, 41.0}, {4.0, -5.5, 30.0}};
  auto markups = [&](const char* system, double sx, double sy) {
    std::ostringstream s;
    s.precision(17);
    s << R"({"@schema": "https://raw.githubusercontent.com/slicer/slicer/master/Modules/Loadable/Markups/Resources/Schema/markups-schema-v1.0.3.json#", "markups": [{"type": "Curve", "coordinateSystem": ")"
      << system << R"(", "coordinateUnits": "mm", "controlPoints": [)";
    for (int i = 0; i < 4; ++i)
      s << (i ? "," : "") << R"({"id": ")" << i + 1 << R"(", "position": [)" << sx * lps[i][0] << ","
        << sy * lps[i][1] << "," << lps[i][2] << R"(], "positionStatus": "defined"})";
    s << "]}]}";
    return s.str();
  };
  write(path("lps.mrk.json"), markups("LPS", 1, 1));
  write(path("ras.mrk.json"), markups("RAS", -1, -1));
  ASSERT_EQ(run("--keyframes " + path("lps.mrk.json") + " --frames 25 --output " + path("lps.json")).code, 0);
  const Outcome r = run("--keyframes " + path("ras.mrk.json") + " --frames 25 --output " + path("ras.json"));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(slurp(path("lps.json")), slurp(path("ras.json")));
  const auto frames = ve::read_camera_path(path("lps.json"), ve::Grid{});
  EXPECT_LT(norm(sub(frames.front().eye, {12.5, -30.25, 80.0})), 1e-9);
  EXPECT_LT(spacing_spread(frames), 0.01);
  expect_steady_up(frames);
}

TEST_F(Vepath, BadInputIsRefusedWithOneLineNamingTheFile) {
  const std::string k = path("k.json");
  write("k.json", R"({"points": []})");
  expect_refusal("--keyframes " + k + " --frames 10", 1, k, "no keyframe points");
  write("k.json", R"({"points": [[1, 2, 3]]})");
  expect_refusal("--keyframes " + k + " --frames 10", 1, k, "at least 2 distinct");
  write("k.json", R"({"points": [[1, 2, NaN], [4, 5, 6]]})");
  expect_refusal("--keyframes " + k + " --frames 10", 1, k, "malformed JSON");
  write("k.json", R"({"coordinates": "voxel", "points": [[1, 2, 3], [4, 5, 6]]})");
  expect_refusal("--keyframes " + k + " --frames 10", 1, k, "coordinates must be");
  write("k.json", R"({"markups": [{"coordinateSystem": "IJK", "controlPoints": [{"position": [1, 2, 3]}]}]})");
  expect_refusal("--keyframes " + k + " --frames 10", 1, k, "coordinateSystem must be");
  write("k.json", R"({"coordinates": "index", "points": [[1, 2, 3], [4, 5, 6]]})");
  expect_refusal("--keyframes " + k + " --frames 10", 2, k, "--volume");
  expect_refusal("--keyframes " + path("missing.json") + " --frames 10", 1, path("missing.json"), "cannot open");

  // Two parallel air bars: --to in the other one is unreachable.
  ve::Grid g;
  g.size = {30, 12, 9};
  ve::Volume ct(g, ve::ScalarType::Int16);
  for (int64_t v = 0; v < g.voxel_count(); ++v) ct.set_value(v, 40);
  for (int64_t i = 0; i < 30; ++i)
    for (int64_t k2 = 3; k2 <= 5; ++k2)
      for (int64_t j : {2, 3, 4, 7, 8, 9}) ct.set_value(g.linear_index(i, j, k2), -1000);
  const std::string ctp = path("bars.nrrd"), mask = path("mask.nrrd");
  write_volume(ct, ctp);
  write_volume(as_mask(ct), mask);
  const std::string idx = " --coordinates index --frames 10";
  expect_refusal("--lumen " + mask + " --from 1,6,4 --to 28,3,4" + idx, 1, mask, "lies outside the lumen");
  expect_refusal("--lumen " + mask + " --from 1,3,4 --to 28,8,4" + idx, 1, mask, "is not connected");
  expect_refusal("--lumen " + mask + " --from 1,3,4 --to 28,3,40" + idx, 1, mask, "lies outside the volume");
  expect_refusal("--lumen-from-ct " + ctp + " --air-below -900 --from 1,6,4 --to 28,3,4" + idx, 1, ctp,
                 "value 40, not below -900");
  expect_refusal("--lumen-from-ct " + ctp + " --air-below -900 --from 1,3,4 --to 28,8,4" + idx, 1, ctp,
                 "is not connected to the start point through voxels below -900");
}

TEST_F(Vepath, CommandLineMistakesAreUsageErrors) {
  write("k.json", R"({"points": [[0, 0, 0], [0, 0, 10]]})");
  const std::string k = path("k.json"), out = " --output " + path("o.json");
  EXPECT_EQ(run("--frames 10" + out).code, 2);
  EXPECT_EQ(run("--keyframes " + k + out).code, 2);                     // no --frames
  EXPECT_EQ(run("--keyframes " + k + " --frames 1" + out).code, 2);     // too few
  EXPECT_EQ(run("--keyframes " + k + " --frames 100001" + out).code, 2);  // more than a reader takes
  EXPECT_EQ(run("--keyframes " + k + " --frames 10 --up 0,0,1" + out).code, 2);  // parallel to the view
  EXPECT_EQ(run("--keyframes " + k + " --frames 10 --up 0,1" + out).code, 2);
  EXPECT_EQ(run("--keyframes " + k + " --frames 10 --look-ahead-mm -1" + out).code, 2);
  EXPECT_EQ(run("--keyframes " + k + " --lumen " + k + " --frames 10" + out).code, 2);
  EXPECT_EQ(run("--keyframes " + k + " --coordinates index --frames 10" + out).code, 2);  // the file says which
  EXPECT_EQ(run("--lumen " + kCt + " --volume " + kCt + " --from 1,2,3 --to 4,5,6 --frames 10" + out).code, 2);
  EXPECT_EQ(run("--lumen-from-ct " + kCt + " --from 1,2,3 --to 4,5,6 --frames 10" + out).code, 2);  // no --air-below
  EXPECT_EQ(run("--lumen " + kCt + " --frames 10" + out).code, 2);  // no --from/--to
  EXPECT_EQ(run("--keyframes " + k + " --frames 10 --output " + k).code, 2);  // would replace its input
  EXPECT_FALSE(fs::exists(path("o.json")));
  EXPECT_EQ(run("--help").code, 0);
  const Outcome v = run("--version");
  EXPECT_EQ(v.code, 0);
  EXPECT_NE(v.out.find(VE_VERSION), std::string::npos);
}

// A change detector, not a check of correctness: trachea-lumen-path.json was made by vepath itself, so that the
// same command still makes it to 1e-6 says only that nothing changed (verender_shard_test renders this file). What
// the path must be is checked against the scan in CommittedTracheaPathStaysInTheAirEvenlySpacedWithASteadyUp.
TEST_F(Vepath, ChangeDetectorTheDocumentedCommandStillMakesTheCommittedTracheaPath) {
  const Outcome r = run("--lumen-from-ct " + kCt + " " + kTracheaArgs + " --output " + path("trachea.json"));
  ASSERT_EQ(r.code, 0) << r.err;
  const ve::Volume ct = ve::read_volume(kCt);
  const auto made = ve::read_camera_path(path("trachea.json"), ct.grid());
  const auto committed = ve::read_camera_path(kTracheaPath, ct.grid());
  ASSERT_EQ(made.size(), committed.size());
  for (std::size_t i = 0; i < made.size(); ++i) {
    EXPECT_LT(norm(sub(made[i].eye, committed[i].eye)), 1e-6) << i;
    EXPECT_LT(norm(sub(made[i].look_at, committed[i].look_at)), 1e-6) << i;
    EXPECT_LT(norm(sub(made[i].up, committed[i].up)), 1e-6) << i;
  }
}

// The committed path against the scan and its own documented command, not against vepath: it runs from --from to
// --to, every eye is in the air of the lumen, the eyes are evenly spaced and look ahead along the path, and the up
// vector is perpendicular to the view and turns smoothly.
TEST_F(Vepath, CommittedTracheaPathStaysInTheAirEvenlySpacedWithASteadyUp) {
  const ve::Volume ct = ve::read_volume(kCt);
  const auto frames = ve::read_camera_path(kTracheaPath, ct.grid());
  ASSERT_EQ(frames.size(), 100u);  // --frames 100
  // The first eye is --from 46,59,160 and the last --to 30,76,110 (voxel indices), both in the lumen.
  const Vec3 from = ct.grid().index_to_world({46, 59, 160}), to = ct.grid().index_to_world({30, 76, 110});
  EXPECT_LT(norm(sub(frames.front().eye, from)), 1e-3);
  EXPECT_LT(norm(sub(frames.back().eye, to)), 1e-3);
  double length = 0;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const Vec3 idx = ct.grid().world_to_index(frames[i].eye);
    const double hu = ct.value(std::llround(idx[0]), std::llround(idx[1]), std::llround(idx[2]));
    // Air, well clear of the wall (soft tissue is above -100 HU). Not "below -900" everywhere: inside the right main
    // bronchus noise leaves voxels of -850 to -900 HU among the lumen, and the section centroid may land on one.
    EXPECT_LT(hu, -800) << "frame " << i;
    if (idx[2] > 125) {
      EXPECT_LT(hu, -900) << "frame " << i;  // the trachea itself is clean
    }
    if (i + 1 < frames.size()) {
      const Vec3 step = sub(frames[i + 1].eye, frames[i].eye), view = sub(frames[i].look_at, frames[i].eye);
      length += norm(step);
      // Looking ahead: the view points along the path, within 45.6 degrees (cos 0.7) of the step to the next eye;
      // measured 42.6 degrees at worst, at the carina, where the look-at point ahead is already in the bronchus.
      EXPECT_GT(dot(step, view), 0.7 * norm(step) * norm(view)) << "frame " << i;
    }
  }
  // The straight line from the first eye to the last (82.8 mm) is a lower bound of the path's length; the centre
  // line bends at the carina into the right main bronchus, measured 1.108 times the chord (91.7 mm): a path that
  // wanders off the centre line, or a shortcut through the wall, leaves 1.10 to 1.12.
  const double chord = norm(sub(frames.back().eye, frames.front().eye));
  EXPECT_GT(length, 1.10 * chord);
  EXPECT_LT(length, 1.12 * chord);
  EXPECT_LT(spacing_spread(frames), 0.01);  // evenly spaced along the arc: within 1 % of the mean step
  expect_steady_up(frames);
}

}  // namespace
