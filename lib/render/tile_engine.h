// The work of one render thread on one tile of the cell-based renderer (paper section 5), and the conventional
// baseline (section 6), as a class template over the scan's and the labels' voxel types. The steps' definitions are
// in one header each, in the order a tile goes through them; renderer.cpp includes them all once, so the compiler
// sees the whole caster in one translation unit (its inner loops inline across the steps).
#pragma once
#include <cstddef>
#include <cstdint>
#include <limits>

#include "octree/field.h"
#include "render/est.h"
#include "render/footprint.h"
#include "render/frame_state.h"
#include "render/intersection.h"
#include "render/packet_walk.h"
#include "render/raster.h"
#include "render/traversal.h"

namespace ve::detail {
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

  // Types shared by the steps.
  struct ActiveSurface {
    int index;
    const uint64_t* bits;
    const uint64_t* halves;
    const float* gradients;  // centre gradient per surface cell (with EST)
  };
  enum class Visit { NotNeeded, Hit, Blank };

  // Up to eight local rays of one macro-cell, traced together.
  struct PacketBatch {
    PacketLane lanes[kPacketLanes];
    int x[kPacketLanes], y[kPacketLanes], px[kPacketLanes];
    uint16_t done_before[kPacketLanes];
    int count = 0;
    uint32_t hits = 0;  // after a flush: the lanes whose pixel got something
  };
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
  struct Plane {
    double n[3], d;
  };

  // 1. The octree, per tile, front to back, culled by the tile's frustum and by finished pixels
  //    (octree_traversal.h).
  void cell_tile(const PixelRect& rect, Scratch& sc, int32_t& open);
  void tile_planes(const PixelRect& rect, Plane planes[5]) const;
  void traverse(int level, const Int3& c, uint32_t mask, const int32_t* parent_cursor, const Plane* planes,
                const PixelRect& rect, Scratch& sc, int32_t& open);
  bool open_under_node(const CellBox& cb, uint32_t surfaces, const Scratch& sc) const;

  // 2. A macro-cell: its surfaces' cached cells, the box trimmed to them, projected and rasterized, then its
  //    open pixels cast (surface_cells.h, macro_cell.h).
  const CellEntry* entry(SurfaceRuntime& s, std::size_t slot, const Int3& m, uint64_t* tmp, uint64_t* tmp_halves,
                         float* tmp_gradients, const uint64_t*& bits, const uint64_t*& halves, const float*& gradients,
                         CellEntry& local);
  void compute_entry(const SurfaceRuntime& s, const Int3& m, CellEntry& e, uint64_t* bits, uint64_t* halves,
                     float* gradients) const;
  void macro_cell(const Int3& m, uint32_t mask, const int32_t* cursor, const PixelRect& rect, Scratch& sc,
                  int32_t& open);
  static void grid_bounds(const PixelRect& rect, Scratch& sc);

  // 3. The tile's open pixels, a bit a pixel per surface (open_pixels.h).
  static void reset_open(const PixelRect& rect, int surfaces, Scratch& sc);
  static void close_pixel(Scratch& sc, int x, int y, int plane);
  static uint64_t open_word(const Scratch& sc, std::size_t at, uint32_t surfaces);
  static uint64_t word_range(int w, int x0, int x1);
  static int count_open(const Scratch& sc, int x0, int x1, int y0, int y1, uint32_t surfaces,
                        int enough = std::numeric_limits<int>::max());
  static void update_open_mask(Scratch& sc);
  static bool row_limits(const Scratch& sc, const RowSpans& row, bool footprint, int& lo, int& hi);
  template <class OnWord>
  static void open_words_of_row(const Scratch& sc, const RowSpans& row, bool footprint, uint32_t surfaces, bool reverse,
                                OnWord&& f);
  template <class Cast>
  static void scan_open_spans(bool footprint, uint32_t surfaces, const Scratch& sc, Cast&& cast);

  // 4. The footprint: which pixels of the projection can see a surface at all (footprint_culling.h).
  bool in_front_of_eye(const int32_t c[3]) const;
  template <int S>
  static uint64_t coarsen_subcells(uint64_t fine);
  template <int S>
  void footprint_rows(const Int3& m, const IBox& box, const ActiveSurface* act, int nact, bool crosses, Scratch& sc);

  // 5. Early scan line termination and hole recovery (est_scan.h).
  template <class IsOnePiece>
  bool est_setup(const Int3& m, const IBox& box, const ActiveSurface* act, int nact, IsOnePiece&& is_one_piece,
                 bool footprint, Scratch& sc, ScanOrder& order);
  bool add_critical(int32_t x, int32_t y, int32_t z, Scratch& sc, const EstParameters& prm);
  template <class Add, class Cast>
  static EstLanes<Add, Cast> est_lanes(Add add, Cast cast, const int* x, const int* y, const int& count);
  template <class Lanes>
  void scan_est(ScanOrder order, bool footprint, uint32_t surfaces, int batch_lanes, Scratch& sc, Lanes& lanes);

  // 6. Local rays, one at a time or in packets (local_ray.h).
  // The pixel's ray in index space; the same expression for every caster, so they trace identical rays.
  template <class Real>
  Ray<Real> pixel_ray(int x, int y) const {
    return ray_at_offsets<Real>(F.cam.offset_r(x + F.shift_x), F.cam.offset_u(y + F.shift_y));
  }
  template <class Real>
  Ray<Real> ray_at_offsets(double a, double b) const;
  void tile_rays(const PixelRect& rect, Scratch& sc) const;
  const Ray<float>& tile_ray(const Scratch& sc, int x, int y) const;
  template <class Corners>
  [[gnu::always_inline]] bool single_surface_cell(int px, SurfaceRuntime& s, int si, const Ray<float>& ray,
                                                  const int32_t* c, float t_in, float t_out, Corners&& corners,
                                                  bool& any_hit);
  bool local_ray(int px, const Ray<float>& ray, const IBox& box, int32_t start[3], const Int3& m,
                 const ActiveSurface* act, int nact, const uint64_t* combined);
  [[gnu::noinline]] bool surface_cell(int px, PixelState& p, const Ray<float>& ray, const int32_t* c, float t_in,
                                      float t_out, int bit, const ActiveSurface* act, int nact, bool& any_hit);
  void packet_surfaces(const ActiveSurface* act, int nact, PacketSurface<T, L>* surfaces) const;
  uint32_t trace_packet(PacketBatch& batch, const IBox& box, const Int3& m, const ActiveSurface* act,
                        const PacketSurface<T, L>* surfaces, int nact, const uint64_t* combined);

  // 7. Shading and compositing a hit (shading.h).
  const Float4* cached_corner_gradients(const SurfaceRuntime& s, const int32_t c[3]);
  std::size_t shade(const SurfaceRuntime& s, const float base[3], const int32_t c[3], float fx, float fy, float fz,
                    const float d[3], float rgb[3]);
  bool composite(int px, SurfaceRuntime& s, int sidx, float t, const int32_t c[3], const Ray<float>& ray);
  bool on_mask_boundary(const SurfaceRuntime& s, const int32_t c[3]) const;

  // The conventional baseline of section 6 (conventional.h).
  template <class Real>
  void conventional_tile(const PixelRect& rect, Scratch& sc);
};

}  // namespace
}  // namespace ve::detail
