// Sequences: which frames of two folders or two patterns are compared with which.
// committed comparison images in testdata/images (run with VE_REGENERATE_TESTDATA=1 to rewrite them).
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

namespace {


using ve::testing::TempDir;

}  // namespace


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

