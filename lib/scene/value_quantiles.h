// The scan's median and 90th percentile over each label: what tells bone (cortex far above its marrow) from
// contrast-filled blood (homogeneous), from histograms of 4096 bins over the scan's range, in one pass for all labels.
#pragma once
#include <cstdint>
#include <vector>

#include "core/volume.h"

namespace ve {

struct ValueQuantiles {
  int64_t voxels = 0;
  double median = 0, p90 = 0;
};

// Entry l for label l, 0..top_label (entry 0 unused); labels above top_label are passed over.
std::vector<ValueQuantiles> label_value_quantiles(const Volume& ct, const std::vector<uint16_t>& labels,
                                                  uint32_t top_label);

}  // namespace ve
