// verender's wall coverage (tools/verender/coverage.h; the algorithm is render/coverage.h).
#include "verender/coverage.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "core/error.h"
#include "io/atomic_file.h"
#include "io/scene_data.h"
#include "io/volume_io.h"
#include "tool_main.h"

namespace ve::verender {
namespace {

// The organ surface: the scene's first surface of object 0, as the renderer records it.
const Surface* organ_surface(const Scene& scene) {
  for (const Surface& s : scene.surfaces)
    if (s.object == 0) return &s;
  return nullptr;
}

// The chart's paths go into gnuplot's script and a shell command, both in single quotes.
void check_chart_path(const std::string& chart_path) {
  if (chart_path.find('\'') != std::string::npos)
    throw UsageError("--coverage-chart " + chart_path + ": a path with a single quote in it is not supported");
}

void write_chart(const CoverageRecord& r, const std::string& chart_path) {
  check_chart_path(chart_path);
  AtomicFile out(chart_path);
  const std::string data = out.temp_path() + ".dat", script = out.temp_path() + ".gp";
  {
    std::ofstream d(data);
    const auto cumulative = r.cumulative_percent();
    for (std::size_t f = 0; f < r.frames.size(); ++f) d << r.frames[f] << ' ' << cumulative[f] << '\n';
    std::ofstream g(script);
    const double total = r.wall.total_area_mm2();
    char title[200];
    std::snprintf(title, sizeof title, "Wall seen: %.1f %% of %.0f mm^2 (within %g mm, %g deg of face-on)",
                  total > 0 ? 100.0 * r.seen_area_mm2() / total : 0.0, total, r.limits.max_distance_mm,
                  r.limits.max_angle_deg);
    g << "set terminal pngcairo size 800,450\nset output '" << out.temp_path() << "'\n"
      << "set title '" << title << "'\nset xlabel 'frame'\nset ylabel 'wall seen so far (%)'\n"
      << "set yrange [0:100]\nset grid\nunset key\n"
      << "plot '" << data << "' using 1:2 with lines lw 2 lc rgb '#1f77b4'\n";
  }
  const std::string command = "gnuplot '" + script + "' 2>&1";
  const int rc = std::system(command.c_str());
  std::filesystem::remove(data);
  std::filesystem::remove(script);
  if (rc != 0) throw InputError(chart_path, "gnuplot failed to draw the coverage chart (is gnuplot installed?)");
  out.commit();
}

}  // namespace

void add_coverage_options(CLI::App& app, CoverageOptions& o) {
  app.add_option("--lumen", o.lumen, "Lumen label volume on the scan's grid (nonzero: lumen), e.g. vesegment airway's");
  app.add_option("--coverage", o.coverage,
                 "Wall coverage JSON: the organ surface's cells next to the lumen, which were seen, the unseen "
                 "patches (needs --lumen). Shards' files merge with `verender merge-coverage`");
  app.add_option("--unseen", o.unseen, "Label volume of the unseen wall's patches, 1 the largest (needs --coverage)");
  app.add_option("--coverage-chart", o.chart, "PNG chart of coverage against frame number (needs --coverage)");
  app.add_option("--coverage-max-distance-mm", o.max_distance_mm,
                 "A wall cell is seen from pixels whose first crossing of the organ surface lies in it within this "
                 "distance of the eye")
      ->check(ve::finite_number())->check(CLI::Range(0.0, 1e6))->capture_default_str();
  app.add_option("--coverage-max-angle-deg", o.max_angle_deg,
                 "... and at most this angle between the ray and the surface normal (0: face-on)")
      ->check(ve::finite_number())->check(CLI::Range(0.0, 90.0))->capture_default_str();
  app.add_option("--coverage-min-patch-mm2", o.min_patch_mm2, "Unseen patches listed in the coverage JSON from this area")
      ->check(ve::finite_number())->check(CLI::Range(0.0, 1e9))->capture_default_str();
  app.add_option("--lumen-reach", o.lumen_reach,
                 "Wall cells are surface cells with a lumen voxel within this many voxels of a corner")
      ->check(CLI::Range(0, 8))->capture_default_str();
  app.add_option("--coverage-within-mm", o.within_mm,
                 "Only the wall within this distance of some eye of the camera path (0: all of the wall next to the "
                 "lumen)")
      ->check(ve::finite_number())->check(CLI::Range(0.0, 1e6))->capture_default_str();
  app.add_option("--coverage-overlay", o.overlay,
                 "A finished run's coverage JSON: the frames show its unseen wall magenta and its seen wall green");
}

void write_coverage_outputs(const CoverageRecord& record, const std::string& json_path, const std::string& unseen_path,
                            const std::string& chart_path) {
  if (!json_path.empty()) write_file_atomically(json_path, coverage_json(record));
  if (!unseen_path.empty()) write_volume(record.unseen_volume(), unseen_path);
  if (!chart_path.empty()) write_chart(record, chart_path);
}

CoverageRun::CoverageRun(const CoverageOptions& o, const Volume& scan, const Scene& scene,
                         const std::vector<CameraFrame>& path, const std::vector<std::string>& inputs)
    : options_(o) {
  if (o.coverage.empty() && (!o.unseen.empty() || !o.chart.empty()))
    throw UsageError("--unseen and --coverage-chart need --coverage");
  if (!o.coverage.empty() && o.lumen.empty()) throw UsageError("--coverage needs --lumen (the lumen label volume)");
  for (const auto& p : {o.coverage, o.unseen, o.chart})
    if (!p.empty()) refuse_overwriting_inputs(p, inputs);
  check_chart_path(o.chart);
  const Surface* organ = organ_surface(scene);
  if ((!o.coverage.empty() || !o.overlay.empty()) && !organ)
    throw UsageError("--coverage and --coverage-overlay need a scene surface of object 0 (the organ wall)");
  if (!o.coverage.empty()) {
    const Volume lumen = load_labels(o.lumen, scan.grid());
    wall_ = find_wall(scan, organ->threshold, lumen, o.lumen_reach, o.lumen);
    record_.limits = {o.max_distance_mm, o.max_angle_deg};
    record_.min_patch_mm2 = o.min_patch_mm2;
    for (const CameraFrame& c : path) record_.eyes.push_back(c.eye);
    if (o.within_mm > 0) wall_ = wall_near(wall_, record_.eyes, o.within_mm);
    tracker_ = std::make_unique<CoverageTracker>(wall_, record_.limits);
  }
  if (!o.overlay.empty()) {
    overlay_ = std::make_unique<CoverageRecord>(read_coverage(o.overlay));
    if (!overlay_->wall.grid.same_geometry(scan.grid()))
      throw InputError(o.overlay, "the coverage file is of another grid than the scan's");
  }
}

void CoverageRun::prepare(RenderOptions& options) const { options.record_wall_hits = active(); }

nlohmann::json CoverageRun::add_frame(int frame, FrameImages& img) {
  nlohmann::json entry = nullptr;
  if (tracker_) {
    const auto t0 = std::chrono::steady_clock::now();
    const CoverageTracker::FrameArea area = tracker_->add_frame(frame, img);
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    record_.frames.push_back(frame);
    const double total = wall_.total_area_mm2();
    // tracking_ms: the tracker's time for the frame, beside the render's time_ms (its cost, render/README.md).
    // Only what the frame itself saw: the share seen so far depends on which frames a shard rendered before, and
    // the stats of shards must merge into one run's. The running coverage is the coverage file's (merge-coverage).
    entry = {{"frame_seen_percent", total > 0 ? 100.0 * area.seen_mm2 / total : 0.0},
             {"frame_seen_area_mm2", area.seen_mm2},
             {"tracking_ms", ms}};
  }
  if (overlay_) {
    const Wall& w = overlay_->wall;
    for (std::size_t i = 0; i < img.wall_cell.size(); ++i) {
      if (img.wall_cell[i] < 0) continue;
      const int64_t at = w.find(img.wall_cell[i]);
      if (at < 0) continue;
      const bool seen = overlay_->first_seen[static_cast<std::size_t>(at)] >= 0;
      static constexpr float kSeen[3] = {0.2f, 0.85f, 0.3f}, kUnseen[3] = {1.0f, 0.0f, 0.85f};
      const float* tint = seen ? kSeen : kUnseen;
      const float weight = seen ? 0.35f : 0.7f;
      for (int c = 0; c < 3; ++c) {
        uint8_t& v = img.rgb[3 * i + static_cast<std::size_t>(c)];
        v = static_cast<uint8_t>(std::lround(v * (1 - weight) + 255.0f * tint[c] * weight));
      }
    }
  }
  return entry;
}

void CoverageRun::finish() {
  if (!tracker_) return;
  std::sort(record_.frames.begin(), record_.frames.end());
  record_.wall = wall_;
  record_.first_seen = tracker_->first_seen();
  write_coverage_outputs(record_, options_.coverage, options_.unseen, options_.chart);
}

int merge_coverage_main(int argc, char** argv) {
  CLI::App app{"Merges the coverage JSONs of the shards of one sequence (verender --shard I/N --coverage F) into the "
               "sequence's: the same as a single run's.",
               "verender merge-coverage"};
  add_version(app);
  std::string output, unseen, chart;
  std::vector<std::string> inputs;
  app.add_option("--output", output, "Merged coverage JSON")->required();
  app.add_option("--unseen", unseen, "Label volume of the unseen wall's patches");
  app.add_option("--coverage-chart", chart, "PNG chart of coverage against frame number");
  app.add_option("shards", inputs, "The shards' coverage JSONs")->required();
  return run_tool(app, argc, argv, [&] {
    for (const auto& p : {output, unseen, chart})
      if (!p.empty()) refuse_overwriting_inputs(p, inputs);
    check_chart_path(chart);
    std::vector<CoverageRecord> shards;
    for (const auto& p : inputs) shards.push_back(read_coverage(p));
    write_coverage_outputs(merge_coverage(shards, inputs), output, unseen, chart);
  });
}

}  // namespace ve::verender
