// The gas-holding phantoms without an airway (chest_phantom.h, make_gas_phantom): an abdomen, a pelvis and a head.
#include "core/chest_phantom.h"

#include "core/phantom_painting.h"

namespace ve {
namespace {

using namespace phantom_detail;

// ---- Gas-holding scans without an airway ------------------------------------------------------------------------
// An abdomen, a pelvis and a head, on the reference field of view of the chest and scaled the same way, for the
// "no trachea here" tests: each holds gas (bowel, sinuses) inside the body, none of it in the top sixth of the box,
// and no air tube runs down from the top. Gas pockets have a soft-tissue wall (bowel) or a thin bony one (sinuses).
namespace gas {
constexpr double kBowelWall = 3, kSinusWall = 1.5;
// Abdomen
constexpr double kAbdomenSemiX = 102, kAbdomenSemiY = 80, kAbdomenFat = 15, kAbdomenWall = 25;
constexpr Vec3 kLiverCentre{-40, -5, 30}, kLiverSemi{62, 55, 75};
constexpr Vec3 kSpleenCentre{58, 30, 45}, kSpleenSemi{20, 26, 35};
constexpr Vec3 kKidneyCentre{48, 40, -10}, kKidneySemi{20, 15, 45};  // the left one; the right one mirrored
constexpr double kAortaX = 8, kAortaY = 14, kAortaRadius = 10, kCavaX = -18, kCavaY = 14, kCavaRadius = 11;
constexpr Vec3 kBowelCentre{0, -25, -30}, kBowelSemi{60, 35, 60};  // small-bowel loops, fluid and wall as one
constexpr Vec3 kStomachCentre{35, -30, 50}, kStomachSemi{32, 25, 28};
constexpr double kStomachFluidTop = 48;  // z of the air-fluid level
constexpr double kColonRadius = 18;
constexpr Vec3 kColon[] = {{-68, -5, -80}, {-68, -5, 15}, {-60, -25, 22}, {-20, -50, 2},
                           {20, -50, 2},   {60, -25, 18}, {68, -5, 10},   {68, -5, -80}};
constexpr int kPockets = 6;
constexpr Vec3 kPocketRegionCentre{0, -25, -35}, kPocketRegionSemi{40, 22, 40};
constexpr double kPocketRadius[2] = {5, 12};
// Pelvis
constexpr double kPelvisSemiX = 105, kPelvisSemiY = 82, kPelvisFat = 20;
constexpr double kPelvicFatSemiX = 72, kPelvicFatSemiY = 52;
constexpr double kRingY = 5, kRingSemiX = 88, kRingSemiY = 62, kRingThickness = 12, kRingBottom = -45, kRingTop = 55;
constexpr double kPelvisCortex = 2.5;
constexpr double kSacrumY = 60, kSacrumSemiX = 40, kSacrumSemiY = 14, kSacrumBottom = -20;
constexpr Vec3 kFemoralHead{80, 0, -70}, kFemoralShaftEnd{100, 10, -150};
constexpr double kFemoralHeadRadius = 24, kFemoralShaftRadius = 14;
constexpr Vec3 kBladderCentre{0, -35, -50}, kBladderSemi{40, 30, 30};
constexpr Vec3 kRectalGasCentre{0, 45, -55}, kRectalGasSemi{16, 14, 24};
constexpr Vec3 kSigmoidGas[] = {{-22, 15, 8}, {18, 5, 22}};
constexpr double kSigmoidGasRadius[2] = {8, 14};
constexpr Vec3 kIliacTop{12, 22, 60}, kIliacBottom{45, 0, -60};
constexpr double kIliacRadius = 7;
// Head
constexpr Vec3 kHeadCentre{0, 5, 15}, kHeadSemi{72, 86, 100};
constexpr double kScalp = 5, kOuterTable = 2, kDiploe = 3, kInnerTable = 2;  // skull layers from the scalp inwards
constexpr double kSkullBaseZ = -30, kSkullBaseThickness = 6;
constexpr Vec3 kVentricle{9, 5, 30}, kVentricleSemi{6, 22, 12};
constexpr Vec3 kEye{32, -52, -5};
constexpr double kEyeRadius = 12, kOrbitRadius = 16;
constexpr Vec3 kFrontalSinus{0, -70, 40}, kFrontalSinusSemi{18, 7, 12};
constexpr Vec3 kMaxillarySinus{28, -52, -52}, kMaxillarySinusSemi{14, 17, 18};
constexpr Vec3 kSphenoidSinus{0, -25, -42}, kSphenoidSinusSemi{12, 10, 9};
constexpr Vec3 kEthmoidCells[] = {{10, -55, -22}, {14, -48, -26}, {8, -60, -30}};
constexpr double kEthmoidRadius = 4.5;
constexpr Vec3 kMastoid{55, 25, -42};
constexpr double kMastoidRadius = 8;
constexpr Vec3 kNasalCavity{0, -62, -52}, kNasalCavitySemi{7, 18, 14};
constexpr double kNeckY = 15, kNeckSemiX = 55, kNeckSemiY = 50, kNeckTop = -55, kNeckFat = 6;
constexpr double kCervicalY = 30, kCervicalRadius = 9, kCervicalTop = -45;
}  // namespace gas

struct GasPainter {
  Canvas& c;
  double s;
  const ChestPhantomOptions& o;

  double mm(double reference_mm) const { return s * reference_mm; }
  Vec3 at(const Vec3& reference) const { return scale(reference, s); }
  Vec3 mirrored(const Vec3& v) const { return {-v[0], v[1], v[2]}; }
  double blood() const { return o.contrast ? hu::kAortaContrast : hu::kBlood; }

  IndexBox box_around(const Vec3& centre, const Vec3& semi, double margin) const {
    const Vec3 m{margin, margin, margin};
    return c.box(sub(sub(centre, semi), m), vec3::add(vec3::add(centre, semi), m));
  }
  // Body: fat under the skin, muscle within.
  void body(double semi_x, double semi_y, double fat) {
    const double a = mm(semi_x), b = mm(semi_y), f = mm(fat);
    c.paint_columns(c.all(), {hu::kFat}, [&](const Vec3& p) { return ellipse_sdf(p[0], p[1], a, b); });
    c.paint_columns(c.all(), {hu::kSoftTissue}, [&](const Vec3& p) { return ellipse_sdf(p[0], p[1], a - f, b - f); });
  }
  void ellipsoid(const Vec3& centre_ref, const Vec3& semi_ref, double value, double shrink = 0) {
    const Vec3 centre = at(centre_ref), semi = at(semi_ref);
    c.paint(box_around(centre, semi, 0), {value},
            [&](const Vec3& p) { return ellipsoid_sdf(p, centre, semi) - shrink; });
  }
  // A pocket of `inside` (gas, fluid) in a wall of `wall_value` wall_mm thick.
  void pocket(const Vec3& centre, const Vec3& semi, double wall_mm, double wall_value, double inside) {
    c.paint(box_around(centre, semi, wall_mm), {wall_value},
            [&](const Vec3& p) { return ellipsoid_sdf(p, centre, semi) + wall_mm; });
    c.paint(box_around(centre, semi, 0), {inside}, [&](const Vec3& p) { return ellipsoid_sdf(p, centre, semi); });
  }
  void tube(const std::vector<Vec3>& points, double radius, double wall_mm, double wall_value, double inside) {
    std::vector<Capsule> caps;
    append_polyline(caps, points, radius + wall_mm, radius);
    const Layer lumen{inside};
    paint_tubes(c, caps, {wall_value}, &lumen);
  }
  void bone_ellipsoid(const Vec3& centre, const Vec3& semi, double cortex) {
    c.paint(box_around(centre, semi, 0), {hu::kCorticalBone},
            [&](const Vec3& p) { return ellipsoid_sdf(p, centre, semi); });
    c.paint(box_around(centre, semi, 0), {hu::kMarrow},
            [&](const Vec3& p) { return ellipsoid_sdf(p, centre, semi) - cortex; });
  }
};

void paint_abdomen(GasPainter& g, Rng& rng) {
  Canvas& c = g.c;
  g.body(gas::kAbdomenSemiX, gas::kAbdomenSemiY, gas::kAbdomenFat);
  const double ca = g.mm(gas::kAbdomenSemiX - gas::kAbdomenWall), cb = g.mm(gas::kAbdomenSemiY - gas::kAbdomenWall);
  c.paint_columns(c.all(), {hu::kFat}, [&](const Vec3& p) { return ellipse_sdf(p[0], p[1], ca, cb); });
  paint_spine(c, g.s, -kInf, kInf, kKeep);
  g.ellipsoid(gas::kLiverCentre, gas::kLiverSemi, hu::kLiver);
  g.ellipsoid(gas::kSpleenCentre, gas::kSpleenSemi, hu::kLiver - 10);
  g.ellipsoid(gas::kKidneyCentre, gas::kKidneySemi, hu::kSoftTissue - 10);
  g.ellipsoid(g.mirrored(gas::kKidneyCentre), gas::kKidneySemi, hu::kSoftTissue - 10);
  for (const auto& [x, y, r] : {std::array<double, 3>{gas::kAortaX, gas::kAortaY, gas::kAortaRadius},
                                std::array<double, 3>{gas::kCavaX, gas::kCavaY, gas::kCavaRadius}}) {
    const double cx = g.mm(x), cy = g.mm(y), cr = g.mm(r);
    c.paint_columns(c.box({cx - cr, cy - cr, -kInf}, {cx + cr, cy + cr, kInf}), {g.blood()},
                    [&](const Vec3& p) { return disc_sdf(p, cx, cy, cr); });
  }
  g.ellipsoid(gas::kBowelCentre, gas::kBowelSemi, hu::kSoftTissue - 5);
  // The stomach: fluid below its air-fluid level, gas above.
  const Vec3 sc = g.at(gas::kStomachCentre), ss = g.at(gas::kStomachSemi);
  g.pocket(sc, ss, g.mm(gas::kBowelWall), hu::kSoftTissue, hu::kFluid);
  const double level = g.mm(gas::kStomachFluidTop);
  c.paint(g.box_around(sc, ss, 0), {hu::kAir},
          [&](const Vec3& p) { return std::min(ellipsoid_sdf(p, sc, ss), p[2] - level); });
  std::vector<Vec3> colon;
  for (const auto& p : gas::kColon) colon.push_back(g.at(p));
  g.tube(colon, g.mm(gas::kColonRadius), g.mm(gas::kBowelWall), hu::kSoftTissue, hu::kAir);
  for (int i = 0; i < gas::kPockets; ++i) {
    // Uniform in the pocket region's ellipsoid, by rejection.
    Vec3 u{2, 2, 2};
    while (dot(u, u) > 1) u = {rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)};
    const Vec3 centre = vec3::add(g.at(gas::kPocketRegionCentre),
                                  {u[0] * g.mm(gas::kPocketRegionSemi[0]), u[1] * g.mm(gas::kPocketRegionSemi[1]),
                                   u[2] * g.mm(gas::kPocketRegionSemi[2])});
    const double r = g.mm(rng.uniform(gas::kPocketRadius[0], gas::kPocketRadius[1]));
    g.pocket(centre, {r, r, r}, g.mm(gas::kBowelWall), hu::kSoftTissue, hu::kAir);
  }
}

void paint_pelvis(GasPainter& g, Rng& rng) {
  Canvas& c = g.c;
  g.body(gas::kPelvisSemiX, gas::kPelvisSemiY, gas::kPelvisFat);
  const double fa = g.mm(gas::kPelvicFatSemiX), fb = g.mm(gas::kPelvicFatSemiY);
  c.paint_columns(c.all(), {hu::kFat}, [&](const Vec3& p) { return ellipse_sdf(p[0], p[1], fa, fb); });
  // The bony ring: an elliptic annulus of the iliac bones and the pubis, cortex over marrow.
  const double ry = g.mm(gas::kRingY), ra = g.mm(gas::kRingSemiX), rb = g.mm(gas::kRingSemiY),
               rt = g.mm(gas::kRingThickness);
  const double z0 = g.mm(gas::kRingBottom), z1 = g.mm(gas::kRingTop), cortex = g.mm(gas::kPelvisCortex);
  const auto ring = [&](const Vec3& p) {
    return std::min({ellipse_sdf(p[0], p[1] - ry, ra, rb), -ellipse_sdf(p[0], p[1] - ry, ra - rt, rb - rt),
                     slab_sdf(p[2], z0, z1)});
  };
  const IndexBox ring_box = c.box({-ra, ry - rb, z0}, {ra, ry + rb, z1});
  c.paint(ring_box, {hu::kCorticalBone}, ring);
  c.paint(ring_box, {hu::kMarrow}, [&](const Vec3& p) { return ring(p) - cortex; });
  const double sy = g.mm(gas::kSacrumY), sa = g.mm(gas::kSacrumSemiX), sb = g.mm(gas::kSacrumSemiY);
  const double sz = g.mm(gas::kSacrumBottom);
  const auto sacrum = [&](const Vec3& p) { return std::min(ellipse_sdf(p[0], p[1] - sy, sa, sb), p[2] - sz); };
  const IndexBox sacrum_box = c.box({-sa, sy - sb, sz}, {sa, sy + sb, kInf});
  c.paint(sacrum_box, {hu::kCorticalBone}, sacrum);
  c.paint(sacrum_box, {hu::kMarrow}, [&](const Vec3& p) { return sacrum(p) - cortex; });
  for (const double side : {-1.0, 1.0}) {
    const Vec3 head = g.at({side * gas::kFemoralHead[0], gas::kFemoralHead[1], gas::kFemoralHead[2]});
    const Vec3 shaft = g.at({side * gas::kFemoralShaftEnd[0], gas::kFemoralShaftEnd[1], gas::kFemoralShaftEnd[2]});
    const Layer marrow{hu::kMarrow};
    paint_tubes(c, {{head, shaft, g.mm(gas::kFemoralShaftRadius), g.mm(gas::kFemoralShaftRadius) - cortex}},
                {hu::kCorticalBone}, &marrow);
    const double hr = g.mm(gas::kFemoralHeadRadius);
    g.bone_ellipsoid(head, {hr, hr, hr}, cortex);
    const Vec3 top = g.at({side * gas::kIliacTop[0], gas::kIliacTop[1], gas::kIliacTop[2]});
    const Vec3 bottom = g.at({side * gas::kIliacBottom[0], gas::kIliacBottom[1], gas::kIliacBottom[2]});
    paint_tubes(c, {{top, bottom, g.mm(gas::kIliacRadius), 0}}, {g.blood()}, nullptr);
  }
  g.pocket(g.at(gas::kBladderCentre), g.at(gas::kBladderSemi), g.mm(gas::kBowelWall), hu::kSoftTissue, hu::kFluid);
  g.pocket(g.at(gas::kRectalGasCentre), g.at(gas::kRectalGasSemi), g.mm(gas::kBowelWall), hu::kSoftTissue, hu::kAir);
  for (const auto& centre : gas::kSigmoidGas) {
    const double r = g.mm(rng.uniform(gas::kSigmoidGasRadius[0], gas::kSigmoidGasRadius[1]));
    g.pocket(g.at(centre), {r, r, r}, g.mm(gas::kBowelWall), hu::kSoftTissue, hu::kAir);
  }
}

void paint_head(GasPainter& g) {
  Canvas& c = g.c;
  // The neck below the head: soft tissue in a thin fat layer, the cervical spine; no pharynx, so no air tube.
  const double ny = g.mm(gas::kNeckY), na = g.mm(gas::kNeckSemiX), nb = g.mm(gas::kNeckSemiY), nt = g.mm(gas::kNeckTop);
  const double nf = g.mm(gas::kNeckFat);
  const IndexBox neck = c.box({-na, ny - nb, -kInf}, {na, ny + nb, nt});
  c.paint(neck, {hu::kFat}, [&](const Vec3& p) { return std::min(ellipse_sdf(p[0], p[1] - ny, na, nb), nt - p[2]); });
  c.paint(neck, {hu::kSoftTissue},
          [&](const Vec3& p) { return std::min(ellipse_sdf(p[0], p[1] - ny, na - nf, nb - nf), nt - p[2]); });
  const double cy = g.mm(gas::kCervicalY), cr = g.mm(gas::kCervicalRadius), ct = g.mm(gas::kCervicalTop);
  const IndexBox cervical = c.box({-cr, cy - cr, -kInf}, {cr, cy + cr, ct});
  c.paint(cervical, {hu::kCorticalBone}, [&](const Vec3& p) { return std::min(disc_sdf(p, 0, cy, cr), ct - p[2]); });
  c.paint(cervical, {hu::kMarrow},
          [&](const Vec3& p) { return std::min(disc_sdf(p, 0, cy, cr), ct - p[2]) - g.mm(gas::kPelvisCortex); });
  // Scalp, the skull's outer table, diploe and inner table, the brain above the skull base, the face below it.
  const Vec3 hc = g.at(gas::kHeadCentre), hs = g.at(gas::kHeadSemi);
  const IndexBox head = g.box_around(hc, hs, 0);
  const auto h = [&](const Vec3& p) { return ellipsoid_sdf(p, hc, hs); };
  double depth = 0;
  for (const auto& [thickness, value] :
       {std::pair{0.0, hu::kSoftTissue}, std::pair{gas::kScalp, hu::kSkull},
        std::pair{gas::kOuterTable, hu::kMarrow + 250}, std::pair{gas::kDiploe, hu::kSkull}}) {
    depth += g.mm(thickness);
    c.paint(head, {value}, [&](const Vec3& p) { return h(p) - depth; });
  }
  depth += g.mm(gas::kInnerTable);
  const double base = g.mm(gas::kSkullBaseZ), base_t = g.mm(gas::kSkullBaseThickness);
  c.paint(head, {hu::kBrain}, [&](const Vec3& p) { return std::min(h(p) - depth, p[2] - base); });
  c.paint(head, {hu::kSoftTissue}, [&](const Vec3& p) { return std::min(h(p) - depth, base - base_t - p[2]); });
  for (const double side : {-1.0, 1.0}) {
    const Vec3 v = g.at({side * gas::kVentricle[0], gas::kVentricle[1], gas::kVentricle[2]});
    const Vec3 vs = g.at(gas::kVentricleSemi);
    c.paint(g.box_around(v, vs, 0), {hu::kFluid}, [&](const Vec3& p) { return ellipsoid_sdf(p, v, vs); });
    const Vec3 eye = g.at({side * gas::kEye[0], gas::kEye[1], gas::kEye[2]});
    const double er = g.mm(gas::kEyeRadius), orr = g.mm(gas::kOrbitRadius);
    g.pocket(eye, {er, er, er}, orr - er, hu::kFat, hu::kFluid);
    g.pocket(g.at({side * gas::kMaxillarySinus[0], gas::kMaxillarySinus[1], gas::kMaxillarySinus[2]}),
             g.at(gas::kMaxillarySinusSemi), g.mm(gas::kSinusWall), hu::kCorticalBone, hu::kAir);
    const double mr = g.mm(gas::kMastoidRadius);
    g.pocket(g.at({side * gas::kMastoid[0], gas::kMastoid[1], gas::kMastoid[2]}), {mr, mr, mr}, g.mm(gas::kSinusWall),
             hu::kCorticalBone, hu::kAir);
    for (const auto& cell : gas::kEthmoidCells) {
      const double r = g.mm(gas::kEthmoidRadius);
      g.pocket(g.at({side * cell[0], cell[1], cell[2]}), {r, r, r}, g.mm(gas::kSinusWall), hu::kCorticalBone, hu::kAir);
    }
  }
  c.paint(head, {hu::kCorticalBone},
          [&](const Vec3& p) { return std::min(h(p) - depth, slab_sdf(p[2], base - base_t, base)); });
  for (const auto& [centre, semi] :
       {std::pair{gas::kFrontalSinus, gas::kFrontalSinusSemi}, std::pair{gas::kSphenoidSinus, gas::kSphenoidSinusSemi},
        std::pair{gas::kNasalCavity, gas::kNasalCavitySemi}})
    g.pocket(g.at(centre), g.at(semi), g.mm(gas::kSinusWall), hu::kCorticalBone, hu::kAir);
}

}  // namespace

Volume make_gas_phantom(BodyPart part, const ChestPhantomOptions& o) {
  const Grid grid = phantom_grid(o);
  Canvas canvas(grid, o.threads, false);
  GasPainter painter{canvas, reference_scale(o), o};
  Rng rng(stream_seed(o.seed, kStreamGas));
  switch (part) {
    case BodyPart::Abdomen:
      paint_abdomen(painter, rng);
      break;
    case BodyPart::Pelvis:
      paint_pelvis(painter, rng);
      break;
    case BodyPart::Head:
      paint_head(painter);
      break;
  }
  return finish_scan(canvas.hu(), grid, o);
}
}  // namespace ve
