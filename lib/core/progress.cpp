#include "core/progress.h"

#include <unistd.h>

#include <cstdio>

namespace ve {

bool Progress::enabled() { return ::isatty(STDERR_FILENO) == 1; }

Progress::Progress(std::string label, int64_t total)
    : label_(std::move(label)), total_(total), enabled_(enabled()), last_(std::chrono::steady_clock::now()) {}

Progress::~Progress() {
  if (printed_) std::fprintf(stderr, "\r%s: done%20s\n", label_.c_str(), "");
}

void Progress::update(int64_t done) {
  if (!enabled_) return;
  const auto now = std::chrono::steady_clock::now();
  if (printed_ && now - last_ < std::chrono::milliseconds(200) && done < total_) return;
  last_ = now;
  printed_ = true;
  const double pct = total_ > 0 ? 100.0 * static_cast<double>(done) / static_cast<double>(total_) : 0.0;
  std::fprintf(stderr, "\r%s: %lld / %lld (%.0f%%)", label_.c_str(), static_cast<long long>(done),
               static_cast<long long>(total_), pct);
  std::fflush(stderr);
}

}  // namespace ve
