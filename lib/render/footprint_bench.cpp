// The footprint's kernel: the pixel rectangles of one surface cell's sub-cells (footprint.h), for whole cells,
// half-cells and quarter-cells, over a row of cells a few index units in front of an oblique camera, as the
// endoscopic views have them. Time per iteration is one cell; the renderer calls it once per surface cell of every
// macro-cell that gets a footprint.
#include <benchmark/benchmark.h>

#include <cmath>

#include "render/footprint.h"

namespace {

ve::Projection oblique_camera() {
  // Rotated 30 degrees about y and 20 about x, 1.5 mm voxels, 512x512 at a 70 degree field of view.
  const double a = 0.5236, b = 0.3491, s = 1.5;
  const double ca = std::cos(a), sa = std::sin(a), cb = std::cos(b), sb = std::sin(b);
  const double rot[9] = {ca, 0, sa, sa * sb, cb, -ca * sb, -sa * cb, sb, ca * cb};
  ve::Projection p{};
  for (int i = 0; i < 9; ++i) p.m[i] = rot[i] * s;
  p.b[2] = 20;  // the cells below start about 20 mm in front of the eye
  p.width = p.height = 512;
  p.sx_scale = p.sy_scale = 256 / std::tan(0.6109);
  return p;
}

template <int S>
void BM_SubcellRects(benchmark::State& state) {
  const ve::Projection proj = oblique_camera();
  ve::SubcellRects<S> rects;
  int32_t x = 0;
  for (auto _ : state) {
    const int32_t cell[3] = {x, x / 2, x / 3};
    ve::subcell_rects<S>(proj, cell, 1e-3f, 0, 0, 512, 512, rects);
    benchmark::DoNotOptimize(rects);
    x = (x + 1) & 15;
  }
}
BENCHMARK(BM_SubcellRects<1>);
BENCHMARK(BM_SubcellRects<2>);
BENCHMARK(BM_SubcellRects<4>);

}  // namespace
