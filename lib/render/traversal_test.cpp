// The voxel walk against slower, independent checks: every cell a densely sampled ray passes through is visited, in
// order, face to face, with the bounds cell_interval() gives, and the index stepped with the walk is the cell's
// linear index.
#include "render/traversal.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <set>
#include <tuple>
#include <vector>

namespace {

struct Visited {
  int32_t c[3];
  int32_t index;
  float t_in, t_out;
};

std::vector<Visited> walk(const ve::Ray<float>& ray, const ve::IBox& box, int32_t start[3], const int32_t stride[3],
                          int32_t index0) {
  std::vector<Visited> out;
  ve::walk_cells_indexed(ray, box, start, stride, index0, [&](const int32_t* c, int32_t index, float t_in, float t_out) {
    out.push_back({{c[0], c[1], c[2]}, index, t_in, t_out});
    return out.size() < 10000;  // a walk that does not end is a failure, not a hang
  });
  return out;
}

ve::Ray<float> ray_from(const double e[3], const double d[3]) {
  const double len = std::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
  const double u[3] = {d[0] / len, d[1] / len, d[2] / len};
  return ve::make_ray<float>(e, u);
}

TEST(Traversal, IndexedWalkVisitsEverySampledCellInOrderWithItsLinearIndex) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> pos(-2.0, 14.0), dir(-1.0, 1.0);
  const ve::IBox box{{2, 3, 1}, {10, 9, 12}};
  const int32_t stride[3] = {1, 8, 64};  // any strides: the walk only adds them up
  auto linear = [&](const int32_t* c) {
    return (c[0] - box.lo[0]) * stride[0] + (c[1] - box.lo[1]) * stride[1] + (c[2] - box.lo[2]) * stride[2];
  };
  int walks = 0;
  for (int trial = 0; trial < 400; ++trial) {
    double e[3] = {pos(rng), pos(rng), pos(rng)}, d[3] = {dir(rng), dir(rng), dir(rng)};
    if (trial % 10 == 0) d[trial / 10 % 3] = 0;  // axis-parallel planes of motion too
    if (trial % 25 == 0) e[0] = std::floor(e[0]);  // an eye on a cell plane
    if (std::abs(d[0]) + std::abs(d[1]) + std::abs(d[2]) < 1e-3) continue;
    const ve::Ray<float> ray = ray_from(e, d);
    float t_entry = 0;
    int axis = -1;
    if (!ve::box_entry(ray, box, t_entry, axis)) continue;
    int32_t start[3];
    if (!ve::start_cell(ray, box, t_entry, axis, start)) continue;
    const int32_t first[3] = {start[0], start[1], start[2]};
    const std::vector<Visited> cells = walk(ray, box, start, stride, linear(first));
    ASSERT_FALSE(cells.empty());
    ASSERT_LT(cells.size(), 10000u);
    ++walks;
    std::set<std::tuple<int, int, int>> seen;
    for (std::size_t i = 0; i < cells.size(); ++i) {
      const Visited& v = cells[i];
      EXPECT_EQ(v.index, linear(v.c)) << "trial " << trial << " cell " << i;
      for (int a = 0; a < 3; ++a) {
        EXPECT_GE(v.c[a], box.lo[a]);
        EXPECT_LT(v.c[a], box.hi[a]);
      }
      float t_in = 0, t_out = 0;
      ve::cell_interval(ray, v.c, t_in, t_out);
      EXPECT_EQ(v.t_out, t_out) << "trial " << trial << " cell " << i;
      if (i > 0) {
        EXPECT_EQ(v.t_in, t_in) << "trial " << trial << " cell " << i;
        const Visited& p = cells[i - 1];
        EXPECT_EQ(std::abs(v.c[0] - p.c[0]) + std::abs(v.c[1] - p.c[1]) + std::abs(v.c[2] - p.c[2]), 1)
            << "consecutive cells share a face";
        EXPECT_EQ(v.t_in, p.t_out) << "no gap and no overlap along the ray";
      }
      seen.insert({v.c[0], v.c[1], v.c[2]});
    }
    // Dense samples of the ray inside the box, away from cell planes, fall in visited cells.
    const float t_end = cells.back().t_out;
    for (int k = 1; k < 2000; ++k) {
      const float t = t_entry + (std::min(t_end, 100.f) - t_entry) * static_cast<float>(k) / 2000.f;
      int32_t c[3];
      bool clear = true;
      for (int a = 0; a < 3; ++a) {
        const float p = ray.e[a] + t * ray.d[a];
        const float f = std::floor(p);
        if (p - f < 1e-3f || f + 1 - p < 1e-3f) clear = false;
        c[a] = static_cast<int32_t>(f);
      }
      if (!clear) continue;
      bool inside = true;
      for (int a = 0; a < 3; ++a) inside = inside && c[a] >= box.lo[a] && c[a] < box.hi[a];
      if (!inside) continue;
      EXPECT_TRUE(seen.count({c[0], c[1], c[2]})) << "trial " << trial << " t " << t;
    }
  }
  EXPECT_GT(walks, 50);
}

TEST(Traversal, PlainWalkVisitsTheSameCellsAsTheIndexedOne) {
  const double e[3] = {0.5, 0.25, 0.75}, d[3] = {1.0, 0.6, 0.3};
  const ve::Ray<float> ray = ray_from(e, d);
  const ve::IBox box{{0, 0, 0}, {8, 8, 8}};
  const int32_t stride[3] = {1, 8, 64};
  int32_t a[3] = {0, 0, 0}, b[3] = {0, 0, 0};
  const std::vector<Visited> indexed = walk(ray, box, a, stride, 0);
  std::vector<Visited> plain;
  ve::walk_cells(ray, box, b, [&](const int32_t* c, float t_in, float t_out) {
    plain.push_back({{c[0], c[1], c[2]}, 0, t_in, t_out});
    return true;
  });
  ASSERT_EQ(plain.size(), indexed.size());
  EXPECT_GT(plain.size(), 8u);
  for (std::size_t i = 0; i < plain.size(); ++i) {
    for (int k = 0; k < 3; ++k) EXPECT_EQ(plain[i].c[k], indexed[i].c[k]);
    EXPECT_EQ(plain[i].t_in, indexed[i].t_in);
    EXPECT_EQ(plain[i].t_out, indexed[i].t_out);
  }
}

}  // namespace
