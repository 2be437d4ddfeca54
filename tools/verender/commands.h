// verender's subcommands besides rendering (which keeps the plain `verender --volume ...` command line).
#pragma once

namespace ve::verender {

// `verender merge-stats --output ALL.json SHARD.json...`: argv[0] is "merge-stats".
int run_merge_stats(int argc, char** argv);

}  // namespace ve::verender
