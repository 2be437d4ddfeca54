#include "io/volume_io_detail.h"

#include <sys/stat.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <utility>

#include "io/atomic_file.h"
#include "core/error.h"
#include "core/huge_pages.h"

namespace ve::io {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------------- files

InputFile::InputFile(const std::string& path) : path_(path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(path, "no such file");
  if (fs::is_directory(path, ec)) throw InputError(path, "is a folder, not a file");
  // Before opening: opening a FIFO blocks until someone writes to it, so a header naming one as its data file
  // would hang the reader.
  if (!fs::is_regular_file(path, ec)) throw InputError(path, "not a regular file");
  f_ = std::fopen(path.c_str(), "rb");
  if (f_ == nullptr) throw InputError(path, std::string("cannot open: ") + std::strerror(errno));
  struct stat st {};
  if (::fstat(::fileno(f_), &st) != 0 || !S_ISREG(st.st_mode)) {
    std::fclose(f_);
    f_ = nullptr;
    throw InputError(path, "not a regular file");
  }
  size_ = static_cast<std::uint64_t>(st.st_size);
}

InputFile::~InputFile() {
  if (f_ != nullptr) std::fclose(f_);
}

std::uint64_t InputFile::position() const {
  const auto p = ::ftello(f_);
  return p < 0 ? 0 : static_cast<std::uint64_t>(p);
}

void InputFile::seek(std::uint64_t offset) {
  if (offset > size_) throw InputError(path_, "truncated: data would start at byte " + std::to_string(offset) +
                                                  " of a " + std::to_string(size_) + "-byte file");
  if (::fseeko(f_, static_cast<off_t>(offset), SEEK_SET) != 0) throw InputError(path_, "cannot seek");
}

std::size_t InputFile::read_some(std::byte* dst, std::size_t n) {
  const std::size_t got = std::fread(dst, 1, n, f_);
  if (got < n && std::ferror(f_)) throw InputError(path_, std::string("read error: ") + std::strerror(errno));
  return got;
}

void InputFile::read_exact(std::byte* dst, std::size_t n, std::string_view what) {
  const std::size_t got = read_some(dst, n);
  if (got < n) {
    throw InputError(path_, "truncated " + std::string(what) + ": file ends after " + std::to_string(got) + " of " +
                                std::to_string(n) + " bytes");
  }
}

std::string InputFile::read_prefix(std::size_t max) {
  std::string s(static_cast<std::size_t>(std::min<std::uint64_t>(max, remaining())), '\0');
  s.resize(read_some(reinterpret_cast<std::byte*>(s.data()), s.size()));
  return s;
}

ByteReader InputFile::reader() {
  return [this](std::byte* dst, std::size_t cap) { return read_some(dst, cap); };
}

struct OutputFile::Impl {
  explicit Impl(const std::string& p) : atomic(p) {}
  AtomicFile atomic;
  std::FILE* f = nullptr;
};

OutputFile::OutputFile(const std::string& path) : impl_(std::make_unique<Impl>(path)) {
  impl_->f = std::fopen(impl_->atomic.temp_path().c_str(), "wb");
  if (impl_->f == nullptr) throw InputError(path, std::string("cannot open for writing: ") + std::strerror(errno));
}

OutputFile::~OutputFile() {
  if (impl_->f != nullptr) std::fclose(impl_->f);
}

void OutputFile::write(const void* data, std::size_t n) {
  if (n > 0 && std::fwrite(data, 1, n, impl_->f) != n)
    throw InputError(impl_->atomic.final_path(), std::string("write failed: ") + std::strerror(errno));
}

ByteWriter OutputFile::writer() {
  return [this](const std::byte* p, std::size_t n) { write(p, n); };
}

void OutputFile::commit() {
  std::FILE* f = impl_->f;
  impl_->f = nullptr;
  if (std::fflush(f) != 0 || std::fclose(f) != 0)
    throw InputError(impl_->atomic.final_path(), std::string("write failed: ") + std::strerror(errno));
  impl_->atomic.commit();
}

// ---------------------------------------------------------------------------------------------- types

std::size_t file_type_size(FileType t) {
  switch (t) {
    case FileType::UInt8:
    case FileType::Int8: return 1;
    case FileType::UInt16:
    case FileType::Int16: return 2;
    case FileType::Int32:
    case FileType::UInt32:
    case FileType::Float32: return 4;
    case FileType::Float64:
    case FileType::Int64:
    case FileType::UInt64: return 8;
  }
  return 1;
}

const char* file_type_name(FileType t) {
  switch (t) {
    case FileType::UInt32: return "uint32";
    case FileType::Int64: return "int64";
    case FileType::UInt64: return "uint64";
    default: return scalar_name(static_cast<ScalarType>(t));
  }
}

std::uint64_t checked_byte_count(const std::array<int64_t, 3>& size, std::size_t element_size, std::uint64_t max_bytes,
                                 const std::string& path) {
  std::uint64_t bytes = element_size;
  for (int a = 0; a < 3; ++a) {
    if (size[a] <= 0) throw InputError(path, "image size " + std::to_string(size[a]) + " on axis " + std::to_string(a));
    if (__builtin_mul_overflow(bytes, static_cast<std::uint64_t>(size[a]), &bytes))
      throw InputError(path, "image sizes overflow");
  }
  if (bytes > max_bytes || bytes > static_cast<std::uint64_t>(std::numeric_limits<std::ptrdiff_t>::max())) {
    throw InputError(path, "image of " + std::to_string(size[0]) + " x " + std::to_string(size[1]) + " x " +
                               std::to_string(size[2]) + " voxels needs " + std::to_string(bytes) +
                               " bytes, more than the limit of " + std::to_string(max_bytes));
  }
  return bytes;
}

// ---------------------------------------------------------------------------------------------- sources

RawSource::RawSource(InputFile& file, std::uint64_t length, bool exact_end)
    : file_(file), end_(file.position() + length), exact_end_(exact_end) {
  const std::uint64_t have = file.remaining();
  if (have < length) {
    throw InputError(file.path(), "truncated: " + std::to_string(length) + " bytes of voxel data expected, " +
                                      std::to_string(have) + " in the file");
  }
  if (exact_end && have > length) {
    throw InputError(file.path(), std::to_string(have - length) + " bytes more than the " + std::to_string(length) +
                                      " bytes of voxel data the header describes");
  }
}

void RawSource::read_exact(std::byte* dst, std::size_t n, std::string_view what) { file_.read_exact(dst, n, what); }

void RawSource::expect_end() {
  if (exact_end_ && file_.position() != end_) throw InputError(file_.path(), "data size differs from the header's");
}

void InflateSource::expect_end() {
  if (!stream_.at_end())
    throw InputError(path_, "the compressed data inflate past the " + std::to_string(stream_.total_out()) +
                                " bytes the header describes");
}

void check_compressed_size(std::uint64_t compressed_bytes, std::uint64_t expected_bytes, const std::string& path) {
  // zlib's headers and a little slack for the smallest streams.
  if (expected_bytes / kMaxDeflateRatio > compressed_bytes + 64) {
    throw InputError(path, std::to_string(compressed_bytes) + " compressed bytes cannot hold the " +
                               std::to_string(expected_bytes) + " bytes of voxel data the header describes");
  }
}

// ---------------------------------------------------------------------------------------------- decoding

namespace {

void swap_bytes(std::byte* p, std::size_t count, std::size_t width) {
  switch (width) {
    case 2:
      for (std::size_t i = 0; i < count; ++i, p += 2) {
        uint16_t x;
        std::memcpy(&x, p, 2);
        x = __builtin_bswap16(x);
        std::memcpy(p, &x, 2);
      }
      break;
    case 4:
      for (std::size_t i = 0; i < count; ++i, p += 4) {
        uint32_t x;
        std::memcpy(&x, p, 4);
        x = __builtin_bswap32(x);
        std::memcpy(p, &x, 4);
      }
      break;
    case 8:
      for (std::size_t i = 0; i < count; ++i, p += 8) {
        uint64_t x;
        std::memcpy(&x, p, 8);
        x = __builtin_bswap64(x);
        std::memcpy(p, &x, 8);
      }
      break;
    default: break;
  }
}

template <class T>
void check_finite(const T* p, std::size_t n, const std::string& path) {
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(p[i])) {
      throw InputError(path, std::string(std::isnan(p[i]) ? "NaN" : "infinite") + " voxel value at voxel " +
                                 std::to_string(i));
    }
  }
}

template <class W>
Volume narrow_to_int32(const std::byte* raw, const Grid& grid, const std::string& path, FileType type) {
  Volume out(grid, ScalarType::Int32);
  int32_t* dst = out.data<int32_t>();
  const auto n = static_cast<std::size_t>(grid.voxel_count());
  for (std::size_t i = 0; i < n; ++i) {
    W w;
    std::memcpy(&w, raw + i * sizeof(W), sizeof(W));
    if (!std::in_range<int32_t>(w)) {
      throw InputError(path, std::string(file_type_name(type)) + " voxel value " + std::to_string(w) +
                                 " does not fit the int32 it is read as");
    }
    dst[i] = static_cast<int32_t>(w);
  }
  return out;
}

}  // namespace

namespace {

// What every source needs once the bytes are in memory: byte order, wide integers narrowed, floats checked.
// `raw` holds the file's bytes for `grid`; for our own types it becomes the volume's buffer.
Volume finish_voxels(std::shared_ptr<std::byte[]> raw, FileType type, bool big_endian, const Grid& grid,
                     const std::string& path) {
  const std::size_t width = file_type_size(type);
  const auto count = static_cast<std::size_t>(grid.voxel_count());
  if (width > 1 && big_endian != (std::endian::native == std::endian::big)) swap_bytes(raw.get(), count, width);
  if (type == FileType::UInt32) return narrow_to_int32<uint32_t>(raw.get(), grid, path, type);
  if (type == FileType::Int64) return narrow_to_int32<int64_t>(raw.get(), grid, path, type);
  if (type == FileType::UInt64) return narrow_to_int32<uint64_t>(raw.get(), grid, path, type);
  Volume v(grid, static_cast<ScalarType>(type), std::move(raw));
  if (v.type() == ScalarType::Float32) check_finite(v.data<float>(), count, path);
  if (v.type() == ScalarType::Float64) check_finite(v.data<double>(), count, path);
  return v;
}

// Uninitialised: every byte is written by the reader before it is used, and the pages are touched only then.
std::shared_ptr<std::byte[]> uninitialised_bytes(std::uint64_t n) {
  std::shared_ptr<std::byte[]> p(new std::byte[static_cast<std::size_t>(n)]);
  advise_huge_pages(p.get(), static_cast<std::size_t>(n));
  return p;
}

}  // namespace

Volume decode_voxels(ByteSource& source, FileType type, bool big_endian, const Grid& grid, const ReadOptions& options,
                     const std::string& path) {
  const std::uint64_t bytes = checked_byte_count(grid.size, file_type_size(type), options.max_bytes, path);
  std::shared_ptr<std::byte[]> raw = uninitialised_bytes(bytes);
  source.read_exact(raw.get(), bytes, "voxel data");
  source.expect_end();
  return finish_voxels(std::move(raw), type, big_endian, grid, path);
}

Volume inflate_voxels(InputFile& file, std::uint64_t skip, std::string_view skip_what, FileType type, bool big_endian,
                      const Grid& grid, const ReadOptions& options, const std::string& path) {
  const std::uint64_t bytes = checked_byte_count(grid.size, file_type_size(type), options.max_bytes, path);
  const std::uint64_t start = file.position();
  const std::uint64_t compressed = file.remaining();
  check_compressed_size(compressed, skip + bytes, path);
  // Deflate's stored blocks cost 5 bytes in 65535, gzip's header and trailer a few dozen: a file larger than that
  // (many empty members, trailing bytes) is left to the streaming reader rather than held in memory.
  const std::uint64_t inflated = skip + bytes;
  const bool whole = inflated <= options.max_bytes && compressed <= inflated + inflated / 8192 + (1u << 20);
  if (whole) {
    std::unique_ptr<std::byte[]> in(new std::byte[static_cast<std::size_t>(compressed)]);
    advise_huge_pages(in.get(), static_cast<std::size_t>(compressed));
    file.read_exact(in.get(), static_cast<std::size_t>(compressed), "compressed data");
    std::shared_ptr<std::byte[]> out = uninitialised_bytes(inflated);
    if (gunzip_whole({in.get(), static_cast<std::size_t>(compressed)}, {out.get(), static_cast<std::size_t>(inflated)})) {
      in.reset();
      // The voxels stay where they were inflated unless the skip leaves them misaligned for their type.
      if (skip % alignof(std::max_align_t) != 0) std::memmove(out.get(), out.get() + skip, static_cast<std::size_t>(bytes));
      const std::size_t at = skip % alignof(std::max_align_t) != 0 ? 0 : static_cast<std::size_t>(skip);
      return finish_voxels(std::shared_ptr<std::byte[]>(out, out.get() + at), type, big_endian, grid, path);
    }
    file.seek(start);
  }
  InflateStream z(file.reader(), path);
  z.skip(skip, skip_what);
  InflateSource source(z, path);
  return decode_voxels(source, type, big_endian, grid, options, path);
}

// ---------------------------------------------------------------------------------------------- rescale

namespace {

bool fits(ScalarType t, int64_t lo, int64_t hi) {
  auto in = [&](auto lim_lo, auto lim_hi) {
    return lo >= static_cast<int64_t>(lim_lo) && hi <= static_cast<int64_t>(lim_hi);
  };
  switch (t) {
    case ScalarType::UInt8: return in(0, 255);
    case ScalarType::Int8: return in(-128, 127);
    case ScalarType::UInt16: return in(0, 65535);
    case ScalarType::Int16: return in(-32768, 32767);
    case ScalarType::Int32: return in(std::numeric_limits<int32_t>::min(), std::numeric_limits<int32_t>::max());
    default: return false;
  }
}

}  // namespace

Volume apply_rescale(Volume v, std::span<const Rescale> per_slice, const std::string& path) {
  if (per_slice.empty()) return v;
  const Grid& g = v.grid();
  const int64_t nz = g.size[2];
  const auto slice_voxels = static_cast<std::size_t>(g.size[0] * g.size[1]);
  if (per_slice.size() != 1 && static_cast<int64_t>(per_slice.size()) != nz)
    throw std::logic_error("apply_rescale: one rescale for all or one a slice");
  const auto at = [&](int64_t k) -> const Rescale& { return per_slice.size() == 1 ? per_slice[0] : per_slice[k]; };

  bool identity = true, integer_shift = !is_float(v.type());
  for (const Rescale& r : per_slice) {
    if (!std::isfinite(r.slope) || !std::isfinite(r.intercept) || r.slope == 0.0)
      throw InputError(path, "invalid rescale slope " + std::to_string(r.slope) + " or intercept " +
                                 std::to_string(r.intercept));
    identity = identity && r.slope == 1.0 && r.intercept == 0.0;
    integer_shift = integer_shift && r.slope == 1.0 && r.intercept == std::round(r.intercept) &&
                    std::abs(r.intercept) <= 2147483647.0;
  }
  if (identity) return v;

  if (integer_shift) {
    int64_t lo = std::numeric_limits<int64_t>::max(), hi = std::numeric_limits<int64_t>::min();
    visit_scalars(std::as_const(v), [&](const auto* p) {
      for (int64_t k = 0; k < nz; ++k) {
        const auto* s = p + static_cast<std::size_t>(k) * slice_voxels;
        const auto [mn, mx] = std::minmax_element(s, s + slice_voxels);
        const auto shift = static_cast<int64_t>(at(k).intercept);
        lo = std::min(lo, static_cast<int64_t>(*mn) + shift);
        hi = std::max(hi, static_cast<int64_t>(*mx) + shift);
      }
    });
    for (ScalarType t : {v.type(), ScalarType::Int16, ScalarType::Int32}) {
      if (!fits(t, lo, hi)) continue;
      Volume out = t == v.type() ? v : Volume(g, t);
      visit_scalars(std::as_const(v), [&](const auto* src) {
        visit_scalars(out, [&](auto* dst) {
          using D = std::remove_pointer_t<decltype(dst)>;
          for (int64_t k = 0; k < nz; ++k) {
            const auto shift = static_cast<int64_t>(at(k).intercept);
            const std::size_t base = static_cast<std::size_t>(k) * slice_voxels;
            for (std::size_t i = base; i < base + slice_voxels; ++i)
              dst[i] = static_cast<D>(static_cast<int64_t>(src[i]) + shift);
          }
        });
      });
      return out;
    }
  }

  const ScalarType to = v.type() == ScalarType::Float64 ? ScalarType::Float64 : ScalarType::Float32;
  Volume out = to == v.type() ? v : Volume(g, to);
  visit_scalars(std::as_const(v), [&](const auto* src) {
    visit_scalars(out, [&](auto* dst) {
      using D = std::remove_pointer_t<decltype(dst)>;
      if constexpr (std::is_floating_point_v<D>) {
        for (int64_t k = 0; k < nz; ++k) {
          const Rescale& r = at(k);
          const std::size_t base = static_cast<std::size_t>(k) * slice_voxels;
          for (std::size_t i = base; i < base + slice_voxels; ++i) {
            const D x = static_cast<D>(static_cast<double>(src[i]) * r.slope + r.intercept);
            if (!std::isfinite(x)) throw InputError(path, "rescaled voxel value out of the float range");
            dst[i] = x;
          }
        }
      }
    });
  });
  return out;
}

// ---------------------------------------------------------------------------------------------- geometry

void set_axes_from_matrix(Grid& grid, const Mat3& m, const std::string& path) {
  for (int c = 0; c < 3; ++c) {
    const double len = std::sqrt(m[c] * m[c] + m[3 + c] * m[3 + c] + m[6 + c] * m[6 + c]);
    if (!std::isfinite(len) || len <= 0.0)
      throw InputError(path, "axis " + std::to_string(c) + " has zero or invalid voxel size");
    grid.spacing[c] = len;
    for (int r = 0; r < 3; ++r) grid.direction[r * 3 + c] = m[r * 3 + c] / len;
  }
  check_geometry(grid, path);
}

void check_geometry(const Grid& g, const std::string& path) {
  for (int a = 0; a < 3; ++a) {
    if (!std::isfinite(g.spacing[a]) || g.spacing[a] <= 0.0)
      throw InputError(path, "voxel spacing " + std::to_string(g.spacing[a]) + " on axis " + std::to_string(a));
    if (!std::isfinite(g.origin[a])) throw InputError(path, "origin is not finite");
  }
  for (double d : g.direction)
    if (!std::isfinite(d)) throw InputError(path, "orientation is not finite");
  const Mat3& d = g.direction;
  const double det = d[0] * (d[4] * d[8] - d[5] * d[7]) - d[1] * (d[3] * d[8] - d[5] * d[6]) +
                     d[2] * (d[3] * d[7] - d[4] * d[6]);
  // Unit columns: |det| is the volume of the parallelepiped they span; near zero means degenerate axes.
  if (!(std::abs(det) > 1e-6)) throw InputError(path, "the three axes are not independent (degenerate orientation)");
}

// ---------------------------------------------------------------------------------------------- text

std::string_view trim(std::string_view s) {
  const auto blank = [](char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v'; };
  while (!s.empty() && blank(s.front())) s.remove_prefix(1);
  while (!s.empty() && blank(s.back())) s.remove_suffix(1);
  return s;
}

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

std::vector<std::string_view> split_words(std::string_view s) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && (s[i] == ' ' || s[i] == '\t' || s[i] == '\r')) ++i;
    std::size_t j = i;
    while (j < s.size() && s[j] != ' ' && s[j] != '\t' && s[j] != '\r') ++j;
    if (j > i) out.push_back(s.substr(i, j - i));
    i = j;
  }
  return out;
}

std::optional<double> parse_double(std::string_view s) {
  s = trim(s);
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  double v = 0;
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || p != s.data() + s.size() || s.empty()) return std::nullopt;
  return v;
}

std::optional<int64_t> parse_int(std::string_view s) {
  s = trim(s);
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  int64_t v = 0;
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || p != s.data() + s.size() || s.empty()) return std::nullopt;
  return v;
}

std::vector<double> parse_doubles(std::string_view s, const std::string& path, std::string_view field) {
  std::vector<double> out;
  for (std::string_view w : split_words(s)) {
    const auto v = parse_double(w);
    if (!v) throw InputError(path, "bad number '" + std::string(w) + "' in " + std::string(field));
    out.push_back(*v);
  }
  return out;
}

std::string sibling_path(const std::string& header_path, const std::string& name) {
  const fs::path p(name);
  if (p.is_absolute()) return name;
  return (fs::path(header_path).parent_path() / p).string();
}

// ---------------------------------------------------------------------------------------------- writing

void check_writable(const Volume& v, const std::string& path) {
  if (v.empty()) throw InputError(path, "cannot write an empty volume");
  check_geometry(v.grid(), path);
  const auto n = static_cast<std::size_t>(v.grid().voxel_count());
  if (v.type() == ScalarType::Float32) check_finite(v.data<float>(), n, path);
  if (v.type() == ScalarType::Float64) check_finite(v.data<double>(), n, path);
}

}  // namespace ve::io
