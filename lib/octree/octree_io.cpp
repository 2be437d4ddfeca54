// The .veoct file format (lib/octree/README.md, "File format"): magic, version, endianness mark, sizes, a zlib payload
// and a CRC-32 of everything before it. Every field is validated before use.
#include <libdeflate.h>
#include <zlib.h>

#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <memory>

#include "io/atomic_file.h"
#include "io/gzip.h"
#include "octree/octree.h"
#include "io/volume_io.h"

namespace ve {

namespace {

// The payload's deflate level (libdeflate's). On the 66 M-voxel stand-in of scripts/bench-scale.sh (an 8.1 MB
// payload, CPU time, best of 5): zlib's level 6, the format's first, 385 ms and 4.543 MB; libdeflate's 6 98 ms and
// 4.514 MB, its 1 54 ms and 4.717 MB, its 9 219 ms and 4.469 MB (zlib's 1: 121 ms, 4.750 MB). The same bytes for
// the same octree on every run and thread count; readers inflate any zlib stream, so older files read as before.
constexpr int kPayloadLevel = 6;

constexpr char kMagic[8] = {'V', 'E', 'O', 'C', 'T', 'R', 'E', 'E'};
constexpr uint32_t kVersion = 1;
constexpr uint32_t kEndianMark = 0x01020304;
constexpr std::size_t kPreamble = 8 + 4 + 4 + 8 + 8;

class Writer {
 public:
  template <class T>
  void put(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    const auto* p = reinterpret_cast<const char*>(&v);
    out_.append(p, sizeof(T));
  }
  void put_bytes(const void* p, std::size_t n) { out_.append(static_cast<const char*>(p), n); }
  void put_string(const std::string& s) {
    put(static_cast<uint32_t>(s.size()));
    out_.append(s);
  }
  std::string& str() { return out_; }

 private:
  std::string out_;
};

class Reader {
 public:
  Reader(const std::string& data, const std::string& path) : data_(data), path_(path) {}
  template <class T>
  T get() {
    T v;
    need(sizeof(T));
    std::memcpy(&v, data_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  void get_bytes(void* p, std::size_t n) {
    need(n);
    std::memcpy(p, data_.data() + pos_, n);
    pos_ += n;
  }
  std::string get_string(std::size_t max_len) {
    const auto n = get<uint32_t>();
    if (n > max_len) fail("string too long");
    need(n);
    std::string s = data_.substr(pos_, n);
    pos_ += n;
    return s;
  }
  std::size_t remaining() const { return data_.size() - pos_; }
  [[noreturn]] void fail(const std::string& what) const { throw InputError(path_, "corrupt octree: " + what); }

 private:
  void need(std::size_t n) const {
    if (n > remaining()) fail("payload ends early");
  }
  const std::string& data_;
  const std::string& path_;
  std::size_t pos_ = 0;
};

}  // namespace

std::string Octree::serialize() const {
  Writer w;
  for (int a = 0; a < 3; ++a) w.put(grid_.size[a]);
  for (double v : grid_.spacing) w.put(v);
  for (double v : grid_.origin) w.put(v);
  for (double v : grid_.direction) w.put(v);
  w.put(static_cast<int32_t>(n_));
  w.put(static_cast<uint8_t>(scan_type_));
  w.put(static_cast<uint8_t>(has_labels_));
  w.put(volume_crc_);
  w.put(labels_crc_);
  w.put(static_cast<uint64_t>(organ_ranges_.size()));
  w.put_bytes(organ_ranges_.data(), organ_ranges_.size());
  w.put(static_cast<uint32_t>(objects_.size()));
  for (const auto& o : objects_) {
    const auto& f = o.field;
    w.put(f.label);
    w.put_string(f.name);
    w.put(static_cast<uint8_t>(f.kind));
    w.put(f.offset);
    w.put(f.floor);
    w.put(static_cast<uint8_t>(f.floor_given));
    for (auto v : f.box_origin) w.put(v);
    const bool has_field = f.kind == FieldKind::Volume && !f.field.empty();
    for (int a = 0; a < 3; ++a) w.put(has_field ? f.field.grid().size[a] : int64_t{0});
    w.put(f.outside);
    if (has_field) w.put_bytes(f.field.bytes(), f.field.byte_size());
    w.put(static_cast<uint64_t>(o.nodes.size()));
    for (const auto& n : o.nodes) {
      w.put(n.min);
      w.put(n.max);
      w.put(n.first_child);
      w.put(n.child_mask);
    }
  }
  const std::string& raw = w.str();
  const std::unique_ptr<libdeflate_compressor, void (*)(libdeflate_compressor*)> deflater(
      libdeflate_alloc_compressor(kPayloadLevel), libdeflate_free_compressor);
  if (!deflater) throw std::runtime_error("octree: cannot start compression");
  std::string packed(libdeflate_zlib_compress_bound(deflater.get(), raw.size()), '\0');
  const std::size_t packed_size =
      libdeflate_zlib_compress(deflater.get(), raw.data(), raw.size(), packed.data(), packed.size());
  if (packed_size == 0) throw std::runtime_error("octree: compression failed");
  packed.resize(packed_size);
  Writer file;
  file.put_bytes(kMagic, 8);
  file.put(kVersion);
  file.put(kEndianMark);
  file.put(static_cast<uint64_t>(raw.size()));
  file.put(static_cast<uint64_t>(packed.size()));
  file.put_bytes(packed.data(), packed.size());
  const auto crc = static_cast<uint32_t>(
      crc32(0L, reinterpret_cast<const Bytef*>(file.str().data()), static_cast<uInt>(file.str().size())));
  file.put(crc);
  return std::move(file.str());
}

Octree Octree::deserialize(const std::string& bytes, const std::string& path) {
  if (bytes.size() < kPreamble + 4) throw InputError(path, "not an octree file (too short)");
  if (std::memcmp(bytes.data(), kMagic, 8) != 0) throw InputError(path, "not an octree file (wrong magic)");
  Reader pre(bytes, path);
  char magic[8];
  pre.get_bytes(magic, 8);
  const auto version = pre.get<uint32_t>();
  const auto endian = pre.get<uint32_t>();
  if (endian != kEndianMark) throw InputError(path, "octree written with another byte order");
  if (version != kVersion)
    throw InputError(path, "octree format version " + std::to_string(version) + ", this build reads version " +
                               std::to_string(kVersion) + "; rebuild it with vebuild-octree");
  const auto raw_size = pre.get<uint64_t>();
  const auto packed_size = pre.get<uint64_t>();
  if (packed_size != bytes.size() - kPreamble - 4) throw InputError(path, "truncated or padded octree file");
  uint32_t stored_crc;
  std::memcpy(&stored_crc, bytes.data() + bytes.size() - 4, 4);
  const auto crc =
      static_cast<uint32_t>(crc32(0L, reinterpret_cast<const Bytef*>(bytes.data()), static_cast<uInt>(bytes.size() - 4)));
  if (crc != stored_crc) throw InputError(path, "octree file is damaged (checksum mismatch)");
  if (raw_size > ReadOptions::default_memory_limit()) throw InputError(path, "octree payload larger than the memory limit");
  // A matching CRC proves the file intact, not its sizes honest: a payload size that deflate cannot reach from this
  // many bytes would allocate up to the memory limit before a single byte is inflated.
  if (raw_size / kMaxDeflateRatio > packed_size + 64)
    throw InputError(path, "corrupt octree: " + std::to_string(packed_size) + " compressed bytes cannot hold a " +
                               std::to_string(raw_size) + "-byte payload");
  std::string raw(static_cast<std::size_t>(raw_size), '\0');
  uLongf out_len = static_cast<uLongf>(raw_size);
  if (uncompress(reinterpret_cast<Bytef*>(raw.data()), &out_len, reinterpret_cast<const Bytef*>(bytes.data() + kPreamble),
                 static_cast<uLong>(packed_size)) != Z_OK ||
      out_len != raw_size)
    throw InputError(path, "corrupt octree: payload does not decompress");

  Reader r(raw, path);
  Octree t;
  for (int a = 0; a < 3; ++a) {
    t.grid_.size[a] = r.get<int64_t>();
    if (t.grid_.size[a] < 2 || t.grid_.size[a] > (int64_t{1} << 20)) r.fail("grid size out of range");
  }
  if (t.grid_.voxel_count() > (int64_t{1} << 36)) r.fail("grid too large");
  for (auto& v : t.grid_.spacing) v = r.get<double>();
  for (auto& v : t.grid_.origin) v = r.get<double>();
  for (auto& v : t.grid_.direction) v = r.get<double>();
  for (double v : t.grid_.spacing)
    if (!(v > 0) || !std::isfinite(v)) r.fail("spacing must be positive");
  for (double v : t.grid_.origin)
    if (!std::isfinite(v)) r.fail("origin not finite");
  for (double v : t.grid_.direction)
    if (!std::isfinite(v)) r.fail("direction not finite");
  t.n_ = r.get<int32_t>();
  if (t.n_ < kMinMacroCell || t.n_ > kMaxMacroCell) r.fail("macro-cell size out of range");
  const auto type = r.get<uint8_t>();
  if (type > static_cast<uint8_t>(ScalarType::Float32) || type == static_cast<uint8_t>(ScalarType::Int32))
    r.fail("unknown scan type");
  t.scan_type_ = static_cast<ScalarType>(type);
  t.has_labels_ = r.get<uint8_t>() != 0;
  t.volume_crc_ = r.get<uint32_t>();
  t.labels_crc_ = r.get<uint32_t>();
  t.cells_ = {static_cast<int32_t>(t.grid_.size[0] - 1), static_cast<int32_t>(t.grid_.size[1] - 1),
              static_cast<int32_t>(t.grid_.size[2] - 1)};
  t.levels_ = make_octree_levels(t.cells_, t.n_);
  const auto node_count = static_cast<uint64_t>(t.levels_.back().offset + 1);
  const auto range_bytes = r.get<uint64_t>();
  if (range_bytes != node_count * 2 * scalar_size(t.scan_type_)) r.fail("node count does not match the grid");
  if (range_bytes > r.remaining()) r.fail("payload ends early");
  t.organ_ranges_.resize(static_cast<std::size_t>(range_bytes));
  r.get_bytes(t.organ_ranges_.data(), t.organ_ranges_.size());
  const auto objects = r.get<uint32_t>();
  if (objects > 65535) r.fail("too many objects");
  for (uint32_t oi = 0; oi < objects; ++oi) {
    ObjectTree o;
    auto& f = o.field;
    f.label = r.get<uint32_t>();
    if (f.label < 1 || f.label > 65535) r.fail("object label out of range");
    f.name = r.get_string(4096);
    const auto kind = r.get<uint8_t>();
    if (kind > static_cast<uint8_t>(FieldKind::Volume)) r.fail("unknown field kind");
    f.kind = static_cast<FieldKind>(kind);
    f.offset = r.get<double>();
    f.floor = r.get<double>();
    f.floor_given = r.get<uint8_t>() != 0;
    if (!std::isfinite(f.offset) || !std::isfinite(f.floor)) r.fail("object parameters not finite");
    for (auto& v : f.box_origin) v = r.get<int64_t>();
    std::array<int64_t, 3> fs{};
    for (auto& v : fs) v = r.get<int64_t>();
    f.outside = r.get<float>();
    if (f.kind == FieldKind::Volume) {
      for (int a = 0; a < 3; ++a)
        // Compared as a difference: the sum of two hostile int64 values can overflow.
        if (fs[a] < 1 || f.box_origin[a] < 0 || f.box_origin[a] > t.grid_.size[a] - fs[a])
          r.fail("field box outside the grid");
      Grid g = t.grid_;
      g.size = fs;
      g.origin = t.grid_.index_to_world({double(f.box_origin[0]), double(f.box_origin[1]), double(f.box_origin[2])});
      const uint64_t bytes_needed = static_cast<uint64_t>(g.voxel_count()) * 4;
      if (bytes_needed > r.remaining()) r.fail("payload ends early");
      f.field = Volume(g, ScalarType::Float32);
      r.get_bytes(f.field.bytes(), f.field.byte_size());
    } else if (fs[0] != 0 || fs[1] != 0 || fs[2] != 0) {
      r.fail("field box on a label object");
    }
    const auto count = r.get<uint64_t>();
    if (count > node_count || count * 13 > r.remaining()) r.fail("object node count out of range");
    o.nodes.resize(static_cast<std::size_t>(count));
    for (auto& n : o.nodes) {
      n.min = r.get<float>();
      n.max = r.get<float>();
      n.first_child = r.get<uint32_t>();
      n.child_mask = r.get<uint8_t>();
      if (!(n.min <= n.max)) r.fail("object node range inverted or NaN");
    }
    // The layout must be exactly breadth-first from the root, every leaf on level 0 and every child inside the
    // grid: this rules out cycles and out-of-range indices before the renderer follows a single link.
    if (!o.nodes.empty()) {
      struct At {
        int level;
        Int3 c;
      };
      std::vector<At> where(o.nodes.size());
      where[0] = {t.top_level(), {0, 0, 0}};
      uint64_t next = 1;
      for (std::size_t q = 0; q < o.nodes.size(); ++q) {
        const auto& n = o.nodes[q];
        const int level = where[q].level;
        if (level == 0) {
          if (n.child_mask != 0) r.fail("leaf with children");
          continue;
        }
        if (n.child_mask == 0) r.fail("inner node without children");
        if (n.first_child != next) r.fail("child index out of order");
        const auto& down = t.levels_[static_cast<std::size_t>(level - 1)];
        for (int b = 0; b < 8; ++b) {
          if (!(n.child_mask & (1u << b))) continue;
          if (next >= o.nodes.size()) r.fail("child index out of range");
          const Int3 cc{2 * where[q].c[0] + (b & 1), 2 * where[q].c[1] + ((b >> 1) & 1), 2 * where[q].c[2] + ((b >> 2) & 1)};
          if (cc[0] >= down.dims[0] || cc[1] >= down.dims[1] || cc[2] >= down.dims[2]) r.fail("child outside the grid");
          where[static_cast<std::size_t>(next)] = {level - 1, cc};
          ++next;
        }
      }
      if (next != o.nodes.size()) r.fail("unreachable object nodes");
    }
    t.objects_.push_back(std::move(o));
  }
  if (r.remaining() != 0) r.fail("trailing bytes in payload");
  return t;
}

void Octree::write(const std::string& path) const { write_file_atomically(path, serialize()); }

Octree Octree::read(const std::string& path) {
  // Checked before opening: opening a FIFO blocks until a writer comes, and a folder opens but has no size.
  std::error_code ec;
  if (std::filesystem::exists(path, ec) && !std::filesystem::is_regular_file(path, ec))
    throw InputError(path, "not a regular file");
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(path, "cannot open");
  f.seekg(0, std::ios::end);
  const auto size = f.tellg();
  if (size < 0) throw InputError(path, "cannot read");
  if (static_cast<uint64_t>(size) > ReadOptions::default_memory_limit()) throw InputError(path, "file too large");
  f.seekg(0);
  std::string bytes(static_cast<std::size_t>(size), '\0');
  f.read(bytes.data(), size);
  if (!f) throw InputError(path, "cannot read");
  return deserialize(bytes, path);
}

void Octree::check_matches(const Volume& scan, const Volume* labels, const std::string& path) const {
  if (!scan.grid().same_geometry(grid_))
    throw InputError(path, "octree was built for a " + grid_.describe() + " grid, the volume is " + scan.grid().describe());
  if (scan.type() != scan_type_ || scan.crc32() != volume_crc_)
    throw InputError(path, "octree was built from another volume (checksum differs); rebuild it with vebuild-octree");
  if (has_labels_ && !labels) throw InputError(path, "octree was built with labels; pass the same --labels");
  if (labels && !has_labels_) throw InputError(path, "octree was built without labels; rebuild it with --labels");
  if (labels && labels->crc32() != labels_crc_)
    throw InputError(path, "octree was built from other labels (checksum differs); rebuild it with vebuild-octree");
}

}  // namespace ve
