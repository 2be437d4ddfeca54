// The comparison metrics against hand-computed values and idiff's rules (test_images_test.cpp makes the committed
// images in testdata/images; tools/vecompare_test.cpp runs the real idiff beside vecompare).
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
using ve::CompareMode;
using ve::CompareOptions;
using ve::CompareStatus;
using ve::Image;

namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

using ve::testing::constant;
using ve::testing::make;
using ve::testing::same_value;

}  // namespace


// ---------------------------------------------------------------------------------------------------------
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

// ---------------------------------------------------------------------------------------------------------
// Sizes, data windows and channel counts that differ: idiff's union with zeros (ImageBufAlgo::compare).

TEST(CompareSizes, TheUnionWithMissingPixelsAsZero) {
  const auto m = ve::compare_images(constant(4, 4, 3, 0.5f), constant(4, 3, 3, 0.5f), {});
  EXPECT_TRUE(m.size_mismatch);
  EXPECT_EQ(m.width, 4);
  EXPECT_EQ(m.height, 4);
  EXPECT_EQ(m.channels, 3);
  EXPECT_DOUBLE_EQ(m.mean_error, 4 * 3 * 0.5 / (16 * 3));  // only B's missing row differs
  EXPECT_DOUBLE_EQ(m.max_error, 0.5);
  EXPECT_EQ(m.max_error_x, 0);
  EXPECT_EQ(m.max_error_y, 3);
  EXPECT_EQ(m.fail_pixels, 4);
  EXPECT_DOUBLE_EQ(m.fail_percent, 25.0);
  EXPECT_EQ(m.status, CompareStatus::Failure);
  EXPECT_EQ(m.a_window, (ve::ImageWindow{0, 0, 4, 4, 3}));
  EXPECT_EQ(m.b_window, (ve::ImageWindow{0, 0, 4, 3, 3}));
}

TEST(CompareSizes, PercentagesAreOfAsPixelsAsInIdiff) {
  // A 4 x 1, B 4 x 4: 12 pixels fail, 300% of A's 4.
  const auto m = ve::compare_images(constant(4, 1, 1, 0.5f), constant(4, 4, 1, 0.5f), {});
  EXPECT_EQ(m.fail_pixels, 12);
  EXPECT_EQ(m.percent_of_pixels, 4);
  EXPECT_DOUBLE_EQ(m.fail_percent, 300.0);
  CompareOptions o;
  o.fail_percent = 299;
  EXPECT_EQ(ve::compare_images(constant(4, 1, 1, 0.5f), constant(4, 4, 1, 0.5f), o).status, CompareStatus::Failure);
  o.fail_percent = 300;  // not more than 300% fail: the warnings decide
  EXPECT_EQ(ve::compare_images(constant(4, 1, 1, 0.5f), constant(4, 4, 1, 0.5f), o).status, CompareStatus::Warning);
  o.warn_percent = 300;
  EXPECT_EQ(ve::compare_images(constant(4, 1, 1, 0.5f), constant(4, 4, 1, 0.5f), o).status, CompareStatus::Ok);
}

TEST(CompareSizes, MissingChannelsReadAsZero) {
  Image rgba = constant(2, 2, 4, 0.5f);
  for (int y = 0; y < 2; ++y)
    for (int x = 0; x < 2; ++x) rgba.at(x, y, 3) = 1.0f;
  const auto m = ve::compare_images(constant(2, 2, 3, 0.5f), rgba, {});
  EXPECT_TRUE(m.size_mismatch);
  EXPECT_EQ(m.channels, 4);
  EXPECT_DOUBLE_EQ(m.mean_error, 0.25);  // alpha 1 against 0, colour equal
  EXPECT_EQ(m.max_error_channel, 3);
  EXPECT_EQ(m.fail_pixels, 4);
  // A grey image is not spread over three channels: its G and B are 0 as well.
  const auto grey = ve::compare_images(constant(2, 2, 1, 0.5f), constant(2, 2, 3, 0.5f), {});
  EXPECT_DOUBLE_EQ(grey.mean_error, 1.0 / 3.0);
  EXPECT_EQ(grey.max_error_channel, 1);
}

TEST(CompareSizes, DataWindowsPlaceTheImages) {
  const Image a = make(2, 1, 1, {0.25f, 0.5f});
  // The same pixels at the same window compare equal, wherever that window lies; max_error is in file coordinates.
  Image b = a;
  b.at(1, 0, 0) = 0.75f;
  const auto same = ve::compare_images(ve::StoredImage::wrap(a, 10, -3), ve::StoredImage::wrap(b, 10, -3), {});
  EXPECT_FALSE(same.size_mismatch);
  EXPECT_EQ(same.max_error_x, 11);
  EXPECT_EQ(same.max_error_y, -3);
  // One pixel apart: the union is 3 x 1 from x = 10 and every pixel differs.
  const auto moved = ve::compare_images(ve::StoredImage::wrap(a, 10, 0), ve::StoredImage::wrap(a, 11, 0), {});
  EXPECT_TRUE(moved.size_mismatch);
  EXPECT_EQ(moved.width, 3);
  EXPECT_EQ(moved.origin_x, 10);
  EXPECT_DOUBLE_EQ(moved.mean_error, (0.25 + 0.25 + 0.5) / 3);
  EXPECT_EQ(moved.max_error_x, 12);  // 0 against 0.5: the first to reach 0.5
  EXPECT_EQ(moved.fail_pixels, 3);
  // Windows far apart are refused rather than scanned.
  EXPECT_THROW(ve::compare_images(ve::StoredImage::wrap(a, -2000000000, 0), ve::StoredImage::wrap(a, 2000000000, 0),
                                  {}),
               ve::InputError);
  EXPECT_THROW(ve::compare_images(ve::StoredImage::wrap(a, 0, 0), ve::StoredImage::wrap(a, 1 << 20, 1 << 20), {}),
               ve::InputError);
}

TEST(CompareSizes, IdenticalContentOfDifferentSizes) {
  Image big = constant(6, 5, 3, 0), small = constant(6, 2, 3, 0);
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 6; ++x)
      for (int c = 0; c < 3; ++c) {
        big.at(x, y, c) = 0.1f * static_cast<float>(x + y + c) + 0.05f;
        if (y < 2) small.at(x, y, c) = big.at(x, y, c);
      }
  CompareOptions o;
  o.want_magnitude = o.want_signed = true;
  const auto m = ve::compare_images(big, small, o);
  EXPECT_EQ(m.fail_pixels, 18);  // the three rows small lacks
  EXPECT_EQ(m.max_error_y, 4);
  ASSERT_EQ(m.difference_magnitude.size(), 30u);
  ASSERT_EQ(m.signed_difference.size(), 90u);
  EXPECT_EQ(m.difference_magnitude[1 * 6 + 3], 0.0f);
  EXPECT_FLOAT_EQ(m.signed_difference[(4 * 6 + 5) * 3 + 2], big.at(5, 4, 2));
  EXPECT_FALSE(std::isnan(m.ssim));
}

TEST(CompareSizes, StrictSizeRefuses) {
  CompareOptions o;
  o.strict_size = true;
  const auto size = ve::compare_images(constant(4, 4, 3, 0), constant(4, 3, 3, 0), o);
  EXPECT_EQ(size.status, CompareStatus::SizeMismatch);
  EXPECT_TRUE(size.size_mismatch);
  EXPECT_EQ(size.b_window.height, 3);
  EXPECT_EQ(ve::compare_images(constant(4, 4, 3, 0), constant(4, 4, 4, 0), o).status, CompareStatus::SizeMismatch);
  EXPECT_EQ(ve::compare_images(ve::StoredImage::wrap(constant(4, 4, 3, 0), 1, 0),
                               ve::StoredImage::wrap(constant(4, 4, 3, 0)), o)
                .status,
            CompareStatus::SizeMismatch);
  EXPECT_EQ(ve::compare_images(constant(4, 4, 3, 0), constant(4, 4, 3, 0), o).status, CompareStatus::Ok);
  const nlohmann::json j = ve::metrics_to_json(size);
  EXPECT_EQ(j["result"], "size_mismatch");
  EXPECT_EQ(j["size_mismatch"], true);
  EXPECT_EQ(j["b_window"]["height"], 3);
}

TEST(CompareSizes, StoredImageViews) {
  const Image rgb = make(2, 1, 3, {0.1f, 0.2f, 0.3f, 0.4f, 0.5f, 0.6f});
  const ve::StoredImage s = ve::StoredImage::wrap(rgb, 5, 7);
  EXPECT_EQ(s.window(), (ve::ImageWindow{5, 7, 2, 1, 3}));
  EXPECT_FLOAT_EQ(s.value_or_zero(6, 7, 2), 0.6f);
  EXPECT_EQ(s.value_or_zero(4, 7, 0), 0.0f);
  EXPECT_EQ(s.value_or_zero(5, 8, 0), 0.0f);
  EXPECT_EQ(s.value_or_zero(5, 7, 3), 0.0f);
  const ve::StoredImage p = s.padded_to({4, 6, 4, 3, 4});
  EXPECT_EQ(p.window(), (ve::ImageWindow{4, 6, 4, 3, 4}));
  for (int y = 6; y < 9; ++y)
    for (int x = 4; x < 8; ++x)
      for (int c = 0; c < 4; ++c)
        EXPECT_EQ(p.value_or_zero(x, y, c), s.value_or_zero(x, y, c)) << x << " " << y << " " << c;
  const ve::StoredImage grey = ve::StoredImage::wrap(constant(1, 1, 1, 0));
  EXPECT_EQ(ve::compared_channel_name(grey, s, 0), "Y");  // A's name where A has the channel
  EXPECT_EQ(ve::compared_channel_name(grey, s, 2), "B");  // else B's
  EXPECT_EQ(ve::compared_channel_name(grey, s, 5), "channel 5");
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
  EXPECT_EQ(j["size_mismatch"], false);
  EXPECT_EQ(j["origin"], nlohmann::json::array({0, 0}));
  EXPECT_EQ(j["a_window"]["width"], 2);
  EXPECT_TRUE(ve::metrics_to_json(ve::compare_images(a, a, {}))["psnr"].is_null());
  EXPECT_EQ(ve::metrics_to_json(ve::compare_images(a, make(1, 1, 1, {0.0f}), {}))["size_mismatch"], true);
}
