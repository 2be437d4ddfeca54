#include "segment/watershed.h"

#include <algorithm>
#include <deque>
#include <numeric>

#include "core/huge_pages.h"
#include "core/error.h"
#include "core/interrupt.h"

namespace ve {

Neighbourhood::Neighbourhood(const std::array<int64_t, 3>& size, int connectivity)
    : nx_(size[0]), ny_(size[1]), nz_(size[2]), nxy_(size[0] * size[1]),
      inv_nx_(1.0 / static_cast<double>(size[0])), inv_nxy_(1.0 / static_cast<double>(size[0] * size[1])) {
  if (connectivity != 6 && connectivity != 26)
    throw UsageError("connectivity must be 6 or 26, not " + std::to_string(connectivity));
  for (int c = -1; c <= 1; ++c)
    for (int b = -1; b <= 1; ++b)
      for (int a = -1; a <= 1; ++a) {
        const int manhattan = std::abs(a) + std::abs(b) + std::abs(c);
        if (manhattan == 0 || (connectivity == 6 && manhattan != 1)) continue;
        steps_.push_back({a, b, c});
        offsets_.push_back(a + b * nx_ + c * nxy_);
      }
}

HierarchicalQueue::HierarchicalQueue(std::size_t voxels)
    : next_(huge_vector<uint32_t>(voxels, kFresh)), head_(65536, kNone), tail_(65536, kNone) {
  if (voxels >= kFresh) throw InputError("", "volume too large for the watershed (more than 4294967292 voxels)");
}

void HierarchicalQueue::reset_scratch() { std::fill(next_.begin(), next_.end(), kFresh); }

void HierarchicalQueue::push(uint32_t v, uint16_t level) {
  const uint32_t l = std::max<uint32_t>(level, current_);
  next_[v] = kNone;
  if (tail_[l] == kNone)
    head_[l] = v;
  else
    next_[tail_[l]] = v;
  tail_[l] = v;
}

bool HierarchicalQueue::pop(uint32_t& v, uint16_t& level) {
  while (current_ < 65536 && head_[current_] == kNone) ++current_;
  if (current_ >= 65536) return false;
  v = head_[current_];
  head_[current_] = next_[v];
  if (head_[current_] == kNone) tail_[current_] = kNone;
  next_[v] = kPopped;
  level = static_cast<uint16_t>(current_);
  return true;
}

void watershed_from_markers(const std::vector<uint16_t>& gradient, const Grid& grid, std::vector<uint16_t>& labels,
                            int connectivity) {
  watershed_from_markers(std::vector<uint16_t>(gradient), grid, labels, connectivity);
}

namespace {

// Meyer's hierarchical queue for the flood from markers: one FIFO per level, served lowest first, a push below the
// level being served going to that level, exactly as HierarchicalQueue. Each FIFO is a list of small chunks of voxel
// indices instead of links through a per-voxel array, so a pop reads the next index from memory it has just read,
// a push appends where the last one of that level went, and the voxels to be served next are known ahead: their
// cells can be fetched while the current one is served. Chunks come from one pool (a deque: it grows without
// moving) and are recycled as levels drain. A level holding anything keeps at most one partly used chunk, so the
// chunk size follows the volume: at most a byte a voxel is lost to them, with all 65536 levels in use.
class ChunkedLevelQueue {
 public:
  explicit ChunkedLevelQueue(std::size_t voxels)
      : chunk_(static_cast<uint32_t>(std::clamp<std::size_t>(voxels / (65536 * 4), 4, 256))) {}

  void push(uint32_t v, uint32_t level) {
    Level& q = levels_[std::max(level, current_)];
    if (q.tail == kNone || q.write == chunk_) {
      const uint32_t c = new_chunk();
      if (q.tail == kNone) {
        q.head = c;
        q.read = 0;
      } else {
        next_[q.tail] = c;
      }
      q.tail = c;
      q.write = 0;
    }
    at(q.tail, q.write++) = v;
  }

  // The next voxel, or false when every level is empty.
  bool pop(uint32_t& v) {
    while (current_ < levels_.size() && levels_[current_].head == kNone) ++current_;
    if (current_ >= levels_.size()) return false;
    Level& q = levels_[current_];
    v = at(q.head, q.read++);
    if (q.head == q.tail && q.read == q.write) {
      free_.push_back(q.head);
      q = Level{};
    } else if (q.read == chunk_) {
      const uint32_t c = q.head;
      q.head = next_[c];
      q.read = 0;
      free_.push_back(c);
    }
    return true;
  }

  uint32_t current() const { return current_; }

  // The voxel `ahead` places after the next one at the current level, when it is in the same chunk (else kNone).
  uint32_t peek(uint32_t ahead) const {
    if (current_ >= levels_.size()) return kNone;
    const Level& q = levels_[current_];
    if (q.head == kNone) return kNone;
    const uint32_t i = q.read + ahead;
    return i < (q.head == q.tail ? q.write : chunk_) ? pool_[static_cast<std::size_t>(q.head) * chunk_ + i] : kNone;
  }

 private:
  static constexpr uint32_t kNone = 0xFFFFFFFFu;
  struct Level {
    uint32_t head = kNone, tail = kNone;  // chunks
    uint32_t read = 0, write = 0;         // in the head and tail chunks
  };

  uint32_t& at(uint32_t c, uint32_t i) { return pool_[static_cast<std::size_t>(c) * chunk_ + i]; }
  uint32_t new_chunk() {
    if (!free_.empty()) {
      const uint32_t c = free_.back();
      free_.pop_back();
      next_[c] = kNone;
      return c;
    }
    pool_.resize(pool_.size() + chunk_);
    next_.push_back(kNone);
    return static_cast<uint32_t>(next_.size() - 1);
  }

  uint32_t chunk_;
  std::vector<Level> levels_ = std::vector<Level>(65536);
  std::deque<uint32_t> pool_;
  std::vector<uint32_t> next_;  // per chunk
  std::vector<uint32_t> free_;
  uint32_t current_ = 0;
};

}  // namespace

void watershed_from_markers(std::vector<uint16_t>&& gradient, const Grid& grid, std::vector<uint16_t>& labels,
                            int connectivity) {
  const std::size_t n = static_cast<std::size_t>(grid.voxel_count());
  if (gradient.size() != n || labels.size() != n) throw std::logic_error("watershed_from_markers: size mismatch");
  if (n >= HierarchicalQueue::kFresh)
    throw InputError("", "volume too large for the watershed (more than 4294967292 voxels)");
  const Neighbourhood nb(grid.size, connectivity);
  // A voxel's label and gradient in one word: testing and claiming a neighbour touches one cache line, not two.
  // The flood's order follows the gradient's levels, not the memory, so on a scan far larger than the cache nearly
  // every touch is a miss. The inputs go once packed (10 bytes a voxel while packing); then 4 bytes a voxel and the
  // queue, which holds each voxel once, 4 bytes, while it waits.
  std::vector<uint32_t> cell = huge_vector<uint32_t>(n);
  for (std::size_t v = 0; v < n; ++v) cell[v] = static_cast<uint32_t>(labels[v]) << 16 | gradient[v];
  std::vector<uint16_t>().swap(gradient);
  std::vector<uint16_t>().swap(labels);
  ChunkedLevelQueue q(n);
  // Imposing the markers as the only minima (level 0) makes the flood compute, for every voxel, the lowest pass
  // height over all paths from any marker, whatever the gradient under the markers themselves.
  for (std::size_t v = 0; v < n; ++v)
    if (cell[v] > 0xFFFFu) q.push(static_cast<uint32_t>(v), 0);
  const auto nx = static_cast<uint32_t>(grid.size[0]), nxy = static_cast<uint32_t>(grid.size[0] * grid.size[1]);
  const auto total = static_cast<uint32_t>(n);
  // How far ahead the cells of the voxels to be served are fetched: enough to cover a miss's latency.
  constexpr uint32_t kAhead = 8;
  std::size_t served = 0;
  uint32_t v;
  while (q.pop(v)) {
    if ((++served & 0xFFFFF) == 0) check_interrupted();
    if (const uint32_t u = q.peek(kAhead); u != 0xFFFFFFFFu) {
      const uint32_t* c = cell.data() + u;
      __builtin_prefetch(c);
      if (u >= nx) __builtin_prefetch(c - nx);
      if (u + nx < total) __builtin_prefetch(c + nx);
      if (u >= nxy) __builtin_prefetch(c - nxy);
      if (u + nxy < total) __builtin_prefetch(c + nxy);
    }
    const uint32_t a = cell[v] & 0xFFFF0000u;
    const uint32_t cur = q.current();
    nb.for_each(v, [&](int64_t w) {
      uint32_t& c = cell[static_cast<std::size_t>(w)];
      if (c <= 0xFFFFu) {  // unlabelled: c is its gradient
        c |= a;
        q.push(static_cast<uint32_t>(w), std::max(c & 0xFFFFu, cur));
      }
    });
  }
  labels = huge_vector<uint16_t>(n);
  for (std::size_t i = 0; i < n; ++i) labels[i] = static_cast<uint16_t>(cell[i] >> 16);
}

namespace {

struct UnionFind {
  std::vector<uint32_t> parent;
  explicit UnionFind(std::size_t n) : parent(n) { std::iota(parent.begin(), parent.end(), 0u); }
  uint32_t find(uint32_t x) {
    while (parent[x] != x) {
      parent[x] = parent[parent[x]];
      x = parent[x];
    }
    return x;
  }
};

}  // namespace

PlainWatershed watershed(const std::vector<uint16_t>& gradient, const Grid& grid, uint32_t merge_level,
                         int connectivity) {
  const std::size_t n = static_cast<std::size_t>(grid.voxel_count());
  if (gradient.size() != n) throw std::logic_error("watershed: size mismatch");
  const Neighbourhood nb(grid.size, connectivity);
  HierarchicalQueue q(n);
  PlainWatershed out;
  std::vector<uint32_t>& labels = out.labels;
  labels.assign(n, 0);
  constexpr uint32_t kNotMinimum = 0xFFFFFFFFu;

  // Regional minima, plateaus included: a voxel with a lower neighbour is no minimum, and neither is any voxel
  // joined to it by a path of equal height. The queue's next array is free until the flood and serves as stack.
  {
    std::vector<uint32_t>& stack = q.scratch();
    std::size_t sp = 0;
    for (std::size_t v = 0; v < n; ++v) {
      const uint16_t g = gradient[v];
      bool lower = false;
      nb.for_each(static_cast<int64_t>(v), [&](int64_t w) { lower = lower || gradient[w] < g; });
      if (lower) {
        labels[v] = kNotMinimum;
        stack[sp++] = static_cast<uint32_t>(v);
      }
    }
    while (sp > 0) {
      const uint32_t v = stack[--sp];
      nb.for_each(v, [&](int64_t w) {
        if (labels[w] != kNotMinimum && gradient[w] == gradient[v]) {
          labels[w] = kNotMinimum;
          stack[sp++] = static_cast<uint32_t>(w);
        }
      });
    }
    check_interrupted();
    // Each remaining plateau is one minimum: one basin id each (ids start at 1).
    uint32_t id = 0;
    for (std::size_t s = 0; s < n; ++s) {
      if (labels[s] != 0) continue;
      ++id;
      labels[s] = id;
      stack[sp++] = static_cast<uint32_t>(s);
      while (sp > 0) {
        const uint32_t v = stack[--sp];
        nb.for_each(v, [&](int64_t w) {
          if (labels[w] == 0 && gradient[w] == gradient[v]) {
            labels[w] = id;
            stack[sp++] = static_cast<uint32_t>(w);
          }
        });
      }
    }
    out.minima = id;
    q.reset_scratch();
  }

  // A lake's minimum is that of its oldest basin, which is the root it keeps: one table serves both.
  std::vector<uint16_t> lake_min(out.minima + 1, 0);
  for (std::size_t v = 0; v < n; ++v) {
    if (labels[v] == kNotMinimum) {
      labels[v] = 0;
    } else {
      lake_min[labels[v]] = gradient[v];
      q.push(static_cast<uint32_t>(v), gradient[v]);
    }
  }

  // Two partitions of the basins: `component` always joins basins that meet (the flooded lakes, whose oldest
  // minimum gives the depth of a younger one at their pass), `segment` only when the younger was shallower than
  // the level. Passes are met in rising order because an edge is examined when its later voxel is served.
  UnionFind component(out.minima + 1), segment(out.minima + 1);
  uint32_t v;
  uint16_t cur;
  std::size_t served = 0;
  while (q.pop(v, cur)) {
    if ((++served & 0xFFFFF) == 0) check_interrupted();
    const uint32_t a = labels[v];
    nb.for_each(v, [&](int64_t w) {
      const uint32_t b = labels[w];
      if (b == 0) {
        labels[w] = a;
        q.push(static_cast<uint32_t>(w), std::max(gradient[w], cur));
        return;
      }
      if (b == a || !q.popped(static_cast<uint32_t>(w))) return;
      const uint32_t sa = segment.find(a), sb = segment.find(b);
      if (sa == sb) return;
      const uint32_t ca = component.find(a), cb = component.find(b);
      if (ca == cb) return;
      // The elder rule: the lake whose minimum is higher (the younger; ties by id) ends at this pass.
      const bool a_younger = lake_min[ca] > lake_min[cb] || (lake_min[ca] == lake_min[cb] && ca > cb);
      const uint32_t young = a_younger ? ca : cb, old = a_younger ? cb : ca;
      const uint32_t depth = static_cast<uint32_t>(cur) - lake_min[young];
      component.parent[young] = old;
      if (depth < merge_level) segment.parent[a_younger ? sa : sb] = a_younger ? sb : sa;
    });
  }

  // Number the merged basins by size, largest first.
  lake_min = {};
  component.parent = {};
  std::vector<uint32_t> size(out.minima + 1, 0);
  for (std::size_t i = 0; i < n; ++i)
    if (labels[i] != 0) ++size[segment.find(labels[i])];
  std::vector<uint32_t> roots;
  for (uint32_t b = 1; b <= out.minima; ++b)
    if (size[b] > 0) roots.push_back(b);
  std::stable_sort(roots.begin(), roots.end(), [&](uint32_t x, uint32_t y) { return size[x] > size[y]; });
  std::vector<uint32_t> final_id(out.minima + 1, 0);
  for (std::size_t r = 0; r < roots.size(); ++r) final_id[roots[r]] = static_cast<uint32_t>(r + 1);
  for (std::size_t i = 0; i < n; ++i)
    if (labels[i] != 0) labels[i] = final_id[segment.find(labels[i])];
  out.basins = static_cast<uint32_t>(roots.size());
  return out;
}

}  // namespace ve
