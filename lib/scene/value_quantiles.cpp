#include "scene/value_quantiles.h"

#include <algorithm>
#include <cmath>

namespace ve {

std::vector<ValueQuantiles> label_value_quantiles(const Volume& ct, const std::vector<uint16_t>& labels,
                                                  uint32_t top_label) {
  const auto range = ct.value_range();
  const double lo = range.first, hi = range.second;  // not a structured binding: clang 14 cannot capture one
  constexpr int kBins = 4096;
  const double width = hi > lo ? (hi - lo) / kBins : 1.0;
  std::vector<std::vector<int64_t>> hist(top_label + 1, std::vector<int64_t>(kBins, 0));
  std::vector<ValueQuantiles> out(top_label + 1);
  visit_scalars(ct, [&](const auto* p) {
    for (std::size_t v = 0; v < labels.size(); ++v) {
      const uint32_t l = labels[v];
      if (l == 0 || l > top_label) continue;
      const int bin = std::clamp(static_cast<int>((static_cast<double>(p[v]) - lo) / width), 0, kBins - 1);
      ++hist[l][static_cast<std::size_t>(bin)];
      ++out[l].voxels;
    }
  });
  for (uint32_t l = 1; l <= top_label; ++l) {
    const int64_t n = out[l].voxels;
    auto at = [&](double q) {
      int64_t sum = 0;
      for (int b = 0; b < kBins; ++b)
        if ((sum += hist[l][static_cast<std::size_t>(b)]) >= static_cast<int64_t>(std::ceil(q * static_cast<double>(n))))
          return lo + (b + 0.5) * width;
      return hi;
    };
    if (n) out[l].median = at(0.5), out[l].p90 = at(0.9);
  }
  return out;
}

}  // namespace ve
