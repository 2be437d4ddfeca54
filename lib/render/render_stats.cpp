#include "render/render_stats.h"

#include <algorithm>
#include <map>
#include <set>

#include "core/error.h"

namespace ve {

namespace {

using nlohmann::json;

json summarize(std::vector<double> v) {
  double lo = 0, hi = 0, mean = 0, median = 0;
  if (!v.empty()) {
    std::sort(v.begin(), v.end());
    lo = v.front();
    hi = v.back();
    double sum = 0;
    for (double x : v) sum += x;  // in sorted order, so that any order of the same frames gives the same sum
    mean = sum / static_cast<double>(v.size());
    const std::size_t n = v.size();
    median = n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
  }
  return {{"min", lo}, {"max", hi}, {"mean", mean}, {"median", median}};
}

// The per-frame measures whose distribution the summary gives.
constexpr const char* kSummarizedKeys[] = {"time_ms", "cpu_ms", "local_rays_per_pixel", "ray_packets",
                                           "macro_cells_rasterized", "pixels_hit", "mpr_ms"};

std::string short_dump(const json& j) {
  std::string s = j.dump();
  return s.size() > 60 ? s.substr(0, 57) + "..." : s;
}

const json& frames_of(const json& stats, const std::string& name) {
  if (!stats.is_object() || !stats.contains("frames") || !stats.at("frames").is_array())
    throw InputError(name, "is not a verender --stats file (no \"frames\" list)");
  for (const json& f : stats.at("frames"))
    if (!f.is_object() || !f.contains("index") || !f.at("index").is_number_integer())
      throw InputError(name, "has a frame without an integer \"index\"");
  return stats.at("frames");
}

std::set<std::string> keys_of(const json& object) {
  std::set<std::string> keys;
  if (object.is_object())
    for (const auto& item : object.items()) keys.insert(item.key());
  return keys;
}

// A type error deep in a hand-edited or foreign JSON file, as one line naming the file.
template <class F>
auto reading(const std::string& name, F&& read) {
  try {
    return read();
  } catch (const json::exception& e) {
    throw InputError(name, std::string("is not a well-formed verender --stats file: ") + e.what());
  }
}

}  // namespace

json without_time_keys(json stats) {
  if (stats.is_object()) {
    for (const std::string& key : render_stats_time_keys()) stats.erase(key);
    for (auto& item : stats.items()) item.value() = without_time_keys(item.value());
  } else if (stats.is_array()) {
    for (auto& element : stats) element = without_time_keys(element);
  }
  return stats;
}

json render_stats_summary(const json& frames, const json& surfaces) {
  json summary = {{"frames", frames.size()}};
  for (const char* key : kSummarizedKeys) {
    std::vector<double> values;
    values.reserve(frames.size());
    for (const json& f : frames)
      if (f.contains(key)) values.push_back(f.at(key).get<double>());
    summary[key] = summarize(std::move(values));
  }
  // The first frame with the smallest distance, as frames come in index order.
  json nearest = nullptr;
  for (const json& f : frames) {
    if (!f.contains("behind_wall") || f.at("behind_wall").at("nearest_mm").is_null()) continue;
    const double mm = f.at("behind_wall").at("nearest_mm").get<double>();
    if (nearest.is_null() || mm < nearest["nearest_mm"].get<double>()) {
      nearest = f.at("behind_wall");
      nearest["frame"] = f.at("index");
    }
  }
  summary["nearest_behind_wall"] = nearest;
  // With --lumen: the first frame of the smallest inscribed-sphere diameter (a stenosis), null without one.
  json narrowest = nullptr;
  for (const json& f : frames) {
    if (!f.contains("lumen") || f.at("lumen").value("diameter_mm", json()).is_null()) continue;
    const json& lumen = f.at("lumen");
    const double d = lumen.at("diameter_mm").get<double>();
    if (narrowest.is_null() || d < narrowest["diameter_mm"].get<double>())
      narrowest = {{"frame", f.at("index")},
                   {"diameter_mm", d},
                   {"distance_along_path_mm", f.value("distance_along_path_mm", json())},
                   {"sphere_centre", lumen.value("sphere_centre", json())}};
  }
  summary["narrowest_lumen"] = narrowest;
  json per_surface = json::array();
  for (std::size_t i = 0; i < surfaces.size(); ++i) {
    int64_t pixels = 0, boundary = 0;
    for (const json& f : frames) {
      if (!f.contains("surfaces")) continue;
      const json& s = f.at("surfaces").at(i);
      pixels += s.at("pixels").get<int64_t>();
      boundary += s.at("mask_boundary_pixels").get<int64_t>();
    }
    per_surface.push_back({{"name", surfaces.at(i).at("name")},
                           {"object", surfaces.at(i).at("object")},
                           {"pixels", pixels},
                           {"mask_boundary_pixels", boundary},
                           {"mask_boundary_fraction",
                            pixels > 0 ? static_cast<double>(boundary) / static_cast<double>(pixels) : 0.0}});
  }
  summary["surfaces"] = per_surface;
  return summary;
}

json summary_surface_names(const json& stats) {
  json names = json::array();
  if (!stats.contains("summary") || !stats.at("summary").contains("surfaces")) return names;
  for (const json& s : stats.at("summary").at("surfaces"))
    names.push_back({{"name", s.at("name")}, {"object", s.at("object")}});
  return names;
}

json merge_render_stats(const std::vector<json>& shards, const std::vector<std::string>& names) {
  if (shards.empty()) throw UsageError("no stats files to merge");
  const std::set<std::string> not_settings{"frames", "summary", "interrupted"};
  const std::set<std::string> summary_keys = keys_of(render_stats_summary(json::array(), json::array()));
  const json& first = shards.front();
  const json surfaces = reading(names.at(0), [&] { return summary_surface_names(first); });
  std::map<int64_t, std::size_t> shard_of_frame;
  std::vector<const json*> frames;
  bool interrupted = false;
  for (std::size_t i = 0; i < shards.size(); ++i) {
    const json& shard = shards[i];
    const std::string& name = names.at(i);
    const json& shard_frames = frames_of(shard, name);
    std::set<std::string> settings = keys_of(shard);
    for (const std::string& key : keys_of(first)) settings.insert(key);
    for (const std::string& key : settings) {
      if (not_settings.count(key)) continue;
      // Settings may hold times too (the lumen's distance transform): those differ from shard to shard.
      const json mine = without_time_keys(shard.value(key, json())), theirs = without_time_keys(first.value(key, json()));
      if (mine != theirs)
        throw InputError(name, "its \"" + key + "\" " + short_dump(mine) + " differs from " + names[0] + "'s " +
                                   short_dump(theirs) + ": not shards of one run");
    }
    if (reading(name, [&] { return summary_surface_names(shard); }) != surfaces)
      throw InputError(name, "its surfaces differ from " + names[0] + "'s: not shards of one run");
    for (const std::string& key : keys_of(shard.value("summary", json::object())))
      if (!summary_keys.count(key))
        throw InputError(name, "summary key \"" + key + "\" is unknown to this merge (render_stats_summary computes "
                                   "the summary from the frames; add it there)");
    for (const json& f : shard_frames) {
      const int64_t index = f.at("index").get<int64_t>();
      const auto [at, fresh] = shard_of_frame.emplace(index, i);
      if (!fresh)
        throw InputError(name, "frame " + std::to_string(index) + " is also in " + names[at->second] +
                                   ": overlapping shards");
      if (!frames.empty() && keys_of(f) != keys_of(*frames.front()))
        throw InputError(name, "frame " + std::to_string(index) + " has other keys than frame " +
                                   frames.front()->at("index").dump() + ": not shards of one run");
      frames.push_back(&f);
    }
    // The summary's own reading of the frames, so that a malformed entry is named with its file.
    reading(name, [&] { return render_stats_summary(shard_frames, surfaces); });
    interrupted = interrupted || reading(name, [&] { return shard.value("interrupted", false); });
  }
  std::sort(frames.begin(), frames.end(),
            [](const json* a, const json* b) { return a->at("index").get<int64_t>() < b->at("index").get<int64_t>(); });
  json merged = first;
  merged["frames"] = json::array();
  for (const json* f : frames) merged["frames"].push_back(*f);
  merged["summary"] = render_stats_summary(merged["frames"], surfaces);
  merged["interrupted"] = interrupted;
  return merged;
}

}  // namespace ve
