// Camera paths from keyframes and lumen centre lines: the spline and its arc length, parallel transport of the up
// vector, the exact distance transform, the minimal path through analytic tubes, and the keyframe readers.
#include "path/camera_path.h"

#include <gtest/gtest.h>

#include <cmath>
#include <algorithm>
#include <cstdio>
#include <limits>
#include <random>

#include "path/centerline.h"
#include "segment/distance_transform.h"
#include "core/error.h"

namespace {

using ve::Vec3;

Vec3 sub(const Vec3& a, const Vec3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
double norm(const Vec3& a) { return std::sqrt(dot(a, a)); }
Vec3 unit(const Vec3& a) {
  const double n = norm(a);
  return {a[0] / n, a[1] / n, a[2] / n};
}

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

// The checks every camera path must pass: up perpendicular to the view, unit, and never flipping.
void expect_steady_up(const std::vector<ve::CameraFrame>& frames) {
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const Vec3 f = unit(sub(frames[i].look_at, frames[i].eye));
    EXPECT_NEAR(norm(frames[i].up), 1.0, 1e-9) << "frame " << i;
    EXPECT_NEAR(dot(frames[i].up, f), 0.0, 1e-9) << "frame " << i;
    if (i > 0) {
      EXPECT_GT(dot(frames[i].up, frames[i - 1].up), 0.5) << "frame " << i;
    }
  }
}

std::vector<Vec3> helix(int n, double radius, double pitch, double turns) {
  std::vector<Vec3> p;
  for (int i = 0; i < n; ++i) {
    const double t = turns * 2 * M_PI * i / (n - 1);
    p.push_back({radius * std::cos(t), radius * std::sin(t), pitch * t / (2 * M_PI)});
  }
  return p;
}

TEST(CatmullRom, PassesThroughItsKeyframesAndMeasuresArcLength) {
  // Unevenly spaced points on a circle of radius 10: the spline must hit each and measure close to the arc.
  const double angles[] = {0.0, 0.2, 0.35, 0.9, 1.2, 1.25, 1.5};
  std::vector<Vec3> pts;
  for (double a : angles) pts.push_back({10 * std::cos(a), 10 * std::sin(a), 0});
  const ve::CatmullRomSpline s(pts);
  EXPECT_NEAR(s.length(), 10 * 1.5, 0.075);  // the spline cuts the widest gap a little
  for (const auto& p : pts) {
    double best = 1e9;
    for (int i = 0; i <= 20000; ++i) best = std::min(best, norm(sub(s.point(s.length() * i / 20000.0), p)));
    EXPECT_LT(best, 2e-3);
  }
  EXPECT_NEAR(norm(sub(s.point(0), pts.front())), 0, 1e-12);
  EXPECT_NEAR(norm(sub(s.point(s.length()), pts.back())), 0, 1e-9);
  // Centripetal knots keep the curve close to the circle despite the uneven keyframes: no further inside than the
  // widest gap's chord (0.55 rad, sagitta 0.38 mm), and barely outside.
  double lo = 1e9, hi = 0;
  for (int i = 0; i <= 2000; ++i) {
    const Vec3 p = s.point(s.length() * i / 2000.0);
    lo = std::min(lo, std::hypot(p[0], p[1]));
    hi = std::max(hi, std::hypot(p[0], p[1]));
  }
  EXPECT_GT(lo, 10.0 - 0.38);
  EXPECT_LT(hi, 10.0 + 0.05);
}

TEST(CatmullRom, ArcLengthParameterIsDistanceTravelled) {
  const ve::CatmullRomSpline s(helix(9, 20, 15, 1.0));
  // The derivative of the position by arc length is a unit vector everywhere.
  for (int i = 1; i < 400; ++i) {
    const double t = s.length() * i / 400.0, h = 1e-4;
    EXPECT_NEAR(norm(sub(s.point(t + h), s.point(t - h))) / (2 * h), 1.0, 1e-5) << t;
    EXPECT_NEAR(dot(s.tangent(t), unit(sub(s.point(t + h), s.point(t - h)))), 1.0, 1e-6);
  }
}

TEST(CatmullRom, TwoPointsMakeAStraightLineAndDuplicatesAreMerged) {
  const ve::CatmullRomSpline s({{0, 0, 0}, {0, 0, 0}, {3, 4, 0}, {3, 4, 0}});
  EXPECT_EQ(s.points().size(), 2u);
  EXPECT_NEAR(s.length(), 5.0, 1e-12);
  const Vec3 mid = s.point(2.5);
  EXPECT_NEAR(mid[0], 1.5, 1e-9);
  EXPECT_NEAR(mid[1], 2.0, 1e-9);
  EXPECT_THROW(ve::CatmullRomSpline({{1, 2, 3}, {1, 2, 3}}), std::invalid_argument);
  EXPECT_THROW(ve::CatmullRomSpline({{1, 2, 3}}), std::invalid_argument);
  EXPECT_THROW(ve::CatmullRomSpline({{0, 0, 0}, {NAN, 0, 0}}), std::invalid_argument);
}

TEST(CameraPath, FramesAreEquallySpacedAndLookAhead) {
  // Keyframes crowded at one end and sparse at the other: the speed must still be constant.
  const ve::CatmullRomSpline s({{0, 0, 0}, {1, 0.2, 0}, {1.5, 0.5, 0.1}, {10, 8, 2}, {30, 10, -5}, {31, 11, -5}});
  ve::PathOptions o;
  o.frames = 200;
  o.look_ahead_mm = 5;
  const auto frames = ve::make_camera_path(s, o);
  ASSERT_EQ(frames.size(), 200u);
  EXPECT_LT(spacing_spread(frames), 0.01);
  EXPECT_NEAR(norm(sub(frames.front().eye, {0, 0, 0})), 0, 1e-12);
  EXPECT_NEAR(norm(sub(frames.back().eye, {31, 11, -5})), 0, 1e-9);
  for (std::size_t i = 0; i + 1 < frames.size(); ++i) {
    // The look-at point lies on the path (or its straight continuation), ahead of the eye.
    EXPECT_LE(norm(sub(frames[i].look_at, frames[i].eye)), 5.0 + 1e-9);
    EXPECT_GT(norm(sub(frames[i].look_at, frames[i].eye)), 2.0);
    EXPECT_EQ(frames[i].fov_deg, 70.0);
  }
  // At the very end the camera looks along the end tangent, 5 mm out.
  EXPECT_NEAR(norm(sub(frames.back().look_at, frames.back().eye)), 5.0, 1e-9);
  EXPECT_NEAR(dot(unit(sub(frames.back().look_at, frames.back().eye)), s.tangent(s.length())), 1.0, 1e-12);
  expect_steady_up(frames);
}

TEST(CameraPath, ZeroLookAheadLooksAlongTheTangent) {
  const ve::CatmullRomSpline s(helix(7, 10, 5, 0.5));
  ve::PathOptions o;
  o.frames = 30;
  o.look_ahead_mm = 0;
  const auto frames = ve::make_camera_path(s, o);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const double t = s.length() * static_cast<double>(i) / 29.0;
    EXPECT_NEAR(dot(unit(sub(frames[i].look_at, frames[i].eye)), s.tangent(t)), 1.0, 1e-9);
  }
  expect_steady_up(frames);
}

TEST(CameraPath, PlanarCurveKeepsThePlaneNormalAsUp) {
  // Parallel transport along a curve in a plane leaves the plane's normal where it is: no roll at all.
  std::vector<Vec3> pts;
  for (int i = 0; i < 12; ++i) pts.push_back({20 * std::cos(0.5 * i), 12 * std::sin(0.7 * i), 0});
  ve::PathOptions o;
  o.frames = 150;
  o.up = Vec3{0, 0, 1};
  const auto frames = ve::make_camera_path(ve::CatmullRomSpline(pts), o);
  for (const auto& f : frames) EXPECT_NEAR(f.up[2], 1.0, 1e-9);
}

TEST(CameraPath, UpNeverFlipsAlongAHelixOrThroughAUturn) {
  ve::PathOptions o;
  o.frames = 300;
  expect_steady_up(ve::make_camera_path(ve::CatmullRomSpline(helix(40, 15, 10, 3)), o));
  // Up the body, then turning forward and down: a fixed anterior up would be parallel to the view mid-way.
  const std::vector<Vec3> uturn{{0, 0, 0}, {0, 0, 30}, {0, -10, 40}, {0, -20, 30}, {0, -20, 0}};
  const auto frames = ve::make_camera_path(ve::CatmullRomSpline(uturn), o);
  expect_steady_up(frames);
  // Transport through a turn in the y-z plane keeps up in that plane: it ends pointing posterior-up-ish, not sideways.
  for (const auto& f : frames) EXPECT_NEAR(f.up[0], 0.0, 1e-9);
  EXPECT_LT(frames.front().up[1], -0.99);
}

TEST(CameraPath, TransportDoesNotDependOnTheFrameCount) {
  const ve::CatmullRomSpline s(helix(25, 15, 10, 2));
  ve::PathOptions few, many;
  few.frames = 5;
  many.frames = 2001;
  const auto a = ve::make_camera_path(s, few), b = ve::make_camera_path(s, many);
  EXPECT_GT(dot(a.back().up, b.back().up), 0.9999);
  EXPECT_GT(dot(a[2].up, b[1000].up), 0.9999);
}

TEST(CameraPath, UpDefaultsToAnteriorAndFallsBackToSuperior) {
  ve::PathOptions o;
  o.frames = 5;
  const auto lateral = ve::make_camera_path(ve::CatmullRomSpline({{0, 0, 0}, {10, 0, 0}}), o);
  EXPECT_NEAR(lateral[0].up[1], -1.0, 1e-12);
  const auto forward = ve::make_camera_path(ve::CatmullRomSpline({{0, 0, 0}, {0, -10, 0}}), o);
  EXPECT_NEAR(forward[0].up[2], 1.0, 1e-12);
}

TEST(CameraPath, RefusesBadOptions) {
  const ve::CatmullRomSpline s({{0, 0, 0}, {0, 0, 10}});
  ve::PathOptions o;
  o.frames = 1;
  EXPECT_THROW(ve::make_camera_path(s, o), ve::UsageError);
  o.frames = 10;
  o.up = Vec3{0, 0, 2};
  EXPECT_THROW(ve::make_camera_path(s, o), ve::UsageError);
  o.up = Vec3{0, 0, 0};
  EXPECT_THROW(ve::make_camera_path(s, o), ve::UsageError);
  o.up = Vec3{1, 0, 0};
  o.look_ahead_mm = -1;
  EXPECT_THROW(ve::make_camera_path(s, o), ve::UsageError);
  o.look_ahead_mm = 1;
  o.fov_deg = 180;
  EXPECT_THROW(ve::make_camera_path(s, o), ve::UsageError);
}

// --- keyframe files -------------------------------------------------------------------------------------------

std::string error_of(const std::string& text, const ve::Grid* grid = nullptr) {
  try {
    ve::parse_keyframes(text, "k.json", grid);
  } catch (const ve::InputError& e) {
    return e.what();
  }
  return "";
}

TEST(Keyframes, OwnFormatInWorldAndIndexCoordinates) {
  ve::Grid g;
  g.size = {10, 10, 10};
  g.spacing = {2, 2, 3};
  g.origin = {100, 50, -20};
  g.direction = {-1, 0, 0, 0, -1, 0, 0, 0, 1};
  const auto w = ve::parse_keyframes(R"({"points": [[1, 2, 3], [4, 5, 6]]})", "k.json", nullptr);
  ASSERT_EQ(w.size(), 2u);
  EXPECT_EQ(w[1], (Vec3{4, 5, 6}));
  const auto i = ve::parse_keyframes(R"({"coordinates": "index", "points": [[1, 2, 3], [4, 5, 6]]})", "k.json", &g);
  EXPECT_EQ(i[0], (Vec3{98, 46, -11}));
  EXPECT_THROW(ve::parse_keyframes(R"({"coordinates": "index", "points": [[1, 2, 3], [4, 5, 6]]})", "k.json", nullptr),
               ve::UsageError);
}

TEST(Keyframes, SlicerMarkupsInRasAndLpsAgree) {
  const std::string lps = R"({"@schema": "https://raw.githubusercontent.com/slicer/slicer/master/Modules/Loadable/Markups/Resources/Schema/markups-schema-v1.0.3.json#",
    "markups": [{"type": "Curve", "coordinateSystem": "LPS", "coordinateUnits": "mm", "controlPoints": [
      {"id": "1", "label": "C-1", "position": [10.5, -20.25, 30.0], "positionStatus": "defined"},
      {"id": "2", "label": "C-2", "position": [11.5, -22.0, 25.0], "positionStatus": "defined"},
      {"id": "3", "label": "C-3", "position": [0, 0, 0], "positionStatus": "undefined"},
      {"id": "4", "label": "C-4", "position": [12.0, -25.0, 20.0]}]}]})";
  const std::string ras = R"({"markups": [{"type": "Fiducial", "coordinateSystem": "RAS", "controlPoints": [
      {"position": [-10.5, 20.25, 30.0]}, {"position": [-11.5, 22.0, 25.0]},
      {"position": [-12.0, 25.0, 20.0]}]}]})";
  const auto a = ve::parse_keyframes(lps, "a.mrk.json", nullptr), b = ve::parse_keyframes(ras, "b.mrk.json", nullptr);
  ASSERT_EQ(a.size(), 3u);
  EXPECT_EQ(a, b);
  EXPECT_EQ(a[0], (Vec3{10.5, -20.25, 30.0}));
}

TEST(Keyframes, BadFilesNameTheFile) {
  EXPECT_NE(error_of(R"({"points": []})").find("k.json: no keyframe points"), std::string::npos);
  EXPECT_NE(error_of(R"({"points": [[1, 2, 3]]})").find("k.json: a path needs at least 2"), std::string::npos);
  EXPECT_NE(error_of(R"({"points": [[1, 2, 3], [1, 2, 3]]})").find("found 1"), std::string::npos);
  EXPECT_NE(error_of(R"({"points": [[1, 2, NaN], [1, 2, 4]]})").find("k.json: malformed JSON"), std::string::npos);
  EXPECT_NE(error_of(R"({"points": [[1, 2, 1e999], [1, 2, 4]]})").find("k.json: "), std::string::npos);
  EXPECT_NE(error_of(R"({"points": [[1, 2], [1, 2, 4]]})").find("points[0] must be an array of 3"), std::string::npos);
  EXPECT_NE(error_of(R"({"coordinates": "RAS", "points": [[1, 2, 3], [1, 2, 4]]})").find("k.json: coordinates must"),
            std::string::npos);
  EXPECT_NE(error_of(R"({"markups": [{"coordinateSystem": "IJK", "controlPoints": []}]})")
                .find("k.json: markups[0].coordinateSystem must be \"LPS\" or \"RAS\", not \"IJK\""),
            std::string::npos);
  EXPECT_NE(error_of(R"({"markups": [{"controlPoints": []}]})").find("missing \"markups[0].coordinateSystem\""),
            std::string::npos);
  EXPECT_NE(error_of(R"({"markups": [{"coordinateSystem": "LPS", "controlPoints": []}]})").find("no keyframe points"),
            std::string::npos);
  EXPECT_NE(error_of(R"([1, 2])").find("k.json: keyframes must be a JSON object"), std::string::npos);
}

// --- distance transform ---------------------------------------------------------------------------------------

TEST(DistanceTransform, MatchesBruteForceWithAnisotropicSpacing) {
  ve::Grid g;
  g.size = {11, 8, 7};
  g.spacing = {0.7, 1.3, 2.1};
  std::mt19937 rng(7);
  std::vector<uint8_t> inside(static_cast<std::size_t>(g.voxel_count()));
  for (auto& v : inside) v = rng() % 10 != 0;  // sparse background, so distances span several voxels
  const auto d2 = ve::squared_distance_transform(inside, g);
  for (int64_t k = 0; k < g.size[2]; ++k)
    for (int64_t j = 0; j < g.size[1]; ++j)
      for (int64_t i = 0; i < g.size[0]; ++i) {
        double best = std::numeric_limits<double>::infinity();
        for (int64_t c = 0; c < g.size[2]; ++c)
          for (int64_t b = 0; b < g.size[1]; ++b)
            for (int64_t a = 0; a < g.size[0]; ++a)
              if (!inside[static_cast<std::size_t>(g.linear_index(a, b, c))])
                best = std::min(best, std::pow((a - i) * 0.7, 2) + std::pow((b - j) * 1.3, 2) +
                                          std::pow((c - k) * 2.1, 2));
        EXPECT_NEAR(d2[static_cast<std::size_t>(g.linear_index(i, j, k))], best, 1e-4 * (1 + best));
      }
}

TEST(DistanceTransform, EdgesOfTheGridAreNoWall) {
  ve::Grid g;
  g.size = {5, 1, 1};
  const auto all = ve::squared_distance_transform(std::vector<uint8_t>(5, 1), g);
  for (float v : all) EXPECT_TRUE(std::isinf(v));
  const auto one = ve::squared_distance_transform({0, 1, 1, 1, 1}, g);
  EXPECT_EQ(one[4], 16.0f);  // not 1: the end of the grid is not a wall
  EXPECT_EQ(one[0], 0.0f);
}

// --- centre lines through analytic tubes ------------------------------------------------------------------------

// An L-shaped tube in the i-k plane: a straight leg up k, a quarter circle of radius R, a straight leg along -i.
struct BentTube {
  double R = 18, r = 4.5, leg = 14, cx = 0, ck = 0, j0 = 0;
  ve::Grid grid;
  BentTube() {
    grid.size = {static_cast<int64_t>(R + leg + 2 * r + 4), static_cast<int64_t>(2 * r + 5),
                 static_cast<int64_t>(R + leg + 2 * r + 4)};
    cx = leg + r + 2;
    ck = r + 2 + leg;
    j0 = (static_cast<double>(grid.size[1]) - 1) / 2 + 0.3;  // off the voxel centres on purpose
  }
  // Distance (voxels) from a continuous index to the centre line.
  double distance(const Vec3& p) const {
    const double x = p[0] - cx, z = p[2] - ck, y = p[1] - j0;
    double in_plane;
    if (z <= 0 && x > 0) in_plane = std::hypot(x - R, std::max(0.0, -leg - z));  // leg 1: x = R, z in [-leg, 0]
    else if (x <= 0 && z > 0) in_plane = std::hypot(z - R, std::max(0.0, -leg - x));  // leg 2: z = R
    else if (x > 0 && z > 0) in_plane = std::abs(std::hypot(x, z) - R);
    else in_plane = std::min(std::hypot(x - R, std::max(0.0, -leg - z)), std::hypot(z - R, std::max(0.0, -leg - x)));
    return std::hypot(in_plane, y);
  }
  std::vector<uint8_t> mask() const {
    std::vector<uint8_t> m(static_cast<std::size_t>(grid.voxel_count()));
    for (int64_t k = 0; k < grid.size[2]; ++k)
      for (int64_t j = 0; j < grid.size[1]; ++j)
        for (int64_t i = 0; i < grid.size[0]; ++i)
          m[static_cast<std::size_t>(grid.linear_index(i, j, k))] =
              distance({static_cast<double>(i), static_cast<double>(j), static_cast<double>(k)}) < r;
    return m;
  }
  Vec3 start() const { return {cx + R, j0, ck - leg + 2}; }
  Vec3 end() const { return {cx - leg + 2, j0, ck + R}; }
};

TEST(Centerline, StraightTubeWithAnisotropicSpacingIsFollowedExactly) {
  ve::Grid g;
  g.size = {21, 19, 40};
  g.spacing = {0.8, 0.8, 1.6};
  g.origin = {-5, 7, 100};
  std::vector<uint8_t> m(static_cast<std::size_t>(g.voxel_count()));
  for (int64_t k = 0; k < g.size[2]; ++k)
    for (int64_t j = 0; j < g.size[1]; ++j)
      for (int64_t i = 0; i < g.size[0]; ++i)
        m[static_cast<std::size_t>(g.linear_index(i, j, k))] = std::hypot(i - 10.0, j - 9.0) < 6.5;
  const auto line = ve::lumen_centerline(m, g, {10, 9, 2}, {10, 9, 37}, {}, "tube.nrrd");
  ve::PathOptions o;
  o.frames = 50;
  const auto frames = ve::make_camera_path(ve::CatmullRomSpline(line.keyframes), o);
  for (const auto& f : frames) {
    const Vec3 idx = g.world_to_index(f.eye);
    EXPECT_LT(std::hypot(idx[0] - 10, idx[1] - 9), 0.5);
    EXPECT_NEAR(idx[0], 10, 1e-6);  // the tube is symmetric about its axis, so is the path
  }
  EXPECT_LT(spacing_spread(frames), 0.01);
  EXPECT_NEAR(line.min_wall_mm, std::sqrt(45.0) * 0.8, 1e-5);  // nearest wall voxel at offset (6, 3)
}

TEST(Centerline, BentTubeStaysWithinHalfAVoxelOfTheTrueCentre) {
  const BentTube tube;
  const auto m = tube.mask();
  const auto line = ve::lumen_centerline(m, tube.grid, tube.start(), tube.end(), {}, "bent.nrrd");
  double worst_voxel = 0;
  for (const auto& w : line.voxel_path) worst_voxel = std::max(worst_voxel, tube.distance(tube.grid.world_to_index(w)));
  // The raw voxel path is already centred up to the staircase; the smoothed path must do better than half a voxel.
  EXPECT_LT(worst_voxel, 1.0);
  ve::PathOptions o;
  o.frames = 120;
  const auto frames = ve::make_camera_path(ve::CatmullRomSpline(line.keyframes), o);
  double worst = 0;
  for (const auto& f : frames) worst = std::max(worst, tube.distance(tube.grid.world_to_index(f.eye)));
  std::printf("bent tube: worst distance from the centre line %.3f voxels (voxel path %.3f)\n", worst, worst_voxel);
  EXPECT_LT(worst, 0.5);
  EXPECT_LT(spacing_spread(frames), 0.01);
  expect_steady_up(frames);
  // Starts and ends exactly at the requested points.
  EXPECT_LT(norm(sub(frames.front().eye, tube.grid.index_to_world(tube.start()))), 1e-9);
  EXPECT_LT(norm(sub(frames.back().eye, tube.grid.index_to_world(tube.end()))), 1e-9);
}

// Two separate bars along i, at j = 2 and j = 6, on a 20 x 9 x 9 grid.
std::vector<uint8_t> two_bars(ve::Grid& g) {
  g.size = {20, 9, 9};
  std::vector<uint8_t> m(static_cast<std::size_t>(g.voxel_count()));
  for (int64_t i = 0; i < 20; ++i)
    for (int64_t k = 3; k <= 5; ++k) {
      m[static_cast<std::size_t>(g.linear_index(i, 2, k))] = 1;
      m[static_cast<std::size_t>(g.linear_index(i, 6, k))] = 1;
    }
  return m;
}

TEST(Centerline, RefusesPointsOutsideTheLumenOrUnreachable) {
  ve::Grid g;
  const std::vector<uint8_t> m = two_bars(g);
  auto message = [&](const Vec3& a, const Vec3& b) {
    try {
      ve::lumen_centerline(m, g, a, b, {}, "bars.nrrd");
    } catch (const ve::InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(message({1, 4, 4}, {18, 2, 4}).find("bars.nrrd: the start point"), std::string::npos);
  EXPECT_NE(message({1, 4, 4}, {18, 2, 4}).find("lies outside the lumen"), std::string::npos);
  EXPECT_NE(message({1, 2, 4}, {18, 2, 0}).find("the end point"), std::string::npos);
  EXPECT_NE(message({1, 2, 4}, {18, 6, 4}).find("is not connected to the start point"), std::string::npos);
  EXPECT_NE(message({-3, 2, 4}, {18, 2, 4}).find("lies outside the volume"), std::string::npos);
  EXPECT_NE(message({1, 2, 4}, {1, 2, 4}).find("coincide"), std::string::npos);
  EXPECT_EQ(message({1, 2, 4}, {18, 2, 4}), "");
}

// A way point 2 voxels off the bend's centre line: the voxel path visits it, and the smoothed path is drawn back to
// it by the pull: not at all (then it keeps to the centre), half way, or through it.
TEST(Centerline, WayPointsSteerThePathByTheirPull) {
  const BentTube tube;
  const auto m = tube.mask();
  const double a = M_PI / 4;  // half way round the quarter circle, 2 voxels outwards
  const Vec3 via{tube.cx + (tube.R + 2) * std::cos(a), tube.j0, tube.ck + (tube.R + 2) * std::sin(a)};
  const Vec3 via_world = tube.grid.index_to_world(via);
  auto gap_to_via = [&](double pull, double* worst_off_centre) {
    ve::CenterlineOptions o;
    o.way_point_pull = pull;
    const auto line = ve::lumen_centerline_via(m, tube.grid, {tube.start(), via, tube.end()}, o, "bent.nrrd");
    bool visited = false;
    for (const auto& w : line.voxel_path) visited |= norm(sub(w, tube.grid.index_to_world({std::round(via[0]), std::round(via[1]), std::round(via[2])}))) < 1e-9;
    EXPECT_TRUE(visited) << pull;
    double gap = 1e300;
    *worst_off_centre = 0;
    for (std::size_t i = 0; i + 1 < line.keyframes.size(); ++i) {
      const Vec3 &p = line.keyframes[i], &q = line.keyframes[i + 1];
      const Vec3 pq = sub(q, p);
      const double t = std::clamp(dot(sub(via_world, p), pq) / dot(pq, pq), 0.0, 1.0);
      gap = std::min(gap, norm(sub(via_world, {p[0] + t * pq[0], p[1] + t * pq[1], p[2] + t * pq[2]})));
      *worst_off_centre = std::max(*worst_off_centre, tube.distance(tube.grid.world_to_index(p)));
    }
    EXPECT_LT(norm(sub(line.keyframes.front(), tube.grid.index_to_world(tube.start()))), 1e-9);
    EXPECT_LT(norm(sub(line.keyframes.back(), tube.grid.index_to_world(tube.end()))), 1e-9);
    return gap;
  };
  double off_free = 0, off_half = 0, off_pinned = 0;
  const double free = gap_to_via(0, &off_free), half = gap_to_via(0.5, &off_half), pinned = gap_to_via(1, &off_pinned);
  std::printf("way point: gap %.3f / %.3f / %.3f voxels at pull 0 / 0.5 / 1; worst off the centre %.3f / %.3f / %.3f\n",
              free, half, pinned, off_free, off_half, off_pinned);
  EXPECT_GT(free, 1.5);       // the smoothing keeps to the centre, 2 voxels from the way point
  EXPECT_LT(off_free, 0.5);
  EXPECT_NEAR(half, 0.5 * free, 0.25 * free);
  EXPECT_LT(pinned, 0.25);  // the dense curve passes through it; the keyframes' chords, a sigma apart, nearly
}

TEST(Centerline, WayPointsOutsideTheLumenOrUnreachableAreNamed) {
  ve::Grid g;
  const std::vector<uint8_t> m = two_bars(g);
  auto message = [&](const Vec3& via) {
    try {
      ve::lumen_centerline_via(m, g, {{1, 2, 4}, via, {18, 2, 4}}, {}, "bars.nrrd");
    } catch (const ve::InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(message({9, 4, 4}).find("bars.nrrd: the way point"), std::string::npos) << message({9, 4, 4});
  EXPECT_NE(message({9, 4, 4}).find("lies outside the lumen"), std::string::npos);
  EXPECT_NE(message({9, 6, 4}).find("the way point"), std::string::npos);
  EXPECT_NE(message({9, 6, 4}).find("is not connected to the start point"), std::string::npos) << message({9, 6, 4});
  EXPECT_EQ(message({9, 2, 4}), "");
  EXPECT_EQ(message({9, 2.6, 4}), "");  // a voxel of wall nearest: the lumen voxel beside it stands in
}

TEST(Centerline, FloodFillIsSixConnected) {
  ve::Grid g;
  g.size = {4, 4, 1};
  ve::Volume v(g, ve::ScalarType::Int16);
  for (int64_t i = 0; i < 16; ++i) v.set_value(i, 50);
  v.set_value(g.linear_index(0, 0, 0), -1000);
  v.set_value(g.linear_index(1, 0, 0), -1000);
  v.set_value(g.linear_index(2, 1, 0), -1000);  // touches (1,0) only diagonally
  const auto lumen = ve::flood_fill_below(v, -900, 0, "ct.nii");
  EXPECT_EQ(std::count(lumen.begin(), lumen.end(), 1), 2);
  try {
    ve::flood_fill_below(v, -900, 5, "ct.nii");
    ADD_FAILURE();
  } catch (const ve::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("ct.nii: the start point"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("value 50, not below -900"), std::string::npos);
  }
}

TEST(Centerline, SmoothingKeepsEndsAndStraightLines) {
  const std::vector<Vec3> line{{0, 0, 0}, {0, 0, 1}, {0, 0, 5}, {0, 0, 10}};
  const auto s = ve::smooth_polyline(line, 2.0, 0.25);
  ASSERT_EQ(s.size(), 41u);
  EXPECT_EQ(s.front(), line.front());
  EXPECT_EQ(s.back(), line.back());
  for (std::size_t i = 0; i < s.size(); ++i) {
    EXPECT_EQ(s[i][0], 0.0);
    EXPECT_NEAR(s[i][2], 0.25 * static_cast<double>(i), 1e-9);
  }
  // A corner is rounded but the ends stay put.
  const auto corner = ve::smooth_polyline({{0, 0, 0}, {10, 0, 0}, {10, 10, 0}}, 2.0, 0.5);
  EXPECT_EQ(corner.front(), (Vec3{0, 0, 0}));
  EXPECT_EQ(corner.back(), (Vec3{10, 10, 0}));
  double closest = 1e9;
  for (const auto& p : corner) closest = std::min(closest, norm(sub(p, {10, 0, 0})));
  EXPECT_GT(closest, 0.5);
}

}  // namespace
