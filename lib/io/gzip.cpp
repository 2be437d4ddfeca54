#include "io/gzip.h"

#include <libdeflate.h>
#include <zlib.h>

#include <algorithm>
#include <cstring>
#include <limits>

#include "core/error.h"

namespace ve {

namespace {
// Large enough that the file system, not zlib's call overhead, sets the pace.
constexpr std::size_t kInChunk = 256 * 1024;
constexpr std::size_t kOutChunk = 256 * 1024;
// zlib counts in uInt; hand it at most this much at once.
constexpr std::size_t kMaxStep = 1u << 30;

std::string zlib_problem(int code, const z_stream& s) {
  std::string what = code == Z_MEM_ERROR ? "out of memory while inflating" : "corrupt compressed data";
  if (s.msg != nullptr) what += std::string(" (") + s.msg + ")";
  return what;
}
}  // namespace

struct InflateStream::Impl {
  ByteReader input;
  std::string name;
  z_stream strm{};
  bool initialised = false;
  bool ended = false;   // the last member's end was seen and nothing but non-gzip bytes follow
  bool input_done = false;
  std::vector<Bytef> in;
  std::uint64_t total_out = 0;
  bool has_peek = false;
  std::byte peek{};

  // Makes sure at least `want` unread input bytes are buffered unless the input is exhausted.
  void fill(std::size_t want) {
    while (strm.avail_in < want && !input_done) {
      if (strm.avail_in > 0 && strm.next_in != in.data()) std::memmove(in.data(), strm.next_in, strm.avail_in);
      strm.next_in = in.data();
      const std::size_t got = input(reinterpret_cast<std::byte*>(in.data()) + strm.avail_in, in.size() - strm.avail_in);
      if (got == 0) input_done = true;
      strm.avail_in += static_cast<uInt>(got);
    }
  }

  std::size_t inflate_into(std::byte* dst, std::size_t n) {
    std::size_t produced = 0;
    while (produced < n && !ended) {
      if (strm.avail_in == 0) fill(1);
      const std::size_t step = std::min(n - produced, kMaxStep);
      strm.next_out = reinterpret_cast<Bytef*>(dst + produced);
      strm.avail_out = static_cast<uInt>(step);
      const int rc = ::inflate(&strm, Z_NO_FLUSH);
      produced += step - strm.avail_out;
      if (rc == Z_STREAM_END) {
        // gzip allows members back to back (`cat a.gz b.gz`); anything else after the end is ignored, as gzip does.
        fill(2);
        if (strm.avail_in >= 2 && strm.next_in[0] == 0x1f && strm.next_in[1] == 0x8b) {
          if (inflateReset(&strm) != Z_OK) throw InputError(name, zlib_problem(Z_STREAM_ERROR, strm));
        } else {
          ended = true;
        }
      } else if (rc == Z_OK || rc == Z_BUF_ERROR) {
        // Room left for output but no input to come: the stream stops before its end marker.
        if (strm.avail_out > 0 && strm.avail_in == 0 && input_done) throw InputError(name, "truncated compressed data");
      } else {
        throw InputError(name, zlib_problem(rc, strm));
      }
    }
    return produced;
  }
};

InflateStream::InflateStream(ByteReader input, std::string name) : impl_(std::make_unique<Impl>()) {
  impl_->input = std::move(input);
  impl_->name = std::move(name);
  impl_->in.resize(kInChunk);
  impl_->strm.next_in = impl_->in.data();
  impl_->strm.avail_in = 0;
  // 15 + 32: the largest window, with the zlib or gzip header detected automatically.
  const int rc = inflateInit2(&impl_->strm, 15 + 32);
  if (rc != Z_OK) throw InputError(impl_->name, "cannot start zlib");
  impl_->initialised = true;
}

InflateStream::~InflateStream() {
  if (impl_ && impl_->initialised) inflateEnd(&impl_->strm);
}

std::size_t InflateStream::read(std::byte* dst, std::size_t n) {
  if (n == 0) return 0;
  std::size_t done = 0;
  if (impl_->has_peek) {
    dst[0] = impl_->peek;
    impl_->has_peek = false;
    done = 1;
  }
  done += impl_->inflate_into(dst + done, n - done);
  impl_->total_out += done;
  return done;
}

void InflateStream::read_exact(std::byte* dst, std::size_t n, std::string_view what) {
  const std::size_t got = read(dst, n);
  if (got < n) {
    throw InputError(impl_->name, "truncated " + std::string(what) + ": compressed stream ends after " +
                                      std::to_string(got) + " of " + std::to_string(n) + " bytes");
  }
}

void InflateStream::skip(std::uint64_t n, std::string_view what) {
  std::vector<std::byte> scratch(static_cast<std::size_t>(std::min<std::uint64_t>(n, kOutChunk)));
  while (n > 0) {
    const auto step = static_cast<std::size_t>(std::min<std::uint64_t>(n, scratch.size()));
    read_exact(scratch.data(), step, what);
    n -= step;
  }
}

bool InflateStream::at_end() {
  if (impl_->has_peek) return false;
  std::byte b{};
  if (impl_->inflate_into(&b, 1) == 0) return true;
  impl_->peek = b;
  impl_->has_peek = true;
  return false;
}

std::uint64_t InflateStream::total_out() const { return impl_->total_out; }

void inflate_exact(std::span<const std::byte> in, std::span<std::byte> out, const std::string& name) {
  std::size_t offset = 0;
  InflateStream s(
      [&](std::byte* dst, std::size_t cap) {
        const std::size_t n = std::min(cap, in.size() - offset);
        if (n > 0) std::memcpy(dst, in.data() + offset, n);
        offset += n;
        return n;
      },
      name);
  s.read_exact(out.data(), out.size(), "compressed data");
  if (!s.at_end()) throw InputError(name, "compressed data inflates past the expected " + std::to_string(out.size()) + " bytes");
}

bool gunzip_whole(std::span<const std::byte> in, std::span<std::byte> out) {
  const std::unique_ptr<libdeflate_decompressor, void (*)(libdeflate_decompressor*)> d(
      libdeflate_alloc_decompressor(), libdeflate_free_decompressor);
  if (!d) return false;
  const auto starts_member = [&](std::size_t at) {
    return in.size() - at >= 2 && in[at] == std::byte{0x1f} && in[at + 1] == std::byte{0x8b};
  };
  std::size_t in_at = 0, out_at = 0;
  // Once `out` is full, a member that follows must inflate to nothing (libdeflate then reports insufficient space).
  // Every member takes at least 18 bytes of input, so the loop ends.
  while (starts_member(in_at)) {
    std::size_t used = 0, produced = 0;
    const libdeflate_result r = libdeflate_gzip_decompress_ex(d.get(), in.data() + in_at, in.size() - in_at,
                                                              out.data() + out_at, out.size() - out_at, &used, &produced);
    if (r != LIBDEFLATE_SUCCESS) return false;
    in_at += used;
    out_at += produced;
  }
  return in_at > 0 && out_at == out.size();
}

struct DeflateStream::Impl {
  ByteWriter output;
  z_stream strm{};
  bool initialised = false;
  bool finished = false;
  std::vector<Bytef> out;

  void run(int flush) {
    int rc;
    do {
      strm.next_out = out.data();
      strm.avail_out = static_cast<uInt>(out.size());
      rc = ::deflate(&strm, flush);
      if (rc == Z_STREAM_ERROR) throw std::runtime_error("zlib deflate failed");
      const std::size_t have = out.size() - strm.avail_out;
      if (have > 0) output(reinterpret_cast<const std::byte*>(out.data()), have);
    } while (strm.avail_out == 0 || (flush == Z_FINISH && rc != Z_STREAM_END));
  }
};

DeflateStream::DeflateStream(ByteWriter output, DeflateFormat format, int level) : impl_(std::make_unique<Impl>()) {
  impl_->output = std::move(output);
  impl_->out.resize(kOutChunk);
  const int window = format == DeflateFormat::Gzip ? 15 + 16 : 15;
  if (deflateInit2(&impl_->strm, level, Z_DEFLATED, window, 8, Z_DEFAULT_STRATEGY) != Z_OK)
    throw std::runtime_error("cannot start zlib deflate");
  impl_->initialised = true;
}

DeflateStream::~DeflateStream() {
  if (impl_ && impl_->initialised) deflateEnd(&impl_->strm);
}

void DeflateStream::write(const std::byte* src, std::size_t n) {
  if (impl_->finished) throw std::logic_error("DeflateStream::write after finish");
  while (n > 0) {
    const std::size_t step = std::min(n, kMaxStep);
    // zlib does not write through next_in; the const_cast only satisfies its pre-const API.
    impl_->strm.next_in = const_cast<Bytef*>(reinterpret_cast<const Bytef*>(src));
    impl_->strm.avail_in = static_cast<uInt>(step);
    impl_->run(Z_NO_FLUSH);
    src += step;
    n -= step;
  }
}

void DeflateStream::finish() {
  if (impl_->finished) return;
  impl_->strm.next_in = nullptr;
  impl_->strm.avail_in = 0;
  impl_->run(Z_FINISH);
  impl_->finished = true;
}

std::vector<std::byte> deflate_bytes(std::span<const std::byte> in, DeflateFormat format, int level) {
  std::vector<std::byte> out;
  out.reserve(static_cast<std::size_t>(compressBound(static_cast<uLong>(std::min<std::size_t>(in.size(), kMaxStep)))));
  DeflateStream s([&](const std::byte* p, std::size_t n) { out.insert(out.end(), p, p + n); }, format, level);
  s.write(in.data(), in.size());
  s.finish();
  return out;
}

}  // namespace ve
