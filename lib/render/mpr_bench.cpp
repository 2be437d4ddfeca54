// The slices that follow the camera (--mpr) against the endoscopic frame they go with: three 512 x 512 panels of
// chest-cta through the peers' endoscopic eye, on one thread, the wall's outline drawn; compare with BM_Frame's
// cell-based 512 x 512 frame of the same scene (renderer_bench.cpp).
#include <benchmark/benchmark.h>

#include "io/scene_data.h"
#include "render/mpr.h"

namespace {

void BM_MprPanels(benchmark::State& state) {
  static const ve::Volume scan = ve::load_scan(std::string(VE_TESTDATA_DIR) + "/chest-cta/ct.nii.gz");
  static const ve::Octree octree = ve::Octree::build(scan, nullptr, {}, 4);
  ve::Scene scene;
  scene.surfaces.push_back({"wall", 0, -500, {1, 0.85f, 0.75f}, 1, {}});
  ve::MprOptions options;
  options.outlines = state.range(0) != 0;
  const ve::MprRenderer mpr(scan, nullptr, octree, scene, options);
  ve::CameraFrame camera;  // the peers' endoscopic camera, as in renderer_bench.cpp
  camera.eye = scan.grid().index_to_world({66.228 / 1.5, 95.33 / 1.5, 216.0 / 1.5});
  camera.look_at = scan.grid().index_to_world({66.246 / 1.5, 110.906 / 1.5, 181.5 / 1.5});
  const int size = 512;
  ve::RgbImage out(3 * size, size);
  for (auto _ : state)
    for (int p = 0; p < 3; ++p)
      mpr.draw(ve::make_slice_view(static_cast<ve::SlicePlane>(p), scan.grid(), camera.eye, size), camera, out,
               p * size, 0);
  benchmark::DoNotOptimize(out.rgb.data());
  state.SetLabel(options.outlines ? "3 panels of 512, outlines" : "3 panels of 512, no outlines");
}
BENCHMARK(BM_MprPanels)->Arg(1)->Arg(0)->Unit(benchmark::kMillisecond);

}  // namespace
