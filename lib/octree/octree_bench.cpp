// Octree build time and size on the bundled scans (issue: lidc-chest under 0.5 s on one core; at N = 4 under 5% of
// the volume's bytes). Sizes are printed as counters: bytes_on_disk, bytes_in_memory, overhead_percent.
#include <benchmark/benchmark.h>

#include "octree/octree.h"
#include "io/scene_data.h"

namespace {

const ve::Volume& scan(int which) {
  static const ve::Volume cta = ve::load_scan(std::string(VE_TESTDATA_DIR) + "/chest-cta/ct.nii.gz");
  static const ve::Volume lidc = ve::load_scan(std::string(VE_TESTDATA_DIR) + "/lidc-chest/ct.nrrd");
  return which == 0 ? cta : lidc;
}

void BM_OctreeBuild(benchmark::State& state) {
  const ve::Volume& v = scan(static_cast<int>(state.range(0)));
  const int n = static_cast<int>(state.range(1));
  ve::Octree t;
  for (auto _ : state) {
    t = ve::Octree::build(v, nullptr, {}, n);
    benchmark::DoNotOptimize(t);
  }
  const double disk = static_cast<double>(t.serialize().size());
  state.counters["bytes_on_disk"] = disk;
  state.counters["bytes_in_memory"] = static_cast<double>(t.bytes_in_memory());
  state.counters["overhead_percent_memory"] = 100.0 * static_cast<double>(t.bytes_in_memory()) / static_cast<double>(v.byte_size());
  state.counters["overhead_percent_disk"] = 100.0 * disk / static_cast<double>(v.byte_size());
  state.SetLabel(state.range(0) == 0 ? "chest-cta" : "lidc-chest");
}
BENCHMARK(BM_OctreeBuild)->ArgsProduct({{0, 1}, {2, 4, 8}})->Unit(benchmark::kMillisecond);

}  // namespace
