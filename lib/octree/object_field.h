// The scalar field of each segmented object (paper section 4): how a label becomes an iso-surface that can be
// rendered with its own threshold, without a dense per-object copy of the volume.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "core/volume.h"

namespace ve {

enum class FieldKind : uint8_t {
  // scan where label == k, min(scan, floor) elsewhere: the object's real iso-surface, cut off at its label.
  Masked = 0,
  // scan + offset where label == k, min(scan, floor) elsewhere: the paper's "lifted" artificial iso-surface.
  Lifted = 1,
  // an artificial field computed elsewhere (e.g. vesegment's smoothed signed distance), stored as a float
  // sub-volume on the scan's lattice covering only the object's box; `outside` beyond it.
  Volume = 2,
};

const char* field_kind_name(FieldKind kind);

struct ObjectField {
  uint32_t label = 0;  // the object id used by scenes: label k is object k
  std::string name;
  FieldKind kind = FieldKind::Masked;
  double offset = 0.0;  // Lifted only
  // Values outside the object are clamped to at most `floor`, so no threshold >= floor finds a surface where the
  // object is absent; thresholds below it are raised to it at render time. Set by the octree builder to the lowest
  // value the object's own voxels take, unless given.
  double floor = 0.0;
  bool floor_given = false;
  // Volume kind: the field on the box [box_origin, box_origin + field.size) of the scan grid.
  Volume field;  // float32
  std::array<int64_t, 3> box_origin{0, 0, 0};
  float outside = 0.0f;
};

// Parses the --fields JSON of vebuild-octree:
// {"objects": [{"label": 1, "name": "aorta", "field": "masked"},
//              {"label": 2, "name": "tumour", "field": "lifted", "offset": 300},
//              {"label": 3, "name": "tumour", "field": "volume", "file": "tumour-field.nrrd"}]}
// Relative file names are relative to the JSON file. Field volumes must lie on the scan's lattice.
std::vector<ObjectField> read_object_fields(const std::string& path, const Grid& scan_grid);

// Every label present in `labels` as a masked object, in label order.
std::vector<ObjectField> default_object_fields(const Volume& labels);

}  // namespace ve
