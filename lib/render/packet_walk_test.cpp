#include "render/packet_walk.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "octree/field.h"
#include "render/intersection.h"

namespace ve {
namespace {

// A cell visit as the caller sees it; t values compared bit for bit.
struct CellVisit {
  int32_t c[3];
  int32_t index;
  float t_in, t_out;
  bool operator==(const CellVisit& o) const {
    return std::memcmp(c, o.c, sizeof c) == 0 && index == o.index && std::memcmp(&t_in, &o.t_in, sizeof t_in) == 0 &&
           std::memcmp(&t_out, &o.t_out, sizeof t_out) == 0;
  }
};

template <class T>
struct Scene {
  int nx, ny, nz;
  std::vector<T> scan;
  std::vector<uint8_t> labels;
  // One surface: an object of the label volume (masked or lifted, with or without labels) or the scan itself, its
  // threshold and its cells.
  struct Surface {
    bool object = false;
    ObjectFieldView view;
    float iso = 0;
    std::vector<uint64_t> mask;
    bool has(int32_t index) const { return (mask[static_cast<std::size_t>(index >> 6)] >> (index & 63)) & 1; }
  };
  std::vector<Surface> surfaces;
  std::vector<uint64_t> mask;  // the union
  IBox box;
  int32_t stride[3];
  int32_t index_of(const int32_t c[3]) const {
    return (c[0] - box.lo[0]) * stride[0] + (c[1] - box.lo[1]) * stride[1] + (c[2] - box.lo[2]) * stride[2];
  }
  FieldSampler<T, uint8_t> sampler() const {
    return FieldSampler<T, uint8_t>(scan.data(), labels.empty() ? nullptr : labels.data(), {nx, ny, nz});
  }
  void corners(const Surface& f, const int32_t c[3], float out[8]) const {
    sampler().corners(f.object ? &f.view : nullptr, c[0], c[1], c[2], out);
  }
  std::vector<PacketSurface<T, uint8_t>> packet_surfaces() const {
    std::vector<PacketSurface<T, uint8_t>> out;
    for (const Surface& f : surfaces) {
      PacketSurface<T, uint8_t> p;
      p.mask = f.mask.data();
      p.iso = f.iso;
      p.field.scan = scan.data();
      p.field.sy = nx;
      p.field.sz = int64_t(nx) * ny;
      p.field.voxels = p.field.sz * nz;
      p.field.object = f.object;
      p.field.labels = labels.empty() ? nullptr : labels.data();
      p.field.label = f.view.label;
      p.field.lift = f.view.kind == FieldKind::Lifted ? f.view.offset : 0.0f;
      p.field.floor = f.view.floor;
      out.push_back(p);
    }
    return out;
  }
  // The first crossing of any surface in the cell, as the renderer's scalar casters find it.
  std::optional<float> first_crossing(const Ray<float>& r, const int32_t c[3], int32_t index, float t_in, float t_out,
                                      Intersection method) const {
    std::optional<float> best;
    for (const Surface& f : surfaces) {
      if (!f.has(index)) continue;
      float k[8];
      corners(f, c, k);
      const CellRay<float> cr{{r.e[0] - c[0], r.e[1] - c[1], r.e[2] - c[2]}, {r.d[0], r.d[1], r.d[2]}};
      const auto t = intersect_cell<float>(k, f.iso, cr, t_in, t_out, method);
      if (t && (!best || *t < *best)) best = t;
    }
    return best;
  }
};

// A smooth field with its iso-surface through the box, quantized to the scan type, so that many cells have corners
// within a unit or two of the threshold (the packet's rounding margin is exercised).
// With `object`, label 3 covers a random ball (the rest random labels), and the surface is that object, masked or
// lifted, with its floor below, at or above the threshold; with `second`, the scan's own surface 150 above the
// threshold is a second surface.
template <class T>
Scene<T> make_scene(std::mt19937& rng, float iso, int object, bool second = false, double amplitude = 1.0) {
  Scene<T> s;
  s.nx = 21, s.ny = 17, s.nz = 19;
  s.scan.resize(static_cast<std::size_t>(s.nx * s.ny * s.nz));
  std::uniform_real_distribution<double> u(0, 1);
  const double fx = 0.2 + 0.6 * u(rng), fy = 0.2 + 0.6 * u(rng), fz = 0.2 + 0.6 * u(rng), ph = 6.3 * u(rng);
  for (int z = 0; z < s.nz; ++z)
    for (int y = 0; y < s.ny; ++y)
      for (int x = 0; x < s.nx; ++x) {
        const double v = iso + amplitude * (300 * std::sin(fx * x + ph) * std::cos(fy * y) +
                                            200 * std::sin(fz * z - ph) + 40 * (u(rng) - 0.5));
        s.scan[static_cast<std::size_t>(x + s.nx * (y + s.ny * z))] = static_cast<T>(std::lround(v));
      }
  typename Scene<T>::Surface first;
  first.iso = iso;
  if (object) {
    first.object = true;
    first.view.label = 3;
    first.view.kind = object == 1 ? FieldKind::Masked : FieldKind::Lifted;
    first.view.offset = object == 1 ? 0.0f : 150.0f;
    const double f = u(rng);
    first.view.floor = iso + (f < 0.3 ? -20.0f : (f < 0.5 ? 0.0f : 100.0f));
    if (object < 3) {  // 3: an object without a label volume
      s.labels.resize(s.scan.size());
      const double cx = s.nx * u(rng), cy = s.ny * u(rng), cz = s.nz * u(rng), r = 4 + 6 * u(rng);
      for (int z = 0; z < s.nz; ++z)
        for (int y = 0; y < s.ny; ++y)
          for (int x = 0; x < s.nx; ++x) {
            const bool in = (x - cx) * (x - cx) + (y - cy) * (y - cy) + (z - cz) * (z - cz) < r * r;
            s.labels[static_cast<std::size_t>(x + s.nx * (y + s.ny * z))] =
                in ? 3 : static_cast<uint8_t>(rng() % 3 == 0 ? 4 : 0);
          }
    }
  }
  s.surfaces.push_back(first);
  if (second) {
    typename Scene<T>::Surface organ;
    organ.iso = iso + 150;
    s.surfaces.push_back(organ);
  }
  std::uniform_int_distribution<int> start(0, 6), extent(3, 12);
  const int size[3] = {s.nx, s.ny, s.nz};
  for (int a = 0; a < 3; ++a) {
    s.box.lo[a] = start(rng);
    s.box.hi[a] = std::min(size[a] - 1, s.box.lo[a] + extent(rng));
  }
  const int ex = s.box.hi[0] - s.box.lo[0], ey = s.box.hi[1] - s.box.lo[1];
  s.stride[0] = 1, s.stride[1] = ex, s.stride[2] = ex * ey;
  const int cells = ex * ey * (s.box.hi[2] - s.box.lo[2]);
  const std::size_t words = static_cast<std::size_t>((cells + 63) / 64);
  s.mask.assign(words, 0);
  for (auto& f : s.surfaces) {
    f.mask.assign(words, 0);
    for (int32_t z = s.box.lo[2]; z < s.box.hi[2]; ++z)
      for (int32_t y = s.box.lo[1]; y < s.box.hi[1]; ++y)
        for (int32_t x = s.box.lo[0]; x < s.box.hi[0]; ++x) {
          const int32_t c[3] = {x, y, z};
          float k[8];
          s.corners(f, c, k);
          float lo = k[0], hi = k[0];
          if (rng() % 16 == 0) lo = hi = f.iso;  // now and then a cell in the mask without a crossing
          for (float v : k) lo = std::min(lo, v), hi = std::max(hi, v);
          if (lo <= f.iso && f.iso <= hi) {
            const int32_t i = s.index_of(c);
            f.mask[static_cast<std::size_t>(i >> 6)] |= uint64_t{1} << (i & 63);
            s.mask[static_cast<std::size_t>(i >> 6)] |= uint64_t{1} << (i & 63);
          }
        }
  }
  return s;
}

// Rays from eyes inside and around the box, axis-parallel ones and ones through lattice points among them.
Ray<float> random_ray(std::mt19937& rng, const IBox& b) {
  std::uniform_real_distribution<double> u(0, 1);
  double e[3], d[3];
  for (int a = 0; a < 3; ++a) e[a] = b.lo[a] - 4 + (b.hi[a] - b.lo[a] + 8) * u(rng);
  const int kind = static_cast<int>(u(rng) * 10);
  if (kind == 0) {
    for (double& v : e) v = std::round(v);  // on a lattice point
  }
  double len = 0;
  for (int a = 0; a < 3; ++a) {
    // Mostly towards a point of the box, so that most lanes enter it.
    d[a] = kind < 6 ? b.lo[a] + (b.hi[a] - b.lo[a]) * u(rng) - e[a] : u(rng) * 2 - 1;
    if (kind == 1 && a != 2) d[a] = 0;  // along z
    if (kind == 2 && a == 0) d[a] = 0;  // in a plane x = const
    len += d[a] * d[a];
  }
  if (len == 0) d[2] = len = 1;
  const double spacing = 0.3 + 1.2 * u(rng);  // index units per mm along the ray
  for (double& v : d) v = v / std::sqrt(len) / spacing;
  return make_ray<float>(e, d);
}

// The scalar reference: every masked cell of each lane's walk, and where the exact intersection first hits.
// What a run of packets did, for the tests' expectations.
struct PacketCounts {
  int hits = 0;          // lanes with a hit
  int skipped = 0;       // masked cells the SIMD test passed over
  int simd_roots = 0;    // hits refined in SIMD
  int missed_box = 0;    // lanes whose ray misses the box
  float worst_root = 0;  // the largest root difference as a share of its tolerance
};

// Eight lanes with the faces a raster would give them (now and then none, or a wrong one, as at the raster's
// margins), walked as a packet and one by one with walk_cells_indexed from local_ray_start, both intersecting with
// intersection.h.
template <class T>
void check_packets(std::mt19937& rng, const Scene<T>& s, Intersection method, PacketCounts& counts) {
  std::vector<Ray<float>> rays(kPacketLanes);
  std::vector<PacketLane> lanes(kPacketLanes);
  for (int l = 0; l < kPacketLanes; ++l) {
    Ray<float>& r = rays[static_cast<std::size_t>(l)];
    r = random_ray(rng, s.box);
    float t;
    int axis = -1;
    if (!box_entry(r, s.box, t, axis)) axis = -1;
    const int kind = static_cast<int>(rng() % 8);
    int face = axis, side = axis >= 0 && r.d[axis] < 0 ? 1 : 0;
    if (kind == 0) face = -1;
    if (kind == 1) face = static_cast<int>(rng() % 3), side = static_cast<int>(rng() % 2);
    lanes[static_cast<std::size_t>(l)] = {&r, face, side};
  }
  const int count = 1 + static_cast<int>(rng() % kPacketLanes);
  auto first_hit = [&](int lane, const int32_t* c, int32_t index, float t_in, float t_out, std::optional<float>& hit) {
    if (!(t_out > t_in)) return true;
    hit = s.first_crossing(rays[static_cast<std::size_t>(lane)], c, index, t_in, t_out, method);
    return !hit;
  };
  std::vector<std::vector<CellVisit>> expected(kPacketLanes), got(kPacketLanes);
  std::vector<std::optional<float>> expected_hit(kPacketLanes), got_hit(kPacketLanes);
  uint32_t expected_started = 0;
  for (int l = 0; l < count; ++l) {
    const PacketLane& lane = lanes[static_cast<std::size_t>(l)];
    int32_t c[3];
    if (!local_ray_start(*lane.ray, s.box, lane.face_axis, lane.face_side, c)) {
      ++counts.missed_box;
      continue;
    }
    expected_started |= 1u << l;
    walk_cells_indexed(
        *lane.ray, s.box, c, s.stride, s.index_of(c), [&](const int32_t* cell, int32_t index, float t_in, float t_out) {
          if (!((s.mask[static_cast<std::size_t>(index >> 6)] >> (index & 63)) & 1)) return true;
          expected[static_cast<std::size_t>(l)].push_back({{cell[0], cell[1], cell[2]}, index, t_in, t_out});
          return first_hit(l, cell, index, t_in, t_out, expected_hit[static_cast<std::size_t>(l)]);
        });
  }
  std::vector<int> refined(kPacketLanes, 0);
  const auto surfaces = s.packet_surfaces();
  const uint32_t started = walk_packet(
      lanes.data(), count, s.box, s.box.lo, s.stride, s.mask.data(), surfaces.data(), static_cast<int>(surfaces.size()),
      method == Intersection::Exact,
      [&](int lane, const int32_t* cell, int32_t index, float t_in, float t_out) {
        EXPECT_LT(lane, count);
        got[static_cast<std::size_t>(lane)].push_back({{cell[0], cell[1], cell[2]}, index, t_in, t_out});
        return first_hit(lane, cell, index, t_in, t_out, got_hit[static_cast<std::size_t>(lane)]);
      },
      [&](int lane, const int32_t* cell, float t) {
        EXPECT_LT(lane, count);
        EXPECT_EQ(method, Intersection::Exact);
        // The cell's parameter range, for the comparison below, from the reference walk's own record of it.
        const int32_t index = s.index_of(cell);
        for (const CellVisit& v : expected[static_cast<std::size_t>(lane)])
          if (v.index == index) got[static_cast<std::size_t>(lane)].push_back(v);
        got_hit[static_cast<std::size_t>(lane)] = t;
        ++refined[static_cast<std::size_t>(lane)];
      });
  EXPECT_EQ(started, expected_started);
  for (int l = 0; l < count; ++l) {
    const auto& want = expected[static_cast<std::size_t>(l)];
    const auto& have = got[static_cast<std::size_t>(l)];
    // The packet's visits are the reference's in order, less cells the scalar test rejects as well.
    std::size_t j = 0;
    for (const CellVisit& v : have) {
      while (j < want.size() && !(want[j] == v)) {
        EXPECT_FALSE(s.first_crossing(rays[static_cast<std::size_t>(l)], want[j].c, want[j].index, want[j].t_in,
                                      want[j].t_out, method)
                         .has_value())
            << "the packet passed over a cell with a crossing";
        ++j;
        ++counts.skipped;
      }
      ASSERT_LT(j, want.size()) << "the packet visited a cell the scalar walk does not";
      ++j;
    }
    ASSERT_EQ(expected_hit[static_cast<std::size_t>(l)].has_value(), got_hit[static_cast<std::size_t>(l)].has_value());
    EXPECT_LE(refined[static_cast<std::size_t>(l)], 1);
    if (!expected_hit[static_cast<std::size_t>(l)]) continue;
    ++counts.hits;
    ASSERT_FALSE(have.empty());
    EXPECT_EQ(want.back(), have.back()) << "the first hit in another cell";
    const float te = *expected_hit[static_cast<std::size_t>(l)], tg = *got_hit[static_cast<std::size_t>(l)];
    if (refined[static_cast<std::size_t>(l)]) {
      // Refined in SIMD from a cubic that differs by roundings: the same root to the exact method's tolerance
      // (2e-6 of the cell's interval) and a few float steps.
      const float tolerance = 4e-6f * (want.back().t_out - want.back().t_in) + 8e-7f * std::abs(te);
      EXPECT_NEAR(tg, te, tolerance);
      counts.worst_root = std::max(counts.worst_root, std::abs(tg - te) / tolerance);
      ++counts.simd_roots;
    } else {
      EXPECT_EQ(te, tg);
    }
  }
}

template <class T>
// The field's swing and the thresholds scale with `amplitude`, which keeps 8-bit scans in their range.
PacketCounts run_packets(float offset, int object = 0, bool second = false, double amplitude = 1.0) {
  std::mt19937 rng(20261217);
  PacketCounts counts;
  for (int scene = 0; scene < 40; ++scene) {
    const double level = (scene % 3 == 0) ? -500.0 : (scene % 3 == 1 ? 99.5 : 0.0);
    const float iso = offset + static_cast<float>(level * (amplitude < 1 ? 0.05 : 1.0));
    const Scene<T> s = make_scene<T>(rng, iso, object, second, amplitude);
    for (int packet = 0; packet < 60; ++packet)
      check_packets(rng, s, packet % 4 == 3 ? Intersection::Linear : Intersection::Exact, counts);
  }
  return counts;
}

// With SIMD the test must have exercised every path: cells passed over, roots refined, lanes started the scalar way.
void expect_exercised(const PacketCounts& c, int minimum, bool roots = true) {
  EXPECT_GT(c.hits, minimum);
  EXPECT_GT(c.missed_box, 10);
  (void)roots;
#ifdef VE_PACKET_SIMD
  EXPECT_GT(c.skipped, minimum);
  if (roots)
    EXPECT_GT(c.simd_roots, minimum / 2);
  else
    EXPECT_EQ(c.simd_roots, 0);  // several surfaces: every hit from the scalar visit
#endif
}

TEST(PacketWalk, SignedScanVisitsWhatTheScalarWalkNeeds) { expect_exercised(run_packets<int16_t>(0.0f), 1000); }

TEST(PacketWalk, UnsignedScanVisitsWhatTheScalarWalkNeeds) {
  expect_exercised(run_packets<uint16_t>(1200.0f), 1000);  // the field lifted into uint16's range
}

TEST(PacketWalk, EightBitScansVisitWhatTheScalarWalkNeeds) {
  expect_exercised(run_packets<uint8_t>(128.0f, 0, false, 0.18), 1000);
  expect_exercised(run_packets<int8_t>(0.0f, 0, false, 0.18), 1000);
}

TEST(PacketWalk, ObjectsVisitWhatTheScalarWalkNeeds) {
  for (int object = 1; object <= 3; ++object) {  // masked, lifted, no label volume
    SCOPED_TRACE(object);
    expect_exercised(run_packets<int16_t>(0.0f, object), 500);
  }
}

#ifdef VE_PACKET_SIMD
// The SIMD start cells against local_ray_start's, cell for cell, where the two rules of cell_on_axis differ: eyes on
// lattice points and half-way between them, directions along small integer vectors (so that entry points land on
// cell planes), axis-parallel ones, and faces that are right, wrong or not known.
TEST(PacketWalk, StartCellsAreLocalRayStarts) {
  std::mt19937 rng(17);
  std::uniform_int_distribution<int> small(-2, 2), start(0, 6), extent(1, 10), offset(-4, 14);
  int started_lanes = 0, boundary_cases = 0;
  for (int packet = 0; packet < 20000; ++packet) {
    IBox b;
    for (int a = 0; a < 3; ++a) {
      b.lo[a] = start(rng);
      b.hi[a] = b.lo[a] + extent(rng);
    }
    Ray<float> rays[kPacketLanes];
    PacketLane lanes[kPacketLanes];
    for (int l = 0; l < kPacketLanes; ++l) {
      double e[3], d[3];
      const bool lattice = rng() % 2 == 0;
      double len = 0;
      for (int a = 0; a < 3; ++a) {
        e[a] = offset(rng) + (lattice ? 0.0 : (rng() % 2 ? 0.5 : std::uniform_real_distribution<double>(0, 1)(rng)));
        len += 0;
      }
      const bool aimed = rng() % 4 != 0;  // at a lattice point of the box: an integer direction from a lattice eye
      for (int a = 0; a < 3; ++a) {
        d[a] = aimed
                   ? b.lo[a] + static_cast<int>(rng() % static_cast<unsigned>(b.hi[a] - b.lo[a] + 1)) - std::floor(e[a])
                   : small(rng);
        len += d[a] * d[a];
      }
      if (len == 0) d[0] = len = 1;
      for (double& v : d) v /= std::sqrt(len);
      rays[l] = make_ray<float>(e, d);
      float t;
      int axis;
      int face = box_entry(rays[l], b, t, axis) ? axis : -1, side = face >= 0 && rays[l].d[face] < 0 ? 1 : 0;
      if (rng() % 6 == 0) face = static_cast<int>(rng() % 4) - 1, side = static_cast<int>(rng() % 2);
      lanes[l] = {&rays[l], face, side};
    }
    const int count = 1 + static_cast<int>(rng() % kPacketLanes);
    int32_t cells[3][kPacketLanes];
    const uint32_t started = packet_start_cells(lanes, count, b, cells);
    for (int l = 0; l < kPacketLanes; ++l) {
      int32_t want[3];
      const bool enters = l < count && local_ray_start(rays[l], b, lanes[l].face_axis, lanes[l].face_side, want);
      ASSERT_EQ(enters, ((started >> l) & 1) != 0) << "packet " << packet << " lane " << l;
      if (!enters) continue;
      ++started_lanes;
      for (int a = 0; a < 3; ++a) {
        ASSERT_EQ(cells[a][l], want[a]) << "packet " << packet << " lane " << l << " axis " << a;
        // An entry point exactly on a plane of another axis, where the ray's direction picks the cell.
        if (a != lanes[l].face_axis && lanes[l].face_axis >= 0) {
          const float t = ((lanes[l].face_side ? float(b.hi[lanes[l].face_axis]) : float(b.lo[lanes[l].face_axis])) -
                           rays[l].e[lanes[l].face_axis]) *
                          rays[l].inv[lanes[l].face_axis];
          const float p = rays[l].e[a] + t * rays[l].d[a];
          if (p == std::floor(p) && rays[l].d[a] != 0) ++boundary_cases;
        }
      }
    }
  }
  EXPECT_GT(started_lanes, 20000);
  EXPECT_GT(boundary_cases, 500);
}
#endif

TEST(PacketWalk, SeveralSurfacesVisitWhatTheScalarWalkNeeds) {
  for (int object = 0; object <= 2; ++object) {  // the scan at two thresholds, the scan and a masked or lifted object
    SCOPED_TRACE(object);
    expect_exercised(run_packets<int16_t>(0.0f, object, true), 500, false);
  }
}

TEST(PacketWalk, OtherScansWalkLaneByLane) {
  const PacketCounts c = run_packets<float>(0.0f);
  EXPECT_GT(c.hits, 1000);
  EXPECT_EQ(c.skipped, 0);  // no SIMD test for them: every masked cell is visited and intersected one by one
  EXPECT_EQ(c.simd_roots, 0);
}

}  // namespace
}  // namespace ve
