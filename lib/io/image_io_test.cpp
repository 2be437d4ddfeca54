#include "io/image_io.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <random>
#include <string>

#include <unistd.h>

namespace ve {
namespace {

TEST(ImageIo, PngCompressionLevelChangesTheFileNotThePixels) {
  const int w = 64, h = 48;
  std::vector<uint8_t> rgb(static_cast<std::size_t>(3 * w * h));
  std::mt19937 rng(5);
  for (std::size_t i = 0; i < rgb.size(); ++i)  // smooth ramps with a little noise: compressible, not trivially
    rgb[i] = static_cast<uint8_t>((i % 192) + rng() % 8);
  const auto dir = std::filesystem::temp_directory_path() / ("ve-image-io-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string none = (dir / "none.png").string(), best = (dir / "best.png").string(),
                    fast = (dir / "fast.png").string();
  write_image_u8(none, w, h, 3, rgb.data(), 0);
  write_image_u8(fast, w, h, 3, rgb.data(), 1);
  write_image_u8(best, w, h, 3, rgb.data(), 9);
  EXPECT_GT(std::filesystem::file_size(none), std::filesystem::file_size(fast));
  EXPECT_GE(std::filesystem::file_size(fast), std::filesystem::file_size(best));
  for (const std::string& path : {none, fast, best}) {
    const Image img = read_image(path);
    ASSERT_EQ(img.width, w);
    ASSERT_EQ(img.height, h);
    ASSERT_EQ(img.channels, 3);
    for (std::size_t i = 0; i < rgb.size(); ++i)
      ASSERT_EQ(static_cast<int>(img.pixels[i] * 255.0f + 0.5f), rgb[i]) << path << " value " << i;
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace ve
