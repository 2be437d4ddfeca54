#include "segment/markers.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <sstream>

#include "core/huge_pages.h"
#include "core/error.h"
#include "io/json_util.h"

namespace ve {

static std::string point_text(const Vec3& p) {
  std::ostringstream s;
  s << "(" << p[0] << ", " << p[1] << ", " << p[2] << ")";
  return s.str();
}

MarkerSet parse_markers(const std::string& json_text, const std::string& file) {
  const nlohmann::json doc = parse_json_text(json_text, file);
  if (!doc.is_object()) throw InputError(file, "markers file must be a JSON object");
  json_reject_unknown_keys(doc, {"coordinates", "markers", "seeds"}, file, "");
  MarkerSet set;
  set.source = file;
  const std::string coords = json_string(doc, "coordinates", file, "");
  if (coords == "world")
    set.world = true;
  else if (coords != "index")
    throw InputError(file, "\"coordinates\" must be \"index\" or \"world\", not \"" + coords + "\"");
  const bool seeds = !doc.contains("markers") && doc.contains("seeds");
  const char* key = seeds ? "seeds" : "markers";
  const auto& list = json_require(doc, key, file, "");
  if (!list.is_array()) throw InputError(file, std::string("\"") + key + "\" must be an array");
  if (list.empty()) throw InputError(file, std::string("\"") + key + "\" is empty");
  for (std::size_t m = 0; m < list.size(); ++m) {
    const std::string where = std::string(key) + "[" + std::to_string(m) + "]";
    const auto& e = list[m];
    if (!e.is_object()) throw InputError(file, where + " must be an object");
    json_reject_unknown_keys(e, {"label", "point", "radius_mm"}, file, where);
    Marker mk;
    if (e.contains("label") || !seeds) {
      const double l = json_number(e, "label", file, where);
      if (l != std::floor(l) || l < 1 || l > 65534)
        throw InputError(file, where + ".label must be an integer from 1 to 65534");
      mk.label = static_cast<uint32_t>(l);
    }
    mk.point = json_vec3(e, "point", file, where);
    if (e.contains("radius_mm")) {
      mk.radius_mm = json_number(e, "radius_mm", file, where);
      if (mk.radius_mm < 0 || mk.radius_mm > 1000)
        throw InputError(file, where + ".radius_mm must be between 0 and 1000");
    }
    set.markers.push_back(mk);
  }
  return set;
}

MarkerSet read_markers(const std::string& path) {
  const nlohmann::json doc = read_json_file(path);
  return parse_markers(doc.dump(), path);
}

Vec3 marker_index(const MarkerSet& set, std::size_t m, const Grid& grid) {
  const Marker& mk = set.markers.at(m);
  const Vec3 ijk = set.world ? grid.world_to_index(mk.point) : mk.point;
  // Half a voxel of slack: a point on the outer face of a border voxel still names that voxel.
  for (int a = 0; a < 3; ++a)
    if (!(ijk[a] >= -0.5 && ijk[a] <= static_cast<double>(grid.size[a]) - 0.5))
      throw InputError(set.source, "marker " + std::to_string(m) + " (label " + std::to_string(mk.label) + ") at " +
                                       point_text(mk.point) + (set.world ? " mm" : "") +
                                       " lies outside the volume (" + grid.describe() + ")");
  return ijk;
}

int64_t marker_voxel(const MarkerSet& set, std::size_t m, const Grid& grid) {
  const Vec3 ijk = marker_index(set, m, grid);
  int64_t c[3];
  for (int a = 0; a < 3; ++a) c[a] = std::clamp<int64_t>(std::llround(ijk[a]), 0, grid.size[a] - 1);
  return grid.linear_index(c[0], c[1], c[2]);
}

PaintedMarkers paint_markers(const MarkerSet& set, const Grid& grid) {
  PaintedMarkers out;
  out.labels = huge_vector<uint16_t>(static_cast<std::size_t>(grid.voxel_count()));
  constexpr uint16_t kConflict = 0xFFFF;  // temporary: two labels claimed it (labels stop at 65534)
  const Mat3 m = grid.index_to_world_linear();
  std::vector<uint32_t> present;
  for (std::size_t i = 0; i < set.markers.size(); ++i) {
    const Marker& mk = set.markers[i];
    const Vec3 c = marker_index(set, i, grid);
    present.push_back(mk.label);
    auto claim = [&](int64_t v) {
      uint16_t& l = out.labels[static_cast<std::size_t>(v)];
      if (l == 0)
        l = static_cast<uint16_t>(mk.label);
      else if (l != mk.label)
        l = kConflict;
    };
    claim(marker_voxel(set, i, grid));
    if (mk.radius_mm <= 0) continue;
    int64_t lo[3], hi[3];
    for (int a = 0; a < 3; ++a) {
      const double reach = mk.radius_mm / grid.spacing[a] + 1;
      lo[a] = std::max<int64_t>(0, static_cast<int64_t>(std::floor(c[a] - reach)));
      hi[a] = std::min<int64_t>(grid.size[a] - 1, static_cast<int64_t>(std::ceil(c[a] + reach)));
    }
    const double r2 = mk.radius_mm * mk.radius_mm;
    for (int64_t k = lo[2]; k <= hi[2]; ++k)
      for (int64_t j = lo[1]; j <= hi[1]; ++j)
        for (int64_t ii = lo[0]; ii <= hi[0]; ++ii) {
          const double d[3] = {ii - c[0], j - c[1], k - c[2]};
          double w2 = 0;
          for (int r = 0; r < 3; ++r) {
            const double w = m[r * 3] * d[0] + m[r * 3 + 1] * d[1] + m[r * 3 + 2] * d[2];
            w2 += w * w;
          }
          if (w2 <= r2) claim(grid.linear_index(ii, j, k));
        }
  }
  for (auto& l : out.labels)
    if (l == kConflict) {
      l = 0;
      ++out.conflicts;
    }
  std::sort(present.begin(), present.end());
  present.erase(std::unique(present.begin(), present.end()), present.end());
  if (out.conflicts > 0) {  // a label whose every voxel another label also claims would vanish from the result
    std::vector<char> kept(65536, 0);
    for (uint16_t l : out.labels) kept[l] = 1;
    for (uint32_t p : present)
      if (!kept[p])
        throw InputError(set.source, "label " + std::to_string(p) + " keeps no marker voxel: another label's " +
                                         "markers claim all of them (" + std::to_string(out.conflicts) +
                                         " voxels claimed twice)");
  }
  out.present = present;
  return out;
}

PaintedMarkers markers_from_volume(const Volume& labels, const Grid& grid, const std::string& file) {
  if (!labels.grid().same_geometry(grid))
    throw InputError(file, "marker volume lies on another grid (" + labels.grid().describe() +
                               ") than the scan (" + grid.describe() + ")");
  if (is_float(labels.type())) throw InputError(file, "marker volume must hold integer labels, not " +
                                                          std::string(scalar_name(labels.type())));
  PaintedMarkers out;
  out.labels.resize(static_cast<std::size_t>(grid.voxel_count()));
  std::vector<char> seen(65536, 0);
  visit_scalars(labels, [&](const auto* p) {
    for (std::size_t i = 0; i < out.labels.size(); ++i) {
      const int64_t v = static_cast<int64_t>(p[i]);
      if (v < 0 || v > 65534)
        throw InputError(file, "marker volume holds the value " + std::to_string(v) + ": labels must be 0..65534");
      out.labels[i] = static_cast<uint16_t>(v);
      seen[static_cast<std::size_t>(v)] = 1;
    }
  });
  for (uint32_t l = 1; l < 65536; ++l)
    if (seen[l]) out.present.push_back(l);
  if (out.present.empty()) throw InputError(file, "marker volume holds no marker (every voxel is 0)");
  return out;
}

bool is_volume_path(const std::string& path) {
  auto ends = [&](const char* s) {
    const std::string e(s);
    return path.size() >= e.size() && std::equal(e.rbegin(), e.rend(), path.rbegin(),
                                                 [](char a, char b) { return a == std::tolower(b); });
  };
  return ends(".nrrd") || ends(".nhdr") || ends(".nii") || ends(".nii.gz") || ends(".mha") || ends(".mhd");
}

}  // namespace ve
