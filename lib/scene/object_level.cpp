#include "scene/object_level.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "scene/scene_constants.h"
#include "segment/artificial_field.h"
#include "segment/segmentation_report.h"

namespace ve {

namespace {

using namespace scene_constants;

const char* const kIsoRule = "half way between the median in the mask's core and in a shell outside it";

// The median and 1.4826 x the median absolute deviation (a Gaussian's sigma) of `values`, which it reorders.
std::pair<double, double> median_and_spread(std::vector<float>& values) {
  if (values.empty()) return {0.0, 0.0};
  const auto mid = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
  std::nth_element(values.begin(), mid, values.end());
  const double median = *mid;
  for (float& v : values) v = std::abs(v - static_cast<float>(median));
  std::nth_element(values.begin(), mid, values.end());
  return {median, 1.4826 * static_cast<double>(*mid)};
}

// One object's box with a margin: what its measurement reads.
struct Box {
  std::array<int64_t, 3> lo{}, size{};
  int64_t count() const { return size[0] * size[1] * size[2]; }
};

Box margin_box(const LabelStats& s, const Grid& g, int64_t margin) {
  Box b;
  for (int a = 0; a < 3; ++a) {
    b.lo[a] = std::max<int64_t>(0, s.box_min[a] - margin);
    const int64_t hi = std::min<int64_t>(g.size[a] - 1, s.box_max[a] + margin);
    b.size[a] = hi - b.lo[a] + 1;
  }
  return b;
}

struct Samples {
  std::vector<float> core, shell;
  std::vector<float> core_steps;  // |difference| of neighbours along x within the core: the noise, not the shading
  int64_t voxels = 0;
  float lowest = std::numeric_limits<float>::infinity();
};

// The core (the mask's voxels whose six neighbours are all in the mask, or the whole mask when that leaves none) and
// the shell (voxels of no object between kShellInnerVoxels and kShellOuterVoxels voxels of the mask's nearest voxel).
template <class T>
Samples sample_object(const T* scan, const std::vector<uint16_t>& labels, const Grid& g, const Box& b, uint32_t label) {
  const int64_t n = b.count();
  std::vector<uint8_t> mask(static_cast<std::size_t>(n), 0);
  auto global = [&](int64_t x, int64_t y, int64_t z) { return g.linear_index(b.lo[0] + x, b.lo[1] + y, b.lo[2] + z); };
  for (int64_t z = 0, i = 0; z < b.size[2]; ++z)
    for (int64_t y = 0; y < b.size[1]; ++y)
      for (int64_t x = 0; x < b.size[0]; ++x, ++i) mask[static_cast<std::size_t>(i)] = labels[static_cast<std::size_t>(global(x, y, z))] == label;
  const double unit = std::min({g.spacing[0], g.spacing[1], g.spacing[2]});
  const Vec3 spacing{g.spacing[0] / unit, g.spacing[1] / unit, g.spacing[2] / unit};  // in voxels of the finest axis
  const std::vector<float> d2 = squared_distance(mask, b.size, spacing);
  const float inner2 = static_cast<float>(kShellInnerVoxels * kShellInnerVoxels);
  const float outer2 = static_cast<float>(kShellOuterVoxels * kShellOuterVoxels);
  Samples s;
  std::vector<float> all;
  for (int64_t z = 0, i = 0; z < b.size[2]; ++z)
    for (int64_t y = 0; y < b.size[1]; ++y)
      for (int64_t x = 0; x < b.size[0]; ++x, ++i) {
        const std::size_t at = static_cast<std::size_t>(i);
        const int64_t gi = global(x, y, z);
        const float value = static_cast<float>(scan[gi]);
        if (mask[at]) {
          ++s.voxels;
          s.lowest = std::min(s.lowest, value);
          all.push_back(value);
          const bool inner = x > 0 && y > 0 && z > 0 && x + 1 < b.size[0] && y + 1 < b.size[1] && z + 1 < b.size[2] &&
                             mask[at - 1] && mask[at + 1] && mask[at - static_cast<std::size_t>(b.size[0])] &&
                             mask[at + static_cast<std::size_t>(b.size[0])] &&
                             mask[at - static_cast<std::size_t>(b.size[0] * b.size[1])] &&
                             mask[at + static_cast<std::size_t>(b.size[0] * b.size[1])];
          if (inner) {
            s.core.push_back(value);
            if (mask[at - 1]) s.core_steps.push_back(std::abs(value - static_cast<float>(scan[gi - 1])));
          }
        } else if (d2[at] > inner2 && d2[at] <= outer2 && labels[static_cast<std::size_t>(gi)] == 0) {
          s.shell.push_back(value);
        }
      }
  if (s.core.empty()) s.core = std::move(all);
  return s;
}

ObjectLevel judge(uint32_t label, Samples& s) {
  ObjectLevel o;
  o.label = label;
  o.voxels = s.voxels;
  o.lowest = s.lowest;
  o.core_voxels = static_cast<int64_t>(s.core.size());
  o.shell_voxels = static_cast<int64_t>(s.shell.size());
  // The shares are counted before median_and_spread reorders and overwrites the samples.
  std::vector<float> core = s.core, shell = s.shell;
  std::tie(o.core_median, o.core_spread) = median_and_spread(core);
  std::tie(o.shell_median, o.shell_spread) = median_and_spread(shell);
  // A difference of two voxels with independent noise sigma has sigma sqrt(2) sigma; its median absolute value is
  // 0.6745 of that.
  if (!s.core_steps.empty()) {
    const auto mid = s.core_steps.begin() + static_cast<std::ptrdiff_t>(s.core_steps.size() / 2);
    std::nth_element(s.core_steps.begin(), mid, s.core_steps.end());
    o.noise = static_cast<double>(*mid) / (0.6745 * std::sqrt(2.0));
  }
  o.level = 0.5 * (o.core_median + o.shell_median);
  const float level = static_cast<float>(o.level);
  auto share = [](const std::vector<float>& v, auto&& pred) {
    return v.empty() ? 0.0 : static_cast<double>(std::count_if(v.begin(), v.end(), pred)) / static_cast<double>(v.size());
  };
  o.shell_below = share(s.shell, [&](float v) { return v < level; });
  o.core_above = share(s.core, [&](float v) { return v >= level; });
  const double contrast = o.core_median - o.shell_median;
  std::ostringstream why;
  if (s.shell.empty()) {
    why << "no shell around the mask (it fills the scan's box): its own surface";
    o.surface = ObjectSurface::SmoothMask;
  } else if (contrast <= 0) {
    why << "not brighter than its surroundings (core median " << o.core_median << ", shell " << o.shell_median
        << "): its own surface";
    o.surface = ObjectSurface::SmoothMask;
  } else if (o.shell_below < kMinShellBelow || o.core_above < kMinCoreAbove ||
             contrast < kMinContrastNoise * o.noise) {
    why << "no edge: the level " << o.level << " leaves " << 100 * o.shell_below << " % of the shell below and "
        << 100 * o.core_above << " % of the core above it (" << 100 * kMinShellBelow << " % and "
        << 100 * kMinCoreAbove << " % needed), contrast " << contrast << " against noise " << o.noise << " ("
        << kMinContrastNoise << " times needed)"
        << ": the mask's own smooth surface";
    o.surface = ObjectSurface::SmoothMask;
  } else {
    why << kIsoRule << " (" << o.core_median << " and " << o.shell_median << ")";
    o.surface = ObjectSurface::ScanIsoSurface;
  }
  o.rule = why.str();
  return o;
}

}  // namespace

const char* object_surface_name(ObjectSurface s) {
  return s == ObjectSurface::ScanIsoSurface ? "scan iso-surface" : "smooth mask surface";
}

nlohmann::json ObjectLevel::json() const {
  return {{"label", label},
          {"voxels", voxels},
          {"lowest", lowest},
          {"level", level},
          {"surface", object_surface_name(surface)},
          {"rule", rule},
          {"core", {{"voxels", core_voxels}, {"median", core_median}, {"spread", core_spread}, {"noise", noise},
                    {"above_level", core_above}}},
          {"shell", {{"voxels", shell_voxels}, {"median", shell_median}, {"spread", shell_spread}, {"below_level", shell_below}}}};
}

std::vector<ObjectLevel> measure_object_levels(const Volume& ct, const std::vector<uint16_t>& labels) {
  const Grid& g = ct.grid();
  const int64_t margin = static_cast<int64_t>(std::ceil(kShellOuterVoxels)) + 1;
  std::vector<ObjectLevel> out;
  for (const LabelStats& st : label_statistics(labels, g)) {
    const Box b = margin_box(st, g, margin);
    Samples s = visit_scalars(ct, [&](const auto* scan) { return sample_object(scan, labels, g, b, st.label); });
    out.push_back(judge(st.label, s));
  }
  return out;
}

}  // namespace ve
