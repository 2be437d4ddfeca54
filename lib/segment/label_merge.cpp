#include "segment/label_merge.h"

#include <algorithm>
#include <cctype>
#include <cmath>

#include "core/error.h"
#include "io/segment_colors.h"

namespace ve {

MergeSource parse_merge_source(const std::string& argument) {
  MergeSource s;
  const auto colon = argument.rfind(':');
  const std::string tail = colon == std::string::npos ? "" : argument.substr(colon + 1);
  // A colon followed by anything but digits belongs to the path.
  if (colon == std::string::npos || tail.empty() ||
      !std::all_of(tail.begin(), tail.end(), [](unsigned char c) { return std::isdigit(c); })) {
    if (colon != std::string::npos && colon + 1 == argument.size())
      throw UsageError(argument + ": a label must follow the colon (file.nrrd:1)");
    s.path = argument;
    return s;
  }
  s.path = argument.substr(0, colon);
  if (s.path.empty()) throw UsageError(argument + ": no file before the label");
  if (tail.size() > 6 || std::stoul(tail) < 1 || std::stoul(tail) > 65535)
    throw UsageError(argument + ": the label must be an integer from 1 to 65535");
  s.label = static_cast<uint32_t>(std::stoul(tail));
  return s;
}

MergeResult merge_labels(const std::vector<MergeSource>& sources, const std::vector<const Volume*>& volumes,
                         const std::vector<std::string>& names) {
  if (sources.empty()) throw UsageError("merge needs at least one source");
  if (volumes.size() != sources.size()) throw std::logic_error("merge_labels: sources and volumes differ");
  if (!names.empty() && names.size() != sources.size())
    throw UsageError("--names gives " + std::to_string(names.size()) + " names for " +
                     std::to_string(sources.size()) + " sources");
  if (sources.size() > 65535) throw UsageError("at most 65535 sources");
  const Grid& grid = volumes[0]->grid();
  for (std::size_t s = 0; s < sources.size(); ++s) {
    if (!volumes[s]->grid().same_geometry(grid))
      throw InputError(sources[s].path, "lies on another grid (" + volumes[s]->grid().describe() + ") than " +
                                            sources[0].path + " (" + grid.describe() + ")");
    if (is_float(volumes[s]->type()))
      throw InputError(sources[s].path, std::string("is no label volume: its voxels are ") +
                                            scalar_name(volumes[s]->type()));
  }
  MergeResult r;
  const ScalarType type = sources.size() <= 255 ? ScalarType::UInt8 : ScalarType::UInt16;
  r.labels = Volume(grid, type);
  const int64_t n = grid.voxel_count();
  for (std::size_t s = 0; s < sources.size(); ++s) {
    MergedLabel e;
    e.label = static_cast<uint32_t>(s + 1);
    e.source = sources[s];
    e.name = names.empty() ? "object " + std::to_string(s + 1) : names[s];
    const uint32_t want = sources[s].label;
    visit_scalars(*volumes[s], [&](const auto* p) {
      visit_scalars(r.labels, [&](auto* out) {
        for (int64_t i = 0; i < n; ++i) {
          const auto v = static_cast<int64_t>(p[i]);
          if (want == 0 ? v == 0 : v != static_cast<int64_t>(want)) continue;
          if (out[i] != 0) {
            ++e.overlapped;
            continue;
          }
          out[i] = static_cast<std::remove_pointer_t<decltype(out)>>(e.label);
          ++e.voxels;
        }
      });
    });
    if (e.voxels + e.overlapped == 0)
      throw InputError(sources[s].path, want == 0 ? std::string("holds no labelled voxel")
                                                  : "holds no voxel with label " + std::to_string(want));
    r.entries.push_back(e);
  }
  return r;
}

std::string names_side_file(const std::string& output) {
  std::string base = output;
  for (const char* ext : {".seg.nrrd", ".nii.gz", ".nrrd", ".nii", ".mha", ".nhdr", ".mhd"}) {
    const std::string e(ext);
    if (base.size() > e.size() && base.compare(base.size() - e.size(), e.size(), e) == 0) {
      base.resize(base.size() - e.size());
      break;
    }
  }
  return base + ".json";
}

nlohmann::json merge_names_json(const MergeResult& result) {
  nlohmann::json labels = nlohmann::json::array();
  for (const auto& e : result.entries) {
    nlohmann::json color = nlohmann::json::array();
    for (float c : segment_color(e.name)) color.push_back(std::round(static_cast<double>(c) * 1e6) / 1e6);
    labels.push_back({{"label", e.label},
                      {"name", e.name},
                      {"color", color},
                      {"source", e.source.path},
                      {"source_label", e.source.label == 0 ? nlohmann::json("any") : nlohmann::json(e.source.label)},
                      {"voxels", e.voxels},
                      {"overlapped_by_earlier", e.overlapped}});
  }
  return {{"labels", labels}};
}

Segmentation merged_segmentation(const MergeResult& result, bool names_given) {
  Segmentation seg;
  seg.layers.push_back(result.labels);
  for (const auto& e : result.entries) {
    Segment s;
    s.id = "Segment_" + std::to_string(e.label);
    s.name = e.name;
    s.label = e.label;
    s.color = segment_color(e.name);
    s.color_auto_generated = true;
    s.name_auto_generated = !names_given;
    seg.segments.push_back(std::move(s));
  }
  return seg;
}

}  // namespace ve
