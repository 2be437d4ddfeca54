// Internal to lib/core's chest phantom (chest_phantom.cpp): the reference chest's anatomy, scaled into the field of
// view, that the airway tree, the nodule and the painting are laid out in.
#pragma once
#include "core/phantom_painting.h"

namespace ve::phantom_detail {

// ---- The chest's anatomy ----------------------------------------------------------------------------------------
// A reference chest in mm for the default 220 x 180 x 240 mm field of view, scaled as a whole by the smallest ratio
// of the field of view to it, so that it keeps its proportions (and its organs their clearances) in any box. LPS:
// +x is the patient's left, +y the back, +z the head. The body is centred on the box.

class ChestAnatomy {
 public:
  static constexpr double kFarOutside = -4;  // mm: a lung distance below this is not refined
  // From the field of view alone, not the grid: the anatomy, and so the truth, is the same on any grid.
  explicit ChestAnatomy(const ChestPhantomOptions& o) {
    s = reference_scale(o);
    for (int a = 0; a < 3; ++a) {
      box_lo[a] = -0.5 * o.size_mm[a];
      box_hi[a] = 0.5 * o.size_mm[a];
    }
    trachea_x = 0;
    trachea_y = mm(ref::kTracheaY);
    carina_z = mm(ref::kCarinaZ);
    build_aorta();
    build_ribs();
    trunk_split = add(at(ref::kTrunkSplit), {0, 0, carina_z});
    trunk_root = add(at(ref::kTrunkRoot), {0, 0, carina_z});
  }

  double mm(double reference_mm) const { return s * reference_mm; }
  Vec3 at(const Vec3& reference) const { return scale(reference, s); }

  double body_sdf(const Vec3& p) const { return ellipse_sdf(p[0], p[1], mm(ref::kBodySemiX), mm(ref::kBodySemiY)); }
  double muscle_sdf(const Vec3& p) const {
    return ellipse_sdf(p[0], p[1], mm(ref::kBodySemiX - ref::kFat), mm(ref::kBodySemiY - ref::kFat));
  }
  double cavity_sdf(const Vec3& p) const {
    return ellipse_sdf(p[0], p[1], mm(ref::kBodySemiX - ref::kChestWall), mm(ref::kBodySemiY - ref::kChestWall));
  }
  double heart_sdf(const Vec3& p) const { return ellipsoid_sdf(p, at(ref::kHeartCentre), at(ref::kHeartSemi)); }
  double liver_sdf(const Vec3& p) const { return ellipsoid_sdf(p, at(ref::kLiverCentre), at(ref::kLiverSemi)); }
  double esophagus_sdf(const Vec3& p) const {
    return disc_sdf(p, mm(ref::kEsophagusX), mm(ref::kEsophagusY), mm(ref::kEsophagusRadius));
  }

  // Lung 1 is the right one (x < 0), 2 the left: an ellipsoid inside the chest cavity, kept off the mediastinum,
  // the heart with its fat, the spine and the oesophagus.
  double lung_base_sdf(const Vec3& p, int lung) const {
    const double side = lung == 1 ? -1.0 : 1.0;
    const Vec3 c = at({side * ref::kLungCentre[0], ref::kLungCentre[1], ref::kLungCentre[2]});
    double d = std::min(ellipsoid_sdf(p, c, at(ref::kLungSemi)), side * p[0] - mm(ref::kMediastinumHalfWidth));
    if (d < kFarOutside) return d;  // no need for the rest: the painter skips it either way
    d = std::min(d, cavity_sdf(p));
    d = std::min(d, -heart_sdf(p) - mm(ref::kPericardialFat));
    d = std::min(d, -vertebral_body_sdf(p, s) - mm(ref::kLungMarginSpine));
    return std::min(d, -esophagus_sdf(p) - mm(ref::kLungMarginEsophagus));
  }
  // The lung as the airway tree sees it: also clear of the aorta with its fat and of the pulmonary trunk, which are
  // laid over the lung afterwards.
  double lung_sdf(const Vec3& p, int lung) const {
    double d = lung_base_sdf(p, lung);
    d = std::min(d, polyline_distance(p, aorta) - mm(ref::kAortaRadius + ref::kAortaSleeve));
    return std::min(d,
                    point_segment_distance(p, trunk_split, trunk_root) - mm(ref::kTrunkRadius + ref::kTrunkLungMargin));
  }

  double sternum_sdf(const Vec3& p) const {
    return std::min(ellipse_sdf(p[0], p[1] - mm(ref::kSternumY), mm(ref::kSternumSemiX), mm(ref::kSternumSemiY)),
                    slab_sdf(p[2], mm(ref::kSternumBottom), mm(ref::kSternumTop)));
  }

  double s = 1;             // the reference chest's scale
  Vec3 box_lo{}, box_hi{};  // the field of view
  double trachea_x = 0, trachea_y = 0, carina_z = 0;
  std::vector<Vec3> aorta;
  Vec3 trunk_split{}, trunk_root{};
  std::vector<std::vector<Vec3>> ribs;

 private:
  // Up from the heart in front and to the right of the trachea, over the left main bronchus round the trachea's
  // left side, and down beside the spine: the arch is a spiral about the trachea's axis rising and falling as a sine.
  void build_aorta() {
    const double ax = mm(ref::kAscendingX), ay = mm(ref::kAscendingY), dx = mm(ref::kDescendingX),
                 dy = mm(ref::kDescendingY);
    const double base = carina_z + mm(ref::kArchBaseAboveCarina), rise = mm(ref::kArchRise);
    const double a0 = std::atan2(ay - trachea_y, ax - trachea_x), a1 = std::atan2(dy - trachea_y, dx - trachea_x);
    const double r0 = std::hypot(ax - trachea_x, ay - trachea_y), r1 = std::hypot(dx - trachea_x, dy - trachea_y);
    aorta.push_back({ax, ay, mm(ref::kAscendingStartZ)});
    for (int i = 0; i <= ref::kArchPoints; ++i) {
      const double t = static_cast<double>(i) / ref::kArchPoints, a = a0 + t * (a1 - a0), r = r0 + t * (r1 - r0);
      aorta.push_back({trachea_x + r * std::cos(a), trachea_y + r * std::sin(a), base + rise * std::sin(kPi * t)});
    }
    aorta.push_back({dx, dy, box_lo[2] - mm(ref::kAortaRadius)});
  }
  // Arcs from beside the spine round the chest wall to the front, falling towards the front as ribs do.
  void build_ribs() {
    const double a = mm(ref::kBodySemiX - ref::kRibDepth), b = mm(ref::kBodySemiY - ref::kRibDepth);
    const double p0 = radians(ref::kRibStartDegrees), p1 = radians(ref::kRibEndDegrees);
    for (int level = 0; level < ref::kRibLevels; ++level)
      for (const double side : {-1.0, 1.0}) {
        std::vector<Vec3> rib;
        for (int i = 0; i < ref::kRibPoints; ++i) {
          const double t = static_cast<double>(i) / (ref::kRibPoints - 1), psi = p0 + t * (p1 - p0);
          rib.push_back({side * a * std::sin(psi), b * std::cos(psi),
                         mm(ref::kTopRibZ - ref::kRibStep * level - ref::kRibDrop * t)});
        }
        ribs.push_back(std::move(rib));
      }
  }
};

}  // namespace ve::phantom_detail
