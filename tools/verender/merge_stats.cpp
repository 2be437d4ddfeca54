// verender merge-stats: the --stats files of shards (--shard I/N, --frames A-B, on one machine or many) merged into
// the file one run over all their frames would have written, times aside.
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "io/atomic_file.h"
#include "io/json_util.h"
#include "render/render_stats.h"
#include "tool_main.h"
#include "verender/commands.h"

namespace ve::verender {

int run_merge_stats(int argc, char** argv) {
  CLI::App app{"Merges the --stats files of shards of one verender run (--shard I/N or --frames A-B) into one: frames "
               "in index order, the summary recomputed from them. Equal to the single run's file except for the time "
               "keys (time_ms, cpu_ms). Refuses shards of different runs (other settings or surfaces) and shards that "
               "overlap. Exit codes: 0 merged, 1 bad input (the message names the file), 2 wrong command line.",
               "verender merge-stats"};
  ve::add_version(app);
  std::string output;
  std::vector<std::string> inputs;
  app.add_option("--output", output, "The merged stats JSON")->required();
  app.add_option("shards", inputs, "The shards' stats JSON files")->required();
  return ve::run_tool(app, argc, argv, [&] {
    ve::refuse_overwriting_inputs(output, inputs);
    std::vector<nlohmann::json> shards;
    shards.reserve(inputs.size());
    for (const std::string& path : inputs) shards.push_back(ve::read_json_file(path));
    const nlohmann::json merged = ve::merge_render_stats(shards, inputs);
    const auto& frames = merged["frames"];
    // Gaps are allowed (a partial merge is still a valid file) but named, since a lost shard leaves them.
    if (!frames.empty()) {
      const int64_t lo = frames.front()["index"].get<int64_t>(), hi = frames.back()["index"].get<int64_t>();
      const int64_t missing = hi - lo + 1 - static_cast<int64_t>(frames.size());
      if (missing > 0)
        std::cerr << "verender merge-stats: note: " << missing << " frame(s) between " << lo << " and " << hi
                  << " are in none of the shards\n";
    }
    ve::ensure_parent_directory(output);
    ve::write_file_atomically(output, merged.dump(1) + "\n");
  });
}

}  // namespace ve::verender
