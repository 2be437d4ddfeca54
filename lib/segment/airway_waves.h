// Growing the airway tree in waves with per-branch leak control (airway.h): the fronts, their pieces, the branches
// they form, and the leak test.
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "core/interrupt.h"
#include "core/volume.h"
#include "segment/airway.h"
#include "segment/axial_slices.h"

namespace ve::airway_internal {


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

// The trachea's top of a lumen mask that is already an airway: the largest piece of its topmost axial slice
// holding lumen (empty for an empty mask).
std::vector<int64_t> lumen_top_seed(const std::vector<uint8_t>& lumen, const Grid& g);

// Grows from `seed` through voxels where `air(linear)` holds, wave by wave (6-connected), splitting branches where
// the front falls apart (26-connected pieces) and stopping a branch whose front widens suddenly: its voxels of the
// last few waves are given back. `order_of` (one int32 a voxel, all -1) is scratch the
// caller keeps across calls, restored to -1 before returning: a voxel given back stays visited until then, so no
// other branch grows into the leak again.
// `max_voxels` (0: a third of the scan, which no airway fills) bounds the growth: past it the growth stops as
// exploded. `root_history`, the front sizes of the branch the seed front ends (a growth continued from a branch's
// end), holds the root to that branch's width from its first wave.
template <class Air>
Growth grow_tree(const Grid& g, const std::vector<int64_t>& seed, Air&& air, const AirwayOptions& o, bool leak_control,
                 std::vector<int32_t>& order_of, int64_t max_voxels = 0,
                 const std::vector<int64_t>* root_history = nullptr) {
  Growth gr;
  const int64_t nx = g.size[0], ny = g.size[1], nz = g.size[2];
  const int64_t limit = max_voxels > 0 ? max_voxels : std::max<int64_t>(1000, g.voxel_count() / 3);
  const double voxel_face = std::cbrt(g.spacing[0] * g.spacing[1] * g.spacing[2]);
  const double front_limit = o.max_front_mm2 / (voxel_face * voxel_face);
  // A piece of front smaller than a disc of the least branch diameter is no branch of its own.
  const double min_radius = 0.5 * o.min_branch_diameter_mm;
  const int64_t min_branch_voxels = std::max<int64_t>(2, std::llround(kPi * min_radius * min_radius / (voxel_face * voxel_face)));
  auto push = [&](int64_t v, int32_t w, int32_t b) {
    order_of[static_cast<std::size_t>(v)] = static_cast<int32_t>(gr.voxels.size());
    gr.voxels.push_back(v);
    gr.wave.push_back(w);
    gr.branch.push_back(b);
  };
  gr.branches.push_back({});
  if (root_history) gr.branches[0].sizes = *root_history;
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
      for_each_neighbour_26(g.size, gr.voxels[fb + i], [&](int64_t w) {
        const int32_t j = order_of[static_cast<std::size_t>(w)];
        if (j >= static_cast<int32_t>(fb) && j < static_cast<int32_t>(fe))
          sets.unite(static_cast<int32_t>(i), j - static_cast<int32_t>(fb));
      });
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

}  // namespace ve::airway_internal
