// Reading and writing images in each format and sample type through OpenImageIO.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include "core/error.h"
#include "io/atomic_file.h"
#include "io/image_io.h"
#include "io/image_testing.h"

namespace fs = std::filesystem;
using ve::Image;
using ve::testing::constant;
using ve::testing::TempDir;

namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

// image_io

TEST(ImageIo, RoundTripsEachFormat) {
  TempDir tmp;
  const int w = 5, h = 3;
  std::vector<uint8_t> u8(w * h * 3);
  std::vector<uint16_t> u16(w * h * 2);
  std::vector<float> f32(w * h * 1);
  for (std::size_t i = 0; i < u8.size(); ++i) u8[i] = static_cast<uint8_t>(i * 17);
  for (std::size_t i = 0; i < u16.size(); ++i) u16[i] = static_cast<uint16_t>(i * 2111);
  for (std::size_t i = 0; i < f32.size(); ++i) f32[i] = static_cast<float>(i) * 0.37f - 2.0f;
  f32[4] = kInf;

  ve::write_image_u8(tmp.file("a.png"), w, h, 3, u8.data());
  Image a = ve::read_image(tmp.file("a.png"));
  ASSERT_EQ(a.width, w);
  ASSERT_EQ(a.height, h);
  ASSERT_EQ(a.channels, 3);
  EXPECT_FLOAT_EQ(a.at(1, 0, 0), u8[3] / 255.0f);
  EXPECT_FLOAT_EQ(a.at(4, 2, 2), u8[(2 * w + 4) * 3 + 2] / 255.0f);

  ve::write_image_u16(tmp.file("b.tif"), w, h, 2, u16.data());
  Image b = ve::read_image(tmp.file("b.tif"));
  ASSERT_EQ(b.channels, 2);
  EXPECT_FLOAT_EQ(b.at(3, 1, 1), u16[(1 * w + 3) * 2 + 1] / 65535.0f);

  ve::write_image_f32(tmp.file("c.exr"), w, h, 1, f32.data());
  Image c = ve::read_image(tmp.file("c.exr"));
  for (std::size_t i = 0; i < f32.size(); ++i) EXPECT_EQ(c.pixels[i], f32[i]);

  Image d = c;
  for (float& v : d.pixels) v = std::isfinite(v) ? std::clamp(v, 0.0f, 1.0f) : 0.0f;
  ve::write_image(tmp.file("d.png"), d, ve::PixelFormat::UInt16);
  const Image d2 = ve::read_image(tmp.file("d.png"));
  for (std::size_t i = 0; i < d.pixels.size(); ++i) EXPECT_NEAR(d2.pixels[i], d.pixels[i], 0.5 / 65535.0 + 1e-7);
  ve::write_image(tmp.file("e.exr"), a, ve::PixelFormat::Float32);
  EXPECT_EQ(ve::read_image(tmp.file("e.exr")).pixels, a.pixels);

  // Nothing but the outputs: no temporary files left behind.
  int files = 0;
  for (const auto& e : fs::directory_iterator(tmp.path())) {
    ++files;
    EXPECT_NE(e.path().filename().string()[0], '.') << e.path();
  }
  EXPECT_EQ(files, 5);
}

TEST(ImageIo, RowZeroIsTheTop) {
  TempDir tmp;
  const uint8_t px[] = {10, 20, 30, 40, 50, 60};  // 2 x 3, one channel
  ve::write_image_u8(tmp.file("r.png"), 2, 3, 1, px);
  const Image im = ve::read_image(tmp.file("r.png"));
  EXPECT_FLOAT_EQ(im.at(0, 0, 0), 10 / 255.0f);
  EXPECT_FLOAT_EQ(im.at(1, 2, 0), 60 / 255.0f);
}

TEST(ImageIo, ErrorsNameTheFile) {
  TempDir tmp;
  try {
    ve::read_image(tmp.file("missing.png"));
    FAIL() << "no exception";
  } catch (const ve::InputError& e) {
    EXPECT_EQ(e.file(), tmp.file("missing.png"));
  }
  ve::write_file_atomically(tmp.file("junk.png"), "not a png at all");
  EXPECT_THROW(ve::read_image(tmp.file("junk.png")), ve::InputError);

  const uint8_t px[4] = {};
  try {
    ve::write_image_u8(tmp.file("x.unknownext"), 2, 2, 1, px);
    FAIL() << "no exception";
  } catch (const ve::InputError& e) {
    EXPECT_EQ(e.file(), tmp.file("x.unknownext"));
  }
  // A folder where the file should go: the rename fails, the error names the final path, no temp remains.
  fs::create_directories(tmp.path() / "taken.png" / "inside");
  try {
    ve::write_image_u8(tmp.file("taken.png"), 2, 2, 1, px);
    FAIL() << "no exception";
  } catch (const ve::InputError& e) {
    EXPECT_EQ(e.file(), tmp.file("taken.png"));
    EXPECT_EQ(std::string(e.what()).find(".tmp"), std::string::npos) << e.what();
  }
  for (const auto& e : fs::directory_iterator(tmp.path()))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
  Image bad = constant(2, 2, 1, 0.0f);
  bad.pixels.pop_back();
  EXPECT_THROW(ve::write_image(tmp.file("bad.png"), bad, ve::PixelFormat::UInt8), ve::InputError);
}


}  // namespace
