// The generator of testdata/images, and the test that the committed images are its output (run with
// VE_REGENERATE_TESTDATA=1 to rewrite them).
#include "compare/image_compare.h"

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

#include "io/atomic_file.h"
#include "core/colormap.h"
#include "compare/contact_sheet.h"
#include "core/error.h"
#include "io/image_io.h"
#include "io/image_testing.h"

namespace fs = std::filesystem;
using ve::Image;

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

using ve::testing::same_value;
using ve::testing::TempDir;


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

