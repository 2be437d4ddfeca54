// Part of the cell-based renderer (renderer.cpp includes it once; see render/README.md): a macro-cell's surface cells
// per surface: the trimmed box, the cell mask, the straddling sub-cells and EST's centre gradients, computed on first
// use and kept for the scene's lifetime.
#pragma once
#include <algorithm>
#include <cstring>

#include "render/tile_engine.h"

namespace ve::detail {
namespace {

// The cached entry, or one computed into `tmp` (words_per_cell words) when another thread is storing it.
template <class T, class L>
inline const CellEntry* Engine<T, L>::entry(SurfaceRuntime& s, std::size_t slot, const Int3& m, uint64_t* tmp,
                                            uint64_t* tmp_halves, float* tmp_gradients, const uint64_t*& bits,
                                            const uint64_t*& halves, const float*& gradients, CellEntry& local) {
  const std::size_t words = static_cast<std::size_t>(R.words_per_cell);
  const std::size_t cells_per_macro = static_cast<std::size_t>(n) * static_cast<std::size_t>(n) * static_cast<std::size_t>(n);
  if (s.state[slot].load(std::memory_order_acquire) == 2) {
    bits = &s.bits[slot * words];
    halves = s.subcells[slot].get();
    gradients = s.centre_gradients[slot].get();
    return &s.entries[slot];
  }
  std::fill(tmp, tmp + words, uint64_t{0});
  std::fill(tmp_halves, tmp_halves + cells_per_macro, uint64_t{0});
  compute_entry(s, m, local, tmp, tmp_halves, tmp_gradients);
  uint8_t expected = 0;
  if (s.state[slot].compare_exchange_strong(expected, 1, std::memory_order_acq_rel)) {
    s.entries[slot] = local;
    std::memcpy(&s.bits[slot * words], tmp, words * sizeof(uint64_t));
    if (!local.empty()) {
      s.subcells[slot].reset(new uint64_t[cells_per_macro]);
      std::memcpy(s.subcells[slot].get(), tmp_halves, cells_per_macro * sizeof(uint64_t));
      if (R.options.est) {
        s.centre_gradients[slot].reset(new float[3 * cells_per_macro]);
        std::memcpy(s.centre_gradients[slot].get(), tmp_gradients, 3 * cells_per_macro * sizeof(float));
      }
    }
    s.state[slot].store(2, std::memory_order_release);
  }
  bits = tmp;
  halves = tmp_halves;
  gradients = tmp_gradients;
  return &local;
}

template <class T, class L>
inline void Engine<T, L>::compute_entry(const SurfaceRuntime& s, const Int3& m, CellEntry& e, uint64_t* bits,
                                        uint64_t* halves, float* gradients) const {
  uint8_t lo[3] = {255, 255, 255}, hi[3] = {0, 0, 0};
  const int64_t i0 = int64_t(m[0]) * n, j0 = int64_t(m[1]) * n, k0 = int64_t(m[2]) * n;
  const int nx = std::min<int64_t>(n, cells[0] - i0), ny = std::min<int64_t>(n, cells[1] - j0),
            nz = std::min<int64_t>(n, cells[2] - k0);
  for (int z = 0; z < nz; ++z)
    for (int y = 0; y < ny; ++y)
      for (int x = 0; x < nx; ++x) {
        float c[8];
        sampler.corners(s.field(), i0 + x, j0 + y, k0 + z, c);
        if (!is_surface_cell(c, s.threshold)) continue;
        const int bit = x + n * (y + n * z);
        bits[bit >> 6] |= uint64_t{1} << (bit & 63);
        if (R.options.footprint && R.options.footprint_subcells > 1) halves[bit] = straddling_subcells(c, s.threshold);
        if (R.options.est) centre_gradient(c, gradients + 3 * bit);
        const uint8_t p[3] = {uint8_t(x), uint8_t(y), uint8_t(z)};
        for (int a = 0; a < 3; ++a) {
          lo[a] = std::min(lo[a], p[a]);
          hi[a] = std::max<uint8_t>(hi[a], uint8_t(p[a] + 1));
        }
      }
  for (int a = 0; a < 3; ++a) {
    e.lo[a] = lo[a];
    e.hi[a] = hi[a];
  }
  if (lo[0] == 255) e.lo[0] = 1, e.hi[0] = 0;
  e.one_piece = !R.options.est || ve::one_piece(bits, n);
}

}  // namespace
}  // namespace ve::detail
