// Reading the bundled scans, whole file to volume (decompression included): the I/O part of every tool's start.
#include <benchmark/benchmark.h>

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

}  // namespace
