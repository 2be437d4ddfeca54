// What every segmentation format shares: the Segmentation invariants, label maps with names, choosing a reader,
// selecting, placing on the scan's grid and flattening for the scene.
#include "io/segmentation_io.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>

#include "io/json_util.h"
#include "io/segment_colors.h"
#include "io/segmentation_detail.h"
#include "io/volume_io_detail.h"

namespace ve {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------------- Segmentation

const Grid& Segmentation::grid() const {
  if (layers.empty()) throw std::logic_error("Segmentation::grid(): no layer");
  return layers.front().grid();
}

Volume Segmentation::mask(std::size_t s) const {
  const Segment& seg = segments.at(s);
  const Volume& layer = layers.at(static_cast<std::size_t>(seg.layer));
  Volume out(layer.grid(), ScalarType::UInt8);
  uint8_t* dst = out.data<uint8_t>();
  visit_scalars(layer, [&](const auto* p) {
    const int64_t n = layer.grid().voxel_count();
    for (int64_t i = 0; i < n; ++i) dst[i] = static_cast<uint32_t>(p[i]) == seg.label ? 1 : 0;
  });
  return out;
}

std::vector<int64_t> Segmentation::voxel_counts() const {
  std::vector<int64_t> out(segments.size(), 0);
  for (std::size_t l = 0; l < layers.size(); ++l) {
    // One pass a layer, however many segments it holds.
    std::vector<int64_t> histogram(65536, 0);
    visit_scalars(layers[l], [&](const auto* p) {
      const int64_t n = layers[l].grid().voxel_count();
      for (int64_t i = 0; i < n; ++i) ++histogram[static_cast<std::size_t>(p[i]) & 0xFFFF];
    });
    for (std::size_t s = 0; s < segments.size(); ++s)
      if (static_cast<std::size_t>(segments[s].layer) == l && segments[s].label > 0)
        out[s] = histogram[segments[s].label & 0xFFFF];
  }
  return out;
}

int64_t Segmentation::voxel_count(std::size_t s) const {
  const Segment& seg = segments.at(s);
  const Volume& layer = layers.at(static_cast<std::size_t>(seg.layer));
  return visit_scalars(layer, [&](const auto* p) {
    return static_cast<int64_t>(std::count_if(p, p + layer.grid().voxel_count(),
                                              [&](auto v) { return static_cast<uint32_t>(v) == seg.label; }));
  });
}

namespace io {

ScalarType label_type(uint32_t max_label) { return max_label <= 255 ? ScalarType::UInt8 : ScalarType::UInt16; }

LabelVolume to_label_volume(const Volume& v, const std::string& path) {
  LabelVolume out;
  out.counts.assign(kMaxLabel + 1, 0);
  const int64_t n = v.grid().voxel_count();
  visit_scalars(v, [&](const auto* p) {
    for (int64_t i = 0; i < n; ++i) {
      const double x = static_cast<double>(p[i]);
      if (!(x >= 0 && x <= kMaxLabel) || x != std::floor(x))
        throw InputError(path, "voxel " + std::to_string(i) + " holds " + std::to_string(x) +
                                   ": a label map holds whole numbers from 0 to 65535");
      ++out.counts[static_cast<std::size_t>(x)];
    }
  });
  uint32_t max_label = 0;
  for (uint32_t l = 1; l <= kMaxLabel; ++l)
    if (out.counts[l] > 0) max_label = l;
  const ScalarType type = label_type(max_label);
  out.labels = v.type() == type ? v : v.converted(type);
  return out;
}

void check_segmentation(const Segmentation& seg, const std::string& path) {
  if (seg.layers.empty()) throw InputError(path, "a segmentation needs at least one layer");
  for (const Volume& l : seg.layers) {
    if (l.type() != ScalarType::UInt8 && l.type() != ScalarType::UInt16)
      throw InputError(path, std::string("a segmentation layer must be uint8 or uint16, not ") + scalar_name(l.type()));
    if (l.grid().size != seg.layers[0].grid().size || !l.grid().same_geometry(seg.layers[0].grid()))
      throw InputError(path, "the segmentation's layers lie on different grids");
  }
  std::set<std::pair<int, uint32_t>> used;
  for (const Segment& s : seg.segments) {
    const std::string who = "segment '" + shown_text(s.name) + "'";
    if (s.layer < 0 || static_cast<std::size_t>(s.layer) >= seg.layers.size())
      throw InputError(path, who + " is in layer " + std::to_string(s.layer) + " of " +
                                 std::to_string(seg.layers.size()));
    const uint32_t top = seg.layers[static_cast<std::size_t>(s.layer)].type() == ScalarType::UInt8 ? 255 : kMaxLabel;
    if (s.label < 1 || s.label > top)
      throw InputError(path, who + " has label " + std::to_string(s.label) + ", outside 1.." + std::to_string(top));
    if (!used.insert({s.layer, s.label}).second)
      throw InputError(path, who + " shares label " + std::to_string(s.label) + " of layer " +
                                 std::to_string(s.layer) + " with another segment");
  }
}

std::string shown_text(const std::string& text, std::size_t max) {
  std::string s = text.substr(0, max);
  for (char& c : s)
    if (static_cast<unsigned char>(c) < 0x20) c = '?';
  return text.size() > max ? s + "..." : s;
}

std::string list_names(const std::vector<std::string>& names, std::size_t shown) {
  std::string out;
  for (std::size_t i = 0; i < names.size() && i < shown; ++i) out += (i ? ", " : "") + shown_text(names[i], 40);
  if (names.size() > shown) out += " and " + std::to_string(names.size() - shown) + " more";
  return out.empty() ? "none" : out;
}

namespace {

// Segments from the labels present in `lv`, named by `table`. `strict`: a table label no voxel carries is an error
// of `table_path` (a names JSON says what the user expects); otherwise it is left out with a warning (a class
// list, such as TotalSegmentator's, names every class whether or not the scan shows it).
Segmentation segments_from_labels(LabelVolume lv, const std::vector<LabelName>& table, bool strict,
                                  const std::string& table_path, const std::string& path) {
  Segmentation seg;
  std::map<uint32_t, const LabelName*> named;
  for (const LabelName& t : table) named[t.label] = &t;
  std::vector<std::string> absent, unnamed;
  for (const auto& [label, entry] : named) {
    if (lv.counts[label] > 0) continue;
    if (strict)
      throw InputError(table_path, "names label " + std::to_string(label) + " ('" + shown_text(entry->name) +
                                       "'), which no voxel of " + path + " holds");
    absent.push_back(entry->name);
  }
  for (uint32_t label = 1; label <= kMaxLabel; ++label) {
    if (lv.counts[label] == 0) continue;
    Segment s;
    s.label = label;
    s.id = "Segment_" + std::to_string(label);
    const auto it = named.find(label);
    if (it != named.end()) {
      s.name = it->second->name;
      s.color = it->second->has_color ? it->second->color : segment_color(s.name);
      s.color_auto_generated = !it->second->has_color;
    } else {
      s.name = "label " + std::to_string(label);
      s.name_auto_generated = true;
      s.color = segment_color(s.name);
      s.color_auto_generated = true;
      unnamed.push_back(std::to_string(label));
    }
    seg.segments.push_back(std::move(s));
  }
  if (!absent.empty())
    seg.warnings.push_back(std::to_string(absent.size()) + " named labels have no voxel and were left out: " +
                           list_names(absent));
  if (!table.empty() && !unnamed.empty())
    seg.warnings.push_back(std::to_string(unnamed.size()) + " label values have no name and are called 'label N': " +
                           list_names(unnamed));
  seg.layers.push_back(std::move(lv.labels));
  return seg;
}

}  // namespace

}  // namespace io

// ---------------------------------------------------------------------------------------------- label maps

std::vector<LabelName> read_label_names(const std::string& path) {
  const nlohmann::json doc = read_json_file(path);
  std::vector<LabelName> out;
  const auto label_of = [&](const nlohmann::json& v, const std::string& where) -> uint32_t {
    if (!v.is_number_integer() || v.get<int64_t>() < 1 || v.get<int64_t>() > io::kMaxLabel)
      throw InputError(path, where + ": a label is an integer from 1 to 65535");
    return static_cast<uint32_t>(v.get<int64_t>());
  };
  const auto name_of = [&](const nlohmann::json& v, const std::string& where) {
    if (!v.is_string() || v.get<std::string>().empty())
      throw InputError(path, where + ": a name is a non-empty string");
    return v.get<std::string>();
  };
  if (!doc.is_object()) throw InputError(path, "a names file is a JSON object");
  if (doc.contains("labels")) {
    json_reject_unknown_keys(doc, {"labels"}, path, "");
    const nlohmann::json& list = doc["labels"];
    if (!list.is_array()) throw InputError(path, "\"labels\" must be an array");
    for (std::size_t i = 0; i < list.size(); ++i) {
      const std::string where = "labels[" + std::to_string(i) + "]";
      const nlohmann::json& e = list[i];
      if (!e.is_object()) throw InputError(path, where + " must be an object");
      // What merge and import write beside their labels reads back: their extra keys are known here.
      json_reject_unknown_keys(e, {"label", "name", "color", "id", "layer", "voxels", "source", "source_label",
                                   "source_layer", "overlapped_by_earlier"},
                               path, where);
      LabelName n;
      n.label = label_of(json_require(e, "label", path, where), where + ".label");
      n.name = name_of(json_require(e, "name", path, where), where + ".name");
      if (e.contains("color")) {
        const auto c = json_vec3(e, "color", path, where);
        for (double x : c)
          if (x < 0 || x > 1) throw InputError(path, where + ".color: components lie in [0, 1]");
        n.color = {static_cast<float>(c[0]), static_cast<float>(c[1]), static_cast<float>(c[2])};
        n.has_color = true;
      }
      out.push_back(std::move(n));
    }
  } else {
    for (const auto& item : doc.items()) {
      if (item.key() == "description") continue;
      const std::string& k = item.key();
      const auto v = io::parse_int(k);
      if (!v || k.empty() || !std::isdigit(static_cast<unsigned char>(k[0])))
        throw InputError(path, "key '" + io::shown_text(k) + "' is no label: give {\"1\": \"aorta\", ...} or " +
                                   "{\"labels\": [{\"label\": 1, \"name\": \"aorta\"}]}");
      LabelName n;
      n.label = label_of(nlohmann::json(*v), "\"" + k + "\"");
      n.name = name_of(item.value(), "\"" + k + "\"");
      out.push_back(std::move(n));
    }
  }
  std::set<uint32_t> seen;
  for (const LabelName& n : out)
    if (!seen.insert(n.label).second) throw InputError(path, "label " + std::to_string(n.label) + " is named twice");
  return out;
}

Segmentation read_label_map(const std::string& path, const std::string& names_json, const ReadOptions& options) {
  std::vector<LabelName> table;
  Volume v;
  bool from_header = false;
  if (!names_json.empty()) {
    table = read_label_names(names_json);
    v = read_volume(path, options);
  } else if (io::is_nifti_file(path)) {
    io::NiftiContents c = io::read_nifti_contents(path, options);
    if (const io::NiftiExtension* e = io::find_label_table(c.extensions)) {
      table = io::parse_caret_label_table(e->data, path);
      from_header = true;
    }
    v = std::move(c.volume);
  } else {
    v = read_volume(path, options);
  }
  Segmentation seg = io::segments_from_labels(io::to_label_volume(v, path), table, !names_json.empty(),
                                              names_json.empty() ? path : names_json, path);
  seg.source_format = from_header ? "nifti-label-table" : "label-map";
  return seg;
}

Segmentation read_multilabel_nifti(const std::string& path, const ReadOptions& options) {
  io::NiftiContents c = io::read_nifti_contents(path, options);
  std::vector<LabelName> table;
  const io::NiftiExtension* e = io::find_label_table(c.extensions);
  if (e) table = io::parse_caret_label_table(e->data, path);
  Segmentation seg = io::segments_from_labels(io::to_label_volume(c.volume, path), table, false, path, path);
  if (!e) seg.warnings.push_back("no label table in the NIfTI header extensions: segments are called 'label N'");
  seg.source_format = "totalsegmentator-multilabel";
  return seg;
}

// ---------------------------------------------------------------------------------------------- choosing

Segmentation read_segmentation(const std::string& path, const SegmentationReadOptions& options) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) {
    if (options.multilabel || !options.names_json.empty())
      throw UsageError(path + " is a folder of masks named by their files: --ml and --names do not apply");
    return read_totalsegmentator_folder(path, options.structures, options.volume);
  }
  if (!fs::exists(path, ec)) throw InputError(path, "no such file or folder");
  if (options.multilabel && !options.names_json.empty())
    throw UsageError("--ml takes the names from the file's header: give --names only with a plain label map");
  Segmentation seg;
  if (options.multilabel) {
    seg = read_multilabel_nifti(path, options.volume);
  } else if (io::has_slicer_segment_keys(path)) {
    if (!options.names_json.empty())
      throw UsageError(path + " names its segments itself (Slicer's Segment<N>_Name): --names does not apply");
    seg = read_slicer_segmentation(path, options.volume);
  } else {
    seg = read_label_map(path, options.names_json, options.volume);
  }
  if (!options.structures.empty()) seg = select_segments(seg, options.structures, path);
  return seg;
}

Segmentation select_segments(const Segmentation& seg, const std::vector<std::string>& names, const std::string& path) {
  std::vector<std::size_t> picked;
  for (const std::string& name : names) {
    std::size_t hit = 0;
    while (hit < seg.segments.size() && seg.segments[hit].name != name) ++hit;
    if (hit == seg.segments.size()) {
      std::vector<std::string> have;
      for (const Segment& s : seg.segments) have.push_back(s.name);
      throw InputError(path, "has no segment named '" + io::shown_text(name) + "' (it has " + io::list_names(have) +
                                 ")");
    }
    if (std::find(picked.begin(), picked.end(), hit) != picked.end())
      throw UsageError("'" + name + "' is picked twice");
    picked.push_back(hit);
  }
  Segmentation out;
  out.source_format = seg.source_format;
  out.warnings = seg.warnings;
  // Voxels of the segments left out are cleared, so every voxel still belongs to a segment.
  for (std::size_t index = 0; index < seg.layers.size(); ++index) {
    const Volume& layer = seg.layers[index];
    std::vector<uint8_t> keep(io::kMaxLabel + 1, 0);
    for (std::size_t s : picked)
      if (static_cast<std::size_t>(seg.segments[s].layer) == index) keep[seg.segments[s].label] = 1;
    Volume l(layer.grid(), layer.type());
    visit_scalars(layer, [&](const auto* src) {
      visit_scalars(l, [&](auto* dst) {
        using D = std::remove_pointer_t<decltype(dst)>;
        for (int64_t i = 0; i < layer.grid().voxel_count(); ++i)
          dst[i] = keep[static_cast<std::size_t>(src[i])] ? static_cast<D>(src[i]) : D{0};
      });
    });
    out.layers.push_back(std::move(l));
  }
  for (std::size_t s : picked) out.segments.push_back(seg.segments[s]);
  return out;
}

Segmentation on_grid(const Segmentation& seg, const Grid& reference, const std::string& path) {
  const Grid& g = seg.grid();
  Segmentation out = seg;
  if (g.size == reference.size && g.same_geometry(reference)) {
    // The scan's own numbers, so that later checks against it are exact.
    for (Volume& l : out.layers) l.grid() = reference;
    return out;
  }
  const auto other_grid = [&] {
    return InputError(path, "lies on another grid (" + g.describe() + ") than the scan (" + reference.describe() +
                                "): resample it onto the scan first");
  };
  for (int a = 0; a < 3; ++a)
    if (std::abs(g.spacing[a] - reference.spacing[a]) > 1e-4 * reference.spacing[a]) throw other_grid();
  for (int i = 0; i < 9; ++i)
    if (std::abs(g.direction[i] - reference.direction[i]) > 1e-4) throw other_grid();
  // A box of the scan's lattice: its first voxel sits on a voxel of the scan.
  const Vec3 at = reference.world_to_index(g.origin);
  std::array<int64_t, 3> offset{};
  for (int a = 0; a < 3; ++a) {
    offset[a] = std::llround(at[a]);
    if (std::abs(at[a] - static_cast<double>(offset[a])) > 1e-3) throw other_grid();
  }
  out.layers.clear();
  for (const Volume& layer : seg.layers) {
    Volume l(reference, layer.type());
    visit_scalars(layer, [&](const auto* src) {
      auto* dst = l.data<std::remove_const_t<std::remove_pointer_t<decltype(src)>>>();
      for (int64_t k = 0; k < g.size[2]; ++k)
        for (int64_t j = 0; j < g.size[1]; ++j)
          for (int64_t i = 0; i < g.size[0]; ++i) {
            const auto v = src[g.linear_index(i, j, k)];
            if (v == 0) continue;
            const int64_t x = i + offset[0], y = j + offset[1], z = k + offset[2];
            if (x < 0 || y < 0 || z < 0 || x >= reference.size[0] || y >= reference.size[1] || z >= reference.size[2])
              throw InputError(path, "has segment voxels outside the scan (" + reference.describe() + ")");
            dst[reference.linear_index(x, y, z)] = v;
          }
    });
    out.layers.push_back(std::move(l));
  }
  return out;
}

FlatSegmentation flatten(const Segmentation& seg) {
  io::check_segmentation(seg, "");
  const std::size_t n = seg.segments.size();
  if (n > io::kMaxLabel) throw InputError("", "more than 65535 segments do not fit one label volume");
  // Their own labels when these are distinct, as a TotalSegmentator class or a Slicer label value means something.
  std::set<uint32_t> distinct;
  for (const Segment& s : seg.segments) distinct.insert(s.label);
  const bool keep_labels = distinct.size() == n;
  FlatSegmentation out;
  out.overlapped.assign(n, 0);
  std::vector<uint32_t> new_label(n);
  uint32_t max_label = 0;
  for (std::size_t s = 0; s < n; ++s) {
    new_label[s] = keep_labels ? seg.segments[s].label : static_cast<uint32_t>(s + 1);
    max_label = std::max(max_label, new_label[s]);
  }
  Volume labels(seg.grid(), io::label_type(max_label));
  std::vector<int32_t> owner(io::kMaxLabel + 1, -1);  // output label -> segment
  for (std::size_t s = 0; s < n; ++s) owner[new_label[s]] = static_cast<int32_t>(s);
  for (std::size_t l = 0; l < seg.layers.size(); ++l) {
    std::vector<int32_t> segment_of(io::kMaxLabel + 1, -1);
    for (std::size_t s = 0; s < n; ++s)
      if (static_cast<std::size_t>(seg.segments[s].layer) == l)
        segment_of[seg.segments[s].label] = static_cast<int32_t>(s);
    visit_scalars(seg.layers[l], [&](const auto* src) {
      visit_scalars(labels, [&](auto* dst) {
        using D = std::remove_pointer_t<decltype(dst)>;
        for (int64_t i = 0; i < labels.grid().voxel_count(); ++i) {
          const int32_t s = segment_of[static_cast<std::size_t>(src[i])];
          if (s < 0) continue;
          if (dst[i] == 0) {
            dst[i] = static_cast<D>(new_label[static_cast<std::size_t>(s)]);
            continue;
          }
          // The earlier segment keeps the voxel; the later one counts it as lost.
          const int32_t held = owner[dst[i]];
          if (s < held) {
            dst[i] = static_cast<D>(new_label[static_cast<std::size_t>(s)]);
            ++out.overlapped[static_cast<std::size_t>(held)];
          } else {
            ++out.overlapped[static_cast<std::size_t>(s)];
          }
        }
      });
    });
  }
  out.segmentation.layers.push_back(std::move(labels));
  out.segmentation.source_format = seg.source_format;
  out.segmentation.warnings = seg.warnings;
  for (std::size_t s = 0; s < n; ++s) {
    Segment e = seg.segments[s];
    e.layer = 0;
    e.label = new_label[s];
    out.segmentation.segments.push_back(std::move(e));
  }
  return out;
}

// ---------------------------------------------------------------------------------------------- writing

bool is_slicer_segmentation_path(const std::string& path) {
  const std::string name = io::lower(fs::path(path).filename().string());
  return name.size() > 9 && name.compare(name.size() - 9, 9, ".seg.nrrd") == 0;
}

void write_segmentation(const Segmentation& seg, const std::string& path) {
  if (is_slicer_segmentation_path(path)) return write_slicer_segmentation(seg, path);
  if (seg.layers.size() == 1) {
    io::check_segmentation(seg, path);
    return write_volume(seg.layers[0], path);
  }
  write_volume(flatten(seg).segmentation.layers[0], path);
}

nlohmann::json segments_json(const Segmentation& seg) {
  nlohmann::json list = nlohmann::json::array();
  const std::vector<int64_t> voxels = seg.voxel_counts();
  for (std::size_t s = 0; s < seg.segments.size(); ++s) {
    const Segment& e = seg.segments[s];
    // Six decimals, as Slicer writes colours: the float's binary tail says nothing.
    nlohmann::json color = nlohmann::json::array();
    for (float c : e.color) color.push_back(std::round(static_cast<double>(c) * 1e6) / 1e6);
    nlohmann::json j = {{"label", e.label}, {"name", e.name}, {"color", color}, {"id", e.id},
                        {"voxels", voxels[s]}};
    if (seg.layers.size() > 1) j["layer"] = e.layer;
    list.push_back(std::move(j));
  }
  return {{"labels", list}};
}

}  // namespace ve
