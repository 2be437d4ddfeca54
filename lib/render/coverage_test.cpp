// Wall coverage on analytic phantoms: the marching-tetrahedra area of a sphere and a tube against 4 pi r^2 and
// 2 pi r L; a one-way flight down a straight tube against the seen area that the camera's frustum and the limits
// predict (computed here from the geometry alone); there and back sees all of the wall between the path's ends;
// the shards of a flight merge into the single run's record; a bent tube's inner side is reported missed.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "core/phantom.h"
#include "octree/field.h"
#include "render/coverage.h"
#include "render/render_testing.h"
#include "render/renderer.h"

namespace ve {
namespace {

using std::numbers::pi;

double isosurface_area(const Volume& v, double iso) {
  const Grid& g = v.grid();
  const Mat3 a = g.index_to_world_linear();
  double area = 0;
  for (int64_t k = 0; k + 1 < g.size[2]; ++k)
    for (int64_t j = 0; j + 1 < g.size[1]; ++j)
      for (int64_t i = 0; i + 1 < g.size[0]; ++i) {
        float c[8];
        for (int n = 0; n < 8; ++n)
          c[n] = static_cast<float>(v.value(i + (n & 1), j + ((n >> 1) & 1), k + ((n >> 2) & 1)));
        area += cell_isosurface_area(c, iso, a);
      }
  return area;
}

TEST(CellIsosurfaceArea, PlaneThroughACell) {
  // f = x - 0.3 on a cell of 2 x 3 x 5 mm: the plane x = 0.3 cuts it in a 3 x 5 mm rectangle.
  float c[8];
  for (int n = 0; n < 8; ++n) c[n] = static_cast<float>((n & 1) - 0.3);
  EXPECT_NEAR(cell_isosurface_area(c, 0.0, {2, 0, 0, 0, 3, 0, 0, 0, 5}), 15.0, 1e-5);
  // f = x + y + z, iso 1.5 on the unit cube: the regular hexagon through the edges' midpoints, (3 sqrt 3 / 2) s^2
  // with side s = sqrt(2) / 2.
  for (int n = 0; n < 8; ++n) c[n] = static_cast<float>((n & 1) + ((n >> 1) & 1) + ((n >> 2) & 1));
  EXPECT_NEAR(cell_isosurface_area(c, 1.5, {1, 0, 0, 0, 1, 0, 0, 0, 1}), 3 * std::sqrt(3.0) / 2 * 0.5, 1e-6);
  for (int n = 0; n < 8; ++n) c[n] = 2;  // no crossing
  EXPECT_EQ(cell_isosurface_area(c, 1.5, {1, 0, 0, 0, 1, 0, 0, 0, 1}), 0.0);
}

TEST(CellIsosurfaceArea, SphereOnAnAnisotropicGrid) {
  Grid g;
  g.size = {46, 38, 28};
  g.spacing = {0.6, 0.75, 1.1};
  const Vec3 centre{13.1, 14.2, 14.9};
  const double r = 9.0;
  const Volume v = sample_phantom(sphere_phantom(centre, r), g, ScalarType::Float32);
  const double area = isosurface_area(v, 0.0), expected = 4 * pi * r * r;
  EXPECT_NEAR(area / expected, 1.0, 0.01) << area << " mm2 against " << expected;
}

// A straight tube of lumen radius R along z through the middle of the grid (1 mm voxels), the wall at -500.
struct Tube {
  static constexpr double kR = 8, kCentre = 20;
  Grid grid;
  Volume scan, lumen;
  Octree octree;
  Tube(int64_t length) {
    grid.size = {41, 41, length};
    scan = sample_phantom(airway_phantom({{{kCentre, kCentre, -20}, {kCentre, kCentre, double(length) + 20}}}, kR, 3.0, 2.0), grid,
                          ScalarType::Int16);
    lumen = Volume(grid, ScalarType::UInt8);
    for (int64_t k = 0; k < grid.size[2]; ++k)
      for (int64_t j = 0; j < grid.size[1]; ++j)
        for (int64_t i = 0; i < grid.size[0]; ++i)
          if (std::hypot(double(i) - kCentre, double(j) - kCentre) < kR) lumen.set_value(grid.linear_index(i, j, k), 1);
    octree = Octree::build(scan, nullptr, {}, 4);
  }
};

Scene wall_scene() { return testing::one_surface(-500); }

CameraFrame axis_camera(double z, double direction, double fov) {
  CameraFrame c;
  c.eye = {Tube::kCentre, Tube::kCentre, z};
  c.look_at = {Tube::kCentre, Tube::kCentre, z + direction * 10};
  c.up = {0, 1, 0};
  c.fov_deg = fov;
  return c;
}

// Renders the frames and returns the record of their coverage.
CoverageRecord fly(const Volume& scan, const Octree& octree, const Wall& wall, const Scene& scene,
                   const std::vector<CameraFrame>& path, const std::vector<int>& frames, int size = 256) {
  RenderOptions o;
  o.threads = 2;
  o.record_wall_hits = true;
  Renderer renderer(scan, nullptr, octree, scene, o);
  FrameImages img;
  img.width = img.height = size;
  CoverageRecord r;
  r.wall = wall;
  CoverageTracker tracker(r.wall, r.limits);
  for (int f : frames) {
    renderer.render(path[static_cast<std::size_t>(f)], img);
    tracker.add_frame(f, img);
  }
  r.first_seen = tracker.first_seen();
  for (const auto& c : path) r.eyes.push_back(c.eye);
  r.frames = frames;
  std::sort(r.frames.begin(), r.frames.end());
  return r;
}

std::vector<int> all_frames(std::size_t n) {
  std::vector<int> f(n);
  for (std::size_t i = 0; i < n; ++i) f[i] = static_cast<int>(i);
  return f;
}

TEST(Wall, TubeAreaIsTheCylinders) {
  const Tube tube(120);
  const Wall wall = find_wall(tube.scan, -500, tube.lumen);
  const double expected = 2 * pi * Tube::kR * double(tube.grid.size[2] - 1);
  EXPECT_NEAR(wall.total_area_mm2() / expected, 1.0, 0.01);
  // The wall's outer surface (lung at R + 3 mm) is a surface cell too, but far from the lumen.
  for (std::size_t w = 0; w < wall.cell.size(); ++w) {
    const Vec3 c = wall.centre(w);
    EXPECT_LT(std::hypot(c[0] - Tube::kCentre, c[1] - Tube::kCentre), Tube::kR + 1.0);
  }
}

TEST(Coverage, OneWayFlightSeesWhatTheFrustumAndTheLimitsAllow) {
  const Tube tube(200);
  const Wall wall = find_wall(tube.scan, -500, tube.lumen);
  const double fov = 90, e0 = 20, e1 = 120;
  std::vector<CameraFrame> path;
  for (double z = e0; z <= e1 + 1e-9; z += 1) path.push_back(axis_camera(z, 1, fov));
  const CoverageRecord r = fly(tube.scan, tube.octree, wall, wall_scene(), path, all_frames(path.size()));
  // Geometry: a wall point at angle theta around the axis, a ahead of an eye, lies in the square image when
  // R max(|cos|, |sin|) <= a tan(F/2); within the angle limit when R / sqrt(R^2 + a^2) >= cos(max angle) and the
  // distance limit when sqrt(R^2 + a^2) <= max distance. With eyes every mm (less than the window), the wall seen
  // runs from e0 + a_min(theta) to the last eye + a_max.
  const double R = Tube::kR, tan_half = std::tan(fov / 2 * pi / 180);
  const double a_max = std::min(R * std::tan(r.limits.max_angle_deg * pi / 180),
                                std::sqrt(r.limits.max_distance_mm * r.limits.max_distance_mm - R * R));
  const double z_top = double(tube.grid.size[2] - 1);
  double expected = 0;
  const int steps = 36000;
  for (int s = 0; s < steps; ++s) {
    const double theta = (s + 0.5) * 2 * pi / steps;
    const double a_min = R * std::max(std::abs(std::cos(theta)), std::abs(std::sin(theta))) / tan_half;
    expected += R * (2 * pi / steps) * std::max(0.0, std::min(z_top, e1 + a_max) - (e0 + a_min));
  }
  const double total = wall.total_area_mm2(), seen = r.seen_area_mm2();
  std::printf("straight tube, one way: seen %.1f mm2, geometry %.1f mm2, wall %.1f mm2: off by %.3f %% of the wall\n",
              seen, expected, total, 100 * (seen - expected) / total);
  EXPECT_NEAR(seen, expected, 0.01 * total) << "seen " << seen << " mm2, geometry " << expected << " mm2 of "
                                            << total << " mm2";
  // The per-frame curve rises to the total.
  const auto cumulative = r.cumulative_percent();
  EXPECT_NEAR(cumulative.back(), 100 * seen / total, 1e-9);
  EXPECT_TRUE(std::is_sorted(cumulative.begin(), cumulative.end()));
  // Nothing behind the first eye's blind zone's near edge is seen, all of the wall past its far edge is.
  for (std::size_t w = 0; w < wall.cell.size(); ++w) {
    const double z = wall.centre(w)[2];
    if (z < e0 + R * std::sqrt(0.5) / tan_half - 1) {
      EXPECT_LT(r.first_seen[w], 0) << "z " << z;
    }
    if (z > e0 + R / tan_half + 1 && z < e1 + a_max - 1) {
      EXPECT_GE(r.first_seen[w], 0) << wall.centre(w)[0] << ", " << wall.centre(w)[1] << ", " << z;
    }
  }

  // Shards of the same flight (every third frame) merge into the single run's record, to the byte.
  std::vector<CoverageRecord> shards;
  for (int s = 0; s < 3; ++s) {
    std::vector<int> frames;
    for (int f = s; f < static_cast<int>(path.size()); f += 3) frames.push_back(f);
    shards.push_back(fly(tube.scan, tube.octree, wall, wall_scene(), path, frames));
  }
  const CoverageRecord merged = merge_coverage(shards, {"a", "b", "c"});
  EXPECT_EQ(merged.first_seen, r.first_seen);
  EXPECT_EQ(coverage_json(merged), coverage_json(r));
  EXPECT_THROW(merge_coverage({shards[0], shards[0]}, {"a", "a"}), InputError);  // a frame twice
}

TEST(Coverage, ThereAndBackSeesAllOfTheWallBetweenThePathsEnds) {
  const Tube tube(160);
  const Wall wall = find_wall(tube.scan, -500, tube.lumen);
  const double e0 = 30, e1 = 130;
  std::vector<CameraFrame> path;
  for (double z = e0; z <= e1 + 1e-9; z += 1) path.push_back(axis_camera(z, 1, 90));
  for (double z = e1; z >= e0 - 1e-9; z -= 1) path.push_back(axis_camera(z, -1, 90));
  const CoverageRecord r = fly(tube.scan, tube.octree, wall, wall_scene(), path, all_frames(path.size()));
  double between = 0, seen_between = 0;
  for (std::size_t w = 0; w < wall.cell.size(); ++w) {
    const double z = wall.centre(w)[2];
    if (z < e0 || z > e1) continue;
    between += wall.area_mm2[w];
    if (r.first_seen[w] >= 0) seen_between += wall.area_mm2[w];
  }
  EXPECT_GT(between, 0);
  EXPECT_EQ(seen_between, between);
}

TEST(Coverage, BentTubeMissesTheInnerSideOfTheBend) {
  // In along +z, a quarter circle of radius 3R round the centre C in the x-z plane, out along +x.
  const double R = 6, bend = 18;
  const Vec3 start{24, 20, -10}, c0{24, 20, 50}, centre{24 + bend, 20, 50}, c1{24 + bend, 20, 50 + bend},
      end{130, 20, 50 + bend};
  std::vector<Vec3> line{start, c0};
  const int arc_steps = 32;
  for (int s = 1; s <= arc_steps; ++s) {
    const double phi = pi - (pi / 2) * s / arc_steps;
    line.push_back({centre[0] + bend * std::cos(phi), 20, centre[2] + bend * std::sin(phi)});
  }
  line.push_back(end);
  std::vector<TubeSegment> segments;
  for (std::size_t i = 0; i + 1 < line.size(); ++i) segments.push_back({line[i], line[i + 1]});
  Grid g;
  g.size = {116, 40, 84};
  const Volume scan = sample_phantom(airway_phantom(segments, R, 3.0, 2.0), g, ScalarType::Int16);
  Volume lumen(g, ScalarType::UInt8);
  for (int64_t v = 0; v < g.voxel_count(); ++v) lumen.set_value(v, scan.value(v) < -900 ? 1 : 0);
  const Octree octree = Octree::build(scan, nullptr, {}, 4);
  const Wall wall = find_wall(scan, -500, lumen);

  // Eyes every mm along the centre line from z = 5, looking along its tangent, to x = 90 on the way out.
  std::vector<CameraFrame> path;
  auto add = [&](const Vec3& eye, const Vec3& dir) {
    CameraFrame c;
    c.eye = eye;
    c.look_at = {eye[0] + dir[0], eye[1] + dir[1], eye[2] + dir[2]};
    c.up = {0, 1, 0};
    c.fov_deg = 90;
    path.push_back(c);
  };
  for (double z = 5; z < 50; z += 1) add({24, 20, z}, {0, 0, 1});
  const int bend_frames = static_cast<int>(std::round(bend * pi / 2));
  for (int s = 0; s < bend_frames; ++s) {
    const double phi = pi - (pi / 2) * s / bend_frames;
    add({centre[0] + bend * std::cos(phi), 20, centre[2] + bend * std::sin(phi)}, {std::sin(phi), 0, -std::cos(phi)});
  }
  for (double x = c1[0]; x <= 90; x += 1) add({x, 20, c1[2]}, {1, 0, 0});
  CoverageRecord r = fly(scan, octree, wall, wall_scene(), path, all_frames(path.size()), 192);

  // Geometry: from an eye on the arc (radius 3R round C) the inner wall (radius 2R) at the bend's plane lies at
  // more than 45 degrees from the tangent, outside a 90-degree frustum; the outer wall is seen face-on.
  const auto patches = r.unseen_patches();
  const UnseenPatch* inner = nullptr;
  const Vec3 inner_mid{centre[0] - (bend - R) * std::sqrt(0.5), 20, centre[2] + (bend - R) * std::sqrt(0.5)};
  for (const UnseenPatch& p : patches)
    if (p.area_mm2 >= r.min_patch_mm2 && (!inner || std::hypot(p.centroid[0] - inner_mid[0], p.centroid[2] - inner_mid[2]) <
                                                        std::hypot(inner->centroid[0] - inner_mid[0], inner->centroid[2] - inner_mid[2])))
      inner = &p;
  ASSERT_NE(inner, nullptr);
  std::printf("bent tube: inner patch %.1f mm2, centroid %.2f, %.2f, %.2f, nearest frame %d; %zu patches\n",
              inner->area_mm2, inner->centroid[0], inner->centroid[1], inner->centroid[2], inner->nearest_frame,
              patches.size());
  const double dx = inner->centroid[0] - centre[0], dz = inner->centroid[2] - centre[2];
  // On the inner side of the bend, in the bend's angular range, near the bend's plane.
  EXPECT_LT(std::hypot(dx, dz), bend - R / 2) << "centroid " << inner->centroid[0] << ", " << inner->centroid[1]
                                              << ", " << inner->centroid[2];
  EXPECT_LT(dx, 0);
  EXPECT_GT(dz, 0);
  EXPECT_NEAR(inner->centroid[1], 20, 1.0);
  // At least a strip 2 mm wide along the inner quarter circle (radius 2R), which lies outside every frustum; at most
  // the inner half of the bend.
  EXPECT_GT(inner->area_mm2, 2 * (pi / 2) * (bend - R));
  EXPECT_LT(inner->area_mm2, pi * R * (pi / 2) * bend);
  EXPECT_GE(inner->nearest_frame, 45);
  EXPECT_LT(inner->nearest_frame, 45 + bend_frames);
  // The outer side of the bend, near its plane and away from its ends (where the arc's chords meet the straight
  // tubes), is all seen.
  for (std::size_t w = 0; w < wall.cell.size(); ++w) {
    const Vec3 p = wall.centre(w);
    if (p[0] < centre[0] - 4 && p[2] > centre[2] + 4 && std::abs(p[1] - 20) < R / 2 &&
        std::hypot(p[0] - centre[0], p[2] - centre[2]) > bend + R / 2) {
      EXPECT_GE(r.first_seen[w], 0) << p[0] << ", " << p[1] << ", " << p[2];
    }
  }
  // The label volume carries the patch, on the lumen side of its cells.
  const Volume unseen = r.unseen_volume();
  int64_t labelled = 0;
  for (int64_t v = 0; v < g.voxel_count(); ++v)
    if (unseen.value(v) == inner->label) {
      ++labelled;
      EXPECT_LE(scan.value(v), -500);
    }
  EXPECT_GT(labelled, 0);
}

// A small record written, read back and written again gives the same text; damaged files are refused by name.
TEST(CoverageRecord, RoundTripAndDamagedFiles) {
  const Tube tube(40);
  CoverageRecord r;
  r.wall = find_wall(tube.scan, -500, tube.lumen);
  r.eyes = {{20, 20, 5}, {20, 20, 6}, {20, 20, 7}};
  r.frames = {0, 2};
  r.first_seen.assign(r.wall.cell.size(), -1);
  for (std::size_t w = 0; w < r.first_seen.size(); w += 3) r.first_seen[w] = w % 2 ? 0 : 2;
  const std::string text = coverage_json(r);
  const std::string dir = ::testing::TempDir();
  auto write = [&](const std::string& name, const std::string& body) {
    const std::string path = dir + "/" + name;
    FILE* f = std::fopen(path.c_str(), "wb");
    std::fwrite(body.data(), 1, body.size(), f);
    std::fclose(f);
    return path;
  };
  const CoverageRecord back = read_coverage(write("coverage.json", text));
  EXPECT_EQ(coverage_json(back), text);
  EXPECT_EQ(back.first_seen, r.first_seen);
  auto damaged = [&](const std::string& from, const std::string& to) {
    std::string t = text;
    const auto at = t.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    t.replace(at, from.size(), to);
    return write("damaged.json", t);
  };
  EXPECT_THROW(read_coverage(damaged("verender-coverage", "something-else")), InputError);
  EXPECT_THROW(read_coverage(damaged("\"first_seen\":[", "\"first_seen\":[1,")), InputError);  // lengths differ
  EXPECT_THROW(read_coverage(damaged("\"cells\":[", "\"cells\":[999999999999,")), InputError);
  EXPECT_THROW(read_coverage(damaged("\"index\":2", "\"index\":7")), InputError);  // not a path frame
  EXPECT_THROW(read_coverage(write("truncated.json", text.substr(0, text.size() / 2))), InputError);
}

}  // namespace
}  // namespace ve
