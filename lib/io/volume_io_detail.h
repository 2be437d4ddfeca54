// Pieces shared by the volume readers and writers (not a public API): bounded file access, header text,
// voxel decoding with every check a hostile header calls for, rescaling, and the per-format writers.
#pragma once
#include <cstdint>
#include <cstdio>
#include <exception>
#include <map>
#include <new>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "io/gzip.h"
#include "core/volume.h"
#include "io/volume_io.h"

namespace ve::io {

// Text headers (NRRD, MetaImage) longer than this are refused: real ones are a few hundred bytes.
constexpr std::size_t kMaxTextHeader = 1u << 20;

// A file opened for reading; every failure is InputError naming it.
class InputFile {
 public:
  explicit InputFile(const std::string& path);
  InputFile(const InputFile&) = delete;
  InputFile& operator=(const InputFile&) = delete;
  ~InputFile();

  const std::string& path() const { return path_; }
  std::uint64_t size() const { return size_; }
  std::uint64_t position() const;
  std::uint64_t remaining() const { return size_ - std::min(size_, position()); }
  void seek(std::uint64_t offset);
  std::size_t read_some(std::byte* dst, std::size_t n);  // 0 at the end of the file
  void read_exact(std::byte* dst, std::size_t n, std::string_view what);
  std::string read_prefix(std::size_t max);  // up to `max` bytes from the current position
  ByteReader reader();                        // for InflateStream

 private:
  std::string path_;
  std::FILE* f_ = nullptr;
  std::uint64_t size_ = 0;
};

// The scalar types a file may hold: ours, plus wider integers that are narrowed losslessly after reading.
enum class FileType { UInt8, Int8, UInt16, Int16, Int32, Float32, Float64, UInt32, Int64, UInt64 };
std::size_t file_type_size(FileType t);
const char* file_type_name(FileType t);

// Sizes must be positive and their byte count must neither overflow nor exceed `max_bytes`: checked before
// any allocation. Returns the byte count.
std::uint64_t checked_byte_count(const std::array<int64_t, 3>& size, std::size_t element_size, std::uint64_t max_bytes,
                                 const std::string& path);

// Where voxel bytes come from: the rest of a raw file, or an inflating stream.
class ByteSource {
 public:
  virtual ~ByteSource() = default;
  virtual void read_exact(std::byte* dst, std::size_t n, std::string_view what) = 0;
  // Throws unless the source is exhausted: the data must be exactly as long as the header says.
  virtual void expect_end() = 0;
};

class RawSource final : public ByteSource {
 public:
  // The `length` bytes from the file's current position; a file that does not hold them is refused here,
  // before the caller allocates anything.
  RawSource(InputFile& file, std::uint64_t length, bool exact_end);
  void read_exact(std::byte* dst, std::size_t n, std::string_view what) override;
  void expect_end() override;

 private:
  InputFile& file_;
  std::uint64_t end_;
  bool exact_end_;
};

class InflateSource final : public ByteSource {
 public:
  InflateSource(InflateStream& stream, std::string path) : stream_(stream), path_(std::move(path)) {}
  void read_exact(std::byte* dst, std::size_t n, std::string_view what) override { stream_.read_exact(dst, n, what); }
  void expect_end() override;

 private:
  InflateStream& stream_;
  std::string path_;
};

// Decodes the voxels of `grid` stored as `type` (in `big_endian` order when true) into a new Volume: byte
// order fixed, wide integers narrowed (refused when they do not fit int32), float data free of NaN and
// infinity, and nothing after them.
Volume decode_voxels(ByteSource& source, FileType type, bool big_endian, const Grid& grid, const ReadOptions& options,
                     const std::string& path);

// The voxels of a gzip stream that runs from `file`'s position to its end: `skip` bytes (a NIfTI header and its
// extensions, a NRRD byte skip) and then those of `grid` as decode_voxels reads them. The file is inflated whole
// with libdeflate straight into the volume's buffer (no copy) when its compressed size is consistent with the
// header's (at most the size any deflate stream of that output needs); anything else, and any data libdeflate
// refuses, goes through InflateStream, which streams in bounded memory and names the problem.
// `skip_what` names the skipped bytes in a message about a stream that ends among them.
Volume inflate_voxels(InputFile& file, std::uint64_t skip, std::string_view skip_what, FileType type, bool big_endian,
                      const Grid& grid, const ReadOptions& options, const std::string& path);

// Refuses before allocation a compressed payload of `compressed_bytes` that cannot hold `expected_bytes`.
void check_compressed_size(std::uint64_t compressed_bytes, std::uint64_t expected_bytes, const std::string& path);

// value * slope + intercept, per slice when `per_slice` has one entry a slice, else one for all. The integer
// type is kept (or widened to int16 / int32) when the slope is 1, the intercepts integral and the values fit;
// otherwise the result is float32 (float64 stays float64).
struct Rescale {
  double slope = 1.0;
  double intercept = 0.0;
};
Volume apply_rescale(Volume v, std::span<const Rescale> per_slice, const std::string& path);

// Spacing and unit direction from an index-to-world matrix (row-major, columns = axes): negative or sheared
// scales end up in the direction, spacing is the positive column length. Zero or non-finite columns throw.
void set_axes_from_matrix(Grid& grid, const Mat3& index_to_world, const std::string& path);
void check_geometry(const Grid& grid, const std::string& path);  // finite, positive, non-singular

// Header text.
std::string_view trim(std::string_view s);
std::string lower(std::string_view s);
std::vector<std::string_view> split_words(std::string_view s);  // on blanks
std::optional<double> parse_double(std::string_view s);
std::optional<int64_t> parse_int(std::string_view s);
std::vector<double> parse_doubles(std::string_view s, const std::string& path, std::string_view field);
std::string sibling_path(const std::string& header_path, const std::string& name);  // relative to the header

// A file being written through AtomicFile; errors are InputError naming the final path.
class OutputFile {
 public:
  explicit OutputFile(const std::string& path);
  OutputFile(const OutputFile&) = delete;
  OutputFile& operator=(const OutputFile&) = delete;
  ~OutputFile();
  void write(const void* data, std::size_t n);
  ByteWriter writer();
  void commit();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

void check_writable(const Volume& v, const std::string& path);  // non-empty, finite values, valid geometry

// Runs a reader or writer so that whatever goes wrong inside (a library's exception, memory) comes out as
// one InputError naming `path`.
template <class F>
decltype(auto) guarded(const std::string& path, F&& f) {
  try {
    return f();
  } catch (const InputError&) {
    throw;
  } catch (const std::bad_alloc&) {
    throw InputError(path, "out of memory");
  } catch (const std::exception& e) {
    throw InputError(path, e.what());
  }
}

// A NRRD file with what read_nrrd leaves out: its key/value pairs and the samples of one non-spatial axis.
struct NrrdContents {
  std::vector<Volume> components;  // one volume a sample of the non-spatial axis; one for a scalar volume
  std::map<std::string, std::string> key_values;  // "key:=value" lines, unescaped; a repeated key keeps the last
  std::string component_kind;                     // that axis's kind ("list"), when the header gives kinds
};
// As read_nrrd, but one non-spatial axis may hold up to `max_components` samples (3D Slicer's layered
// segmentations put their layers first, "kinds: list domain domain domain"). Without space directions, kinds tell
// the spatial axes. The samples are decoded as one block (max_bytes bounds it) and then split, so for a moment
// they take twice their size.
NrrdContents read_nrrd_contents(const std::string& path, const ReadOptions& options, int64_t max_components);

// A NIfTI file with its header extensions (NIfTI-1 section 'extensions': esize, ecode, then esize - 8 bytes).
struct NiftiExtension {
  int32_t code = 0;  // ecode: 0 unknown, 30 Caret, ...
  std::string data;  // the esize - 8 bytes after the code, padding included
};
struct NiftiContents {
  Volume volume;
  std::vector<NiftiExtension> extensions;
};
// Extensions are bounded: each must fit before vox_offset, and those of more than kMaxKeptNiftiExtension bytes are
// skipped unread.
constexpr std::size_t kMaxKeptNiftiExtension = 16u << 20;
NiftiContents read_nifti_contents(const std::string& path, const ReadOptions& options);

// The per-format writers behind write_volume.
void write_nrrd(const Volume& v, const std::string& path);
void write_nifti(const Volume& v, const std::string& path, bool gzip);
void write_metaimage(const Volume& v, const std::string& path);

}  // namespace ve::io
