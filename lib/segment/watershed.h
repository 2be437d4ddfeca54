// The watershed transform on a 16-bit gradient image (paper section 4): plain, from the regional minima with
// shallow basins merged, and from markers (Meyer's flooding, the paper's "watershed-from-markers" [5]).
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "core/volume.h"

namespace ve {

// Voxel adjacency shared by every flood of vesegment: 6 (faces) or 26 (faces, edges and corners).
class Neighbourhood {
 public:
  Neighbourhood(const std::array<int64_t, 3>& size, int connectivity);  // throws UsageError unless 6 or 26

  // Calls f(neighbour index) for every neighbour of voxel v inside the volume.
  template <class F>
  void for_each(int64_t v, F&& f) const {
    // Coordinates by multiplying with reciprocals (then corrected by one): a 64-bit division per axis would
    // cost more than the rest of a flood step.
    int64_t k = static_cast<int64_t>(static_cast<double>(v) * inv_nxy_);
    if (k * nxy_ > v) --k;
    else if ((k + 1) * nxy_ <= v) ++k;
    const int64_t rem = v - k * nxy_;
    int64_t j = static_cast<int64_t>(static_cast<double>(rem) * inv_nx_);
    if (j * nx_ > rem) --j;
    else if ((j + 1) * nx_ <= rem) ++j;
    const int64_t i = rem - j * nx_;
    if (i > 0 && j > 0 && k > 0 && i < nx_ - 1 && j < ny_ - 1 && k < nz_ - 1) {
      for (int64_t o : offsets_) f(v + o);
      return;
    }
    for (std::size_t n = 0; n < steps_.size(); ++n) {
      const auto& d = steps_[n];
      const int64_t a = i + d[0], b = j + d[1], c = k + d[2];
      if (a >= 0 && b >= 0 && c >= 0 && a < nx_ && b < ny_ && c < nz_) f(v + offsets_[n]);
    }
  }
  int connectivity() const { return static_cast<int>(offsets_.size()); }

 private:
  int64_t nx_, ny_, nz_, nxy_;
  double inv_nx_, inv_nxy_;
  std::vector<std::array<int, 3>> steps_;
  std::vector<int64_t> offsets_;
};

// Meyer's hierarchical queue: one FIFO per gradient level, linked through a next index per voxel, so the queue
// costs exactly 4 bytes a voxel whatever the order of arrival, and push and pop are O(1). Levels are served
// lowest first; within a level first in, first out, which splits plateaus by arrival (distance) rather than by
// scan order. A push below the level being served is served at that level (flooding never goes down).
class HierarchicalQueue {
 public:
  static constexpr uint32_t kNone = 0xFFFFFFFFu;    // end of a bucket's list
  static constexpr uint32_t kPopped = 0xFFFFFFFEu;  // has been served
  static constexpr uint32_t kFresh = 0xFFFFFFFDu;   // never queued

  explicit HierarchicalQueue(std::size_t voxels);
  void push(uint32_t v, uint16_t level);
  bool pop(uint32_t& v, uint16_t& level);  // false when empty
  bool popped(uint32_t v) const { return next_[v] == kPopped; }
  // The next array, free for scratch use (e.g. as a stack) before the first push.
  std::vector<uint32_t>& scratch() { return next_; }
  void reset_scratch();

 private:
  std::vector<uint32_t> next_;
  std::vector<uint32_t> head_, tail_;
  uint32_t current_ = 0;
};

// Flooding from markers. `labels` holds the markers (0 = unlabelled) and comes back with every voxel connected to
// a marker labelled. Markers are imposed as the only minima (pushed at level 0); an unlabelled voxel takes the
// label of the first neighbour served before it, at priority max(its gradient, the level being served): the
// minimax ("lowest pass") path cost from the markers, ties resolved first in, first out. No watershed lines.
// Working memory: label and gradient packed in one word (4 bytes a voxel) and the queue (4 bytes a voxel waiting in
// it, plus at most one byte a voxel of partly used chunks), 10 while the inputs are packed, plus a copy of the
// gradient unless it is handed over.
void watershed_from_markers(const std::vector<uint16_t>& gradient, const Grid& grid, std::vector<uint16_t>& labels,
                            int connectivity = 6);
void watershed_from_markers(std::vector<uint16_t>&& gradient, const Grid& grid, std::vector<uint16_t>& labels,
                            int connectivity = 6);

struct PlainWatershed {
  std::vector<uint32_t> labels;  // 1..basins, numbered by size, largest first
  uint32_t basins = 0;
  uint32_t minima = 0;  // regional minima (plateaus included) before merging
};

// Watershed from every regional minimum (a plateau with no lower neighbour is one minimum). Over-segmentation is
// controlled as ITK's Level does: while flooding, when two basins meet at a pass of height h, the younger one (its
// minimum is higher) is merged into the older if its depth h - min < `merge_level` (the elder rule, i.e. merging
// every basin whose dynamic is below the level). `merge_level` is in gradient levels; 0 merges nothing.
// Working memory: 4 bytes of labels and 4 of queue a voxel.
PlainWatershed watershed(const std::vector<uint16_t>& gradient, const Grid& grid, uint32_t merge_level,
                         int connectivity = 6);

}  // namespace ve
