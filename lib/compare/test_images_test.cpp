// The generator of testdata/images; a change detector that the committed images are still its output (run with
// VE_REGENERATE_TESTDATA=1 to rewrite them); and, independently of the generator, a check of the committed files
// themselves: each pair differs from its reference exactly as testdata/images/README.md says, which is what
// tools/vecompare_test.cpp relies on when it runs idiff and vecompare on them.
#include "compare/image_compare.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>
#include <set>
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

// A change detector, not a check of correctness: it says only that the generator above and the committed files
// agree, so that a change to either is seen. What the files must hold is CommittedPairsDifferAsTheReadmeSays.
TEST(TestImages, ChangeDetectorCommittedImagesAreTheGeneratorsOutput) {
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


namespace {

Image committed_image(const std::string& name) {
  return ve::read_image((fs::path(VE_TESTDATA_DIR) / "images" / name).string());
}

void expect_shape(const Image& im, int w, int h, int c, const std::string& name) {
  EXPECT_EQ(im.width, w) << name;
  EXPECT_EQ(im.height, h) << name;
  EXPECT_EQ(im.channels, c) << name;
}

// b - a of every value in integer codes (read_image gives code / (2^bits - 1)).
std::vector<long> code_differences(const Image& a, const Image& b, double codes) {
  std::vector<long> d(a.pixels.size());
  for (std::size_t i = 0; i < d.size(); ++i)
    d[i] = std::lround((static_cast<double>(b.pixels[i]) - static_cast<double>(a.pixels[i])) * codes);
  return d;
}

// Every value of `b` is within `amplitude` codes of `a`'s, the largest difference is `amplitude` itself, and most
// values differ: noise of +-amplitude codes, as the README says.
void expect_noise(const Image& a, const Image& b, double codes, long amplitude, const std::string& name) {
  ASSERT_EQ(a.pixels.size(), b.pixels.size()) << name;
  long worst = 0;
  std::size_t changed = 0;
  for (long d : code_differences(a, b, codes)) {
    worst = std::max(worst, std::labs(d));
    changed += d != 0;
  }
  EXPECT_EQ(worst, amplitude) << name;
  // Uniform integer noise in [-A, A] leaves 1 / (2A + 1) of the values unchanged (a third for A = 1), fewer than
  // half for every amplitude here; clamping at 0 and full scale changes few.
  EXPECT_GT(changed, a.pixels.size() / 2) << name;
}

// b(x, y) = a(max(0, x - 1), y): shifted one pixel to the right, the first column repeated.
void expect_shifted_right(const Image& a, const Image& b, const std::string& name) {
  ASSERT_EQ(a.pixels.size(), b.pixels.size()) << name;
  int64_t moved = 0;
  for (int y = 0; y < a.height; ++y)
    for (int x = 0; x < a.width; ++x)
      for (int c = 0; c < a.channels; ++c) {
        ASSERT_TRUE(same_value(b.at(x, y, c), a.at(std::max(0, x - 1), y, c))) << name << " " << x << "," << y;
        moved += !same_value(b.at(x, y, c), a.at(x, y, c));
      }
  EXPECT_GT(moved, 0) << name << " is not shifted at all";
}

// The places where two images differ, as x, y, channel.
std::vector<std::array<int, 3>> differing_values(const Image& a, const Image& b) {
  std::vector<std::array<int, 3>> out;
  for (int y = 0; y < a.height; ++y)
    for (int x = 0; x < a.width; ++x)
      for (int c = 0; c < a.channels; ++c)
        if (!same_value(a.at(x, y, c), b.at(x, y, c))) out.push_back({x, y, c});
  return out;
}

}  // namespace

// The committed files alone, read as vecompare and idiff read them, against the table in testdata/images/README.md.
TEST(TestImages, CommittedPairsDifferAsTheReadmeSays) {
  {  // 96 x 64 8-bit RGB: an identical copy, one value +40 codes at (37, 21) G, +-3 codes of noise, a 1 px shift.
    const Image ref = committed_image("rgb8_ref.png");
    expect_shape(ref, 96, 64, 3, "rgb8_ref");
    EXPECT_TRUE(differing_values(ref, committed_image("rgb8_same.png")).empty());
    const Image one = committed_image("rgb8_onepixel.png");
    const auto at = differing_values(ref, one);
    ASSERT_EQ(at.size(), 1u);
    EXPECT_EQ(at[0], (std::array<int, 3>{37, 21, 1}));
    EXPECT_EQ(std::lround((one.at(37, 21, 1) - ref.at(37, 21, 1)) * 255.0), 40);
    expect_noise(ref, committed_image("rgb8_noisy.png"), 255, 3, "rgb8_noisy");
    expect_shifted_right(ref, committed_image("rgb8_shifted.png"), "rgb8_shifted");
    expect_shape(committed_image("rgb8_small.png"), 64, 48, 3, "rgb8_small");
  }
  {  // 80 x 72 8-bit RGBA with soft alpha: alpha itself (not associated on reading) carries +-2 codes of noise.
    const Image ref = committed_image("rgba8_ref.png"), noisy = committed_image("rgba8_noisy.png");
    expect_shape(ref, 80, 72, 4, "rgba8_ref");
    expect_shape(noisy, 80, 72, 4, "rgba8_noisy");
    Image ra = ref, na = noisy;
    ra.channels = na.channels = 1;
    ra.pixels.clear();
    na.pixels.clear();
    int soft = 0;
    for (std::size_t i = 3; i < ref.pixels.size(); i += 4) {
      ra.pixels.push_back(ref.pixels[i]);
      na.pixels.push_back(noisy.pixels[i]);
      soft += ref.pixels[i] > 0 && ref.pixels[i] < 1;
    }
    expect_noise(ra, na, 255, 2, "rgba8_noisy alpha");
    EXPECT_GT(soft, 80 * 72 / 4) << "alpha is not soft";
  }
  {  // 16 bit: a grey PNG with +-40 codes of noise, an RGB TIFF with +-120.
    const Image grey = committed_image("grey16_ref.png"), rgb = committed_image("rgb16_ref.tif");
    expect_shape(grey, 64, 96, 1, "grey16_ref");
    expect_shape(rgb, 72, 56, 3, "rgb16_ref");
    expect_noise(grey, committed_image("grey16_noisy.png"), 65535, 40, "grey16_noisy");
    expect_noise(rgb, committed_image("rgb16_noisy.tif"), 65535, 120, "rgb16_noisy");
    // Codes that 8 bits cannot hold: the files really are 16 bit.
    int fine = 0;
    for (float v : grey.pixels) fine += std::lround(v * 65535.0) % 257 != 0;
    EXPECT_GT(fine, 64 * 96 / 2);
  }
  {  // Float RGB in [-0.5, 4] with 1 % multiplicative noise; float RGBA shifted 1 px.
    const Image ref = committed_image("hdr_ref.exr"), noisy = committed_image("hdr_noisy.exr");
    expect_shape(ref, 64, 48, 3, "hdr_ref");
    ASSERT_EQ(noisy.pixels.size(), ref.pixels.size());
    const auto [lo, hi] = std::minmax_element(ref.pixels.begin(), ref.pixels.end());
    EXPECT_GE(*lo, -0.5f);
    EXPECT_LT(*lo, 0.0f);  // below 0 and above 1: idiff's PSNR then takes the largest |value| as its peak
    EXPECT_GT(*hi, 1.0f);
    EXPECT_LE(*hi, 4.0f);
    double worst = 0;
    for (std::size_t i = 0; i < ref.pixels.size(); ++i)
      if (ref.pixels[i] != 0) worst = std::max(worst, std::abs(noisy.pixels[i] / ref.pixels[i] - 1.0));
    EXPECT_LE(worst, 0.01 + 1e-6);  // 2 % peak to peak; 1e-6 for the float rounding of the noisy value
    EXPECT_GT(worst, 0.009);
    const Image rgba = committed_image("hdr_rgba_ref.exr");
    expect_shape(rgba, 40, 36, 4, "hdr_rgba_ref");
    expect_shifted_right(rgba, committed_image("hdr_rgba_shifted.exr"), "hdr_rgba_shifted");
  }
  {  // Non-finite values: NaN and Inf that match, and NaN or Inf against numbers, in a 32 x 24 float image.
    const Image a = committed_image("nonfinite_a.exr"), b = committed_image("nonfinite_b.exr");
    expect_shape(a, 32, 24, 1, "nonfinite_a");
    expect_shape(b, 32, 24, 1, "nonfinite_b");
    EXPECT_TRUE(std::isnan(a.at(3, 2, 0)) && std::isnan(b.at(3, 2, 0)));
    EXPECT_TRUE(std::isinf(a.at(20, 7, 0)) && a.at(20, 7, 0) == b.at(20, 7, 0));
    EXPECT_TRUE(std::isnan(a.at(10, 5, 0)) && std::isfinite(b.at(10, 5, 0)));
    EXPECT_TRUE(std::isinf(a.at(5, 15, 0)) && std::isfinite(b.at(5, 15, 0)));
    EXPECT_TRUE(std::isfinite(a.at(25, 20, 0)) && b.at(25, 20, 0) == -kInf);
    EXPECT_TRUE(std::isnan(a.at(1, 22, 0)) && std::isinf(b.at(1, 22, 0)));
    int non_finite = 0;
    for (int y = 0; y < 24; ++y)
      for (int x = 0; x < 32; ++x) {
        if (!std::isfinite(a.at(x, y, 0)) || !std::isfinite(b.at(x, y, 0))) {
          ++non_finite;
          continue;
        }
        EXPECT_LE(std::abs(b.at(x, y, 0) - a.at(x, y, 0)), 0.001f) << x << "," << y;
      }
    EXPECT_EQ(non_finite, 6);  // the six places above and no other
  }
  {  // Depth in mm, inf where nothing was hit: +-0.04 mm of noise; then 5 hits lost and 3 gained.
    const Image ref = committed_image("depth_ref.exr"), near = committed_image("depth_near.exr"),
                holes = committed_image("depth_holes.exr");
    expect_shape(ref, 64, 48, 1, "depth_ref");
    int hits = 0;
    for (std::size_t i = 0; i < ref.pixels.size(); ++i) {
      ASSERT_EQ(std::isfinite(ref.pixels[i]), std::isfinite(near.pixels[i])) << i;
      if (!std::isfinite(ref.pixels[i])) {
        EXPECT_EQ(ref.pixels[i], kInf) << i;
        continue;
      }
      ++hits;
      EXPECT_LE(std::abs(near.pixels[i] - ref.pixels[i]), 0.04f + 1e-4f) << i;  // 1e-4: float rounding near 160 mm
    }
    EXPECT_GT(hits, 64 * 48 / 2);
    EXPECT_LT(hits, 64 * 48);
    std::set<std::array<int, 2>> lost, gained;
    for (const auto& [x, y, c] : differing_values(near, holes)) {
      if (std::isfinite(near.at(x, y, c)) && holes.at(x, y, c) == kInf) lost.insert({x, y});
      if (near.at(x, y, c) == kInf && holes.at(x, y, c) == 150.0f) gained.insert({x, y});
    }
    EXPECT_EQ(differing_values(near, holes).size(), 8u);
    EXPECT_EQ(lost, (std::set<std::array<int, 2>>{{30, 24}, {30, 25}, {30, 26}, {30, 27}, {30, 28}}));
    EXPECT_EQ(gained, (std::set<std::array<int, 2>>{{0, 0}, {1, 1}, {2, 2}}));
  }
  {  // 48 x 40 object ids, 3 pixels changed.
    const Image ref = committed_image("ids_ref.png"), changed = committed_image("ids_changed.png");
    expect_shape(ref, 48, 40, 1, "ids_ref");
    const auto at = differing_values(ref, changed);
    EXPECT_EQ(at, (std::vector<std::array<int, 3>>{{11, 5, 0}, {11, 6, 0}, {40, 30, 0}}));
    std::set<long> ids;
    for (float v : ref.pixels) ids.insert(std::lround(v * 255.0));
    EXPECT_EQ(ids.size(), 8u);  // 4 columns by 2 rows of objects
  }
  {  // Two four-frame sequences: equal, one pixel off, shifted, 1-code noise.
    const fs::path dir = fs::path(VE_TESTDATA_DIR) / "images";
    std::vector<Image> a, b;
    for (int f = 1; f <= 4; ++f) {
      char name[32];
      std::snprintf(name, sizeof name, "frame_%04d.png", f);
      a.push_back(ve::read_image((dir / "seq_a" / name).string()));
      b.push_back(ve::read_image((dir / "seq_b" / name).string()));
      expect_shape(a.back(), 48, 32, 3, std::string("seq_a/") + name);
    }
    EXPECT_TRUE(differing_values(a[0], b[0]).empty());
    EXPECT_EQ(differing_values(a[1], b[1]).size(), 1u);
    expect_shifted_right(a[2], b[2], "seq frame 3");
    expect_noise(a[3], b[3], 255, 1, "seq frame 4");
    EXPECT_FALSE(differing_values(a[0], a[1]).empty()) << "the frames of a sequence are not all the same";
  }
}
