// The heat colour map: its ends, clamping, NaN and monotonic lightness.
#include "core/colormap.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>

namespace {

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


}  // namespace
