// zlib streams with a bound on what they may produce: a corrupt or hostile file can never make a reader
// inflate more than the voxel buffer its header announced, and data arrive straight in that buffer.
#pragma once
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace ve {

// Pulls up to `capacity` compressed bytes into `dst`; returns 0 at the end of the input.
using ByteReader = std::function<std::size_t(std::byte* dst, std::size_t capacity)>;
// Takes `n` compressed bytes; throws on a write failure.
using ByteWriter = std::function<void(const std::byte* src, std::size_t n)>;

// Inflates a zlib or gzip stream (told apart by their headers; concatenated gzip members are one stream).
// Errors are InputError(name, ...), so that they name the file being read.
class InflateStream {
 public:
  InflateStream(ByteReader input, std::string name);
  InflateStream(const InflateStream&) = delete;
  InflateStream& operator=(const InflateStream&) = delete;
  ~InflateStream();

  // Fills `dst` with up to `n` bytes; fewer only when the stream has ended.
  std::size_t read(std::byte* dst, std::size_t n);
  // As read(), but a stream that ends early is "truncated" (naming `what`, e.g. "voxel data").
  void read_exact(std::byte* dst, std::size_t n, std::string_view what);
  void skip(std::uint64_t n, std::string_view what);
  // True when no byte is left to inflate; looks one byte ahead without losing it.
  bool at_end();
  std::uint64_t total_out() const;  // bytes handed out so far

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Inflates all of `in` into exactly `out`: shorter or longer streams are InputError(name, ...).
void inflate_exact(std::span<const std::byte> in, std::span<std::byte> out, const std::string& name);

// Inflates a whole gzip file held in memory, one member or several back to back (`cat a.gz b.gz`), into exactly
// `out` with libdeflate, 3 to 5 times faster than zlib. libdeflate needs the output's size up front: it is the
// caller's, from the image header, never the members' ISIZE fields (which hold the size modulo 4 GiB and are the
// file's word, not the header's). Bytes after the last member that do not start another member are ignored, as
// gzip and InflateStream ignore them. Returns false when the data do not fill `out` exactly (truncated, corrupt,
// a failed CRC, longer than `out`): the caller then reads the file with InflateStream, whose error says which.
bool gunzip_whole(std::span<const std::byte> in, std::span<std::byte> out);

enum class DeflateFormat { Gzip, Zlib };

// Deflates what is written to it, passing compressed chunks to `output` as they fill.
class DeflateStream {
 public:
  DeflateStream(ByteWriter output, DeflateFormat format, int level);
  DeflateStream(const DeflateStream&) = delete;
  DeflateStream& operator=(const DeflateStream&) = delete;
  ~DeflateStream();

  void write(const std::byte* src, std::size_t n);
  void finish();  // flushes the end of the stream; write() may not follow

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

std::vector<std::byte> deflate_bytes(std::span<const std::byte> in, DeflateFormat format, int level);

// The most a deflate stream can expand (zlib's documented limit is about 1032:1); a header that asks for
// more voxels than this times the compressed size is refused before its buffer is allocated.
constexpr std::uint64_t kMaxDeflateRatio = 1032;

}  // namespace ve
