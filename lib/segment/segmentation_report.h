// What every vesegment run reports (--report): per object its size, volume and box, plus the run's time and peak
// memory, so that segmentations can be compared and budgets checked.
#pragma once
#include <array>
#include <chrono>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/volume.h"

namespace ve {

struct LabelStats {
  uint32_t label = 0;
  int64_t voxels = 0;
  double volume_ml = 0;
  std::array<int64_t, 3> box_min{0, 0, 0}, box_max{0, 0, 0};  // voxel indices, inclusive
};

// Every non-zero label present, ascending.
std::vector<LabelStats> label_statistics(const std::vector<uint16_t>& labels, const Grid& grid);
std::vector<LabelStats> label_statistics(const Volume& labels);

// {"label", "voxels", "volume_ml", "bounding_box": {"index_min", "index_max", "world_min", "world_max"}}; the
// world box spans the voxel centres of the index box (LPS mm).
nlohmann::json label_json(const LabelStats& s, const Grid& grid);

// The smallest label type that holds `max_label`: uint8 up to 255, else uint16.
Volume label_volume(const std::vector<uint16_t>& labels, const Grid& grid);
Volume label_volume(const std::vector<uint32_t>& labels, const Grid& grid, uint32_t max_label);

// Wall and CPU time since construction and the process's peak resident memory (getrusage).
class RunClock {
 public:
  RunClock();
  nlohmann::json json() const;  // {"wall_seconds", "cpu_seconds", "peak_memory_mib"}
  double wall_seconds() const;

 private:
  std::chrono::steady_clock::time_point start_;
  double cpu_start_;
};
double peak_memory_mib();

// Dice = 2|A and B| / (|A| + |B|) between label `a` of one volume and label `b` of another on the same grid.
double dice(const Volume& x, uint32_t a, const Volume& y, uint32_t b);
double dice(const std::vector<uint16_t>& x, uint32_t a, const std::vector<uint8_t>& mask);

// Writes the report atomically as indented JSON.
void write_report(const std::string& path, const nlohmann::json& report);

}  // namespace ve
