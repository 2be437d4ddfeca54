// Contact sheets: layout, resizing, gutters and captions.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include "compare/contact_sheet.h"
#include "io/image_testing.h"

namespace fs = std::filesystem;
using ve::Image;
using ve::testing::constant;

namespace {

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


}  // namespace
