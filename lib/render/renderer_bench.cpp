// Whole-frame kernels of the renderer on chest-cta from the peers' endoscopic camera: cell-based against
// conventional casting, one thread (the paper's setting), so that ratios come from one run. The scripted whole-frame
// benchmark (scripts/bench-frames.sh) covers sequences, scenes and threads.
#include <benchmark/benchmark.h>

#include <map>

#include "path/camera.h"
#include "octree/object_field.h"
#include "render/renderer.h"
#include "io/scene_data.h"

namespace {

struct Fixture {
  ve::Volume scan = ve::load_scan(std::string(VE_TESTDATA_DIR) + "/chest-cta/ct.nii.gz");
  ve::Octree octree = ve::Octree::build(scan, nullptr, {}, 4);
  ve::CameraFrame camera;
  Fixture() {
    // The peers' chest-cta endoscopic camera (millimetres = index x 1.5 mm), in this scan's world coordinates.
    camera.eye = scan.grid().index_to_world({66.228 / 1.5, 95.33 / 1.5, 216.0 / 1.5});
    camera.look_at = scan.grid().index_to_world({66.246 / 1.5, 110.906 / 1.5, 181.5 / 1.5});
    camera.up = scan.grid().index_direction_to_world({0.00021, -0.91141, -0.41149});
    camera.fov_deg = 70;
  }
};

Fixture& fixture() {
  static Fixture f;
  return f;
}

// The airway wall at -500 HU, opaque: the surface-only scene.
ve::Scene wall_scene() {
  ve::Scene scene;
  ve::Surface wall;
  wall.threshold = -500;
  scene.surfaces.push_back(wall);
  return scene;
}

void BM_Frame(benchmark::State& state) {
  Fixture& f = fixture();
  const ve::Scene scene = wall_scene();
  ve::RenderOptions o;
  o.method = static_cast<ve::Method>(state.range(0));
  o.threads = 1;
  o.est = state.range(1) != 0;
  o.est_after_hit = state.range(1) != 2;
  o.hole_fill = o.est;
  o.footprint_subcells = static_cast<int>(state.range(2));
  ve::Renderer r(f.scan, nullptr, f.octree, scene, o);
  ve::FrameImages img;
  img.width = img.height = 512;
  ve::FrameStats st = r.render(f.camera, img);  // fills the per-macro-cell caches, as a sequence's first frame does
  for (auto _ : state) st = r.render(f.camera, img);
  state.counters["local_rays_per_pixel"] = st.local_rays_per_pixel;
  state.SetLabel(o.method == ve::Method::Cell ? (o.est ? (o.est_after_hit ? "cell+est" : "cell+est first-blank") : "cell")
                                              : "conventional");
  state.counters["footprint_subcells"] = static_cast<double>(o.footprint_subcells);
}
// Arguments: method (0 cell, 1 conventional), EST (0 off, 1 after-hit rule, 2 first-blank rule), footprint
// sub-cells per axis.
BENCHMARK(BM_Frame)
    ->Args({0, 0, 1})
    ->Args({0, 0, 2})
    ->Args({0, 0, 4})
    ->Args({0, 1, 2})
    ->Args({0, 1, 4})
    ->Args({0, 2, 2})
    ->Args({0, 2, 4})
    ->Args({1, 0, 2})
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2.0);

// Background objects: the aorta of the committed reference mask as a masked object (label 1), seen from the same
// endoscopic camera without the wall, alone and behind the wall at opacity 0.35: the object-field paths (labels
// read per sample) and occlusion of the octree's far macro-cells.
struct AortaFixture {
  ve::Volume labels = ve::load_labels(std::string(VE_TESTDATA_DIR) + "/chest-cta/ref-aorta.nii.gz", fixture().scan.grid());
  ve::Octree octree = ve::Octree::build(fixture().scan, &labels, ve::default_object_fields(labels), 4);
};

void BM_FrameAorta(benchmark::State& state) {
  Fixture& f = fixture();
  static AortaFixture a;
  ve::Scene scene;
  if (state.range(0)) {
    ve::Surface wall;
    wall.threshold = -500;
    wall.opacity = 0.35f;
    scene.surfaces.push_back(wall);
  }
  ve::Surface aorta;
  aorta.object = 1;
  aorta.threshold = 150;
  scene.surfaces.push_back(aorta);
  ve::RenderOptions o;
  o.threads = 1;
  o.est = o.hole_fill = state.range(1) != 0;
  ve::Renderer r(f.scan, &a.labels, a.octree, scene, o);
  ve::FrameImages img;
  img.width = img.height = 512;
  ve::FrameStats st = r.render(f.camera, img);
  for (auto _ : state) st = r.render(f.camera, img);
  state.counters["local_rays_per_pixel"] = st.local_rays_per_pixel;
  state.counters["pixels_hit"] = static_cast<double>(st.pixels_hit);
  state.SetLabel(o.est ? "est" : "");
}
// Arguments: the wall in front (1) or not (0); EST with recovery (1) or not (0).
BENCHMARK(BM_FrameAorta)->Args({0, 0})->Args({1, 0})->Args({0, 1})->Args({1, 1})->Unit(benchmark::kMillisecond)->MinTime(2.0);

// A fly-through as verender renders it: one renderer for the committed 18-frame trachea path, its per-macro-cell
// caches filled as new macro-cells come into view, so the per-sequence work (surface-cell masks, sub-cell masks,
// EST's normals and connectivity) is counted with the frames. Arguments: EST with recovery (1) or not (0),
// footprint sub-cells per axis, macro-cell size N (the paper: the size "determines the number of macro-cells, the
// length of local rays and the efficiency of early scan line termination"). Time per iteration is the whole path.
void BM_Path(benchmark::State& state) {
  Fixture& f = fixture();
  static const std::vector<ve::CameraFrame> path =
      ve::read_camera_path(std::string(VE_TESTDATA_DIR) + "/chest-cta/trachea-path.json", f.scan.grid());
  const ve::Scene scene = wall_scene();
  ve::RenderOptions o;
  o.threads = 1;
  o.est = o.hole_fill = state.range(0) != 0;
  o.footprint_subcells = static_cast<int>(state.range(1));
  const int n = static_cast<int>(state.range(2));
  static std::map<int, ve::Octree> other_sizes;
  if (n != 4 && !other_sizes.count(n)) other_sizes.emplace(n, ve::Octree::build(f.scan, nullptr, {}, n));
  const ve::Octree& octree = n == 4 ? f.octree : other_sizes.at(n);
  double rays = 0;
  for (auto _ : state) {
    ve::Renderer r(f.scan, nullptr, octree, scene, o);
    ve::FrameImages img;
    img.width = img.height = 512;
    rays = 0;
    for (const ve::CameraFrame& c : path) rays += r.render(c, img).local_rays_per_pixel;
  }
  state.counters["local_rays_per_pixel"] = rays / static_cast<double>(path.size());
  state.SetLabel(o.est ? "est" : "");
}
BENCHMARK(BM_Path)
    ->Args({0, 2, 4})
    ->Args({1, 2, 4})
    ->Args({0, 4, 4})
    ->Args({1, 4, 4})
    ->Args({0, 2, 2})
    ->Args({1, 4, 2})
    ->Args({0, 2, 8})
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2.0);

}  // namespace
