// Reading the bundled scans, whole file to volume (decompression included): the I/O part of every tool's start.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <string>

#include "io/volume_io.h"

namespace {

void BM_ReadChestCta(benchmark::State& state) {
  const std::string path = std::string(VE_TESTDATA_DIR) + "/chest-cta/ct.nii.gz";
  for (auto _ : state) benchmark::DoNotOptimize(ve::read_volume(path));
}
BENCHMARK(BM_ReadChestCta)->Unit(benchmark::kMillisecond);

void BM_ReadLidcChest(benchmark::State& state) {
  const std::string path = std::string(VE_TESTDATA_DIR) + "/lidc-chest/ct.nrrd";
  for (auto _ : state) benchmark::DoNotOptimize(ve::read_volume(path));
}
BENCHMARK(BM_ReadLidcChest)->Unit(benchmark::kMillisecond);

// Any scan named by VE_BENCH_SCAN, e.g. the clinical-size stand-in of scripts/bench-scale.sh (issue 33's target:
// a 134 MB .nii.gz in at most 0.5 s). Skipped without it.
void BM_ReadScanFromEnvironment(benchmark::State& state) {
  const char* path = std::getenv("VE_BENCH_SCAN");
  if (!path || !*path) {
    state.SkipWithError("set VE_BENCH_SCAN to a scan's path");
    return;
  }
  for (auto _ : state) benchmark::DoNotOptimize(ve::read_volume(path));
}
BENCHMARK(BM_ReadScanFromEnvironment)->Unit(benchmark::kMillisecond)->Iterations(5);

}  // namespace
