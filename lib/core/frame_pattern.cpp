#include "core/frame_pattern.h"

#include <cstdio>
#include <stdexcept>

#include "core/error.h"

namespace ve {

namespace {
// Position and length of the single integer conversion, or npos.
std::pair<std::size_t, std::size_t> find_conversion(const std::string& p) {
  std::size_t found = std::string::npos, len = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (p[i] != '%') continue;
    if (i + 1 < p.size() && p[i + 1] == '%') {
      ++i;
      continue;
    }
    std::size_t j = i + 1;
    while (j < p.size() && p[j] >= '0' && p[j] <= '9' && j - i <= 3) ++j;
    if (j >= p.size() || p[j] != 'd') throw UsageError(p + ": only %d-style conversions (such as %04d) are allowed");
    if (found != std::string::npos) throw UsageError(p + ": more than one frame number conversion");
    found = i;
    len = j - i + 1;
  }
  return {found, len};
}
}  // namespace

bool is_frame_pattern(const std::string& pattern) { return find_conversion(pattern).first != std::string::npos; }

std::string format_frame(const std::string& pattern, long long index) {
  const auto [at, len] = find_conversion(pattern);
  std::string out;
  auto unescape = [](const std::string& s) {
    std::string r;
    for (std::size_t i = 0; i < s.size(); ++i) {
      r += s[i];
      if (s[i] == '%' && i + 1 < s.size() && s[i + 1] == '%') ++i;
    }
    return r;
  };
  if (at == std::string::npos) return unescape(pattern);
  const std::string conv = pattern.substr(at, len);
  char buf[64];
  std::snprintf(buf, sizeof buf, conv.c_str(), index);
  return unescape(pattern.substr(0, at)) + buf + unescape(pattern.substr(at + len));
}

std::vector<int> parse_frame_range(const std::string& spec, int count) {
  int a = 0, b = count - 1;
  if (!spec.empty()) {
    const auto dash = spec.find('-');
    try {
      std::size_t used = 0;
      if (dash == std::string::npos) {
        a = b = std::stoi(spec, &used);
        if (used != spec.size()) throw std::invalid_argument("x");
      } else {
        a = std::stoi(spec.substr(0, dash), &used);
        if (used != dash) throw std::invalid_argument("x");
        const std::string rest = spec.substr(dash + 1);
        b = std::stoi(rest, &used);
        if (used != rest.size()) throw std::invalid_argument("x");
      }
    } catch (const std::exception&) {
      throw UsageError("--frames " + spec + ": expected A-B or A");
    }
    if (a < 0 || b < a || b >= count)
      throw UsageError("--frames " + spec + ": outside the camera path's " + std::to_string(count) + " frames");
  }
  std::vector<int> out;
  for (int i = a; i <= b; ++i) out.push_back(i);
  return out;
}

std::vector<int> apply_shard(const std::vector<int>& frames, const std::string& shard) {
  if (shard.empty()) return frames;
  const auto slash = shard.find('/');
  int i = -1, n = 0;
  try {
    if (slash == std::string::npos) throw std::invalid_argument("x");
    i = std::stoi(shard.substr(0, slash));
    n = std::stoi(shard.substr(slash + 1));
  } catch (const std::exception&) {
    throw UsageError("--shard " + shard + ": expected I/N");
  }
  if (n < 1 || i < 0 || i >= n) throw UsageError("--shard " + shard + ": need 0 <= I < N");
  std::vector<int> out;
  for (std::size_t k = 0; k < frames.size(); ++k)
    if (static_cast<int>(k % static_cast<std::size_t>(n)) == i) out.push_back(frames[k]);
  return out;
}

}  // namespace ve
