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
};

// 1 for each pixel of `centre` (the centre pass's images) that needs the samples: a neighbour of its 3 x 3 block
// with another object id, a depth step (or a hit beside a miss), or a colour's second difference across it above the
// level (an edge or a line; a smooth ramp averages to the centre's colour).
std::vector<uint8_t> pixels_needing_samples(const FrameImages& centre, const AdaptiveSampleLevels& levels = {});

}  // namespace ve
