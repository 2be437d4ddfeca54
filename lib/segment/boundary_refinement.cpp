#include "segment/boundary_refinement.h"

#include <algorithm>
#include <cmath>
#include <queue>
#include <tuple>

#include "core/error.h"
#include "core/interrupt.h"

namespace ve {

RefineResult refine_boundaries(const Volume& scan, const std::vector<uint16_t>& labels, const RefineOptions& options) {
  const Grid& g = scan.grid();
  const std::size_t n = static_cast<std::size_t>(g.voxel_count());
  if (labels.size() != n) throw UsageError("refine_boundaries: the labels are not on the scan's grid");
  uint16_t max_label = 0;
  for (uint16_t l : labels) max_label = std::max(max_label, l);
  std::vector<double> threshold(static_cast<std::size_t>(max_label) + 1, std::nan(""));
  for (std::size_t l = 1; l < threshold.size() && l < options.thresholds.size(); ++l) threshold[l] = options.thresholds[l];
  auto refined = [&](uint16_t l) { return l > 0 && !std::isnan(threshold[l]); };

  // Each refined object's median, from its voxels' values (sorted copies, one object at a time is enough memory).
  std::vector<double> core_level(threshold.size(), std::nan(""));
  {
    std::vector<std::vector<float>> values(threshold.size());
    for (std::size_t v = 0; v < n; ++v)
      if (refined(labels[v])) values[labels[v]].push_back(static_cast<float>(scan.value(static_cast<int64_t>(v))));
    for (std::size_t l = 1; l < values.size(); ++l) {
      auto& x = values[l];
      if (x.empty() || std::isnan(threshold[l])) continue;
      std::nth_element(x.begin(), x.begin() + static_cast<std::ptrdiff_t>(x.size() / 2), x.end());
      core_level[l] = 0.5 * (threshold[l] + static_cast<double>(x[x.size() / 2]));
    }
  }

  RefineResult out;
  out.labels = labels;
  out.gained.assign(threshold.size(), 0);
  out.lost.assign(threshold.size(), 0);
  // The band: voxels within band_mm of any object (a chamfer-free distance in voxel steps along each axis is enough:
  // the band only bounds how far a boundary may travel).
  const double step = std::min({g.spacing[0], g.spacing[1], g.spacing[2]});
  const int layers = std::max(1, static_cast<int>(std::ceil(options.band_mm / step)));
  std::vector<uint8_t> band(n, 0);
  std::vector<int64_t> front, next;
  for (std::size_t v = 0; v < n; ++v)
    if (labels[v]) band[v] = 1, front.push_back(static_cast<int64_t>(v));
  auto for_neighbours = [&](int64_t v, auto&& f) { for_each_neighbour_26(g.size, v, f); };
  for (int layer = 0; layer < layers; ++layer) {
    next.clear();
    for (int64_t v : front)
      for_neighbours(v, [&](int64_t w) {
        if (!band[static_cast<std::size_t>(w)]) band[static_cast<std::size_t>(w)] = 1, next.push_back(w);
      });
    front.swap(next);
  }

  // Release every refined object's voxels but its core; then flood back from the cores, brightest first.
  std::vector<uint16_t> grown(n, 0);
  using Entry = std::tuple<float, int64_t, uint16_t>;  // value, -voxel (ties: lower index first), label
  std::priority_queue<Entry> queue;
  for (std::size_t v = 0; v < n; ++v) {
    const uint16_t l = labels[v];
    if (!l) continue;
    if (!refined(l)) {
      grown[v] = l;  // left as it is, and a wall for the others
      continue;
    }
    const double s = scan.value(static_cast<int64_t>(v));
    if (s >= core_level[l]) grown[v] = l;
  }
  for (std::size_t v = 0; v < n; ++v) {
    const uint16_t l = grown[v];
    if (!refined(l)) continue;
    for_neighbours(static_cast<int64_t>(v), [&](int64_t w) {
      if (!grown[static_cast<std::size_t>(w)] && band[static_cast<std::size_t>(w)])
        queue.emplace(static_cast<float>(scan.value(w)), -w, l);
    });
  }
  int64_t popped = 0;
  while (!queue.empty()) {
    if ((++popped & 0xfffff) == 0) check_interrupted();
    const auto [value, negative, popped_label] = queue.top();
    queue.pop();
    const int64_t v = -negative;
    const uint16_t l = popped_label;  // a structured binding cannot be captured by the lambda below under clang 14
    if (grown[static_cast<std::size_t>(v)] || static_cast<double>(value) < threshold[l]) continue;
    grown[static_cast<std::size_t>(v)] = l;
    for_neighbours(v, [&](int64_t w) {
      if (!grown[static_cast<std::size_t>(w)] && band[static_cast<std::size_t>(w)])
        queue.emplace(static_cast<float>(scan.value(w)), -w, l);
    });
  }
  for (std::size_t v = 0; v < n; ++v) {
    const uint16_t before = labels[v];
    uint16_t after = grown[v];
    if (!after && refined(before)) after = before;  // below every threshold: no one's surface moves by keeping it
    if (after != before) {
      if (after) ++out.gained[after];
      if (before) ++out.lost[before];
    }
    out.labels[v] = after;
  }
  return out;
}

}  // namespace ve
