#include "octree/object_field.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>

#include "core/error.h"
#include "io/json_util.h"
#include "io/volume_io.h"

namespace ve {

const char* field_kind_name(FieldKind kind) {
  switch (kind) {
    case FieldKind::Masked: return "masked";
    case FieldKind::Lifted: return "lifted";
    case FieldKind::Volume: return "volume";
  }
  return "?";
}

std::vector<ObjectField> read_object_fields(const std::string& path, const Grid& scan_grid) {
  const nlohmann::json doc = read_json_file(path);
  json_reject_unknown_keys(doc, {"objects"}, path, "");
  const auto& list = json_require(doc, "objects", path);
  if (!list.is_array() || list.empty()) throw InputError(path, "\"objects\" must be a non-empty array");
  if (list.size() > 65535) throw InputError(path, "too many objects");
  std::vector<ObjectField> out;
  std::set<uint32_t> seen;
  for (std::size_t i = 0; i < list.size(); ++i) {
    const auto& e = list[i];
    const std::string where = "objects[" + std::to_string(i) + "]";
    if (!e.is_object()) throw InputError(path, where + " must be an object");
    json_reject_unknown_keys(e, {"label", "name", "field", "offset", "file", "outside", "floor"}, path, where);
    ObjectField f;
    const double label = json_number(e, "label", path, where);
    if (label < 1 || label > 65535 || label != std::floor(label))
      throw InputError(path, where + ".label must be an integer from 1 to 65535");
    f.label = static_cast<uint32_t>(label);
    if (!seen.insert(f.label).second) throw InputError(path, where + ": label " + std::to_string(f.label) + " twice");
    f.name = e.contains("name") ? json_string(e, "name", path, where) : "object " + std::to_string(f.label);
    const std::string kind = e.contains("field") ? json_string(e, "field", path, where) : "masked";
    if (kind == "masked") {
      f.kind = FieldKind::Masked;
    } else if (kind == "lifted") {
      f.kind = FieldKind::Lifted;
      f.offset = json_number(e, "offset", path, where);
    } else if (kind == "volume") {
      f.kind = FieldKind::Volume;
      std::filesystem::path file = json_string(e, "file", path, where);
      if (file.is_relative()) file = std::filesystem::path(path).parent_path() / file;
      const Volume v = naming_the_referring_file(path, where + ".file", [&] {
        Volume read = read_volume(file.string());
        const Grid& g = read.grid();
        // The field must sit on the scan's lattice: same spacing and direction, origin on a voxel of the scan.
        Grid probe = scan_grid;
        const Vec3 o = scan_grid.world_to_index(g.origin);
        for (int a = 0; a < 3; ++a) {
          const double r = std::round(o[a]);
          if (std::abs(o[a] - r) > 1e-3)
            throw InputError(file.string(), "field origin is not on a voxel of the scan grid");
          f.box_origin[a] = static_cast<int64_t>(r);
          if (f.box_origin[a] < 0 || f.box_origin[a] + g.size[a] > scan_grid.size[a])
            throw InputError(file.string(), "field box lies outside the scan grid");
        }
        probe.size = g.size;
        probe.origin = g.origin;
        if (!probe.same_geometry(g))
          throw InputError(file.string(), "field spacing or direction differs from the scan's");
        return read;
      });
      f.field = v.type() == ScalarType::Float32 ? v : v.converted(ScalarType::Float32);
      f.outside = static_cast<float>(f.field.value_range().first);
      if (e.contains("outside")) f.outside = static_cast<float>(json_number(e, "outside", path, where));
    } else {
      throw InputError(path, where + ".field must be masked, lifted or volume, not \"" + kind + "\"");
    }
    if (e.contains("floor")) {
      f.floor = json_number(e, "floor", path, where);
      f.floor_given = true;
    }
    out.push_back(std::move(f));
  }
  return out;
}

std::vector<ObjectField> default_object_fields(const Volume& labels) {
  std::vector<char> present(65536, 0);
  const int64_t n = labels.grid().voxel_count();
  visit_scalars(labels, [&](const auto* p) {
    for (int64_t i = 0; i < n; ++i) {
      const double v = static_cast<double>(p[i]);
      if (v >= 1 && v <= 65535) present[static_cast<std::size_t>(v)] = 1;
    }
  });
  std::vector<ObjectField> out;
  for (uint32_t l = 1; l < 65536; ++l)
    if (present[l]) {
      ObjectField f;
      f.label = l;
      f.name = "object " + std::to_string(l);
      out.push_back(std::move(f));
    }
  return out;
}

}  // namespace ve
