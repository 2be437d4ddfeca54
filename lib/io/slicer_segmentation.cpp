// 3D Slicer's segmentation file (.seg.nrrd), read and written as Slicer's vtkMRMLSegmentationStorageNode does:
// a NRRD whose voxels are label values, one 3D layer or several as the first axis of a 4D file, and one set of
// Segment<N>_* keys a segment saying which label of which layer it is, inside which extent, with its name and
// colour. The header is written as teem (through Slicer's vtkTeemNRRDWriter) writes it.
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <utility>

#include "io/gzip.h"
#include "io/segment_colors.h"
#include "io/segmentation_detail.h"
#include "io/segmentation_io.h"
#include "io/volume_io_detail.h"

namespace ve {

namespace {

using KeyValues = std::map<std::string, std::string>;

// Slicer puts overlapping segments in layers of their own, so a file may have as many layers as segments.
constexpr int64_t kMaxLayers = 65535;

std::string segment_key(std::size_t index, const char* field) {
  return "Segment" + std::to_string(index) + "_" + field;
}

const std::string* find_value(const KeyValues& kv, const std::string& key) {
  const auto it = kv.find(key);
  return it == kv.end() ? nullptr : &it->second;
}

std::vector<int64_t> parse_integers(const std::string& text, std::size_t count, const std::string& path,
                                    const std::string& key) {
  std::vector<int64_t> out;
  for (std::string_view w : io::split_words(text)) {
    const auto v = io::parse_int(w);
    if (!v) break;
    out.push_back(*v);
  }
  if (out.size() != count || io::split_words(text).size() != count)
    throw InputError(path, key + " is '" + io::shown_text(text) + "', not " + std::to_string(count) + " integers");
  return out;
}

// Slicer's Segment<N>_Extent: inclusive index ranges "i0 i1 j0 j1 k0 k1" in the file's voxels; a range whose end
// lies before its start is an empty segment.
struct Extent {
  int64_t lo[3] = {0, 0, 0}, hi[3] = {-1, -1, -1};
  bool empty() const { return hi[0] < lo[0] || hi[1] < lo[1] || hi[2] < lo[2]; }
  bool contains(int64_t i, int64_t j, int64_t k) const {
    return i >= lo[0] && i <= hi[0] && j >= lo[1] && j <= hi[1] && k >= lo[2] && k <= hi[2];
  }
};

// The largest label a voxel of this type can hold.
uint32_t largest_label(ScalarType t) {
  switch (t) {
    case ScalarType::UInt8: return 255;
    case ScalarType::Int8: return 127;
    case ScalarType::Int16: return 32767;
    default: return io::kMaxLabel;
  }
}

Segmentation read_impl(const std::string& path, const ReadOptions& options) {
  io::NrrdContents c = io::read_nrrd_contents(path, options, kMaxLayers);
  const KeyValues& kv = c.key_values;
  if (find_value(kv, "Segmentation_Extent"))
    throw InputError(path, "Slicer's layout before 2019 (Segmentation_Extent) is not read: open the file in a current "
                           "3D Slicer and save it again");
  for (const char* key : {"Segmentation_MasterRepresentation", "Segmentation_SourceRepresentation"})
    if (const std::string* r = find_value(kv, key); r && *r != "Binary labelmap")
      throw InputError(path, std::string(key) + " is '" + io::shown_text(*r) +
                                 "': only segments stored as a binary labelmap are read");
  // The file's own origin already places its voxels (Slicer moves it by the offset so that readers ignoring the
  // key still get them right); the key is only checked.
  if (const std::string* offset = find_value(kv, "Segmentation_ReferenceImageExtentOffset"))
    parse_integers(*offset, 3, path, "Segmentation_ReferenceImageExtentOffset");

  // Segments are numbered from 0 without gaps; Slicer stops at the first missing ID, and so do we.
  std::size_t n = 0;
  while (n <= io::kMaxLabel && find_value(kv, segment_key(n, "ID"))) ++n;
  if (n == 0) throw InputError(path, "has no Segment0_ID key: not a 3D Slicer segmentation");

  Segmentation seg;
  seg.source_format = "slicer";
  std::size_t stray = 0;
  for (const auto& item : kv) {
    const std::string& key = item.first;
    if (key.rfind("Segment", 0) != 0 || key.size() < 9 || !std::isdigit(static_cast<unsigned char>(key[7]))) continue;
    const auto index = io::parse_int(std::string_view(key).substr(7, key.find('_') - 7));
    if (index && *index >= static_cast<int64_t>(n)) ++stray;
  }
  if (stray > 0)
    seg.warnings.push_back(std::to_string(stray) + " keys of segments numbered after a missing " +
                           segment_key(n, "ID") + " are ignored, as Slicer ignores them");

  const auto layers = c.components.size();
  const Grid grid = c.components.front().grid();
  std::vector<Extent> extents(n);
  std::set<std::pair<int, uint32_t>> used;
  std::set<std::string> ids;
  for (std::size_t i = 0; i < n; ++i) {
    Segment s;
    const auto get = [&](const char* field) { return find_value(kv, segment_key(i, field)); };
    s.id = *get("ID");
    // Slicer gives a segment whose ID is taken a new one; so do we, keeping IDs unique for writing back.
    if (!ids.insert(s.id).second) {
      std::string unique;
      for (int k = 2; !ids.insert(unique = s.id + "_" + std::to_string(k)).second; ++k) {
      }
      seg.warnings.push_back("segment " + std::to_string(i) + " repeats the ID '" + io::shown_text(s.id) +
                             "' and is given '" + io::shown_text(unique) + "'");
      s.id = unique;
    }
    if (const std::string* name = get("Name")) {
      s.name = *name;
    } else {
      s.name = s.id;  // as Slicer names a segment without a name
      s.name_auto_generated = true;
    }
    if (const std::string* f = get("NameAutoGenerated")) s.name_auto_generated = *f == "1";
    const std::string* color = get("Color") ? get("Color") : get("DefaultColor");  // the older key
    if (color) {
      const std::vector<double> rgb = io::parse_doubles(*color, path, segment_key(i, "Color"));
      if (rgb.size() != 3 || !std::isfinite(rgb[0]) || !std::isfinite(rgb[1]) || !std::isfinite(rgb[2]))
        throw InputError(path, segment_key(i, "Color") + " is '" + io::shown_text(*color) + "', not 3 numbers");
      for (int k = 0; k < 3; ++k) s.color[k] = static_cast<float>(std::clamp(rgb[k], 0.0, 1.0));
    } else {
      s.color = segment_color(s.name);
      s.color_auto_generated = true;
    }
    if (const std::string* f = get("ColorAutoGenerated")) s.color_auto_generated = *f == "1";
    s.label = 1;  // Slicer's default label value
    if (const std::string* v = get("LabelValue")) {
      const auto label = io::parse_int(*v);
      if (!label || *label < 1 || *label > io::kMaxLabel)
        throw InputError(path, segment_key(i, "LabelValue") + " is '" + io::shown_text(*v) +
                                   "', not a label from 1 to 65535");
      s.label = static_cast<uint32_t>(*label);
    }
    // Without a layer key each segment had a layer of its own (Slicer's rule for files without shared layers);
    // a 3D file has only the one, which its label values share.
    int64_t layer = layers == 1 ? 0 : static_cast<int64_t>(i);
    if (const std::string* v = get("Layer")) {
      const auto l = io::parse_int(*v);
      if (!l) throw InputError(path, segment_key(i, "Layer") + " is '" + io::shown_text(*v) + "', not an integer");
      layer = *l;
    }
    if (layer < 0 || layer >= static_cast<int64_t>(layers))
      throw InputError(path, segment_key(i, "Layer") + " is " + std::to_string(layer) +
                                 ", out of range: the file holds " + std::to_string(layers) +
                                 (layers == 1 ? " layer" : " layers"));
    s.layer = static_cast<int>(layer);
    const ScalarType type = c.components[static_cast<std::size_t>(layer)].type();
    if (s.label > largest_label(type))
      throw InputError(path, segment_key(i, "LabelValue") + " " + std::to_string(s.label) +
                                 " cannot occur in the file's " + scalar_name(type) + " voxels");
    if (!used.insert({s.layer, s.label}).second)
      throw InputError(path, "segment '" + io::shown_text(s.name) + "' shares label " + std::to_string(s.label) +
                                 " of layer " + std::to_string(s.layer) + " with an earlier segment");
    if (const std::string* v = get("Tags")) s.tags = *v;
    Extent& e = extents[i];
    if (const std::string* v = get("Extent")) {
      const auto x = parse_integers(*v, 6, path, segment_key(i, "Extent"));
      for (int a = 0; a < 3; ++a) e.lo[a] = x[2 * a], e.hi[a] = x[2 * a + 1];
    } else {
      for (int a = 0; a < 3; ++a) e.lo[a] = 0, e.hi[a] = grid.size[a] - 1;
    }
    seg.segments.push_back(std::move(s));
  }

  // Each layer keeps the voxels of its segments, inside their extents; whatever else it holds is no segment.
  for (std::size_t l = 0; l < layers; ++l) {
    std::vector<int32_t> segment_of(io::kMaxLabel + 1, -1);
    uint32_t max_label = 0;
    for (std::size_t s = 0; s < n; ++s)
      if (static_cast<std::size_t>(seg.segments[s].layer) == l) {
        segment_of[seg.segments[s].label] = static_cast<int32_t>(s);
        max_label = std::max(max_label, seg.segments[s].label);
      }
    Volume out(grid, io::label_type(max_label));
    int64_t unclaimed = 0;
    visit_scalars(std::as_const(c.components[l]), [&](const auto* src) {
      visit_scalars(out, [&](auto* dst) {
        using D = std::remove_pointer_t<decltype(dst)>;
        int64_t idx = 0;
        for (int64_t k = 0; k < grid.size[2]; ++k)
          for (int64_t j = 0; j < grid.size[1]; ++j)
            for (int64_t i = 0; i < grid.size[0]; ++i, ++idx) {
              const double v = static_cast<double>(src[idx]);
              if (v == 0) continue;
              const int32_t s = v >= 1 && v <= io::kMaxLabel && v == std::floor(v)
                                    ? segment_of[static_cast<std::size_t>(v)]
                                    : -1;
              if (s >= 0 && extents[static_cast<std::size_t>(s)].contains(i, j, k)) {
                dst[idx] = static_cast<D>(v);
              } else {
                ++unclaimed;
              }
            }
      });
    });
    c.components[l] = Volume();  // the file's copy is no longer needed
    if (unclaimed > 0)
      seg.warnings.push_back("layer " + std::to_string(l) + ": " + std::to_string(unclaimed) +
                             " voxels hold a value no segment of the layer has (or lie outside its extent) and are "
                             "left out, as Slicer leaves them out");
    seg.layers.push_back(std::move(out));
  }
  const std::vector<int64_t> counts = seg.voxel_counts();
  for (std::size_t s = 0; s < n; ++s)
    if (!extents[s].empty() && counts[s] == 0)
      seg.warnings.push_back("segment '" + io::shown_text(seg.segments[s].name) + "' (label " +
                             std::to_string(seg.segments[s].label) + " of layer " +
                             std::to_string(seg.segments[s].layer) + ") has no voxel");
  return seg;
}

// ---------------------------------------------------------------------------------------------- writing

// teem's number format for space directions and origin: %.17g, with -0 written as 0.
std::string teem_number(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v + 0.0);
  return buf;
}

std::string teem_vector(double x, double y, double z) {
  return "(" + teem_number(x) + "," + teem_number(y) + "," + teem_number(z) + ")";
}

// The shortest text that reads back to the same double, as Slicer serialises an image geometry.
std::string shortest_number(double v) {
  char buf[40];
  const auto r = std::to_chars(buf, buf + sizeof buf, v + 0.0);
  return std::string(buf, r.ptr);
}

// What a std::ostream writes for a double by default (six significant digits, as %g): Slicer's colours.
std::string stream_number(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%g", v + 0.0);
  return buf;
}

// teem writes a newline as backslash-n and a backslash as two, and turns other white space into blanks, so that a
// key or value stays on its line.
std::string teem_escaped(const std::string& s) {
  std::string out;
  for (const char c : s) {
    if (c == '\\') {
      out += "\\\\";
    } else if (c == '\n') {
      out += "\\n";
    } else if (c == '\t' || c == '\r' || c == '\v' || c == '\f') {
      out += ' ';
    } else {
      out += c;
    }
  }
  return out;
}

// Slicer's "Reference image geometry": the IJK to RAS matrix row by row, then the extent, each followed by ';'.
std::string reference_geometry(const Grid& g) {
  const Mat3 m = g.index_to_world_linear();
  const double ras[4][4] = {{-m[0], -m[1], -m[2], -g.origin[0]},
                            {-m[3], -m[4], -m[5], -g.origin[1]},
                            {m[6], m[7], m[8], g.origin[2]},
                            {0, 0, 0, 1}};
  std::string s;
  for (const auto& row : ras)
    for (double v : row) s += shortest_number(v) + ";";
  for (int a = 0; a < 3; ++a) s += "0;" + std::to_string(g.size[a] - 1) + ";";
  return s;
}

struct Prepared {
  Segmentation seg;
  ScalarType type = ScalarType::UInt8;
  std::vector<Extent> layer_extent;  // the box of each layer's voxels
};

Prepared prepare(const Segmentation& seg, const std::string& path) {
  io::check_segmentation(seg, path);
  io::check_writable(seg.layers.front(), path);
  if (seg.segments.empty()) throw InputError(path, "a segmentation without segments is not written");
  Prepared p;
  p.seg = seg;
  std::set<std::string> ids;
  for (std::size_t i = 0; i < p.seg.segments.size(); ++i) {
    Segment& s = p.seg.segments[i];
    if (s.id.empty()) s.id = "Segment_" + std::to_string(i + 1);
    if (s.name.empty()) s.name = s.id;
    if (!ids.insert(s.id).second) throw InputError(path, "two segments have the ID '" + io::shown_text(s.id) + "'");
  }
  for (const Volume& l : seg.layers)
    if (l.type() == ScalarType::UInt16) p.type = ScalarType::UInt16;
  // Slicer reads a shared layer inside the extent of its first segment, so every segment of a layer gets the box
  // of all the layer's voxels, as Slicer writes it.
  const Grid& g = seg.grid();
  for (const Volume& l : seg.layers) {
    Extent e;
    for (int a = 0; a < 3; ++a) e.lo[a] = g.size[a], e.hi[a] = -1;
    visit_scalars(l, [&](const auto* v) {
      int64_t idx = 0;
      for (int64_t k = 0; k < g.size[2]; ++k)
        for (int64_t j = 0; j < g.size[1]; ++j)
          for (int64_t i = 0; i < g.size[0]; ++i, ++idx) {
            if (v[idx] == 0) continue;
            const int64_t at[3] = {i, j, k};
            for (int a = 0; a < 3; ++a) e.lo[a] = std::min(e.lo[a], at[a]), e.hi[a] = std::max(e.hi[a], at[a]);
          }
    });
    if (e.empty()) e = Extent();  // Slicer's empty extent: 0 -1 0 -1 0 -1
    p.layer_extent.push_back(e);
  }
  return p;
}

std::string header_of(const Prepared& p) {
  const Segmentation& seg = p.seg;
  const Grid& g = seg.grid();
  const bool layered = seg.layers.size() > 1;
  const std::string layers = std::to_string(seg.layers.size());
  std::string h =
      "NRRD0004\n# Complete NRRD file format specification at:\n# http://teem.sourceforge.net/nrrd/format.html\n";
  h += p.type == ScalarType::UInt8 ? "type: unsigned char\n" : "type: unsigned short\n";
  h += layered ? "dimension: 4\n" : "dimension: 3\n";
  h += "space: left-posterior-superior\n";
  h += "sizes: " + (layered ? layers + " " : "") + std::to_string(g.size[0]) + " " + std::to_string(g.size[1]) + " " +
       std::to_string(g.size[2]) + "\n";
  const Mat3 m = g.index_to_world_linear();
  h += std::string("space directions: ") + (layered ? "none " : "") + teem_vector(m[0], m[3], m[6]) + " " +
       teem_vector(m[1], m[4], m[7]) + " " + teem_vector(m[2], m[5], m[8]) + "\n";
  h += layered ? "kinds: list domain domain domain\n" : "kinds: domain domain domain\n";
  if (p.type != ScalarType::UInt8)
    h += std::string("endian: ") + (std::endian::native == std::endian::big ? "big" : "little") + "\n";
  h += "encoding: gzip\n";
  h += "space origin: " + teem_vector(g.origin[0], g.origin[1], g.origin[2]) + "\n";

  // Slicer's writer keeps its attributes in a std::map: they come out sorted by key (Segment10_ before Segment1_).
  KeyValues kv;
  for (std::size_t i = 0; i < seg.segments.size(); ++i) {
    const Segment& s = seg.segments[i];
    const Extent& e = p.layer_extent[static_cast<std::size_t>(s.layer)];
    kv[segment_key(i, "Color")] =
        stream_number(s.color[0]) + " " + stream_number(s.color[1]) + " " + stream_number(s.color[2]);
    kv[segment_key(i, "ColorAutoGenerated")] = s.color_auto_generated ? "1" : "0";
    std::string extent;
    for (int a = 0; a < 3; ++a)
      extent += (a ? " " : "") + std::to_string(e.lo[a]) + " " + std::to_string(e.hi[a]);
    kv[segment_key(i, "Extent")] = extent;
    kv[segment_key(i, "ID")] = s.id;
    kv[segment_key(i, "LabelValue")] = std::to_string(s.label);
    kv[segment_key(i, "Layer")] = std::to_string(s.layer);
    kv[segment_key(i, "Name")] = s.name;
    kv[segment_key(i, "NameAutoGenerated")] = s.name_auto_generated ? "1" : "0";
    kv[segment_key(i, "Tags")] = s.tags;
  }
  kv["Segmentation_ContainedRepresentationNames"] = "Binary labelmap|Closed surface|";
  // Only the parameter that depends on the data: Slicer keeps its defaults for the others.
  kv["Segmentation_ConversionParameters"] =
      "Reference image geometry|" + reference_geometry(g) +
      "|The grid of the labelmap that conversions make: the scan the segments were made on.&";
  kv["Segmentation_MasterRepresentation"] = "Binary labelmap";
  kv["Segmentation_ReferenceImageExtentOffset"] = "0 0 0";
  for (const auto& [key, value] : kv) h += teem_escaped(key) + ":=" + teem_escaped(value) + "\n";
  return h + "\n";
}

template <class T>
void write_voxels(const Prepared& p, DeflateStream& z) {
  std::vector<Volume> layers;
  for (const Volume& l : p.seg.layers)
    layers.push_back(l.type() == scalar_type_of<T>() ? l : l.converted(scalar_type_of<T>()));
  const int64_t n = p.seg.grid().voxel_count();
  if (layers.size() == 1) {
    z.write(layers[0].bytes(), layers[0].byte_size());
    return;
  }
  // The layers interleaved, the fastest axis of the file: voxel by voxel, layer by layer.
  constexpr int64_t kChunk = 1 << 16;
  std::vector<T> buffer;
  for (int64_t start = 0; start < n; start += kChunk) {
    const int64_t end = std::min(n, start + kChunk);
    buffer.clear();
    for (int64_t i = start; i < end; ++i)
      for (const Volume& l : layers) buffer.push_back(l.data<T>()[i]);
    z.write(reinterpret_cast<const std::byte*>(buffer.data()), buffer.size() * sizeof(T));
  }
}

}  // namespace

Segmentation read_slicer_segmentation(const std::string& path, const ReadOptions& options) {
  return io::guarded(path, [&] { return read_impl(path, options); });
}

std::string slicer_segmentation_header(const Segmentation& seg) { return header_of(prepare(seg, "")); }

void write_slicer_segmentation(const Segmentation& seg, const std::string& path) {
  io::guarded(path, [&] {
    const Prepared p = prepare(seg, path);
    const std::string h = header_of(p);
    io::OutputFile out(path);
    out.write(h.data(), h.size());
    DeflateStream z(out.writer(), DeflateFormat::Gzip, 1);
    if (p.type == ScalarType::UInt8) {
      write_voxels<uint8_t>(p, z);
    } else {
      write_voxels<uint16_t>(p, z);
    }
    z.finish();
    out.commit();
  });
}

namespace io {

bool has_slicer_segment_keys(const std::string& path) {
  return guarded(path, [&] {
    InputFile f(path);
    const std::string head = f.read_prefix(kMaxTextHeader);
    if (head.compare(0, 7, "NRRD000") != 0) return false;
    // Within the header, which ends at the first blank line.
    const std::size_t end = head.find("\n\n");
    const std::size_t key = head.find("\nSegment0_ID:=");
    return key != std::string::npos && (end == std::string::npos || key < end);
  });
}

}  // namespace io

}  // namespace ve
