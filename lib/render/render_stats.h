// verender's --stats file: per-frame statistics and their summary, and the merge of shards' files into the file one
// run over all their frames writes. The summary is computed from the per-frame entries alone, by the same function
// in verender and in the merge, so a merged file equals the single run's except for the time keys.
//
// Extension point: a new per-frame key merges by itself (frames are concatenated in index order, whatever they
// hold). A new summary key must be computed in render_stats_summary from the frames; the merge refuses a shard whose
// summary holds a key that render_stats_summary does not produce, since it could not reproduce it.
#pragma once
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace ve {

// Keys whose values are measured times (they differ from run to run and from shard to shard), at any depth.
inline const std::vector<std::string>& render_stats_time_keys() {
  // "ms": a measurement's own time (the lumen's, its distance transform's); mpr_ms and tracking_ms: the slices' and
  // the coverage tracker's time a frame.
  static const std::vector<std::string> keys{"time_ms", "cpu_ms", "mpr_ms", "tracking_ms", "ms"};
  return keys;
}

// `stats` with every time key removed at any depth: what a merged file and a single run's must agree on.
nlohmann::json without_time_keys(nlohmann::json stats);

// The summary of `frames` (verender's per-frame entries, in render order): count, min/max/mean/median of each
// numeric measure, the nearest object behind the wall and its frame, and per surface the pixel totals. `surfaces`
// lists the scene's surfaces as {"name", "object"}, so that a run of no frames still lists them.
nlohmann::json render_stats_summary(const nlohmann::json& frames, const nlohmann::json& surfaces);

// The scene's surfaces as render_stats_summary takes them, read back from a stats file's summary.
nlohmann::json summary_surface_names(const nlohmann::json& stats);

// Merges shards' stats files (`names[i]` is the file `shards[i]` was read from, for messages). The run settings
// (every top-level key but "frames", "summary" and "interrupted") must be equal, and no frame index may appear
// twice; else InputError naming the file, in one line. Frames come out in index order; "interrupted" is true when
// any shard was interrupted.
nlohmann::json merge_render_stats(const std::vector<nlohmann::json>& shards, const std::vector<std::string>& names);

}  // namespace ve
