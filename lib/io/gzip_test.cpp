// gunzip_whole (libdeflate) against InflateStream (zlib): the same bytes whenever it succeeds, and a refusal (so
// that the caller falls back to the stream and its message) for every file that does not fill the output exactly.
#include "io/gzip.h"

#include <gtest/gtest.h>

#include <random>

#include "core/error.h"

namespace ve {
namespace {

std::vector<std::byte> pattern(std::size_t n, unsigned seed) {
  std::vector<std::byte> v(n);
  std::mt19937 rng(seed);
  // Runs and noise, so the deflate stream has both matches and literals.
  for (std::size_t i = 0; i < n; ++i) v[i] = static_cast<std::byte>((i / 97) % 7 == 0 ? rng() & 0xFF : i % 13);
  return v;
}

std::vector<std::byte> gzip(std::span<const std::byte> in) { return deflate_bytes(in, DeflateFormat::Gzip, 6); }

std::vector<std::byte> cat(std::initializer_list<std::vector<std::byte>> parts) {
  std::vector<std::byte> out;
  for (const auto& p : parts) out.insert(out.end(), p.begin(), p.end());
  return out;
}

std::vector<std::byte> through_zlib(const std::vector<std::byte>& file, std::size_t n) {
  std::vector<std::byte> out(n);
  inflate_exact(file, out, "test.gz");
  return out;
}

TEST(GunzipWhole, ReadsOneMemberOrSeveralAsZlibDoes) {
  const auto data = pattern(300000, 1);
  const std::span<const std::byte> all(data);
  const auto one = gzip(all);
  // Three members, one of them empty, then bytes that start no member (ignored, as gzip ignores them).
  const auto junk = std::vector<std::byte>{std::byte{0}, std::byte{1}, std::byte{2}};
  const auto three = cat({gzip(all.first(1000)), gzip({}), gzip(all.subspan(1000, 200000)), gzip(all.subspan(201000)), junk});
  for (const auto* file : {&one, &three}) {
    std::vector<std::byte> out(data.size());
    ASSERT_TRUE(gunzip_whole(*file, out));
    EXPECT_EQ(out, data);
    EXPECT_EQ(through_zlib(*file, data.size()), data);
  }
}

TEST(GunzipWhole, RefusesWhatDoesNotFillTheOutputExactly) {
  const auto data = pattern(100000, 2);
  const auto file = gzip(data);
  std::vector<std::byte> out(data.size());
  // Truncated anywhere, even in the trailer (its CRC and size unread).
  for (std::size_t keep : {std::size_t{0}, std::size_t{5}, file.size() / 2, file.size() - 1})
    EXPECT_FALSE(gunzip_whole(std::span(file).first(keep), out)) << keep;
  // Corrupt: a flipped bit in the data, or in the CRC.
  for (std::size_t at : {file.size() / 2, file.size() - 6}) {
    auto bad = file;
    bad[at] ^= std::byte{0x10};
    EXPECT_FALSE(gunzip_whole(bad, out)) << at;
    EXPECT_THROW(through_zlib(bad, data.size()), InputError) << at;
  }
  // Shorter than the header says, or longer (one more byte, or another member with data).
  std::vector<std::byte> bigger(data.size() + 1), smaller(data.size() - 1);
  EXPECT_FALSE(gunzip_whole(file, bigger));
  EXPECT_FALSE(gunzip_whole(file, smaller));
  EXPECT_FALSE(gunzip_whole(cat({file, gzip(std::vector<std::byte>(1))}), out));
  // Not gzip at all (a zlib stream: the stream reader handles it).
  EXPECT_FALSE(gunzip_whole(deflate_bytes(data, DeflateFormat::Zlib, 6), out));
}

}  // namespace
}  // namespace ve
