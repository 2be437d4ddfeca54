#include "segment/window_inversion.h"

#include <algorithm>
#include <cmath>
#include <vector>

namespace ve {

namespace {

constexpr int kBins = 256;
// A peak is the fullest bin within this many bins either side (the air's noise spreads it over about 10 of 256).
constexpr int kPeakHalfWidth = 8;

int bin_of(double v, double lo, double hi) {
  return std::clamp(static_cast<int>(std::floor((v - lo) / (hi - lo) * (kBins - 1) + 0.5)), 0, kBins - 1);
}

double value_of(int bin, double lo, double hi) { return lo + (hi - lo) * bin / (kBins - 1); }

// The fullest bin in [b0, b1], or -1 when it holds less than kMinPeakShare of the voxels.
int peak(const std::vector<int64_t>& h, int b0, int b1, int64_t n) {
  int best = -1;
  for (int b = std::max(0, b0); b <= std::min(kBins - 1, b1); ++b)
    if (best < 0 || h[static_cast<std::size_t>(b)] > h[static_cast<std::size_t>(best)]) best = b;
  return best >= 0 && static_cast<double>(h[static_cast<std::size_t>(best)]) >= kMinPeakShare * static_cast<double>(n) ? best : -1;
}

}  // namespace

std::optional<WindowInversion> window_as_hounsfield(const Volume& windowed, double lo, double hi) {
  const int64_t n = windowed.grid().voxel_count();
  if (n <= 0 || !(hi > lo)) return std::nullopt;
  std::vector<int64_t> h(kBins, 0);
  int64_t at_floor = 0;
  visit_scalars(windowed, [&](const auto* d) {
    for (int64_t i = 0; i < n; ++i) {
      const double v = static_cast<double>(d[i]);
      ++h[static_cast<std::size_t>(bin_of(v, lo, hi))];
      at_floor += v == lo;
    }
  });
  // A window that cut the air off leaves a spike at its floor with little just above it; a scanner's own clamp at
  // -1024 HU only trims the air's lower tail, whose bulk lies just above.
  int64_t above_floor = 0;
  for (int b = 1; b <= kPeakHalfWidth; ++b) above_floor += h[static_cast<std::size_t>(b)];
  if (static_cast<double>(at_floor) >= kClampedFloorShare * static_cast<double>(n) && 4 * above_floor < at_floor)
    return std::nullopt;
  // The air: the lowest peak, where a tight field of view holds more lung than air.
  int air = -1;
  for (int b = 0; b <= (kBins - 1) / 3 && air < 0; ++b) {
    const int p = peak(h, b - kPeakHalfWidth, b + kPeakHalfWidth, n);
    if (p == b) air = b;
  }
  if (air < 0) return std::nullopt;
  const int tissue = peak(h, air + (kBins - 1) / 3, kBins - 2, n);
  if (tissue < 0) return std::nullopt;
  WindowInversion out;
  // The air's value: the mean over its peak (its noise spread, less a tail the scanner may have clamped).
  double sum = 0, count = 0;
  for (int b = std::max(0, air - kPeakHalfWidth); b <= air + kPeakHalfWidth; ++b)
    sum += static_cast<double>(h[static_cast<std::size_t>(b)]) * value_of(b, lo, hi), count += static_cast<double>(h[static_cast<std::size_t>(b)]);
  out.air_value = sum / count;
  out.tissue_value = value_of(tissue, lo, hi);
  const double scale = (kBodyTissueHounsfield - kAirHounsfield) / (out.tissue_value - out.air_value);
  out.hounsfield = Volume(windowed.grid(), ScalarType::Int16);
  int16_t* hu = out.hounsfield.data<int16_t>();
  visit_scalars(windowed, [&](const auto* d) {
    for (int64_t i = 0; i < n; ++i) {
      const double v = kAirHounsfield + (static_cast<double>(d[i]) - out.air_value) * scale;
      hu[i] = static_cast<int16_t>(std::lround(std::clamp(v, -1024.0, 3071.0)));
    }
  });
  return out;
}

}  // namespace ve
