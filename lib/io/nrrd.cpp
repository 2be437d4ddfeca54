// NRRD (.nrrd with attached data, .nhdr with a detached data file), raw or gzip, either byte order. Its
// "space" names the world frame of "space directions" and "space origin"; we convert them to LPS.
#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <map>
#include <optional>
#include <utility>

#include "io/volume_io.h"
#include "io/volume_io_detail.h"

namespace ve {

namespace {

using io::FileType;


struct ParsedHeader {
  std::map<std::string, std::string> fields;  // by canonical name
  std::map<std::string, std::string> key_values;  // "key:=value" lines, unescaped; a repeated key keeps its last value
  std::uint64_t data_offset = 0;        // where attached data begin
  bool ends_at_eof = false;             // no blank line: only a detached header may do that
};

// Spelling variants the format allows, mapped to one name.
std::string canonical_field(const std::string& key) {
  if (key == "datafile") return "data file";
  if (key == "lineskip") return "line skip";
  if (key == "byteskip") return "byte skip";
  if (key == "axismins") return "axis mins";
  if (key == "axismaxs") return "axis maxs";
  if (key == "centerings") return "centers";
  return key;
}

// Keys and values write a newline as backslash-n and a backslash as two, as teem does; nothing else is escaped.
std::string unescape(std::string_view s) {
  std::string out;
  out.reserve(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '\\' && i + 1 < s.size() && (s[i + 1] == 'n' || s[i + 1] == '\\')) {
      out += s[i + 1] == 'n' ? '\n' : '\\';
      ++i;
    } else {
      out += s[i];
    }
  }
  return out;
}

ParsedHeader parse_header(io::InputFile& file) {
  const std::string text = file.read_prefix(io::kMaxTextHeader + 1);
  const std::string& path = file.path();
  if (text.size() < 8 || text.compare(0, 7, "NRRD000") != 0 || text[7] < '1' || text[7] > '9')
    throw InputError(path, "not a NRRD file (no NRRD000x magic)");
  ParsedHeader h;
  std::size_t pos = 0;
  int line_no = 0;
  bool first = true;
  while (true) {
    if (pos >= text.size()) {
      if (text.size() > io::kMaxTextHeader) throw InputError(path, "header longer than 1 MiB");
      h.ends_at_eof = true;
      h.data_offset = text.size();
      break;
    }
    const std::size_t nl = text.find('\n', pos);
    if (nl == std::string::npos && text.size() > io::kMaxTextHeader)
      throw InputError(path, "header longer than 1 MiB");
    // The last line of a header-only file need not end in a newline.
    const std::size_t end = nl == std::string::npos ? text.size() : nl;
    std::string_view line(text.data() + pos, end - pos);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    pos = nl == std::string::npos ? text.size() : nl + 1;
    ++line_no;
    if (first) {
      first = false;
      continue;
    }
    if (line.empty()) {
      h.data_offset = pos;
      break;
    }
    if (line.front() == '#') continue;
    if (const std::size_t sep = line.find(":="); sep != std::string_view::npos) {
      // Key/value pairs carry no geometry, but segmentations keep their segments' names and colours in them.
      h.key_values[unescape(line.substr(0, sep))] = unescape(line.substr(sep + 2));
      continue;
    }
    const std::size_t colon = line.find(':');
    if (colon == std::string_view::npos || colon == 0) {
      throw InputError(path, "line " + std::to_string(line_no) + " of the header is not 'field: value'");
    }
    const std::string key = canonical_field(std::string(line.substr(0, colon)));
    h.fields[key] = std::string(io::trim(line.substr(colon + 1)));
  }
  return h;
}

FileType parse_type(const std::string& value, const std::string& path) {
  static const std::map<std::string, FileType> types = {
      {"signed char", FileType::Int8},          {"int8", FileType::Int8},
      {"int8_t", FileType::Int8},               {"uchar", FileType::UInt8},
      {"unsigned char", FileType::UInt8},       {"uint8", FileType::UInt8},
      {"uint8_t", FileType::UInt8},             {"short", FileType::Int16},
      {"short int", FileType::Int16},           {"signed short", FileType::Int16},
      {"signed short int", FileType::Int16},    {"int16", FileType::Int16},
      {"int16_t", FileType::Int16},             {"ushort", FileType::UInt16},
      {"unsigned short", FileType::UInt16},     {"unsigned short int", FileType::UInt16},
      {"uint16", FileType::UInt16},             {"uint16_t", FileType::UInt16},
      {"int", FileType::Int32},                 {"signed int", FileType::Int32},
      {"int32", FileType::Int32},               {"int32_t", FileType::Int32},
      {"uint", FileType::UInt32},               {"unsigned int", FileType::UInt32},
      {"uint32", FileType::UInt32},             {"uint32_t", FileType::UInt32},
      {"longlong", FileType::Int64},            {"long long", FileType::Int64},
      {"long long int", FileType::Int64},       {"signed long long", FileType::Int64},
      {"signed long long int", FileType::Int64}, {"int64", FileType::Int64},
      {"int64_t", FileType::Int64},             {"ulonglong", FileType::UInt64},
      {"unsigned long long", FileType::UInt64}, {"unsigned long long int", FileType::UInt64},
      {"uint64", FileType::UInt64},             {"uint64_t", FileType::UInt64},
      {"float", FileType::Float32},             {"double", FileType::Float64},
  };
  const auto it = types.find(value);
  if (it == types.end()) throw InputError(path, "unsupported NRRD type '" + value + "'");
  return it->second;
}

// Signs that take the named space to LPS, one per world axis.
Vec3 space_to_lps(const std::string& space, const std::string& path) {
  const std::string s = io::lower(space);
  if (s == "left-posterior-superior" || s == "lps") return {1, 1, 1};
  if (s == "right-anterior-superior" || s == "ras") return {-1, -1, 1};
  if (s == "left-anterior-superior" || s == "las") return {1, -1, 1};
  // DICOM's patient frame is LPS; the generic 3-D spaces carry no anatomy, so they are taken as they are.
  if (s == "scanner-xyz" || s == "3d-right-handed" || s == "3d-left-handed") return {1, 1, 1};
  throw InputError(path, "unsupported NRRD space '" + space + "'");
}

// "(1,0,0) none (0,0,2.5)": one optional vector a token.
std::vector<std::optional<Vec3>> parse_vectors(const std::string& value, const std::string& path,
                                               std::string_view field) {
  std::vector<std::optional<Vec3>> out;
  std::size_t i = 0;
  const auto bad = [&] { return InputError(path, "cannot parse " + std::string(field) + ": '" + value + "'"); };
  while (true) {
    while (i < value.size() && (value[i] == ' ' || value[i] == '\t')) ++i;
    if (i >= value.size()) break;
    if (value.compare(i, 4, "none") == 0) {
      out.emplace_back(std::nullopt);
      i += 4;
      continue;
    }
    if (value[i] != '(') throw bad();
    const std::size_t close = value.find(')', i);
    if (close == std::string::npos) throw bad();
    const std::string inner = value.substr(i + 1, close - i - 1);
    std::vector<double> comps;
    std::size_t s = 0;
    while (true) {
      const std::size_t comma = inner.find(',', s);
      const auto v = io::parse_double(std::string_view(inner).substr(s, comma == std::string::npos ? std::string::npos : comma - s));
      if (!v) throw bad();
      comps.push_back(*v);
      if (comma == std::string::npos) break;
      s = comma + 1;
    }
    if (comps.size() != 3) throw InputError(path, std::string(field) + " vectors must have 3 components");
    out.emplace_back(Vec3{comps[0], comps[1], comps[2]});
    i = close + 1;
  }
  return out;
}

const std::string* find(const ParsedHeader& h, const char* key) {
  const auto it = h.fields.find(key);
  return it == h.fields.end() ? nullptr : &it->second;
}

int64_t parse_count(const std::string& value, const std::string& path, const char* field) {
  const auto v = io::parse_int(value);
  if (!v) throw InputError(path, std::string("bad ") + field + " '" + value + "'");
  return *v;
}

// Skips `lines` newline-terminated lines from the file's position; bounded by the file, so it cannot hang.
void skip_lines(io::InputFile& file, int64_t lines) {
  std::byte buf[4096];
  while (lines > 0) {
    const std::uint64_t start = file.position();
    const std::size_t got = file.read_some(buf, sizeof buf);
    if (got == 0) throw InputError(file.path(), "truncated: fewer lines than 'line skip' asks to skip");
    std::size_t i = 0;
    for (; i < got && lines > 0; ++i)
      if (buf[i] == std::byte{'\n'}) --lines;
    file.seek(start + i);
  }
}

// `max_components`: how many samples the one non-spatial axis may have (1 for a scalar volume).
io::NrrdContents read_nrrd_impl(const std::string& path, const ReadOptions& options, int64_t max_components) {
  io::InputFile header_file(path);
  const ParsedHeader h = parse_header(header_file);

  const std::string* type_s = find(h, "type");
  const std::string* dim_s = find(h, "dimension");
  const std::string* sizes_s = find(h, "sizes");
  const std::string* enc_s = find(h, "encoding");
  if (!type_s || !dim_s || !sizes_s || !enc_s)
    throw InputError(path, "header lacks one of the required fields type, dimension, sizes, encoding");
  const FileType type = parse_type(io::lower(*type_s), path);

  const int64_t dimension = parse_count(*dim_s, path, "dimension");
  if (dimension < 1 || dimension > 16) throw InputError(path, "bad dimension " + std::to_string(dimension));
  if (dimension < 3) throw InputError(path, std::to_string(dimension) + "-D image: only 3-D volumes are read");
  std::vector<int64_t> sizes;
  for (std::string_view w : io::split_words(*sizes_s)) {
    const auto v = io::parse_int(w);
    if (!v || *v <= 0) throw InputError(path, "bad size '" + std::string(w) + "'");
    sizes.push_back(*v);
  }
  if (static_cast<int64_t>(sizes.size()) != dimension)
    throw InputError(path, "sizes has " + std::to_string(sizes.size()) + " entries for dimension " +
                               std::to_string(dimension));

  Vec3 sign{1, 1, 1};
  if (const std::string* space = find(h, "space")) {
    sign = space_to_lps(*space, path);
  } else if (const std::string* sd = find(h, "space dimension")) {
    if (parse_count(*sd, path, "space dimension") != 3) throw InputError(path, "only 3-D spaces are supported");
  }

  std::optional<std::vector<std::optional<Vec3>>> directions;
  if (const std::string* d = find(h, "space directions")) {
    directions = parse_vectors(*d, path, "space directions");
    if (static_cast<int64_t>(directions->size()) != dimension)
      throw InputError(path, "space directions has " + std::to_string(directions->size()) + " entries for dimension " +
                                 std::to_string(dimension));
  }

  std::vector<std::string> kinds;
  if (const std::string* k = find(h, "kinds"))
    for (std::string_view w : io::split_words(*k)) kinds.push_back(io::lower(w));
  // Kinds of the wrong length say nothing reliable about the axes; they were always ignored, and still are.
  if (static_cast<int64_t>(kinds.size()) != dimension) kinds.clear();

  // The three spatial axes; one more may hold several samples (a segmentation's layers) when the caller takes
  // components, any other only a single sample (a list or time axis of length 1).
  std::vector<int> spatial;
  if (directions) {
    for (int a = 0; a < dimension; ++a)
      if ((*directions)[a]) spatial.push_back(a);
  } else if (dimension == 3) {
    spatial = {0, 1, 2};
  } else if (!kinds.empty() && std::count_if(kinds.begin(), kinds.end(), [](const std::string& k) {
                                 return k == "domain" || k == "space";
                               }) == 3) {
    for (int a = 0; a < dimension; ++a)
      if (kinds[a] == "domain" || kinds[a] == "space") spatial.push_back(a);
  } else if (dimension == 4) {
    // Without directions, any axis of one sample can go; the last and then the first are the usual ones.
    int drop = sizes[3] == 1 ? 3 : sizes[0] == 1 ? 0 : sizes[1] == 1 ? 1 : sizes[2] == 1 ? 2 : -1;
    for (int a = 0; a < 4 && drop >= 0; ++a)
      if (a != drop) spatial.push_back(a);
  }
  if (spatial.size() != 3) throw InputError(path, std::to_string(dimension) + "-D image: only 3-D volumes are read");
  int component_axis = -1;
  for (int a = 0; a < dimension; ++a) {
    if (std::find(spatial.begin(), spatial.end(), a) != spatial.end() || sizes[a] == 1) continue;
    if (max_components <= 1)
      throw InputError(path, "non-spatial axis " + std::to_string(a) + " of " + std::to_string(sizes[a]) +
                                 " samples: only scalar 3-D volumes are read" +
                                 (h.key_values.count("Segment0_ID")
                                      ? " (a layered 3D Slicer segmentation: vesegment import makes it one label "
                                        "volume)"
                                      : ""));
    if (component_axis >= 0)
      throw InputError(path, "non-spatial axes " + std::to_string(component_axis) + " and " + std::to_string(a) +
                                 " both hold several samples: at most one is read");
    component_axis = a;
  }
  const int64_t components = component_axis >= 0 ? sizes[component_axis] : 1;
  if (components > max_components)
    throw InputError(path, "non-spatial axis " + std::to_string(component_axis) + " of " + std::to_string(components) +
                               " samples: at most " + std::to_string(max_components) + " are read");

  Grid grid;
  for (int a = 0; a < 3; ++a) grid.size[a] = sizes[spatial[a]];
  if (directions) {
    Mat3 m{};
    for (int c = 0; c < 3; ++c) {
      const Vec3& v = *(*directions)[spatial[c]];
      for (int r = 0; r < 3; ++r) m[r * 3 + c] = v[r] * sign[r];
    }
    io::set_axes_from_matrix(grid, m, path);
  } else {
    Mat3 m{1, 0, 0, 0, 1, 0, 0, 0, 1};
    if (const std::string* sp = find(h, "spacings")) {
      const auto words = io::split_words(*sp);
      if (static_cast<int64_t>(words.size()) != dimension) throw InputError(path, "spacings has the wrong number of entries");
      for (int c = 0; c < 3; ++c) {
        const std::string_view w = words[spatial[c]];
        const auto v = io::parse_double(w);
        if (!v && io::lower(w) != "nan") throw InputError(path, "bad spacing '" + std::string(w) + "'");
        // NaN marks an axis without spacing: unit spacing, as teem assumes.
        const double s = v && std::isfinite(*v) ? *v : 1.0;
        m[c * 4] = s * sign[c];
      }
    }
    io::set_axes_from_matrix(grid, m, path);
  }
  if (const std::string* o = find(h, "space origin")) {
    const auto v = parse_vectors(*o, path, "space origin");
    if (v.size() != 1 || !v[0]) throw InputError(path, "cannot parse space origin");
    for (int r = 0; r < 3; ++r) grid.origin[r] = (*v[0])[r] * sign[r];
  }
  io::check_geometry(grid, path);

  const std::string encoding = io::lower(*enc_s);
  bool gzip = false;
  if (encoding == "gzip" || encoding == "gz") {
    gzip = true;
  } else if (encoding != "raw") {
    throw InputError(path, "unsupported NRRD encoding '" + *enc_s + "' (raw and gzip are read)");
  }

  bool big_endian = false;
  if (const std::string* e = find(h, "endian")) {
    const std::string en = io::lower(*e);
    if (en == "big") {
      big_endian = true;
    } else if (en != "little") {
      throw InputError(path, "bad endian '" + *e + "'");
    }
  } else if (io::file_type_size(type) > 1) {
    throw InputError(path, "header lacks the endian field a multi-byte type needs");
  }

  const int64_t line_skip = find(h, "line skip") ? parse_count(*find(h, "line skip"), path, "line skip") : 0;
  const int64_t byte_skip = find(h, "byte skip") ? parse_count(*find(h, "byte skip"), path, "byte skip") : 0;
  if (line_skip < 0) throw InputError(path, "negative line skip");
  if (byte_skip < -1) throw InputError(path, "byte skip below -1");
  if (byte_skip == -1 && gzip) throw InputError(path, "byte skip -1 is only allowed with raw encoding");

  // The voxels of all components as one block, the component axis folded into the first: its byte count is
  // checked before anything is allocated, and decoding fixes the byte order and narrows wide integers for all.
  Grid block = grid;
  if (__builtin_mul_overflow(block.size[0], components, &block.size[0])) throw InputError(path, "image sizes overflow");
  const std::uint64_t bytes = io::checked_byte_count(block.size, io::file_type_size(type), options.max_bytes, path);

  // One volume per sample of the component axis, gathered from the file's axis order.
  const auto split_components = [&](Volume all) {
    io::NrrdContents out;
    out.key_values = h.key_values;
    if (component_axis >= 0 && !kinds.empty()) out.component_kind = kinds[component_axis];
    if (components == 1) {
      all.grid() = grid;
      out.components.push_back(std::move(all));
      return out;
    }
    std::vector<int64_t> stride(static_cast<std::size_t>(dimension), 1);
    for (int a = 1; a < dimension; ++a) stride[a] = stride[a - 1] * sizes[a - 1];
    const int64_t si = stride[spatial[0]], sj = stride[spatial[1]], sk = stride[spatial[2]];
    for (int64_t c = 0; c < components; ++c) {
      Volume v(grid, all.type());
      const int64_t base = c * stride[component_axis];
      visit_scalars(std::as_const(all), [&](const auto* src) {
        auto* dst = v.data<std::remove_const_t<std::remove_pointer_t<decltype(src)>>>();
        for (int64_t k = 0; k < grid.size[2]; ++k)
          for (int64_t j = 0; j < grid.size[1]; ++j)
            for (int64_t i = 0; i < grid.size[0]; ++i) *dst++ = src[base + i * si + j * sj + k * sk];
      });
      out.components.push_back(std::move(v));
    }
    return out;
  };

  std::unique_ptr<io::InputFile> detached;
  io::InputFile* data = &header_file;
  std::string data_path = path;
  if (const std::string* df = find(h, "data file")) {
    const auto words = io::split_words(*df);
    if (words.empty() || *df == "LIST" || words[0].find('%') != std::string_view::npos)
      throw InputError(path, "data file lists and patterns are not supported, only one data file");
    data_path = io::sibling_path(path, *df);
    detached = std::make_unique<io::InputFile>(data_path);
    data = detached.get();
  } else {
    if (h.ends_at_eof) throw InputError(path, "no blank line ends the header and no data file is named");
    data->seek(h.data_offset);
  }
  skip_lines(*data, line_skip);

  if (gzip) {
    return split_components(io::inflate_voxels(*data, static_cast<std::uint64_t>(byte_skip), "byte skip", type,
                                               big_endian, block, options, data_path));
  }
  if (byte_skip == -1) {
    if (data->remaining() < bytes) {
      throw InputError(data_path, "truncated: " + std::to_string(bytes) + " bytes of voxel data expected, " +
                                      std::to_string(data->remaining()) + " in the file");
    }
    data->seek(data->size() - bytes);
  } else {
    data->seek(data->position() + static_cast<std::uint64_t>(byte_skip));
  }
  io::RawSource source(*data, bytes, true);
  return split_components(io::decode_voxels(source, type, big_endian, block, options, data_path));
}

std::string number(double v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);  // shortest text that reads back to the same double
  return std::string(buf, r.ptr);
}

std::string vector_text(double x, double y, double z) {
  // -0 reads back the same, but looks like a mistake to a person reading the header.
  x += 0.0, y += 0.0, z += 0.0;
  return "(" + number(x) + "," + number(y) + "," + number(z) + ")";
}

const char* nrrd_type_name(ScalarType t) {
  switch (t) {
    case ScalarType::UInt8: return "uint8";
    case ScalarType::Int8: return "int8";
    case ScalarType::UInt16: return "uint16";
    case ScalarType::Int16: return "int16";
    case ScalarType::Int32: return "int32";
    case ScalarType::Float32: return "float";
    case ScalarType::Float64: return "double";
  }
  return "?";
}

}  // namespace

Volume read_nrrd(const std::string& path, const ReadOptions& options) {
  return io::guarded(path, [&] {
    return naming_the_referring_file(path, "its data file",
                                     [&] { return std::move(read_nrrd_impl(path, options, 1).components.front()); });
  });
}

namespace io {

NrrdContents read_nrrd_contents(const std::string& path, const ReadOptions& options, int64_t max_components) {
  return guarded(path, [&] {
    return naming_the_referring_file(path, "its data file",
                                     [&] { return read_nrrd_impl(path, options, std::max<int64_t>(1, max_components)); });
  });
}

void write_nrrd(const Volume& v, const std::string& path) {
  check_writable(v, path);
  const Grid& g = v.grid();
  std::string h = "NRRD0004\n# written by virtual endoscopy volume_io\n";
  h += std::string("type: ") + nrrd_type_name(v.type()) + "\n";
  h += "dimension: 3\n";
  h += "space: left-posterior-superior\n";
  h += "sizes: " + std::to_string(g.size[0]) + " " + std::to_string(g.size[1]) + " " + std::to_string(g.size[2]) + "\n";
  const Mat3 m = g.index_to_world_linear();
  h += "space directions: " + vector_text(m[0], m[3], m[6]) + " " + vector_text(m[1], m[4], m[7]) + " " +
       vector_text(m[2], m[5], m[8]) + "\n";
  h += "kinds: domain domain domain\n";
  h += std::string("endian: ") + (std::endian::native == std::endian::big ? "big" : "little") + "\n";
  h += "encoding: gzip\n";
  h += "space origin: " + vector_text(g.origin[0], g.origin[1], g.origin[2]) + "\n\n";

  OutputFile out(path);
  out.write(h.data(), h.size());
  DeflateStream z(out.writer(), DeflateFormat::Gzip, 1);
  z.write(v.bytes(), v.byte_size());
  z.finish();
  out.commit();
}

}  // namespace io
}  // namespace ve
