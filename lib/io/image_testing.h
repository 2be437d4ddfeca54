// Test support for images: small images made in place, and a temporary folder removed at the end.
#pragma once
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "io/image_io.h"

namespace ve::testing {

inline Image make(int w, int h, int c, std::vector<float> px) {
  Image im;
  im.width = w;
  im.height = h;
  im.channels = c;
  im.pixels = std::move(px);
  return im;
}

inline Image constant(int w, int h, int c, float v) {
  return make(w, h, c, std::vector<float>(static_cast<std::size_t>(w) * h * c, v));
}

class TempDir {
 public:
  TempDir() {
    path_ = std::filesystem::temp_directory_path() /
            ("ve_image_test_" + std::to_string(::getpid()) + "_" + std::to_string(counter_++));
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  std::string file(const std::string& name) const { return (path_ / name).string(); }
  const std::filesystem::path& path() const { return path_; }

 private:
  static inline int counter_ = 0;
  std::filesystem::path path_;
};

// Equal, or both NaN.
inline bool same_value(float a, float b) { return a == b || (std::isnan(a) && std::isnan(b)); }

}  // namespace ve::testing
