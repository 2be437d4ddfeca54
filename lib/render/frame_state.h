// The renderer's state (see render/README.md): the scene's surfaces with their per-macro-cell caches, each pixel's
// compositing state, each render thread's scratch, and the frame's camera in index space. Renderer::Impl holds them
// and says the frame's steps in order (renderer.cpp); the tile engine (tile_engine.h) does the work of one tile.
#pragma once
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "octree/field.h"
#include "octree/object_field.h"
#include "octree/octree.h"
#include "path/camera.h"
#include "render/raster.h"
#include "render/renderer.h"
#include "render/scene.h"
#include "render/traversal.h"

namespace ve {
namespace detail {

inline constexpr float kOpaqueAlpha = 0.999f;

// The trimmed box and surface-cell mask of one (macro-cell, surface) pair, computed on first use and kept for the
// scene's lifetime: threshold changes reset them, camera moves do not.
struct CellEntry {
  uint8_t lo[3], hi[3];  // local cell box [lo, hi) within the macro-cell; lo >= hi on any axis: no surface
  bool one_piece = true;  // the surface cells are one 26-connected piece (computed with EST only)
  bool empty() const { return lo[0] >= hi[0]; }
};

struct SurfaceRuntime {
  const ObjectTree* tree = nullptr;  // null: the organ field
  ObjectFieldView view;
  float threshold = 0;
  float color[3] = {1, 1, 1};
  float opacity = 1;
  bool opaque = true;  // ends the ray; otherwise composited at its first crossing and counted as the wall
  // View-dependent opacity against |n . v| on the specular table's grid (Renderer::Impl::kLut entries); empty for a
  // constant opacity.
  std::vector<float> opacity_lut;
  uint16_t object_id = 0;
  // Lazily filled cache, indexed by the organ leaf (linear level-0 index) or the object tree's node index.
  std::size_t slots = 0;
  std::unique_ptr<std::atomic<uint8_t>[]> state;  // 0 unknown, 1 being written, 2 ready
  std::unique_ptr<CellEntry[]> entries;
  std::unique_ptr<uint64_t[]> bits;
  // Per surface cell, which sub-cells straddle the threshold (straddling_subcells); only for macro-cells that have
  // surface cells, so the cache grows with the surface, not with the volume.
  std::unique_ptr<std::unique_ptr<uint64_t[]>[]> subcells;
  // Per surface cell, the index-space gradient at its centre (3 floats), EST's representative normal; only with EST
  // on and only for macro-cells that have surface cells.
  std::unique_ptr<std::unique_ptr<float[]>[]> centre_gradients;
  const ObjectFieldView* field() const { return tree ? &view : nullptr; }
};

// Four floats in one SSE register (a GCC and Clang vector extension; arithmetic is per lane, in float).
using Float4 = float __attribute__((vector_size(16)));

struct PixelState {
  float rgb[3];
  float alpha;
  uint16_t done;  // surfaces already composited at this pixel
  uint8_t terminated;
  uint8_t crossed_wall;  // a semi-transparent surface was composited here, at wall_t
  float wall_t;          // mm along the ray
  // With the scene's wall_opening: the colour with the wall closed (opaque) at this pixel, and how far it opens
  // (1 for an opaque object within reach behind it, 0 for none), before the frame's soft edge.
  float closed_rgb[3];
  float openness;
};

// One per render thread, on cache lines of its own: the counters below change with every local ray.
struct alignas(64) Scratch {
  std::vector<RowSpans> rows;
  // EST bookkeeping over one macro-cell's rows (grid rows of grid_bounds(), tile columns in open_words words a row,
  // laid out like open_bits): the pixels whose local ray hit the macro-cell, and those EST skipped.
  std::vector<uint64_t> est_hit, est_skipped;
  // The open bits of those rows before EST's scan, plane 0 first and then one plane per surface of the scan: a bit
  // an EST cast cleared marks a hit, so no cast needs to record its own.
  std::vector<uint64_t> est_open_before;
  std::vector<uint64_t> column_hit, column_stopped;  // per tile column, for the column orders
  // Each hole-recovery round's pixels.
  struct PixelRef {
    int x, y;
    int8_t axis, side;
  };
  std::vector<PixelRef> est_pixels;
  std::vector<int> row_of;  // grid row -> index into rows, -1 where the projection has no pixel
  std::vector<RowSpans> cell_rows;  // the footprint's raster of a cell across the eye plane
  struct Rect {
    double x0, y0, x1, y1;
  };
  std::vector<Rect> critical;
  std::vector<int> row_lo, row_hi;  // footprint hull per grid row
  int gx0 = 0, gy0 = 0, gw = 0, gh = 0;
  int64_t holes_detected = 0, holes_filled = 0;
  // The tiles' nearest opaque hit behind a wall crossing: its distance behind the wall, pixel and surface, and the
  // pixels with such a hit.
  float nearest_behind_wall = 0;
  int64_t nearest_behind_wall_pixel = -1, behind_wall_pixels = 0;
  int nearest_behind_wall_surface = -1;
  int64_t surface_pixels[Scene::kMaxSurfaces] = {}, mask_boundary_pixels[Scene::kMaxSurfaces] = {};
  std::vector<uint64_t> bits;  // for entries computed without being stored
  std::vector<uint64_t> halves;
  std::vector<float> gradients;  // for entries computed without being stored
  // The corner gradients of recently shaded cells, direct-mapped by cell position: neighbouring pixels mostly hit
  // the same cells, and reading a cell's 4x4x4 neighbourhood costs more than the rest of its shading.
  struct CachedGradients {
    int64_t key;  // cell linear index * 65536 + object, -1 empty
    Float4 g[8];  // x, y, z and a zero: the shading's lerps then take all three components at once
  };
  static constexpr std::size_t kGradientCacheSize = 16 * 8 * 8;  // a slot per position modulo 16 x 8 x 8
  std::vector<CachedGradients> gradient_cache;
  std::vector<Ray<float>> rays;  // the current tile's pixel rays
  std::vector<double> column_offsets;  // PixelCamera::offset_r of the tile's columns
  PixelRect ray_rect{0, 0, 0, 0};
  int64_t local_rays = 0, ray_packets = 0, macro_cells = 0, pixels_hit = 0;
  // Pixels of the current tile not yet terminated; only this thread touches it.
  int32_t tile_open = 0;
  // In a sample pass of adaptive anti-aliasing, the tile's marked pixels (Renderer::Impl::pass_pixels), else null.
  const int32_t* pass_pixels = nullptr;
  int32_t pass_pixel_count = 0;
  // The tile's pixels not yet terminated (plane 0), and per surface s those where s is not yet composited (plane
  // 1 + s), one bit each, row by row (open_words words a row, open_plane words a plane). A pixel needs surface s
  // where both bits are set: a macro-cell whose projection needs none of its surfaces anywhere is skipped before
  // any footprint or local ray is made for it, and a surface no pixel there needs is dropped from it (a
  // semi-transparent wall already composited in front, say).
  std::vector<uint64_t> open_bits;
  int open_words = 0;
  std::size_t open_plane = 0;
  int open_surfaces = 0;
  uint32_t open_mask = 0;   // the surfaces some pixel of the tile may still need
  bool open_dirty = false;  // a surface was composited since open_mask was last made
};

struct FrameContext {
  PixelCamera cam;
  Projection proj;
  double eye_index[3];
  double w2i[9];  // world direction -> index direction
  float w2i_f[9];
  // The camera's f, r and u in index space: pixel (x, y) looks along (f + a r + b u) / sqrt(1 + a^2 + b^2) for its
  // offsets a, b (PixelCamera::offset_r, offset_u), as r, u and f are orthonormal.
  double f_index[3], r_index[3], u_index[3];
  int width = 0, height = 0;
  // Where within each pixel this pass's rays go, in pixels from its centre (x right, y down): pixel (x, y)'s ray is
  // the contract's ray through (x + shift_x, y + shift_y). 0 but for the samples of RenderOptions::samples.
  double shift_x = 0, shift_y = 0;
};

}  // namespace detail

// The frame's steps are Impl::render and render_tiles (renderer.cpp).
struct Renderer::Impl {
  const Volume& scan;
  const Volume* labels;
  const Octree& octree;
  RenderOptions options;
  Scene scene;
  std::vector<detail::SurfaceRuntime> surfaces;
  int words_per_cell = 1;
  std::vector<detail::PixelState> pixels;
  std::vector<detail::Scratch> scratch;
  detail::FrameContext frame;
  // specular * x^shininess on a fine grid of x: the highlight without a pow() per pixel.
  static constexpr int kLut = 4096;
  std::vector<float> specular_lut;
  int wall_surface = -1;  // the surface whose first crossing RenderOptions::record_wall_hits records, or -1
  // The scene's cues, in the form composite() uses them: depth cueing as f = clamp((t - cue_near) * cue_scale, 0,
  // 1); the behind-wall tint as w = clamp((tint_far - d) * tint_scale, 0, 1).
  bool depth_cue = false, tint = false;
  float cue_near = 0, cue_scale = 0, background[3] = {0, 0, 0};
  float tint_far = 0, tint_scale = 0, tint_color[3] = {0, 0, 0};
  // The wall's opening: o = 1 - smoothstep over [reach, reach + fade] of the distance behind the wall; the frame's
  // openness image and its blur's scratch.
  bool wall_opening = false;
  float opening_reach = 0, opening_fade = 1;
  std::vector<float> openness, openness_blur;
  // The other samples' frames (RenderOptions::samples), and the sum of the samples' colours.
  FrameImages sample_images;
  std::vector<uint16_t> sample_sums;
  // RenderOptions::adaptive: the pixels a sample pass casts (null: all); and whether the pass is one of the samples'
  // (after the frame's centre pass).
  const std::vector<uint8_t>* pass_mask = nullptr;
  bool sample_pass = false;
  // The marked pixels of pass_mask (linear indices), tile by tile in the sample passes' tile order: pixels of tile t
  // are pass_pixels[pass_tile_start[t] .. pass_tile_start[t + 1]). Each sample pass clears, casts and composes only
  // these, so that its cost follows the pixels it casts, not the frame's.
  std::vector<int32_t> pass_pixels, pass_tile_start;

  Impl(const Volume& s, const Volume* l, const Octree& o, const RenderOptions& opt)
      : scan(s), labels(l), octree(o), options(opt) {}

  void setup_scene(const Scene& sc, const std::string& path);
  FrameStats render(const CameraFrame& camera, FrameImages& out);
  void render_samples(const CameraFrame& camera, FrameImages& out, FrameStats& st,
                      const std::vector<std::array<double, 2>>& pattern);
  // One pass: every pixel's ray through (x + shift_x, y + shift_y).
  FrameStats render_pass(const CameraFrame& camera, FrameImages& out, double shift_x, double shift_y);
  template <class T, class L>
  void render_tiles(FrameImages& out);
  // A tile's buffers are cleared and its colours composed by the thread that renders it, not in a serial pass.
  void clear_tile(const PixelRect& rect, FrameImages& out, const detail::Scratch& sc);
  // Lists pass_mask's pixels by tile of `tile_size` (pass_pixels) and finishes every other pixel for the passes.
  void list_pass_pixels(int tile_size);
  int64_t finish_tile(const PixelRect& rect, FrameImages& out, const detail::Scratch& sc);
  // The wall's opening across the frame: the openness blurred over a few pixels, so that the wall opens with a soft
  // edge around what lies behind it, then each wall pixel's colour between its closed and open composite.
  void resolve_wall_opening(FrameImages& out);
  void blur_openness(int w, int h);
  // The target (Scene::target_surface): its own runtime, cast in a pass of its own after the frame's so that nothing
  // in front culls it (render/README.md, "The target"); the wall crossings of the frame's centre pass it is measured
  // against; its pass's images.
  int target_index = -1;
  std::vector<detail::SurfaceRuntime> target_runtime;
  std::vector<float> centre_wall_t;
  FrameImages target_images;
  void init_surface(detail::SurfaceRuntime& r, const Surface& s, const std::string& path);
  void render_target(const CameraFrame& camera, FrameImages& out, FrameStats& st);
};

}  // namespace ve
