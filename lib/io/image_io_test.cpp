#include "io/image_io.h"

#include <OpenImageIO/imageio.h>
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

// Shards of one render must write the same bytes as a single run (cmp), so no header may hold the time of writing:
// OpenEXR's capDate and TIFF's DateTime would otherwise.
TEST(ImageIo, FloatImagesCarryNoDateOfWriting) {
  const auto dir = std::filesystem::temp_directory_path() / ("ve-image-io-date-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::vector<float> depth{1.5f, 2.5f, 3.5f, 4.5f, 5.5f, 6.5f};
  for (const char* name : {"depth.exr", "depth.tif"}) {
    const std::string path = (dir / name).string();
    write_image_f32(path, 3, 2, 1, depth.data());
    auto in = OIIO::ImageInput::open(path);
    ASSERT_TRUE(in) << path;
    EXPECT_EQ(in->spec().get_string_attribute("DateTime"), "") << path;
    in->close();
    const Image back = read_image(path);
    EXPECT_EQ(back.pixels, depth) << path;
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace ve
