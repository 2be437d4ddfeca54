// The coverage JSON (render/coverage.h): written from a record alone, read back with every field checked, and the
// merge of the shards of one sequence.
#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "io/json_util.h"
#include "io/volume_io.h"
#include "render/coverage.h"

namespace ve {
namespace {

constexpr const char* kFormat = "verender-coverage";
constexpr int kVersion = 1;

nlohmann::json vec_json(const Vec3& v) { return {v[0], v[1], v[2]}; }

}  // namespace

std::string coverage_json(const CoverageRecord& r) {
  const double total = r.wall.total_area_mm2(), seen = r.seen_area_mm2();
  nlohmann::json j;
  j["format"] = kFormat;
  j["version"] = kVersion;
  j["threshold"] = r.wall.threshold;
  j["max_distance_mm"] = r.limits.max_distance_mm;
  j["max_angle_deg"] = r.limits.max_angle_deg;
  j["min_patch_mm2"] = r.min_patch_mm2;
  j["wall_cells"] = r.wall.cell.size();
  j["wall_area_mm2"] = total;
  j["seen_area_mm2"] = seen;
  j["coverage_percent"] = total > 0 ? 100.0 * seen / total : 0.0;
  const auto cumulative = r.cumulative_percent();
  nlohmann::json frames = nlohmann::json::array();
  for (std::size_t f = 0; f < r.frames.size(); ++f) frames.push_back({{"index", r.frames[f]}, {"coverage_percent", cumulative[f]}});
  j["frames"] = frames;
  const auto patches = r.unseen_patches();
  nlohmann::json listed = nlohmann::json::array();
  double unseen = 0, listed_area = 0;
  for (const UnseenPatch& p : patches) {
    unseen += p.area_mm2;
    if (p.area_mm2 < r.min_patch_mm2) continue;
    listed_area += p.area_mm2;
    listed.push_back({{"label", p.label},
                      {"area_mm2", p.area_mm2},
                      {"cells", p.cells},
                      {"centroid_lps_mm", vec_json(p.centroid)},
                      {"nearest_frame", p.nearest_frame}});
  }
  j["unseen"] = {{"patches", patches.size()},
                 {"area_mm2", unseen},
                 {"listed_patches", listed.size()},
                 {"listed_area_mm2", listed_area},
                 {"coverage_percent_if_listed_reviewed", total > 0 ? 100.0 * (seen + listed_area) / total : 0.0}};
  j["patches"] = listed;
  const Grid& g = r.wall.grid;
  j["grid"] = {{"size", {g.size[0], g.size[1], g.size[2]}},
               {"spacing", vec_json(g.spacing)},
               {"origin", vec_json(g.origin)},
               {"direction", g.direction}};
  nlohmann::json eyes = nlohmann::json::array();
  for (const Vec3& e : r.eyes) eyes.push_back(vec_json(e));
  j["path_eyes"] = eyes;
  j["wall"] = {{"cells", r.wall.cell},
               {"area_mm2", r.wall.area_mm2},
               {"air_corners", r.wall.air_corners},
               {"first_seen", r.first_seen}};
  return j.dump() + "\n";
}

CoverageRecord read_coverage(const std::string& path) { return parse_coverage(read_json_file(path), path); }

CoverageRecord parse_coverage(const nlohmann::json& j, const std::string& path) {
  auto bad = [&](const std::string& what) { return InputError(path, what); };
  if (!j.is_object() || !j.contains("format") || j["format"] != kFormat)
    throw bad("not a verender coverage file (no \"format\": \"" + std::string(kFormat) + "\")");
  if (json_number(j, "version", path, "") != kVersion) throw bad("coverage file version is not " + std::to_string(kVersion));
  CoverageRecord r;
  r.wall.threshold = static_cast<float>(json_number(j, "threshold", path, ""));
  r.limits.max_distance_mm = json_number(j, "max_distance_mm", path, "");
  r.limits.max_angle_deg = json_number(j, "max_angle_deg", path, "");
  r.min_patch_mm2 = json_number(j, "min_patch_mm2", path, "");
  const auto& grid = json_require(j, "grid", path);
  const auto& size = json_require(grid, "size", path, "grid");
  if (!size.is_array() || size.size() != 3) throw bad("grid.size must be 3 integers");
  for (int a = 0; a < 3; ++a) {
    if (!size[static_cast<std::size_t>(a)].is_number_integer()) throw bad("grid.size must be 3 integers");
    const int64_t n = size[static_cast<std::size_t>(a)].get<int64_t>();
    if (n < 1 || n > 65536) throw bad("grid.size must lie in 1..65536");
    r.wall.grid.size[static_cast<std::size_t>(a)] = n;
    r.wall.cells[static_cast<std::size_t>(a)] = n - 1;
  }
  r.wall.grid.spacing = json_vec3(grid, "spacing", path, "grid");
  r.wall.grid.origin = json_vec3(grid, "origin", path, "grid");
  const auto& dir = json_require(grid, "direction", path, "grid");
  if (!dir.is_array() || dir.size() != 9) throw bad("grid.direction must be 9 numbers");
  for (std::size_t i = 0; i < 9; ++i) {
    if (!dir[i].is_number() || !std::isfinite(dir[i].get<double>())) throw bad("grid.direction must be 9 numbers");
    r.wall.grid.direction[i] = dir[i].get<double>();
  }
  for (double s : r.wall.grid.spacing)
    if (!(s > 0)) throw bad("grid.spacing must be positive");
  // The unseen label volume (uint16) is allocated on this grid.
  if (static_cast<uint64_t>(r.wall.grid.voxel_count()) * 2 > ReadOptions::default_memory_limit())
    throw bad("grid " + r.wall.grid.describe() + " is larger than this machine's memory limit for volumes");
  const auto& eyes = json_require(j, "path_eyes", path);
  if (!eyes.is_array()) throw bad("path_eyes must be an array");
  for (const auto& e : eyes) {
    if (!e.is_array() || e.size() != 3) throw bad("path_eyes: each eye is 3 numbers");
    Vec3 v{};
    for (std::size_t a = 0; a < 3; ++a) {
      if (!e[a].is_number() || !std::isfinite(e[a].get<double>())) throw bad("path_eyes: each eye is 3 numbers");
      v[a] = e[a].get<double>();
    }
    r.eyes.push_back(v);
  }
  const auto& frames = json_require(j, "frames", path);
  if (!frames.is_array()) throw bad("frames must be an array");
  for (const auto& f : frames) {
    const double i = json_number(f, "index", path, "frames");
    if (i != std::floor(i) || i < 0 || i >= static_cast<double>(r.eyes.size())) throw bad("frames: an index outside the path");
    if (!r.frames.empty() && i <= r.frames.back()) throw bad("frames must be in ascending order");
    r.frames.push_back(static_cast<int>(i));
  }
  const auto& wall = json_require(j, "wall", path);
  const auto& cells = json_require(wall, "cells", path, "wall"), &area = json_require(wall, "area_mm2", path, "wall"),
              &air = json_require(wall, "air_corners", path, "wall"), &seen = json_require(wall, "first_seen", path, "wall");
  if (!cells.is_array() || !area.is_array() || !air.is_array() || !seen.is_array() || area.size() != cells.size() ||
      air.size() != cells.size() || seen.size() != cells.size())
    throw bad("wall: cells, area_mm2, air_corners and first_seen must be arrays of one length");
  const int64_t cell_count = r.wall.cells[0] * r.wall.cells[1] * r.wall.cells[2];
  for (std::size_t w = 0; w < cells.size(); ++w) {
    if (!cells[w].is_number_integer() || !air[w].is_number_integer() || !seen[w].is_number_integer() ||
        !area[w].is_number())
      throw bad("wall: entry " + std::to_string(w) + " is not numeric");
    const int64_t c = cells[w].get<int64_t>(), a = air[w].get<int64_t>(), s = seen[w].get<int64_t>();
    const double m = area[w].get<double>();
    if (c < 0 || c >= cell_count || (!r.wall.cell.empty() && c <= r.wall.cell.back()))
      throw bad("wall: cells must be ascending indices within the grid");
    if (a < 0 || a > 255 || !(m >= 0 && m < 1e6)) throw bad("wall: entry " + std::to_string(w) + " out of range");
    if (s != -1 && !std::binary_search(r.frames.begin(), r.frames.end(), s))
      throw bad("wall: first_seen of entry " + std::to_string(w) + " is not a rendered frame");
    r.wall.cell.push_back(c);
    r.wall.area_mm2.push_back(static_cast<float>(m));
    r.wall.air_corners.push_back(static_cast<uint8_t>(a));
    r.first_seen.push_back(static_cast<int32_t>(s));
  }
  return r;
}

CoverageRecord merge_coverage(const std::vector<CoverageRecord>& shards, const std::vector<std::string>& paths) {
  if (shards.empty()) throw std::invalid_argument("merge_coverage: no shards");
  CoverageRecord m = shards[0];
  for (std::size_t s = 1; s < shards.size(); ++s) {
    const CoverageRecord& r = shards[s];
    const std::string& p = s < paths.size() ? paths[s] : "shard";
    auto differs = [&](const std::string& what) {
      return InputError(p, what + " differs from " + (paths.empty() ? "the first shard" : paths[0]) +
                               "'s: not a shard of the same sequence");
    };
    if (!r.wall.grid.same_geometry(m.wall.grid, 0)) throw differs("the grid");
    if (r.wall.threshold != m.wall.threshold || r.wall.cell != m.wall.cell || r.wall.area_mm2 != m.wall.area_mm2 ||
        r.wall.air_corners != m.wall.air_corners)
      throw differs("the wall");
    if (r.limits.max_distance_mm != m.limits.max_distance_mm || r.limits.max_angle_deg != m.limits.max_angle_deg ||
        r.min_patch_mm2 != m.min_patch_mm2)
      throw differs("the coverage limits");
    if (r.eyes != m.eyes) throw differs("the camera path");
    std::vector<int> both;
    std::set_intersection(m.frames.begin(), m.frames.end(), r.frames.begin(), r.frames.end(), std::back_inserter(both));
    if (!both.empty()) throw InputError(p, "frame " + std::to_string(both[0]) + " is also in an earlier shard");
    std::vector<int> frames;
    std::merge(m.frames.begin(), m.frames.end(), r.frames.begin(), r.frames.end(), std::back_inserter(frames));
    m.frames = frames;
    for (std::size_t w = 0; w < m.first_seen.size(); ++w) {
      const int32_t a = m.first_seen[w], b = r.first_seen[w];
      if (b >= 0 && (a < 0 || b < a)) m.first_seen[w] = b;
    }
  }
  return m;
}

}  // namespace ve
