// A route to a lesion (route.h) on a scene whose answers are known in closed form: an airway tube (3.4 mm lumen
// radius above z = 45, 2 mm below, a 1.2 mm wall) in lung, a spherical lesion beside its narrow part, and two
// vessels across the needle's line, 2.5 mm and 7 mm from it. The scan is partial-volume averaged (4^3 samples a
// voxel), the masks are the voxel centres inside each shape, as a segmentation gives them.
#include <gtest/gtest.h>

#include <cmath>

#include "core/vec3_ops.h"
#include "path/camera_path.h"
#include "path/route.h"

namespace ve {
namespace {

using vec3::norm;
using vec3::sub;

constexpr double kTubeX = 20, kTubeY = 25, kNarrowBelowZ = 45, kWideRadius = 3.4, kNarrowRadius = 2.0, kWall = 1.2;
const Vec3 kLesion{38, 25, 30};
constexpr double kLesionRadius = 5;
// Vessels along y: (x, z) of the axis and the radius.
constexpr double kNearX = 28, kNearZ = 34, kFarX = 30, kFarZ = 21.5, kVesselRadius = 1.5;

double lumen_radius(double z) { return z >= kNarrowBelowZ ? kWideRadius : kNarrowRadius; }

// 1 lumen, 2 wall, 3 lesion, 4 near vessel, 5 far vessel, 0 lung.
int tissue(const Vec3& p) {
  const double r = std::hypot(p[0] - kTubeX, p[1] - kTubeY);
  if (r <= lumen_radius(p[2])) return 1;
  if (r <= lumen_radius(p[2]) + kWall) return 2;
  if (norm(sub(p, kLesion)) <= kLesionRadius) return 3;
  if (std::hypot(p[0] - kNearX, p[2] - kNearZ) <= kVesselRadius) return 4;
  if (std::hypot(p[0] - kFarX, p[2] - kFarZ) <= kVesselRadius) return 5;
  return 0;
}

struct Scene {
  Grid grid;
  Volume ct, labels;
  std::vector<uint8_t> lumen;
};

const Scene& scene() {
  static const Scene s = [] {
    Scene out;
    out.grid.size = {56, 50, 70};
    out.grid.spacing = {1, 1, 1};
    out.ct = Volume(out.grid, ScalarType::Int16);
    out.labels = Volume(out.grid, ScalarType::UInt8);
    out.lumen.assign(static_cast<std::size_t>(out.grid.voxel_count()), 0);
    const double hu[] = {-1000, 40, 30, 40, 40, -850};
    for (int64_t k = 0; k < out.grid.size[2]; ++k)
      for (int64_t j = 0; j < out.grid.size[1]; ++j)
        for (int64_t i = 0; i < out.grid.size[0]; ++i) {
          const int64_t v = out.grid.linear_index(i, j, k);
          double sum = 0;
          for (int s = 0; s < 64; ++s) {
            const Vec3 p{static_cast<double>(i) + ((s & 3) + 0.5) / 4 - 0.5, static_cast<double>(j) + (((s >> 2) & 3) + 0.5) / 4 - 0.5,
                         static_cast<double>(k) + (((s >> 4) & 3) + 0.5) / 4 - 0.5};
            const int t = tissue(p);
            sum += t == 0 ? hu[5] : hu[t - 1];
          }
          out.ct.set_value(v, std::round(sum / 64));
          const int t = tissue({static_cast<double>(i), static_cast<double>(j), static_cast<double>(k)});
          out.lumen[static_cast<std::size_t>(v)] = t == 1;
          if (t >= 3) out.labels.set_value(v, t - 2);
        }
    return out;
  }();
  return s;
}

RouteTarget lesion_target(bool with_ct) {
  const Scene& s = scene();
  RouteTarget t;
  t.labels = &s.labels;
  t.objects = {{1, "nodule"}, {2, "near vessel"}, {3, "far vessel"}};
  t.target_label = 1;
  if (with_ct) t.ct = &s.ct;
  return t;
}

TEST(Route, EndsAtTheAirwayPointNearestTheLesionAndMeasuresTheNeedle) {
  const Scene& s = scene();
  const Route r = plan_route(s.lumen, s.grid, lesion_target(true), {}, "scene");
  // The lumen's point nearest the lesion is on the narrow tube's side facing it, at the lesion's height.
  const Vec3 nearest_true{kTubeX + kNarrowRadius, kTubeY, kLesion[2]};
  EXPECT_LT(norm(sub(r.end, nearest_true)), 1.0);
  EXPECT_FALSE(r.stopped_by_scope);
  ASSERT_EQ(r.branches.size(), 1u);
  EXPECT_EQ(r.branches[0].generation, 0);
  EXPECT_NEAR(r.view_direction[0], 1.0, 0.02);
  // Exit at the lumen's surface, the lesion's surface at x = 33: the reach is their distance along the view.
  EXPECT_NEAR(r.exit_point[0], kTubeX + kNarrowRadius, 0.5);
  const double reach_true = (kLesion[0] - kLesionRadius) - (kTubeX + kNarrowRadius);
  EXPECT_NEAR(r.needle_reach_mm, reach_true, 0.5);
  EXPECT_NEAR(r.lesion_entry[0], kLesion[0] - kLesionRadius, 0.5);
  // The near vessel is 2.5 mm from the needle's line (its axis 4 mm above it, radius 1.5); the far one 7 mm.
  ASSERT_EQ(r.near_needle.size(), 1u);
  EXPECT_EQ(r.near_needle[0].name, "near vessel");
  EXPECT_NEAR(r.near_needle[0].distance_mm, kNearZ - kLesion[2] - kVesselRadius, 0.5);
  // Narrowest lumen: the narrow part's 4 mm diameter.
  EXPECT_NEAR(r.narrowest_lumen_mm, 2 * kNarrowRadius, 1.0);
  // From the top slice (z = 69) down the axis to the lesion's height, then out to the wall.
  EXPECT_NEAR(r.length_mm, 69 - kLesion[2] + kNarrowRadius, 4.0);
}

// Without the scan each surface is where the mask's trilinear interpolation crosses one half: between the last
// voxel centre inside and the first outside, up to half a voxel from the true surface, so the reach is off by up to
// one voxel (here by exactly that: both surfaces lie on voxel centres).
TEST(Route, MasksAlonePlaceEachSurfaceWithinHalfAVoxel) {
  const Scene& s = scene();
  const Route r = plan_route(s.lumen, s.grid, lesion_target(false), {}, "scene");
  EXPECT_NEAR(r.exit_point[0], kTubeX + kNarrowRadius, 0.5 + 1e-3);
  EXPECT_NEAR(r.lesion_entry[0], kLesion[0] - kLesionRadius, 0.5 + 1e-3);
  const double reach_true = (kLesion[0] - kLesionRadius) - (kTubeX + kNarrowRadius);
  EXPECT_NEAR(r.needle_reach_mm, reach_true, 1.0 + 1e-3);
  ASSERT_EQ(r.near_needle.size(), 1u);
  EXPECT_NEAR(r.near_needle[0].distance_mm, kNearZ - kLesion[2] - kVesselRadius, 0.5 + 1e-3);
}

TEST(Route, StopsWhereTheLumenNarrowsBelowTheScope) {
  const Scene& s = scene();
  RouteOptions o;
  o.scope_mm = 5;  // the wide part is 6.8 mm across, the narrow one 4
  const Route r = plan_route(s.lumen, s.grid, lesion_target(true), o, "scene");
  EXPECT_TRUE(r.stopped_by_scope);
  EXPECT_GE(r.end[2], kNarrowBelowZ - 1.5);
  EXPECT_GE(r.narrowest_lumen_mm, 5.0);
  // The needle now starts from higher up: longer than from the nearest point.
  EXPECT_GT(r.needle_reach_mm, (kLesion[0] - kLesionRadius) - (kTubeX + kNarrowRadius) + 5);
  o.scope_mm = 3;
  EXPECT_FALSE(plan_route(s.lumen, s.grid, lesion_target(true), o, "scene").stopped_by_scope);
}

TEST(Route, APointTargetIsItsOwnEntry) {
  const Scene& s = scene();
  RouteTarget t;
  t.point = {34, 25, 30};
  const Route r = plan_route(s.lumen, s.grid, t, {}, "scene");
  EXPECT_LT(norm(sub(r.lesion_entry, t.point)), 1e-9);
  EXPECT_TRUE(r.near_needle.empty());
}

// A point in the lumen itself: the route ends there, the needle has nothing to cross, and nothing is undefined.
TEST(Route, APointInsideTheAirwayGivesAZeroReach) {
  const Scene& s = scene();
  RouteTarget t;
  t.point = {kTubeX, kTubeY, 50};
  const Route r = plan_route(s.lumen, s.grid, t, {}, "scene");
  EXPECT_LT(norm(sub(r.end, t.point)), 1e-9);
  EXPECT_NEAR(norm(r.view_direction), 1.0, 1e-12);
  EXPECT_TRUE(std::isfinite(r.needle_reach_mm));
  EXPECT_LT(r.needle_reach_mm, 5.0);
}

TEST(Route, TheLastFramesTurnToTheLesion) {
  std::vector<CameraFrame> frames(20);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    frames[i].eye = {0, 0, -static_cast<double>(i)};
    frames[i].look_at = {0, 0, -static_cast<double>(i) - 10};
    frames[i].up = {0, -1, 0};
  }
  const std::vector<CameraFrame> before = frames;
  const Vec3 target{30, 0, -19};
  turn_towards(frames, target);
  const CameraFrame& last = frames.back();
  const Vec3 d = vec3::unit(sub(last.look_at, last.eye)), want = vec3::unit(sub(target, last.eye));
  EXPECT_NEAR(vec3::dot(d, want), 1.0, 1e-9);
  EXPECT_NEAR(vec3::dot(last.up, d), 0.0, 1e-9);
  // Only the last 15 % turn.
  for (std::size_t i = 0; i + 3 < frames.size(); ++i) EXPECT_EQ(frames[i].look_at, before[i].look_at) << i;
}

}  // namespace
}  // namespace ve
