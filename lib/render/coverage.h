// Wall coverage of a fly-through: which of the organ wall's surface cells (paper section 5) that border the lumen
// were seen, face-on enough and near enough, in some frame, and the connected patches of what was not.
// The renderer records each pixel's first crossing of the organ surface (RenderOptions::record_wall_hits);
// CoverageTracker turns a sequence of frames into each wall cell's first frame seen; CoverageRecord is what a
// coverage JSON holds, so that shards (verender --shard) merge into the sequence's record exactly.
#pragma once
#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "core/volume.h"
#include "render/renderer.h"

namespace ve {

// Area in mm2 of the iso-surface `threshold` inside one cell, by marching tetrahedra: the cell is cut into six
// tetrahedra along its 0-7 diagonal, the field is linear in each, so each holds a plane triangle or quadrilateral
// whose corners are interpolated on its edges. `corners` in the order c[a + 2b + 4c] at (a, b, c); `index_to_world`
// maps index offsets to mm (Grid::index_to_world_linear). 0 unless the cell straddles (min <= threshold < max).
double cell_isosurface_area(const float corners[8], double threshold, const Mat3& index_to_world);

// The wall: the surface cells of the organ field at `threshold` within `reach` voxels of the lumen, that is, whose
// (2 + 2 reach)^3 block of voxels around the cell holds a nonzero lumen voxel. Cells in ascending linear index
// (i + cells_x (j + cells_y k), over the grid of cells, one fewer than voxels along each axis).
struct Wall {
  Grid grid;                         // the scan's
  std::array<int64_t, 3> cells{};    // cells along each axis
  float threshold = 0;
  std::vector<int64_t> cell;         // linear cell indices, ascending
  std::vector<float> area_mm2;       // iso-surface area inside each
  std::vector<uint8_t> air_corners;  // bit a + 2b + 4c set where that corner is at or below the threshold
  double total_area_mm2() const;
  int64_t find(int64_t linear_cell) const;  // position in `cell`, or -1
  // World (LPS mm) centre of wall cell w.
  Vec3 centre(std::size_t w) const;
};

// Throws InputError(lumen_path) when the lumen is not on the scan's grid.
Wall find_wall(const Volume& scan, double threshold, const Volume& lumen, int reach = 1,
               const std::string& lumen_path = "lumen");

// The wall's cells whose centre lies within `radius_mm` of one of `points` (e.g. the path's eyes: the wall along the
// flight, not the whole tree of a segmented airway).
Wall wall_near(const Wall& wall, const std::vector<Vec3>& points, double radius_mm);

struct CoverageLimits {
  // A wall cell counts as seen only from a pixel whose first crossing of the organ surface is in it, at most this
  // far from the eye along the ray, and at most this far from face-on (the angle between the ray and the surface
  // normal). Defaults: see render/README.md ("Wall coverage").
  double max_distance_mm = 50;
  double max_angle_deg = 75;
};

// Each wall cell's first frame seen, over the frames given to add_frame in any order.
class CoverageTracker {
 public:
  CoverageTracker(const Wall& wall, const CoverageLimits& limits);
  struct FrameArea {
    double first_seen_mm2 = 0;  // seen in no frame added before: depends on which frames came first
    double seen_mm2 = 0;        // seen in this frame, whatever came before: the same in a shard as in one run
  };
  // Marks the wall cells that the frame's pixels see (FrameImages::wall_cell, wall_t, wall_facing).
  FrameArea add_frame(int frame, const FrameImages& images);
  const std::vector<int32_t>& first_seen() const { return first_seen_; }  // -1: never

 private:
  const Wall& wall_;
  float max_t_;
  uint16_t min_facing_;
  std::vector<int32_t> first_seen_;
  std::vector<int32_t> seen_in_frame_;  // the last frame each cell was counted in, so a frame counts a cell once
  static constexpr std::size_t kFindCache = 4096;
  std::vector<std::pair<int64_t, int64_t>> find_cache_ = std::vector<std::pair<int64_t, int64_t>>(kFindCache, {-1, -1});
};

struct UnseenPatch {
  int label = 0;  // 1 the largest
  int64_t cells = 0;
  double area_mm2 = 0;
  Vec3 centroid{};       // area-weighted mean of the cells' centres, LPS mm
  int nearest_frame = -1;  // the path frame whose eye is nearest the centroid
};

// What a coverage JSON holds: the wall, each cell's first frame seen, the limits, the path's eyes (every frame's,
// for the nearest frame of a patch) and the frames rendered.
struct CoverageRecord {
  Wall wall;
  CoverageLimits limits;
  double min_patch_mm2 = 25;
  std::vector<int32_t> first_seen;
  std::vector<Vec3> eyes;
  std::vector<int> frames;  // rendered, ascending

  double seen_area_mm2() const;
  // 26-connected patches of unseen wall cells, largest first (ties: lowest first cell); `cell_patch` gets each wall
  // cell's patch label (0: seen).
  std::vector<UnseenPatch> unseen_patches(std::vector<int>* cell_patch = nullptr) const;
  // The patches as a label volume on the scan's grid: each unseen cell's corners on the lumen side carry its
  // patch's label (the larger patch where two meet); uint16, patches past 65535 share label 65535.
  Volume unseen_volume() const;
  // Cumulative coverage in percent of the wall's area after each frame of `frames`.
  std::vector<double> cumulative_percent() const;
};

// The JSON text of a record: the summary (wall area, seen area, percent), per frame the cumulative coverage, the
// patches of at least min_patch_mm2, and everything merge needs. A function of the record alone, so a merged
// record writes the single run's text.
std::string coverage_json(const CoverageRecord& record);
// Throws InputError(path) on anything malformed (and on a grid whose label volume would not fit in memory).
CoverageRecord read_coverage(const std::string& path);
CoverageRecord parse_coverage(const nlohmann::json& j, const std::string& path);
// The union of shards of one sequence: the same wall, limits and path; each cell's earliest frame. Throws
// InputError naming the file that does not match the first, or that repeats a frame.
CoverageRecord merge_coverage(const std::vector<CoverageRecord>& shards, const std::vector<std::string>& paths);

}  // namespace ve
