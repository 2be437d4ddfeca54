#include "core/chest_phantom.h"

#include "core/phantom_anatomy.h"
#include "core/phantom_painting.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <string>

#include "core/parallel.h"
#include "core/vec3_ops.h"

namespace ve {
namespace {

using namespace phantom_detail;

// ---- The airway tree --------------------------------------------------------------------------------------------
// The trachea splits at the carina into the main bronchi; from there every branch splits into a major and a minor
// child with random radius ratios (Murray-like, 0.78-0.85 and 0.70-0.78) and lengths of 2.5-3.5 diameters. Where
// they go comes from the lung they have to fill, as in Kitaoka's space-filling airway model: each branch owns a
// territory (sample points of its lung), which a plane through its axis divides in the ratio of the children's flows
// (r^3, Murray), and each child heads for the centre of its part on its own side of the plane, its angle to the
// parent kept within 25-40 (major) or 35-45 (minor) degrees. The dividing plane is preferred at right angles to the
// parent's own, as in real airways. A child runs at most 60 % of the way to its lung's surface, so that its own
// children have room, and must fit: its centre line inside its lung and its wall too beyond its first half, clear
// of every other branch, its lumen apart from its sibling's over its last 40 %. What does not fit is turned about
// the parent's axis, tried at the ends of its angle range and shorter, and, with the dividing plane turned in 16
// steps, not made at all; nor is a child thinner than min_lumen_diameter_mm. The lobar split (generation 2) is the
// anatomical exception: its minor child, the upper-lobe bronchus, leaves at 45-80 degrees, and the lower-lobe one
// may continue its main bronchus within 10 degrees, so that the tree reaches the lung above and below the hilum.
namespace tree {
constexpr double kMajorRatio[2] = {0.78, 0.85}, kMinorRatio[2] = {0.70, 0.78};
constexpr double kMajorAngle[2] = {25, 40}, kMinorAngle[2] = {35, 45};
constexpr double kLobarMajorAngle[2] = {10, 40}, kLobarMinorAngle[2] = {45, 80};
constexpr double kAngleJitter = 5;  // degrees added to the angle towards the territory's centre
constexpr double kLengthPerDiameter[2] = {2.5, 3.5};
constexpr double kShortened = 0.65;  // a child that does not fit is tried this much shorter before it is dropped
constexpr double kReach = 0.6;       // a child runs at most this share of the way to its lung's surface
constexpr double kMinLengthPerDiameter = 1.2;  // shorter than this it is not made
constexpr double kTraceStep = 0.5;             // mm, the least step when tracing the way to the lung's surface
constexpr double kPlaneJitterDegrees = 20;
constexpr int kRotations = 16;
constexpr double kLungClearance = 1.0;       // lung around a branch's axis, in its outer radii: its wall is inside
constexpr double kCollisionClearance = 1.5;  // per branch, in outer radii, between two unrelated branches' axes:
                                             // room for the arteries
constexpr int kFitSamples = 6;
constexpr int kAzimuthSteps = 7;  // a child is tried turned about its parent's axis by 0, +-1, +-2, +-3 steps
constexpr double kAzimuthStepDegrees = 20;
constexpr std::size_t kWays = 8;            // ways a child may go that are tried against its sibling's
constexpr double kSiblingsApartFrom = 0.6;  // of their lengths: beyond it siblings' lumens do not overlap
constexpr double kRampIn = 0.5;             // of a child's length, over which its lung clearance grows to the full
constexpr double kLobarRampIn = 1.0;        // the same for the lobar bronchi, which start on the lung's surface
constexpr double kMinDepth = 1.0;           // mm: every centre line stays inside its lung
constexpr double kTerritoryStep = 3.0;      // mm between the territory's sample points (reference chest)
constexpr double kTerritoryMargin = 2.0;    // mm inside the lung
constexpr std::size_t kMinTerritory = 4;    // sample points below which a branch does not split
constexpr double kVesselRatio = 1.0;        // artery radius per bronchial outer radius
constexpr double kVesselGap = 0.6;          // mm between artery and bronchial wall: drawn in [0, this]
constexpr double kRightMainAngle[2] = {28, 34}, kLeftMainAngle[2] = {42, 48};  // from the vertical
constexpr double kRightMainTilt[2] = {8, 14}, kLeftMainTilt[2] = {6, 12};      // backwards
constexpr double kRightMainRatio[2] = {0.76, 0.82}, kLeftMainRatio[2] = {0.70, 0.76};
constexpr double kMainGrowth = 3.0;  // a main bronchus may grow to this many times its drawn length to reach the hilum
constexpr double kHilumDepth[2] = {1.0, 2.0};  // a main bronchus ends this many outer radii inside its lung
                                               // (right, left: the left one passes the aorta and the heart)
constexpr Vec3 kLeftArterySide{0, -0.6, 0.8};  // the left pulmonary artery runs over the left main bronchus
}  // namespace tree

struct TreeNode {
  Vec3 dir{};
  double length = 0, outer = 0;
  Vec3 side_start{}, side_end{};                // unit, perpendicular to dir: where the artery lies at either end
  double vessel_radius = 0, vessel_offset = 0;  // the artery's radius; its axis's distance from the bronchus's
};

class AirwayTree {
 public:
  AirwayTree(const ChestAnatomy& anatomy, const ChestPhantomOptions& options)
      : an_(anatomy), o_(options), rng_(stream_seed(options.seed, kStreamTree)) {
    sample_lungs();
    make_trachea_and_main_bronchi();
    // Breadth first: children are appended behind every branch of their parent's generation.
    for (std::size_t b = 1; b < branches.size(); ++b) split(static_cast<int>(b));
  }

  std::vector<PhantomBranch> branches;
  std::vector<TreeNode> nodes;

 private:
  using Territory = std::vector<uint32_t>;  // indices into lung_points_[lung]

  double draw(const double (&range)[2]) { return rng_.uniform(range[0], range[1]); }

  void sample_lungs() {
    const double step = an_.mm(tree::kTerritoryStep), margin = an_.mm(tree::kTerritoryMargin);
    for (const int lung : {1, 2}) {
      auto& points = lung_points_[lung];
      // A lattice at odd multiples of half a step, symmetric about the midline.
      const auto first = [&](int a) { return static_cast<int64_t>(std::floor(an_.box_lo[a] / step)); };
      const auto last = [&](int a) { return static_cast<int64_t>(std::ceil(an_.box_hi[a] / step)); };
      for (int64_t k = first(2); k < last(2); ++k)
        for (int64_t j = first(1); j < last(1); ++j)
          for (int64_t i = lung == 1 ? first(0) : 0; i < (lung == 1 ? 0 : last(0)); ++i) {
            const Vec3 p{(static_cast<double>(i) + 0.5) * step, (static_cast<double>(j) + 0.5) * step,
                         (static_cast<double>(k) + 0.5) * step};
            if (an_.lung_base_sdf(p, lung) > margin && an_.lung_sdf(p, lung) > margin) points.push_back(p);
          }
    }
  }

  void append(int parent, const Vec3& from, const Vec3& dir, double length, double lumen, double wall, int lung,
              const Vec3& side, double gap, Territory territory) {
    PhantomBranch b;
    b.id = static_cast<int>(branches.size());
    b.parent = parent;
    b.generation = parent < 0 ? 0 : branches[static_cast<std::size_t>(parent)].generation + 1;
    b.from = from;
    b.to = vec3::add(from, scale(dir, length));
    b.lumen_radius_mm = lumen;
    b.wall_mm = wall;
    b.lung = lung;
    TreeNode n;
    n.dir = dir;
    n.length = length;
    n.outer = lumen + wall;
    n.side_start = n.side_end = perpendicular(side, dir);
    n.vessel_radius = tree::kVesselRatio * n.outer;
    n.vessel_offset = n.outer + n.vessel_radius + gap;
    branches.push_back(b);
    nodes.push_back(n);
    territories_.push_back(std::move(territory));
  }

  void make_trachea_and_main_bronchi() {
    const double lumen = an_.mm(ref::kTracheaLumen), wall = an_.mm(ref::kTracheaWall);
    const Vec3 top{an_.trachea_x, an_.trachea_y, an_.box_hi[2] + wall};
    const Vec3 carina{an_.trachea_x, an_.trachea_y, an_.carina_z};
    append(-1, top, {0, 0, -1}, top[2] - carina[2], lumen, wall, 0, {0, -1, 0}, 0, {});
    for (const int lung : {1, 2}) {
      const bool right = lung == 1;
      const double angle = radians(draw(right ? tree::kRightMainAngle : tree::kLeftMainAngle));
      const double tilt = radians(draw(right ? tree::kRightMainTilt : tree::kLeftMainTilt));
      const double r = lumen * draw(right ? tree::kRightMainRatio : tree::kLeftMainRatio);
      const double drawn = 2 * r * draw(tree::kLengthPerDiameter), gap = rng_.uniform(0, tree::kVesselGap);
      const Vec3 dir = unit({(right ? -1 : 1) * std::sin(angle), std::sin(tilt), -std::cos(angle)});
      // Grown until its end, the hilum, lies inside the lung.
      const double need = tree::kHilumDepth[right ? 0 : 1] * (r + o_.wall_mm);
      double length = drawn;
      while (an_.lung_sdf(vec3::add(carina, scale(dir, length)), lung) < need && length < tree::kMainGrowth * drawn)
        length += 0.5 * an_.s;
      const Vec3 side = perpendicular(right ? Vec3{0, -1, 0} : unit(tree::kLeftArterySide), dir);
      Territory all(lung_points_[lung].size());
      for (std::size_t i = 0; i < all.size(); ++i) all[i] = static_cast<uint32_t>(i);
      append(0, carina, dir, length, r, o_.wall_mm, lung, side, gap, std::move(all));
    }
  }

  // How far the centre line can run from start along dir before it comes within `outer` of its lung's surface
  // (sphere tracing), up to `limit`.
  double distance_to_surface(const Vec3& start, const Vec3& dir, double outer, int lung, double limit) const {
    double t = 0;
    while (t < limit) {
      const double d = an_.lung_sdf(vec3::add(start, scale(dir, t)), lung) - outer;
      if (d < 0 && t > 0) return t;
      t += std::max(d, tree::kTraceStep * an_.s);
    }
    return limit;
  }

  // Inside the lung with room for the artery, the room growing over the first half of the child from its start (the
  // hilum, for the lobar bronchi, lies on the lung's surface); clear of every other branch.
  bool fits(const Vec3& start, const Vec3& dir, double length, double outer, int lung, int parent) const {
    for (int s = 1; s <= tree::kFitSamples; ++s) {
      const double t = static_cast<double>(s) / tree::kFitSamples;
      const double ramp =
          branches[static_cast<std::size_t>(parent)].generation == 1 ? tree::kLobarRampIn : tree::kRampIn;
      const double need = std::max(tree::kMinDepth, tree::kLungClearance * outer * std::min(1.0, t / ramp));
      if (an_.lung_sdf(vec3::add(start, scale(dir, length * t)), lung) < need) return false;
    }
    const Vec3 end = vec3::add(start, scale(dir, length)), mid = lerp3(start, end, 0.5);
    const int grandparent = branches[static_cast<std::size_t>(parent)].parent;
    for (std::size_t e = 0; e < branches.size(); ++e) {
      if (static_cast<int>(e) == parent) continue;
      const PhantomBranch& other = branches[e];
      // The grandparent and the parent's sibling meet where the parent starts: there only the child's far half must
      // not overlap them.
      const bool near_relative =
          static_cast<int>(e) == grandparent || (other.parent == grandparent && grandparent >= 0);
      const double need = near_relative ? outer + nodes[e].outer : tree::kCollisionClearance * (outer + nodes[e].outer);
      const double reach = 0.5 * (length + nodes[e].length) + need;
      if (norm(sub(mid, lerp3(other.from, other.to, 0.5))) > reach) continue;
      if (segment_segment_distance(near_relative ? mid : start, end, other.from, other.to) < need) return false;
    }
    return true;
  }

  struct Split {
    std::array<double, 2> ratio{}, lumen{}, outer{}, length{}, jitter{};
    std::array<bool, 2> wanted{};
    double minor_share = 0;  // of the territory, by Murray's flow r^3
    bool lobar = false;
  };

  struct Choice {
    double score = -kInf;
    Vec3 m{};  // the dividing plane's normal: the minor child lies on its + side
    std::array<Vec3, 2> dir{};
    std::array<double, 2> length{0, 0};
    std::array<bool, 2> made{false, false};
    std::array<Territory, 2> part;
  };

  // Siblings share their start, so their tubes overlap near it: over their last 40 % their lumens must be apart,
  // and their ends a septum's width apart.
  bool siblings_apart(const Vec3& start, const Choice& c, const Split& s) const {
    const std::array<Vec3, 2> end{vec3::add(start, scale(c.dir[0], c.length[0])),
                                  vec3::add(start, scale(c.dir[1], c.length[1]))};
    const double lumens = s.lumen[0] + s.lumen[1];
    for (int i = 0; i < 2; ++i) {
      if (segment_segment_distance(lerp3(start, end[i], tree::kSiblingsApartFrom), end[i], start, end[1 - i]) < lumens)
        return false;
      if (point_segment_distance(end[i], start, end[1 - i]) < lumens + o_.wall_mm) return false;
    }
    return true;
  }

  // The ways child i may go on its own side of the dividing plane (normal m) that fit, in order of preference: aimed
  // at its part's centre within its angle range, then at the range's ends, each turned about the parent's axis by
  // growing steps; no longer than a fraction of the way to the lung's surface, so that its own children have room.
  struct Way {
    Vec3 dir{};
    double length = 0;
  };
  std::vector<Way> ways(int b, int i, const Vec3& m, const Vec3& towards, const Split& s) const {
    const PhantomBranch& parent = branches[static_cast<std::size_t>(b)];
    const Vec3 d = nodes[static_cast<std::size_t>(b)].dir, start = parent.to;
    const double(&range)[2] = s.lobar ? (i == 0 ? tree::kLobarMajorAngle : tree::kLobarMinorAngle)
                                      : (i == 0 ? tree::kMajorAngle : tree::kMinorAngle);
    const double lo = radians(range[0]), hi = radians(range[1]);
    const double raw = norm(towards) > 1e-9 ? std::acos(std::clamp(dot(unit(towards), d), -1.0, 1.0)) : lo;
    const double aimed = std::clamp(raw + s.jitter[i], lo, hi);
    std::vector<Way> out;
    for (int k = 0; k < tree::kAzimuthSteps && out.size() < tree::kWays; ++k) {
      const int step = (k + 1) / 2 * (k % 2 ? 1 : -1);
      const Vec3 side = rotate(scale(m, i == 0 ? -1 : 1), d, radians(tree::kAzimuthStepDegrees * step));
      for (const double angle : {aimed, lo, hi}) {
        const Vec3 dir = vec3::add(scale(d, std::cos(angle)), scale(side, std::sin(angle)));
        const double reach =
            tree::kReach * distance_to_surface(start, dir, s.outer[i], parent.lung, s.length[i] / tree::kReach);
        const double length = std::min(s.length[i], reach);
        if (length < tree::kMinLengthPerDiameter * 2 * s.lumen[i]) continue;
        for (const double l : {length, tree::kShortened * length})
          if (fits(start, dir, l, s.outer[i], parent.lung, b)) {
            out.push_back({dir, l});
            break;
          }
      }
    }
    return out;
  }

  // The territory divided by the plane through the branch's axis with normal m, in the children's flow ratio, and
  // the children aimed at their parts' centres.
  Choice try_plane(int b, const Vec3& m, const Split& s) const {
    const PhantomBranch& parent = branches[static_cast<std::size_t>(b)];
    const Vec3 start = parent.to;
    const auto& points = lung_points_[parent.lung];
    Territory order = territories_[static_cast<std::size_t>(b)];
    const auto along = [&](uint32_t i) { return dot(sub(points[i], start), m); };
    const std::size_t cut = order.size() - static_cast<std::size_t>(s.minor_share * static_cast<double>(order.size()));
    std::nth_element(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(cut), order.end(),
                     [&](uint32_t a, uint32_t c) { return along(a) < along(c); });
    Choice c;
    c.m = m;
    c.part[0].assign(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(cut));
    c.part[1].assign(order.begin() + static_cast<std::ptrdiff_t>(cut), order.end());
    std::array<std::vector<Way>, 2> options;
    for (int i = 0; i < 2; ++i) {
      if (!s.wanted[i] || c.part[i].size() < tree::kMinTerritory / 2) continue;
      Vec3 centre{0, 0, 0};
      for (const uint32_t p : c.part[i]) centre = vec3::add(centre, points[p]);
      options[i] = ways(b, i, m, sub(scale(centre, 1.0 / static_cast<double>(c.part[i].size())), start), s);
    }
    // The most preferred pair whose siblings lie apart; else the major child alone, else the minor.
    for (const Way& w0 : options[0])
      for (const Way& w1 : options[1]) {
        c.dir = {w0.dir, w1.dir};
        c.length = {w0.length, w1.length};
        if (siblings_apart(start, c, s)) {
          c.made = {true, true};
          c.score = 2;
          return c;
        }
      }
    for (int i = 0; i < 2; ++i)
      if (!options[i].empty()) {
        c.dir[i] = options[i][0].dir;
        c.length[i] = options[i][0].length;
        c.made[i] = true;
        break;
      }
    c.score = (c.made[0] ? 1 : 0) + (c.made[1] ? 1 : 0);
    return c;
  }

  void split(int b) {
    const PhantomBranch parent = branches[static_cast<std::size_t>(b)];
    const TreeNode node = nodes[static_cast<std::size_t>(b)];
    if (parent.generation + 1 > o_.generations ||
        territories_[static_cast<std::size_t>(b)].size() < tree::kMinTerritory)
      return;
    Split s;
    s.lobar = parent.generation + 1 == 2;
    // The same draws whatever becomes of the children, so that one branch's fate does not shift the others'.
    s.ratio = {draw(tree::kMajorRatio), draw(tree::kMinorRatio)};
    const std::array<double, 2> per_diameter{draw(tree::kLengthPerDiameter), draw(tree::kLengthPerDiameter)};
    const std::array<double, 2> gap{rng_.uniform(0, tree::kVesselGap), rng_.uniform(0, tree::kVesselGap)};
    s.jitter = {radians(rng_.uniform(-tree::kAngleJitter, tree::kAngleJitter)),
                radians(rng_.uniform(-tree::kAngleJitter, tree::kAngleJitter))};
    const double plane_jitter = radians(rng_.uniform(-tree::kPlaneJitterDegrees, tree::kPlaneJitterDegrees));
    const bool flip = rng_.coin();
    for (int i = 0; i < 2; ++i) {
      s.lumen[i] = s.ratio[i] * parent.lumen_radius_mm;
      s.outer[i] = s.lumen[i] + o_.wall_mm;
      s.length[i] = 2 * s.lumen[i] * per_diameter[i];
      s.wanted[i] = 2 * s.lumen[i] >= o_.min_lumen_diameter_mm;
    }
    if (!s.wanted[0] && !s.wanted[1]) return;
    s.minor_share = std::pow(s.ratio[1], 3) / (std::pow(s.ratio[0], 3) + std::pow(s.ratio[1], 3));
    // At right angles to the parent's own plane, whose normal is where the parent's artery starts; the lobar split
    // divides its lung into an upper and a lower part.
    Vec3 m0 = s.lobar ? perpendicular({0, 0, 1}, node.dir) : (flip ? scale(node.side_start, -1) : node.side_start);
    m0 = rotate(m0, node.dir, plane_jitter);
    Choice best;
    for (int r = 0; r < tree::kRotations; ++r) {
      const int step = (r + 1) / 2 * (r % 2 ? 1 : -1);
      const double phi = 2 * kPi * step / tree::kRotations;
      Choice c = try_plane(b, rotate(m0, node.dir, phi), s);
      if (c.score > best.score) best = std::move(c);
      if (best.made[0] && best.made[1]) break;
    }
    if (!best.made[0] && !best.made[1]) return;
    // The artery beside this branch ends on the side normal to its children's plane, clear of both of them.
    const Vec3 across = best.made[0] && best.made[1] ? cross(best.dir[0], best.dir[1])
                                                     : cross(best.dir[best.made[0] ? 0 : 1], node.dir);
    Vec3 normal = perpendicular(across, node.dir);
    if (dot(normal, node.side_start) < 0) normal = scale(normal, -1);
    nodes[static_cast<std::size_t>(b)].side_end = normal;
    territories_[static_cast<std::size_t>(b)].clear();
    territories_[static_cast<std::size_t>(b)].shrink_to_fit();
    for (int i = 0; i < 2; ++i)
      if (best.made[i])
        append(b, parent.to, best.dir[i], best.length[i], s.lumen[i], o_.wall_mm, parent.lung, normal, gap[i],
               std::move(best.part[i]));
  }

  const ChestAnatomy& an_;
  const ChestPhantomOptions& o_;
  Rng rng_;
  std::array<std::vector<Vec3>, 3> lung_points_;  // [1] right, [2] left
  std::vector<Territory> territories_;
};

// The pulmonary artery beside every bronchus: it starts where its parent's ends (beside the parent's end, on the
// side normal to the split, away from both children), turns about its bronchus to the side normal to its own split,
// and keeps its distance, bronchial outer radius + artery radius + a gap of at most kVesselGap, everywhere past its
// first fifth. The main bronchi's arteries start at the pulmonary trunk's bifurcation.
std::vector<PhantomVessel> pulmonary_arteries(const AirwayTree& t, const ChestAnatomy& an) {
  std::vector<PhantomVessel> out;
  for (std::size_t b = 1; b < t.branches.size(); ++b) {
    const PhantomBranch& br = t.branches[b];
    const TreeNode& n = t.nodes[b];
    PhantomVessel v;
    v.branch = br.id;
    v.radius_mm = n.vessel_radius;
    const auto beside = [&](double along, double side_t, double offset) {
      return vec3::add(vec3::add(br.from, scale(n.dir, n.length * along)),
                       scale(slerp(n.side_start, n.side_end, side_t), offset));
    };
    if (br.generation == 1) {
      constexpr double kJoin = 0.3;  // where the pulmonary artery meets its main bronchus
      v.points.push_back(an.trunk_split);
      for (const double along : {kJoin, 0.5, 0.75, 1.0})
        v.points.push_back(beside(along, (along - kJoin) / (1 - kJoin), n.vessel_offset));
    } else {
      v.points.push_back(out[static_cast<std::size_t>(br.parent - 1)].points.back());  // the trachea has none
      for (const double along : {0.2, 0.4, 0.6, 0.8, 1.0}) v.points.push_back(beside(along, along, n.vessel_offset));
    }
    out.push_back(std::move(v));
  }
  return out;
}

// ---- The nodule -------------------------------------------------------------------------------------------------
// Beside a branch of the asked generation (then of the nearest generations), at the middle of its length or a third
// of the way from either end, on whichever side around it has room: in the lung, clear of every other branch and
// of every artery by a few voxels, so that its mask never touches a vessel's.
namespace nodule {
constexpr double kWallGap[2] = {2.5, 5.5};  // mm from its surface to the branch's outer wall (2-6 mm asked)
constexpr double kBranchClearance = 2.0;    // mm from any other bronchial wall
constexpr double kVesselClearance = 2.0;    // mm from any artery's surface, and at least two voxels
constexpr double kLungClearance = 2.0;      // mm of lung around it
constexpr int kDirections = 12;
constexpr double kAlong[3] = {0.5, 0.35, 0.65};
}  // namespace nodule

struct NodulePlace {
  int branch = -1;
  Vec3 centre{};
  double gap = 0;
};

bool nodule_fits(const Vec3& centre, double r, int branch, const AirwayTree& t, const std::vector<Capsule>& arteries,
                 const ChestAnatomy& an, double vessel_margin) {
  const PhantomBranch& own = t.branches[static_cast<std::size_t>(branch)];
  if (an.lung_sdf(centre, own.lung) < r + nodule::kLungClearance) return false;
  for (std::size_t e = 0; e < t.branches.size(); ++e) {
    if (static_cast<int>(e) == branch) continue;
    const PhantomBranch& b = t.branches[e];
    if (point_segment_distance(centre, b.from, b.to) - t.nodes[e].outer < r + nodule::kBranchClearance) return false;
  }
  for (const auto& a : arteries)
    if (point_segment_distance(centre, a.a, a.b) - a.outer < r + vessel_margin) return false;
  return true;
}

NodulePlace place_nodule(const AirwayTree& t, const std::vector<Capsule>& arteries, const ChestAnatomy& an,
                         const ChestPhantomOptions& o, double spacing) {
  Rng rng(stream_seed(o.seed, kStreamNodule));
  const double r = o.nodule_diameter_mm / 2, gap = rng.uniform(nodule::kWallGap[0], nodule::kWallGap[1]);
  const double vessel_margin = std::max(nodule::kVesselClearance, 2 * spacing);
  int deepest = 0;
  for (const auto& b : t.branches) deepest = std::max(deepest, b.generation);
  for (int delta = 0; delta <= deepest; ++delta)
    for (const int sign : {-1, 1}) {
      if (delta == 0 && sign > 0) continue;
      const int generation = o.nodule_near_generation + sign * delta;
      if (generation < 2 || generation > deepest) continue;
      std::vector<int> candidates;
      for (const auto& b : t.branches)
        if (b.generation == generation) candidates.push_back(b.id);
      for (std::size_t i = candidates.size(); i > 1; --i) std::swap(candidates[i - 1], candidates[rng.index(i)]);
      for (const int b : candidates) {
        const PhantomBranch& br = t.branches[static_cast<std::size_t>(b)];
        const TreeNode& n = t.nodes[static_cast<std::size_t>(b)];
        const double first = rng.uniform(0, 2 * kPi);
        for (const double along : nodule::kAlong)
          for (int k = 0; k < nodule::kDirections; ++k) {
            const Vec3 side =
                rotate(n.side_start, n.dir, first + 2 * kPi * k / nodule::kDirections);  // both unit, perpendicular
            const Vec3 centre = vec3::add(lerp3(br.from, br.to, along), scale(side, n.outer + gap + r));
            if (nodule_fits(centre, r, b, t, arteries, an, vessel_margin))
              return {b, centre, point_segment_distance(centre, br.from, br.to) - n.outer - r};
          }
      }
    }
  return {};
}

// ---- Painting the chest -----------------------------------------------------------------------------------------

void paint_soft_tissues(Canvas& c, const ChestAnatomy& an) {
  const Vec3 lo = an.box_lo, hi = an.box_hi;
  const auto ellipsoid_box = [&](const Vec3& centre, const Vec3& semi, double margin) {
    return c.box(sub(an.at(centre), an.at(vec3::add(semi, {margin, margin, margin}))),
                 vec3::add(an.at(centre), an.at(vec3::add(semi, {margin, margin, margin}))));
  };
  c.paint_columns(c.all(), {hu::kFat}, [&](const Vec3& p) { return an.body_sdf(p); });
  c.paint_columns(c.all(), {hu::kSoftTissue}, [&](const Vec3& p) { return an.muscle_sdf(p); });
  c.paint(ellipsoid_box(ref::kLiverCentre, ref::kLiverSemi, 0), {hu::kLiver},
          [&](const Vec3& p) { return std::min(an.liver_sdf(p), an.cavity_sdf(p)); });
  // Mediastinal fat: about the trachea above the carina, in front of the great vessels, round the heart.
  const double fat_r = an.mm(ref::kParatrachealFat), fat_bottom = an.carina_z - an.mm(ref::kParatrachealFatBelowCarina);
  c.paint(c.box({an.trachea_x - fat_r, an.trachea_y - fat_r, fat_bottom},
                {an.trachea_x + fat_r, an.trachea_y + fat_r, hi[2]}),
          {hu::kFat}, [&](const Vec3& p) {
            return std::min({disc_sdf(p, an.trachea_x, an.trachea_y, fat_r), p[2] - fat_bottom, an.cavity_sdf(p)});
          });
  const double ty = an.mm(ref::kThymicFatY), tx = an.mm(ref::kThymicFatSemiX), tyr = an.mm(ref::kThymicFatSemiY);
  const double tz0 = an.mm(ref::kThymicFatBottom), tz1 = an.mm(ref::kThymicFatTop);
  c.paint(c.box({-tx, ty - tyr, tz0}, {tx, ty + tyr, tz1}), {hu::kFat}, [&](const Vec3& p) {
    return std::min({ellipse_sdf(p[0], p[1] - ty, tx, tyr), slab_sdf(p[2], tz0, tz1), an.cavity_sdf(p)});
  });
  const auto heart_box = ellipsoid_box(ref::kHeartCentre, ref::kHeartSemi, ref::kPericardialFat);
  c.paint(heart_box, {hu::kFat},
          [&](const Vec3& p) { return std::min(an.heart_sdf(p) + an.mm(ref::kPericardialFat), an.cavity_sdf(p)); });
  c.paint(heart_box, {hu::kSoftTissue}, [&](const Vec3& p) { return std::min(an.heart_sdf(p), an.cavity_sdf(p)); });
  for (const int lung : {1, 2}) {
    const Vec3 centre{(lung == 1 ? -1 : 1) * ref::kLungCentre[0], ref::kLungCentre[1], ref::kLungCentre[2]};
    c.paint(ellipsoid_box(centre, ref::kLungSemi, 0), {hu::kLung, kChestNone, lung},
            [&](const Vec3& p) { return an.lung_base_sdf(p, lung); });
  }
  const double ex = an.mm(ref::kEsophagusX), ey = an.mm(ref::kEsophagusY), er = an.mm(ref::kEsophagusRadius);
  c.paint_columns(c.box({ex - er, ey - er, lo[2]}, {ex + er, ey + er, hi[2]}), {hu::kSoftTissue},
                  [&](const Vec3& p) { return std::min(an.esophagus_sdf(p), an.cavity_sdf(p)); });
}

void paint_bones(Canvas& c, const ChestAnatomy& an) {
  paint_spine(c, an.s, an.box_lo[2], an.box_hi[2], kChestBone);
  const double stx = an.mm(ref::kSternumSemiX), sty = an.mm(ref::kSternumSemiY), stc = an.mm(ref::kSternumY);
  const IndexBox sternum =
      c.box({-stx, stc - sty, an.mm(ref::kSternumBottom)}, {stx, stc + sty, an.mm(ref::kSternumTop)});
  c.paint(sternum, {hu::kCorticalBone, kChestBone}, [&](const Vec3& p) { return an.sternum_sdf(p); });
  c.paint(sternum, {hu::kMarrow, kChestBone},
          [&](const Vec3& p) { return an.sternum_sdf(p) - an.mm(ref::kSternumCortex); });
  std::vector<Capsule> ribs;
  for (const auto& rib : an.ribs)
    append_polyline(ribs, rib, an.mm(ref::kRibRadius), an.mm(ref::kRibRadius - ref::kRibCortex));
  const Layer marrow{hu::kMarrow, kChestBone};
  paint_tubes(c, ribs, {hu::kCorticalBone, kChestBone}, &marrow);
}

std::vector<Capsule> artery_capsules(const std::vector<PhantomVessel>& vessels) {
  std::vector<Capsule> out;
  for (const auto& v : vessels) append_polyline(out, v.points, v.radius_mm, 0);
  return out;
}

void paint_vessels_and_airways(Canvas& c, const ChestAnatomy& an, const AirwayTree& t,
                               const std::vector<Capsule>& arteries, const ChestPhantomOptions& o) {
  const double aorta_blood = o.contrast ? hu::kAortaContrast : hu::kBlood;
  const double artery_blood = o.contrast ? hu::kPulmonaryContrast : hu::kBlood;
  std::vector<Capsule> aorta;
  append_polyline(aorta, an.aorta, an.mm(ref::kAortaRadius + ref::kAortaSleeve), an.mm(ref::kAortaRadius));
  const Layer aorta_blood_layer{aorta_blood, kChestAorta, 0};
  paint_tubes(c, aorta, {hu::kFat, kChestNone, 0}, &aorta_blood_layer);
  paint_tubes(c, {{an.trunk_split, an.trunk_root, an.mm(ref::kTrunkRadius), 0}}, {artery_blood, kChestLungVessels, 0},
              nullptr);
  paint_tubes(c, arteries, {artery_blood, kChestLungVessels}, nullptr);
  std::vector<Capsule> airway;
  for (const auto& b : t.branches) airway.push_back({b.from, b.to, b.lumen_radius_mm + b.wall_mm, b.lumen_radius_mm});
  const Layer lumen{hu::kAir, kChestNone, kKeep, true};
  paint_tubes(c, airway, {hu::kSoftTissue, kChestNone}, &lumen);
}

// Its canvas alone takes 4 bytes a voxel, and more than a billion voxels is surely a slip of a unit.
constexpr double kMaxVoxels = 1e9;

void check_options(const ChestPhantomOptions& o) {
  const auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  if (!positive(o.spacing_mm)) throw UsageError("phantom: the spacing must be a positive number of mm");
  for (const double s : o.size_mm)
    if (!positive(s) || s / o.spacing_mm > 1e5) throw UsageError("phantom: each side must be a positive size in mm");
  double voxels = 1;
  for (const double s : o.size_mm) voxels *= std::round(s / o.spacing_mm);
  if (voxels > kMaxVoxels)
    throw UsageError("phantom: " + std::to_string(static_cast<long long>(voxels)) + " voxels, more than the " +
                     std::to_string(static_cast<long long>(kMaxVoxels)) + " a phantom may have");
  if (!(std::isfinite(o.noise_hu) && o.noise_hu >= 0)) throw UsageError("phantom: the noise must be >= 0 HU");
  if (o.generations < 0) throw UsageError("phantom: the generations must be >= 0");
  if (!positive(o.min_lumen_diameter_mm) || !positive(o.wall_mm) || !positive(o.window_width))
    throw UsageError("phantom: diameters, wall and window width must be positive");
  if (o.nodule && !positive(o.nodule_diameter_mm)) throw UsageError("phantom: the nodule diameter must be positive");
}

}  // namespace

const char* chest_label_name(int label) {
  switch (label) {
    case kChestLungVessels:
      return "lung vessels";
    case kChestNodule:
      return "nodule";
    case kChestAorta:
      return "aorta";
    case kChestBone:
      return "bone";
    default:
      return "";
  }
}

Grid phantom_grid(const ChestPhantomOptions& o) {
  check_options(o);
  Grid g;
  for (int a = 0; a < 3; ++a) {
    g.size[a] = std::max<int64_t>(1, static_cast<int64_t>(std::llround(o.size_mm[a] / o.spacing_mm)));
    g.spacing[a] = o.spacing_mm;
    g.origin[a] = -0.5 * static_cast<double>(g.size[a] - 1) * o.spacing_mm;
  }
  return g;
}

ChestPhantom make_chest_phantom(const ChestPhantomOptions& o) {
  const Grid grid = phantom_grid(o);
  const ChestAnatomy an(o);
  const AirwayTree tree(an, o);
  ChestPhantom out;
  out.branches = tree.branches;
  out.vessels = pulmonary_arteries(tree, an);
  out.aorta_centre_line = an.aorta;
  out.aorta_radius_mm = an.mm(ref::kAortaRadius);
  out.carina = tree.branches[0].to;
  const std::vector<Capsule> arteries = artery_capsules(out.vessels);
  NodulePlace nodule;
  if (o.nodule) nodule = place_nodule(tree, arteries, an, o, o.spacing_mm);

  Canvas canvas(grid, o.threads, true);
  paint_soft_tissues(canvas, an);
  paint_bones(canvas, an);
  paint_vessels_and_airways(canvas, an, tree, arteries, o);
  if (nodule.branch >= 0) {
    const double r = o.nodule_diameter_mm / 2;
    const Vec3 c = nodule.centre;
    canvas.paint(canvas.box(sub(c, {r, r, r}), vec3::add(c, {r, r, r})), {hu::kNodule, kChestNodule},
                 [&](const Vec3& p) { return r - norm(sub(p, c)); });
    out.nodule_centre = c;
    out.nodule_radius_mm = r;
    out.nodule_branch = nodule.branch;
    out.nodule_wall_gap_mm = nodule.gap;
  }
  out.ct = finish_scan(canvas.hu(), grid, o);
  out.airway_lumen = canvas.lumen;
  out.labels = canvas.labels;
  out.lungs = canvas.lungs;
  return out;
}


}  // namespace ve
