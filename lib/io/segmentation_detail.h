// Pieces the segmentation readers and writers share (not a public API).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "io/segmentation_io.h"
#include "io/volume_io_detail.h"

namespace ve::io {

constexpr uint32_t kMaxLabel = 65535;

// uint8 when every label fits it, else uint16.
ScalarType label_type(uint32_t max_label);

// A label volume's voxels as whole numbers 0..65535 (InputError naming `path` otherwise), with a count of voxels
// per value.
struct LabelVolume {
  Volume labels;                 // uint8 or uint16
  std::vector<int64_t> counts;  // 65536 entries
};
LabelVolume to_label_volume(const Volume& v, const std::string& path);

// Refuses (InputError naming `path`) a segmentation that breaks the invariants of Segmentation: no layer, layers on
// different grids or not uint8/uint16, a segment's layer out of range, a label of 0, above its layer's type or
// shared by two segments of one layer.
void check_segmentation(const Segmentation& seg, const std::string& path);

// A NIfTI file by its name (.nii, .nii.gz), or, without a known extension, by its first bytes.
bool is_nifti_file(const std::string& path);
// A NRRD header with Slicer's Segment0_ID key: a .seg.nrrd whatever its name.
bool has_slicer_segment_keys(const std::string& path);

// The extension holding a Caret label table (TotalSegmentator writes it with ecode 0, Caret itself with 30), if any.
const NiftiExtension* find_label_table(const std::vector<NiftiExtension>& extensions);
// <LabelTable><Label Key="1" Red="1" Green="0" Blue="0" Alpha="1"><![CDATA[spleen]]></Label>...</LabelTable>:
// Key 0 (Caret's "unassigned") is skipped; names as CDATA or text with XML's five entities; colours in [0, 1].
std::vector<LabelName> parse_caret_label_table(const std::string& xml, const std::string& path);

// "a, b, c and 12 more": names in a one-line message.
std::string list_names(const std::vector<std::string>& names, std::size_t shown = 8);

// A name or other text from a file, made safe for a one-line message.
std::string shown_text(const std::string& text, std::size_t max = 60);

}  // namespace ve::io
