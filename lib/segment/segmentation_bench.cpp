// vesegment's kernels on real scans: chest-cta (int16 HU, 2.5 M voxels) and lidc-chest (uint8, 8.7 M voxels).
// Targets (one core): markers no slower than ITK's MorphologicalWatershedFromMarkers on a uint16 gradient
// (~0.9 s, 76 MiB on chest-cta), grow within twice one ConnectedThreshold flood (~0.03 s). Each benchmark
// reports the process's peak resident memory; lib/segment/watershed_test.cpp holds the floods to 12 bytes a voxel.
#include <benchmark/benchmark.h>

#include <map>
#include <string>

#include "segment/artificial_field.h"
#include "segment/gradient.h"
#include "segment/label_merge.h"
#include "segment/markers.h"
#include "segment/region_growing.h"
#include "segment/segmentation_report.h"
#include "io/volume_io.h"
#include "segment/watershed.h"

namespace {

const ve::Volume& scan(const std::string& name) {
  static std::map<std::string, ve::Volume> cache;
  auto it = cache.find(name);
  if (it == cache.end()) {
    const std::string file = name == "chest-cta" ? "/chest-cta/ct.nii.gz" : "/lidc-chest/ct.nrrd";
    it = cache.emplace(name, ve::read_volume(std::string(VE_TESTDATA_DIR) + file)).first;
  }
  return it->second;
}

const char* kScans[] = {"chest-cta", "lidc-chest"};

void memory(benchmark::State& state, const ve::Volume& v) {
  state.counters["peak_rss_MiB"] = ve::peak_memory_mib();
  state.counters["voxels_per_s"] =
      benchmark::Counter(static_cast<double>(v.grid().voxel_count()), benchmark::Counter::kIsIterationInvariantRate);
}

// Markers: the committed aorta markers on chest-cta; on lidc-chest a marker at the centre and a frame of
// background markers, which costs the flood the same as any other set.
ve::PaintedMarkers markers_for(const std::string& name, const ve::Grid& g) {
  if (name == "chest-cta")
    return ve::paint_markers(ve::read_markers(std::string(VE_TESTDATA_DIR) + "/chest-cta/aorta-markers.json"), g);
  ve::MarkerSet s;
  s.markers.push_back({1, {g.size[0] / 2.0, g.size[1] / 2.0, g.size[2] / 2.0}, 5.0});
  for (double f : {0.1, 0.9})
    for (double h : {0.1, 0.9}) s.markers.push_back({2, {g.size[0] * f, g.size[1] * h, g.size[2] * 0.5}, 3.0});
  return ve::paint_markers(s, g);
}

void BM_Gradient(benchmark::State& state) {
  const ve::Volume& v = scan(kScans[state.range(0)]);
  for (auto _ : state) benchmark::DoNotOptimize(ve::quantized_gradient(v, 1.0));
  memory(state, v);
}

void BM_Markers(benchmark::State& state) {
  const std::string name = kScans[state.range(0)];
  const ve::Volume& v = scan(name);
  const ve::PaintedMarkers m = markers_for(name, v.grid());
  for (auto _ : state) {
    std::vector<uint16_t> labels = m.labels;
    const ve::QuantizedGradient g = ve::quantized_gradient(v, 1.0);
    ve::watershed_from_markers(g.level, v.grid(), labels);
    benchmark::DoNotOptimize(ve::label_volume(labels, v.grid()));
  }
  memory(state, v);
}

void BM_MarkersFloodOnly(benchmark::State& state) {
  const std::string name = kScans[state.range(0)];
  const ve::Volume& v = scan(name);
  const ve::PaintedMarkers m = markers_for(name, v.grid());
  const ve::QuantizedGradient g = ve::quantized_gradient(v, 1.0);
  for (auto _ : state) {
    std::vector<uint16_t> labels = m.labels;
    ve::watershed_from_markers(g.level, v.grid(), labels);
    benchmark::DoNotOptimize(labels.data());
  }
  memory(state, v);
}

void BM_Watershed(benchmark::State& state) {
  const ve::Volume& v = scan(kScans[state.range(0)]);
  uint32_t basins = 0;
  for (auto _ : state) {
    const ve::QuantizedGradient g = ve::quantized_gradient(v, 1.5);
    const ve::PlainWatershed w = ve::watershed(g.level, v.grid(), static_cast<uint32_t>(0.05 * 65535));
    basins = w.basins;
  }
  state.counters["basins"] = basins;
  memory(state, v);
}

void BM_Grow(benchmark::State& state) {
  const ve::Volume& v = scan(kScans[state.range(0)]);
  ve::GrowOptions o;
  // chest-cta in HU: contrast vessels from 400 down to 150; lidc-chest's windowed 0..255: bone and vessels.
  o.start = state.range(0) == 0 ? 400 : 200;
  o.stop = state.range(0) == 0 ? 150 : 100;
  o.step = state.range(0) == 0 ? 25 : 10;
  o.objects = 3;
  for (auto _ : state) {
    const ve::GrowResult r = ve::grow_regions(v, o);
    benchmark::DoNotOptimize(ve::label_volume(r.labels, v.grid()));
  }
  memory(state, v);
}

// An object of the size of the tumour (8 mm) in the scan's grid, for the fields.
ve::Volume sphere_labels(const ve::Grid& g) {
  ve::Volume l(g, ve::ScalarType::UInt8);
  const ve::Vec3 c{g.size[0] / 2.0, g.size[1] / 2.0, g.size[2] / 2.0};
  for (int64_t k = 0; k < g.size[2]; ++k)
    for (int64_t j = 0; j < g.size[1]; ++j)
      for (int64_t i = 0; i < g.size[0]; ++i) {
        const double dx = (i - c[0]) * g.spacing[0], dy = (j - c[1]) * g.spacing[1], dz = (k - c[2]) * g.spacing[2];
        if (dx * dx + dy * dy + dz * dz <= 64.0) l.set_value(g.linear_index(i, j, k), 1);
      }
  return l;
}

void BM_FieldSdf(benchmark::State& state) {
  const ve::Volume& v = scan(kScans[state.range(0)]);
  const ve::Volume l = sphere_labels(v.grid());
  for (auto _ : state) benchmark::DoNotOptimize(ve::sdf_field(l, 1, ve::SdfOptions{}));
  memory(state, v);
}

void BM_FieldLift(benchmark::State& state) {
  const ve::Volume& v = scan(kScans[state.range(0)]);
  const ve::Volume l = sphere_labels(v.grid());
  for (auto _ : state) benchmark::DoNotOptimize(ve::lift_field(v, l, 1, 300));
  memory(state, v);
}

void BM_Merge(benchmark::State& state) {
  const ve::Volume& v = scan(kScans[state.range(0)]);
  const ve::Volume a = sphere_labels(v.grid());
  ve::GrowOptions o;
  o.start = state.range(0) == 0 ? 400 : 200;
  o.stop = o.start;
  o.step = 1;
  o.objects = 1;
  const ve::Volume b = ve::label_volume(ve::grow_regions(v, o).labels, v.grid());
  for (auto _ : state)
    benchmark::DoNotOptimize(ve::merge_labels({{"a", 1}, {"b", 1}}, {&a, &b}, {"tumour", "vessels"}));
  memory(state, v);
}

BENCHMARK(BM_Gradient)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Markers)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_MarkersFloodOnly)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Watershed)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Grow)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FieldSdf)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_FieldLift)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Merge)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace
