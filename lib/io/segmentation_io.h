// Named segmentations in and out: 3D Slicer's .seg.nrrd (3D, and 4D with one layer a sample of its first axis for
// overlapping segments), a TotalSegmentator output folder (one <structure>.nii.gz a class) or multilabel file (label
// names in a NIfTI header extension), and a plain label map with a names JSON. Every reader gives each segment
// exactly its own voxels, with the name and colour its source carries.
#pragma once
#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/volume.h"
#include "io/volume_io.h"

namespace ve {

struct Segment {
  std::string id;  // Slicer's segment ID ("Segment_1", or a UID); "Segment_<n>" where the source has none
  std::string name;
  std::array<float, 3> color{0.5f, 0.5f, 0.5f};  // RGB in [0, 1]
  uint32_t label = 0;                             // its voxels' value in its layer, 1..65535
  int layer = 0;                                  // which of Segmentation::layers holds it
  std::string tags;                               // Slicer's Segment<N>_Tags as read (terminology, status)
  // Slicer's flags: the name or colour was made up (from the label value, from the palette), not given.
  bool name_auto_generated = false;
  bool color_auto_generated = false;
};

// Segments as label values in layers on one grid. Within a layer every non-zero voxel belongs to exactly one
// segment and no two segments share a label; segments that overlap lie in different layers, as in Slicer's 4D
// files, so that each keeps exactly its own voxels.
struct Segmentation {
  std::vector<Volume> layers;  // uint8 or uint16, all on one grid; 0 is background
  std::vector<Segment> segments;
  std::string source_format;          // "slicer", "totalsegmentator-folder", "nifti-label-table", "label-map"
  std::vector<std::string> warnings;  // what the reader left out or found odd, one line each

  const Grid& grid() const;
  Volume mask(std::size_t segment) const;  // uint8, 1 exactly on the segment's voxels
  int64_t voxel_count(std::size_t segment) const;
  std::vector<int64_t> voxel_counts() const;  // of every segment, one pass a layer
};

struct SegmentationReadOptions {
  ReadOptions volume;
  // Segments to keep, by name, in this order (for a TotalSegmentator folder the files' stems, and only those files
  // are read); empty keeps every segment in the source's order.
  std::vector<std::string> structures;
  bool multilabel = false;  // the input is TotalSegmentator's --ml file: names from its header extension
  std::string names_json;   // a plain label map's names and colours (read_label_names)
};

// Chooses the reader: a folder is a TotalSegmentator output; a file with Slicer's Segment0_ID key (.seg.nrrd) is
// Slicer's; with `multilabel` a TotalSegmentator multilabel NIfTI; anything else a label map. Throws InputError.
Segmentation read_segmentation(const std::string& path, const SegmentationReadOptions& options = {});

// Slicer's layout: Segment<N>_ID, _Name, _Color, _LabelValue, _Layer, _Extent, _Tags (values after ":="). A segment
// is the voxels of its layer that hold its label value inside its extent; voxels no segment claims are left out
// with a warning, as Slicer leaves them out.
Segmentation read_slicer_segmentation(const std::string& path, const ReadOptions& options = {});
// <structure>.nii.gz files (and .nii), every non-zero voxel in the mask; `structures` picks the files, in that
// order, else all of them by name, masks without a voxel left out with a warning. Overlapping masks go to further
// layers. Colours from segment_color().
Segmentation read_totalsegmentator_folder(const std::string& folder, const std::vector<std::string>& structures,
                                          const ReadOptions& options = {});
// TotalSegmentator's multilabel NIfTI: names and colours from the Caret label table it writes as a header
// extension (<CaretExtension>...<Label Key="1" Red=".." Green=".." Blue=".."><![CDATA[spleen]]></Label>).
// Labels of the table without a voxel are left out with a warning; without a table, names are "label N".
Segmentation read_multilabel_nifti(const std::string& path, const ReadOptions& options = {});
// Every label value present is a segment. Names from `names_json` (empty: from a NIfTI label table if the file has
// one, else "label N"); a label the JSON names but no voxel carries is an InputError.
Segmentation read_label_map(const std::string& path, const std::string& names_json, const ReadOptions& options = {});

// A names JSON: {"1": "aorta", "2": "heart"}, or {"labels": [{"label": 1, "name": "aorta", "color": [r, g, b]}]}
// (what vesegment merge and import write beside their label maps, so those read back).
struct LabelName {
  uint32_t label = 0;
  std::string name;
  bool has_color = false;
  std::array<float, 3> color{};
};
std::vector<LabelName> read_label_names(const std::string& path);

// Keeps the named segments, in the order named (voxels of the others are cleared). InputError naming `path` for a
// name no segment has.
Segmentation select_segments(const Segmentation& seg, const std::vector<std::string>& names, const std::string& path);

// The segmentation on the `reference` grid: the same grid, or a box of the reference's lattice inside it (Slicer
// crops to the segments' extent when asked to) placed where it lies. Any other grid is an InputError naming `path`.
Segmentation on_grid(const Segmentation& seg, const Grid& reference, const std::string& path);

// One label volume for the scene: the segments' own label values when no two share one, else 1..n in segment
// order. Where segments overlap, the earlier one wins; `overlapped[i]` counts the voxels segment i lost.
struct FlatSegmentation {
  Segmentation segmentation;  // one layer
  std::vector<int64_t> overlapped;
};
FlatSegmentation flatten(const Segmentation& seg);

// Slicer's .seg.nrrd, byte for byte the header 3D Slicer writes: teem's fields, then the key/value pairs in
// Slicer's (sorted) order. One layer is a 3D file; more make a 4D file with the layers first ("kinds: list domain
// domain domain"). Written through a temporary file. Throws InputError naming `path`.
void write_slicer_segmentation(const Segmentation& seg, const std::string& path);
std::string slicer_segmentation_header(const Segmentation& seg);  // what write_slicer_segmentation writes first
// By extension: .seg.nrrd in Slicer's layout; any other volume format the flattened label volume.
void write_segmentation(const Segmentation& seg, const std::string& path);
bool is_slicer_segmentation_path(const std::string& path);  // ends in .seg.nrrd

// {"labels": [{"label": 1, "name": "aorta", "color": [r, g, b], "id": "Segment_1", "voxels": n}, ...]}, plus each
// segment's "layer" when there are several.
nlohmann::json segments_json(const Segmentation& seg);

}  // namespace ve
