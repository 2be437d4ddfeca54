// Cell-based first-hit ray casting (paper section 5) and the conventional baseline (section 6). This file holds the
// frame's steps in order (Impl::render, render_tiles); each step of a tile's work is a header of its own, included
// here once so that the caster compiles as one translation unit (tile_engine.h; render/README.md).
#include "render/renderer.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <thread>

#include <time.h>

#include "core/interrupt.h"
#include "render/adaptive_samples.h"
#include "render/frame_state.h"
#include "render/tile_engine.h"
// The tile engine's steps, in the order a tile goes through them.
#include "render/octree_traversal.h"
#include "render/surface_cells.h"
#include "render/macro_cell.h"
#include "render/open_pixels.h"
#include "render/footprint_culling.h"
#include "render/est_scan.h"
#include "render/local_ray.h"
#include "render/shading.h"
#include "render/conventional.h"

namespace ve {

using detail::Engine;
using detail::Float4;
using detail::PixelState;
using detail::Scratch;
using detail::SurfaceRuntime;

// The wall's soft edge around an opening: a box filter of this share of the image's larger side on either side of a
// pixel (2.5 pixels at 512, rounded to 3): wide enough that no staircase of the object's silhouette shows in the wall,
// narrow enough that the wall stays closed a few pixels away from it.
constexpr double kWallOpeningSoftEdge = 0.005;
// The target's x-ray where something hides it: this much of its own shaded colour over what hides it; its outline is
// drawn in full. A target hit within this distance (mm) behind the frame's opaque hit is the hit itself.
constexpr float kTargetXrayOpacity = 0.45f;
constexpr float kTargetDepthTolerance = 0.05f;
// The tile size of adaptive anti-aliasing's sample passes (pixels). Their cost is the macro-cells each tile projects
// for its few marked pixels, and a macro-cell is projected once a tile it overlaps: on the demo path (callgrind, frames
// 8-11, one thread) tiles of 16, 32, 64, 128 and 256 pixels cost 2.72, 2.46, 2.39, 2.36 and 2.35 times one ray a pixel
// before the passes' per-pixel work followed the marked pixels; 128 still makes 16 tiles of 512x512 for 2 threads.
constexpr int kAdaptiveSampleTile = 128;

void Renderer::Impl::clear_tile(const PixelRect& rect, FrameImages& out, const Scratch& sc) {
  if (sc.pass_pixels) {  // a sample pass: only its marked pixels are cast and read
    for (int32_t k = 0; k < sc.pass_pixel_count; ++k) {
      const auto i = static_cast<std::size_t>(sc.pass_pixels[k]);
      pixels[i] = PixelState{};
      out.depth[i] = out.behind_wall[i] = std::numeric_limits<float>::infinity();
      out.ids[i] = FrameImages::kNoObject;
      out.rays[i] = 0;
    }
    return;
  }
  const int w = rect.x1 - rect.x0;
  for (int y = rect.y0; y < rect.y1; ++y) {
    const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(frame.width) + static_cast<std::size_t>(rect.x0);
    std::memset(static_cast<void*>(&pixels[i]), 0, static_cast<std::size_t>(w) * sizeof(PixelState));
    std::fill_n(&out.depth[i], w, std::numeric_limits<float>::infinity());
    std::fill_n(&out.ids[i], w, FrameImages::kNoObject);
    std::fill_n(&out.rays[i], w, uint16_t{0});
    std::fill_n(&out.behind_wall[i], w, std::numeric_limits<float>::infinity());
    if (wall_surface >= 0) std::fill_n(&out.wall_cell[i], w, int64_t{-1});
  }
}

void Renderer::Impl::list_pass_pixels(int tile_size) {
  const int w = frame.width, h = frame.height;
  const int tx = (w + tile_size - 1) / tile_size, ty = (h + tile_size - 1) / tile_size;
  pass_tile_start.assign(static_cast<std::size_t>(tx * ty) + 1, 0);
  const std::vector<uint8_t>& mask = *pass_mask;
  auto tile_of = [&](int x, int y) { return static_cast<std::size_t>((y / tile_size) * tx + x / tile_size); };
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      if (mask[static_cast<std::size_t>(y * w + x)]) ++pass_tile_start[tile_of(x, y) + 1];
  for (std::size_t t = 1; t < pass_tile_start.size(); ++t) pass_tile_start[t] += pass_tile_start[t - 1];
  pass_pixels.resize(static_cast<std::size_t>(pass_tile_start.back()));
  std::vector<int32_t> next(pass_tile_start.begin(), pass_tile_start.end() - 1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const std::size_t i = static_cast<std::size_t>(y * w + x);
      if (mask[i]) {
        pass_pixels[static_cast<std::size_t>(next[tile_of(x, y)]++)] = static_cast<int32_t>(i);
      } else {
        pixels[i].terminated = 1;  // finished for every sample pass: the passes clear only the marked pixels
      }
    }
}

namespace {
// A pixel's colour over the background: the three channels at once, each as clamp(rgb + (1 - alpha) background) *
// 255 + 0.5, truncated.
void compose_pixel(const PixelState& p, const Float4& background, uint8_t* rgb_out) {
  const Float4 zero{0.f, 0.f, 0.f, 0.f}, one{1.f, 1.f, 1.f, 1.f};
  const Float4 rgb{p.rgb[0], p.rgb[1], p.rgb[2], 0.f};
  Float4 v = rgb + (1 - p.alpha) * background;
  v = v < zero ? zero : v;
  v = v > one ? one : v;
  v = v * 255.f + 0.5f;
  for (int c = 0; c < 3; ++c) rgb_out[c] = static_cast<uint8_t>(v[c]);
}
}  // namespace

// Composes the tile's colours over the background; returns its pixels with a hit.
int64_t Renderer::Impl::finish_tile(const PixelRect& rect, FrameImages& out, const Scratch& sc) {
  const auto& bg = scene.background;
  const Float4 background{bg[0], bg[1], bg[2], 0.f};
  int64_t hit = 0;
  if (sc.pass_pixels) {
    for (int32_t k = 0; k < sc.pass_pixel_count; ++k) {
      const auto i = static_cast<std::size_t>(sc.pass_pixels[k]);
      compose_pixel(pixels[i], background, &out.rgb[3 * i]);
      hit += out.ids[i] != FrameImages::kNoObject;
    }
    return hit;
  }
  for (int y = rect.y0; y < rect.y1; ++y)
    for (int x = rect.x0; x < rect.x1; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(frame.width) + static_cast<std::size_t>(x);
      compose_pixel(pixels[i], background, &out.rgb[3 * i]);
      if (out.ids[i] != FrameImages::kNoObject) ++hit;
    }
  return hit;
}

void Renderer::Impl::resolve_wall_opening(FrameImages& out) {
  const int w = frame.width, h = frame.height;
  const std::size_t np = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
  // The samples' passes take the centre pass's soft edge: it is a few pixels wide, and a fraction of a pixel's shift
  // does not move it (nor, with adaptive samples, can a pass that casts only some pixels blur its own).
  if (!sample_pass) {
    openness.resize(np);
    openness_blur.resize(np);
    for (std::size_t i = 0; i < np; ++i) openness[i] = pixels[i].crossed_wall ? pixels[i].openness : 0.f;
    blur_openness(w, h);
  }
  const auto& bg = scene.background;
  auto open_pixel = [&](std::size_t i) {
    const PixelState& p = pixels[i];
    if (!p.crossed_wall) return;
    const float o = std::clamp(openness[i], 0.f, 1.f);
    for (int c = 0; c < 3; ++c) {
      const float open = p.rgb[c] + (1 - p.alpha) * bg[static_cast<std::size_t>(c)];
      const float v = std::clamp(p.closed_rgb[c] * (1 - o) + open * o, 0.f, 1.f);
      out.rgb[3 * i + static_cast<std::size_t>(c)] = static_cast<uint8_t>(v * 255.f + 0.5f);
    }
  };
  if (pass_mask) {
    for (const int32_t i : pass_pixels) open_pixel(static_cast<std::size_t>(i));
  } else {
    for (std::size_t i = 0; i < np; ++i) open_pixel(i);
  }
}

// A box filter along x, then along y, by running sums: a ramp across the edge, a few operations a pixel.
void Renderer::Impl::blur_openness(int w, int h) {
  const int r = std::max(1, static_cast<int>(std::lround(kWallOpeningSoftEdge * std::max(w, h))));
  auto box = [&](const std::vector<float>& in, std::vector<float>& result, int n, int lines, std::size_t step,
                 std::size_t line_step) {
    for (int l = 0; l < lines; ++l) {
      const std::size_t base = static_cast<std::size_t>(l) * line_step;
      float sum = 0;
      int count = 0;
      for (int i = 0; i < std::min(r, n); ++i) sum += in[base + static_cast<std::size_t>(i) * step], ++count;
      for (int i = 0; i < n; ++i) {
        if (i + r < n) sum += in[base + static_cast<std::size_t>(i + r) * step], ++count;
        if (i - r - 1 >= 0) sum -= in[base + static_cast<std::size_t>(i - r - 1) * step], --count;
        result[base + static_cast<std::size_t>(i) * step] = sum / static_cast<float>(count);
      }
    }
  };
  box(openness, openness_blur, w, h, 1, static_cast<std::size_t>(w));
  box(openness_blur, openness, h, w, static_cast<std::size_t>(w), 1);
}

void Renderer::Impl::render_target(const CameraFrame& camera, FrameImages& out, FrameStats& st) {
  const int w = out.width, h = out.height;
  const std::size_t np = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
  // The target alone, opaque, with no wall to open, nothing to tint and no depth cue (a lesion far behind the wall is
  // drawn in its own colour, not faded to the background): its pass finds it wherever it lies in view.
  std::swap(surfaces, target_runtime);
  const bool opening = wall_opening, tinted = tint, cued = depth_cue;
  wall_opening = tint = depth_cue = false;
  target_images.width = w;
  target_images.height = h;
  const FrameStats pass = render_pass(camera, target_images, options.pixel_offset[0], options.pixel_offset[1]);
  std::swap(surfaces, target_runtime);
  wall_opening = opening;
  tint = tinted;
  depth_cue = cued;
  st.local_rays += pass.local_rays;
  st.ray_packets += pass.ray_packets;
  st.macro_cells_rasterized += pass.macro_cells_rasterized;
  ++st.passes;
  st.pixel_rays += pass.pixel_rays;

  FrameStats::Target& tg = st.target;
  tg.present = true;
  tg.nearest_eye_mm = tg.nearest_wall_mm = tg.centre_eye_mm = tg.centre_wall_mm = std::numeric_limits<float>::infinity();
  const std::vector<float>& td = target_images.depth;
  auto on_target = [&](int x, int y) {
    return x >= 0 && y >= 0 && x < w && y < h && std::isfinite(td[static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x)]);
  };
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x);
      const float t = td[i];
      if (!std::isfinite(t)) continue;
      ++tg.pixels;
      // Hidden by an opaque hit in front of it, or by the wall where it stays closed.
      const bool hidden = out.depth[i] < t - kTargetDepthTolerance ||
                          (wall_opening && std::isfinite(centre_wall_t[i]) && openness.size() == np && openness[i] < 0.5f);
      tg.hidden_pixels += hidden;
      if (t < tg.nearest_eye_mm) {
        tg.nearest_eye_mm = t;
        tg.nearest_wall_mm = t - centre_wall_t[i];
        tg.nearest_x = x;
        tg.nearest_y = y;
      }
      // An x-ray of the target where it is hidden, and its outline everywhere, as navigation systems draw theirs.
      const bool outline = !on_target(x - 1, y) || !on_target(x + 1, y) || !on_target(x, y - 1) || !on_target(x, y + 1);
      const float a = outline ? 1.f : hidden ? kTargetXrayOpacity : 0.f;
      for (int c = 0; c < 3; ++c) {
        uint8_t& v = out.rgb[3 * i + static_cast<std::size_t>(c)];
        v = static_cast<uint8_t>(std::lround(v * (1 - a) + target_images.rgb[3 * i + static_cast<std::size_t>(c)] * a));
      }
    }
  const std::size_t centre = static_cast<std::size_t>(h / 2) * static_cast<std::size_t>(w) + static_cast<std::size_t>(w / 2);
  tg.centre_hit = std::isfinite(td[centre]);
  if (tg.centre_hit) {
    tg.centre_eye_mm = td[centre];
    tg.centre_wall_mm = td[centre] - centre_wall_t[centre];
  }
}

void Renderer::Impl::setup_scene(const Scene& sc, const std::string& path) {
  scene = sc;
  specular_lut.resize(kLut);
  for (int i = 0; i < kLut; ++i)
    specular_lut[static_cast<std::size_t>(i)] =
        sc.light.specular * std::pow(static_cast<float>(i) / (kLut - 1), sc.light.shininess);
  for (int c = 0; c < 3; ++c) background[c] = sc.background[static_cast<std::size_t>(c)];
  depth_cue = sc.depth_cue.has_value();
  if (depth_cue) {
    cue_near = sc.depth_cue->near_mm;
    cue_scale = 1.0f / (sc.depth_cue->far_mm - sc.depth_cue->near_mm);
  }
  tint = sc.behind_wall_tint.has_value();
  if (tint) {
    tint_far = sc.behind_wall_tint->far_mm;
    tint_scale = 1.0f / (sc.behind_wall_tint->far_mm - sc.behind_wall_tint->near_mm);
    for (int c = 0; c < 3; ++c) tint_color[c] = sc.behind_wall_tint->color[static_cast<std::size_t>(c)];
  }
  wall_opening = sc.wall_opening.has_value();
  if (wall_opening) {
    opening_reach = sc.wall_opening->reach_mm;
    opening_fade = sc.wall_opening->fade_mm;
  }
  surfaces.clear();
  surfaces.resize(sc.surfaces.size());
  const int n = octree.macro_cell();
  words_per_cell = (n * n * n + 63) / 64;
  for (std::size_t i = 0; i < sc.surfaces.size(); ++i) init_surface(surfaces[i], sc.surfaces[i], path);
  target_index = sc.target_surface();
  target_runtime.clear();
  if (target_index >= 0) {
    // Cast alone and opaque: the target's pass needs its own caches, and no surface in front to cull it.
    target_runtime.resize(1);
    init_surface(target_runtime[0], sc.surfaces[static_cast<std::size_t>(target_index)], path);
    target_runtime[0].opaque = true;
    target_runtime[0].opacity = 1;
    target_runtime[0].opacity_lut.clear();
  }
}

void Renderer::Impl::init_surface(SurfaceRuntime& r, const Surface& s, const std::string& path) {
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
  r.opaque = s.opaque();
  r.opacity_lut.clear();
  if (s.view_opacity && !r.opaque) {
    // On the grid of |n . v| that shade() indexes the specular table with.
    const ViewOpacity& v = *s.view_opacity;
    r.opacity_lut.resize(kLut);
    for (int i = 0; i < kLut; ++i)
      r.opacity_lut[static_cast<std::size_t>(i)] =
          v.facing + (v.edge - v.facing) * std::pow(1.0f - static_cast<float>(i) / (kLut - 1), v.exponent);
  }
  r.object_id = static_cast<uint16_t>(s.object);
  r.state.reset(new std::atomic<uint8_t>[r.slots]());
  r.entries.reset(new detail::CellEntry[r.slots]);
  r.bits.reset(new uint64_t[r.slots * static_cast<std::size_t>(words_per_cell)]);
  r.subcells.reset(new std::unique_ptr<uint64_t[]>[r.slots]);
  r.centre_gradients.reset(new std::unique_ptr<float[]>[r.slots]);
}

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
    sc.nearest_behind_wall = std::numeric_limits<float>::infinity();
    sc.nearest_behind_wall_pixel = -1;
    sc.nearest_behind_wall_surface = -1;
    sc.behind_wall_pixels = 0;
    std::fill(std::begin(sc.surface_pixels), std::end(sc.surface_pixels), 0);
    std::fill(std::begin(sc.mask_boundary_pixels), std::end(sc.mask_boundary_pixels), 0);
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
      if (pass_mask) {
        // A sample pass of adaptive anti-aliasing has nothing to do in a tile none of whose pixels needs samples.
        const int32_t first = pass_tile_start[static_cast<std::size_t>(t)], end = pass_tile_start[static_cast<std::size_t>(t) + 1];
        if (first == end) continue;
        sc.pass_pixels = pass_pixels.data() + first;
        sc.pass_pixel_count = end - first;
      }
      auto& open = sc.tile_open;
      open = (rect.x1 - rect.x0) * (rect.y1 - rect.y0);
      clear_tile(rect, out, sc);
      switch (options.method) {
        case Method::Cell: eng.cell_tile(rect, sc, open); break;
        case Method::Conventional: eng.template conventional_tile<float>(rect, sc); break;
        case Method::Reference: eng.template conventional_tile<double>(rect, sc); break;
      }
      sc.pixels_hit += finish_tile(rect, out, sc);
    }
    sc.pass_pixels = nullptr;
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

std::vector<std::array<double, 2>> sample_pattern(int samples) {
  switch (samples) {
    case 1: return {{0.0, 0.0}};
    case 4: return {{-0.125, -0.375}, {0.375, -0.125}, {-0.375, 0.125}, {0.125, 0.375}};
    case 9:
    case 16: {
      const int n = samples == 9 ? 3 : 4;
      std::vector<std::array<double, 2>> p;
      for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) p.push_back({(i - 0.5 * (n - 1)) / n, (j - 0.5 * (n - 1)) / n});
      return p;
    }
    default: throw std::invalid_argument("samples must be 1, 4, 9 or 16, not " + std::to_string(samples));
  }
}

namespace {
double cpu_now() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}
}  // namespace

// Every sample's pass but the centre's renders into sample_images, whose colours are summed; with
// RenderOptions::adaptive only the pixels the centre pass marks are cast, and the others keep its colour.
void Renderer::Impl::render_samples(const CameraFrame& camera, FrameImages& out, FrameStats& st,
                                    const std::vector<std::array<double, 2>>& pattern) {
  const double ox = options.pixel_offset[0], oy = options.pixel_offset[1];
  const std::size_t values = out.rgb.size();
  std::vector<uint8_t> need;
  if (options.adaptive) {
    need = pixels_needing_samples(out);
    st.sampled_pixels = std::count(need.begin(), need.end(), uint8_t{1});
    pass_mask = &need;
  }
  // Small tiles for the sample passes of adaptive anti-aliasing: the pixels that need samples lie along edges, and a
  // tile holding none of them costs nothing.
  const int tile_size = options.tile_size;
  if (options.adaptive) {
    options.tile_size = kAdaptiveSampleTile;
    list_pass_pixels(kAdaptiveSampleTile);
  }
  sample_pass = true;
  sample_sums.assign(values, 0);
  bool centre_sampled = false;
  sample_images.width = out.width;
  sample_images.height = out.height;
  for (const auto& offset : pattern) {
    const uint8_t* rgb = out.rgb.data();
    if (offset[0] == 0 && offset[1] == 0) {
      centre_sampled = true;
    } else {
      const FrameStats more = render_pass(camera, sample_images, ox + offset[0], oy + offset[1]);
      st.local_rays += more.local_rays;
      st.ray_packets += more.ray_packets;
      st.macro_cells_rasterized += more.macro_cells_rasterized;
      st.holes_detected += more.holes_detected;
      st.holes_filled += more.holes_filled;
      rgb = sample_images.rgb.data();
    }
    auto add = [&](std::size_t i) { sample_sums[i] = static_cast<uint16_t>(sample_sums[i] + rgb[i]); };
    if (options.adaptive) {
      for (const int32_t px : pass_pixels)
        for (std::size_t c = 0; c < 3; ++c) add(3 * static_cast<std::size_t>(px) + c);
    } else {
      for (std::size_t i = 0; i < values; ++i) add(i);
    }
  }
  pass_mask = nullptr;
  sample_pass = false;
  options.tile_size = tile_size;
  // The average of the samples' 8-bit colours, rounded: exactly what averaging single-ray frames gives.
  const unsigned n = static_cast<unsigned>(pattern.size());
  auto average = [&](std::size_t i) { out.rgb[i] = static_cast<uint8_t>((sample_sums[i] + n / 2) / n); };
  if (options.adaptive) {
    for (const int32_t px : pass_pixels)
      for (std::size_t c = 0; c < 3; ++c) average(3 * static_cast<std::size_t>(px) + c);
  } else {
    for (std::size_t i = 0; i < values; ++i) average(i);
  }
  st.samples = static_cast<int>(n);
  st.passes = static_cast<int>(n) + (centre_sampled ? 0 : 1);
  st.pixel_rays = static_cast<int64_t>(out.depth.size()) + st.sampled_pixels * (st.passes - 1);
}

// The centre ray's pass renders into `out`, then the samples (render_samples) and the target (render_target).
FrameStats Renderer::Impl::render(const CameraFrame& camera, FrameImages& out) {
  const double cpu0 = cpu_now();
  const auto t0 = std::chrono::steady_clock::now();
  const auto pattern = sample_pattern(options.samples);
  const double ox = options.pixel_offset[0], oy = options.pixel_offset[1];
  if (!(std::abs(ox) <= 0.5 && std::abs(oy) <= 0.5))
    throw std::invalid_argument("render: pixel_offset must lie within [-0.5, 0.5]");
  FrameStats st = render_pass(camera, out, ox, oy);
  if (target_index >= 0) {
    // The centre pass's wall crossings, before the other passes reuse the pixels' state.
    centre_wall_t.resize(pixels.size());
    for (std::size_t i = 0; i < pixels.size(); ++i)
      centre_wall_t[i] = pixels[i].crossed_wall ? pixels[i].wall_t : std::numeric_limits<float>::infinity();
  }
  st.sampled_pixels = static_cast<int64_t>(out.depth.size());
  if (pattern.size() > 1) render_samples(camera, out, st, pattern);
  if (target_index >= 0) render_target(camera, out, st);
  st.local_rays_per_pixel = static_cast<double>(st.local_rays) / static_cast<double>(out.depth.size());
  st.time_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  st.cpu_ms = cpu_now() - cpu0;
  return st;
}

FrameStats Renderer::Impl::render_pass(const CameraFrame& camera, FrameImages& out, double shift_x, double shift_y) {
  const int w = out.width, h = out.height;
  if (w <= 0 || h <= 0) throw std::invalid_argument("render: image size must be positive");
  const std::size_t np = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
  out.rgb.resize(np * 3);
  out.depth.resize(np);
  out.ids.resize(np);
  out.rays.resize(np);
  out.behind_wall.resize(np);
  wall_surface = -1;
  if (options.record_wall_hits && &out != &sample_images)
    for (std::size_t i = 0; i < surfaces.size() && wall_surface < 0; ++i)
      if (!surfaces[i].tree) wall_surface = static_cast<int>(i);
  if (wall_surface >= 0) {
    out.wall_cell.resize(np);
    out.wall_t.resize(np);
    out.wall_facing.resize(np);
  }
  pixels.resize(np);

  detail::FrameContext& f = frame;
  f.cam = make_pixel_camera(camera, w, h);
  f.width = w;
  f.height = h;
  f.shift_x = shift_x;
  f.shift_y = shift_y;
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
  f.proj.shift_x = shift_x;
  f.proj.shift_y = shift_y;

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

  if (wall_opening) resolve_wall_opening(out);

  FrameStats st;
  st.nearest_behind_wall_mm = std::numeric_limits<float>::infinity();
  int64_t nearest_pixel = -1;
  for (const auto& sc : scratch) {
    st.behind_wall_pixels += sc.behind_wall_pixels;
    if (sc.nearest_behind_wall_pixel < 0) continue;
    if (sc.nearest_behind_wall < st.nearest_behind_wall_mm ||
        (sc.nearest_behind_wall == st.nearest_behind_wall_mm && sc.nearest_behind_wall_pixel < nearest_pixel)) {
      st.nearest_behind_wall_mm = sc.nearest_behind_wall;
      nearest_pixel = sc.nearest_behind_wall_pixel;
      st.nearest_behind_wall_surface = sc.nearest_behind_wall_surface;
    }
  }
  if (nearest_pixel >= 0) {
    st.nearest_behind_wall_x = static_cast<int>(nearest_pixel % w);
    st.nearest_behind_wall_y = static_cast<int>(nearest_pixel / w);
  }
  st.pixel_rays = static_cast<int64_t>(np);
  for (const auto& sc : scratch) {
    st.local_rays += sc.local_rays;
    st.ray_packets += sc.ray_packets;
    st.macro_cells_rasterized += sc.macro_cells;
    st.holes_detected += sc.holes_detected;
    st.holes_filled += sc.holes_filled;
    st.pixels_hit += sc.pixels_hit;
  }
  st.surface_pixels.assign(surfaces.size(), 0);
  st.mask_boundary_pixels.assign(surfaces.size(), 0);
  for (const auto& sc : scratch)
    for (std::size_t i = 0; i < surfaces.size(); ++i) {
      st.surface_pixels[i] += sc.surface_pixels[i];
      st.mask_boundary_pixels[i] += sc.mask_boundary_pixels[i];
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
