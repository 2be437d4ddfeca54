// Output names for frame sequences: printf-style patterns with exactly one integer conversion (%d, %04d, ...).
#pragma once
#include <string>
#include <vector>

namespace ve {

bool is_frame_pattern(const std::string& pattern);
// Throws UsageError for a pattern with another conversion, or more than one.
std::string format_frame(const std::string& pattern, long long index);

// "A-B", "A" or "" (all): inclusive frame indices within [0, count). Throws UsageError.
std::vector<int> parse_frame_range(const std::string& spec, int count);
// Keeps the frames whose position in `frames` is congruent to I modulo N, for "I/N". Throws UsageError.
std::vector<int> apply_shard(const std::vector<int>& frames, const std::string& shard);

}  // namespace ve
