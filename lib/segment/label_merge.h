// Several segmentation runs (the aorta from `grow`, the tumour from `markers`, ...) combined into the one label
// volume of a scene, with a side file naming each label, so each object can get its own threshold (section 4).
#pragma once
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/volume.h"
#include "io/segmentation_io.h"

namespace ve {

// "file.nrrd:3" -> file.nrrd, label 3. Without ":k" every non-zero voxel is taken (label 0 here).
struct MergeSource {
  std::string path;
  uint32_t label = 0;  // 0 = any non-zero label
};
MergeSource parse_merge_source(const std::string& argument);  // UsageError when the label is no integer > 0

struct MergedLabel {
  uint32_t label = 0;  // output label, 1..n in the order of the sources
  std::string name;
  MergeSource source;
  int64_t voxels = 0;  // written with this label
  int64_t overlapped = 0;  // voxels of this source already taken by an earlier one
};

struct MergeResult {
  Volume labels;  // uint8 (uint16 beyond 255 sources)
  std::vector<MergedLabel> entries;
};

// Output label i is source i; where sources overlap the earlier source wins (list the one to trust first).
// Volumes must share their grid; a source label absent from its volume, a different grid or a non-integer volume
// is an InputError naming the file.
MergeResult merge_labels(const std::vector<MergeSource>& sources, const std::vector<const Volume*>& volumes,
                         const std::vector<std::string>& names);

// The side file beside the output: scene-labels.nrrd -> scene-labels.json, x.nii.gz -> x.json, x.seg.nrrd -> x.json.
std::string names_side_file(const std::string& output);
// {"labels": [{"label": 1, "name": "aorta", "color": [r, g, b], "source": ..., "source_label": ..., "voxels": ...,
// "overlapped_by_earlier": ...}]}: what a scene takes its names and colours from. Colours from segment_color().
nlohmann::json merge_names_json(const MergeResult& result);
// The merged labels as a one-layer segmentation (Segment_<label> IDs, colours from segment_color()), for .seg.nrrd.
Segmentation merged_segmentation(const MergeResult& result, bool names_given);

}  // namespace ve
