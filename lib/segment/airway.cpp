#include "segment/airway.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numeric>
#include <thread>

#include "core/error.h"
#include "core/interrupt.h"
#include "segment/gradient.h"

namespace ve {

namespace {

constexpr double kPi = 3.14159265358979323846;

// The scan's axes as a radiologist reads them: the index axis closest to the body's long axis (world z, superior
// in LPS) is the axial one, and the other two span the axial slices. So a scan stored sagittally, flipped or
// oblique is read the same way.
struct AxialFrame {
  int axial = 2, u = 0, v = 1;
  bool superior_at_high = true;  // world z grows with the axial index
  int64_t slices = 0;
};

AxialFrame axial_frame(const Grid& g) {
  AxialFrame f;
  double best = -1;
  for (int a = 0; a < 3; ++a) {
    const double z = std::abs(g.direction[6 + a]);
    if (z > best) best = z, f.axial = a;
  }
  f.superior_at_high = g.direction[6 + f.axial] > 0;
  f.u = f.axial == 0 ? 1 : 0;
  f.v = f.axial == 2 ? 1 : 2;
  f.slices = g.size[static_cast<std::size_t>(f.axial)];
  return f;
}

// The axial index of the s-th slice from the top (the most superior first).
int64_t slice_from_top(const AxialFrame& f, int64_t s) { return f.superior_at_high ? f.slices - 1 - s : s; }

int64_t linear(const Grid& g, const AxialFrame& f, int64_t u, int64_t v, int64_t k) {
  int64_t ijk[3];
  ijk[f.u] = u;
  ijk[f.v] = v;
  ijk[f.axial] = k;
  return g.linear_index(ijk[0], ijk[1], ijk[2]);
}

// Union-find with path halving, for the 2D labelling of slices and the 3D labelling of fronts.
struct DisjointSets {
  std::vector<int32_t> parent;
  void reset(std::size_t n) {
    parent.resize(n);
    std::iota(parent.begin(), parent.end(), 0);
  }
  int32_t find(int32_t x) {
    while (parent[static_cast<std::size_t>(x)] != x) {
      parent[static_cast<std::size_t>(x)] = parent[static_cast<std::size_t>(parent[static_cast<std::size_t>(x)])];
      x = parent[static_cast<std::size_t>(x)];
    }
    return x;
  }
  void unite(int32_t a, int32_t b) {
    a = find(a), b = find(b);
    if (a != b) parent[static_cast<std::size_t>(std::max(a, b))] = std::min(a, b);
  }
};

// 4-connected components of `inside` on an nu x nv slice; labels[p] is the component's root, -1 outside.
struct SliceComponent {
  int32_t root = -1;
  int64_t pixels = 0;
  double su = 0, sv = 0;
  int64_t u0 = 0, u1 = -1, v0 = 0, v1 = -1;
  bool touches_border = false;
};

std::vector<SliceComponent> label_slice(const std::vector<uint8_t>& inside, int64_t nu, int64_t nv,
                                        std::vector<int32_t>& labels, DisjointSets& sets) {
  const std::size_t n = inside.size();
  sets.reset(n);
  labels.assign(n, -1);
  for (int64_t v = 0; v < nv; ++v)
    for (int64_t u = 0; u < nu; ++u) {
      const std::size_t p = static_cast<std::size_t>(v * nu + u);
      if (!inside[p]) continue;
      labels[p] = static_cast<int32_t>(p);
      if (u > 0 && inside[p - 1]) sets.unite(static_cast<int32_t>(p), static_cast<int32_t>(p - 1));
      if (v > 0 && inside[p - static_cast<std::size_t>(nu)])
        sets.unite(static_cast<int32_t>(p), static_cast<int32_t>(p - static_cast<std::size_t>(nu)));
    }
  std::vector<SliceComponent> comps;
  std::vector<int32_t> index_of(n, -1);
  for (int64_t v = 0; v < nv; ++v)
    for (int64_t u = 0; u < nu; ++u) {
      const std::size_t p = static_cast<std::size_t>(v * nu + u);
      if (labels[p] < 0) continue;
      const int32_t r = sets.find(static_cast<int32_t>(p));
      labels[p] = r;
      int32_t& ci = index_of[static_cast<std::size_t>(r)];
      if (ci < 0) {
        ci = static_cast<int32_t>(comps.size());
        SliceComponent c;
        c.root = r;
        c.u0 = c.u1 = u;
        c.v0 = c.v1 = v;
        comps.push_back(c);
      }
      SliceComponent& c = comps[static_cast<std::size_t>(ci)];
      ++c.pixels;
      c.su += static_cast<double>(u);
      c.sv += static_cast<double>(v);
      c.u0 = std::min(c.u0, u), c.u1 = std::max(c.u1, u);
      c.v0 = std::min(c.v0, v), c.v1 = std::max(c.v1, v);
      if (u == 0 || v == 0 || u == nu - 1 || v == nv - 1) c.touches_border = true;
    }
  return comps;
}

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
  TracheaFinder(const Volume& ct, const AxialFrame& f, const AirTest& air) : ct_(ct), f_(f), air_(air) {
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

  // The air mask of slice s (from the top).
  void air_slice(int64_t s, std::vector<uint8_t>& inside) const {
    inside.resize(static_cast<std::size_t>(nu_ * nv_));
    const int64_t k = slice_from_top(f_, s);
    const Grid& g = ct_.grid();
    for (int64_t v = 0; v < nv_; ++v)
      for (int64_t u = 0; u < nu_; ++u)
        inside[static_cast<std::size_t>(v * nu_ + u)] = air_(ct_.value(linear(g, f_, u, v, k)));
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
    const unsigned threads = std::max(1u, std::min(2u, std::thread::hardware_concurrency()));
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

 private:
  const Volume& ct_;
  AxialFrame f_;
  AirTest air_;
  int64_t nu_ = 0, nv_ = 0;
  double su_ = 1, sv_ = 1;
  bool lr_is_u_ = true;
  int ap_sign_ = 1;
};

// Links candidates of neighbouring slices (up to one slice skipped) whose centres are close into chains, and
// returns the most trachea-like chain: the longest run that stays round and of one size.
std::optional<Chain> best_chain(std::vector<Candidate>& cands, double su, double sv, double axial_mm) {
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
  std::optional<Chain> best;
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
    if (!best || ch.length_mm > best->length_mm ||
        (ch.length_mm == best->length_mm && ch.compactness > best->compactness))
      best = ch;
  }
  return best;
}

// ---- growing the tree in waves with per-branch leak control ----

struct Branch {
  int parent = -1;
  int first_wave = 0;
  std::vector<int64_t> sizes;            // front voxels per wave
  std::vector<int64_t> representatives;  // per wave, the front voxel nearest the front's centroid
  std::vector<Vec3> centroids;           // per wave, index space
  std::vector<int> children;
  bool leaked = false, split = false;
};

struct Growth {
  std::vector<int64_t> voxels;  // in wave order
  std::vector<int32_t> wave, branch;  // branch -1: removed by a leak
  std::vector<Branch> branches;
  int leaks = 0;
  int64_t kept = 0;
  bool exploded = false;
};

// Grows from `seed` through voxels where `air(linear)` holds, wave by wave (6-connected), splitting branches where
// the front falls apart (26-connected pieces) and stopping a branch whose front widens suddenly: its voxels of the
// last few waves are given back. `order_of` (one int32 a voxel, all -1) is scratch the
// caller keeps across calls, restored to -1 before returning: a voxel given back stays visited until then, so no
// other branch grows into the leak again.
template <class Air>
Growth grow_tree(const Grid& g, const std::vector<int64_t>& seed, Air&& air, const AirwayOptions& o, bool leak_control,
                 std::vector<int32_t>& order_of) {
  Growth gr;
  const int64_t nx = g.size[0], ny = g.size[1], nz = g.size[2];
  const int64_t limit = std::max<int64_t>(1000, g.voxel_count() / 3);  // an airway never fills a third of a scan
  const double voxel_face = std::cbrt(g.spacing[0] * g.spacing[1] * g.spacing[2]);
  const double front_limit = o.max_front_mm2 / (voxel_face * voxel_face);
  // A piece of front smaller than a 3 mm disc is no branch of its own.
  const int64_t min_branch_voxels = std::max<int64_t>(2, std::llround(kPi * 1.5 * 1.5 / (voxel_face * voxel_face)));
  auto push = [&](int64_t v, int32_t w, int32_t b) {
    order_of[static_cast<std::size_t>(v)] = static_cast<int32_t>(gr.voxels.size());
    gr.voxels.push_back(v);
    gr.wave.push_back(w);
    gr.branch.push_back(b);
  };
  gr.branches.push_back({});
  for (int64_t v : seed)
    if (order_of[static_cast<std::size_t>(v)] < 0 && air(v)) push(v, 0, 0);
  std::size_t fb = 0, fe = gr.voxels.size();
  DisjointSets sets;
  std::vector<int32_t> comp_of;
  for (int32_t d = 0; fb < fe; ++d) {
    if ((d & 15) == 0) check_interrupted();
    if (static_cast<int64_t>(gr.voxels.size()) > limit) {
      gr.exploded = true;
      break;
    }
    // The front's 26-connected pieces.
    const std::size_t n = fe - fb;
    sets.reset(n);
    for (std::size_t i = 0; i < n; ++i) {
      const int64_t v = gr.voxels[fb + i];
      const int64_t x = v % nx, y = (v / nx) % ny, z = v / (nx * ny);
      for (int dz = -1; dz <= 1; ++dz)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            if (!dx && !dy && !dz) continue;
            const int64_t xx = x + dx, yy = y + dy, zz = z + dz;
            if (xx < 0 || yy < 0 || zz < 0 || xx >= nx || yy >= ny || zz >= nz) continue;
            const int32_t j = order_of[static_cast<std::size_t>(v + dx + nx * (dy + ny * dz))];
            if (j >= static_cast<int32_t>(fb) && j < static_cast<int32_t>(fe))
              sets.unite(static_cast<int32_t>(i), j - static_cast<int32_t>(fb));
          }
    }
    struct Piece {
      int32_t root;
      int32_t parent_branch;
      int64_t size = 0;
      Vec3 sum{0, 0, 0};
      int32_t branch = -1;
    };
    std::vector<Piece> pieces;
    comp_of.assign(n, -1);
    for (std::size_t i = 0; i < n; ++i) {
      const int32_t r = sets.find(static_cast<int32_t>(i));
      if (comp_of[static_cast<std::size_t>(r)] < 0) {
        comp_of[static_cast<std::size_t>(r)] = static_cast<int32_t>(pieces.size());
        pieces.push_back({r, gr.branch[fb + i]});
      }
      Piece& p = pieces[static_cast<std::size_t>(comp_of[static_cast<std::size_t>(r)])];
      p.parent_branch = std::min(p.parent_branch, gr.branch[fb + i]);
      ++p.size;
      const int64_t v = gr.voxels[fb + i];
      p.sum[0] += static_cast<double>(v % nx), p.sum[1] += static_cast<double>((v / nx) % ny),
          p.sum[2] += static_cast<double>(v / (nx * ny));
    }
    // Branches: a branch whose front falls into two or more pieces of some size splits into children. Small pieces
    // (noise leaving a few voxels out of a front, a spur) stay with their branch, so that pieces falling apart and
    // joining again do not read as a branch suddenly widening.
    auto lagged_reference = [&](const Branch& br) -> int64_t {
      const Branch* of = &br;
      if (of->sizes.size() < 6 && of->parent >= 0) of = &gr.branches[static_cast<std::size_t>(of->parent)];
      const auto& h = of->sizes;
      if (h.empty()) return 0;
      if (h.size() < 4) return h.back();
      const std::size_t hi = h.size() - 2, lo = hi > 8 ? hi - 8 : 0;
      std::vector<int64_t> w(h.begin() + static_cast<std::ptrdiff_t>(lo), h.begin() + static_cast<std::ptrdiff_t>(hi));
      std::nth_element(w.begin(), w.begin() + static_cast<std::ptrdiff_t>(w.size() / 2), w.end());
      return w[w.size() / 2];
    };
    std::vector<std::vector<int>> by_branch(gr.branches.size());
    for (std::size_t p = 0; p < pieces.size(); ++p)
      by_branch[static_cast<std::size_t>(pieces[p].parent_branch)].push_back(static_cast<int>(p));
    std::vector<int64_t> reference(pieces.size(), 0);
    for (std::size_t b = 0; b < by_branch.size(); ++b) {
      auto& list = by_branch[b];
      if (list.empty()) continue;
      const int64_t ref = lagged_reference(gr.branches[b]);
      std::sort(list.begin(), list.end(), [&](int x, int y) {
        return pieces[static_cast<std::size_t>(x)].size > pieces[static_cast<std::size_t>(y)].size;
      });
      std::vector<int> significant;
      for (int p : list)
        if (pieces[static_cast<std::size_t>(p)].size >= std::max<int64_t>(min_branch_voxels, ref / 5)) significant.push_back(p);
      for (int p : list) reference[static_cast<std::size_t>(p)] = ref;
      if (significant.size() < 2) {
        for (int p : list) pieces[static_cast<std::size_t>(p)].branch = static_cast<int32_t>(b);
        continue;
      }
      gr.branches[b].split = true;
      for (int p : significant) {
        Branch child;
        child.parent = static_cast<int>(b);
        child.first_wave = d;
        pieces[static_cast<std::size_t>(p)].branch = static_cast<int32_t>(gr.branches.size());
        gr.branches[b].children.push_back(pieces[static_cast<std::size_t>(p)].branch);
        gr.branches.push_back(std::move(child));
      }
      for (int p : list)  // the small pieces go with the largest child
        if (pieces[static_cast<std::size_t>(p)].branch < 0) pieces[static_cast<std::size_t>(p)].branch = pieces[static_cast<std::size_t>(significant.front())].branch;
    }
    // The leak test, piece by piece against its branch's recent width (lagged, so that a widening over a few waves
    // is still caught; a young branch, still growing into its own cross-section, is held to its parent's), and the
    // branches' records.
    std::vector<uint8_t> stopped(pieces.size(), 0);
    struct Tally {
      int64_t size = 0;
      Vec3 sum{0, 0, 0};
    };
    std::vector<Tally> tally(gr.branches.size());
    for (std::size_t p = 0; p < pieces.size(); ++p) {
      Piece& pc = pieces[p];
      bool leak = false;
      if (leak_control) {
        const double ref = static_cast<double>(reference[p]);
        leak = (ref > 0 && static_cast<double>(pc.size) > o.leak_factor * ref && pc.size > 20) ||
               static_cast<double>(pc.size) > front_limit;
      }
      if (leak) {
        stopped[p] = 1;
        gr.branches[static_cast<std::size_t>(pc.branch)].leaked = true;
        ++gr.leaks;
        continue;
      }
      Tally& t = tally[static_cast<std::size_t>(pc.branch)];
      t.size += pc.size;
      for (int a = 0; a < 3; ++a) t.sum[a] += pc.sum[a];
    }
    for (std::size_t b = 0; b < tally.size(); ++b) {
      if (tally[b].size == 0) continue;
      Branch& br = gr.branches[b];
      br.sizes.push_back(tally[b].size);
      const double n_b = static_cast<double>(tally[b].size);
      br.centroids.push_back({tally[b].sum[0] / n_b, tally[b].sum[1] / n_b, tally[b].sum[2] / n_b});
      br.representatives.push_back(-1);
    }
    // Assign the front's voxels (a leaking piece is given back) and find each branch's voxel nearest its centroid.
    std::vector<double> best_d(gr.branches.size(), 1e300);
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t p = static_cast<std::size_t>(comp_of[static_cast<std::size_t>(sets.find(static_cast<int32_t>(i)))]);
      gr.branch[fb + i] = stopped[p] ? -1 : pieces[p].branch;
      if (stopped[p]) continue;
      const std::size_t b = static_cast<std::size_t>(pieces[p].branch);
      Branch& br = gr.branches[b];
      const int64_t v = gr.voxels[fb + i];
      const Vec3& c = br.centroids.back();
      const double dd = std::pow(static_cast<double>(v % nx) - c[0], 2) +
                        std::pow(static_cast<double>((v / nx) % ny) - c[1], 2) +
                        std::pow(static_cast<double>(v / (nx * ny)) - c[2], 2);
      if (dd < best_d[b]) best_d[b] = dd, br.representatives.back() = v;
    }
    // The next wave.
    const std::size_t next_begin = gr.voxels.size();
    for (std::size_t i = fb; i < fe; ++i) {
      const int32_t b = gr.branch[i];
      if (b < 0) continue;
      const int64_t v = gr.voxels[i];
      const int64_t x = v % nx, y = (v / nx) % ny, z = v / (nx * ny);
      const int64_t nb[6] = {x > 0 ? v - 1 : -1, x + 1 < nx ? v + 1 : -1, y > 0 ? v - nx : -1,
                             y + 1 < ny ? v + nx : -1, z > 0 ? v - nx * ny : -1, z + 1 < nz ? v + nx * ny : -1};
      for (int64_t w : nb)
        if (w >= 0 && order_of[static_cast<std::size_t>(w)] < 0 && air(w))
          push(w, d + 1, b);
    }
    fb = next_begin;
    fe = gr.voxels.size();
  }
  for (std::size_t i = 0; i < gr.voxels.size(); ++i) {
    order_of[static_cast<std::size_t>(gr.voxels[i])] = -1;
    if (gr.branch[i] >= 0) ++gr.kept;
  }
  return gr;
}

Vec3 world_of(const Grid& g, int64_t v) {
  const int64_t nx = g.size[0], ny = g.size[1];
  return g.index_to_world({static_cast<double>(v % nx), static_cast<double>((v / nx) % ny), static_cast<double>(v / (nx * ny))});
}

// The landmarks from a grown tree whose seed is the trachea's top (wave 0): the first split of significant pieces
// is the carina, its two largest children the main bronchi (left: the one further to the patient's left, +x in LPS).
template <class InLumen>
AirwayTree landmarks(const Grid& g, const Growth& gr, InLumen&& lumen_of) {
  AirwayTree t;
  const Branch& root = gr.branches[0];
  t.trachea_top = root.representatives.empty() ? world_of(g, gr.voxels.front()) : world_of(g, root.representatives.front());
  // Follow the trachea down through minor side pieces to its first real split.
  int b = 0;
  while (true) {
    const Branch& br = gr.branches[static_cast<std::size_t>(b)];
    std::vector<int> kids;
    for (int c : br.children)
      if (gr.branches[static_cast<std::size_t>(c)].sizes.size() >= 3) kids.push_back(c);
    if (br.split && kids.size() >= 2 && !br.representatives.empty()) {
      std::sort(kids.begin(), kids.end(), [&](int a, int c) {
        const auto& A = gr.branches[static_cast<std::size_t>(a)].sizes;
        const auto& C = gr.branches[static_cast<std::size_t>(c)].sizes;
        return std::accumulate(A.begin(), A.end(), int64_t{0}) > std::accumulate(C.begin(), C.end(), int64_t{0});
      });
      const Vec3 split = world_of(g, br.representatives.back());
      Vec3 p[2];
      for (int k = 0; k < 2; ++k) {
        // A point well inside the bronchus: its front 20 mm from the split, or half way along it where it parts
        // again sooner. In millimetres, not waves, so that the point does not move with the grid's orientation.
        const Branch& child = gr.branches[static_cast<std::size_t>(kids[static_cast<std::size_t>(k)])];
        std::vector<double> along;
        for (int64_t v : child.representatives) {
          const Vec3 w = world_of(g, v);
          along.push_back(std::hypot(w[0] - split[0], w[1] - split[1], w[2] - split[2]));
        }
        const double reach = std::min(20.0, 0.5 * *std::max_element(along.begin(), along.end()));
        std::size_t at = 0;
        while (at + 1 < along.size() && along[at] < reach) ++at;
        // The front's centroid (sub-voxel), unless it falls outside the lumen, as on a curved front it may.
        const Vec3& c = child.centroids[at];
        const int64_t ci = g.linear_index(std::llround(c[0]), std::llround(c[1]), std::llround(c[2]));
        p[k] = lumen_of(ci) ? g.index_to_world(c) : world_of(g, child.representatives[at]);
      }
      // The main bronchi part left and right (world x in LPS) more than front and back, by a centimetre at least;
      // any other split (a front broken by a leak stopped on one side) is passed through.
      const double dx = std::abs(p[0][0] - p[1][0]), dy = std::abs(p[0][1] - p[1][1]);
      if (dx >= 10.0 && dx > dy) {
        t.carina = split;
        const bool first_left = p[0][0] > p[1][0];
        t.left_main_bronchus = first_left ? p[0] : p[1];
        t.right_main_bronchus = first_left ? p[1] : p[0];
        break;
      }
    }
    if (br.children.empty()) break;
    // No split yet: the largest child carries the trachea on.
    int next = br.children.front();
    for (int c : br.children)
      if (gr.branches[static_cast<std::size_t>(c)].sizes.size() > gr.branches[static_cast<std::size_t>(next)].sizes.size()) next = c;
    b = next;
  }
  for (const Branch& br : gr.branches)
    if (br.children.empty() && !br.leaked && !br.representatives.empty() && br.sizes.size() >= 3)
      t.branch_ends.push_back(world_of(g, br.representatives.back()));
  return t;
}

// Small holes in the lumen's axial cross-sections (noise above the threshold inside the air) are closed.
void close_holes(std::vector<uint8_t>& lumen, const Grid& g, const AxialFrame& f, double max_hole_mm2) {
  const int64_t nu = g.size[static_cast<std::size_t>(f.u)], nv = g.size[static_cast<std::size_t>(f.v)];
  const double pixel = g.spacing[static_cast<std::size_t>(f.u)] * g.spacing[static_cast<std::size_t>(f.v)];
  std::vector<uint8_t> outside;
  std::vector<int32_t> labels;
  DisjointSets sets;
  for (int64_t k = 0; k < f.slices; ++k) {
    int64_t u0 = nu, u1 = -1, v0 = nv, v1 = -1;
    for (int64_t v = 0; v < nv; ++v)
      for (int64_t u = 0; u < nu; ++u)
        if (lumen[static_cast<std::size_t>(linear(g, f, u, v, k))]) u0 = std::min(u0, u), u1 = std::max(u1, u), v0 = std::min(v0, v), v1 = std::max(v1, v);
    if (u1 < u0) continue;
    // The lumen's bounding box and a ring around it: holes are the non-lumen pieces that do not reach the ring.
    u0 = std::max<int64_t>(0, u0 - 1), v0 = std::max<int64_t>(0, v0 - 1);
    u1 = std::min(nu - 1, u1 + 1), v1 = std::min(nv - 1, v1 + 1);
    const int64_t bu = u1 - u0 + 1, bv = v1 - v0 + 1;
    outside.assign(static_cast<std::size_t>(bu * bv), 0);
    for (int64_t v = 0; v < bv; ++v)
      for (int64_t u = 0; u < bu; ++u)
        outside[static_cast<std::size_t>(v * bu + u)] = !lumen[static_cast<std::size_t>(linear(g, f, u0 + u, v0 + v, k))];
    const auto comps = label_slice(outside, bu, bv, labels, sets);
    for (const SliceComponent& c : comps) {
      if (c.touches_border || static_cast<double>(c.pixels) * pixel > max_hole_mm2) continue;
      for (int64_t v = c.v0; v <= c.v1; ++v)
        for (int64_t u = c.u0; u <= c.u1; ++u)
          if (labels[static_cast<std::size_t>(v * bu + u)] == c.root) lumen[static_cast<std::size_t>(linear(g, f, u0 + u, v0 + v, k))] = 1;
    }
  }
}

}  // namespace

AirwaySegmentation segment_airway(const Volume& ct, const AirwayOptions& options, const std::string& file) {
  const Grid& g = ct.grid();
  if (g.voxel_count() <= 0) throw InputError(file, "the scan is empty");
  const AxialFrame f = axial_frame(g);
  const auto [lo, hi] = ct.value_range();
  AirwaySegmentation out;
  // A scan whose values reach down to air in Hounsfield units; otherwise display-windowed, air at its lowest value.
  out.hounsfield = lo <= -500;
  const AirTest detect{out.hounsfield ? -900.0 : lo + 0.01 * (hi - lo), out.hounsfield};
  TracheaFinder finder(ct, f, detect);

  // The seed: the trachea's cross-section in one axial slice.
  std::vector<int64_t> seed;
  {
    std::vector<uint8_t> inside;
    std::vector<int32_t> labels;
    DisjointSets sets;
    int64_t s = 0;
    Vec3 at{};
    bool use_component = true;
    if (options.seed_index) {
      const Vec3& p = *options.seed_index;
      if (!g.contains_index(p)) throw InputError(file, "the seed lies outside the scan (" + g.describe() + ")");
      const int64_t i = std::llround(p[0]), j = std::llround(p[1]), k = std::llround(p[2]);
      if (!detect(ct.value(i, j, k)))
        throw InputError(file, "the seed " + std::to_string(i) + "," + std::to_string(j) + "," + std::to_string(k) +
                                   " is not in air (value " + std::to_string(ct.value(i, j, k)) + ")");
      const int64_t ijk[3] = {i, j, k};
      s = f.superior_at_high ? f.slices - 1 - ijk[f.axial] : ijk[f.axial];
      at = {static_cast<double>(ijk[f.u]), static_cast<double>(ijk[f.v]), 0};
      finder.air_slice(s, inside);
      const auto comps = label_slice(inside, finder.nu(), finder.nv(), labels, sets);
      const int32_t root = labels[static_cast<std::size_t>(ijk[f.v] * finder.nu() + ijk[f.u])];
      for (const SliceComponent& c : comps)
        if (c.root == root && (c.touches_border || static_cast<double>(c.pixels) * finder.spacing_u() * finder.spacing_v() > 1500))
          use_component = false;  // the lung or the outside: start from the seed voxel alone
      if (!use_component) seed.push_back(g.linear_index(i, j, k));
      else
        for (int64_t v = 0; v < finder.nv(); ++v)
          for (int64_t u = 0; u < finder.nu(); ++u)
            if (labels[static_cast<std::size_t>(v * finder.nu() + u)] == root) seed.push_back(linear(g, f, u, v, slice_from_top(f, s)));
    } else {
      std::vector<Candidate> cands = finder.all_candidates();
      const auto chain = best_chain(cands, finder.spacing_u(), finder.spacing_v(), g.spacing[static_cast<std::size_t>(f.axial)]);
      if (!chain)
        throw InputError("", "no trachea found in " + file +
                                 ": no run of axial slices holds a round air region 8 to 32 mm across near the "
                                 "left-right middle and in front of the spine over 15 mm or more");
      // A quarter of the way down the run: clear of the larynx above, of the carina below.
      const Candidate& c = cands[static_cast<std::size_t>(chain->members[chain->members.size() / 4])];
      finder.air_slice(c.slice, inside);
      label_slice(inside, finder.nu(), finder.nv(), labels, sets);
      for (int64_t v = 0; v < finder.nv(); ++v)
        for (int64_t u = 0; u < finder.nu(); ++u)
          if (labels[static_cast<std::size_t>(v * finder.nu() + u)] == c.root) seed.push_back(linear(g, f, u, v, slice_from_top(f, c.slice)));
    }
  }

  // The threshold sweep: raised step by step; the last threshold before the volume jumps (or before the first
  // leak, when the first step did not leak) is kept.
  std::vector<double> thresholds;
  if (out.hounsfield) {
    for (double t = -950; t <= -700 + 1e-9; t += 25) thresholds.push_back(t);
  } else {
    for (double frac : {0.0, 0.01, 0.02, 0.03, 0.05, 0.08}) thresholds.push_back(lo + frac * (hi - lo));
  }
  // Noise in Hounsfield scans (the trachea's air at -960 +- 40 HU in a contrast CT) cuts fronts into pieces and
  // lets the lung's -850 reach the threshold voxel by voxel: the tree grows on the scan smoothed with a Gaussian
  // of 1 mm. A windowed scan's air is clamped to one value and needs none.
  std::vector<float> field;
  if (out.hounsfield) {
    field.resize(static_cast<std::size_t>(g.voxel_count()));
    visit_scalars(ct, [&](const auto* data) {
      for (std::size_t i = 0; i < field.size(); ++i) field[i] = static_cast<float>(data[i]);
    });
    gaussian_smooth(field, g.size, g.spacing, 1.0);
  }
  std::vector<int32_t> order_of(static_cast<std::size_t>(g.voxel_count()), -1);
  std::optional<Growth> chosen;
  double chosen_threshold = thresholds.front();
  auto sweep = [&](const auto* data) {
    for (double t : thresholds) {
      const AirTest air{t, out.hounsfield};
      Growth gr = grow_tree(g, seed, [&](int64_t v) { return air(static_cast<double>(data[v])); }, options, true,
                            order_of);
      out.sweep.push_back({t, gr.kept, gr.leaks});
      const bool explosion = gr.exploded || (chosen && static_cast<double>(gr.kept) >
                                                           options.explosion_factor * static_cast<double>(chosen->kept));
      if (explosion || (chosen && gr.leaks > chosen->leaks)) {
        out.leak_stopped = true;
        break;
      }
      chosen = std::move(gr);
      chosen_threshold = t;
    }
  };
  if (out.hounsfield)
    sweep(field.data());
  else
    visit_scalars(ct, sweep);
  if (!chosen || chosen->kept == 0)
    throw InputError("", "no trachea found in " + file + ": the air at the trachea's place does not grow into a tube");
  out.threshold = chosen_threshold;
  out.leak_stopped = out.leak_stopped || chosen->leaks > 0;
  out.lumen.assign(static_cast<std::size_t>(g.voxel_count()), 0);
  for (std::size_t i = 0; i < chosen->voxels.size(); ++i)
    if (chosen->branch[i] >= 0) out.lumen[static_cast<std::size_t>(chosen->voxels[i])] = 1;
  close_holes(out.lumen, g, f, 20.0);
  out.voxels = std::count(out.lumen.begin(), out.lumen.end(), uint8_t{1});
  out.volume_ml = static_cast<double>(out.voxels) * g.spacing[0] * g.spacing[1] * g.spacing[2] / 1000.0;
  out.tree = airway_tree(out.lumen, g, file);
  if (!out.tree.carina)
    out.warnings.push_back("no carina: the trachea does not split within the scan (cut above the carina?); the "
                           "trachea alone is segmented");
  return out;
}

AirwayTree airway_tree(const std::vector<uint8_t>& lumen, const Grid& g, const std::string& file) {
  const AxialFrame f = axial_frame(g);
  const int64_t nu = g.size[static_cast<std::size_t>(f.u)], nv = g.size[static_cast<std::size_t>(f.v)];
  // The topmost axial slice holding lumen; its largest piece is the trachea's top.
  std::vector<uint8_t> inside(static_cast<std::size_t>(nu * nv));
  std::vector<int32_t> labels;
  DisjointSets sets;
  for (int64_t s = 0; s < f.slices; ++s) {
    const int64_t k = slice_from_top(f, s);
    bool any = false;
    for (int64_t v = 0; v < nv; ++v)
      for (int64_t u = 0; u < nu; ++u) {
        const uint8_t in = lumen[static_cast<std::size_t>(linear(g, f, u, v, k))] != 0;
        inside[static_cast<std::size_t>(v * nu + u)] = in;
        any = any || in;
      }
    if (!any) continue;
    const auto comps = label_slice(inside, nu, nv, labels, sets);
    const SliceComponent* big = &comps.front();
    for (const SliceComponent& c : comps)
      if (c.pixels > big->pixels) big = &c;
    std::vector<int64_t> seed;
    for (int64_t v = 0; v < nv; ++v)
      for (int64_t u = 0; u < nu; ++u)
        if (labels[static_cast<std::size_t>(v * nu + u)] == big->root) seed.push_back(linear(g, f, u, v, k));
    std::vector<int32_t> order_of(static_cast<std::size_t>(g.voxel_count()), -1);
    const Growth gr = grow_tree(g, seed, [&](int64_t v) { return lumen[static_cast<std::size_t>(v)] != 0; }, AirwayOptions{},
                                false, order_of);
    return landmarks(g, gr, [&](int64_t v) { return lumen[static_cast<std::size_t>(v)] != 0; });
  }
  throw InputError(file, "the airway mask is empty");
}

}  // namespace ve
