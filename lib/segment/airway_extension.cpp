#include "segment/airway_extension.h"

#include <algorithm>
#include <deque>

#include "segment/axial_slices.h"
#include "segment/trachea_finder.h"

namespace ve::airway_internal {

namespace {

// The marks of `lumen` while the ends are grown. A voxel beside the tree (the rim) is closed to a continued growth:
// the rim is partial-volumed lumen the stricter global threshold left, and a growth at a higher threshold would
// creep back up along it as a sheath round the whole tree, a front of constant size the leak test cannot see.
// grow_tree's leak test reads a branch's last ten waves.
constexpr std::size_t kReferenceWaves = 10;

enum Mark : uint8_t { kFree = 0, kTree = 1, kRim = 2, kSeed = 3 };

// A branch end to continue from: its last front, the front sizes of its branch, and the first threshold to try.
struct End {
  std::vector<int64_t> front;
  std::vector<int64_t> history;
  std::size_t first_threshold = 0;
};

bool on_border(const Grid& g, int64_t v) {
  const int64_t nx = g.size[0], ny = g.size[1], nz = g.size[2];
  const int64_t x = v % nx, y = (v / nx) % ny, z = v / (nx * ny);
  return x == 0 || y == 0 || z == 0 || x == nx - 1 || y == ny - 1 || z == nz - 1;
}

void close_rim_around(const Grid& g, const std::vector<int64_t>& voxels, std::vector<uint8_t>& lumen) {
  for (int64_t v : voxels)
    for_each_neighbour_26(g.size, v, [&](int64_t w) {
      if (lumen[static_cast<std::size_t>(w)] == kFree) lumen[static_cast<std::size_t>(w)] = kRim;
    });
}

// The leak test's reference for a growth continued from an end: its branch's median front, not its last fronts,
// which taper off to a voxel or two where the lumen rose above the threshold that grew them.
std::vector<int64_t> width_history(std::vector<int64_t> sizes) {
  if (sizes.empty()) return sizes;
  std::nth_element(sizes.begin(), sizes.begin() + static_cast<std::ptrdiff_t>(sizes.size() / 2), sizes.end());
  return std::vector<int64_t>(kReferenceWaves, sizes[sizes.size() / 2]);
}

// The ends of a growth: the pieces of a wave's front (26-connected) of which no voxel has a successor in the next
// wave, whether its branch ends there or only one of its pieces does (a side bronchus the global threshold entered
// and lost while its sibling went on, a front's piece split off too small to count as a branch of its own). A
// piece of the root's first wave is the seed, no end. Each comes with the front sizes of its branch.
std::vector<End> ends_of(const Grid& g, const Growth& gr, std::size_t first_threshold, std::vector<int32_t>& order_of) {
  const std::size_t n = gr.voxels.size();
  for (std::size_t i = 0; i < n; ++i) order_of[static_cast<std::size_t>(gr.voxels[i])] = static_cast<int32_t>(i);
  std::vector<uint8_t> has_successor(n, 0);
  for (std::size_t i = 0; i < n; ++i) {
    if (gr.branch[i] < 0) continue;
    for_each_neighbour_6(g.size, gr.voxels[i], [&](int64_t w) {
      const int32_t j = order_of[static_cast<std::size_t>(w)];
      if (j >= 0 && gr.branch[static_cast<std::size_t>(j)] >= 0 && gr.wave[static_cast<std::size_t>(j)] == gr.wave[i] + 1) has_successor[i] = 1;
    });
  }
  std::vector<End> out;
  DisjointSets sets;
  for (std::size_t fb = 0; fb < n;) {
    std::size_t fe = fb;
    while (fe < n && gr.wave[fe] == gr.wave[fb]) ++fe;
    const std::size_t m = fe - fb;
    sets.reset(m);
    for (std::size_t i = fb; i < fe; ++i) {
      if (gr.branch[i] < 0) continue;
      for_each_neighbour_26(g.size, gr.voxels[i], [&](int64_t w) {
        const int32_t j = order_of[static_cast<std::size_t>(w)];
        if (j >= static_cast<int32_t>(fb) && j < static_cast<int32_t>(fe) && gr.branch[static_cast<std::size_t>(j)] >= 0)
          sets.unite(static_cast<int32_t>(i - fb), j - static_cast<int32_t>(fb));
      });
    }
    // A piece that still grows, or that reaches the grid's border (the lumen leaves the scan there), is no end.
    std::vector<uint8_t> alive(m, 0);
    for (std::size_t i = fb; i < fe; ++i)
      if (gr.branch[i] >= 0 && (has_successor[i] || on_border(g, gr.voxels[i])))
        alive[static_cast<std::size_t>(sets.find(static_cast<int32_t>(i - fb)))] = 1;
    std::vector<int32_t> end_of(m, -1);
    for (std::size_t i = fb; i < fe && gr.wave[fb] > 0; ++i) {
      if (gr.branch[i] < 0) continue;
      const auto r = static_cast<std::size_t>(sets.find(static_cast<int32_t>(i - fb)));
      if (alive[r]) continue;
      if (end_of[r] < 0) {
        end_of[r] = static_cast<int32_t>(out.size());
        End e;
        e.history = width_history(gr.branches[static_cast<std::size_t>(gr.branch[i])].sizes);
        e.first_threshold = first_threshold;
        out.push_back(std::move(e));
      }
      out[static_cast<std::size_t>(end_of[r])].front.push_back(gr.voxels[i]);
    }
    fb = fe;
  }
  for (std::size_t i = 0; i < n; ++i) order_of[static_cast<std::size_t>(gr.voxels[i])] = -1;
  return out;
}

}  // namespace

ExtensionResult extend_branch_ends(const Volume& ct, const Growth& trunk, const std::vector<double>& thresholds,
                                   bool hounsfield, const AirwayOptions& o, std::vector<uint8_t>& lumen,
                                   std::vector<int32_t>& order_of) {
  const Grid& g = ct.grid();
  ExtensionResult result;
  std::vector<int64_t> tree;
  for (std::size_t i = 0; i < trunk.voxels.size(); ++i)
    if (trunk.branch[i] >= 0) tree.push_back(trunk.voxels[i]);
  close_rim_around(g, tree, lumen);
  const int64_t tree_cap = std::max<int64_t>(kMinExtensionVoxels, std::llround(kMaxExtensionShare * static_cast<double>(trunk.kept)));
  const double voxel_mm = std::cbrt(g.spacing[0] * g.spacing[1] * g.spacing[2]);
  // A growth from an end holds at most its branch's cross-section times kMaxSubtreeReachMm: past that it has left
  // the airway through a leak whose front never widened enough for the leak test.
  auto cap_of = [&](const End& e) {
    const double front = e.history.empty() ? 0.0 : static_cast<double>(e.history.front());
    return std::clamp<int64_t>(std::llround(front * kMaxSubtreeReachMm / voxel_mm), kMinExtensionVoxels, tree_cap);
  };
  std::deque<End> ends;
  for (End& e : ends_of(g, trunk, 0, order_of)) ends.push_back(std::move(e));
  visit_scalars(ct, [&](const auto* data) {
    while (!ends.empty()) {
      End end = std::move(ends.front());
      ends.pop_front();
      ++result.ends_tried;
      // Open the end: its front is the seed, and the rim right round it is free, so the growth can leave forwards.
      std::vector<int64_t> opened;
      for (int64_t v : end.front) lumen[static_cast<std::size_t>(v)] = kSeed;
      for (int64_t v : end.front)
        for_each_neighbour_26(g.size, v, [&](int64_t w) {
          if (lumen[static_cast<std::size_t>(w)] == kRim) lumen[static_cast<std::size_t>(w)] = kFree, opened.push_back(w);
        });
      std::optional<Growth> best;
      std::size_t best_threshold = 0;
      for (std::size_t k = end.first_threshold; k < thresholds.size(); ++k) {
        const AirTest air{thresholds[k], hounsfield};
        Growth gr = grow_tree(g, end.front, [&](int64_t v) {
          const uint8_t m = lumen[static_cast<std::size_t>(v)];
          return m == kSeed || (m == kFree && air(static_cast<double>(data[v])));
        }, o, true, order_of, cap_of(end), &end.history);
        ++result.growths;
        if (gr.leaks > 0 || gr.exploded) break;
        best = std::move(gr);
        best_threshold = k;
      }
      for (int64_t v : end.front) lumen[static_cast<std::size_t>(v)] = kTree;
      for (int64_t w : opened) lumen[static_cast<std::size_t>(w)] = kRim;
      if (!best || best->kept <= static_cast<int64_t>(end.front.size())) continue;
      std::vector<int64_t> grown;
      for (std::size_t i = 0; i < best->voxels.size(); ++i) {
        const int64_t v = best->voxels[i];
        if (best->branch[i] >= 0 && lumen[static_cast<std::size_t>(v)] != kTree) lumen[static_cast<std::size_t>(v)] = kTree, grown.push_back(v);
      }
      close_rim_around(g, grown, lumen);
      result.added_voxels += static_cast<int64_t>(grown.size());
      ++result.ends_extended;
      // Its own ends go on at the next threshold up: the growth there leaked somewhere, not necessarily in them.
      if (best_threshold + 1 < thresholds.size())
        for (End& e : ends_of(g, *best, best_threshold + 1, order_of)) ends.push_back(std::move(e));
    }
  });
  for (uint8_t& m : lumen) m = m == kTree ? 1 : 0;
  return result;
}

}  // namespace ve::airway_internal
