// Markers for the watershed-from-markers (paper section 4: "a manually placed set of markers") and seeds for the
// thresholded growth: JSON lists of labelled points with a radius, or a label volume on the scan's grid.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "core/volume.h"

namespace ve {

// {"coordinates": "index" | "world", "markers": [{"label": 1, "point": [x, y, z], "radius_mm": 2.0}, ...]}
// index = voxel indices (i, j, k; fractions allowed), world = LPS millimetres. "radius_mm" defaults to 0 (the
// nearest voxel only); "seeds" is accepted in place of "markers" and "label" defaults to 1 there. Other keys
// (e.g. "description") are ignored.
struct Marker {
  uint32_t label = 1;
  Vec3 point{0, 0, 0};  // as written in the file
  double radius_mm = 0;
};

struct MarkerSet {
  bool world = false;  // coordinates are LPS mm, else voxel indices
  std::vector<Marker> markers;
  std::string source;  // file name, for messages
};

// Validates types, labels (1..65534), radii (finite, 0..1000 mm) and points (finite); throws InputError(file, ...).
MarkerSet parse_markers(const std::string& json_text, const std::string& file);
MarkerSet read_markers(const std::string& path);

// The voxel index of a marker's centre on `grid`; throws InputError naming the file when it lies outside.
Vec3 marker_index(const MarkerSet& set, std::size_t m, const Grid& grid);
int64_t marker_voxel(const MarkerSet& set, std::size_t m, const Grid& grid);  // nearest voxel's linear index

struct PaintedMarkers {
  std::vector<uint16_t> labels;  // 0 = unlabelled
  int64_t conflicts = 0;         // voxels claimed by balls of different labels, left unlabelled
  std::vector<uint32_t> present;  // labels that were painted, ascending
};

// Paints each marker as the ball of voxels whose centres lie within radius_mm of its point (world distance, so
// anisotropic spacing is honoured), always including its nearest voxel. Voxels that balls of different labels
// both claim stay unlabelled so that neither label wins by file order; a label left with no voxel at all is an
// InputError naming the file.
PaintedMarkers paint_markers(const MarkerSet& set, const Grid& grid);

// A marker label volume (any integer type, values 0..65534) on the scan's grid; InputError naming the file when
// it lies on another grid or holds values that are no labels.
PaintedMarkers markers_from_volume(const Volume& labels, const Grid& grid, const std::string& file);

// True for the file names read as label volumes rather than JSON.
bool is_volume_path(const std::string& path);

}  // namespace ve
