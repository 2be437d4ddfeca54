// A route to the chest phantom's nodule (route.h) through the tree vesegment airway finds, against the phantom's
// own geometry: the route ends within 3 mm of the true tree's point nearest the nodule, and the needle's reach and
// every vessel's distance from the needle agree with the analytic airway capsules, nodule sphere and artery
// polylines within 0.5 mm.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "core/chest_phantom.h"
#include "core/vec3_ops.h"
#include "path/route.h"
#include "segment/airway.h"

namespace ve {
namespace {

using vec3::add;
using vec3::norm;
using vec3::scale;
using vec3::sub;

bool in_true_lumen(const ChestPhantom& p, const Vec3& x) {
  for (const PhantomBranch& b : p.branches)
    if (distance_to_segment(x, b.from, b.to) <= b.lumen_radius_mm) return true;
  return false;
}

// The true airway's surface point nearest the nodule: over the branches' capsules.
Vec3 true_nearest_airway_point(const ChestPhantom& p) {
  double best = 1e300;
  Vec3 out{};
  for (const PhantomBranch& b : p.branches) {
    Vec3 axis;
    const double d = distance_to_segment(p.nodule_centre, b.from, b.to, &axis) - b.lumen_radius_mm;
    if (d < best) best = d, out = add(axis, scale(vec3::unit(sub(p.nodule_centre, axis)), b.lumen_radius_mm));
  }
  return out;
}

// From the lesion-facing end of the route: where the ray leaves the true lumen, and meets the true nodule.
double true_reach(const ChestPhantom& p, const Vec3& from, const Vec3& u) {
  double t_exit = 0;
  while (in_true_lumen(p, add(from, scale(u, t_exit + 0.005)))) t_exit += 0.005;
  const Vec3 oc = sub(from, p.nodule_centre);
  const double b = vec3::dot(oc, u), c = vec3::dot(oc, oc) - p.nodule_radius_mm * p.nodule_radius_mm;
  const double t_in = -b - std::sqrt(b * b - c);
  return t_in - t_exit;
}

double true_vessel_distance(const ChestPhantom& p, const Vec3& a, const Vec3& b) {
  double best = 1e300;
  for (const PhantomVessel& v : p.vessels)
    for (std::size_t i = 1; i < v.points.size(); ++i)
      for (int s = 0; s <= 1000; ++s) {
        const Vec3 x = add(a, scale(sub(b, a), s / 1000.0));
        best = std::min(best, distance_to_segment(x, v.points[i - 1], v.points[i]) - v.radius_mm);
      }
  return std::max(0.0, best);
}

class RouteOnPhantom : public ::testing::TestWithParam<uint64_t> {};

TEST_P(RouteOnPhantom, AgreesWithItsGeometry) {
  ChestPhantomOptions o;
  o.seed = GetParam();
  o.threads = 2;
  const ChestPhantom p = make_chest_phantom(o);
  AirwayOptions ao;
  ao.threads = 2;
  const AirwaySegmentation airway = segment_airway(p.ct, ao, "phantom");
  RouteTarget target;
  target.labels = &p.labels;
  for (int l = kChestLungVessels; l <= kChestBone; ++l) target.objects.push_back({static_cast<uint32_t>(l), chest_label_name(l)});
  target.target_label = kChestNodule;
  target.ct = &p.ct;
  const Route r = plan_route(airway.lumen, p.ct.grid(), target, {}, "phantom");
  const double end_error = norm(sub(r.end, true_nearest_airway_point(p)));
  const double reach = true_reach(p, r.end, r.view_direction);
  std::printf("seed %llu: route %.1f mm, end %.2f mm from the true nearest point, reach %.2f mm (true %.2f)",
              static_cast<unsigned long long>(GetParam()), r.length_mm, end_error, r.needle_reach_mm, reach);
  EXPECT_LT(end_error, 3.0);
  EXPECT_NEAR(r.needle_reach_mm, reach, 0.5);
  const double vessel = true_vessel_distance(p, r.exit_point, r.lesion_entry);
  const NeedleNeighbour* reported = nullptr;
  for (const NeedleNeighbour& n : r.near_needle)
    if (n.label == kChestLungVessels) reported = &n;
  std::printf(", lung vessels %.2f mm from the needle (reported %s)\n", vessel,
              reported ? std::to_string(reported->distance_mm).c_str() : "none");
  if (vessel < kNeedleClearanceMm - 0.5) {
    ASSERT_NE(reported, nullptr);
    EXPECT_NEAR(reported->distance_mm, vessel, 0.5);
  } else if (vessel > kNeedleClearanceMm + 0.5) {
    EXPECT_EQ(reported, nullptr);
  }
}

// Seeds whose nodules lie, measured 2026-12-24, at various depths and sides of the tree.
INSTANTIATE_TEST_SUITE_P(Seeds, RouteOnPhantom, ::testing::Values(1u, 2u, 3u, 5u));

}  // namespace
}  // namespace ve
