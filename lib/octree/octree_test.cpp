#include "octree/octree.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <random>
#include <set>
#include <vector>

namespace ve {
namespace {

// A smooth random int16 field: sums of a few random blobs, so iso-surfaces are neither empty nor noise.
Volume random_scan(std::mt19937& rng, const Grid& g) {
  Volume v(g, ScalarType::Int16);
  std::uniform_real_distribution<double> u(0, 1);
  struct Blob {
    Vec3 c;
    double r, h;
  };
  std::vector<Blob> blobs;
  for (int b = 0; b < 6; ++b)
    blobs.push_back({{u(rng) * g.size[0], u(rng) * g.size[1], u(rng) * g.size[2]}, 2 + 6 * u(rng), 400 + 800 * u(rng)});
  for (int64_t k = 0; k < g.size[2]; ++k)
    for (int64_t j = 0; j < g.size[1]; ++j)
      for (int64_t i = 0; i < g.size[0]; ++i) {
        double s = -1000 + 40 * (u(rng) - 0.5);
        for (const auto& b : blobs) {
          const double d2 = (i - b.c[0]) * (i - b.c[0]) + (j - b.c[1]) * (j - b.c[1]) + (k - b.c[2]) * (k - b.c[2]);
          s += b.h * std::exp(-d2 / (b.r * b.r));
        }
        v.set_value(g.linear_index(i, j, k), s);
      }
  return v;
}

Volume random_labels(std::mt19937& rng, const Grid& g, int objects) {
  Volume l(g, ScalarType::UInt8);
  std::uniform_int_distribution<int64_t> x(0, g.size[0] - 1), y(0, g.size[1] - 1), z(0, g.size[2] - 1);
  std::uniform_int_distribution<int> r(1, 4);
  for (int o = 1; o <= objects; ++o) {
    const int64_t ci = x(rng), cj = y(rng), ck = z(rng);
    const int rad = r(rng);
    for (int64_t k = std::max<int64_t>(0, ck - rad); k <= std::min(g.size[2] - 1, ck + rad); ++k)
      for (int64_t j = std::max<int64_t>(0, cj - rad); j <= std::min(g.size[1] - 1, cj + rad); ++j)
        for (int64_t i = std::max<int64_t>(0, ci - rad); i <= std::min(g.size[0] - 1, ci + rad); ++i)
          l.set_value(g.linear_index(i, j, k), o);
  }
  return l;
}

// The object's field written out independently of field.h, from the definitions in object_field.h.
double brute_field(const Volume& scan, const Volume* labels, const ObjectField* o, int64_t i, int64_t j, int64_t k) {
  const double s = scan.value(i, j, k);
  if (!o) return s;
  const bool in = labels && static_cast<uint32_t>(labels->value(i, j, k)) == o->label;
  if (in) return o->kind == FieldKind::Lifted ? s + o->offset : s;
  return std::min(s, o->floor);
}

// Brute force over every cell of the volume: macro-cell -> trimmed box of its surface cells.
std::map<std::array<int32_t, 3>, CellBox> brute_boxes(const Volume& scan, const Volume* labels, const ObjectField* o,
                                                      int n, double threshold) {
  std::map<std::array<int32_t, 3>, CellBox> boxes;
  const auto& s = scan.grid().size;
  if (o) threshold = std::max(threshold, o->floor);
  const float t = static_cast<float>(threshold);
  for (int64_t k = 0; k + 1 < s[2]; ++k)
    for (int64_t j = 0; j + 1 < s[1]; ++j)
      for (int64_t i = 0; i + 1 < s[0]; ++i) {
        float lo = std::numeric_limits<float>::max(), hi = std::numeric_limits<float>::lowest();
        for (int c = 0; c < 8; ++c) {
          const float v = static_cast<float>(brute_field(scan, labels, o, i + (c & 1), j + ((c >> 1) & 1), k + (c >> 2)));
          lo = std::min(lo, v);
          hi = std::max(hi, v);
        }
        if (!(lo <= t && t < hi)) continue;
        const std::array<int32_t, 3> m{int32_t(i / n), int32_t(j / n), int32_t(k / n)};
        auto [it, fresh] = boxes.try_emplace(m);
        CellBox& b = it->second;
        const Int3 cell{int32_t(i), int32_t(j), int32_t(k)};
        for (int a = 0; a < 3; ++a) {
          b.lo[a] = fresh ? cell[a] : std::min(b.lo[a], cell[a]);
          b.hi[a] = fresh ? cell[a] + 1 : std::max(b.hi[a], cell[a] + 1);
        }
      }
  return boxes;
}

// Entry parameter of a ray into a box of cells, or +inf when it misses.
double box_entry(const Vec3& e, const Vec3& d, const CellBox& b) {
  double t0 = 0, t1 = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    if (d[a] == 0) {
      if (e[a] < b.lo[a] || e[a] > b.hi[a]) return std::numeric_limits<double>::infinity();
      continue;
    }
    double ta = (b.lo[a] - e[a]) / d[a], tb = (b.hi[a] - e[a]) / d[a];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  return t0 < t1 ? t0 : std::numeric_limits<double>::infinity();
}

struct Case {
  Volume scan, labels;
  std::vector<ObjectField> objects;
  int n;
};

Case random_case(std::mt19937& rng) {
  std::uniform_int_distribution<int64_t> size(5, 34);
  const int sizes[] = {2, 3, 4, 5, 7, 8, 16};
  Grid g;
  g.size = {size(rng), size(rng), size(rng)};
  g.spacing = {0.7, 1.0, 1.6};
  Case c;
  c.scan = random_scan(rng, g);
  c.labels = random_labels(rng, g, 3);
  c.n = sizes[std::uniform_int_distribution<int>(0, 6)(rng)];
  ObjectField lifted;
  lifted.label = 2;
  lifted.kind = FieldKind::Lifted;
  lifted.offset = 300;
  ObjectField masked;
  masked.label = 1;
  ObjectField masked3;
  masked3.label = 3;
  c.objects = {masked, lifted, masked3};
  return c;
}

TEST(Octree, ActiveMacroCellsAndTrimmedBoxesEqualBruteForce) {
  std::mt19937 rng(1234);
  for (int trial = 0; trial < 25; ++trial) {
    Case c = random_case(rng);
    const Octree t = Octree::build(c.scan, &c.labels, c.objects, c.n);
    std::uniform_real_distribution<double> thr(-1100, 900);
    for (int q = 0; q < 4; ++q) {
      const double threshold = q == 0 ? -1000.0 : thr(rng);
      std::vector<uint32_t> fields{0};
      for (const auto& o : t.objects()) fields.push_back(o.field.label);
      for (uint32_t f : fields) {
        const ObjectField* of = f ? &t.object(f)->field : nullptr;
        const auto expected = brute_boxes(c.scan, &c.labels, of, c.n, threshold);
        const auto got = t.active_macro_cells(f, threshold, {-5.0, -5.0, -5.0});
        std::set<std::array<int32_t, 3>> got_set(got.begin(), got.end());
        ASSERT_EQ(got_set.size(), got.size()) << "a macro-cell reported twice";
        std::set<std::array<int32_t, 3>> want_set;
        for (const auto& [m, b] : expected) want_set.insert(m);
        ASSERT_EQ(got_set, want_set) << "trial " << trial << " field " << f << " threshold " << threshold;
        for (const auto& [m, b] : expected) {
          const auto sc = surface_cells(c.scan, &c.labels, of, c.n, m, threshold);
          ASSERT_EQ(sc.box, b) << "trimmed box, trial " << trial;
        }
      }
    }
  }
}

TEST(Octree, FrontToBackOrderNeverPutsAnOccluderLater) {
  std::mt19937 rng(99);
  std::uniform_real_distribution<double> u(0, 1);
  for (int trial = 0; trial < 20; ++trial) {
    Case c = random_case(rng);
    const Octree t = Octree::build(c.scan, &c.labels, c.objects, c.n);
    const auto& s = c.scan.grid().size;
    for (int e = 0; e < 6; ++e) {
      Vec3 eye;
      if (e < 2) {  // inside the volume
        eye = {u(rng) * (s[0] - 1), u(rng) * (s[1] - 1), u(rng) * (s[2] - 1)};
      } else if (e == 2) {  // exactly on macro-cell boundaries
        eye = {double(c.n), double(std::min<int64_t>(c.n, s[1] - 1)), 0.0};
      } else {  // outside
        eye = {(u(rng) * 3 - 1) * s[0], (u(rng) * 3 - 1) * s[1], (u(rng) * 3 - 1) * s[2]};
      }
      const auto order = t.active_macro_cells(0, -700, eye);
      std::map<std::array<int32_t, 3>, std::size_t> rank;
      for (std::size_t i = 0; i < order.size(); ++i) rank[order[i]] = i;
      for (int r = 0; r < 300; ++r) {
        const Vec3 target{u(rng) * (s[0] - 1), u(rng) * (s[1] - 1), u(rng) * (s[2] - 1)};
        const Vec3 d{target[0] - eye[0], target[1] - eye[1], target[2] - eye[2]};
        std::vector<std::pair<double, std::size_t>> hits;
        for (const auto& m : order) {
          const double te = box_entry(eye, d, t.node_cells(0, m));
          if (std::isfinite(te)) hits.push_back({te, rank[m]});
        }
        std::sort(hits.begin(), hits.end());
        for (std::size_t h = 1; h < hits.size(); ++h) {
          if (hits[h].first > hits[h - 1].first + 1e-9) {
            ASSERT_LT(hits[h - 1].second, hits[h].second) << "occluder listed after what it occludes, trial " << trial;
          }
        }
      }
    }
  }
}

// An object's sparse tree holds the macro-cells its voxels lie in and their ancestors, no more: an object listed
// but absent from the labels has no node at all, a one-voxel object inside a macro-cell one node a level, and a
// voxel on a macro-cell corner (shared by the 8 macro-cells around it, which have one parent) 8 leaves and then one
// node a level. 64^3 voxels, 63 cells a side, macro-cells of 4: 16, 8, 4, 2 and 1 nodes a side, 5 levels.
TEST(Octree, AbsentObjectsCostNothing) {
  Grid g;
  g.size = {64, 64, 64};
  std::mt19937 rng(5);
  Volume scan = random_scan(rng, g);
  Volume labels(g, ScalarType::UInt8);
  labels.set_value(g.linear_index(10, 10, 10), 1);  // inside macro-cell (2, 2, 2), which spans voxels 8..12
  labels.set_value(g.linear_index(12, 12, 12), 2);  // the corner shared by macro-cells (2..3, 2..3, 2..3)
  ObjectField one, corner, absent;
  one.label = 1;
  corner.label = 2;
  absent.label = 3;
  OctreeBuildStats stats;
  const Octree t = Octree::build(scan, &labels, {one, corner, absent}, 4, &stats);
  const std::size_t levels = t.levels().size();
  ASSERT_EQ(levels, 5u);
  ASSERT_EQ(t.objects().size(), 3u);
  EXPECT_EQ(t.object(1)->nodes.size(), levels);
  EXPECT_EQ(t.object(2)->nodes.size(), 8 + (levels - 1));
  EXPECT_TRUE(t.object(3)->nodes.empty());
  EXPECT_EQ(stats.object_nodes, static_cast<int64_t>(levels + 8 + (levels - 1)));
  // The absent object has no surface anywhere, at any threshold.
  for (double threshold : {-1000.0, 0.0, 1000.0}) EXPECT_TRUE(t.active_macro_cells(3, threshold, {32, 32, 32}).empty());
  // The leaves, found by walking each tree down from its root through the child masks.
  const auto leaves = [&](uint32_t label) {
    const auto& nodes = t.object(label)->nodes;
    std::set<Int3> out;
    struct At {
      std::size_t node;
      int level;
      Int3 c;
    };
    std::vector<At> stack{{0, static_cast<int>(levels) - 1, {0, 0, 0}}};
    while (!stack.empty()) {
      const At a = stack.back();
      stack.pop_back();
      if (a.level == 0) {
        out.insert(a.c);
        continue;
      }
      uint32_t next = nodes[a.node].first_child;
      for (int b = 0; b < 8; ++b)
        if (nodes[a.node].child_mask & (1u << b))
          stack.push_back({next++, a.level - 1, {2 * a.c[0] + (b & 1), 2 * a.c[1] + ((b >> 1) & 1), 2 * a.c[2] + ((b >> 2) & 1)}});
    }
    return out;
  };
  EXPECT_EQ(leaves(1), (std::set<Int3>{{2, 2, 2}}));
  std::set<Int3> around;
  for (int z = 2; z <= 3; ++z)
    for (int y = 2; y <= 3; ++y)
      for (int x = 2; x <= 3; ++x) around.insert({x, y, z});
  EXPECT_EQ(leaves(2), around);
}

TEST(Octree, SerializationRoundTripsAndRejectsDamage) {
  std::mt19937 rng(7);
  Case c = random_case(rng);
  const Octree t = Octree::build(c.scan, &c.labels, c.objects, c.n);
  const std::string bytes = t.serialize();
  const Octree back = Octree::deserialize(bytes, "x.veoct");
  EXPECT_EQ(back.active_macro_cells(0, -500, {1, 2, 3}), t.active_macro_cells(0, -500, {1, 2, 3}));
  EXPECT_EQ(back.active_macro_cells(2, 0, {1, 2, 3}), t.active_macro_cells(2, 0, {1, 2, 3}));
  EXPECT_NO_THROW(back.check_matches(c.scan, &c.labels, "x.veoct"));

  auto expect_refused = [&](const std::string& data, const std::string& what) {
    try {
      Octree::deserialize(data, "bad.veoct");
      ADD_FAILURE() << what << " was accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("bad.veoct"), std::string::npos) << e.what();
    }
  };
  for (std::size_t pos : {std::size_t{3}, std::size_t{20}, bytes.size() / 2, bytes.size() - 2}) {
    std::string flipped = bytes;
    flipped[pos] = static_cast<char>(flipped[pos] ^ 0x40);
    expect_refused(flipped, "a flipped byte at " + std::to_string(pos));
  }
  expect_refused(bytes.substr(0, bytes.size() / 3), "a truncated file");
  expect_refused(bytes.substr(0, 10), "a very short file");
  std::string version = bytes;
  version[8] = 9;
  expect_refused(version, "a wrong version");

  Volume other = c.scan;
  other = c.scan.converted(ScalarType::Int16);
  other.set_value(0, other.value(0) + 1);
  EXPECT_THROW(back.check_matches(other, &c.labels, "x.veoct"), InputError);
  EXPECT_THROW(back.check_matches(c.scan, nullptr, "x.veoct"), InputError);
}

}  // namespace
}  // namespace ve

namespace ve {
namespace {

TEST(Octree, AnyThreadCountBuildsTheSameOctree) {
  for (unsigned seed : {3u, 11u}) {
    std::mt19937 rng(seed);
    Case c = random_case(rng);
    const std::string one = Octree::build(c.scan, &c.labels, c.objects, c.n, nullptr, 1).serialize();
    for (int threads : {2, 3, 5}) {
      const std::string many = Octree::build(c.scan, &c.labels, c.objects, c.n, nullptr, threads).serialize();
      EXPECT_TRUE(one == many) << threads << " threads, seed " << seed;
    }
  }
}

}  // namespace
}  // namespace ve
