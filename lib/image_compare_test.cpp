// Tests of image I/O, the colour map, contact sheets and the comparison metrics; also the generator of the
// committed comparison images in testdata/images (run with VE_REGENERATE_TESTDATA=1 to rewrite them).
#include "image_compare.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "atomic_file.h"
#include "colormap.h"
#include "contact_sheet.h"
#include "error.h"
#include "image_io.h"

namespace fs = std::filesystem;
using ve::CompareMode;
using ve::CompareOptions;
using ve::CompareStatus;
using ve::Image;

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

Image make(int w, int h, int c, std::vector<float> px) {
  Image im;
  im.width = w;
  im.height = h;
  im.channels = c;
  im.pixels = std::move(px);
  return im;
}

Image constant(int w, int h, int c, float v) {
  return make(w, h, c, std::vector<float>(static_cast<std::size_t>(w) * h * c, v));
}

class TempDir {
 public:
  TempDir() {
    path_ = fs::temp_directory_path() /
            ("ve_image_compare_test_" + std::to_string(::getpid()) + "_" + std::to_string(counter_++));
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  std::string file(const std::string& name) const { return (path_ / name).string(); }
  const fs::path& path() const { return path_; }

 private:
  static inline int counter_ = 0;
  fs::path path_;
};

// ---------------------------------------------------------------------------------------------------------
// The generator of testdata/images. Only +, -, *, / and sqrt (all correctly rounded) and an integer PRNG, so
// every platform makes the same pixels.

class SplitMix {
 public:
  explicit SplitMix(uint64_t seed) : s_(seed) {}
  uint64_t next() {
    uint64_t z = (s_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }  // [0, 1)
  int range(int lo, int hi) { return lo + static_cast<int>(next() % static_cast<uint64_t>(hi - lo + 1)); }

 private:
  uint64_t s_;
};

double clamp01(double v) { return v < 0 ? 0 : (v > 1 ? 1 : v); }

// A render-like picture: gradients, a lit disc and a checker of darker squares.
double scene(int x, int y, int c, int w, int h) {
  const double u = (x + 0.5) / w, v = (y + 0.5) / h;
  const double d2 = (u - 0.6) * (u - 0.6) + (v - 0.45) * (v - 0.45);
  double val = 0;
  if (c == 0) val = u;
  if (c == 1) val = v * (1 - u) + 0.25 * u;
  if (c == 2) val = d2 < 0.08 ? 0.9 - 4 * d2 : 0.2 + 0.3 * u * v;
  if (((x / 8) + (y / 8)) % 2 == 0) val *= 0.85;
  return clamp01(val);
}

double alpha_at(int x, int y, int w, int h) {
  const double u = (x + 0.5) / w - 0.5, v = (y + 0.5) / h - 0.5;
  return clamp01(1.15 - 2.0 * std::sqrt(u * u + v * v));
}

std::vector<uint8_t> quantize8(const std::vector<double>& v) {
  std::vector<uint8_t> out(v.size());
  for (std::size_t i = 0; i < v.size(); ++i) out[i] = static_cast<uint8_t>(std::lround(clamp01(v[i]) * 255.0));
  return out;
}

std::vector<uint16_t> quantize16(const std::vector<double>& v) {
  std::vector<uint16_t> out(v.size());
  for (std::size_t i = 0; i < v.size(); ++i) out[i] = static_cast<uint16_t>(std::lround(clamp01(v[i]) * 65535.0));
  return out;
}

std::vector<double> scene_image(int w, int h, int c) {
  std::vector<double> v(static_cast<std::size_t>(w) * h * c);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int k = 0; k < c; ++k)
        v[(static_cast<std::size_t>(y) * w + x) * c + k] = k < 3 ? scene(x, y, k, w, h) : alpha_at(x, y, w, h);
  return v;
}

std::vector<uint8_t> add_codes(const std::vector<uint8_t>& px, SplitMix& rng, int amplitude) {
  std::vector<uint8_t> out(px.size());
  for (std::size_t i = 0; i < px.size(); ++i)
    out[i] = static_cast<uint8_t>(std::clamp(px[i] + rng.range(-amplitude, amplitude), 0, 255));
  return out;
}

std::vector<uint16_t> add_codes16(const std::vector<uint16_t>& px, SplitMix& rng, int amplitude) {
  std::vector<uint16_t> out(px.size());
  for (std::size_t i = 0; i < px.size(); ++i)
    out[i] = static_cast<uint16_t>(std::clamp(px[i] + rng.range(-amplitude, amplitude), 0, 65535));
  return out;
}

template <class T>
std::vector<T> shifted_right(const std::vector<T>& px, int w, int h, int c) {
  std::vector<T> out(px.size());
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int k = 0; k < c; ++k)
        out[(static_cast<std::size_t>(y) * w + x) * c + k] =
            px[(static_cast<std::size_t>(y) * w + std::max(0, x - 1)) * c + k];
  return out;
}

void generate_test_images(const fs::path& dir) {
  fs::create_directories(dir);
  auto f = [&](const std::string& name) { return (dir / name).string(); };

  {  // 8-bit RGB: identical, one pixel off, noisy, shifted, and a smaller one for the size check.
    const int w = 96, h = 64;
    const auto ref = quantize8(scene_image(w, h, 3));
    ve::write_image_u8(f("rgb8_ref.png"), w, h, 3, ref.data());
    ve::write_image_u8(f("rgb8_same.png"), w, h, 3, ref.data());
    auto one = ref;
    one[(static_cast<std::size_t>(21) * w + 37) * 3 + 1] = static_cast<uint8_t>(one[(21 * w + 37) * 3 + 1] + 40);
    ve::write_image_u8(f("rgb8_onepixel.png"), w, h, 3, one.data());
    SplitMix rng(1);
    const auto noisy = add_codes(ref, rng, 3);
    ve::write_image_u8(f("rgb8_noisy.png"), w, h, 3, noisy.data());
    const auto shifted = shifted_right(ref, w, h, 3);
    ve::write_image_u8(f("rgb8_shifted.png"), w, h, 3, shifted.data());
    const auto small = quantize8(scene_image(64, 48, 3));
    ve::write_image_u8(f("rgb8_small.png"), 64, 48, 3, small.data());
  }
  {  // 8-bit RGBA: alpha is a compared channel; OpenImageIO associates PNG colour with alpha on reading.
    const int w = 80, h = 72;
    const auto ref = quantize8(scene_image(w, h, 4));
    ve::write_image_u8(f("rgba8_ref.png"), w, h, 4, ref.data());
    SplitMix rng(2);
    const auto noisy = add_codes(ref, rng, 2);
    ve::write_image_u8(f("rgba8_noisy.png"), w, h, 4, noisy.data());
  }
  {  // 16-bit grey PNG and 16-bit RGB TIFF.
    const int w = 64, h = 96;
    const auto grey = quantize16(scene_image(w, h, 1));
    ve::write_image_u16(f("grey16_ref.png"), w, h, 1, grey.data());
    SplitMix rng(3);
    const auto grey_noisy = add_codes16(grey, rng, 40);
    ve::write_image_u16(f("grey16_noisy.png"), w, h, 1, grey_noisy.data());
    const int tw = 72, th = 56;
    const auto rgb = quantize16(scene_image(tw, th, 3));
    ve::write_image_u16(f("rgb16_ref.tif"), tw, th, 3, rgb.data());
    const auto rgb_noisy = add_codes16(rgb, rng, 120);
    ve::write_image_u16(f("rgb16_noisy.tif"), tw, th, 3, rgb_noisy.data());
  }
  {  // Float EXR with values above 1 and below 0 (idiff's PSNR then uses the largest |value|).
    const int w = 64, h = 48;
    auto base = scene_image(w, h, 3);
    std::vector<float> ref(base.size()), noisy(base.size());
    SplitMix rng(4);
    for (std::size_t i = 0; i < base.size(); ++i) {
      ref[i] = static_cast<float>(base[i] * 4.5 - 0.5);
      noisy[i] = static_cast<float>(ref[i] * (1.0 + 0.02 * (rng.uniform() - 0.5)));
    }
    ve::write_image_f32(f("hdr_ref.exr"), w, h, 3, ref.data());
    ve::write_image_f32(f("hdr_noisy.exr"), w, h, 3, noisy.data());
    const int aw = 40, ah = 36;
    auto rgba = scene_image(aw, ah, 4);
    std::vector<float> a(rgba.begin(), rgba.end());
    const auto b = shifted_right(a, aw, ah, 4);
    ve::write_image_f32(f("hdr_rgba_ref.exr"), aw, ah, 4, a.data());
    ve::write_image_f32(f("hdr_rgba_shifted.exr"), aw, ah, 4, b.data());
  }
  {  // NaN and Inf: matching ones, and mismatches that exercise idiff's order-dependent rule.
    const int w = 32, h = 24;
    std::vector<float> a(static_cast<std::size_t>(w) * h), b(a.size());
    SplitMix rng(5);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const std::size_t i = static_cast<std::size_t>(y) * w + x;
        a[i] = static_cast<float>(scene(x, y, 0, w, h));
        b[i] = static_cast<float>(a[i] + 0.001 * rng.uniform());
      }
    auto at = [&](int x, int y) { return static_cast<std::size_t>(y) * w + x; };
    a[at(3, 2)] = b[at(3, 2)] = kNaN;
    a[at(20, 7)] = b[at(20, 7)] = kInf;
    a[at(10, 5)] = kNaN;    // NaN against a number: the first mismatch
    a[at(5, 15)] = kInf;    // Inf against a number: a later one
    b[at(25, 20)] = -kInf;  // and the other way round
    a[at(1, 22)] = kNaN;    // NaN against Inf
    b[at(1, 22)] = kInf;
    ve::write_image_f32(f("nonfinite_a.exr"), w, h, 1, a.data());
    ve::write_image_f32(f("nonfinite_b.exr"), w, h, 1, b.data());
  }
  {  // Depth in millimetres, inf where the ray hit nothing.
    const int w = 64, h = 48;
    std::vector<float> ref(static_cast<std::size_t>(w) * h), near(ref.size()), holes(ref.size());
    SplitMix rng(6);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const double u = (x + 0.5) / w - 0.5, v = (y + 0.5) / h - 0.5;
        const std::size_t i = static_cast<std::size_t>(y) * w + x;
        ref[i] = u * u + v * v > 0.2 ? kInf : static_cast<float>(40.0 + 120.0 * (u * u + 0.5 * v + 0.3));
        near[i] = std::isfinite(ref[i]) ? static_cast<float>(ref[i] + 0.08 * (rng.uniform() - 0.5)) : kInf;
      }
    holes = near;
    for (int k = 0; k < 5; ++k) holes[static_cast<std::size_t>(24 + k) * w + 30] = kInf;  // lost hits
    for (int k = 0; k < 3; ++k) holes[static_cast<std::size_t>(k) * w + k] = 150.0f;      // new hits
    ve::write_image_f32(f("depth_ref.exr"), w, h, 1, ref.data());
    ve::write_image_f32(f("depth_near.exr"), w, h, 1, near.data());
    ve::write_image_f32(f("depth_holes.exr"), w, h, 1, holes.data());
  }
  {  // Object ids.
    const int w = 48, h = 40;
    std::vector<uint8_t> ids(static_cast<std::size_t>(w) * h);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        ids[static_cast<std::size_t>(y) * w + x] = static_cast<uint8_t>((x / 12) + 4 * (y / 20));
    ve::write_image_u8(f("ids_ref.png"), w, h, 1, ids.data());
    auto changed = ids;
    changed[5 * w + 11] = 1;
    changed[6 * w + 11] = 1;
    changed[30 * w + 40] = 9;
    ve::write_image_u8(f("ids_changed.png"), w, h, 1, changed.data());
  }
  {  // Two four-frame sequences: frame 2 one pixel off, frame 3 shifted, frame 4 slightly noisy.
    const int w = 48, h = 32;
    fs::create_directories(dir / "seq_a");
    fs::create_directories(dir / "seq_b");
    SplitMix rng(7);
    for (int frame = 1; frame <= 4; ++frame) {
      std::vector<double> v(static_cast<std::size_t>(w) * h * 3);
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
          for (int k = 0; k < 3; ++k)
            v[(static_cast<std::size_t>(y) * w + x) * 3 + k] = scene((x + 3 * frame) % w, y, k, w, h);
      const auto a = quantize8(v);
      auto b = a;
      if (frame == 2) b[(10 * w + 20) * 3] = static_cast<uint8_t>(b[(10 * w + 20) * 3] ^ 0x20);
      if (frame == 3) b = shifted_right(a, w, h, 3);
      if (frame == 4) b = add_codes(a, rng, 1);
      char name[32];
      std::snprintf(name, sizeof name, "frame_%04d.png", frame);
      ve::write_image_u8((dir / "seq_a" / name).string(), w, h, 3, a.data());
      ve::write_image_u8((dir / "seq_b" / name).string(), w, h, 3, b.data());
    }
  }
}

std::vector<std::string> image_files(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file() && e.path().extension() != ".md") names.push_back(fs::relative(e.path(), dir).string());
  std::sort(names.begin(), names.end());
  return names;
}

bool same_value(float a, float b) { return a == b || (std::isnan(a) && std::isnan(b)); }

}  // namespace

TEST(TestImages, CommittedImagesAreTheGeneratorsOutput) {
  const fs::path committed = fs::path(VE_TESTDATA_DIR) / "images";
  if (const char* regen = std::getenv("VE_REGENERATE_TESTDATA"); regen && std::string(regen) == "1") {
    generate_test_images(committed);
    GTEST_SKIP() << "rewrote " << committed;
  }
  TempDir tmp;
  generate_test_images(tmp.path());
  const auto made = image_files(tmp.path());
  ASSERT_EQ(made, image_files(committed)) << "run with VE_REGENERATE_TESTDATA=1 to rewrite " << committed;
  for (const auto& name : made) {
    const Image a = ve::read_image((tmp.path() / name).string());
    const Image b = ve::read_image((committed / name).string());
    ASSERT_EQ(a.width, b.width) << name;
    ASSERT_EQ(a.height, b.height) << name;
    ASSERT_EQ(a.channels, b.channels) << name;
    for (std::size_t i = 0; i < a.pixels.size(); ++i)
      ASSERT_TRUE(same_value(a.pixels[i], b.pixels[i])) << name << " value " << i;
  }
}

// ---------------------------------------------------------------------------------------------------------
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

// ---------------------------------------------------------------------------------------------------------
// colormap

TEST(Colormap, EndsClampsAndNaN) {
  EXPECT_EQ(ve::heat_color(0.0), (std::array<uint8_t, 3>{0, 0, 4}));
  EXPECT_EQ(ve::heat_color(1.0), (std::array<uint8_t, 3>{252, 255, 164}));
  EXPECT_EQ(ve::heat_color(-3.0), ve::heat_color(0.0));
  EXPECT_EQ(ve::heat_color(7.0), ve::heat_color(1.0));
  EXPECT_EQ(ve::heat_color(std::nan("")), ve::heat_color(1.0));
}

// CIE L*: rounding to 8 bits may dip it by a fraction of a unit (far below a visible step), never more.
TEST(Colormap, LightnessRisesMonotonically) {
  auto lightness = [](const std::array<uint8_t, 3>& rgb) {
    auto linear = [](double c) {
      c /= 255.0;
      return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4);
    };
    const double y = 0.2126 * linear(rgb[0]) + 0.7152 * linear(rgb[1]) + 0.0722 * linear(rgb[2]);
    return y > 216.0 / 24389.0 ? 116.0 * std::cbrt(y) - 16.0 : y * 24389.0 / 27.0;
  };
  double last = -1;
  for (int i = 0; i <= 1000; ++i) {
    const double l = lightness(ve::heat_color(i / 1000.0));
    EXPECT_GE(l, last - 0.2) << "t = " << i / 1000.0;
    last = std::max(last, l);
  }
  for (int i = 0; i < 8; ++i)
    EXPECT_GT(lightness(ve::heat_color((i + 1) / 8.0)), lightness(ve::heat_color(i / 8.0)) + 5.0) << i;
  EXPECT_GT(lightness(ve::heat_color(1.0)) - lightness(ve::heat_color(0.0)), 90.0);
}

// ---------------------------------------------------------------------------------------------------------
// contact sheet

TEST(ContactSheet, LayoutScalingAndGutters) {
  const Image red = [] {
    Image im = constant(40, 20, 3, 0.0f);
    for (int y = 0; y < 20; ++y)
      for (int x = 0; x < 40; ++x) im.at(x, y, 0) = 1.0f;
    return im;
  }();
  const Image grey = constant(10, 10, 1, 0.25f);  // square: 20 x 20 once scaled
  const Image sheet = ve::make_contact_sheet({red, grey, red}, 2, 20);
  EXPECT_EQ(sheet.channels, 3);
  EXPECT_EQ(sheet.width, 2 * 20 + 3 * 4);
  EXPECT_EQ(sheet.height, 2 * 20 + 3 * 4);  // cells as tall as the tallest tile
  EXPECT_FLOAT_EQ(sheet.at(0, 0, 0), 0.5f);
  EXPECT_FLOAT_EQ(sheet.at(4, 4, 0), 1.0f);
  EXPECT_FLOAT_EQ(sheet.at(4, 4, 1), 0.0f);
  EXPECT_FLOAT_EQ(sheet.at(4 + 19, 4 + 9, 0), 1.0f);
  EXPECT_FLOAT_EQ(sheet.at(4 + 5, 4 + 12, 0), 0.5f);  // below the short red tile: gutter grey
  EXPECT_FLOAT_EQ(sheet.at(28 + 10, 4 + 10, 1), 0.25f);
  EXPECT_NEAR(sheet.at(4 + 3, 28 + 3, 0), 1.0f, 1e-6);
}

TEST(ContactSheet, CaptionsAreDrawnBelowTheirTile) {
  const Image white = constant(64, 32, 3, 1.0f);
  const Image plain = ve::make_contact_sheet({white}, 1, 64);
  const Image sheet = ve::make_contact_sheet({white}, 1, 64, {"A1 ok"});
  EXPECT_GT(sheet.height, plain.height);
  int ink = 0;
  for (int y = 4 + 32; y < sheet.height; ++y)
    for (int x = 0; x < sheet.width; ++x) ink += sheet.at(x, y, 0) < 0.1f;
  EXPECT_GT(ink, 10);
  for (int y = 4; y < 4 + 32; ++y)
    for (int x = 4; x < 4 + 64; ++x) ASSERT_FLOAT_EQ(sheet.at(x, y, 0), 1.0f);
}

TEST(ContactSheet, RejectsBadArguments) {
  EXPECT_THROW(ve::make_contact_sheet({}, 1, 10), std::invalid_argument);
  EXPECT_THROW(ve::make_contact_sheet({constant(2, 2, 1, 0)}, 0, 10), std::invalid_argument);
  EXPECT_THROW(ve::make_contact_sheet({constant(2, 2, 1, 0)}, 1, 0), std::invalid_argument);
}

// ---------------------------------------------------------------------------------------------------------
// metrics

TEST(Compare, HandComputedMetrics) {
  const Image a = make(2, 1, 1, {0.0f, 0.5f});
  const Image b = make(2, 1, 1, {0.25f, 0.5f});
  const auto m = ve::compare_images(a, b, {});
  EXPECT_DOUBLE_EQ(m.mean_error, 0.125);
  EXPECT_DOUBLE_EQ(m.rms_error, std::sqrt(0.0625 / 2));
  EXPECT_NEAR(m.psnr, 20 * std::log10(1 / std::sqrt(0.0625 / 2)), 1e-12);
  EXPECT_DOUBLE_EQ(m.max_error, 0.25);
  EXPECT_EQ(m.max_error_x, 0);
  EXPECT_EQ(m.fail_pixels, 1);
  EXPECT_EQ(m.warn_pixels, 1);
  EXPECT_DOUBLE_EQ(m.fail_percent, 50.0);
  EXPECT_EQ(m.status, CompareStatus::Failure);
}

TEST(Compare, IdenticalImages) {
  const Image a = make(3, 2, 2, {0, 0.1f, 0.2f, 0.3f, 0.4f, 0.5f, 0.6f, 0.7f, 0.8f, 0.9f, 1, 0.5f});
  const auto m = ve::compare_images(a, a, {});
  EXPECT_EQ(m.status, CompareStatus::Ok);
  EXPECT_EQ(m.mean_error, 0);
  EXPECT_TRUE(std::isinf(m.psnr));
  EXPECT_DOUBLE_EQ(m.ssim, 1.0);
}

TEST(Compare, PeakForPsnrIsTheLargestMagnitude) {
  const Image a = make(2, 1, 1, {-3.0f, 1.0f});
  const Image b = make(2, 1, 1, {-2.0f, 1.0f});
  const auto m = ve::compare_images(a, b, {});
  EXPECT_NEAR(m.psnr, 20 * std::log10(3.0 / std::sqrt(0.5)), 1e-9);
}

TEST(Compare, MaxErrorKeepsTheFirstInScanOrder) {
  Image a = constant(5, 4, 3, 0.5f), b = a;
  b.at(1, 2, 0) = 0.7f;  // later row
  b.at(3, 0, 2) = 0.7f;  // first row: wins the tie
  const auto m = ve::compare_images(a, b, {});
  EXPECT_EQ(m.max_error_x, 3);
  EXPECT_EQ(m.max_error_y, 0);
  EXPECT_EQ(m.max_error_channel, 2);
  EXPECT_EQ(m.fail_pixels, 2);
}

// The cases checked against idiff 2.4.7 by hand: 8 x 8 RGB, 0.5 against 0.501 in red.
TEST(Compare, VerdictsInIdiffsOrder) {
  Image a = constant(8, 8, 3, 0.5f), b = a;
  for (int y = 0; y < 8; ++y)
    for (int x = 0; x < 8; ++x) b.at(x, y, 0) = 0.501f;
  struct Case {
    float fail, warn, failpercent, warnpercent, hardfail, hardwarn;
    int allow;
    CompareStatus expect;
  };
  const float inf = kInf;
  const Case cases[] = {
      {0.01f, 0.0001f, 0, 0, inf, inf, 0, CompareStatus::Ok},  // warnings alone do not count
      {0.0001f, 0.01f, 0, 0, inf, inf, 0, CompareStatus::Failure},
      {0.0001f, 1e-6f, 0, 0, inf, inf, 64, CompareStatus::Ok},
      {0.0001f, 1e-6f, 0, 0, inf, inf, 63, CompareStatus::Failure},
      {0.0001f, 1e-6f, 100, 0, inf, inf, 0, CompareStatus::Warning},
      {0.0001f, 1e-6f, 99, 0, inf, inf, 0, CompareStatus::Failure},
      {0.0001f, 1e-6f, 100, 0, 0.0005f, inf, 0, CompareStatus::Failure},
      {0.0001f, 1e-6f, 0, 0, 0.0005f, inf, 64, CompareStatus::Ok},
      {0.01f, 1e-6f, 0, 0, 0.0005f, inf, 0, CompareStatus::Ok},
      {0.0001f, 1e-6f, 100, 100, inf, inf, 0, CompareStatus::Ok},
      {0.0001f, 1e-6f, 100, 100, inf, 0.0005f, 0, CompareStatus::Warning},
  };
  for (const Case& c : cases) {
    CompareOptions o;
    o.fail = c.fail;
    o.warn = c.warn;
    o.fail_percent = c.failpercent;
    o.warn_percent = c.warnpercent;
    o.hard_fail = c.hardfail;
    o.hard_warn = c.hardwarn;
    o.allow_failures = c.allow;
    EXPECT_EQ(ve::compare_images(a, b, o).status, c.expect)
        << "fail " << c.fail << " warn " << c.warn << " failpercent " << c.failpercent << " allow " << c.allow;
  }
}

TEST(Compare, ThresholdsAreFloatsAsInIdiff) {
  // 1/255 against a threshold typed as 0.00392156884: below 1/255 as a double, equal to it as a float, so
  // idiff (and vecompare) see no failure.
  const Image a = make(1, 1, 1, {0.0f}), b = make(1, 1, 1, {1.0f / 255.0f});
  ASSERT_LT(0.00392156884, static_cast<double>(1.0f / 255.0f));
  CompareOptions o;
  o.fail = static_cast<float>(0.00392156884);
  EXPECT_EQ(ve::compare_images(a, b, o).fail_pixels, 0);
}

TEST(Compare, RelativeThresholds) {
  const Image a = make(2, 1, 1, {1.0f, 0.01f}), b = make(2, 1, 1, {1.05f, 0.02f});
  CompareOptions o;
  o.fail = 0.001f;
  o.fail_relative = 0.1f;  // pixel 0 differs by ~5% (passes), pixel 1 by ~67% (fails)
  const auto m = ve::compare_images(a, b, o);
  EXPECT_EQ(m.fail_pixels, 1);
}

TEST(Compare, NonFiniteValuesFollowIdiff) {
  // NaN matches NaN and Inf matches Inf (whatever the sign, as idiff).
  const Image a = make(3, 1, 1, {kNaN, kInf, 0.5f}), b = make(3, 1, 1, {kNaN, -kInf, 0.5f});
  auto m = ve::compare_images(a, b, {});
  EXPECT_EQ(m.status, CompareStatus::Ok);
  EXPECT_EQ(m.mean_error, 0);
  // The first mismatch only makes max_error infinite; it is not counted as a failing pixel.
  const Image c = make(2, 1, 1, {kNaN, 0.5f}), d = make(2, 1, 1, {0.2f, 0.5f});
  m = ve::compare_images(c, d, {});
  EXPECT_TRUE(std::isinf(m.max_error));
  EXPECT_EQ(m.max_error_x, 0);
  EXPECT_EQ(m.fail_pixels, 0);
  EXPECT_EQ(m.status, CompareStatus::Ok);
  EXPECT_EQ(m.nonfinite_mismatch_pixels, 1);
  // A second one goes through the arithmetic and poisons the sums.
  const Image e = make(3, 1, 1, {kNaN, 0.5f, kInf}), f = make(3, 1, 1, {0.2f, 0.5f, 0.1f});
  m = ve::compare_images(e, f, {});
  EXPECT_EQ(m.fail_pixels, 1);
  EXPECT_TRUE(std::isinf(m.mean_error));
  EXPECT_EQ(m.status, CompareStatus::Failure);
}

TEST(Compare, DepthMode) {
  const Image a = make(4, 1, 1, {10.0f, kInf, 20.0f, kInf});
  const Image b = make(4, 1, 1, {10.05f, kInf, 21.0f, 30.0f});
  CompareOptions o;
  o.mode = CompareMode::Depth;
  o.depth_tolerance = 0.1f;
  auto m = ve::compare_images(a, b, o);
  EXPECT_EQ(m.fail_pixels, 2);  // 20 vs 21, and a miss against a hit
  EXPECT_EQ(m.nonfinite_mismatch_pixels, 1);
  EXPECT_TRUE(std::isinf(m.max_error));
  EXPECT_EQ(m.max_error_x, 3);
  EXPECT_NEAR(m.mean_error, (0.05 + 1.0) / 4, 1e-6);  // the mismatch adds nothing to the sums
  EXPECT_EQ(m.status, CompareStatus::Failure);
  EXPECT_TRUE(std::isnan(m.ssim));
  o.depth_tolerance = 2.0f;
  o.allow_failures = 1;
  m = ve::compare_images(a, b, o);
  EXPECT_EQ(m.fail_pixels, 1);
  EXPECT_EQ(m.status, CompareStatus::Ok);
  // NaN and inf both mean "no hit".
  const Image c = make(2, 1, 1, {kNaN, 5.0f}), d = make(2, 1, 1, {kInf, 5.0f});
  o.allow_failures = 0;
  EXPECT_EQ(ve::compare_images(c, d, o).status, CompareStatus::Ok);
}

TEST(Compare, ExactMode) {
  const Image a = make(3, 1, 1, {1 / 255.0f, 2 / 255.0f, kInf}), b = make(3, 1, 1, {1 / 255.0f, 3 / 255.0f, kInf});
  CompareOptions o;
  o.mode = CompareMode::Exact;
  o.fail = 0.5f;
  o.allow_failures = 10;  // ignored: any difference fails
  o.fail_percent = 90;
  auto m = ve::compare_images(a, b, o);
  EXPECT_EQ(m.fail_pixels, 1);
  EXPECT_EQ(m.status, CompareStatus::Failure);
  EXPECT_EQ(ve::compare_images(a, a, o).status, CompareStatus::Ok);
  const Image c = make(1, 1, 1, {kInf}), d = make(1, 1, 1, {-kInf});
  EXPECT_EQ(ve::compare_images(c, d, o).status, CompareStatus::Failure);
}

TEST(Compare, SizeAndChannelMismatch) {
  EXPECT_EQ(ve::compare_images(constant(4, 4, 3, 0), constant(4, 3, 3, 0), {}).status, CompareStatus::SizeMismatch);
  EXPECT_EQ(ve::compare_images(constant(4, 4, 3, 0), constant(4, 4, 4, 0), {}).status, CompareStatus::SizeMismatch);
}

TEST(Compare, DifferenceOutputs) {
  Image a = constant(3, 2, 2, 0.5f), b = a;
  b.at(2, 1, 1) = 0.25f;
  b.at(0, 0, 0) = 0.6f;
  CompareOptions o;
  o.want_magnitude = o.want_signed = true;
  const auto m = ve::compare_images(a, b, o);
  ASSERT_EQ(m.difference_magnitude.size(), 6u);
  ASSERT_EQ(m.signed_difference.size(), 12u);
  EXPECT_FLOAT_EQ(m.difference_magnitude[5], 0.25f);
  EXPECT_NEAR(m.difference_magnitude[0], 0.1f, 1e-6);
  EXPECT_FLOAT_EQ(m.signed_difference[5 * 2 + 1], 0.25f);
  EXPECT_NEAR(m.signed_difference[0], -0.1f, 1e-6);
  const Image pic = ve::difference_picture(m, 0);
  ASSERT_EQ(pic.channels, 3);
  const auto top = ve::heat_color(1.0), bottom = ve::heat_color(0.0);
  EXPECT_FLOAT_EQ(pic.at(2, 1, 0), top[0] / 255.0f);  // the largest difference spans the ramp
  EXPECT_FLOAT_EQ(pic.at(1, 0, 2), bottom[2] / 255.0f);
}

// ---------------------------------------------------------------------------------------------------------
// SSIM

namespace {

double brute_force_ssim(const std::vector<float>& a, const std::vector<float>& b, int w, int h, int s) {
  const double c1 = 0.01 * 0.01, c2 = 0.03 * 0.03, n = s * s;
  double total = 0;
  int count = 0;
  for (int y0 = 0; y0 + s <= h; ++y0)
    for (int x0 = 0; x0 + s <= w; ++x0) {
      double ma = 0, mb = 0;
      for (int y = y0; y < y0 + s; ++y)
        for (int x = x0; x < x0 + s; ++x) {
          ma += a[y * w + x];
          mb += b[y * w + x];
        }
      ma /= n;
      mb /= n;
      double va = 0, vb = 0, cov = 0;
      for (int y = y0; y < y0 + s; ++y)
        for (int x = x0; x < x0 + s; ++x) {
          va += (a[y * w + x] - ma) * (a[y * w + x] - ma);
          vb += (b[y * w + x] - mb) * (b[y * w + x] - mb);
          cov += (a[y * w + x] - ma) * (b[y * w + x] - mb);
        }
      const double norm = n > 1 ? n - 1 : 1;
      va /= norm;
      vb /= norm;
      cov /= norm;
      total += ((2 * ma * mb + c1) * (2 * cov + c2)) / ((ma * ma + mb * mb + c1) * (va + vb + c2));
      ++count;
    }
  return total / count;
}

}  // namespace

TEST(Ssim, SlidingSumsEqualTheDirectDefinition) {
  std::mt19937 rng(42);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (auto [w, h] : {std::pair{23, 17}, std::pair{7, 7}, std::pair{40, 9}, std::pair{5, 12}}) {
    std::vector<float> a(static_cast<std::size_t>(w) * h), b(a.size());
    for (std::size_t i = 0; i < a.size(); ++i) {
      a[i] = u(rng);
      b[i] = 0.7f * a[i] + 0.3f * u(rng);
    }
    const int s = std::min({7, w, h});
    EXPECT_NEAR(ve::ssim_luminance(a, b, w, h), brute_force_ssim(a, b, w, h, s), 1e-10) << w << " x " << h;
  }
}

TEST(Ssim, UsesLuminanceAndIgnoresAlpha) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const int w = 20, h = 16;
  Image a = constant(w, h, 4, 0), b = a;
  std::vector<float> ya(static_cast<std::size_t>(w) * h), yb(ya.size());
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      for (int c = 0; c < 3; ++c) {
        a.at(x, y, c) = u(rng);
        b.at(x, y, c) = u(rng);
      }
      a.at(x, y, 3) = u(rng);  // alpha: never part of SSIM
      b.at(x, y, 3) = u(rng);
      ya[y * w + x] = 0.2126f * a.at(x, y, 0) + 0.7152f * a.at(x, y, 1) + 0.0722f * a.at(x, y, 2);
      yb[y * w + x] = 0.2126f * b.at(x, y, 0) + 0.7152f * b.at(x, y, 1) + 0.0722f * b.at(x, y, 2);
    }
  EXPECT_NEAR(ve::compare_images(a, b, {}).ssim, ve::ssim_luminance(ya, yb, w, h), 1e-12);
}

TEST(Ssim, BetterMatchesScoreHigher) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  const Image ref = [&] {
    Image im = constant(64, 48, 1, 0);
    for (int y = 0; y < 48; ++y)
      for (int x = 0; x < 64; ++x) im.at(x, y, 0) = 0.5f + 0.4f * ((x / 8 + y / 8) % 2 ? 1.0f : -1.0f);
    return im;
  }();
  Image slight = ref, heavy = ref;
  for (std::size_t i = 0; i < ref.pixels.size(); ++i) {
    const float n = u(rng);
    slight.pixels[i] += 0.02f * n;
    heavy.pixels[i] += 0.3f * n;
  }
  const double s1 = ve::compare_images(ref, slight, {}).ssim, s2 = ve::compare_images(ref, heavy, {}).ssim;
  EXPECT_GT(s1, 0.9);
  EXPECT_LT(s2, s1);
  EXPECT_GT(s2, 0.0);
}

// ---------------------------------------------------------------------------------------------------------
// The two-thread split must give exactly what one straightforward pass gives.

TEST(Compare, LargeImagesAgreeWithASinglePass) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const int w = 613, h = 487, nc = 3;
  Image a = constant(w, h, nc, 0), b = a;
  for (std::size_t i = 0; i < a.pixels.size(); ++i) {
    a.pixels[i] = u(rng);
    b.pixels[i] = a.pixels[i] + (u(rng) < 0.1f ? 0.05f * (u(rng) - 0.5f) : 0.0f);
  }
  b.at(100, 300, 1) = a.at(100, 300, 1) + 0.2f;  // the max, in the lower half
  b.at(500, 400, 2) = a.at(500, 400, 2) - 0.2f;  // same size later: must not win
  CompareOptions o;
  o.fail = 0.01f;
  o.warn = 0.001f;
  const auto m = ve::compare_images(a, b, o);

  double se = 0, se2 = 0, maxe = 0;
  int mx = 0, my = 0, mc = 0;
  int64_t nfail = 0, nwarn = 0;
  std::vector<float> ya(static_cast<std::size_t>(w) * h), yb(ya.size());
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      bool f = false, wn = false;
      for (int c = 0; c < nc; ++c) {
        const double e = std::abs(a.at(x, y, c) - b.at(x, y, c));
        se += e;
        se2 += e * e;
        if (e > maxe) {
          maxe = e;
          mx = x;
          my = y;
          mc = c;
        }
        f |= e > o.fail;
        wn |= e > o.warn;
      }
      nfail += f;
      nwarn += wn;
      ya[y * w + x] = 0.2126f * a.at(x, y, 0) + 0.7152f * a.at(x, y, 1) + 0.0722f * a.at(x, y, 2);
      yb[y * w + x] = 0.2126f * b.at(x, y, 0) + 0.7152f * b.at(x, y, 1) + 0.0722f * b.at(x, y, 2);
    }
  const double n = static_cast<double>(w) * h * nc;
  EXPECT_NEAR(m.mean_error, se / n, 1e-12 * se / n);
  EXPECT_NEAR(m.rms_error, std::sqrt(se2 / n), 1e-12);
  EXPECT_EQ(m.max_error, maxe);
  EXPECT_EQ(m.max_error_x, mx);
  EXPECT_EQ(m.max_error_y, my);
  EXPECT_EQ(m.max_error_channel, mc);
  EXPECT_EQ(m.fail_pixels, nfail);
  EXPECT_EQ(m.warn_pixels, nwarn);
  EXPECT_NEAR(m.ssim, ve::ssim_luminance(ya, yb, w, h), 1e-9);
}

// idiff's rule for a non-finite mismatch depends on what came before it in scan order, across the split too.
TEST(Compare, NonFiniteMismatchesInBothHalvesOfALargeImage) {
  const int w = 700, h = 400;
  Image a = constant(w, h, 1, 0.5f), b = a;
  a.at(10, 20, 0) = kNaN;   // upper half: the first mismatch, only makes max_error infinite
  a.at(10, 300, 0) = kNaN;  // lower half: the second goes through the arithmetic and poisons the sums
  const auto m = ve::compare_images(a, b, {});
  EXPECT_TRUE(std::isnan(m.mean_error));
  // max_error became NaN there, and the next value replaced it (nothing compares <= NaN), as in idiff.
  EXPECT_EQ(m.max_error_x, 11);
  EXPECT_EQ(m.max_error_y, 300);
  // Its relative error, NaN / NaN, is taken as 0 by idiff, so even this pixel does not count as failing.
  EXPECT_EQ(m.fail_pixels, 0);
  EXPECT_EQ(m.nonfinite_mismatch_pixels, 2);
}

// ---------------------------------------------------------------------------------------------------------
// StoredImage: the samples as stored, seen as exactly the floats read_image gives.

TEST(StoredImage, ValuesEqualReadImage) {
  const fs::path dir = fs::path(VE_TESTDATA_DIR) / "images";
  for (const char* name : {"rgb8_noisy.png", "rgba8_noisy.png", "grey16_noisy.png", "rgb16_noisy.tif", "hdr_noisy.exr",
                           "nonfinite_a.exr"}) {
    const std::string path = (dir / name).string();
    const Image im = ve::read_image(path);
    const ve::StoredImage st = ve::StoredImage::read(path);
    ASSERT_EQ(st.width(), im.width) << name;
    ASSERT_EQ(st.height(), im.height) << name;
    ASSERT_EQ(st.channels(), im.channels) << name;
    const Image back = st.to_image();
    for (std::size_t i = 0; i < im.pixels.size(); ++i) ASSERT_TRUE(same_value(back.pixels[i], im.pixels[i])) << name;
    EXPECT_TRUE(same_value(st.value(3, 2, 0), im.at(3, 2, 0)));
  }
  EXPECT_EQ(ve::StoredImage::read((dir / "rgb8_ref.png").string()).type(), ve::StoredImage::Type::UInt8);
  EXPECT_EQ(ve::StoredImage::read((dir / "rgb16_ref.tif").string()).type(), ve::StoredImage::Type::UInt16);
  EXPECT_EQ(ve::StoredImage::read((dir / "rgba8_ref.png").string()).channel_name(3), "A");
  EXPECT_THROW(ve::StoredImage::read((dir / "no_such_file.png").string()), ve::InputError);
}

TEST(Compare, JsonReport) {
  const Image a = make(2, 1, 1, {0.0f, 0.5f}), b = make(2, 1, 1, {0.25f, 0.5f});
  const auto m = ve::compare_images(a, b, {});
  const nlohmann::json j = ve::metrics_to_json(m, "Y");
  for (const char* key : {"mean_error", "rms_error", "psnr", "max_error", "max_error_pixel", "max_error_channel",
                          "warn_pixels", "warn_percent", "fail_pixels", "fail_percent", "ssim", "result"})
    EXPECT_TRUE(j.contains(key)) << key;
  EXPECT_EQ(j["result"], "failure");
  EXPECT_EQ(j["max_error_pixel"], nlohmann::json::array({0, 0}));
  EXPECT_EQ(j["max_error_channel_name"], "Y");
  EXPECT_TRUE(ve::metrics_to_json(ve::compare_images(a, a, {}))["psnr"].is_null());
}

// ---------------------------------------------------------------------------------------------------------
// Frame matching

TEST(Frames, FoldersMatchByName) {
  TempDir tmp;
  fs::create_directories(tmp.path() / "a");
  fs::create_directories(tmp.path() / "b");
  for (const char* n : {"a/f1.png", "a/f2.png", "b/f2.png", "b/f3.exr", "a/.hidden.png", "a/notes.txt"})
    ve::write_file_atomically(tmp.file(n), "x");
  const auto frames = ve::match_frames(tmp.file("a"), tmp.file("b"));
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_EQ(frames[0].name, "f1.png");
  EXPECT_TRUE(frames[0].b.empty());
  EXPECT_EQ(frames[1].name, "f2.png");
  EXPECT_EQ(frames[1].a, tmp.file("a/f2.png"));
  EXPECT_EQ(frames[1].b, tmp.file("b/f2.png"));
  EXPECT_EQ(frames[2].name, "f3.exr");
  EXPECT_TRUE(frames[2].a.empty());
}

TEST(Frames, PatternsMatchByNumber) {
  TempDir tmp;
  fs::create_directories(tmp.path() / "out");
  fs::create_directories(tmp.path() / "ref");
  for (const char* n : {"out/frame_0001.png", "out/frame_0002.png", "out/frame_2.png", "out/frame_0010.png",
                        "ref/r1.exr", "ref/r2.exr", "ref/r3.exr"})
    ve::write_file_atomically(tmp.file(n), "x");
  EXPECT_TRUE(ve::looks_like_frame_pattern("out/frame_%04d.png"));
  EXPECT_TRUE(ve::looks_like_frame_pattern("r%d.exr"));
  EXPECT_FALSE(ve::looks_like_frame_pattern("out/frame.png"));
  EXPECT_FALSE(ve::looks_like_frame_pattern("100%%.png"));
  const auto frames = ve::match_frames(tmp.file("out/frame_%04d.png"), tmp.file("ref/r%d.exr"));
  ASSERT_EQ(frames.size(), 4u);  // 1, 2, 3, 10; frame_2.png is not what %04d makes
  EXPECT_EQ(frames[0].a, tmp.file("out/frame_0001.png"));
  EXPECT_EQ(frames[0].b, tmp.file("ref/r1.exr"));
  EXPECT_EQ(frames[2].name, "r3.exr");
  EXPECT_TRUE(frames[2].a.empty());
  EXPECT_EQ(frames[3].name, "frame_0010.png");
  EXPECT_TRUE(frames[3].b.empty());
  EXPECT_THROW(ve::match_frames(tmp.file("out"), tmp.file("ref/r%d.exr")), ve::UsageError);
}
