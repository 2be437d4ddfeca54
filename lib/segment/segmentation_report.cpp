#include "segment/segmentation_report.h"

#include <sys/resource.h>

#include <algorithm>
#include <ctime>

#include "io/atomic_file.h"
#include "core/error.h"

namespace ve {

namespace {

template <class L>
std::vector<LabelStats> stats_impl(const L* p, const Grid& grid) {
  std::vector<LabelStats> by_label;
  std::vector<int32_t> slot;  // label -> index in by_label, grown on demand
  const int64_t nx = grid.size[0], ny = grid.size[1], nz = grid.size[2];
  int64_t v = 0;
  for (int64_t k = 0; k < nz; ++k)
    for (int64_t j = 0; j < ny; ++j)
      for (int64_t i = 0; i < nx; ++i, ++v) {
        const auto l = static_cast<int64_t>(p[v]);
        if (l <= 0) continue;
        if (static_cast<std::size_t>(l) >= slot.size()) slot.resize(static_cast<std::size_t>(l) + 1, -1);
        int32_t& s = slot[static_cast<std::size_t>(l)];
        if (s < 0) {
          s = static_cast<int32_t>(by_label.size());
          LabelStats st;
          st.label = static_cast<uint32_t>(l);
          st.box_min = {i, j, k};
          st.box_max = {i, j, k};
          by_label.push_back(st);
        }
        LabelStats& st = by_label[static_cast<std::size_t>(s)];
        ++st.voxels;
        st.box_min = {std::min(st.box_min[0], i), std::min(st.box_min[1], j), std::min(st.box_min[2], k)};
        st.box_max = {std::max(st.box_max[0], i), std::max(st.box_max[1], j), std::max(st.box_max[2], k)};
      }
  const double voxel_ml = grid.spacing[0] * grid.spacing[1] * grid.spacing[2] / 1000.0;
  for (auto& s : by_label) s.volume_ml = static_cast<double>(s.voxels) * voxel_ml;
  std::sort(by_label.begin(), by_label.end(), [](const auto& a, const auto& b) { return a.label < b.label; });
  return by_label;
}

}  // namespace

std::vector<LabelStats> label_statistics(const std::vector<uint16_t>& labels, const Grid& grid) {
  return stats_impl(labels.data(), grid);
}

std::vector<LabelStats> label_statistics(const Volume& labels) {
  if (is_float(labels.type())) throw std::invalid_argument("label_statistics: float volume");
  return visit_scalars(labels, [&](const auto* p) { return stats_impl(p, labels.grid()); });
}

nlohmann::json label_json(const LabelStats& s, const Grid& grid) {
  auto ijk = [](const std::array<int64_t, 3>& a) { return nlohmann::json::array({a[0], a[1], a[2]}); };
  const Vec3 w0 = grid.index_to_world({double(s.box_min[0]), double(s.box_min[1]), double(s.box_min[2])});
  const Vec3 w1 = grid.index_to_world({double(s.box_max[0]), double(s.box_max[1]), double(s.box_max[2])});
  nlohmann::json lo = nlohmann::json::array(), hi = nlohmann::json::array();
  for (int a = 0; a < 3; ++a) {
    lo.push_back(std::min(w0[a], w1[a]));
    hi.push_back(std::max(w0[a], w1[a]));
  }
  return {{"label", s.label},
          {"voxels", s.voxels},
          {"volume_ml", s.volume_ml},
          {"bounding_box", {{"index_min", ijk(s.box_min)}, {"index_max", ijk(s.box_max)}, {"world_min", lo},
                            {"world_max", hi}}}};
}

Volume label_volume(const std::vector<uint16_t>& labels, const Grid& grid) {
  uint16_t mx = 0;
  for (uint16_t l : labels) mx = std::max(mx, l);
  if (mx <= 255) {
    Volume out(grid, ScalarType::UInt8);
    uint8_t* d = out.data<uint8_t>();
    for (std::size_t i = 0; i < labels.size(); ++i) d[i] = static_cast<uint8_t>(labels[i]);
    return out;
  }
  Volume out(grid, ScalarType::UInt16);
  std::copy(labels.begin(), labels.end(), out.data<uint16_t>());
  return out;
}

Volume label_volume(const std::vector<uint32_t>& labels, const Grid& grid, uint32_t max_label) {
  if (max_label > 65535) throw std::invalid_argument("label_volume: more than 65535 labels");
  if (max_label <= 255) {
    Volume out(grid, ScalarType::UInt8);
    uint8_t* d = out.data<uint8_t>();
    for (std::size_t i = 0; i < labels.size(); ++i) d[i] = static_cast<uint8_t>(labels[i]);
    return out;
  }
  Volume out(grid, ScalarType::UInt16);
  uint16_t* d = out.data<uint16_t>();
  for (std::size_t i = 0; i < labels.size(); ++i) d[i] = static_cast<uint16_t>(labels[i]);
  return out;
}

static double cpu_seconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

double peak_memory_mib() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_maxrss) / 1024.0;  // Linux reports kilobytes
}

RunClock::RunClock() : start_(std::chrono::steady_clock::now()), cpu_start_(cpu_seconds()) {}

double RunClock::wall_seconds() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

nlohmann::json RunClock::json() const {
  return {{"wall_seconds", wall_seconds()}, {"cpu_seconds", cpu_seconds() - cpu_start_},
          {"peak_memory_mib", peak_memory_mib()}};
}

double dice(const Volume& x, uint32_t a, const Volume& y, uint32_t b) {
  if (!x.grid().same_geometry(y.grid())) throw std::invalid_argument("dice: volumes on different grids");
  const int64_t n = x.grid().voxel_count();
  int64_t na = 0, nb = 0, both = 0;
  for (int64_t i = 0; i < n; ++i) {
    const bool in_a = static_cast<uint32_t>(x.value(i)) == a, in_b = static_cast<uint32_t>(y.value(i)) == b;
    na += in_a;
    nb += in_b;
    both += in_a && in_b;
  }
  return na + nb > 0 ? 2.0 * static_cast<double>(both) / static_cast<double>(na + nb) : 1.0;
}

double dice(const std::vector<uint16_t>& x, uint32_t a, const std::vector<uint8_t>& mask) {
  int64_t na = 0, nb = 0, both = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const bool in_a = x[i] == a, in_b = mask[i] != 0;
    na += in_a;
    nb += in_b;
    both += in_a && in_b;
  }
  return na + nb > 0 ? 2.0 * static_cast<double>(both) / static_cast<double>(na + nb) : 1.0;
}

void write_report(const std::string& path, const nlohmann::json& report) {
  write_file_atomically(path, report.dump(2) + "\n");
}

}  // namespace ve
