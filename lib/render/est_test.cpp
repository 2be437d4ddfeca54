#include "render/est.h"

#include <gtest/gtest.h>

#include <random>
#include <vector>

namespace ve {
namespace {

// Components counted by a plain labelling over the dense grid, the slow way.
int components(const std::vector<int>& set, int n) {
  std::vector<int> label(set.size(), 0);
  int count = 0;
  for (std::size_t s = 0; s < set.size(); ++s) {
    if (!set[s] || label[s]) continue;
    ++count;
    std::vector<int> todo{static_cast<int>(s)};
    label[s] = count;
    while (!todo.empty()) {
      const int b = todo.back();
      todo.pop_back();
      for (std::size_t o = 0; o < set.size(); ++o) {
        const int ox = static_cast<int>(o) % n, oy = (static_cast<int>(o) / n) % n, oz = static_cast<int>(o) / (n * n);
        const int bx = b % n, by = (b / n) % n, bz = b / (n * n);
        if (set[o] && !label[o] && std::abs(ox - bx) <= 1 && std::abs(oy - by) <= 1 && std::abs(oz - bz) <= 1) {
          label[o] = count;
          todo.push_back(static_cast<int>(o));
        }
      }
    }
  }
  return count;
}

TEST(Est, OnePieceAgreesWithAPlainLabelling) {
  std::mt19937 rng(7);
  for (int n : {2, 3, 4, 8}) {
    for (int trial = 0; trial < 200; ++trial) {
      const int cells = n * n * n;
      std::vector<int> set(static_cast<std::size_t>(cells), 0);
      std::vector<uint64_t> bits(static_cast<std::size_t>((cells + 63) / 64), 0);
      const double density = std::uniform_real_distribution<double>(0.02, 0.4)(rng);
      for (int b = 0; b < cells; ++b)
        if (std::uniform_real_distribution<double>(0, 1)(rng) < density) {
          set[static_cast<std::size_t>(b)] = 1;
          bits[static_cast<std::size_t>(b >> 6)] |= uint64_t{1} << (b & 63);
        }
      EXPECT_EQ(one_piece(bits.data(), n), components(set, n) <= 1) << "n " << n << ", trial " << trial;
    }
  }
}

TEST(Est, TwoSheetsAreTwoPiecesAndACornerTouchJoinsThem) {
  const int n = 4;
  uint64_t bits = 0;
  auto set = [&](int x, int y, int z) { bits |= uint64_t{1} << (x + n * (y + n * z)); };
  for (int y = 0; y < n; ++y)
    for (int z = 0; z < n; ++z) {
      set(0, y, z);  // the sheet x = 0
      set(3, y, z);  // the sheet x = 3, two cells away: apart
    }
  EXPECT_FALSE(one_piece(&bits, n));
  bits = 0;
  set(0, 0, 0);
  set(1, 1, 1);  // touching at a corner: one piece
  EXPECT_TRUE(one_piece(&bits, n));
  uint64_t none = 0;
  EXPECT_TRUE(one_piece(&none, n));
}

}  // namespace
}  // namespace ve
