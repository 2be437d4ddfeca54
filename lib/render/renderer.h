// Cell-based first-hit ray casting (paper section 5) and the conventional first-hit ray caster it is compared
// with (section 6), rendering several iso-surfaces, each on its object's field with its own threshold.
#pragma once
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "path/camera.h"
#include "render/intersection.h"
#include "octree/octree.h"
#include "render/scene.h"
#include "core/volume.h"

namespace ve {

enum class Method {
  Cell,          // the paper's algorithm: octree, trimmed macro-cells, rasterized projections, local rays
  Conventional,  // each pixel's ray from the eye through the whole volume, cell by cell, no octree
  Reference,     // conventional traversal, exact intersection in double precision: the accuracy ground truth
};

struct RenderOptions {
  Method method = Method::Cell;
  Intersection intersection = Intersection::Exact;
  int threads = 0;       // 0: all hardware threads
  int tile_size = 64;    // pixels; tiles are the unit of parallel work (64: 4 % faster than 32 with 2 threads)
  bool depth_any = false;  // depth of the first hit of any surface rather than of the first opaque one
  bool footprint = true;   // rasterize only the projections of surface cells (exact; our addition)
  int footprint_subcells = 4;  // 1, 2 or 4: the footprint from cells, half-cells or quarter-cells that straddle
  // The footprint costs work per surface cell, a local ray per pixel: in a macro-cell whose open (not yet opaque)
  // pixels number fewer than these per surface cell, the footprint is made from whole cells, or not at all. 0 and 0:
  // always the footprint of footprint_subcells.
  double footprint_min_pixels_per_cell = 4;
  double subcell_min_pixels_per_cell = 16;
  bool est = false;        // early scan line termination (section 5.2)
  bool hole_fill = false;  // recover pixels EST left wrongly blank
  bool est_after_hit = true;  // a line stops only at a blank after a hit (false: the paper's first blank)
  // No EST in macro-cells whose projection (within the tile) has fewer pixels than this per surface cell: a line can
  // only save the pixels beyond its stop, while the set-up costs a normal and a screen-space test per surface cell,
  // so far away, where a cell covers a pixel or two, it costs more than the rays it could save.
  double est_min_pixels_per_cell = 4;
  // Local rays eight at a time through the same cells (packet_walk.h), or one at a time as the paper casts them:
  // EST saves lanes of packets but whole rays of single casts, so its gain is measured with both.
  bool packets = true;
  // Rays a pixel (1, 4, 9 or 16) on sample_pattern(samples): the colour is their average; depth, ids, the
  // behind-wall distance and the rays map come from the centre ray (an extra pass for 4 and 16, whose patterns have
  // no centre). Each sample is a whole frame's pass, so a frame costs samples (+1) times one ray's.
  int samples = 1;
  // Moves every ray of the frame within its pixel, in pixels (x right, y down, each within [-0.5, 0.5]), the
  // samples' offsets added to it: a frame of one ray through any point of the pixels, which the samples' frames are.
  std::array<double, 2> pixel_offset{0, 0};
  // Each pixel's first crossing of the organ surface (the scene's first surface of object 0): its cell, distance
  // and facing, in FrameImages::wall_cell, wall_t and wall_facing, for wall coverage (render/coverage.h).
  bool record_wall_hits = false;
  // (Last, so that aggregate initialisers of the fields above keep their meaning.) With samples above 1: the centre ray first, then the samples only at pixels whose neighbourhood says they matter
  // (another object, a depth step, a colour contrast; adaptive_samples.h); every other pixel keeps its centre ray's
  // colour. Frames to watch at nearly one ray's cost.
  bool adaptive = false;
};

// Where the rays of one pixel go for RenderOptions::samples, in pixels from the pixel's centre (x right, y down):
// 1: the centre; 4: the rotated grid (-1/8, -3/8), (3/8, -1/8), (-3/8, 1/8), (1/8, 3/8); 9 and 16: the regular
// 3 x 3 grid of spacing 1/3 and 4 x 4 grid of spacing 1/4 centred on the pixel's centre. Throws
// std::invalid_argument for any other count.
std::vector<std::array<double, 2>> sample_pattern(int samples);

// Per-frame outputs, allocated once per sequence and reused.
struct FrameImages {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;     // 8-bit sRGB-ish colour, row 0 at the top
  std::vector<float> depth;     // mm along the ray to the first opaque hit, +inf where none
  std::vector<uint16_t> ids;    // object of the first hit of any surface; kNoObject where nothing is hit
  std::vector<uint16_t> rays;   // local rays cast per pixel (the paper's figure 6)
  // mm along the ray from the first crossing of a semi-transparent surface (the wall) to the first opaque hit behind
  // it; +inf where the ray crosses no wall or hits nothing opaque behind it.
  std::vector<float> behind_wall;
  // With RenderOptions::record_wall_hits (else empty): the linear cell index (i + cells_x (j + cells_y k)) of the
  // pixel's first crossing of the organ surface, -1 where it has none; mm along the ray to it; |n . v| there, times
  // kFacingScale, rounded.
  std::vector<int64_t> wall_cell;
  std::vector<float> wall_t;
  std::vector<uint16_t> wall_facing;
  static constexpr int kFacingScale = 4095;
  static constexpr uint16_t kNoObject = 65535;
};

struct FrameStats {
  double time_ms = 0;
  double cpu_ms = 0;  // CPU time of all render threads: steadier than time_ms on a shared machine
  int64_t local_rays = 0;
  double local_rays_per_pixel = 0;
  // Packets of up to eight local rays traced together; rays cast one at a time (RenderOptions::packets off, the
  // conventional method, artificial fields) count none. A packet costs about the same with one lane busy as with
  // eight, so a speed-up that saves lanes without saving packets saves little.
  int64_t ray_packets = 0;
  int64_t macro_cells_rasterized = 0;
  int64_t pixels_hit = 0;
  // EST's hole recovery: skipped pixels that still needed a surface and were cast again (next to a hit of their
  // macro-cell), and those of them that hit.
  int64_t holes_detected = 0, holes_filled = 0;
  // Per surface (scene order): the pixels whose first crossing of it was composited, and of those the ones whose
  // crossing lies on a masked object's label boundary rather than on an iso-crossing of the scan (a cell with a
  // corner outside the label where the scan is still at or above the threshold): where the mask, not the data,
  // made the surface.
  std::vector<int64_t> surface_pixels, mask_boundary_pixels;
  // The nearest opaque hit behind a wall: its distance (mm, +inf if none), pixel and surface (scene index, -1 if
  // none), and the pixels that have one. Ties go to the lowest pixel index (row by row), so the pick is the same on
  // every run and with any number of threads.
  float nearest_behind_wall_mm = 0;
  int nearest_behind_wall_x = -1, nearest_behind_wall_y = -1, nearest_behind_wall_surface = -1;
  int64_t behind_wall_pixels = 0;
  // Rays cast: samples a pixel, passes over the frame (samples, or one more for a centre the pattern lacks), and
  // pixel rays in all (passes x pixels). Work counters above (local rays, packets, macro-cells, holes) add up every
  // pass; the image's counters (pixels hit, surface pixels, behind-wall) are the centre ray's.
  int samples = 1, passes = 1;
  int64_t pixel_rays = 0;
  int64_t sampled_pixels = 0;  // pixels that got the samples (all of them unless RenderOptions::adaptive)
  // The scene's target (Surface::target), drawn even where other surfaces hide it. Its pixels, and those where
  // something in front hides it (an opaque object, or the wall where it stays closed); its nearest point in view (mm
  // along that pixel's ray from the eye, and from the pixel's wall crossing, +inf where the ray crosses no wall) and
  // that pixel; and the view's centre ray (the pixel at width / 2, height / 2): whether it passes through the target,
  // and then the same two distances along it. `present` is false when the scene has no target.
  struct Target {
    bool present = false;
    int64_t pixels = 0, hidden_pixels = 0;
    float nearest_eye_mm = 0, nearest_wall_mm = 0;
    int nearest_x = -1, nearest_y = -1;
    bool centre_hit = false;
    float centre_eye_mm = 0, centre_wall_mm = 0;
  } target;
};

class Renderer {
 public:
  // `labels` may be null when the scene shows the organ field only. The octree supplies each object's field
  // definition; it must have been built from this scan and these labels (Octree::check_matches).
  // Throws InputError naming `scene_path` when a surface names an object the octree does not have.
  Renderer(const Volume& scan, const Volume* labels, const Octree& octree, const Scene& scene,
           const RenderOptions& options, const std::string& scene_path = "scene");
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // A new scene (e.g. changed thresholds) with the same volume and octree: no rebuild, caches are reset.
  void set_scene(const Scene& scene, const std::string& scene_path = "scene");
  const RenderOptions& options() const;
  void set_options(const RenderOptions& options);

  FrameStats render(const CameraFrame& camera, FrameImages& out);

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace ve
