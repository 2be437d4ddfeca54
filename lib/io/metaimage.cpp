// MetaImage (.mha with the data after the header, .mhd with a separate data file), raw or zlib-compressed.
// Its world is ITK's, LPS already: Offset and TransformMatrix are taken as they are, and AnatomicalOrientation,
// a mere label, is ignored.
#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <map>

#include "io/volume_io.h"
#include "io/volume_io_detail.h"

namespace ve {

namespace {

using io::FileType;

struct ParsedHeader {
  std::map<std::string, std::string> fields;  // by lower-case key
  std::uint64_t data_offset = 0;
};

ParsedHeader parse_header(io::InputFile& file) {
  const std::string text = file.read_prefix(io::kMaxTextHeader + 1);
  const std::string& path = file.path();
  ParsedHeader h;
  std::size_t pos = 0;
  int line_no = 0;
  while (true) {
    if (pos >= text.size()) {
      if (text.size() > io::kMaxTextHeader) throw InputError(path, "header longer than 1 MiB");
      throw InputError(path, line_no == 0 ? "empty file" : "header has no ElementDataFile line");
    }
    const std::size_t nl = text.find('\n', pos);
    if (nl == std::string::npos && text.size() > io::kMaxTextHeader) throw InputError(path, "header longer than 1 MiB");
    const std::size_t end = nl == std::string::npos ? text.size() : nl;
    const std::string_view line = io::trim(std::string_view(text.data() + pos, end - pos));
    pos = nl == std::string::npos ? text.size() : nl + 1;
    ++line_no;
    if (line.empty() || line.front() == '#') continue;
    const std::size_t eq = line.find('=');
    if (eq == std::string_view::npos || eq == 0) {
      throw InputError(path, line_no == 1 ? "not a MetaImage file (no 'Key = Value' header)"
                                          : "line " + std::to_string(line_no) + " of the header is not 'Key = Value'");
    }
    const std::string key = io::lower(io::trim(line.substr(0, eq)));
    h.fields[key] = std::string(io::trim(line.substr(eq + 1)));
    // ElementDataFile is always the last field; binary data may follow on the very next byte.
    if (key == "elementdatafile") {
      h.data_offset = pos;
      break;
    }
  }
  if (!h.fields.count("ndims") || !h.fields.count("dimsize") || !h.fields.count("elementtype"))
    throw InputError(path, "not a MetaImage image: NDims, DimSize or ElementType missing");
  return h;
}

FileType parse_type(const std::string& value, const std::string& path) {
  static const std::map<std::string, FileType> types = {
      {"MET_UCHAR", FileType::UInt8},        {"MET_CHAR", FileType::Int8},
      {"MET_USHORT", FileType::UInt16},      {"MET_SHORT", FileType::Int16},
      {"MET_INT", FileType::Int32},          {"MET_UINT", FileType::UInt32},
      {"MET_LONG_LONG", FileType::Int64},    {"MET_ULONG_LONG", FileType::UInt64},
      {"MET_FLOAT", FileType::Float32},      {"MET_DOUBLE", FileType::Float64},
  };
  const auto it = types.find(value);
  if (it == types.end()) throw InputError(path, "unsupported ElementType '" + value + "'");
  return it->second;
}

const char* met_type_name(ScalarType t) {
  switch (t) {
    case ScalarType::UInt8: return "MET_UCHAR";
    case ScalarType::Int8: return "MET_CHAR";
    case ScalarType::UInt16: return "MET_USHORT";
    case ScalarType::Int16: return "MET_SHORT";
    case ScalarType::Int32: return "MET_INT";
    case ScalarType::Float32: return "MET_FLOAT";
    case ScalarType::Float64: return "MET_DOUBLE";
  }
  return "?";
}

bool parse_bool(const std::string& v, const std::string& path, const char* key) {
  const std::string s = io::lower(v);
  if (s == "true" || s == "t" || s == "1" || s == "yes") return true;
  if (s == "false" || s == "f" || s == "0" || s == "no") return false;
  throw InputError(path, std::string("bad ") + key + " '" + v + "'");
}

const std::string* find(const ParsedHeader& h, std::initializer_list<const char*> keys) {
  for (const char* k : keys) {
    const auto it = h.fields.find(k);
    if (it != h.fields.end()) return &it->second;
  }
  return nullptr;
}

Volume read_metaimage_impl(const std::string& path, const ReadOptions& options) {
  io::InputFile header_file(path);
  const ParsedHeader h = parse_header(header_file);

  if (const std::string* ot = find(h, {"objecttype"}); ot && io::lower(*ot) != "image")
    throw InputError(path, "MetaImage object type '" + *ot + "' is not an image");
  const auto ndims_v = io::parse_int(*find(h, {"ndims"}));
  if (!ndims_v || *ndims_v < 1 || *ndims_v > 16) throw InputError(path, "bad NDims");
  const int64_t ndims = *ndims_v;
  if (ndims < 3) throw InputError(path, std::to_string(ndims) + "-D image: only 3-D volumes are read");

  std::vector<int64_t> dims;
  for (std::string_view w : io::split_words(*find(h, {"dimsize"}))) {
    const auto v = io::parse_int(w);
    if (!v || *v <= 0) throw InputError(path, "bad DimSize entry '" + std::string(w) + "'");
    dims.push_back(*v);
  }
  if (static_cast<int64_t>(dims.size()) != ndims) throw InputError(path, "DimSize does not have NDims entries");
  for (int64_t a = 3; a < ndims; ++a)
    if (dims[a] != 1)
      throw InputError(path, std::to_string(ndims) + "-D image with " + std::to_string(dims[a]) +
                                 " samples on axis " + std::to_string(a) + ": only 3-D volumes are read");

  const FileType type = parse_type(*find(h, {"elementtype"}), path);
  if (const std::string* ch = find(h, {"elementnumberofchannels"}); ch && io::parse_int(*ch) != 1)
    throw InputError(path, "images of " + *ch + " channels are not read, only scalar ones");
  if (const std::string* bd = find(h, {"binarydata"}); bd && !parse_bool(*bd, path, "BinaryData"))
    throw InputError(path, "ASCII MetaImage data are not supported");

  const auto numbers = [&](std::initializer_list<const char*> keys, std::size_t count) -> std::vector<double> {
    const std::string* s = find(h, keys);
    if (!s) return {};
    std::vector<double> v = io::parse_doubles(*s, path, *keys.begin());
    if (v.size() != count)
      throw InputError(path, std::string(*keys.begin()) + " has " + std::to_string(v.size()) + " numbers, not " +
                                 std::to_string(count));
    return v;
  };
  const auto n = static_cast<std::size_t>(ndims);
  std::vector<double> spacing = numbers({"elementspacing"}, n);
  if (spacing.empty()) spacing = numbers({"elementsize"}, n);
  if (spacing.empty()) spacing.assign(n, 1.0);
  std::vector<double> offset = numbers({"offset", "position", "origin"}, n);
  if (offset.empty()) offset.assign(n, 0.0);
  std::vector<double> matrix = numbers({"transformmatrix", "rotation", "orientation"}, n * n);

  Grid grid;
  Mat3 m{};
  for (int c = 0; c < 3; ++c) {
    grid.size[c] = dims[c];
    grid.origin[c] = offset[c];
    // Each run of NDims numbers is the direction of one axis (ITK's convention), so they fill columns.
    for (int r = 0; r < 3; ++r) {
      const double d = matrix.empty() ? (r == c ? 1.0 : 0.0) : matrix[c * n + r];
      m[r * 3 + c] = d * spacing[c];
    }
  }
  io::set_axes_from_matrix(grid, m, path);

  bool big_endian = false;
  if (const std::string* msb = find(h, {"binarydatabyteordermsb", "elementbyteordermsb"}))
    big_endian = parse_bool(*msb, path, "BinaryDataByteOrderMSB");
  const bool compressed = find(h, {"compresseddata"}) && parse_bool(*find(h, {"compresseddata"}), path, "CompressedData");
  int64_t header_size = 0;
  if (const std::string* hs = find(h, {"headersize"})) {
    const auto v = io::parse_int(*hs);
    if (!v || *v < -1) throw InputError(path, "bad HeaderSize '" + *hs + "'");
    header_size = *v;
  }
  if (header_size == -1 && compressed) throw InputError(path, "HeaderSize -1 is only allowed with uncompressed data");

  const std::uint64_t bytes = io::checked_byte_count(grid.size, io::file_type_size(type), options.max_bytes, path);

  const std::string& df = *find(h, {"elementdatafile"});
  std::unique_ptr<io::InputFile> detached;
  io::InputFile* data = &header_file;
  std::string data_path = path;
  if (df == "LOCAL" || df == "local") {
    data->seek(h.data_offset);
  } else {
    if (df == "LIST" || df.find('%') != std::string::npos || df.empty())
      throw InputError(path, "ElementDataFile lists and patterns are not supported, only one data file");
    data_path = io::sibling_path(path, df);
    detached = std::make_unique<io::InputFile>(data_path);
    data = detached.get();
  }

  if (header_size == -1) {
    if (data->remaining() < bytes) {
      throw InputError(data_path, "truncated: " + std::to_string(bytes) + " bytes of voxel data expected, " +
                                      std::to_string(data->remaining()) + " in the file");
    }
    data->seek(data->size() - bytes);
  } else {
    data->seek(data->position() + static_cast<std::uint64_t>(header_size));
  }

  if (!compressed) {
    io::RawSource source(*data, bytes, true);
    return io::decode_voxels(source, type, big_endian, grid, options, data_path);
  }
  std::uint64_t csize = data->remaining();
  if (const std::string* cs = find(h, {"compresseddatasize"})) {
    const auto v = io::parse_int(*cs);
    if (!v || *v <= 0) throw InputError(path, "bad CompressedDataSize '" + *cs + "'");
    if (static_cast<std::uint64_t>(*v) > csize)
      throw InputError(data_path, "truncated: CompressedDataSize " + *cs + " but " + std::to_string(csize) +
                                      " bytes in the file");
    csize = static_cast<std::uint64_t>(*v);
  }
  io::check_compressed_size(csize, bytes, data_path);
  std::uint64_t left = csize;
  InflateStream z(
      [&](std::byte* dst, std::size_t cap) {
        const auto want = static_cast<std::size_t>(std::min<std::uint64_t>(cap, left));
        const std::size_t got = want == 0 ? 0 : data->read_some(dst, want);
        left -= got;
        return got;
      },
      data_path);
  io::InflateSource source(z, data_path);
  return io::decode_voxels(source, type, big_endian, grid, options, data_path);
}

std::string number(double v) {
  v += 0.0;  // no "-0" in the header
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

// ITK's label of an orientation: for each axis the side it comes *from* (identity in LPS is "RAI").
std::string orientation_label(const Mat3& d) {
  std::string s;
  for (int c = 0; c < 3; ++c) {
    int best = 0;
    for (int r = 1; r < 3; ++r)
      if (std::abs(d[r * 3 + c]) > std::abs(d[best * 3 + c])) best = r;
    const bool positive = d[best * 3 + c] > 0;
    s += positive ? "RAI"[best] : "LPS"[best];
  }
  return s;
}

}  // namespace

Volume read_metaimage(const std::string& path, const ReadOptions& options) {
  return io::guarded(path, [&] {
    return naming_the_referring_file(path, "its data file", [&] { return read_metaimage_impl(path, options); });
  });
}

namespace io {

void write_metaimage(const Volume& v, const std::string& path) {
  check_writable(v, path);
  const Grid& g = v.grid();
  const std::vector<std::byte> z =
      deflate_bytes(std::span<const std::byte>(v.bytes(), v.byte_size()), DeflateFormat::Zlib, 1);
  std::string h = "ObjectType = Image\nNDims = 3\nBinaryData = True\n";
  h += std::string("BinaryDataByteOrderMSB = ") + (std::endian::native == std::endian::big ? "True" : "False") + "\n";
  h += "CompressedData = True\nCompressedDataSize = " + std::to_string(z.size()) + "\n";
  h += "TransformMatrix =";
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < 3; ++r) h += " " + number(g.direction[r * 3 + c]);
  h += "\nOffset = " + number(g.origin[0]) + " " + number(g.origin[1]) + " " + number(g.origin[2]) + "\n";
  h += "CenterOfRotation = 0 0 0\n";
  h += "AnatomicalOrientation = " + orientation_label(g.direction) + "\n";
  h += "ElementSpacing = " + number(g.spacing[0]) + " " + number(g.spacing[1]) + " " + number(g.spacing[2]) + "\n";
  h += "DimSize = " + std::to_string(g.size[0]) + " " + std::to_string(g.size[1]) + " " + std::to_string(g.size[2]) + "\n";
  h += std::string("ElementType = ") + met_type_name(v.type()) + "\n";
  h += "ElementDataFile = LOCAL\n";
  OutputFile out(path);
  out.write(h.data(), h.size());
  out.write(z.data(), z.size());
  out.commit();
}

}  // namespace io
}  // namespace ve
