// verender: cell-based first-hit ray casting of a scene's iso-surfaces along a camera path (paper section 5),
// with conventional ray casting as the baseline and a double-precision reference.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <nlohmann/json.hpp>

#include "io/atomic_file.h"
#include "path/camera.h"
#include "core/colormap.h"
#include "core/frame_pattern.h"
#include "io/image_io.h"
#include "core/interrupt.h"
#include "octree/octree.h"
#include "core/progress.h"
#include "render/renderer.h"
#include "render/render_stats.h"
#include "render/scene.h"
#include "verender/commands.h"
#include "io/scene_data.h"
#include "tool_main.h"
#include "verender/coverage.h"
#include "verender/path_extras.h"

namespace {

void parse_size(const std::string& spec, int& w, int& h) {
  const auto x = spec.find('x');
  try {
    if (x == std::string::npos) throw std::invalid_argument("x");
    std::size_t u1 = 0, u2 = 0;
    w = std::stoi(spec.substr(0, x), &u1);
    h = std::stoi(spec.substr(x + 1), &u2);
    if (u1 != x || u2 != spec.size() - x - 1) throw std::invalid_argument("x");
  } catch (const std::exception&) {
    throw ve::UsageError("--size " + spec + ": expected WxH, e.g. 512x512");
  }
  if (w < 1 || h < 1 || w > 16384 || h > 16384) throw ve::UsageError("--size " + spec + ": each side must be 1..16384");
  // About 45 bytes of frame buffers a pixel (66 with --samples above 1): 8192 x 8192 is 3 GB (4.4 GB), where
  // 16384 x 16384 would take 12 GB.
  if (int64_t{w} * h > int64_t{8192} * 8192)
    throw ve::UsageError("--size " + spec + ": at most 8192 x 8192 = 67108864 pixels");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc > 1 && std::string(argv[1]) == "merge-stats") return ve::verender::run_merge_stats(argc - 1, argv + 1);
  if (argc > 1 && std::string(argv[1]) == "merge-coverage") return ve::verender::merge_coverage_main(argc - 1, argv + 1);
  CLI::App app{"Renders iso-surfaces of a CT scan along a camera path by cell-based first-hit ray casting.", "verender"};
  ve::add_version(app);
  std::string volume_path, labels_path, octree_path, scene_path, camera_path, size = "512x512", output;
  std::string frames_spec, shard, method = "cell", intersection = "exact", stats_path, depth_pattern, ids_pattern,
                                  rays_pattern, behind_wall_pattern, est = "off", hole_fill = "off", footprint = "on", est_rule = "after-hit", packets = "on";
  int threads = 0, tile = ve::RenderOptions{}.tile_size, footprint_subcells = ve::RenderOptions{}.footprint_subcells,
      png_compression = 1, samples = 1;
  double footprint_min_pixels = ve::RenderOptions{}.footprint_min_pixels_per_cell,
         subcell_min_pixels = ve::RenderOptions{}.subcell_min_pixels_per_cell,
         est_min_pixels = ve::RenderOptions{}.est_min_pixels_per_cell;
  bool depth_any = false;
  ve::verender::CoverageOptions coverage_options;
  ve::verender::ExtraOptions extra;
  app.add_option("--volume", volume_path, "The scan")->required();
  app.add_option("--labels", labels_path, "Label volume the octree was built with");
  app.add_option("--octree", octree_path, "Octree from vebuild-octree")->required();
  app.add_option("--scene", scene_path, "Scene JSON: surfaces, thresholds, colours, opacities")->required();
  app.add_option("--camera", camera_path, "Camera path JSON")->required();
  app.add_option("--size", size, "Image size WxH in pixels")->capture_default_str();
  app.add_option("--output", output, "Colour frames, a pattern such as 'out/frame_%04d.png'")->required();
  app.add_option("--frames", frames_spec, "Frames A-B (inclusive indices into the camera path)");
  app.add_option("--shard", shard, "I/N: render every N-th selected frame starting at the I-th");
  app.add_option("--method", method, "cell | conventional | reference")
      ->check(CLI::IsMember({"cell", "conventional", "reference"}))->capture_default_str();
  app.add_option("--intersection", intersection, "exact | neubauer | linear")
      ->check(CLI::IsMember({"exact", "neubauer", "linear"}))->capture_default_str();
  app.add_option("--threads", threads, "Render threads (0: all cores)")->check(CLI::Range(0, 256));
  app.add_option("--tile", tile, "Tile size in pixels for parallel work")->check(CLI::Range(8, 1024))->capture_default_str();
  app.add_option("--stats", stats_path, "Per-frame statistics JSON");
  // At zlib's default level 6, writing a 512x512 PNG took longer than rendering it; level 1 is about 6x faster to
  // write for files about 30 % larger, with the same pixels.
  app.add_option("--png-compression", png_compression, "zlib level of PNG outputs, 0 (none) .. 9 (smallest)")
      ->check(CLI::Range(0, 9))
      ->capture_default_str();
  app.add_option("--depth", depth_pattern, "Depth images (float EXR, mm along the ray, inf for no hit)");
  app.add_flag("--depth-any", depth_any, "Depth of the first hit of any surface, not only of opaque ones");
  app.add_option("--ids", ids_pattern, "Object-id images (16-bit PNG; 65535 where nothing is hit)");
  app.add_option("--rays", rays_pattern, "Local rays per pixel as a heat map (0 black .. 8 and more white)");
  app.add_option("--behind-wall", behind_wall_pattern,
                 "Distance behind the wall (float EXR, mm along the ray from the first crossing of a semi-transparent "
                 "surface to the first opaque hit behind it, inf where there is none)");
  std::string samples_text = "1";
  app.add_option("--samples", samples_text,
                 "Rays a pixel, colour averaged (anti-aliasing for frames to watch): 1, 4 (rotated grid), 9 or 16 "
                 "(regular grid), or adaptive: the centre ray, then the 4 of the rotated grid only where a pixel's "
                 "neighbourhood shows another object, a depth step or a colour contrast; depth, ids, behind-wall and "
                 "rays from the centre ray")
      ->check(CLI::IsMember({"1", "4", "9", "16", "adaptive"}))->capture_default_str();
  app.add_option("--est", est, "Early scan line termination (section 5.2): on | off")->check(CLI::IsMember({"on", "off"}));
  app.add_option("--footprint", footprint, "Cast local rays only inside the projections of surface cells: on | off")
      ->check(CLI::IsMember({"on", "off"}));
  app.add_option("--footprint-subcells", footprint_subcells,
                 "Footprint from the cells (1), half-cells (2) or quarter-cells (4) that straddle a threshold: finer "
                 "casts fewer local rays but projects more")
      ->check(CLI::IsMember({1, 2, 4}))->capture_default_str();
  app.add_option("--footprint-min-pixels", footprint_min_pixels,
                 "No footprint in macro-cells with fewer open pixels than this per surface cell (0: always)")
      ->check(ve::finite_number())->check(CLI::Range(0.0, 1e6))->capture_default_str();
  app.add_option("--subcell-min-pixels", subcell_min_pixels,
                 "Whole-cell footprint in macro-cells with fewer open pixels than this per surface cell (0: always "
                 "sub-cells)")
      ->check(ve::finite_number())->check(CLI::Range(0.0, 1e6))->capture_default_str();
  app.add_option("--est-rule", est_rule, "after-hit: a scan line stops at a blank pixel after a hit; first-blank: at "
                                         "the first blank pixel, as the paper words it")
      ->check(CLI::IsMember({"after-hit", "first-blank"}));
  app.add_option("--est-min-pixels", est_min_pixels,
                 "No EST in macro-cells whose projection has fewer pixels than this per surface cell")
      ->check(ve::finite_number())->check(CLI::Range(0.0, 1e6))->capture_default_str();
  app.add_option("--hole-fill", hole_fill, "Recover pixels EST left blank: on | off")->check(CLI::IsMember({"on", "off"}));
  app.add_option("--packets", packets, "Local rays eight at a time (on) or one at a time, as in the paper (off)")
      ->check(CLI::IsMember({"on", "off"}))->capture_default_str();
  ve::verender::add_coverage_options(app, coverage_options);  // first: it registers --lumen, which extras share
  ve::verender::add_extra_options(app, extra);
  app.footer(
      "The composite view (scene JSON, see lib/render/README.md): a surface's \"opacity\": {\"facing\": a, \"edge\": "
      "b, \"exponent\": k} is a + (b - a)(1 - |n.v|)^k, so a semi-transparent wall is clearer where it faces the eye "
      "and denser where seen edge-on; \"depth_cue\": {\"near_mm\": N, \"far_mm\": F} fades each colour towards "
      "the background from N to F mm along the ray.\n"
      "Legend of \"behind_wall_tint\": {\"color\": C, \"near_mm\": N, \"far_mm\": F}: an opaque object less "
      "than N mm behind the wall (along the ray from the wall's first crossing) is drawn in C, fading linearly to its "
      "own colour at F mm and beyond; e.g. [1, 0, 0], 5, 20: red under 5 mm, fading over 5 to 20 mm. The stats give "
      "each frame's nearest such distance, its pixel and object.\n"
      "Shards: runs with --shard I/N (or --frames A-B) write the same frames, depth and id images as one run, byte for "
      "byte; `verender merge-stats --output ALL.json SHARD.json...` merges their --stats files into the one run's "
      "(times aside).");
  return ve::run_tool(app, argc, argv, [&] {
    int w = 0, h = 0;
    parse_size(size, w, h);
    const std::vector<std::string> inputs{volume_path, labels_path, octree_path, scene_path, camera_path,
                                          coverage_options.lumen, coverage_options.overlay};
    for (const auto& p : {output, depth_pattern, ids_pattern, rays_pattern, behind_wall_pattern})
      if (!p.empty()) ve::format_frame(p, 0);  // validates the pattern
    if (!stats_path.empty()) ve::refuse_overwriting_inputs(stats_path, inputs);

    const ve::Volume scan = ve::load_scan(volume_path);
    ve::Volume labels;
    if (!labels_path.empty()) labels = ve::load_labels(labels_path, scan.grid());
    const ve::Volume* lp = labels_path.empty() ? nullptr : &labels;
    const ve::Octree octree = ve::Octree::read(octree_path);
    octree.check_matches(scan, lp, octree_path);
    const ve::Scene scene = ve::read_scene(scene_path);
    const auto path = ve::read_camera_path(camera_path, scan.grid());
    auto frames = ve::apply_shard(ve::parse_frame_range(frames_spec, static_cast<int>(path.size())), shard);
    if (frames.size() > 1 && !ve::is_frame_pattern(output))
      throw ve::UsageError("--output " + output + ": several frames need a pattern such as frame_%04d.png");

    ve::RenderOptions opt;
    opt.method = method == "cell" ? ve::Method::Cell : method == "conventional" ? ve::Method::Conventional : ve::Method::Reference;
    opt.intersection = intersection == "exact" ? ve::Intersection::Exact
                       : intersection == "neubauer" ? ve::Intersection::Neubauer : ve::Intersection::Linear;
    opt.threads = threads;
    opt.tile_size = tile;
    opt.depth_any = depth_any;
    opt.est = est == "on";
    opt.footprint = footprint == "on";
    opt.footprint_subcells = footprint_subcells;
    opt.footprint_min_pixels_per_cell = footprint_min_pixels;
    opt.subcell_min_pixels_per_cell = subcell_min_pixels;
    opt.est_after_hit = est_rule == "after-hit";
    opt.est_min_pixels_per_cell = est_min_pixels;
    opt.hole_fill = hole_fill == "on";
    opt.packets = packets == "on";
    opt.adaptive = samples_text == "adaptive";
    samples = opt.adaptive ? 4 : std::stoi(samples_text);
    opt.samples = samples;
    ve::verender::CoverageRun coverage(coverage_options, scan, scene, path, inputs);
    coverage.prepare(opt);
    ve::Renderer renderer(scan, lp, octree, scene, opt, scene_path);
    ve::verender::PathExtras extras(extra, scan, lp, octree, scene, path, inputs, frames.size(), png_compression);
    ve::FrameImages img;
    img.width = w;
    img.height = h;
    std::vector<uint8_t> heat(static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 3);

    nlohmann::json stats;
    stats["method"] = method;
    stats["intersection"] = intersection;
    stats["size"] = {w, h};
    stats["est"] = opt.est;
    stats["footprint"] = opt.footprint;
    stats["hole_fill"] = opt.hole_fill;
    stats["est_rule"] = est_rule;
    stats["est_min_pixels"] = opt.est_min_pixels_per_cell;
    stats["packets"] = opt.packets;
    stats["samples"] = samples;
    stats["adaptive_samples"] = opt.adaptive;
    stats["sample_pattern"] = ve::sample_pattern(samples);
    extras.describe(stats);
    stats["frames"] = nlohmann::json::array();
    auto behind_wall_json = [&](const ve::FrameStats& st) {
      nlohmann::json j = {{"pixels", st.behind_wall_pixels}, {"nearest_mm", nullptr}};
      if (st.nearest_behind_wall_surface < 0) return j;
      const ve::Surface& s = scene.surfaces[static_cast<std::size_t>(st.nearest_behind_wall_surface)];
      j["nearest_mm"] = st.nearest_behind_wall_mm;
      j["x"] = st.nearest_behind_wall_x;
      j["y"] = st.nearest_behind_wall_y;
      j["object"] = s.object;
      j["name"] = s.name;
      return j;
    };
    // The target lesion (a surface's "target": true): where it lies from the eye and from the wall, and whether the
    // view's centre ray passes through it (render/renderer.h, FrameStats::Target); null distances where not in view.
    const int target_surface = scene.target_surface();
    auto target_json = [&](const ve::FrameStats& st) {
      const auto& t = st.target;
      auto mm = [](float v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
      return nlohmann::json{{"name", scene.surfaces[static_cast<std::size_t>(target_surface)].name},
                            {"pixels", t.pixels},
                            {"hidden_pixels", t.hidden_pixels},
                            {"nearest", {{"eye_mm", mm(t.nearest_eye_mm)}, {"wall_mm", mm(t.nearest_wall_mm)},
                                         {"x", t.nearest_x}, {"y", t.nearest_y}}},
                            {"centre_ray_hits", t.centre_hit},
                            {"centre", {{"eye_mm", mm(t.centre_eye_mm)}, {"wall_mm", mm(t.centre_wall_mm)}}}};
    };
    // Per surface: its pixels, and for a masked object those whose crossing its label boundary made.
    auto surface_json = [&](const ve::FrameStats& st) {
      nlohmann::json list = nlohmann::json::array();
      for (std::size_t i = 0; i < scene.surfaces.size(); ++i) {
        const int64_t n = st.surface_pixels[i], m = st.mask_boundary_pixels[i];
        list.push_back({{"name", scene.surfaces[i].name},
                        {"object", scene.surfaces[i].object},
                        {"pixels", n},
                        {"mask_boundary_pixels", m},
                        {"mask_boundary_fraction", n > 0 ? static_cast<double>(m) / static_cast<double>(n) : 0.0}});
      }
      return list;
    };
    nlohmann::json surface_names = nlohmann::json::array();
    for (const ve::Surface& s : scene.surfaces) surface_names.push_back({{"name", s.name}, {"object", s.object}});
    // Rewritten as the frames come, so that a run killed outright still leaves the stats of what it finished (and
    // resumes with --frames); at most every 2 s, because the summary and the file grow with the frames, and a
    // rewrite after each of 10000 frames would write gigabytes. The last frame and an interrupt always write.
    auto last_write = std::chrono::steady_clock::now();
    auto write_stats = [&](bool interrupted) {
      if (stats_path.empty()) return;
      last_write = std::chrono::steady_clock::now();
      // From the frames' entries alone, as `verender merge-stats` computes it for shards.
      stats["summary"] = ve::render_stats_summary(stats["frames"], surface_names);
      stats["interrupted"] = interrupted;
      ve::write_file_atomically(stats_path, stats.dump(1) + "\n");
    };
    ve::Progress progress("verender", static_cast<int64_t>(frames.size()));
    int64_t done = 0;
    try {
      for (int f : frames) {
        ve::check_interrupted();
        const ve::FrameStats st = renderer.render(path[static_cast<std::size_t>(f)], img);
        const nlohmann::json frame_coverage = coverage.add_frame(f, img);
        const std::string out = ve::format_frame(output, f);
        for (const auto& p : {output, depth_pattern, ids_pattern, rays_pattern, behind_wall_pattern})
          if (!p.empty()) ve::refuse_overwriting_inputs(ve::format_frame(p, f), inputs);
        ve::write_image_u8(out, w, h, 3, img.rgb.data(), png_compression);
        if (!depth_pattern.empty()) ve::write_image_f32(ve::format_frame(depth_pattern, f), w, h, 1, img.depth.data());
        if (!behind_wall_pattern.empty())
          ve::write_image_f32(ve::format_frame(behind_wall_pattern, f), w, h, 1, img.behind_wall.data());
        if (!ids_pattern.empty())
          ve::write_image_u16(ve::format_frame(ids_pattern, f), w, h, 1, img.ids.data(), png_compression);
        if (!rays_pattern.empty()) {
          for (std::size_t i = 0; i < img.rays.size(); ++i) {
            const auto c = ve::heat_color(std::min(1.0, img.rays[i] / 8.0));
            std::copy(c.begin(), c.end(), heat.begin() + static_cast<std::ptrdiff_t>(3 * i));
          }
          ve::write_image_u8(ve::format_frame(rays_pattern, f), w, h, 3, heat.data(), png_compression);
        }
        nlohmann::json frame_stats = {{"index", f},
                                   {"time_ms", st.time_ms},
                                   {"cpu_ms", st.cpu_ms},
                                   {"samples", st.samples},
                                   {"pixel_rays", st.pixel_rays},
                                   {"sampled_pixels", st.sampled_pixels},
                                   {"local_rays_per_pixel", st.local_rays_per_pixel},
                                   {"ray_packets", st.ray_packets},
                                   {"macro_cells_rasterized", st.macro_cells_rasterized},
                                   {"pixels_hit", st.pixels_hit},
                                   {"holes_detected", st.holes_detected},
                                   {"holes_filled", st.holes_filled},
                                   {"surfaces", surface_json(st)},
                                   {"behind_wall", behind_wall_json(st)}};
        if (!frame_coverage.is_null()) frame_stats["coverage"] = frame_coverage;
        if (target_surface >= 0) frame_stats["target_object"] = target_json(st);
        extras.frame(f, img, frame_stats);
        stats["frames"].push_back(std::move(frame_stats));
        ++done;
        if (done == static_cast<int64_t>(frames.size()) || std::chrono::steady_clock::now() - last_write >= std::chrono::seconds(2))
          write_stats(false);
        progress.update(done);
      }
      coverage.finish();
    } catch (const ve::Interrupted&) {
      write_stats(true);
      coverage.finish();
      throw;
    }
  });
}
