#include "octree/octree.h"

#include <algorithm>
#include <bit>
#include <chrono>
#include <cmath>
#include <limits>
#include <unordered_map>

#include "core/parallel.h"
#include "octree/field.h"

namespace ve {

namespace {

struct LeafRange {
  int64_t linear;  // at its level
  float min, max;
};

template <class T>
void store_range(std::vector<std::byte>& ranges, int64_t node, T lo, T hi) {
  T* p = reinterpret_cast<T*>(ranges.data());
  p[2 * node] = lo;
  p[2 * node + 1] = hi;
}

// Fills every object's `floor` that was not given: the lowest value the object's own voxels take, so that voxels
// outside it (clamped to at most the floor) can never be inside at any allowed threshold.
template <class T, class L>
void compute_floors(const T* scan, const L* labels, int64_t n, std::vector<ObjectField>& objects,
                    const std::vector<int>& lut, int threads) {
  // Per block of voxels, then the least of the blocks: a minimum is the same in any order.
  constexpr int64_t kBlock = int64_t{1} << 22;
  const auto blocks = static_cast<std::size_t>((n + kBlock - 1) / kBlock);
  std::vector<std::vector<double>> block_lowest(blocks, std::vector<double>(objects.size(), std::numeric_limits<double>::infinity()));
  parallel_blocks(n, kBlock, threads, [&](int64_t b, int64_t e) {
    std::vector<double>& lowest = block_lowest[static_cast<std::size_t>(b / kBlock)];
    for (int64_t v = b; v < e; ++v) {
      const auto l = static_cast<std::size_t>(labels[v]);
      if (l == 0 || l >= lut.size() || lut[l] < 0) continue;
      const auto o = static_cast<std::size_t>(lut[l]);
      double s = static_cast<double>(scan[v]);
      if (objects[o].kind == FieldKind::Lifted) s += objects[o].offset;
      lowest[o] = std::min(lowest[o], s);
    }
  });
  std::vector<double> lowest(objects.size(), std::numeric_limits<double>::infinity());
  for (const auto& bl : block_lowest)
    for (std::size_t o = 0; o < objects.size(); ++o) lowest[o] = std::min(lowest[o], bl[o]);
  for (std::size_t o = 0; o < objects.size(); ++o) {
    if (objects[o].kind == FieldKind::Volume || objects[o].floor_given) continue;
    // An object absent from the labels keeps an unreachable floor: it has no surface anywhere.
    objects[o].floor = std::isfinite(lowest[o]) ? lowest[o] : std::numeric_limits<float>::max();
  }
}

// Slabs of macro-cells (one mz each) in parallel: every slab writes its own organ nodes and collects its own
// object leaves, which are then joined in slab order, so the octree is the same on any number of threads.
template <class T, class L>
void build_leaves(const Volume& scan, const L* labels, int n, const std::vector<ObjectField>& objects,
                  const std::vector<int>& lut, const OctreeLevel& level0, std::vector<std::byte>& organ,
                  std::vector<std::vector<LeafRange>>& object_leaves, int threads) {
  const T* s = scan.data<T>();
  const auto& size = scan.grid().size;
  FieldSampler<T, L> sampler(s, labels, size);
  std::vector<ObjectFieldView> views;
  for (const auto& o : objects) views.push_back(make_field_view(o));
  const auto& d = level0.dims;
  std::vector<std::vector<std::vector<LeafRange>>> slab_leaves(static_cast<std::size_t>(d[2]));
  parallel_blocks(d[2], 1, threads, [&](int64_t slab, int64_t) {
    const auto mz = static_cast<int32_t>(slab);
    std::vector<std::vector<LeafRange>>& leaves_of = slab_leaves[static_cast<std::size_t>(slab)];
    leaves_of.resize(objects.size());
    std::vector<int> present;
    std::vector<char> seen(objects.size(), 0);
    for (int32_t my = 0; my < d[1]; ++my)
      for (int32_t mx = 0; mx < d[0]; ++mx) {
        const int64_t i0 = int64_t(mx) * n, j0 = int64_t(my) * n, k0 = int64_t(mz) * n;
        const int64_t i1 = std::min<int64_t>(i0 + n, size[0] - 1), j1 = std::min<int64_t>(j0 + n, size[1] - 1),
                      k1 = std::min<int64_t>(k0 + n, size[2] - 1);
        T lo = std::numeric_limits<T>::max(), hi = std::numeric_limits<T>::lowest();
        present.clear();
        for (int64_t k = k0; k <= k1; ++k)
          for (int64_t j = j0; j <= j1; ++j) {
            const int64_t row = sampler.index(0, j, k);
            for (int64_t i = i0; i <= i1; ++i) {
              const T v = s[row + i];
              lo = std::min(lo, v);
              hi = std::max(hi, v);
              if (labels) {
                const auto l = static_cast<std::size_t>(labels[row + i]);
                if (l != 0 && l < lut.size() && lut[l] >= 0 && !seen[static_cast<std::size_t>(lut[l])]) {
                  seen[static_cast<std::size_t>(lut[l])] = 1;
                  present.push_back(lut[l]);
                }
              }
            }
          }
        const int64_t linear = level0.linear({mx, my, mz});
        store_range<T>(organ, level0.offset + linear, lo, hi);
        for (std::size_t o = 0; o < objects.size(); ++o) {
          if (objects[o].kind != FieldKind::Volume) continue;
          const auto& v = views[o];
          bool overlaps = true;
          for (int a = 0; a < 3; ++a) {
            const int64_t b0 = a == 0 ? i0 : a == 1 ? j0 : k0, b1 = a == 0 ? i1 : a == 1 ? j1 : k1;
            if (b1 < v.box_lo[a] || b0 >= v.box_lo[a] + v.box_size[a]) overlaps = false;
          }
          if (overlaps) present.push_back(static_cast<int>(o));
        }
        for (int o : present) {
          seen[static_cast<std::size_t>(o)] = 0;
          const auto& v = views[static_cast<std::size_t>(o)];
          float flo = std::numeric_limits<float>::max(), fhi = std::numeric_limits<float>::lowest();
          for (int64_t k = k0; k <= k1; ++k)
            for (int64_t j = j0; j <= j1; ++j)
              for (int64_t i = i0; i <= i1; ++i) {
                const float f = sampler.object(v, i, j, k);
                flo = std::min(flo, f);
                fhi = std::max(fhi, f);
              }
          leaves_of[static_cast<std::size_t>(o)].push_back({linear, flo, fhi});
        }
      }
  });
  for (auto& slab : slab_leaves)
    for (std::size_t o = 0; o < objects.size(); ++o)
      object_leaves[o].insert(object_leaves[o].end(), slab[o].begin(), slab[o].end());
}

template <class T>
void build_upper_levels(std::vector<std::byte>& organ, const std::vector<OctreeLevel>& levels) {
  T* r = reinterpret_cast<T*>(organ.data());
  for (std::size_t l = 1; l < levels.size(); ++l) {
    const auto& up = levels[l];
    const auto& down = levels[l - 1];
    for (int32_t z = 0; z < up.dims[2]; ++z)
      for (int32_t y = 0; y < up.dims[1]; ++y)
        for (int32_t x = 0; x < up.dims[0]; ++x) {
          T lo = std::numeric_limits<T>::max(), hi = std::numeric_limits<T>::lowest();
          for (int c = 0; c < 8; ++c) {
            const Int3 cc{2 * x + (c & 1), 2 * y + ((c >> 1) & 1), 2 * z + ((c >> 2) & 1)};
            if (cc[0] >= down.dims[0] || cc[1] >= down.dims[1] || cc[2] >= down.dims[2]) continue;
            const int64_t node = down.offset + down.linear(cc);
            lo = std::min(lo, r[2 * node]);
            hi = std::max(hi, r[2 * node + 1]);
          }
          const int64_t node = up.offset + up.linear({x, y, z});
          r[2 * node] = lo;
          r[2 * node + 1] = hi;
        }
  }
}

Int3 coord_of(const OctreeLevel& level, int64_t linear) {
  const int64_t x = linear % level.dims[0];
  const int64_t y = (linear / level.dims[0]) % level.dims[1];
  const int64_t z = linear / (int64_t(level.dims[0]) * level.dims[1]);
  return {static_cast<int32_t>(x), static_cast<int32_t>(y), static_cast<int32_t>(z)};
}

// Builds an object's sparse tree from its leaves: levels upward by merging siblings, then nodes laid out
// breadth-first so that each node's children are consecutive.
std::vector<ObjectNode> build_object_tree(std::vector<LeafRange> leaves, const std::vector<OctreeLevel>& levels) {
  if (leaves.empty()) return {};
  std::vector<std::vector<LeafRange>> per_level(levels.size());
  std::sort(leaves.begin(), leaves.end(), [](auto& a, auto& b) { return a.linear < b.linear; });
  per_level[0] = std::move(leaves);
  for (std::size_t l = 1; l < levels.size(); ++l) {
    std::vector<LeafRange> parents;
    parents.reserve(per_level[l - 1].size());
    for (const auto& c : per_level[l - 1]) {
      const Int3 cc = coord_of(levels[l - 1], c.linear);
      parents.push_back({levels[l].linear({cc[0] / 2, cc[1] / 2, cc[2] / 2}), c.min, c.max});
    }
    std::sort(parents.begin(), parents.end(), [](auto& a, auto& b) { return a.linear < b.linear; });
    std::vector<LeafRange> merged;
    for (const auto& p : parents) {
      if (!merged.empty() && merged.back().linear == p.linear) {
        merged.back().min = std::min(merged.back().min, p.min);
        merged.back().max = std::max(merged.back().max, p.max);
      } else {
        merged.push_back(p);
      }
    }
    per_level[l] = std::move(merged);
  }
  // Breadth-first layout from the root.
  struct Pending {
    int level;
    std::size_t index;  // into per_level[level]
  };
  std::vector<ObjectNode> nodes;
  std::vector<Pending> queue;
  const int top = static_cast<int>(levels.size()) - 1;
  queue.push_back({top, 0});
  nodes.push_back({per_level[top][0].min, per_level[top][0].max, 0, 0});
  for (std::size_t q = 0; q < queue.size(); ++q) {
    const auto [l, idx] = queue[q];
    if (l == 0) continue;
    const Int3 c = coord_of(levels[l], per_level[l][idx].linear);
    const auto& down = levels[l - 1];
    nodes[q].first_child = static_cast<uint32_t>(nodes.size());
    for (int b = 0; b < 8; ++b) {
      const Int3 cc{2 * c[0] + (b & 1), 2 * c[1] + ((b >> 1) & 1), 2 * c[2] + ((b >> 2) & 1)};
      if (cc[0] >= down.dims[0] || cc[1] >= down.dims[1] || cc[2] >= down.dims[2]) continue;
      const int64_t lin = down.linear(cc);
      auto& vec = per_level[l - 1];
      auto it = std::lower_bound(vec.begin(), vec.end(), lin, [](const LeafRange& r, int64_t v) { return r.linear < v; });
      if (it == vec.end() || it->linear != lin) continue;
      nodes[q].child_mask = static_cast<uint8_t>(nodes[q].child_mask | (1u << b));
      queue.push_back({l - 1, static_cast<std::size_t>(it - vec.begin())});
      nodes.push_back({it->min, it->max, 0, 0});
    }
  }
  return nodes;
}

template <class F>
decltype(auto) visit_labels(const Volume* labels, F&& f) {
  if (!labels) return f(static_cast<const uint8_t*>(nullptr));
  if (labels->type() == ScalarType::UInt8) return f(labels->data<uint8_t>());
  return f(labels->data<uint16_t>());
}

template <class F>
decltype(auto) visit_scan(const Volume& scan, F&& f) {
  switch (scan.type()) {
    case ScalarType::UInt8: return f(scan.data<uint8_t>());
    case ScalarType::Int8: return f(scan.data<int8_t>());
    case ScalarType::UInt16: return f(scan.data<uint16_t>());
    case ScalarType::Int16: return f(scan.data<int16_t>());
    case ScalarType::Float32: return f(scan.data<float>());
    default: break;
  }
  throw std::invalid_argument("octree: scan type must be uint8, int8, uint16, int16 or float32");
}

}  // namespace

std::vector<OctreeLevel> make_octree_levels(const Int3& cells, int n) {
  std::vector<OctreeLevel> levels;
  Int3 d{(cells[0] + n - 1) / n, (cells[1] + n - 1) / n, (cells[2] + n - 1) / n};
  int64_t offset = 0;
  while (true) {
    OctreeLevel l;
    l.dims = d;
    l.offset = offset;
    offset += l.count();
    levels.push_back(l);
    if (d[0] == 1 && d[1] == 1 && d[2] == 1) break;
    d = {(d[0] + 1) / 2, (d[1] + 1) / 2, (d[2] + 1) / 2};
  }
  return levels;
}

Octree Octree::build(const Volume& scan, const Volume* labels, std::vector<ObjectField> objects, int n,
                     OctreeBuildStats* stats, int threads) {
  const auto t0 = std::chrono::steady_clock::now();
  if (n < kMinMacroCell || n > kMaxMacroCell)
    throw UsageError("macro-cell size must be from 2 to 16 cells, not " + std::to_string(n));
  const auto& g = scan.grid();
  for (int a = 0; a < 3; ++a)
    if (g.size[a] < 2) throw std::invalid_argument("octree: the volume needs at least 2 voxels on every axis");
  if (labels) {
    if (!labels->grid().same_geometry(g)) throw std::invalid_argument("octree: labels are on another grid");
    if (labels->type() != ScalarType::UInt8 && labels->type() != ScalarType::UInt16)
      throw std::invalid_argument("octree: labels must be uint8 or uint16");
  }
  Octree t;
  t.grid_ = g;
  t.scan_type_ = scan.type();
  t.n_ = n;
  t.cells_ = {static_cast<int32_t>(g.size[0] - 1), static_cast<int32_t>(g.size[1] - 1),
              static_cast<int32_t>(g.size[2] - 1)};
  t.levels_ = make_octree_levels(t.cells_, n);
  const int64_t nodes = t.levels_.back().offset + 1;
  t.organ_ranges_.assign(static_cast<std::size_t>(nodes) * 2 * scalar_size(scan.type()), std::byte{0});
  if (labels && objects.empty()) objects = default_object_fields(*labels);
  for (const auto& o : objects)
    if (o.kind != FieldKind::Volume && !labels)
      throw std::invalid_argument("octree: object " + std::to_string(o.label) + " needs a label volume");
  for (auto& o : objects)
    if (o.kind == FieldKind::Volume && !o.floor_given) {
      // An artificial field's lowest value, in its box or beyond it: every threshold above it means something (a
      // floor left at 0 raised a level of -415 HU to 0).
      o.floor = std::min(static_cast<double>(o.outside), o.field.value_range().first);
    }
  std::vector<int> lut;
  for (std::size_t i = 0; i < objects.size(); ++i) {
    if (objects[i].kind == FieldKind::Volume) continue;
    if (objects[i].label >= lut.size()) lut.resize(objects[i].label + 1, -1);
    lut[objects[i].label] = static_cast<int>(i);
  }
  std::vector<std::vector<LeafRange>> leaves(objects.size());
  visit_scan(scan, [&](const auto* s) {
    using T = std::remove_cv_t<std::remove_pointer_t<decltype(s)>>;
    visit_labels(labels, [&](const auto* l) {
      if (l) compute_floors(s, l, g.voxel_count(), objects, lut, threads);
      build_leaves<T>(scan, l, n, objects, lut, t.levels_[0], t.organ_ranges_, leaves, threads);
    });
    build_upper_levels<T>(t.organ_ranges_, t.levels_);
  });
  for (std::size_t o = 0; o < objects.size(); ++o) {
    ObjectTree tree;
    tree.nodes = build_object_tree(std::move(leaves[o]), t.levels_);
    tree.field = std::move(objects[o]);
    t.objects_.push_back(std::move(tree));
  }
  t.volume_crc_ = scan.crc32();
  t.has_labels_ = labels != nullptr;
  t.labels_crc_ = labels ? labels->crc32() : 0;
  if (stats) {
    stats->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    stats->organ_nodes = nodes;
    stats->object_nodes = 0;
    for (const auto& o : t.objects_) stats->object_nodes += static_cast<int64_t>(o.nodes.size());
    stats->bytes_in_memory = t.bytes_in_memory();
  }
  return t;
}

const ObjectTree* Octree::object(uint32_t label) const {
  for (const auto& o : objects_)
    if (o.field.label == label) return &o;
  return nullptr;
}

CellBox Octree::node_cells(int level, const Int3& c) const {
  const int32_t span = n_ << level;
  CellBox b;
  for (int a = 0; a < 3; ++a) {
    b.lo[a] = std::min(c[a] * span, cells_[a]);
    b.hi[a] = std::min((c[a] + 1) * span, cells_[a]);
  }
  return b;
}

std::pair<double, double> Octree::organ_range(int level, const Int3& c) const {
  const int64_t node = levels_[static_cast<std::size_t>(level)].offset + levels_[static_cast<std::size_t>(level)].linear(c);
  switch (scan_type_) {
    case ScalarType::UInt8: return {organ_ranges<uint8_t>()[2 * node], organ_ranges<uint8_t>()[2 * node + 1]};
    case ScalarType::Int8: return {organ_ranges<int8_t>()[2 * node], organ_ranges<int8_t>()[2 * node + 1]};
    case ScalarType::UInt16: return {organ_ranges<uint16_t>()[2 * node], organ_ranges<uint16_t>()[2 * node + 1]};
    case ScalarType::Int16: return {organ_ranges<int16_t>()[2 * node], organ_ranges<int16_t>()[2 * node + 1]};
    default: return {organ_ranges<float>()[2 * node], organ_ranges<float>()[2 * node + 1]};
  }
}

std::vector<Int3> Octree::active_macro_cells(uint32_t object, double threshold, const Vec3& eye) const {
  std::vector<Int3> out;
  const ObjectTree* tree = nullptr;
  if (object != 0) {
    tree = this->object(object);
    if (!tree || tree->nodes.empty()) return out;
    threshold = std::max(threshold, tree->field.floor);
  }
  const float t = static_cast<float>(threshold);
  auto active = [&](int level, const Int3& c, int64_t cursor) {
    if (tree) {
      const auto& node = tree->nodes[static_cast<std::size_t>(cursor)];
      return node.min <= t && t < node.max;
    }
    const auto [lo, hi] = organ_range(level, c);
    return static_cast<float>(lo) <= t && t < static_cast<float>(hi);
  };
  auto recurse = [&](auto&& self, int level, const Int3& c, int64_t cursor) -> void {
    if (!active(level, c, cursor)) return;
    if (level == 0) {
      out.push_back(c);
      return;
    }
    // Children are visited far-side-last: the bits of (child ^ eye side) only ever gain along a ray from the eye.
    const int32_t half = n_ << (level - 1);
    int eye_side = 0;
    for (int a = 0; a < 3; ++a)
      if (eye[a] >= static_cast<double>((2 * c[a] + 1) * half)) eye_side |= 1 << a;
    const auto& down = levels_[static_cast<std::size_t>(level - 1)];
    for (int i = 0; i < 8; ++i) {
      const int b = i ^ eye_side;
      const Int3 cc{2 * c[0] + (b & 1), 2 * c[1] + ((b >> 1) & 1), 2 * c[2] + ((b >> 2) & 1)};
      if (cc[0] >= down.dims[0] || cc[1] >= down.dims[1] || cc[2] >= down.dims[2]) continue;
      int64_t child_cursor = -1;
      if (tree) {
        const auto& node = tree->nodes[static_cast<std::size_t>(cursor)];
        if (!(node.child_mask & (1u << b))) continue;
        child_cursor = node.first_child + std::popcount(static_cast<unsigned>(node.child_mask & ((1u << b) - 1)));
      }
      self(self, level - 1, cc, child_cursor);
    }
  };
  recurse(recurse, top_level(), {0, 0, 0}, 0);
  return out;
}

std::size_t Octree::bytes_in_memory() const {
  std::size_t b = sizeof(*this) + organ_ranges_.size() + levels_.size() * sizeof(OctreeLevel);
  for (const auto& o : objects_) b += o.nodes.size() * sizeof(ObjectNode) + o.field.field.byte_size();
  return b;
}

SurfaceCells surface_cells(const Volume& scan, const Volume* labels, const ObjectField* object, int n,
                           const Int3& m, double threshold) {
  SurfaceCells out;
  const auto& size = scan.grid().size;
  const int nbits = n * n * n;
  out.bits.assign(static_cast<std::size_t>((nbits + 63) / 64), 0);
  out.box.lo = {std::numeric_limits<int32_t>::max(), std::numeric_limits<int32_t>::max(),
                std::numeric_limits<int32_t>::max()};
  out.box.hi = {std::numeric_limits<int32_t>::min(), std::numeric_limits<int32_t>::min(),
                std::numeric_limits<int32_t>::min()};
  ObjectFieldView view;
  if (object) {
    view = make_field_view(*object);
    threshold = std::max(threshold, object->floor);
  }
  const float t = static_cast<float>(threshold);
  bool any = false;
  visit_scan(scan, [&](const auto* s) {
    visit_labels(labels, [&](const auto* l) {
      FieldSampler sampler(s, l, size);
      for (int z = 0; z < n; ++z)
        for (int y = 0; y < n; ++y)
          for (int x = 0; x < n; ++x) {
            const int64_t i = int64_t(m[0]) * n + x, j = int64_t(m[1]) * n + y, k = int64_t(m[2]) * n + z;
            if (i >= size[0] - 1 || j >= size[1] - 1 || k >= size[2] - 1) continue;
            float c[8];
            sampler.corners(object ? &view : nullptr, i, j, k, c);
            if (!is_surface_cell(c, t)) continue;
            any = true;
            const int bit = x + n * (y + n * z);
            out.bits[static_cast<std::size_t>(bit / 64)] |= uint64_t{1} << (bit % 64);
            const Int3 cell{static_cast<int32_t>(i), static_cast<int32_t>(j), static_cast<int32_t>(k)};
            for (int a = 0; a < 3; ++a) {
              out.box.lo[a] = std::min(out.box.lo[a], cell[a]);
              out.box.hi[a] = std::max(out.box.hi[a], cell[a] + 1);
            }
          }
    });
  });
  if (!any) out.box = CellBox{};
  return out;
}

}  // namespace ve
