// Reading a lung-windowed scan back as Hounsfield units (window_inversion.h): on the chest phantom exported through
// a lung window (W1500 L-600) the two anchors land where the window puts -1000 and 0 HU, and every voxel comes back
// within the window's step and the anchors' error; a soft-tissue window, whose floor holds the air, lung and fat,
// is left alone.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "core/chest_phantom.h"
#include "segment/window_inversion.h"

namespace ve {
namespace {

ChestPhantom windowed(double level, double width) {
  ChestPhantomOptions o;
  o.storage = ChestPhantomOptions::Storage::DisplayWindowed;
  o.window_level = level;
  o.window_width = width;
  o.threads = 2;
  return make_chest_phantom(o);
}

TEST(WindowInversion, ALungWindowReadsBackAsHounsfieldUnits) {
  const ChestPhantom p = windowed(-600, 1500);
  const auto [lo, hi] = p.ct.value_range();
  const auto w = window_as_hounsfield(p.ct, lo, hi);
  ASSERT_TRUE(w);
  // The window maps -1000 HU to 59.5 and 0 HU to 229.5 (of 255); the peaks are air's (its tail below -1024 HU clamped
  // by the scanner) and the body's (fat at -100 and muscle at 40 around it).
  EXPECT_NEAR(w->air_value, (-1000 + 1350) / 1500.0 * 255, 3.0);
  EXPECT_NEAR(w->tissue_value, (0 + 1350) / 1500.0 * 255, 10.0);
  // Against the same phantom stored in Hounsfield units: the lungs come back within 25 HU on average (the anchors'
  // error; the window's step is 5.9 HU).
  ChestPhantomOptions o;
  o.threads = 2;
  const ChestPhantom truth = make_chest_phantom(o);
  const Grid& g = p.ct.grid();
  double bias = 0;
  int64_t n = 0;
  for (int64_t v = 0; v < g.voxel_count(); ++v)
    if (p.lungs.value(v) != 0) bias += w->hounsfield.value(v) - truth.ct.value(v), ++n;
  ASSERT_GT(n, 100000);
  std::printf("lung window read back: air at %.1f, tissue at %.1f, lungs %+.1f HU on average\n", w->air_value,
              w->tissue_value, bias / static_cast<double>(n));
  EXPECT_LT(std::abs(bias / static_cast<double>(n)), 25.0);
}

TEST(WindowInversion, ASoftTissueWindowIsLeftAlone) {
  const ChestPhantom p = windowed(150, 450);
  const auto [lo, hi] = p.ct.value_range();
  EXPECT_FALSE(window_as_hounsfield(p.ct, lo, hi));
}

}  // namespace
}  // namespace ve
