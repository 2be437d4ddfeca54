#include "render/adaptive_samples.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>

namespace ve {

namespace {

// The neighbour directions each pair of pixels is looked at along once: right, down, and both diagonals.
constexpr std::array<std::array<int, 2>, 4> kDirections{{{1, 0}, {0, 1}, {1, 1}, {-1, 1}}};

// Another object, a depth step, or a hit beside a miss. Without a branch for the misses (depth infinite): a hit beside
// a miss differs by infinity, more than any finite level; two misses differ by NaN, which compares false.
inline bool differs(uint16_t id_a, uint16_t id_b, float a, float b, const AdaptiveSampleLevels& l) {
  return (id_a != id_b) | (std::abs(a - b) > l.depth_step_share * std::min(a, b) + l.depth_step_mm);
}

// The pairs of row `row` along kDirections[d], pixels x0 <= x < x1 with their neighbours: bit d of pair[i] where
// they differ and their colours differ by more than pair_colour_levels in a channel. Two loops the compiler
// vectorizes: the colours' differences a byte at a time, then the pixels'.
void row_pairs(const FrameImages& c, const AdaptiveSampleLevels& l, int row, std::size_t d, int x0, int x1,
               uint8_t* __restrict pair, uint8_t* __restrict colour_flags) {
  const std::size_t w = static_cast<std::size_t>(c.width);
  const std::size_t i0 = static_cast<std::size_t>(row) * w, j0 = static_cast<std::size_t>(row + kDirections[d][1]) * w;
  const std::ptrdiff_t dx = kDirections[d][0];
  const uint8_t* __restrict a = c.rgb.data() + 3 * i0;
  const uint8_t* __restrict b = c.rgb.data() + 3 * j0 + 3 * dx;
  for (std::size_t k = 3 * static_cast<std::size_t>(x0); k < 3 * static_cast<std::size_t>(x1); ++k)
    colour_flags[k] = std::abs(int(a[k]) - int(b[k])) > l.pair_colour_levels;
  const uint16_t* __restrict ids = c.ids.data();
  const float* __restrict depth = c.depth.data();
  for (int x = x0; x < x1; ++x) {
    const std::size_t i = i0 + static_cast<std::size_t>(x), j = static_cast<std::size_t>(static_cast<std::ptrdiff_t>(j0 + static_cast<std::size_t>(x)) + dx);
    const std::size_t k = 3 * static_cast<std::size_t>(x);
    const bool coloured = colour_flags[k] | colour_flags[k + 1] | colour_flags[k + 2];
    pair[i] = static_cast<uint8_t>(pair[i] | (differs(ids[i], ids[j], depth[i], depth[j], l) & coloured) << d);
  }
}

// Phase 1: bit d of pair[i] says pixel i differs from its neighbour along kDirections[d] (0 where that one lies
// outside the frame, or their colours are within pair_colour_levels).
void pair_differences(const FrameImages& c, const AdaptiveSampleLevels& l, std::vector<uint8_t>& pair,
                      std::vector<uint8_t>& colour_flags) {
  const int w = c.width, h = c.height;
  std::fill(pair.begin(), pair.end(), uint8_t{0});
  colour_flags.resize(3 * static_cast<std::size_t>(w));
  for (int y = 0; y < h; ++y) {
    row_pairs(c, l, y, 0, 0, w - 1, pair.data(), colour_flags.data());
    if (y + 1 == h) continue;
    row_pairs(c, l, y, 1, 0, w, pair.data(), colour_flags.data());
    row_pairs(c, l, y, 2, 0, w - 1, pair.data(), colour_flags.data());
    row_pairs(c, l, y, 3, 1, w, pair.data(), colour_flags.data());
  }
}

// Phase 2: a pixel needs the samples where it differs from a neighbour (either pixel of a differing pair); it is
// thin (1 in `thin`) where it differs from both of its neighbours along one direction, a frame edge reflecting the
// one inside (so that a line along the edge counts).
void mark_differences(int w, int h, const std::vector<uint8_t>& pair, std::vector<uint8_t>& need,
                      std::vector<uint8_t>& thin) {
  const uint8_t* __restrict p = pair.data();
  uint8_t* __restrict n = need.data();
  uint8_t* __restrict t = thin.data();
  const std::size_t sw = static_cast<std::size_t>(w);
  auto edge_pixel = [&](int x, int y) {
    const std::size_t i = static_cast<std::size_t>(y) * sw + static_cast<std::size_t>(x);
    bool any = false, is_thin = false;
    for (std::size_t d = 0; d < kDirections.size(); ++d) {
      const int xb = x - kDirections[d][0], yb = y - kDirections[d][1];
      const int xf = x + kDirections[d][0], yf = y + kDirections[d][1];
      const bool has_back = xb >= 0 && xb < w && yb >= 0, has_fwd = xf >= 0 && xf < w && yf < h;
      const bool fwd = has_fwd && ((p[i] >> d) & 1);
      const bool back = has_back && ((p[static_cast<std::size_t>(yb) * sw + static_cast<std::size_t>(xb)] >> d) & 1);
      any |= fwd || back;
      is_thin |= (has_fwd ? fwd : back) && (has_back ? back : fwd);
    }
    n[i] = any;
    t[i] = is_thin;
  };
  for (int y = 0; y < h; ++y) {
    if (y == 0 || y + 1 == h || w < 3) {
      for (int x = 0; x < w; ++x) edge_pixel(x, y);
      continue;
    }
    edge_pixel(0, y);
    const std::size_t row = static_cast<std::size_t>(y) * sw;
    for (std::size_t i = row + 1; i + 1 < row + sw; ++i) {
      // The pairs this pixel ends (left, above, above-left, above-right), in the bits of those it starts.
      const unsigned back = (p[i - 1] & 1u) | (p[i - sw] & 2u) | (p[i - sw - 1] & 4u) | (p[i - sw + 1] & 8u);
      const unsigned fwd = p[i] & 15u;
      n[i] = (back | fwd) != 0;
      t[i] = (back & fwd) != 0;
    }
    edge_pixel(w - 1, y);
  }
}

// Phase 3, the colour: its second difference across the pixel along a row, a column or a diagonal, the largest
// channel's. Inside the frame a pass over each row's bytes (the compiler vectorizes it); on its edges the pixel
// beyond is the one inside reflected.
void mark_colour(const FrameImages& c, int level, std::vector<uint8_t>& need, std::vector<uint8_t>& row_flags) {
  const int w = c.width, h = c.height;
  const std::size_t stride = 3 * static_cast<std::size_t>(w);
  const uint8_t* rgb = c.rgb.data();
  row_flags.resize(stride);
  uint8_t* __restrict flags = row_flags.data();
  for (int y = 1; y + 1 < h; ++y) {
    const uint8_t* __restrict up = rgb + static_cast<std::size_t>(y - 1) * stride;
    const uint8_t* __restrict mid = up + stride;
    const uint8_t* __restrict down = mid + stride;
    for (std::size_t k = 3; k + 3 < stride; ++k) {
      const int m2 = 2 * mid[k];
      const int row = std::abs(mid[k - 3] + mid[k + 3] - m2), column = std::abs(up[k] + down[k] - m2);
      const int diagonal = std::abs(up[k - 3] + down[k + 3] - m2), anti = std::abs(up[k + 3] + down[k - 3] - m2);
      flags[k] = std::max(std::max(row, column), std::max(diagonal, anti)) > level;
    }
    uint8_t* __restrict n = need.data() + static_cast<std::size_t>(y) * static_cast<std::size_t>(w);
    for (int x = 1; x + 1 < w; ++x) {
      const std::size_t k = 3 * static_cast<std::size_t>(x);
      n[x] = static_cast<uint8_t>(n[x] | flags[k] | flags[k + 1] | flags[k + 2]);
    }
  }
  auto reflect = [](int v, int n) { return v < 0 ? -v : v >= n ? 2 * (n - 1) - v : v; };
  auto edge_pixel = [&](int x, int y) {
    const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x);
    if (need[i]) return;
    for (const auto& o : kDirections) {
      const std::size_t a = static_cast<std::size_t>(reflect(y - o[1], h)) * static_cast<std::size_t>(w) + static_cast<std::size_t>(reflect(x - o[0], w));
      const std::size_t b = static_cast<std::size_t>(reflect(y + o[1], h)) * static_cast<std::size_t>(w) + static_cast<std::size_t>(reflect(x + o[0], w));
      for (std::size_t k = 0; k < 3; ++k) {
        const int curvature = int(rgb[3 * a + k]) + int(rgb[3 * b + k]) - 2 * int(rgb[3 * i + k]);
        if (std::abs(curvature) > level) {
          need[i] = 1;
          return;
        }
      }
    }
  };
  for (int x = 0; x < w; ++x) edge_pixel(x, 0), edge_pixel(x, h - 1);
  for (int y = 1; y + 1 < h; ++y) edge_pixel(0, y), edge_pixel(w - 1, y);
}

}  // namespace

std::vector<uint8_t> pixels_needing_samples(const FrameImages& centre, const AdaptiveSampleLevels& levels) {
  const int w = centre.width, h = centre.height;
  const std::size_t np = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
  std::vector<uint8_t> need(np, 0);
  if (np == 0) return need;
  // Kept across frames: page faults cost more than the criterion on these machines (../shared/NOTES.md).
  thread_local std::vector<uint8_t> pair, thin, row_flags;
  pair.resize(np);
  thin.resize(np);
  pair_differences(centre, levels, pair, row_flags);
  mark_differences(w, h, pair, need, thin);
  mark_colour(centre, levels.colour_levels, need, row_flags);
  // A structure one pixel wide in the centre rays may be thinner still, and reach on, between them, past where they
  // lose it: its samples are taken within thin_reach pixels of it.
  const int r = levels.thin_reach;
  for (std::size_t i = 0; i < np; ++i) {
    if (!thin[i]) continue;
    const int x = static_cast<int>(i % static_cast<std::size_t>(w)), y = static_cast<int>(i / static_cast<std::size_t>(w));
    for (int yy = std::max(0, y - r); yy <= std::min(h - 1, y + r); ++yy)
      std::fill(need.begin() + static_cast<std::ptrdiff_t>(yy) * w + std::max(0, x - r),
                need.begin() + static_cast<std::ptrdiff_t>(yy) * w + std::min(w - 1, x + r) + 1, uint8_t{1});
  }
  return need;
}

}  // namespace ve
