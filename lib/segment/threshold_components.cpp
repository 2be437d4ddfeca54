#include "segment/threshold_components.h"

#include <algorithm>
#include <string>

#include "core/error.h"
#include "core/interrupt.h"

namespace ve {

namespace {

// Union-find over run indices. A set's root is always its smallest run index, so the root is the component's
// first run in scan order and components come out numbered in the order a scan meets them.
uint32_t find_root(std::vector<uint32_t>& parent, uint32_t r) {
  while (parent[r] != r) {
    parent[r] = parent[parent[r]];  // path halving
    r = parent[r];
  }
  return r;
}

void join(std::vector<uint32_t>& parent, uint32_t a, uint32_t b) {
  a = find_root(parent, a);
  b = find_root(parent, b);
  if (a == b) return;
  if (a < b)
    parent[b] = a;
  else
    parent[a] = b;
}

template <class T>
ThresholdComponents label_runs(const T* p, const std::array<int64_t, 3>& size, double threshold, int connectivity) {
  ThresholdComponents out;
  std::vector<ThresholdComponents::Run>& runs = out.runs;
  std::vector<uint32_t> parent;
  const int64_t nx = size[0], ny = size[1], nz = size[2], nxy = nx * ny;
  // Run index ranges per row of the previous and the current slice: row j's runs are [slice[j], slice[j + 1]).
  std::vector<uint32_t> previous_slice(static_cast<std::size_t>(ny) + 1, 0), this_slice(previous_slice.size(), 0);
  // 26-neighbours also touch across a corner: runs one voxel apart along x count as overlapping.
  const int64_t reach = connectivity == 26 ? 1 : 0;

  // Joins the run just made, [a, b), with the runs of an earlier row (held in [cursor, hi) of `runs`) whose voxels
  // touch it once moved by `offset` (that row's distance in linear index). `cursor` only moves forward: the
  // runs of a row come in increasing order, and so do those of the row being labelled.
  auto join_row = [&](uint32_t self, int64_t a, int64_t b, int64_t offset, uint32_t& cursor, uint32_t hi) {
    while (cursor < hi && static_cast<int64_t>(runs[cursor].end) + offset + reach <= a) ++cursor;
    for (uint32_t q = cursor; q < hi && static_cast<int64_t>(runs[q].begin) + offset < b + reach; ++q)
      join(parent, self, q);
  };

  for (int64_t k = 0; k < nz; ++k) {
    check_interrupted();
    for (int64_t j = 0; j < ny; ++j) {
      this_slice[static_cast<std::size_t>(j)] = static_cast<uint32_t>(runs.size());
      // Neighbour rows, as run ranges and cursors: (j-1, k) and (j, k-1); with 26 also (j-1, k-1), (j+1, k-1).
      struct Row {
        uint32_t cursor, hi;
        int64_t offset;
      };
      Row rows[4];
      int nrows = 0;
      if (j > 0)
        rows[nrows++] = {this_slice[static_cast<std::size_t>(j - 1)], this_slice[static_cast<std::size_t>(j)], nx};
      if (k > 0) {
        for (int64_t dj = -reach; dj <= reach; ++dj) {
          const int64_t jj = j + dj;
          if (jj < 0 || jj >= ny) continue;
          rows[nrows++] = {previous_slice[static_cast<std::size_t>(jj)], previous_slice[static_cast<std::size_t>(jj) + 1],
                           nxy - dj * nx};
        }
      }
      const int64_t row_base = j * nx + k * nxy;
      const T* row = p + row_base;
      for (int64_t i = 0; i < nx;) {
        if (!(static_cast<double>(row[i]) >= threshold)) {
          ++i;
          continue;
        }
        int64_t e = i + 1;
        while (e < nx && static_cast<double>(row[e]) >= threshold) ++e;
        const auto self = static_cast<uint32_t>(runs.size());
        const int64_t a = row_base + i, b = row_base + e;
        runs.push_back({static_cast<uint32_t>(a), static_cast<uint32_t>(b), 0});
        parent.push_back(self);
        for (int r = 0; r < nrows; ++r) join_row(self, a, b, rows[r].offset, rows[r].cursor, rows[r].hi);
        i = e;
      }
    }
    this_slice[static_cast<std::size_t>(ny)] = static_cast<uint32_t>(runs.size());
    std::swap(previous_slice, this_slice);
  }

  // Roots precede the runs they hold, so one pass in order numbers components and sums their sizes.
  for (std::size_t r = 0; r < runs.size(); ++r) {
    const uint32_t root = find_root(parent, static_cast<uint32_t>(r));
    if (root == r) {
      runs[r].component = static_cast<uint32_t>(out.components.size());
      out.components.push_back({0, runs[r].begin});
    } else {
      runs[r].component = runs[root].component;
    }
    out.components[runs[r].component].size += runs[r].end - runs[r].begin;
  }
  return out;
}

}  // namespace

int64_t ThresholdComponents::component_of(int64_t v) const {
  auto it = std::upper_bound(runs.begin(), runs.end(), v,
                             [](int64_t x, const Run& r) { return x < static_cast<int64_t>(r.begin); });
  if (it == runs.begin()) return -1;
  --it;
  return v < static_cast<int64_t>(it->end) ? static_cast<int64_t>(it->component) : -1;
}

ThresholdComponents threshold_components(const Volume& volume, double threshold, int connectivity,
                                         const std::string& file) {
  if (connectivity != 6 && connectivity != 26)
    throw UsageError("connectivity must be 6 or 26, not " + std::to_string(connectivity));
  if (volume.grid().voxel_count() >= 0xFFFFFFF0LL) throw InputError(file, "volume too large (4G voxels or more)");
  return visit_scalars(volume, [&](const auto* p) {
    return label_runs(p, volume.grid().size, threshold, connectivity);
  });
}

}  // namespace ve
