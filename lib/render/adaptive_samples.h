// Adaptive anti-aliasing (issue 40): which pixels of a frame's centre-ray pass need the samples of
// RenderOptions::samples. Most pixels lie inside smooth surfaces, where the samples agree with the centre ray to a
// level or two; the samples matter where the pixel's 3 x 3 neighbourhood shows another object, a depth step or a
// colour contrast.
#pragma once
#include <cstdint>
#include <vector>

#include "render/renderer.h"

namespace ve {

// The levels that decide it, named per stage (render).
struct AdaptiveSampleLevels {
  // The colour's second difference across the pixel (the largest channel's, 8-bit levels) above which it needs them.
  int colour_levels = 8;
  // A neighbour's depth off by more than this share of the pixel's depth, plus depth_step_mm (a silhouette over a
  // far wall; inside one smooth surface neighbouring depths differ by a small share).
  float depth_step_share = 0.03f;
  float depth_step_mm = 0.25f;
  // Those two count only where the two pixels' colours differ by more than this (8-bit levels, the largest channel's): the samples
  // of an edge between two colours this close average within as much of the centre's. On the demo path (24 frames of
  // 512x512) 4 levels took the pixels sampled from 11.0 to 7.6 %, on the thin-vessel phantom from 12.2 to 2.9 %, with
  // 99.97 and 99.98 % of the pixels within 2/255 of the full samples and none more than 16/255 off (both as before).
  int pair_colour_levels = 4;
  // A pixel that differs (as above) from both its neighbours along a row, a column or a diagonal
  // lies on a structure one pixel wide in the centre rays, which may reach on, thinner, between them: the pixels within
  // this many of it get the samples too. On the demo path 2 pixels took the pixels more than 16/255 off the full
  // samples from 6 to 1 (the last a sliver along the frame's edge, which the edges' reflection then caught), for 1.5 %
  // more pixels sampled; 1 pixel caught 2 of them (lib/render/README.md, "Adaptive samples").
  int thin_reach = 2;
};

// 1 for each pixel of `centre` (the centre pass's images) that needs the samples: a neighbour of its 3 x 3 block
// with another object id or a depth step (or a hit beside a miss) and a colour more than pair_colour_levels off; a
// colour's second difference across it above the level (an edge or a line; a smooth ramp averages to the centre's
// colour; on the frame's edges the pixel beyond is the one inside reflected); or a thin structure within thin_reach
// pixels.
std::vector<uint8_t> pixels_needing_samples(const FrameImages& centre, const AdaptiveSampleLevels& levels = {});

}  // namespace ve
