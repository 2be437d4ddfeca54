#include "renderer.h"

#include <algorithm>
#include <atomic>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <mutex>
#include <thread>
#include <type_traits>
#include <utility>

#include <time.h>

#include "est.h"
#include "field.h"
#include "footprint.h"
#include "interrupt.h"
#include "packet_walk.h"
#include "raster.h"
#include "traversal.h"

namespace ve {

namespace {

constexpr float kOpaqueAlpha = 0.999f;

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
};

}  // namespace

struct Renderer::Impl {
  const Volume& scan;
  const Volume* labels;
  const Octree& octree;
  RenderOptions options;
  Scene scene;
  std::vector<SurfaceRuntime> surfaces;
  int words_per_cell = 1;
  std::vector<PixelState> pixels;
  std::vector<Scratch> scratch;
  FrameContext frame;
  // specular * x^shininess on a fine grid of x: the highlight without a pow() per pixel.
  static constexpr int kLut = 4096;
  std::vector<float> specular_lut;

  Impl(const Volume& s, const Volume* l, const Octree& o, const RenderOptions& opt)
      : scan(s), labels(l), octree(o), options(opt) {}

  void setup_scene(const Scene& sc, const std::string& path);
  FrameStats render(const CameraFrame& camera, FrameImages& out);
  template <class T, class L>
  void render_tiles(FrameImages& out);
  // A tile's buffers are cleared and its colours composed by the thread that renders it, not in a serial pass.
  void clear_tile(const PixelRect& rect, FrameImages& out);
  int64_t finish_tile(const PixelRect& rect, FrameImages& out);
};

void Renderer::Impl::clear_tile(const PixelRect& rect, FrameImages& out) {
  const int w = rect.x1 - rect.x0;
  for (int y = rect.y0; y < rect.y1; ++y) {
    const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(frame.width) + static_cast<std::size_t>(rect.x0);
    std::memset(static_cast<void*>(&pixels[i]), 0, static_cast<std::size_t>(w) * sizeof(PixelState));
    std::fill_n(&out.depth[i], w, std::numeric_limits<float>::infinity());
    std::fill_n(&out.ids[i], w, FrameImages::kNoObject);
    std::fill_n(&out.rays[i], w, uint16_t{0});
  }
}

// Composes the tile's colours over the background; returns its pixels with a hit.
int64_t Renderer::Impl::finish_tile(const PixelRect& rect, FrameImages& out) {
  const auto& bg = scene.background;
  const Float4 background{bg[0], bg[1], bg[2], 0.f}, zero{0.f, 0.f, 0.f, 0.f}, one{1.f, 1.f, 1.f, 1.f};
  int64_t hit = 0;
  for (int y = rect.y0; y < rect.y1; ++y)
    for (int x = rect.x0; x < rect.x1; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(frame.width) + static_cast<std::size_t>(x);
      const PixelState& p = pixels[i];
      // The three channels at once, each as clamp(rgb + (1 - alpha) background) * 255 + 0.5, truncated.
      const Float4 rgb{p.rgb[0], p.rgb[1], p.rgb[2], 0.f};
      Float4 v = rgb + (1 - p.alpha) * background;
      v = v < zero ? zero : v;
      v = v > one ? one : v;
      v = v * 255.f + 0.5f;
      for (int c = 0; c < 3; ++c) out.rgb[3 * i + static_cast<std::size_t>(c)] = static_cast<uint8_t>(v[c]);
      if (out.ids[i] != FrameImages::kNoObject) ++hit;
    }
  return hit;
}

void Renderer::Impl::setup_scene(const Scene& sc, const std::string& path) {
  scene = sc;
  specular_lut.resize(kLut);
  for (int i = 0; i < kLut; ++i)
    specular_lut[static_cast<std::size_t>(i)] =
        sc.light.specular * std::pow(static_cast<float>(i) / (kLut - 1), sc.light.shininess);
  surfaces.clear();
  surfaces.resize(sc.surfaces.size());
  const int n = octree.macro_cell();
  words_per_cell = (n * n * n + 63) / 64;
  for (std::size_t i = 0; i < sc.surfaces.size(); ++i) {
    const Surface& s = sc.surfaces[i];
    SurfaceRuntime& r = surfaces[i];
    r.threshold = static_cast<float>(s.threshold);
    if (s.object != 0) {
      r.tree = octree.object(s.object);
      if (!r.tree)
        throw InputError(path, "surface \"" + s.name + "\": object " + std::to_string(s.object) +
                                   " is not in the octree (build it with --labels holding that label)");
      if (r.tree->field.kind != FieldKind::Volume && !labels)
        throw InputError(path, "surface \"" + s.name + "\" needs --labels");
      r.view = make_field_view(r.tree->field);
      // Below the floor the object's field would show voxels outside the object (see object_field.h).
      r.threshold = std::max(r.threshold, static_cast<float>(r.tree->field.floor));
      r.slots = r.tree->nodes.size();
    } else {
      r.slots = static_cast<std::size_t>(octree.levels()[0].count());
    }
    for (int c = 0; c < 3; ++c) r.color[c] = s.color[static_cast<std::size_t>(c)];
    r.opacity = s.opacity;
    r.object_id = static_cast<uint16_t>(s.object);
    r.state.reset(new std::atomic<uint8_t>[r.slots]());
    r.entries.reset(new CellEntry[r.slots]);
    r.bits.reset(new uint64_t[r.slots * static_cast<std::size_t>(words_per_cell)]);
    r.subcells.reset(new std::unique_ptr<uint64_t[]>[r.slots]);
    r.centre_gradients.reset(new std::unique_ptr<float[]>[r.slots]);
  }
}

namespace {

template <class T, class L>
struct Engine {
  Renderer::Impl& R;
  const FrameContext& F;
  FrameImages& out;
  FieldSampler<T, L> sampler;
  const T* organ_ranges;
  int n;  // macro-cell size
  Int3 cells;
  Scratch* scratch = nullptr;  // this thread's

  Engine(Renderer::Impl& r, FrameImages& o)
      : R(r), F(r.frame), out(o), organ_ranges(r.octree.organ_ranges<T>()), n(r.octree.macro_cell()),
        cells(r.octree.cells()) {
    sampler = FieldSampler<T, L>(r.scan.data<T>(), r.labels ? r.labels->data<L>() : nullptr, r.scan.grid().size);
  }

  // ---- surface cells of a macro-cell (cached) ----
  // The cached entry, or one computed into `tmp` (words_per_cell words) when another thread is storing it.
  const CellEntry* entry(SurfaceRuntime& s, std::size_t slot, const Int3& m, uint64_t* tmp, uint64_t* tmp_halves,
                         float* tmp_gradients, const uint64_t*& bits, const uint64_t*& halves, const float*& gradients,
                         CellEntry& local) {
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

  void compute_entry(const SurfaceRuntime& s, const Int3& m, CellEntry& e, uint64_t* bits, uint64_t* halves,
                     float* gradients) const {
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

  // ---- shading ----
  // The central-difference gradients at the corners of cell c of the surface's field, from the thread's cache.
  const Float4* cached_corner_gradients(const SurfaceRuntime& s, const int32_t c[3]) {
    const int64_t cell = c[0] + int64_t(cells[0]) * (c[1] + int64_t(cells[1]) * c[2]);
    const int64_t key = cell * 65536 + s.object_id;
    // Neighbouring cells within 16 x 8 x 8 map to distinct entries (kGradientCacheSize).
    const std::size_t slot = static_cast<std::size_t>((c[0] & 15) | ((c[1] & 7) << 4) | ((c[2] & 7) << 7));
    Scratch::CachedGradients& e = scratch->gradient_cache[slot];
    if (e.key != key) {
      float g[8][3];
      sampler.corner_gradients(s.field(), c[0], c[1], c[2], g);
      for (int k = 0; k < 8; ++k) e.g[k] = Float4{g[k][0], g[k][1], g[k][2], 0.f};
      e.key = key;
    }
    return e.g;
  }

  // Phong with a head light (section 5). The world normal is W^T g for the index gradient g and the world-to-index
  // matrix W, and n . d_world = g . (W d_world) = g . d for the ray's index-space direction d (index units per mm
  // along a unit world direction), so the world direction itself is never needed.
  void shade(const SurfaceRuntime& s, const int32_t c[3], float fx, float fy, float fz, const float d[3],
             float rgb[3]) {
    const Float4* gc = cached_corner_gradients(s, c);
    // Trilinear, as seven lerps of whole gradients: x along the four edges, then y, then z.
    const Float4 x00 = gc[0] + fx * (gc[1] - gc[0]), x10 = gc[2] + fx * (gc[3] - gc[2]);
    const Float4 x01 = gc[4] + fx * (gc[5] - gc[4]), x11 = gc[6] + fx * (gc[7] - gc[6]);
    const Float4 y0 = x00 + fy * (x10 - x00), y1 = x01 + fy * (x11 - x01);
    const Float4 gv = y0 + fz * (y1 - y0);
    const float g[3] = {gv[0], gv[1], gv[2]};
    const float* m = F.w2i_f;
    float nw[3];
    for (int b = 0; b < 3; ++b) nw[b] = m[b] * g[0] + m[3 + b] * g[1] + m[6 + b] * g[2];
    const float len2 = nw[0] * nw[0] + nw[1] * nw[1] + nw[2] * nw[2];
    float ndl = 1.0f;
    if (len2 > 0) ndl = std::min(1.0f, std::abs(g[0] * d[0] + g[1] * d[1] + g[2] * d[2]) / std::sqrt(len2));
    const Light& l = R.scene.light;
    const float diffuse = l.ambient + l.diffuse * ndl;
    const float spec = R.specular_lut[static_cast<std::size_t>(ndl * (Renderer::Impl::kLut - 1) + 0.5f)];
    for (int a = 0; a < 3; ++a) rgb[a] = std::min(1.0f, s.color[a] * diffuse + spec);
  }

  // ---- compositing one hit; true when the pixel is finished ----
  bool composite(int px, SurfaceRuntime& s, int sidx, float t, const int32_t c[3], const Ray<float>& ray) {
    PixelState& p = R.pixels[static_cast<std::size_t>(px)];
    const float fx = ray.e[0] + t * ray.d[0] - c[0], fy = ray.e[1] + t * ray.d[1] - c[1],
                fz = ray.e[2] + t * ray.d[2] - c[2];
    float rgb[3];
    shade(s, c, std::clamp(fx, 0.f, 1.f), std::clamp(fy, 0.f, 1.f), std::clamp(fz, 0.f, 1.f), ray.d, rgb);
    const float a = s.opacity * (1 - p.alpha);
    for (int k = 0; k < 3; ++k) p.rgb[k] += a * rgb[k];
    p.alpha += a;
    p.done = static_cast<uint16_t>(p.done | (1u << sidx));
    const std::size_t pi = static_cast<std::size_t>(px);
    if (out.ids[pi] == FrameImages::kNoObject) out.ids[pi] = s.object_id;
    const bool opaque = s.opacity >= 1.0f;
    if (!std::isfinite(out.depth[pi]) && (opaque || R.options.depth_any)) out.depth[pi] = t;
    if (opaque || p.alpha >= kOpaqueAlpha) {
      p.terminated = 1;
      return true;
    }
    return false;
  }

  // The pixel's ray in index space; the same expression for every caster, so they trace identical rays.
  template <class Real>
  Ray<Real> pixel_ray(int x, int y) const { return ray_at_offsets<Real>(F.cam.offset_r(x), F.cam.offset_u(y)); }
  template <class Real>
  Ray<Real> ray_at_offsets(double a, double b) const {
    const double inv_length = 1.0 / std::sqrt(1.0 + a * a + b * b);
    double d[3];
    for (int r = 0; r < 3; ++r) d[r] = (F.f_index[r] + a * F.r_index[r] + b * F.u_index[r]) * inv_length;
    return make_ray<Real>(F.eye_index, d);
  }

  // A tile's pixel rays, made once per tile: a pixel gets local rays from several macro-cells. The column offsets
  // are worked out once per tile (each has a division), giving the same rays as pixel_ray.
  void tile_rays(const PixelRect& rect, Scratch& sc) const {
    sc.ray_rect = rect;
    const int w = rect.x1 - rect.x0;
    sc.rays.resize(static_cast<std::size_t>(w * (rect.y1 - rect.y0)));
    sc.column_offsets.resize(static_cast<std::size_t>(w));
    for (int x = rect.x0; x < rect.x1; ++x) sc.column_offsets[static_cast<std::size_t>(x - rect.x0)] = F.cam.offset_r(x);
    for (int y = rect.y0; y < rect.y1; ++y) {
      const double b = F.cam.offset_u(y);
      Ray<float>* row = &sc.rays[static_cast<std::size_t>((y - rect.y0) * w)];
      for (int i = 0; i < w; ++i) row[i] = ray_at_offsets<float>(sc.column_offsets[static_cast<std::size_t>(i)], b);
    }
  }
  const Ray<float>& tile_ray(const Scratch& sc, int x, int y) const {
    return sc.rays[static_cast<std::size_t>((y - sc.ray_rect.y0) * (sc.ray_rect.x1 - sc.ray_rect.x0) + (x - sc.ray_rect.x0))];
  }

  // ---- one local ray through one macro-cell's trimmed box (section 5) ----
  struct ActiveSurface {
    int index;
    const uint64_t* bits;
    const uint64_t* halves;
    const float* gradients;  // centre gradient per surface cell (with EST)
  };
  enum class Visit { NotNeeded, Hit, Blank };

  // One surface's cell on a local ray: its corners, the intersection and, at a hit, the compositing. False ends the
  // local ray: the pixel is finished, or has this surface composited, so nothing else here is for it.
  template <class Corners>
  [[gnu::always_inline]] bool single_surface_cell(int px, SurfaceRuntime& s, int si, const Ray<float>& ray,
                                                  const int32_t* c, float t_in, float t_out, Corners&& corners,
                                                  bool& any_hit) {
    if (!(t_out > t_in)) return true;
    float cc[8];
    corners(c, cc);
    const CellRay<float> cr{{ray.e[0] - c[0], ray.e[1] - c[1], ray.e[2] - c[2]}, {ray.d[0], ray.d[1], ray.d[2]}};
    const auto t = intersect_cell<float>(cc, s.threshold, cr, t_in, t_out, R.options.intersection);
    if (!t) return true;
    any_hit = true;
    composite(px, s, si, *t, c, ray);
    return false;
  }

  // Returns true when the ray hit anything in this box.
  bool local_ray(int px, const Ray<float>& ray, const IBox& box, int32_t start[3], const Int3& m,
                 const ActiveSurface* act, int nact, const uint64_t* combined) {
    PixelState& p = R.pixels[static_cast<std::size_t>(px)];
    bool any_hit = false;
    // The cell's bit in the macro-cell's masks, stepped along with the walk.
    const int32_t strides[3] = {1, n, n * n};
    const int32_t bit0 = (start[0] - m[0] * n) + n * ((start[1] - m[1] * n) + n * (start[2] - m[2] * n));
    if (nact == 1) {
      // The commonest case, one surface in the macro-cell (everywhere in the wall scene): the surface-cell test and
      // the corners in the loop itself, no per-cell call or bookkeeping (10 % fewer instructions a wall frame than
      // going through surface_cell); the arithmetic is surface_cell's and the conventional caster's.
      const int si = act[0].index;
      if (p.done & (1u << si)) return false;
      SurfaceRuntime& s = R.surfaces[static_cast<std::size_t>(si)];
      auto walk = [&](auto&& corners) {
        walk_cells_indexed(ray, box, start, strides, bit0, [&](const int32_t* c, int32_t bit, float t_in, float t_out) {
          if (!((combined[bit >> 6] >> (bit & 63)) & 1)) return true;
          return single_surface_cell(px, s, si, ray, c, t_in, t_out, corners, any_hit);
        });
      };
      if (!s.tree)
        walk([&](const int32_t* c, float* cc) { sampler.organ_corners(c[0], c[1], c[2], cc); });
      else
        walk([&](const int32_t* c, float* cc) { sampler.corners(&s.view, c[0], c[1], c[2], cc); });
      return any_hit;
    }
    // The hot loop only tests the union of the surfaces' cell masks; everything else is out of line.
    walk_cells_indexed(ray, box, start, strides, bit0, [&](const int32_t* c, int32_t bit, float t_in, float t_out) {
      if (!((combined[bit >> 6] >> (bit & 63)) & 1)) return true;
      return surface_cell(px, p, ray, c, t_in, t_out, bit, act, nact, any_hit);
    });
    return any_hit;
  }

  // Intersects every live surface of cell c and composites the hits in depth order; false ends the local ray. Only
  // for macro-cells with several surfaces: local_ray handles one surface in its own loop.
  [[gnu::noinline]] bool surface_cell(int px, PixelState& p, const Ray<float>& ray, const int32_t* c, float t_in,
                                      float t_out, int bit, const ActiveSurface* act, int nact, bool& any_hit) {
    if (!(t_out > t_in)) return true;
    struct Hit {
      float t;
      int s;
    } hits[Scene::kMaxSurfaces];
    int nh = 0;
    float corners_organ[8];
    bool have_organ = false, live = false;
    for (int i = 0; i < nact; ++i) {
      const ActiveSurface& as = act[i];
      const int si = as.index;
      if (p.done & (1u << si)) continue;
      live = true;
      if (!((as.bits[bit >> 6] >> (bit & 63)) & 1)) continue;
      SurfaceRuntime& s = R.surfaces[static_cast<std::size_t>(si)];
      float cc[8];
      const float* cp = cc;
      if (!s.tree) {
        if (!have_organ) sampler.corners(nullptr, c[0], c[1], c[2], corners_organ);
        have_organ = true;
        cp = corners_organ;
      } else {
        sampler.corners(&s.view, c[0], c[1], c[2], cc);
      }
      CellRay<float> cr{{ray.e[0] - c[0], ray.e[1] - c[1], ray.e[2] - c[2]}, {ray.d[0], ray.d[1], ray.d[2]}};
      const auto t = intersect_cell<float>(cp, s.threshold, cr, t_in, t_out, R.options.intersection);
      if (t) hits[nh++] = {*t, si};
    }
    if (!live) return false;
    if (nh == 0) return true;
    for (int i = 1; i < nh; ++i)  // a handful at most: insertion sort by depth, then surface order
      for (int j = i; j > 0 && (hits[j].t < hits[j - 1].t || (hits[j].t == hits[j - 1].t && hits[j].s < hits[j - 1].s)); --j)
        std::swap(hits[j], hits[j - 1]);
    any_hit = true;
    for (int h = 0; h < nh; ++h)
      if (composite(px, R.surfaces[static_cast<std::size_t>(hits[h].s)], hits[h].s, hits[h].t, c, ray)) return false;
    for (int i = 0; i < nact; ++i)
      if (!(p.done & (1u << act[i].index))) return true;
    return false;
  }

  // ---- the macro-cell: trim, project, rasterize, cast ----
  void macro_cell(const Int3& m, uint32_t mask, const int32_t* cursor, const PixelRect& rect, Scratch& sc,
                  int32_t& open) {
    ActiveSurface act[Scene::kMaxSurfaces];
    CellEntry locals[Scene::kMaxSurfaces];
    const std::size_t words = static_cast<std::size_t>(R.words_per_cell);
    if (sc.bits.size() < words * (Scene::kMaxSurfaces + 1)) sc.bits.resize(words * (Scene::kMaxSurfaces + 1));
    const std::size_t cells_per_macro = static_cast<std::size_t>(n) * static_cast<std::size_t>(n) * static_cast<std::size_t>(n);
    if (sc.halves.size() < cells_per_macro * Scene::kMaxSurfaces) sc.halves.resize(cells_per_macro * Scene::kMaxSurfaces);
    if (R.options.est && sc.gradients.size() < 3 * cells_per_macro * Scene::kMaxSurfaces)
      sc.gradients.resize(3 * cells_per_macro * Scene::kMaxSurfaces);
    int nact = 0;
    const CellEntry* ents[Scene::kMaxSurfaces];
    for (int si = 0; si < static_cast<int>(R.surfaces.size()); ++si) {
      if (!(mask & (1u << si))) continue;
      SurfaceRuntime& s = R.surfaces[static_cast<std::size_t>(si)];
      const std::size_t slot = s.tree ? static_cast<std::size_t>(cursor[si]) : static_cast<std::size_t>(R.octree.levels()[0].linear(m));
      const uint64_t* bits = nullptr;
      const uint64_t* halves = nullptr;
      const float* gradients = nullptr;
      float* tmp_gradients = R.options.est ? sc.gradients.data() + 3 * cells_per_macro * static_cast<std::size_t>(nact) : nullptr;
      const CellEntry* e = entry(s, slot, m, sc.bits.data() + words * static_cast<std::size_t>(nact),
                                 sc.halves.data() + cells_per_macro * static_cast<std::size_t>(nact), tmp_gradients, bits,
                                 halves, gradients, locals[nact]);
      if (e->empty()) {
        mask &= ~(1u << si);
        continue;
      }
      act[nact].bits = bits;
      act[nact].halves = halves;
      act[nact].gradients = gradients;
      act[nact].index = si;
      ents[nact] = e;
      ++nact;
    }
    if (nact == 0) return;
    // The union of the active surfaces' cells, and the box trimmed to it, projected.
    uint64_t* combined = sc.bits.data() + words * static_cast<std::size_t>(Scene::kMaxSurfaces);
    IBox box;
    RasterResult rr = RasterResult::Empty;
    auto trim_and_project = [&] {
      uint8_t lo[3] = {255, 255, 255}, hi[3] = {0, 0, 0};
      for (int i = 0; i < nact; ++i)
        for (int a = 0; a < 3; ++a) {
          lo[a] = std::min(lo[a], ents[i]->lo[a]);
          hi[a] = std::max(hi[a], ents[i]->hi[a]);
        }
      for (std::size_t w = 0; w < words; ++w) {
        uint64_t u = 0;
        for (int i = 0; i < nact; ++i) u |= act[i].bits[w];
        combined[w] = u;
      }
      double blo[3], bhi[3];
      for (int a = 0; a < 3; ++a) {
        box.lo[a] = m[a] * n + lo[a];
        box.hi[a] = m[a] * n + hi[a];
        blo[a] = box.lo[a];
        bhi[a] = box.hi[a];
      }
      rr = rasterize_box(F.proj, F.eye_index, blo, bhi, rect, 1e-3, sc.rows);
      if (rr == RasterResult::Fallback) {  // the eye in or at the box: the whole tile, as lines with no entry face
        for (int y = rect.y0; y < rect.y1; ++y) {
          RowSpans row;
          row.y = y;
          row.count = 1;
          row.spans[0] = {rect.x0, rect.x1, -1, 0};
          sc.rows.push_back(row);
        }
        rr = RasterResult::Clipped;
      }
      if (rr != RasterResult::Empty) grid_bounds(rect, sc);
    };
    ++sc.macro_cells;
    trim_and_project();
    if (rr == RasterResult::Empty) return;
    // Occlusion culling (front to back, so nothing here shows where a pixel is finished): the pixels under the
    // projection (the whole tile when the eye is inside or near the box) that still need surface(s) `which`.
    auto open_under = [&](uint32_t which) { return count_open(sc, sc.gx0, sc.gx0 + sc.gw, sc.gy0, sc.gy0 + sc.gh, which); };
    if (nact > 1) {  // surfaces composited already at every pixel here leave, and with them their cells
      int kept = 0;
      for (int i = 0; i < nact; ++i) {
        if (open_under(1u << act[i].index) == 0) {
          mask &= ~(1u << act[i].index);
          continue;
        }
        act[kept] = act[i];
        ents[kept++] = ents[i];
      }
      if (kept == 0) return;
      if (kept < nact) {
        nact = kept;
        trim_and_project();
        if (rr == RasterResult::Empty) return;
      }
    }
    const int open_pixels = open_under(mask);
    if (open_pixels == 0) return;
    // A pixel's local ray starts at its entry face, or wherever the ray enters the box (traversal.h); false when the
    // pixel needs none.
    auto begin_ray = [&](int x, int y, int face_axis, int face_side, int32_t start[3]) -> bool {
      const int px = y * F.width + x;
      const PixelState& p = R.pixels[static_cast<std::size_t>(px)];
      if (p.terminated || (p.done & mask) == mask) return false;
      if (!local_ray_start(tile_ray(sc, x, y), box, face_axis, face_side, start)) return false;
      ++sc.local_rays;
      ++out.rays[static_cast<std::size_t>(px)];
      return true;
    };
    // After the local ray: the tile's open bits follow what the pixel got. True when it got something (a hit).
    auto end_ray = [&](int x, int y, uint16_t done_before) {
      const PixelState& p = R.pixels[static_cast<std::size_t>(y * F.width + x)];
      if (p.terminated) {
        --open;
        close_pixel(sc, x, y, 0);
      } else if (p.done != done_before) {
        for (uint32_t d = static_cast<uint32_t>(p.done & ~done_before); d; d &= d - 1)
          close_pixel(sc, x, y, 1 + std::countr_zero(d));
        sc.open_dirty = true;
      }
      return p.done != done_before;
    };
    auto cast = [&](int x, int y, int face_axis, int face_side) -> Visit {
      int32_t start[3];
      if (!begin_ray(x, y, face_axis, face_side, start)) return Visit::NotNeeded;
      const int px = y * F.width + x;
      const uint16_t done_before = R.pixels[static_cast<std::size_t>(px)].done;
      const bool hit = local_ray(px, tile_ray(sc, x, y), box, start, m, act, nact, combined);
      end_ray(x, y, done_before);
      return hit ? Visit::Hit : Visit::Blank;
    };
    // A cast changes only its own pixel, so where the order does not matter (without EST; with it, pixels of
    // different lines) the local rays go in packets of eight (packet_walk.h), through the same cells to the same
    // hits. Not for artificial fields, which are sampled out of line anyway.
    bool packets = R.options.packets;
    for (int i = 0; i < nact; ++i) {
      const SurfaceRuntime& s = R.surfaces[static_cast<std::size_t>(act[i].index)];
      packets = packets && (!s.tree || s.view.kind != FieldKind::Volume);
    }
    PacketBatch batch;
    PacketSurface<T, L> surfaces[Scene::kMaxSurfaces];
    if (packets) packet_surfaces(act, nact, surfaces);
    // RecordHits (std::true_type for EST) also notes in batch.hits the lanes whose pixel got something; without EST
    // that would only cost.
    auto flush = [&]<class RecordHits = std::false_type>(RecordHits = {}) {
      // The packet finds its lanes' start cells itself, and says which rays entered the box. Even a packet of one
      // lane costs fewer instructions than the scalar local ray (its root refinement).
      const uint32_t started = trace_packet(batch, box, m, act, surfaces, nact, combined);
      ++sc.ray_packets;
      for (uint32_t b = started; b; b &= b - 1) {
        ++sc.local_rays;
        ++out.rays[static_cast<std::size_t>(batch.px[std::countr_zero(b)])];
      }
      if constexpr (RecordHits::value) {
        batch.hits = 0;
        for (int l = 0; l < batch.count; ++l)
          if (end_ray(batch.x[l], batch.y[l], batch.done_before[l])) batch.hits |= 1u << l;
      } else {
        for (int l = 0; l < batch.count; ++l) end_ray(batch.x[l], batch.y[l], batch.done_before[l]);
      }
      batch.count = 0;
      return started;
    };
    auto enqueue = [&](int x, int y, int face_axis, int face_side, bool flush_full = true) {
      const int px = y * F.width + x;
      const PixelState& p = R.pixels[static_cast<std::size_t>(px)];
      if (p.terminated || (p.done & mask) == mask) return;
      const int l = batch.count;
      batch.lanes[l] = {&tile_ray(sc, x, y), face_axis, face_side};
      batch.x[l] = x;
      batch.y[l] = y;
      batch.px[l] = px;
      batch.done_before[l] = p.done;
      if (++batch.count == kPacketLanes && flush_full) flush();
    };
    int sub = 0;
    if (R.options.footprint) {
      // Far macro-cells project to a few pixels but hold as many surface cells as near ones: there a local ray per
      // open pixel costs less than projecting every (sub-)cell.
      int surface_cells = 0;
      for (std::size_t w = 0; w < words; ++w) surface_cells += std::popcount(combined[w]);
      const double per_cell = static_cast<double>(open_pixels) / surface_cells;
      sub = per_cell < R.options.footprint_min_pixels_per_cell ? 0
            : per_cell < R.options.subcell_min_pixels_per_cell ? 1
                                                               : R.options.footprint_subcells;
      switch (sub) {
        case 0: break;
        case 1: footprint_rows<1>(m, box, act, nact, rr == RasterResult::Clipped, sc); break;
        case 2: footprint_rows<2>(m, box, act, nact, rr == RasterResult::Clipped, sc); break;
        default: footprint_rows<kSubcells>(m, box, act, nact, rr == RasterResult::Clipped, sc); break;
      }
    }
    ScanOrder order = ScanOrder::LeftToRight;
    // EST asked for; est_setup decides whether this macro-cell may use it.
    if (R.options.est && rr == RasterResult::Spans &&
        est_setup(m, box, act, nact, [&] { return nact == 1 ? ents[0]->one_piece : one_piece(combined, n); }, sub != 0,
                  sc, order)) {
      if (packets) {
        // The lanes of the packet being filled; a cast says which lanes' rays entered the box and which of those
        // composited something (a hit).
        auto lanes = est_lanes([&](int x, int y, int axis, int side) { enqueue(x, y, axis, side, false); },
                               [&](uint32_t& hits) {
                                 const uint32_t started = flush(std::true_type{});
                                 hits = batch.hits;
                                 return started;
                               },
                               batch.x, batch.y, batch.count);
        scan_est(order, sub != 0, mask, kPacketLanes, sc, lanes);
      } else {
        int lane_x[1], lane_y[1], count = 0;
        int8_t axis = 0, side = 0;
        auto lanes = est_lanes([&](int x, int y, int a, int sd) {
                                 lane_x[0] = x;
                                 lane_y[0] = y;
                                 axis = static_cast<int8_t>(a);
                                 side = static_cast<int8_t>(sd);
                                 count = 1;
                               },
                               [&](uint32_t& hits) {
                                 count = 0;
                                 const Visit v = cast(lane_x[0], lane_y[0], axis, side);
                                 hits = v == Visit::Hit ? 1u : 0u;
                                 return v == Visit::NotNeeded ? 0u : 1u;
                               },
                               lane_x, lane_y, count);
        scan_est(order, sub != 0, mask, 1, sc, lanes);
      }
    } else if (packets) {
      scan_open_spans(sub != 0, mask, sc, enqueue);
      if (batch.count) flush();
    } else {
      scan_open_spans(sub != 0, mask, sc, cast);
    }
  }

  // Up to eight local rays of one macro-cell, traced together.
  struct PacketBatch {
    PacketLane lanes[kPacketLanes];
    int x[kPacketLanes], y[kPacketLanes], px[kPacketLanes];
    uint16_t done_before[kPacketLanes];
    int count = 0;
    uint32_t hits = 0;  // after a flush: the lanes whose pixel got something
  };
  // The packets' view of the macro-cell's surfaces.
  void packet_surfaces(const ActiveSurface* act, int nact, PacketSurface<T, L>* surfaces) const {
    for (int i = 0; i < nact; ++i) {
      const SurfaceRuntime& s = R.surfaces[static_cast<std::size_t>(act[i].index)];
      PacketSurface<T, L>& ps = surfaces[i];
      ps.mask = act[i].bits;
      ps.iso = s.threshold;
      ps.field.scan = sampler.scan;
      ps.field.sy = sampler.sy;
      ps.field.sz = sampler.sz;
      ps.field.voxels = sampler.size[0] * sampler.size[1] * sampler.size[2];
      if (!s.tree) continue;
      ps.field.object = true;
      ps.field.labels = sampler.labels;
      ps.field.label = s.view.label;
      ps.field.lift = s.view.kind == FieldKind::Lifted ? s.view.offset : 0.0f;
      ps.field.floor = s.view.floor;
    }
  }
  // The rays of `batch` that entered the box, as bits.
  uint32_t trace_packet(PacketBatch& batch, const IBox& box, const Int3& m, const ActiveSurface* act,
                        const PacketSurface<T, L>* surfaces, int nact, const uint64_t* combined) {
    const int32_t origin[3] = {m[0] * n, m[1] * n, m[2] * n}, strides[3] = {1, n, n * n};
    bool any_hit = false;  // the cell visits'; the packet's callers take each pixel's outcome from its state
    const bool roots = R.options.intersection == Intersection::Exact;
    if (nact > 1)
      return walk_packet(
          batch.lanes, batch.count, box, origin, strides, combined, surfaces, nact, false,
          [&](int lane, const int32_t* c, int32_t bit, float t_in, float t_out) {
            PixelState& p = R.pixels[static_cast<std::size_t>(batch.px[lane])];
            return surface_cell(batch.px[lane], p, *batch.lanes[lane].ray, c, t_in, t_out, bit, act, nact, any_hit);
          },
          [](int, const int32_t*, float) {});
    const int si = act[0].index;
    SurfaceRuntime& s = R.surfaces[static_cast<std::size_t>(si)];
    auto trace = [&](auto&& corners) {
      return walk_packet(
          batch.lanes, batch.count, box, origin, strides, combined, surfaces, 1, roots,
          [&](int lane, const int32_t* c, int32_t, float t_in, float t_out) {
            return single_surface_cell(batch.px[lane], s, si, *batch.lanes[lane].ray, c, t_in, t_out, corners, any_hit);
          },
          [&](int lane, const int32_t* c, float t) { composite(batch.px[lane], s, si, t, c, *batch.lanes[lane].ray); });
    };
    if (!s.tree) return trace([&](const int32_t* c, float* cc) { sampler.organ_corners(c[0], c[1], c[2], cc); });
    return trace([&](const int32_t* c, float* cc) { sampler.corners(&s.view, c[0], c[1], c[2], cc); });
  }

  // ---- the tile's open pixels, per surface ----
  static void reset_open(const PixelRect& rect, int surfaces, Scratch& sc) {
    const int w = rect.x1 - rect.x0, h = rect.y1 - rect.y0;
    sc.open_words = (w + 63) / 64;
    sc.open_surfaces = surfaces;
    sc.open_plane = static_cast<std::size_t>(sc.open_words) * static_cast<std::size_t>(h);
    sc.open_bits.assign(sc.open_plane * static_cast<std::size_t>(surfaces + 1), ~uint64_t{0});
    if (w % 64)
      for (std::size_t plane = 0; plane < sc.open_bits.size(); plane += sc.open_plane)
        for (int y = 0; y < h; ++y)
          sc.open_bits[plane + static_cast<std::size_t>(y * sc.open_words + sc.open_words - 1)] = (uint64_t{1} << (w % 64)) - 1;
    sc.open_mask = (1u << surfaces) - 1;
    sc.open_dirty = false;
  }
  // Clears pixel (x, y) in plane `plane` (0: terminated; 1 + s: surface s composited).
  static void close_pixel(Scratch& sc, int x, int y, int plane) {
    const int lx = x - sc.ray_rect.x0, ly = y - sc.ray_rect.y0;
    sc.open_bits[sc.open_plane * static_cast<std::size_t>(plane) + static_cast<std::size_t>(ly * sc.open_words + lx / 64)] &=
        ~(uint64_t{1} << (lx % 64));
  }
  // The pixels of open word `at` (row-major, plane 0) that still need one of `surfaces`.
  static uint64_t open_word(const Scratch& sc, std::size_t at, uint32_t surfaces) {
    uint64_t need = 0;
    for (uint32_t s = surfaces; s; s &= s - 1)
      need |= sc.open_bits[sc.open_plane * static_cast<std::size_t>(1 + std::countr_zero(s)) + at];
    return sc.open_bits[at] & need;
  }
  // The bits of row word w that lie in [x0, x1) (tile columns, x0 < x1).
  static uint64_t word_range(int w, int x0, int x1) {
    uint64_t bits = ~uint64_t{0};
    if (w == x0 / 64) bits &= ~uint64_t{0} << (x0 % 64);
    if (w == (x1 - 1) / 64 && x1 % 64) bits &= (uint64_t{1} << (x1 % 64)) - 1;
    return bits;
  }
  // How many pixels of [x0, x1) x [y0, y1) (screen pixels, clipped to the tile) still need one of `surfaces`, or
  // `enough` once that many are found.
  static int count_open(const Scratch& sc, int x0, int x1, int y0, int y1, uint32_t surfaces,
                        int enough = std::numeric_limits<int>::max()) {
    const PixelRect& t = sc.ray_rect;
    x0 = std::max(x0, t.x0) - t.x0;
    x1 = std::min(x1, t.x1) - t.x0;
    y0 = std::max(y0, t.y0) - t.y0;
    y1 = std::min(y1, t.y1) - t.y0;
    if (x0 >= x1 || y0 >= y1 || !surfaces) return 0;
    const int w0 = x0 / 64, w1 = (x1 - 1) / 64;
    int count = 0;
    for (int y = y0; y < y1; ++y)
      for (int w = w0; w <= w1; ++w) {
        const uint64_t bits = open_word(sc, static_cast<std::size_t>(y * sc.open_words + w), surfaces) & word_range(w, x0, x1);
        count += std::popcount(bits);
        if (count >= enough) return count;
      }
    return count;
  }
  // Drops from open_mask the surfaces that no pixel of the tile needs any more.
  static void update_open_mask(Scratch& sc) {
    sc.open_dirty = false;
    for (uint32_t s = sc.open_mask; s; s &= s - 1) {
      const uint32_t one = s & (~s + 1);
      bool needed = false;
      for (std::size_t at = 0; at < sc.open_plane && !needed; ++at) needed = open_word(sc, at, one) != 0;
      if (!needed) sc.open_mask &= ~one;
    }
  }

  // The bounding rows and columns of the projection within the tile: the grid of build_grid().
  static void grid_bounds(const PixelRect& rect, Scratch& sc) {
    int gx0 = rect.x1, gx1 = rect.x0;
    for (const RowSpans& row : sc.rows) {
      gx0 = std::min(gx0, row.spans[0].x_begin);
      gx1 = std::max(gx1, row.spans[row.count - 1].x_end);
    }
    sc.gx0 = gx0;
    sc.gy0 = sc.rows.front().y;
    sc.gw = gx1 - gx0;
    sc.gh = sc.rows.back().y + 1 - sc.gy0;
  }

  // Every point of cell [c, c + 1] lies in front of the eye, where subcell_rects can project it: the camera depth is
  // linear, so its least value over the cell is at the corner that each axis's coefficient points away from.
  bool in_front_of_eye(const int32_t c[3]) const {
    const double* m = F.proj.m;
    double z = m[6] * c[0] + m[7] * c[1] + m[8] * c[2] + F.proj.b[2];
    for (int a = 0; a < 3; ++a) z += std::min(0.0, m[6 + a]);
    return z > kNearEyeDepth;
  }

  // A local ray can only hit the surface where the trilinear interpolant straddles the threshold, so pixels outside
  // the projections of such places need no local ray in this macro-cell. Exact, unlike EST: each surface cell is
  // split into kSubcells^3 sub-cells (straddling_subcells, cached with the cell mask), and only the straddling
  // ones are projected, each as the rectangle around its 8 projected corners. Finer sub-cells shrink the
  // footprint's overhang around a sheet seen at an angle in proportion.
  // The cached kSubcells^3 mask coarsened to S^3 sub-cells: a coarse sub-cell straddles exactly when one of the
  // fine ones inside it does (they tile it, and the interpolant is continuous).
  template <int S>
  static uint64_t coarsen_subcells(uint64_t fine) {
    if constexpr (S == kSubcells) {
      return fine;
    } else {
      constexpr int r = kSubcells / S;
      uint64_t coarse = 0;
      for (; fine; fine &= fine - 1) {
        const int f = std::countr_zero(fine);
        const int cx = (f % kSubcells) / r, cy = (f / kSubcells % kSubcells) / r, cz = (f / (kSubcells * kSubcells)) / r;
        coarse |= uint64_t{1} << (cx + S * (cy + S * cz));
      }
      return coarse;
    }
  }

  // `crosses`: the box crosses the eye plane, so some of its cells may too; such a cell counts with its own
  // projection's part in front of the eye (rasterize_box), or the whole grid when it holds the eye.
  template <int S>
  void footprint_rows(const Int3& m, const IBox& box, const ActiveSurface* act, int nact, bool crosses, Scratch& sc) {
    // Per grid row, the hull [row_lo, row_hi] of the (sub-)cell rectangles on it: a superset of their union, so still
    // exact, and two stores per row and rectangle instead of filling every pixel of heavily overlapping rectangles.
    sc.row_lo.assign(static_cast<std::size_t>(sc.gh), sc.gw);
    sc.row_hi.assign(static_cast<std::size_t>(sc.gh), -1);
    auto add_rect = [&](int px0, int px1, int py0, int py1) {
      if (px0 > px1) return;
      for (int py = py0; py <= py1; ++py) {
        sc.row_lo[static_cast<std::size_t>(py)] = std::min(sc.row_lo[static_cast<std::size_t>(py)], px0);
        sc.row_hi[static_cast<std::size_t>(py)] = std::max(sc.row_hi[static_cast<std::size_t>(py)], px1);
      }
    };
    const int32_t ox = m[0] * n, oy = m[1] * n, oz = m[2] * n;
    constexpr float margin = 1e-3f;
    // The cell's whole sub-cell lattice is projected and every rectangle made at once (footprint.h).
    SubcellRects<S> rects;
    for (int32_t z = box.lo[2]; z < box.hi[2]; ++z)
      for (int32_t y = box.lo[1]; y < box.hi[1]; ++y)
        for (int32_t x = box.lo[0]; x < box.hi[0]; ++x) {
          const int bit = (x - ox) + n * ((y - oy) + n * (z - oz));
          uint64_t subs = 0;
          if constexpr (S == 1) {  // the cell itself; no sub-cell masks are made for this setting
            for (int i = 0; i < nact && !subs; ++i) subs = (act[i].bits[bit >> 6] >> (bit & 63)) & 1;
          } else {
            for (int i = 0; i < nact; ++i)
              if ((act[i].bits[bit >> 6] >> (bit & 63)) & 1) subs |= act[i].halves[bit];
            subs = coarsen_subcells<S>(subs);
          }
          if (!subs) continue;
          const int32_t cell[3] = {x, y, z};
          if (crosses && !in_front_of_eye(cell)) {
            const double lo[3] = {double(x), double(y), double(z)}, hi[3] = {x + 1.0, y + 1.0, z + 1.0};
            const PixelRect grid{sc.gx0, sc.gy0, sc.gx0 + sc.gw, sc.gy0 + sc.gh};
            const RasterResult cr = rasterize_box(F.proj, F.eye_index, lo, hi, grid, margin, sc.cell_rows);
            if (cr == RasterResult::Fallback) {
              add_rect(0, sc.gw - 1, 0, sc.gh - 1);
            } else {
              for (const RowSpans& row : sc.cell_rows)
                for (int k = 0; k < row.count; ++k)
                  add_rect(row.spans[k].x_begin - sc.gx0, row.spans[k].x_end - 1 - sc.gx0, row.y - sc.gy0, row.y - sc.gy0);
            }
            continue;
          }
          subcell_rects<S>(F.proj, cell, margin, sc.gx0, sc.gy0, sc.gw, sc.gh, rects);
          for (; subs; subs &= subs - 1) {
            const int h = std::countr_zero(subs);
            const int at = SubcellRects<S>::at(h % S, (h / S) % S, h / (S * S));
            add_rect(rects.x0[at], rects.x1[at], rects.y0[at], rects.y1[at]);
          }
        }
  }

  // ---- early scan line termination (section 5.2; criteria in est.h) ----
  // Decides the scan order and the critical region of a macro-cell; false when EST must not be used in it.
  // is_one_piece() is asked only once the cheap pixel gate has passed: with several surfaces it is a flood fill.
  template <class IsOnePiece>
  bool est_setup(const Int3& m, const IBox& box, const ActiveSurface* act, int nact, IsOnePiece&& is_one_piece,
                 bool footprint, Scratch& sc, ScanOrder& order) {
    const EstParameters prm;
    sc.critical.clear();
    int64_t surface_cells = 0;
    for (int i = 0; i < nact; ++i)
      for (int wi = 0; wi < R.words_per_cell; ++wi) surface_cells += std::popcount(act[i].bits[wi]);
    const double min_pixels = R.options.est_min_pixels_per_cell * static_cast<double>(surface_cells);
    // The projection's bounding grid holds at least its pixels: most far macro-cells fail the gate on it alone.
    if (static_cast<double>(sc.gw) * static_cast<double>(sc.gh) < min_pixels) return false;
    int64_t pixels = 0;
    for (const RowSpans& row : sc.rows) {
      int lo, hi;
      if (!row_limits(sc, row, footprint, lo, hi)) continue;
      for (int k = 0; k < row.count; ++k) pixels += std::max(0, std::min(row.spans[k].x_end, hi) - std::max(row.spans[k].x_begin, lo));
    }
    if (static_cast<double>(pixels) < min_pixels) return false;
    if (!is_one_piece()) return false;  // several sheets
    double sum[3] = {0, 0, 0};
    int count = 0;
    struct CellNormal {
      int32_t c[3];
      double n[3];
    };
    CellNormal cells_n[64];
    int ncells = 0;
    bool overflow = false;
    const int32_t ox = m[0] * n, oy = m[1] * n, oz = m[2] * n;
    // Normals and view directions are compared in camera space: an index-space gradient's camera components are its
    // dot products with the camera's axes in index space (the world normal is w2i^T g, and r, u, f are orthonormal).
    auto camera_normal = [&](const float* g, double nc[3]) {
      nc[0] = F.r_index[0] * g[0] + F.r_index[1] * g[1] + F.r_index[2] * g[2];
      nc[1] = F.u_index[0] * g[0] + F.u_index[1] * g[1] + F.u_index[2] * g[2];
      nc[2] = F.f_index[0] * g[0] + F.f_index[1] * g[1] + F.f_index[2] * g[2];
    };
    // Each surface's cells in the order of their bits (x fastest), all inside the box trimmed to them.
    auto for_each_cell = [&](const ActiveSurface& a, auto&& f) {
      for (int wi = 0; wi < R.words_per_cell; ++wi)
        for (uint64_t b = a.bits[wi]; b; b &= b - 1) {
          const int bit = 64 * wi + std::countr_zero(b);
          if (!f(bit, ox + bit % n, oy + (bit / n) % n, oz + bit / (n * n))) return false;
        }
      return true;
    };
    for (int i = 0; i < nact; ++i) {
      const bool ok = for_each_cell(act[i], [&](int bit, int32_t x, int32_t y, int32_t z) {
        double nc[3];
        camera_normal(act[i].gradients + 3 * bit, nc);
        const double len = std::sqrt(nc[0] * nc[0] + nc[1] * nc[1] + nc[2] * nc[2]);
        if (!(len > 0)) return false;  // no normal to judge by: no EST here
        for (int b = 0; b < 3; ++b) nc[b] /= len;
        // Orient each normal away from the eye so that sheets seen from either side compare alike.
        const double cc[3] = {x + 0.5, y + 0.5, z + 0.5};
        double v[3];
        F.proj.to_camera(cc, v);
        const double vl = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
        double ndv = (nc[0] * v[0] + nc[1] * v[1] + nc[2] * v[2]) / vl;
        if (ndv < 0) {
          for (double& q : nc) q = -q;
          ndv = -ndv;
        }
        for (int b = 0; b < 3; ++b) sum[b] += nc[b];
        ++count;
        if (ncells < 64) {
          cells_n[ncells++] = {{x, y, z}, {nc[0], nc[1], nc[2]}};
        } else {
          overflow = true;
        }
        return !(ndv < prm.grazing_cos) || add_critical(x, y, z, sc, prm);
      });
      if (!ok) return false;
    }
    if (count == 0) return false;
    const double sl = std::sqrt(sum[0] * sum[0] + sum[1] * sum[1] + sum[2] * sum[2]);
    if (sl < prm.coherence * count) return false;
    const double mean[3] = {sum[0] / sl, sum[1] / sl, sum[2] / sl};
    if (overflow) {
      // Large macro-cells: check the deviation in a second pass over all surface cells.
      for (int i = 0; i < nact; ++i) {
        const bool ok = for_each_cell(act[i], [&](int bit, int32_t x, int32_t y, int32_t z) {
          double nc[3];
          camera_normal(act[i].gradients + 3 * bit, nc);
          const double len = std::sqrt(nc[0] * nc[0] + nc[1] * nc[1] + nc[2] * nc[2]);
          const double d = std::abs(nc[0] * mean[0] + nc[1] * mean[1] + nc[2] * mean[2]) / len;
          return !(d < prm.deviation_cos) || add_critical(x, y, z, sc, prm);
        });
        if (!ok) return false;
      }
    } else {
      for (int i = 0; i < ncells; ++i) {
        const double d = cells_n[i].n[0] * mean[0] + cells_n[i].n[1] * mean[1] + cells_n[i].n[2] * mean[2];
        if (d < prm.deviation_cos && !add_critical(cells_n[i].c[0], cells_n[i].c[1], cells_n[i].c[2], sc, prm)) return false;
      }
    }
    // The screen direction from the foot of the perpendicular (the direction `mean` from the eye) to the box.
    const double bc[3] = {0.5 * (box.lo[0] + box.hi[0]), 0.5 * (box.lo[1] + box.hi[1]), 0.5 * (box.lo[2] + box.hi[2])};
    double cam_box[3];
    F.proj.to_camera(bc, cam_box);
    if (cam_box[2] <= 0) return false;
    double dx, dy;
    const double bx = F.proj.screen_x(cam_box), by = F.proj.screen_y(cam_box);
    if (mean[2] > 1e-3) {  // `mean` is in camera space: its point one unit from the eye is the foot's direction
      dx = bx - F.proj.screen_x(mean);
      dy = by - F.proj.screen_y(mean);
    } else {  // the foot lies behind the eye: the sheet recedes against its normal's screen direction
      dx = -mean[0];
      dy = mean[1];
    }
    order = scan_order_from(dx, dy);
    return true;
  }

  bool add_critical(int32_t x, int32_t y, int32_t z, Scratch& sc, const EstParameters& prm) {
    if (static_cast<int>(sc.critical.size()) >= prm.max_critical_rects) return false;
    Scratch::Rect r{1e300, 1e300, -1e300, -1e300};
    // The corners from the lowest one by the projection's columns (index axes in camera space).
    const double p0[3] = {double(x), double(y), double(z)};
    double c0[3];
    F.proj.to_camera(p0, c0);
    const double* m = F.proj.m;
    for (int k = 0; k < 8; ++k) {
      double c[3] = {c0[0], c0[1], c0[2]};
      for (int a = 0; a < 3; ++a)
        if ((k >> a) & 1)
          for (int row = 0; row < 3; ++row) c[row] += m[3 * row + a];
      if (c[2] <= 1e-6) return false;
      const double sx = F.proj.screen_x(c), sy = F.proj.screen_y(c);
      r.x0 = std::min(r.x0, sx);
      r.y0 = std::min(r.y0, sy);
      r.x1 = std::max(r.x1, sx);
      r.y1 = std::max(r.y1, sy);
    }
    // One pixel of slack on every side: a pixel whose centre is near the cell's projection is treated as inside.
    sc.critical.push_back({r.x0 - 1, r.y0 - 1, r.x1 + 1, r.y1 + 1});
    return true;
  }

  // The columns [lo, hi) (screen pixels) of `row` that the footprint rows of footprint_rows() leave (the grid's
  // columns without a footprint); false when none.
  static bool row_limits(const Scratch& sc, const RowSpans& row, bool footprint, int& lo, int& hi) {
    lo = sc.gx0;
    hi = sc.gx0 + sc.gw;
    if (footprint) {
      const std::size_t gy = static_cast<std::size_t>(row.y - sc.gy0);
      lo = sc.gx0 + sc.row_lo[gy];
      hi = sc.gx0 + sc.row_hi[gy] + 1;
    }
    return lo < hi;
  }

  // Calls f(span, w, bits) for each word w of the tile's row `row` holding pixels of a span (cut to the footprint
  // rows when `footprint`) that still need one of `surfaces`, as bits of tile columns; spans and words from the
  // right when `reverse`. A cast only changes its own pixel's bits, so a word read before its first cast stays
  // right for the rest.
  template <class F>
  static void open_words_of_row(const Scratch& sc, const RowSpans& row, bool footprint, uint32_t surfaces, bool reverse,
                                F&& f) {
    int lo, hi;
    if (!row_limits(sc, row, footprint, lo, hi)) return;
    const PixelRect& tile = sc.ray_rect;
    const std::size_t line = static_cast<std::size_t>((row.y - tile.y0) * sc.open_words);
    for (int kk = 0; kk < row.count; ++kk) {
      const Span& span = row.spans[reverse ? row.count - 1 - kk : kk];
      const int x0 = std::max(span.x_begin, lo) - tile.x0, x1 = std::min(span.x_end, hi) - tile.x0;
      if (x0 >= x1) continue;
      const int w0 = x0 / 64, w1 = (x1 - 1) / 64;
      for (int i = 0; i <= w1 - w0; ++i) {
        const int w = reverse ? w1 - i : w0 + i;
        if (const uint64_t bits = open_word(sc, line + static_cast<std::size_t>(w), surfaces) & word_range(w, x0, x1))
          f(span, w, bits);
      }
    }
  }

  // Without EST every pixel of the projection is cast, in any order: straight from the raster's spans, cut to the
  // footprint rows when `footprint`, and only where the tile's open bits say a pixel still needs one of `surfaces`
  // (a macro-cell's projection mostly lies over pixels finished in front of it).
  template <class Cast>
  static void scan_open_spans(bool footprint, uint32_t surfaces, const Scratch& sc, Cast&& cast) {
    for (const RowSpans& row : sc.rows)
      open_words_of_row(sc, row, footprint, surfaces, false, [&](const Span& span, int w, uint64_t bits) {
        for (; bits; bits &= bits - 1)
          cast(sc.ray_rect.x0 + 64 * w + std::countr_zero(bits), row.y, static_cast<int>(span.axis), static_cast<int>(span.side));
      });
  }

  // The lanes EST fills and casts: add(x, y, axis, side) puts a pixel in the next lane (or nowhere, if the pixel
  // needs no ray after all), count lanes are filled, and cast(hits) casts them and returns the lanes whose rays
  // entered the box, with `hits` set to those that composited something; x and y give each lane's pixel.
  template <class Add, class Cast>
  struct EstLanes {
    Add add;
    Cast cast;
    const int* x;
    const int* y;
    const int& count;
  };
  // Spelled out: clang before 17 deduces no template arguments for an aggregate (the fuzzers are built with clang).
  template <class Add, class Cast>
  static EstLanes<Add, Cast> est_lanes(Add add, Cast cast, const int* x, const int* y, const int& count) {
    return {std::move(add), std::move(cast), x, y, count};
  }

  // EST's scan (section 5.2): the projection's open pixels line by line in `order`; a line stops at a blank pixel
  // outside the critical region once it has had a hit, and hole recovery then revisits skipped pixels next to hits.
  // Pixels no surface needs any more are neither cast nor counted: they cannot hit, so they neither start a line's
  // hits nor stop it. The open pixels stream row after row, as without EST, through lanes of `batch_lanes` (a
  // packet, or one ray at a time): every order reads the raster's spans and the open bits word by word, as
  // scan_open_spans() does, and a row's pixels share packets with the next row's. A line learns its pixels'
  // outcomes only when their packet is cast, so it stops up to batch_lanes - 1 pixels late, and those pixels are
  // cast rather than skipped; in exchange the packets stay as full as without EST, and each pixel EST skips takes a
  // lane off the frame's packets. With one lane this is the line-by-line scan of the paper exactly.
  template <class Lanes>
  void scan_est(ScanOrder order, bool footprint, uint32_t surfaces, int batch_lanes, Scratch& sc, Lanes& lanes) {
    const PixelRect& tile = sc.ray_rect;
    const int words = sc.open_words;
    const std::size_t grid_words = static_cast<std::size_t>(sc.gh) * static_cast<std::size_t>(words);
    const bool record = R.options.hole_fill, after_hit = R.options.est_after_hit;
    // The planes of open_bits a hit here can clear: plane 0 (a finished pixel) and those of `surfaces`.
    int planes[1 + Scene::kMaxSurfaces], nplanes = 0;
    planes[nplanes++] = 0;
    for (uint32_t m = surfaces; m; m &= m - 1) planes[nplanes++] = 1 + std::countr_zero(m);
    const std::size_t first_word = static_cast<std::size_t>((sc.gy0 - tile.y0) * words);
    if (record) {
      sc.est_hit.resize(grid_words);  // update_hits() writes it whole before recovery first reads it
      sc.est_skipped.assign(grid_words, 0);
      sc.est_open_before.resize(grid_words * static_cast<std::size_t>(nplanes));
      for (int p = 0; p < nplanes; ++p)
        std::copy_n(sc.open_bits.begin() + static_cast<std::ptrdiff_t>(sc.open_plane * static_cast<std::size_t>(planes[p]) + first_word),
                    grid_words, sc.est_open_before.begin() + static_cast<std::ptrdiff_t>(grid_words * static_cast<std::size_t>(p)));
    }
    // est_hit from the open bits: the pixels of the projection whose bit an EST cast has cleared in any plane.
    auto update_hits = [&] {
      for (std::size_t at = 0; at < grid_words; ++at) {
        uint64_t hit = 0;
        for (int p = 0; p < nplanes; ++p)
          hit |= sc.est_open_before[grid_words * static_cast<std::size_t>(p) + at] &
                 ~sc.open_bits[sc.open_plane * static_cast<std::size_t>(planes[p]) + first_word + at];
        sc.est_hit[at] = hit;
      }
    };
    const bool rows = order == ScanOrder::LeftToRight || order == ScanOrder::RightToLeft;
    const bool forward = order == ScanOrder::LeftToRight || order == ScanOrder::TopToBottom;
    // A line may stop at pixel (x, y) only when no critical cell's projection lies on the rest of the line: the part
    // of the surface EST could miss lies beyond a silhouette, and the blank pixel before it is outside the
    // silhouette's own cells (a fold seen edge-on, whose far layer starts a few pixels further on).
    auto critical_ahead = [&](int x, int y) {
      const double cx = x + 0.5, cy = y + 0.5;
      for (const auto& r : sc.critical) {
        if (rows ? (cy < r.y0 || cy > r.y1) : (cx < r.x0 || cx > r.x1)) continue;
        const double at = rows ? cx : cy, lo = rows ? r.x0 : r.y0, hi = rows ? r.x1 : r.y1;
        if (forward ? hi >= at : lo <= at) return true;
      }
      return false;
    };
    // A line stops at a blank pixel with no critical cell ahead once it has had a hit: blanks before the first hit
    // are where the line enters the projection beside the sheet, not past it.
    bool any_hit = false, any_skipped = false;
    auto skip = [&](std::size_t at, uint64_t bits) {
      if (!record || !bits) return;
      sc.est_skipped[at] |= bits;
      any_skipped = true;
    };
    // Casts the filled lanes; returns the lanes that hit, and the blank ones through `blank`.
    auto cast_lanes = [&](uint32_t& blank) {
      uint32_t hits = 0;
      const uint32_t started = lanes.cast(hits);
      blank = started & ~hits;
      if (hits) any_hit = true;
      return hits;
    };
    if (rows) {
      // Only the row the stream is in when a packet fills has pixels left, so only it decides whether to stop: when
      // a blank pixel it may stop at follows its last hit. Its lanes are the packet's last ones, from `first`.
      bool row_hit = false, row_stopped = false;
      int first = 0;
      auto cast_row = [&] {
        uint32_t blank;
        const uint32_t hits = cast_lanes(blank);
        const uint32_t mine = ~((1u << first) - 1);
        first = 0;
        uint32_t after = mine;
        if (const uint32_t h = hits & mine) {
          row_hit = true;
          after = ~((2u << (31 - std::countl_zero(h))) - 1);
        }
        const uint32_t candidates = blank & mine & after;
        if (!candidates || (after_hit && !row_hit)) return;
        // The last candidate: a critical cell ahead of it is ahead of the earlier ones too.
        const int l = 31 - std::countl_zero(candidates);
        row_stopped = !critical_ahead(lanes.x[l], lanes.y[l]);
      };
      for (const RowSpans& row : sc.rows) {
        const std::size_t at = static_cast<std::size_t>((row.y - sc.gy0) * words);
        row_hit = row_stopped = false;
        first = lanes.count;
        open_words_of_row(sc, row, footprint, surfaces, !forward, [&](const Span& span, int w, uint64_t bits) {
          if (row_stopped) return skip(at + static_cast<std::size_t>(w), bits);
          while (bits) {
            const int b = forward ? std::countr_zero(bits) : 63 - std::countl_zero(bits);
            bits &= ~(uint64_t{1} << b);
            lanes.add(tile.x0 + 64 * w + b, row.y, span.axis, span.side);
            if (lanes.count == batch_lanes) {
              cast_row();
              if (row_stopped) return skip(at + static_cast<std::size_t>(w), bits);
            }
          }
        });
      }
      if (lanes.count) cast_row();
    } else {
      // Each column is a line, with a hit and a stop bit per column. A pixel is cast unless its column had stopped
      // when the pixel joined its packet, so a packet may hold a column's pixels of two rows, and a stop there is
      // again noticed late, never early.
      sc.column_hit.assign(static_cast<std::size_t>(words), 0);
      sc.column_stopped.assign(static_cast<std::size_t>(words), 0);
      auto cast_columns = [&] {
        const int count = lanes.count;
        uint32_t blank;
        const uint32_t hits = cast_lanes(blank);
        for (int l = 0; l < count; ++l) {
          if (!(((hits | blank) >> l) & 1)) continue;
          const int lx = lanes.x[l] - tile.x0;
          const uint64_t bit = uint64_t{1} << (lx & 63);
          uint64_t& column_hit = sc.column_hit[static_cast<std::size_t>(lx >> 6)];
          uint64_t& column_stopped = sc.column_stopped[static_cast<std::size_t>(lx >> 6)];
          if ((hits >> l) & 1) {
            column_hit |= bit;
            column_stopped &= ~bit;  // a hit after a stop noticed late: the line goes on, as a line cast alone would
          } else if (((column_hit & bit) || !after_hit) && !(column_stopped & bit) &&
                     !critical_ahead(lanes.x[l], lanes.y[l])) {
            column_stopped |= bit;
          }
        }
      };
      for (std::size_t ri = 0; ri < sc.rows.size(); ++ri) {
        const RowSpans& row = sc.rows[forward ? ri : sc.rows.size() - 1 - ri];
        const std::size_t at = static_cast<std::size_t>((row.y - sc.gy0) * words);
        open_words_of_row(sc, row, footprint, surfaces, false, [&](const Span& span, int w, uint64_t bits) {
          const uint64_t& stopped = sc.column_stopped[static_cast<std::size_t>(w)];
          skip(at + static_cast<std::size_t>(w), bits & stopped);
          for (bits &= ~stopped; bits; bits &= bits - 1) {
            lanes.add(tile.x0 + 64 * w + std::countr_zero(bits), row.y, span.axis, span.side);
            if (lanes.count == batch_lanes) {
              cast_columns();
              const uint64_t later = bits & (bits - 1);  // the word's pixels not yet in a packet
              skip(at + static_cast<std::size_t>(w), later & stopped);
              bits &= ~(later & stopped);
            }
          }
        });
      }
      if (lanes.count) cast_columns();
    }
    if (!record || !any_skipped) return;
    // Hole recovery: a pixel EST skipped next to one that hit this macro-cell may hide a hit of its own. Casting
    // such pixels, and again those next to every recovered hit until no new hit appears, finds each missed region
    // connected to a hit; each round's pixels go in packets. Under the first-blank rule a macro-cell without a
    // single hit may have stopped every line before its sheet: nothing to grow from, so its skipped pixels are all
    // cast.
    if (!any_hit && after_hit) return;
    sc.row_of.assign(static_cast<std::size_t>(sc.gh), -1);
    for (std::size_t ri = 0; ri < sc.rows.size(); ++ri) sc.row_of[static_cast<std::size_t>(sc.rows[ri].y - sc.gy0)] = static_cast<int>(ri);
    const bool everything = !any_hit;
    std::vector<Scratch::PixelRef>& round = sc.est_pixels;
    for (bool grew = true; grew;) {
      grew = false;
      if (!everything) update_hits();
      round.clear();
      for (int gy = 0; gy < sc.gh; ++gy)
        for (int w = 0; w < words; ++w) {
          const std::size_t at = static_cast<std::size_t>(gy * words + w);
          const uint64_t skipped = sc.est_skipped[at];
          if (!skipped) continue;
          uint64_t near = ~uint64_t{0};
          if (!everything) {  // the 8-neighbourhood of the hits
            near = 0;
            for (int r = std::max(0, gy - 1); r <= std::min(sc.gh - 1, gy + 1); ++r) {
              const std::size_t rat = static_cast<std::size_t>(r * words + w);
              const uint64_t h = sc.est_hit[rat];
              near |= h | (h << 1) | (h >> 1);
              if (w > 0) near |= sc.est_hit[rat - 1] >> 63;
              if (w + 1 < words) near |= sc.est_hit[rat + 1] << 63;
            }
          }
          uint64_t c = skipped & near;
          if (!c) continue;
          sc.est_skipped[at] &= ~c;
          const RowSpans& row = sc.rows[static_cast<std::size_t>(sc.row_of[static_cast<std::size_t>(gy)])];
          for (int k = 0; c; c &= c - 1) {
            const int x = tile.x0 + 64 * w + std::countr_zero(c);
            while (k + 1 < row.count && x >= row.spans[k].x_end) ++k;
            round.push_back({x, row.y, row.spans[k].axis, row.spans[k].side});
          }
        }
      sc.holes_detected += static_cast<int64_t>(round.size());
      auto recover = [&] {
        uint32_t blank;
        if (const uint32_t hits = cast_lanes(blank)) {
          sc.holes_filled += std::popcount(hits);
          grew = true;
        }
      };
      for (const Scratch::PixelRef& px : round) {
        lanes.add(px.x, px.y, px.axis, px.side);
        if (lanes.count == batch_lanes) recover();
      }
      if (lanes.count) recover();
    }
  }

  // ---- octree traversal per tile, front to back, culled by the tile's frustum (section 5) ----
  struct Plane {
    double n[3], d;
  };

  void traverse(int level, const Int3& c, uint32_t mask, const int32_t* parent_cursor, const Plane* planes,
                const PixelRect& rect, Scratch& sc, int32_t& open) {
    // Surfaces that every pixel of the tile has finished with (a semi-transparent wall composited everywhere, say)
    // leave the traversal: their macro-cells are not even projected.
    if (sc.open_dirty) update_open_mask(sc);
    mask &= sc.open_mask;
    if (open <= 0 || !mask) return;
    const CellBox cb = R.octree.node_cells(level, c);
    if (cb.empty()) return;
    // Frustum culling: the box entirely behind one of the tile's planes.
    const double cx[3] = {0.5 * (cb.lo[0] + cb.hi[0]), 0.5 * (cb.lo[1] + cb.hi[1]), 0.5 * (cb.lo[2] + cb.hi[2])};
    const double hx[3] = {0.5 * (cb.hi[0] - cb.lo[0]), 0.5 * (cb.hi[1] - cb.lo[1]), 0.5 * (cb.hi[2] - cb.lo[2])};
    for (int p = 0; p < 5; ++p) {
      const Plane& pl = planes[p];
      const double dist = pl.n[0] * cx[0] + pl.n[1] * cx[1] + pl.n[2] * cx[2] + pl.d;
      const double rad = std::abs(pl.n[0]) * hx[0] + std::abs(pl.n[1]) * hx[1] + std::abs(pl.n[2]) * hx[2];
      if (dist + rad < 0) return;
    }
    const auto& lv = R.octree.levels()[static_cast<std::size_t>(level)];
    const int64_t node = lv.offset + lv.linear(c);
    const float omin = static_cast<float>(organ_ranges[2 * node]), omax = static_cast<float>(organ_ranges[2 * node + 1]);
    int32_t cursor[Scene::kMaxSurfaces];
    for (int si = 0; si < static_cast<int>(R.surfaces.size()); ++si) {
      if (!(mask & (1u << si))) continue;
      const SurfaceRuntime& s = R.surfaces[static_cast<std::size_t>(si)];
      bool active;
      if (!s.tree) {
        active = omin <= s.threshold && s.threshold < omax;
      } else {
        cursor[si] = parent_cursor[si];
        const ObjectNode& on = s.tree->nodes[static_cast<std::size_t>(cursor[si])];
        active = on.min <= s.threshold && s.threshold < on.max;
      }
      if (!active) mask &= ~(1u << si);
    }
    if (!mask) return;
    if (!open_under_node(cb, mask, sc)) return;
    if (level == 0) {
      macro_cell(c, mask, cursor, rect, sc, open);
      return;
    }
    const int32_t half = n << (level - 1);
    int eye_side = 0;
    for (int a = 0; a < 3; ++a)
      if (F.eye_index[a] >= static_cast<double>((2 * c[a] + 1) * half)) eye_side |= 1 << a;
    const auto& down = R.octree.levels()[static_cast<std::size_t>(level - 1)];
    for (int i = 0; i < 8; ++i) {
      const int b = i ^ eye_side;
      const Int3 cc{2 * c[0] + (b & 1), 2 * c[1] + ((b >> 1) & 1), 2 * c[2] + ((b >> 2) & 1)};
      if (cc[0] >= down.dims[0] || cc[1] >= down.dims[1] || cc[2] >= down.dims[2]) continue;
      uint32_t child_mask = mask;
      int32_t child_cursor[Scene::kMaxSurfaces];
      for (int si = 0; si < static_cast<int>(R.surfaces.size()); ++si) {
        if (!(mask & (1u << si))) continue;
        const SurfaceRuntime& s = R.surfaces[static_cast<std::size_t>(si)];
        if (!s.tree) continue;
        const ObjectNode& on = s.tree->nodes[static_cast<std::size_t>(cursor[si])];
        if (!(on.child_mask & (1u << b))) {
          child_mask &= ~(1u << si);
          continue;
        }
        child_cursor[si] = static_cast<int32_t>(on.first_child + std::popcount(static_cast<unsigned>(on.child_mask & ((1u << b) - 1))));
      }
      if (child_mask) traverse(level - 1, cc, child_mask, child_cursor, planes, rect, sc, open);
    }
  }

  // Hierarchical occlusion culling: false when no pixel under the node's projection still needs one of `surfaces`
  // (everything there finished in front of it), so that neither the node's macro-cells nor their projections are
  // made. In the background scene four in ten macro-cells that reach the raster turned out to lie wholly behind
  // finished pixels. The bounding rectangle of the projected corners holds the projection of a box in front of the
  // eye; a node reaching behind the eye plane is kept.
  bool open_under_node(const CellBox& cb, uint32_t surfaces, const Scratch& sc) const {
    double x0 = std::numeric_limits<double>::infinity(), y0 = x0, x1 = -x0, y1 = -x0;
    for (int k = 0; k < 8; ++k) {
      const double p[3] = {double((k & 1) ? cb.hi[0] : cb.lo[0]), double((k & 2) ? cb.hi[1] : cb.lo[1]),
                           double((k & 4) ? cb.hi[2] : cb.lo[2])};
      double q[3];
      F.proj.to_camera(p, q);
      if (!(q[2] > 1e-6)) return true;
      const double sx = F.proj.screen_x(q), sy = F.proj.screen_y(q);
      x0 = std::min(x0, sx);
      x1 = std::max(x1, sx);
      y0 = std::min(y0, sy);
      y1 = std::max(y1, sy);
    }
    // Pixels whose centres fall inside, and one more on every side for rounding.
    const auto first = [](double v) { return static_cast<int>(std::max(-1e6, std::ceil(v - 0.5))) - 1; };
    const auto last = [](double v) { return static_cast<int>(std::min(1e6, std::floor(v - 0.5))) + 1; };
    return count_open(sc, first(x0), last(x1) + 1, first(y0), last(y1) + 1, surfaces, 1) > 0;
  }

  void tile_planes(const PixelRect& rect, Plane planes[5]) const {
    const PixelCamera& cam = F.cam;
    const double kx0 = (2.0 * rect.x0 / F.width - 1.0) * cam.tan_half * cam.aspect;
    const double kx1 = (2.0 * rect.x1 / F.width - 1.0) * cam.tan_half * cam.aspect;
    const double ky0 = (1.0 - 2.0 * rect.y0 / F.height) * cam.tan_half;
    const double ky1 = (1.0 - 2.0 * rect.y1 / F.height) * cam.tan_half;
    // Camera-space half-spaces (X, Y, Z along r, u, f) that contain the tile's rays.
    const double cp[5][3] = {{1, 0, -kx0}, {-1, 0, kx1}, {0, -1, ky0}, {0, 1, -ky1}, {0, 0, 1}};
    for (int p = 0; p < 5; ++p) {
      // camera coordinate = proj.m * index + proj.b  =>  plane in index space: (cp . m) . index + cp . b
      const double* m = F.proj.m;
      for (int a = 0; a < 3; ++a) planes[p].n[a] = cp[p][0] * m[a] + cp[p][1] * m[3 + a] + cp[p][2] * m[6 + a];
      planes[p].d = cp[p][0] * F.proj.b[0] + cp[p][1] * F.proj.b[1] + cp[p][2] * F.proj.b[2];
      // A small slack so that boxes touching a tile edge are never culled by rounding.
      const double nl = std::sqrt(planes[p].n[0] * planes[p].n[0] + planes[p].n[1] * planes[p].n[1] + planes[p].n[2] * planes[p].n[2]);
      planes[p].d += 1e-6 * nl;
    }
  }

  void cell_tile(const PixelRect& rect, Scratch& sc, int32_t& open) {
    tile_rays(rect, sc);
    reset_open(rect, static_cast<int>(R.surfaces.size()), sc);
    Plane planes[5];
    tile_planes(rect, planes);
    uint32_t mask = 0;
    int32_t cursor[Scene::kMaxSurfaces];
    for (int si = 0; si < static_cast<int>(R.surfaces.size()); ++si) {
      const SurfaceRuntime& s = R.surfaces[static_cast<std::size_t>(si)];
      if (s.tree && s.tree->nodes.empty()) continue;
      mask |= 1u << si;
      cursor[si] = 0;
    }
    if (mask) traverse(R.octree.top_level(), {0, 0, 0}, mask, cursor, planes, rect, sc, open);
  }

  // ---- conventional first-hit ray casting (the baseline of section 6) ----
  template <class Real>
  void conventional_tile(const PixelRect& rect, Scratch& sc) {
    const IBox volume{{0, 0, 0}, {cells[0], cells[1], cells[2]}};
    const Intersection method = std::is_same_v<Real, double> ? Intersection::Exact : R.options.intersection;
    const int ns = static_cast<int>(R.surfaces.size());
    for (int y = rect.y0; y < rect.y1; ++y)
      for (int x = rect.x0; x < rect.x1; ++x) {
        const int px = y * F.width + x;
        PixelState& p = R.pixels[static_cast<std::size_t>(px)];
        const Ray<Real> ray = pixel_ray<Real>(x, y);
        const Ray<float> fray = pixel_ray<float>(x, y);
        Real t_entry;
        int axis;
        int32_t c[3];
        if (!box_entry(ray, volume, t_entry, axis) || !start_cell(ray, volume, t_entry, axis, c)) continue;
        ++sc.local_rays;
        ++out.rays[static_cast<std::size_t>(px)];
        walk_cells(ray, volume, c, [&](const int32_t* cell, Real t_in, Real t_out) {
          struct Hit {
            Real t;
            int s;
          } hits[Scene::kMaxSurfaces];
          int nh = 0;
          float organ[8];
          bool have_organ = false;
          for (int si = 0; si < ns; ++si) {
            if (p.done & (1u << si)) continue;
            SurfaceRuntime& s = R.surfaces[static_cast<std::size_t>(si)];
            float cc[8];
            const float* cp = cc;
            if (!s.tree) {
              if (!have_organ) sampler.corners(nullptr, cell[0], cell[1], cell[2], organ);
              have_organ = true;
              cp = organ;
            } else {
              sampler.corners(&s.view, cell[0], cell[1], cell[2], cc);
            }
            if (!is_surface_cell(cp, s.threshold)) continue;
            CellRay<Real> cr{{ray.e[0] - cell[0], ray.e[1] - cell[1], ray.e[2] - cell[2]}, {ray.d[0], ray.d[1], ray.d[2]}};
            const auto t = intersect_cell_call<Real>(cp, static_cast<Real>(s.threshold), cr, t_in, t_out, method);
            if (t) hits[nh++] = {*t, si};
          }
          if (nh == 0) return true;
          std::sort(hits, hits + nh, [](const Hit& a, const Hit& b) { return a.t < b.t || (a.t == b.t && a.s < b.s); });
          for (int h = 0; h < nh; ++h)
            if (composite(px, R.surfaces[static_cast<std::size_t>(hits[h].s)], hits[h].s, static_cast<float>(hits[h].t),
                          cell, fray))
              return false;
          return true;
        });
      }
  }
};

}  // namespace

template <class T, class L>
void Renderer::Impl::render_tiles(FrameImages& out) {
  const int ts = std::max(8, options.tile_size);
  const int tx = (frame.width + ts - 1) / ts, ty = (frame.height + ts - 1) / ts;
  const int ntiles = tx * ty;
  std::atomic<int> next{0};
  int threads = options.threads > 0 ? options.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  threads = std::min(threads, ntiles);
  if (static_cast<int>(scratch.size()) < threads) scratch.resize(static_cast<std::size_t>(threads));
  for (Scratch& sc : scratch) {  // all of them: render() sums every thread's counters
    sc.local_rays = sc.ray_packets = sc.macro_cells = sc.pixels_hit = 0;
    sc.holes_detected = sc.holes_filled = 0;
  }
  auto work = [&](int ti) {
    Engine<T, L> eng(*this, out);
    Scratch& sc = scratch[static_cast<std::size_t>(ti)];
    eng.scratch = &sc;
    // A new frame may come with another scene's objects: forget the cached gradients.
    sc.gradient_cache.resize(Scratch::kGradientCacheSize);
    for (auto& e : sc.gradient_cache) e.key = -1;
    while (true) {
      // A signal ends the frame at the next tile: one frame of a large image takes long enough to be waited for.
      if (interrupted()) break;
      const int t = next.fetch_add(1);
      if (t >= ntiles) break;
      const PixelRect rect{(t % tx) * ts, (t / tx) * ts, std::min(frame.width, (t % tx + 1) * ts),
                           std::min(frame.height, (t / tx + 1) * ts)};
      auto& open = sc.tile_open;
      open = (rect.x1 - rect.x0) * (rect.y1 - rect.y0);
      clear_tile(rect, out);
      switch (options.method) {
        case Method::Cell: eng.cell_tile(rect, sc, open); break;
        case Method::Conventional: eng.template conventional_tile<float>(rect, sc); break;
        case Method::Reference: eng.template conventional_tile<double>(rect, sc); break;
      }
      sc.pixels_hit += finish_tile(rect, out);
    }
  };
  if (threads <= 1) {
    work(0);
  } else {
    std::vector<std::thread> pool;
    for (int i = 0; i < threads; ++i) pool.emplace_back(work, i);
    for (auto& th : pool) th.join();
  }
  check_interrupted();
}

FrameStats Renderer::Impl::render(const CameraFrame& camera, FrameImages& out) {
  const int w = out.width, h = out.height;
  if (w <= 0 || h <= 0) throw std::invalid_argument("render: image size must be positive");
  const std::size_t np = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
  out.rgb.resize(np * 3);
  out.depth.resize(np);
  out.ids.resize(np);
  out.rays.resize(np);
  pixels.resize(np);
  auto cpu_now = [] {
    timespec ts{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
  };
  const double cpu0 = cpu_now();
  const auto t0 = std::chrono::steady_clock::now();

  FrameContext& f = frame;
  f.cam = make_pixel_camera(camera, w, h);
  f.width = w;
  f.height = h;
  const Grid& g = scan.grid();
  const Vec3 e = g.world_to_index(camera.eye);
  for (int a = 0; a < 3; ++a) f.eye_index[a] = e[a];
  const Mat3 w2i = g.world_to_index_linear();
  for (int i = 0; i < 9; ++i) {
    f.w2i[i] = w2i[static_cast<std::size_t>(i)];
    f.w2i_f[i] = static_cast<float>(f.w2i[i]);
  }
  for (int r = 0; r < 3; ++r) {
    f.f_index[r] = f.u_index[r] = f.r_index[r] = 0;
    for (int c = 0; c < 3; ++c) {
      f.f_index[r] += f.w2i[3 * r + c] * f.cam.f[static_cast<std::size_t>(c)];
      f.r_index[r] += f.w2i[3 * r + c] * f.cam.r[static_cast<std::size_t>(c)];
      f.u_index[r] += f.w2i[3 * r + c] * f.cam.u[static_cast<std::size_t>(c)];
    }
  }
  // index -> camera: rows r, u, f applied to (origin + A p - eye).
  const Mat3 a = g.index_to_world_linear();
  const Vec3* axes[3] = {&f.cam.r, &f.cam.u, &f.cam.f};
  for (int r = 0; r < 3; ++r) {
    const Vec3& v = *axes[r];
    for (int c = 0; c < 3; ++c)
      f.proj.m[3 * r + c] = v[0] * a[static_cast<std::size_t>(c)] + v[1] * a[static_cast<std::size_t>(3 + c)] + v[2] * a[static_cast<std::size_t>(6 + c)];
    f.proj.b[r] = v[0] * (g.origin[0] - camera.eye[0]) + v[1] * (g.origin[1] - camera.eye[1]) + v[2] * (g.origin[2] - camera.eye[2]);
  }
  f.proj.sx_scale = 0.5 * w / (f.cam.tan_half * f.cam.aspect);
  f.proj.sy_scale = 0.5 * h / f.cam.tan_half;
  f.proj.width = w;
  f.proj.height = h;

  auto dispatch_labels = [&](auto scan_tag) {
    using T = decltype(scan_tag);
    if (!labels || labels->type() == ScalarType::UInt8) {
      render_tiles<T, uint8_t>(out);
    } else {
      render_tiles<T, uint16_t>(out);
    }
  };
  switch (scan.type()) {
    case ScalarType::UInt8: dispatch_labels(uint8_t{}); break;
    case ScalarType::Int8: dispatch_labels(int8_t{}); break;
    case ScalarType::UInt16: dispatch_labels(uint16_t{}); break;
    case ScalarType::Int16: dispatch_labels(int16_t{}); break;
    case ScalarType::Float32: dispatch_labels(float{}); break;
    default: throw std::invalid_argument("render: unsupported scan type");
  }

  FrameStats st;
  st.time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  st.cpu_ms = cpu_now() - cpu0;
  for (const auto& sc : scratch) {
    st.local_rays += sc.local_rays;
    st.ray_packets += sc.ray_packets;
    st.macro_cells_rasterized += sc.macro_cells;
    st.holes_detected += sc.holes_detected;
    st.holes_filled += sc.holes_filled;
    st.pixels_hit += sc.pixels_hit;
  }
  st.local_rays_per_pixel = static_cast<double>(st.local_rays) / static_cast<double>(np);
  return st;
}

Renderer::Renderer(const Volume& scan, const Volume* labels, const Octree& octree, const Scene& scene,
                   const RenderOptions& options, const std::string& scene_path)
    : impl_(std::make_unique<Impl>(scan, labels, octree, options)) {
  if (scan.type() == ScalarType::Int32 || scan.type() == ScalarType::Float64)
    throw std::invalid_argument("render: convert int32/float64 scans to float32 first");
  if (labels && labels->type() != ScalarType::UInt8 && labels->type() != ScalarType::UInt16)
    throw std::invalid_argument("render: labels must be uint8 or uint16");
  impl_->setup_scene(scene, scene_path);
}

Renderer::~Renderer() = default;
void Renderer::set_scene(const Scene& scene, const std::string& path) { impl_->setup_scene(scene, path); }
const RenderOptions& Renderer::options() const { return impl_->options; }
void Renderer::set_options(const RenderOptions& o) {
  // The cached sub-cell masks and centre gradients are only made when a sub-cell footprint or EST is on: a change
  // there empties the caches.
  const bool refill = o.footprint != impl_->options.footprint ||
                      o.footprint_subcells != impl_->options.footprint_subcells || o.est != impl_->options.est;
  impl_->options = o;
  if (refill) impl_->setup_scene(impl_->scene, "scene");
}
FrameStats Renderer::render(const CameraFrame& camera, FrameImages& out) { return impl_->render(camera, out); }

}  // namespace ve
