// Is a trachea-like run of air a trachea? The anatomical checks of the airway without a seed (README "The airway
// without a seed"): a trachea is an air tube that runs down through the top of the chest, between the lungs, and
// branches into them (or, in a scan cut above the carina, reaches the scan's lower end). A round gas pocket of
// tracheal size in a bowel, a stomach or a sinus has the shape but none of that.
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "core/interrupt.h"
#include "segment/airway.h"
#include "segment/axial_slices.h"
#include "segment/trachea_finder.h"

namespace ve::airway_internal {

// Lung parenchyma is below this on a Hounsfield scan (-850 HU, and -600 to -900 in life; fat is -100): the lungs'
// air test, looser than the trachea's -900. On a display-windowed scan the lungs are at its lowest value, as the
// trachea is.
inline constexpr double kLungHounsfield = -400;
// A lung beside the trachea is one enclosed air region of at least this area in an axial slice: a lung's apex at
// the thoracic inlet is 2000 mm^2 and more, a loop of colon 18 mm in radius 1000.
inline constexpr double kMinLungAreaMm2 = 1500;
// A lung lies on one side of the trachea: at least this share of its pixels. The air around the body lies on both
// sides of any midline candidate, and so does a region wrapped around the candidate itself.
inline constexpr double kLungOneSideShare = 0.9;
// The lungs flank the run (one on each side of it in the same slice) over at least this many mm of its slices.
inline constexpr double kMinLungFlankMm = 10;
// The run enters the chest from above: it starts within this many mm of the scan's top slice, or above the lungs
// (its top slice has no lung on either side or on one only: the neck).
inline constexpr double kTopEntryMm = 10;
// A scan cut above the carina: the run reaches within this many mm of the scan's last slice.
inline constexpr double kBottomReachMm = 10;
// The main bronchi leave the carina: each bronchus's point (20 mm along it, or half way where it parts again
// sooner) at least this far from the carina and this far below it.
inline constexpr double kMinBronchusReachMm = 10;
inline constexpr double kMinBronchusDropMm = 3;
// On a display-windowed scan the mediastinal fat is as dark as air, so the trachea can run into it: its run ends
// open when the air below its last slice, under its centre, spreads over at least this many times its area.
inline constexpr double kOpenEndAreaFactor = 2;

// The largest enclosed air regions left and right of a candidate in its slice (0: none).
struct LungsBeside {
  double left_mm2 = 0, right_mm2 = 0;
  bool both() const { return left_mm2 >= kMinLungAreaMm2 && right_mm2 >= kMinLungAreaMm2; }
  bool any() const { return left_mm2 >= kMinLungAreaMm2 || right_mm2 >= kMinLungAreaMm2; }
};

// In the candidate's slice, on a Hounsfield scan: the largest air region (by `lung_air`) of kMinLungAreaMm2 or
// more on each side of the candidate, a region on one side being one with at least kLungOneSideShare of its pixels
// there. The air around the body lies on both sides of any midline candidate (and so does a region wrapped around
// the candidate itself), so it is never a lung; a lung cut by a narrow field of view, open to the slice's edge on
// its own side (chest-cta's 180 mm cut both lungs so), still is.
inline LungsBeside enclosed_lungs_beside(const TracheaFinder& finder, const Candidate& c, const std::vector<uint8_t>& inside,
                                         std::vector<int32_t>& labels, DisjointSets& sets) {
  const int64_t nu = finder.nu(), nv = finder.nv();
  const auto comps = label_slice(inside, nu, nv, labels, sets);
  const double pixel = finder.spacing_u() * finder.spacing_v();
  const double mid = finder.lr_is_u() ? c.cu : c.cv;
  // Pixels of each large region on the candidate's low (index) side and high side.
  std::vector<int32_t> index_of(inside.size(), -1);
  std::vector<int64_t> low, high;
  for (const SliceComponent& k : comps) {
    if (static_cast<double>(k.pixels) * pixel < kMinLungAreaMm2) continue;
    index_of[static_cast<std::size_t>(k.root)] = static_cast<int32_t>(low.size());
    low.push_back(0), high.push_back(0);
  }
  LungsBeside out;
  if (low.empty()) return out;
  for (int64_t v = 0; v < nv; ++v)
    for (int64_t u = 0; u < nu; ++u) {
      const int32_t r = labels[static_cast<std::size_t>(v * nu + u)];
      if (r < 0) continue;
      const int32_t i = index_of[static_cast<std::size_t>(r)];
      if (i < 0) continue;
      (static_cast<double>(finder.lr_is_u() ? u : v) < mid ? low : high)[static_cast<std::size_t>(i)]++;
    }
  for (std::size_t i = 0; i < low.size(); ++i) {
    const double n = static_cast<double>(low[i] + high[i]);
    // Which side is the patient's left does not matter here: one lung each side.
    if (static_cast<double>(low[i]) >= kLungOneSideShare * n) out.left_mm2 = std::max(out.left_mm2, n * pixel);
    if (static_cast<double>(high[i]) >= kLungOneSideShare * n) out.right_mm2 = std::max(out.right_mm2, n * pixel);
  }
  return out;
}

// On a display-windowed scan the lungs, the fat and (where the skin is thinner than the window shows it) the air
// outside are all at its lowest value and run into one another (lidc-chest): no region is a lung by itself. The
// lungs there are the air on each side of the candidate, beyond its own region, within the body's extent (its
// non-air pixels' box): kMinLungAreaMm2 of it each side. Weaker than the Hounsfield test (fat counts too); the run's
// entry from above and its end still have to hold.
inline LungsBeside windowed_lungs_beside(const TracheaFinder& finder, const Candidate& c, const std::vector<uint8_t>& inside,
                                         const std::vector<uint8_t>& own) {
  const int64_t nu = finder.nu(), nv = finder.nv();
  int64_t u0 = nu, u1 = -1, v0 = nv, v1 = -1;
  for (int64_t v = 0; v < nv; ++v)
    for (int64_t u = 0; u < nu; ++u)
      if (!inside[static_cast<std::size_t>(v * nu + u)]) u0 = std::min(u0, u), u1 = std::max(u1, u), v0 = std::min(v0, v), v1 = std::max(v1, v);
  const double pixel = finder.spacing_u() * finder.spacing_v();
  const double mid = finder.lr_is_u() ? c.cu : c.cv;
  LungsBeside out;
  for (int64_t v = v0; v <= v1; ++v)
    for (int64_t u = u0; u <= u1; ++u) {
      const std::size_t p = static_cast<std::size_t>(v * nu + u);
      if (!inside[p] || own[p]) continue;
      (static_cast<double>(finder.lr_is_u() ? u : v) < mid ? out.left_mm2 : out.right_mm2) += pixel;
    }
  return out;
}

inline LungsBeside lungs_beside(const TracheaFinder& finder, const Candidate& c, const AirTest& lung_air,
                                std::vector<uint8_t>& inside, std::vector<int32_t>& labels, DisjointSets& sets) {
  if (lung_air.hounsfield) {
    finder.air_slice(c.slice, inside, lung_air);
    return enclosed_lungs_beside(finder, c, inside, labels, sets);
  }
  // The candidate's own region, by the finder's air test (the same as the lungs' here).
  finder.air_slice(c.slice, inside, lung_air);
  label_slice(inside, finder.nu(), finder.nv(), labels, sets);
  std::vector<uint8_t> own(inside.size());
  for (std::size_t p = 0; p < own.size(); ++p) own[p] = labels[p] == c.root;
  return windowed_lungs_beside(finder, c, inside, own);
}

// What a run of trachea-like candidates shows of the anatomy around it.
struct RunAnatomy {
  double flanked_mm = 0;          // of its slices, those with a lung each side
  bool starts_at_top = false;     // its top within kTopEntryMm of the scan's top slice
  bool starts_above_lungs = false;  // its top slice has no lung on both sides
  bool reaches_bottom = false;    // its bottom within kBottomReachMm of the scan's last slice
  bool ends_open = false;         // (windowed) the air below its last slice spreads wider than the run
  bool enters_from_top() const { return starts_at_top || starts_above_lungs; }
  bool between_lungs() const { return flanked_mm >= kMinLungFlankMm; }
  bool is_chest_tube() const { return between_lungs() && enters_from_top(); }
};

// The air region below the run's last candidate, under its centre, a slice or two down (the run may skip one):
// wider than kOpenEndAreaFactor times the candidate, or open to the slice's edge.
inline bool run_ends_open(const TracheaFinder& finder, const Candidate& bottom, std::vector<uint8_t>& inside,
                          std::vector<int32_t>& labels, DisjointSets& sets) {
  const double pixel = finder.spacing_u() * finder.spacing_v();
  const int64_t u = std::llround(bottom.cu), v = std::llround(bottom.cv);
  for (int64_t s = bottom.slice + 1; s <= bottom.slice + 2 && s < finder.slices(); ++s) {
    finder.air_slice(s, inside);
    const auto comps = label_slice(inside, finder.nu(), finder.nv(), labels, sets);
    const int32_t r = labels[static_cast<std::size_t>(v * finder.nu() + u)];
    if (r < 0) continue;
    for (const SliceComponent& k : comps)
      if (k.root == r && (k.touches_border || static_cast<double>(k.pixels) * pixel >= kOpenEndAreaFactor * bottom.area_mm2))
        return true;
  }
  return false;
}

inline RunAnatomy run_anatomy(const TracheaFinder& finder, const std::vector<Candidate>& cands, const Chain& chain,
                              const AirTest& lung_air, double axial_mm, bool windowed) {
  const std::size_t n = chain.members.size();
  std::vector<LungsBeside> lungs(n);
  const auto threads = static_cast<unsigned>(std::max(1, finder.threads()));
  auto work = [&](unsigned t) {
    std::vector<uint8_t> inside;
    std::vector<int32_t> labels;
    DisjointSets sets;
    for (std::size_t m = t; m < n; m += threads) {
      if (interrupted()) return;
      lungs[m] = lungs_beside(finder, cands[static_cast<std::size_t>(chain.members[m])], lung_air, inside, labels, sets);
    }
  };
  std::vector<std::thread> pool;
  for (unsigned t = 1; t < threads; ++t) pool.emplace_back(work, t);
  work(0);
  for (auto& th : pool) th.join();
  check_interrupted();
  RunAnatomy a;
  for (const LungsBeside& l : lungs) a.flanked_mm += l.both() ? axial_mm : 0.0;
  const Candidate& top = cands[static_cast<std::size_t>(chain.members.front())];
  const Candidate& bottom = cands[static_cast<std::size_t>(chain.members.back())];
  a.starts_at_top = static_cast<double>(top.slice) * axial_mm <= kTopEntryMm;
  a.starts_above_lungs = !lungs.front().both();
  a.reaches_bottom = static_cast<double>(finder.slices() - 1 - bottom.slice) * axial_mm <= kBottomReachMm;
  if (windowed && !a.reaches_bottom) {
    std::vector<uint8_t> inside;
    std::vector<int32_t> labels;
    DisjointSets sets;
    a.ends_open = run_ends_open(finder, bottom, inside, labels, sets);
  }
  return a;
}

// Why a run is no trachea, for the error message ("" when it is one).
inline std::string not_a_chest_tube(const RunAnatomy& a) {
  if (!a.between_lungs())
    return "no lungs beside it (an enclosed air region of " + std::to_string(static_cast<int>(kMinLungAreaMm2)) +
           " mm^2 or more on each side in " + std::to_string(static_cast<int>(kMinLungFlankMm)) +
           " mm of its slices)";
  if (!a.enters_from_top()) return "it does not enter the chest from above (it starts below the lungs' top, inside the scan)";
  return "";
}

// The main bronchi of a grown tree leave the carina: each bronchus's point kMinBronchusReachMm or more from it (the
// landmarks already take a split for the carina only where both bronchi run kMinBronchusDropMm or more down).
inline bool bronchi_leave_the_carina(const AirwayTree& t) {
  if (!t.carina || !t.left_main_bronchus || !t.right_main_bronchus) return false;
  for (const Vec3* b : {&*t.left_main_bronchus, &*t.right_main_bronchus}) {
    const Vec3& c = *t.carina;
    if (std::hypot((*b)[0] - c[0], (*b)[1] - c[1], (*b)[2] - c[2]) < kMinBronchusReachMm) return false;
    if (c[2] - (*b)[2] < kMinBronchusDropMm) return false;
  }
  return true;
}

}  // namespace ve::airway_internal
