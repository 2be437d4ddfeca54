// Finding the trachea with no seed: a round air region of tracheal size near the left-right middle and in front of
// the spine, followed over neighbouring axial slices (airway.h says the rules).
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <thread>
#include <vector>

#include "core/interrupt.h"
#include "core/volume.h"
#include "segment/axial_slices.h"

namespace ve::airway_internal {

// What counts as air: below a threshold in Hounsfield units, or at most a threshold on a display-windowed scan.
struct AirTest {
  double threshold;
  bool hounsfield;
  bool operator()(double value) const { return hounsfield ? value < threshold : value <= threshold; }
};

// A compact air region of tracheal size near the left-right middle of one axial slice.
struct Candidate {
  int64_t slice = 0;  // from the top
  double cu = 0, cv = 0;  // centroid, slice indices
  double area_mm2 = 0, compactness = 0, diameter_mm = 0;
  int32_t root = -1;
  int chain = -1;
};

struct Chain {
  std::vector<int> members;  // candidates, top to bottom
  double length_mm = 0, compactness = 0, min_area = 0, max_area = 0;
};

class TracheaFinder {
 public:
  TracheaFinder(const Volume& ct, const AxialFrame& f, const AirTest& air, int threads = 1)
      : ct_(ct), f_(f), air_(air), threads_(std::max(1, threads)) {
    const Grid& g = ct.grid();
    nu_ = g.size[static_cast<std::size_t>(f.u)];
    nv_ = g.size[static_cast<std::size_t>(f.v)];
    su_ = g.spacing[static_cast<std::size_t>(f.u)];
    sv_ = g.spacing[static_cast<std::size_t>(f.v)];
    // The slice axis nearer to the patient's left-right (world x); the other runs front to back, towards
    // posterior (+y in LPS) where its index grows if ap_sign_ > 0.
    lr_is_u_ = std::abs(g.direction[static_cast<std::size_t>(f.u)]) >= std::abs(g.direction[static_cast<std::size_t>(f.v)]);
    ap_sign_ = g.direction[static_cast<std::size_t>(3 + (lr_is_u_ ? f.v : f.u))] > 0 ? 1 : -1;
  }

  // The air mask of slice s (from the top): by the finder's own test, or by `air` (the lungs' looser one).
  void air_slice(int64_t s, std::vector<uint8_t>& inside) const { air_slice(s, inside, air_); }
  void air_slice(int64_t s, std::vector<uint8_t>& inside, const AirTest& air) const {
    inside.resize(static_cast<std::size_t>(nu_ * nv_));
    const int64_t k = slice_from_top(f_, s);
    const Grid& g = ct_.grid();
    visit_scalars(ct_, [&](const auto* p) {
      for (int64_t v = 0; v < nv_; ++v)
        for (int64_t u = 0; u < nu_; ++u)
          inside[static_cast<std::size_t>(v * nu_ + u)] = air(static_cast<double>(p[linear(g, f_, u, v, k)]));
    });
  }

  // A lumen holds its own centre; a ring does not: on a display-windowed scan the fat round the trachea is as dark
  // as its air, and the ring of fat outside its wall is as round and as wide as a trachea. A pixel of the 3 x 3
  // round the centroid is enough, so that noise at the centre does not refuse a lumen.
  bool holds_its_centre(const SliceComponent& c, const Candidate& k, const std::vector<int32_t>& labels) const {
    const int64_t u = std::llround(k.cu), v = std::llround(k.cv);
    for (int64_t dv = -1; dv <= 1; ++dv)
      for (int64_t du = -1; du <= 1; ++du) {
        const int64_t uu = u + du, vv = v + dv;
        if (uu >= 0 && vv >= 0 && uu < nu_ && vv < nv_ && labels[static_cast<std::size_t>(vv * nu_ + uu)] == c.root) return true;
      }
    return false;
  }

  std::vector<Candidate> candidates_of(int64_t s, std::vector<uint8_t>& inside, std::vector<int32_t>& labels,
                                       DisjointSets& sets) const {
    air_slice(s, inside);
    const auto comps = label_slice(inside, nu_, nv_, labels, sets);
    // The body's extent: the slice's non-air pixels, left to right and front to back.
    int64_t lo = std::numeric_limits<int64_t>::max(), hi = -1, front = lo, back = -1;
    for (int64_t v = 0; v < nv_; ++v)
      for (int64_t u = 0; u < nu_; ++u)
        if (!inside[static_cast<std::size_t>(v * nu_ + u)]) {
          const int64_t x = lr_is_u_ ? u : v, y = lr_is_u_ ? v : u;
          lo = std::min(lo, x), hi = std::max(hi, x);
          front = std::min(front, y), back = std::max(back, y);
        }
    std::vector<Candidate> out;
    if (hi < lo) return out;
    const double mid = 0.5 * static_cast<double>(lo + hi), width = static_cast<double>(hi - lo + 1);
    const double depth = static_cast<double>(back - front + 1);
    for (const SliceComponent& c : comps) {
      if (c.touches_border) continue;  // the air outside the body, or a region open to it
      Candidate k;
      k.slice = s;
      k.area_mm2 = static_cast<double>(c.pixels) * su_ * sv_;
      k.diameter_mm = 2.0 * std::sqrt(k.area_mm2 / kPi);
      if (k.diameter_mm < 8.0 || k.diameter_mm > 32.0) continue;
      const double extent =
          std::max(static_cast<double>(c.u1 - c.u0 + 1) * su_, static_cast<double>(c.v1 - c.v0 + 1) * sv_);
      k.compactness = k.area_mm2 / (kPi * 0.25 * extent * extent);
      if (k.compactness < 0.3) continue;
      k.cu = c.su / static_cast<double>(c.pixels);
      k.cv = c.sv / static_cast<double>(c.pixels);
      if (std::abs((lr_is_u_ ? k.cu : k.cv) - mid) > 0.2 * width) continue;
      if (!holds_its_centre(c, k, labels)) continue;
      // In front of the spine: the trachea lies in the front two thirds of the body, paraspinal fat (air-dark on a
      // windowed scan) behind it.
      const double from_front = ((lr_is_u_ ? k.cv : k.cu) - static_cast<double>(front)) / depth;
      if ((ap_sign_ > 0 ? from_front : 1.0 - from_front) > 0.65) continue;
      k.root = c.root;
      out.push_back(k);
    }
    return out;
  }

  // Candidates of every slice (in parallel over slices), linked into chains from the top down.
  std::vector<Candidate> all_candidates() const {
    const int64_t n = f_.slices;
    std::vector<std::vector<Candidate>> per(static_cast<std::size_t>(n));
    const auto threads = static_cast<unsigned>(threads_);
    auto work = [&](unsigned t) {
      std::vector<uint8_t> inside;
      std::vector<int32_t> labels;
      DisjointSets sets;
      for (int64_t s = t; s < n; s += threads) {
        if (interrupted()) return;
        per[static_cast<std::size_t>(s)] = candidates_of(s, inside, labels, sets);
      }
    };
    std::vector<std::thread> pool;
    for (unsigned t = 1; t < threads; ++t) pool.emplace_back(work, t);
    work(0);
    for (auto& th : pool) th.join();
    check_interrupted();
    std::vector<Candidate> all;
    for (auto& p : per) all.insert(all.end(), p.begin(), p.end());
    return all;
  }

  double spacing_u() const { return su_; }
  double spacing_v() const { return sv_; }
  int64_t nu() const { return nu_; }
  int64_t nv() const { return nv_; }
  // The slice axis nearer to the patient's left-right (u or v), and the slices' count.
  bool lr_is_u() const { return lr_is_u_; }
  int64_t slices() const { return f_.slices; }
  int threads() const { return threads_; }

 private:
  const Volume& ct_;
  AxialFrame f_;
  AirTest air_;
  int threads_ = 1;
  int64_t nu_ = 0, nv_ = 0;
  double su_ = 1, sv_ = 1;
  bool lr_is_u_ = true;
  int ap_sign_ = 1;
};

// Links candidates of neighbouring slices (up to one slice skipped) whose centres are close into chains, and
// returns the trachea-like chains, runs that stay round and of one size over 15 mm or more, the most trachea-like
// (the longest, then the roundest) first.
inline std::vector<Chain> trachea_like_chains(std::vector<Candidate>& cands, double su, double sv, double axial_mm) {
  std::vector<Chain> chains;
  for (std::size_t i = 0; i < cands.size(); ++i) {
    Candidate& c = cands[i];
    int best = -1;
    double best_d = 1e300;
    for (std::size_t j = 0; j < i; ++j) {
      const Candidate& p = cands[j];
      if (p.slice < c.slice - 2 || p.slice >= c.slice || p.chain < 0) continue;
      const Chain& ch = chains[static_cast<std::size_t>(p.chain)];
      if (ch.members.back() != static_cast<int>(j)) continue;  // only the chain's last member extends it
      const double d = std::hypot((c.cu - p.cu) * su, (c.cv - p.cv) * sv);
      if (d < std::max(5.0, 0.5 * std::min(c.diameter_mm, p.diameter_mm)) && d < best_d) best = static_cast<int>(j), best_d = d;
    }
    if (best >= 0) {
      c.chain = cands[static_cast<std::size_t>(best)].chain;
      chains[static_cast<std::size_t>(c.chain)].members.push_back(static_cast<int>(i));
    } else {
      c.chain = static_cast<int>(chains.size());
      chains.push_back({{static_cast<int>(i)}});
    }
  }
  std::vector<Chain> out;
  for (Chain& ch : chains) {
    const Candidate& top = cands[static_cast<std::size_t>(ch.members.front())];
    const Candidate& bottom = cands[static_cast<std::size_t>(ch.members.back())];
    ch.length_mm = static_cast<double>(bottom.slice - top.slice + 1) * axial_mm;
    ch.min_area = 1e300, ch.max_area = 0;
    for (int m : ch.members) {
      const Candidate& c = cands[static_cast<std::size_t>(m)];
      ch.compactness += c.compactness / static_cast<double>(ch.members.size());
      ch.min_area = std::min(ch.min_area, c.area_mm2);
      ch.max_area = std::max(ch.max_area, c.area_mm2);
    }
    // A trachea is a round tube of nearly constant calibre over several centimetres.
    if (ch.length_mm < 15.0 || ch.compactness < 0.45 || ch.max_area > 5.0 * ch.min_area) continue;
    out.push_back(ch);
  }
  // Stable: of equal chains, the one found first (the topmost) stays first, as best_chain had it.
  std::stable_sort(out.begin(), out.end(), [](const Chain& a, const Chain& b) {
    return a.length_mm > b.length_mm || (a.length_mm == b.length_mm && a.compactness > b.compactness);
  });
  return out;
}

// The most trachea-like chain by shape alone (trachea_like_chains' first), if any.
inline std::optional<Chain> best_chain(std::vector<Candidate>& cands, double su, double sv, double axial_mm) {
  std::vector<Chain> all = trachea_like_chains(cands, su, sv, axial_mm);
  if (all.empty()) return std::nullopt;
  return all.front();
}

}  // namespace ve::airway_internal
