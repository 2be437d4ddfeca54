// Eight local rays through one macro-cell's box at once (section 5's local rays, traced as a SIMD packet).
//
// Each lane finds its start cell as local_ray_start does and runs its own fast voxel traversal (traversal.h) with
// the same arithmetic, so it visits the same cells with bit-identical parameter ranges. In a cell of the surface
// mask, the lane's trilinear interpolant along the ray is built in SIMD and the cell is passed over when its
// Bernstein control points lie on one side of the threshold by more than a rounding margin: there the scalar test
// (intersection.h's no_crossing, or the linear methods' sign test) rejects the cell too. Where the exact method is
// asked for and the crossing is certain and unique (a clear sign change over control points in order), the root is
// refined in SIMD with the scalar refine_root's iteration; the hit is in the same cell and agrees to the method's
// tolerance. Every other masked cell goes to the caller's scalar visit, which intersects it exactly as a single
// local ray would. So the packet decides no hit or miss differently from the scalar caster.
//
// The SIMD walk needs AVX2, an 8- or 16-bit scan and (for objects) 8- or 16-bit labels; otherwise (or with a scan of
// 2^31 voxels or more) each lane is walked on its own with walk_cells_indexed, with the same visits.
#pragma once
#include <cstddef>
#include <cstdint>
#include <limits>
#include <type_traits>

#include "render/traversal.h"

#if defined(__AVX2__) && defined(__FMA__)
#include <immintrin.h>
#define VE_PACKET_SIMD 1
#endif

namespace ve {

constexpr int kPacketLanes = 8;

// One local ray of a packet: its ray and the box face the raster says it enters through (local_ray_start).
struct PacketLane {
  const Ray<float>* ray;
  int face_axis, face_side;
};

template <class T>
constexpr bool packet_simd_scan = std::is_same_v<T, int16_t> || std::is_same_v<T, uint16_t> ||
                                   std::is_same_v<T, int8_t> || std::is_same_v<T, uint8_t>;
template <class L>
constexpr bool packet_simd_labels = std::is_same_v<L, uint8_t> || std::is_same_v<L, uint16_t>;

// The field the packet's SIMD test samples, as field.h's FieldSampler::corners has it: the scan itself (the organ
// field), or a masked or lifted object, scan (+ lift) where the label is the object's and min(scan, floor)
// elsewhere (everywhere without a label volume).
template <class T, class L>
struct PacketField {
  const T* scan = nullptr;
  int64_t sy = 0, sz = 0, voxels = 0;  // strides and size of the scan
  bool object = false;
  const L* labels = nullptr;  // objects only; may be null
  uint32_t label = 0;
  float lift = 0, floor = 0;
};

// One surface of the macro-cell: its cells (bits in the caller's index), its field and its threshold.
template <class T, class L>
struct PacketSurface {
  const uint64_t* mask = nullptr;
  PacketField<T, L> field;
  float iso = 0;
};

#ifdef VE_PACKET_SIMD
namespace packet_detail {
inline __m256 abs(__m256 v) { return _mm256_andnot_ps(_mm256_set1_ps(-0.0f), v); }
inline __m256 fmadd(__m256 a, __m256 b, __m256 c) { return _mm256_fmadd_ps(a, b, c); }
template <class T>
inline void split(__m256i pairs, __m256& lo, __m256& hi) {
  // A 32-bit gather at voxel i holds voxels i (lowest) and i + 1 (next); 8-bit scans also two more voxels above.
  if constexpr (std::is_same_v<T, int16_t>) {
    lo = _mm256_cvtepi32_ps(_mm256_srai_epi32(_mm256_slli_epi32(pairs, 16), 16));
    hi = _mm256_cvtepi32_ps(_mm256_srai_epi32(pairs, 16));
  } else if constexpr (std::is_same_v<T, uint16_t>) {
    lo = _mm256_cvtepi32_ps(_mm256_and_si256(pairs, _mm256_set1_epi32(0xffff)));
    hi = _mm256_cvtepi32_ps(_mm256_srli_epi32(pairs, 16));
  } else if constexpr (std::is_same_v<T, int8_t>) {
    lo = _mm256_cvtepi32_ps(_mm256_srai_epi32(_mm256_slli_epi32(pairs, 24), 24));
    hi = _mm256_cvtepi32_ps(_mm256_srai_epi32(_mm256_slli_epi32(pairs, 16), 24));
  } else {
    lo = _mm256_cvtepi32_ps(_mm256_and_si256(pairs, _mm256_set1_epi32(0xff)));
    hi = _mm256_cvtepi32_ps(_mm256_and_si256(_mm256_srli_epi32(pairs, 8), _mm256_set1_epi32(0xff)));
  }
}

// intersection.h's refine_root on [0, len] for the lanes of `lanes`, whose cubics k0 + k1 s + k2 s^2 + k3 s^3 change
// sign over the interval (g(len) = end) and are monotonic there: regula falsi to start, then Newton's method kept
// inside the shrinking bracket, stopped by the same tests.
inline __m256 refine_roots(__m256 k0, __m256 k1, __m256 k2, __m256 k3, __m256 len, __m256 end, __m256 lanes) {
  const __m256 zero = _mm256_setzero_ps(), half = _mm256_set1_ps(0.5f);
  auto g = [&](__m256 x) { return fmadd(fmadd(fmadd(k3, x, k2), x, k1), x, k0); };
  __m256 lo = zero, hi = len;
  const __m256 tol = _mm256_mul_ps(len, _mm256_set1_ps(2e-6f));
  const __m256 lo_inside = _mm256_cmp_ps(k0, zero, _CMP_GT_OQ);
  const __m256 first = fmadd(len, _mm256_div_ps(k0, _mm256_sub_ps(k0, end)), lo);
  const __m256 inside_bracket =
      _mm256_and_ps(_mm256_cmp_ps(first, lo, _CMP_GT_OQ), _mm256_cmp_ps(first, hi, _CMP_LT_OQ));
  __m256 s = _mm256_blendv_ps(_mm256_mul_ps(half, _mm256_add_ps(lo, hi)), first, inside_bracket);
  __m256 result = s, pending = lanes;
  const __m256 k3x3 = _mm256_mul_ps(_mm256_set1_ps(3.0f), k3), k2x2 = _mm256_add_ps(k2, k2);
  const __m256 k3x6 = _mm256_add_ps(k3x3, k3x3);
  for (int i = 0; i < 40 && _mm256_movemask_ps(pending); ++i) {
    const __m256 gs = g(s);
    const __m256 exact = _mm256_and_ps(pending, _mm256_cmp_ps(gs, zero, _CMP_EQ_OQ));
    result = _mm256_blendv_ps(result, s, exact);
    pending = _mm256_andnot_ps(exact, pending);
    const __m256 hi_side = _mm256_xor_ps(_mm256_cmp_ps(gs, zero, _CMP_GT_OQ), lo_inside);
    lo = _mm256_blendv_ps(s, lo, hi_side);
    hi = _mm256_blendv_ps(hi, s, hi_side);
    const __m256 slope = fmadd(fmadd(k3x3, s, k2x2), s, k1);
    const __m256 flat = _mm256_cmp_ps(slope, zero, _CMP_EQ_OQ);
    const __m256 step = _mm256_andnot_ps(flat, _mm256_div_ps(gs, slope));
    __m256 next = _mm256_sub_ps(s, step);
    const __m256 bisect = _mm256_or_ps(
        flat, _mm256_andnot_ps(_mm256_and_ps(_mm256_cmp_ps(next, lo, _CMP_GT_OQ), _mm256_cmp_ps(next, hi, _CMP_LT_OQ)),
                               _mm256_castsi256_ps(_mm256_set1_epi32(-1))));
    next = _mm256_blendv_ps(next, _mm256_mul_ps(half, _mm256_add_ps(lo, hi)), bisect);
    const __m256 curvature = fmadd(k3x6, s, k2x2);
    const __m256 converged =
        _mm256_andnot_ps(bisect, _mm256_cmp_ps(_mm256_mul_ps(_mm256_mul_ps(abs(curvature), step), step),
                                               _mm256_mul_ps(_mm256_mul_ps(half, tol), abs(slope)), _CMP_LE_OQ));
    const __m256 small = _mm256_or_ps(_mm256_cmp_ps(abs(_mm256_sub_ps(next, s)), tol, _CMP_LE_OQ),
                                      _mm256_cmp_ps(_mm256_sub_ps(hi, lo), tol, _CMP_LE_OQ));
    const __m256 done = _mm256_and_ps(pending, _mm256_or_ps(converged, small));
    result = _mm256_blendv_ps(result, next, done);
    pending = _mm256_andnot_ps(done, pending);
    s = next;
  }
  return _mm256_blendv_ps(result, s, pending);
}
}  // namespace packet_detail

// traversal.h's cell_on_axis, lane by lane.
inline __m256i cells_on_axis(__m256 p, __m256 d) {
  const __m256 limit = _mm256_set1_ps(float(1 << 30)), neg_limit = _mm256_set1_ps(-float(1 << 30));
  p = _mm256_blendv_ps(neg_limit, p, _mm256_cmp_ps(p, neg_limit, _CMP_GE_OQ));  // NaN too
  p = _mm256_blendv_ps(p, limit, _mm256_cmp_ps(p, limit, _CMP_GT_OQ));
  const __m256i i = _mm256_cvttps_epi32(p);
  const __m256 fi = _mm256_cvtepi32_ps(i);
  // Comparison masks are -1 where true.
  const __m256i down = _mm256_sub_epi32(_mm256_sub_epi32(i, _mm256_castps_si256(_mm256_cmp_ps(fi, p, _CMP_LT_OQ))),
                                        _mm256_set1_epi32(1));
  const __m256i up = _mm256_add_epi32(i, _mm256_castps_si256(_mm256_cmp_ps(fi, p, _CMP_GT_OQ)));
  return _mm256_blendv_epi8(up, down, _mm256_castps_si256(_mm256_cmp_ps(d, _mm256_setzero_ps(), _CMP_LT_OQ)));
}

namespace packet_detail {
// The lanes whose cell `index` has its bit set in `mask` (all-ones lanes), among `lanes`.
inline __m256i mask_bits(const uint64_t* mask, __m256i index, __m256i lanes) {
  const int* words = reinterpret_cast<const int*>(mask);  // 32-bit halves, little-endian
  const __m256i word =
      _mm256_mask_i32gather_epi32(_mm256_setzero_si256(), words, _mm256_srli_epi32(index, 5), lanes, 4);
  const __m256i one = _mm256_set1_epi32(1);
  return _mm256_cmpeq_epi32(
      _mm256_and_si256(_mm256_srlv_epi32(word, _mm256_and_si256(index, _mm256_set1_epi32(31))), one), one);
}

// Each lane's cubic along its ray through cell c from t_in (intersection.h's cell_cubic), its Bernstein control
// points on [t_in, t_out] and the rounding margin; one_side: all four beyond the margin on one side of the threshold.
struct CellCubics {
  __m256 k0, k1, k2, k3, len, b1, b2, end, margin, one_side;
};
template <class T, class L>
inline CellCubics cell_cubics(const PacketField<T, L>& field, float iso, const __m256i c[3], const __m256 e[3],
                              const __m256 d[3], __m256 t_in, __m256 t_out, __m256i candidate) {
  static_assert(sizeof(L) == 1 || sizeof(L) == 2, "label volumes are 8 or 16 bits: the gather's scale is sizeof(L)");
  const int* voxel_pairs = reinterpret_cast<const int*>(field.scan);
  const int* label_pairs = reinterpret_cast<const int*>(field.labels);
  const __m256i vsy = _mm256_set1_epi32(static_cast<int32_t>(field.sy)),
                vsz = _mm256_set1_epi32(static_cast<int32_t>(field.sz));
  const __m256i object_label = _mm256_set1_epi32(static_cast<int32_t>(field.label));
  const __m256 lift = _mm256_set1_ps(field.lift), floor = _mm256_set1_ps(field.floor);
  const __m256 viso = _mm256_set1_ps(iso), abs_iso = abs(viso), third = _mm256_set1_ps(1.0f / 3.0f);
  const __m256 zero = _mm256_setzero_ps();
  // The scalar and the SIMD cubic differ by a few roundings of the largest intermediate (below ~50 float epsilons of
  // max |corner| + |iso|, scaled by the distance from the eye through the entry point); rejecting only beyond this
  // margin keeps every cell the scalar test would keep.
  const __m256 margin_scale = _mm256_set1_ps(4e-6f);
  const __m256i v =
      _mm256_add_epi32(c[0], _mm256_add_epi32(_mm256_mullo_epi32(c[1], vsy), _mm256_mullo_epi32(c[2], vsz)));
  const __m256i zero_i = _mm256_setzero_si256();
  __m256 k[8];
  const __m256i rows[4] = {v, _mm256_add_epi32(v, vsy), _mm256_add_epi32(v, vsz),
                           _mm256_add_epi32(v, _mm256_add_epi32(vsz, vsy))};
  for (int r = 0; r < 4; ++r) {
    split<T>(_mm256_mask_i32gather_epi32(zero_i, voxel_pairs, rows[r], candidate, sizeof(T)), k[2 * r],
             k[2 * r + 1]);
    if (!field.object) continue;
    __m256 own_lo = _mm256_setzero_ps(), own_hi = own_lo;  // the object's own voxels
    if (field.labels) {
      // Eight-bit labels: the gather at voxel i holds labels i to i + 3 (walk_packet keeps i + 3 inside).
      const __m256i pairs =
          _mm256_mask_i32gather_epi32(zero_i, label_pairs, rows[r], candidate, sizeof(L));
      const __m256i low = std::is_same_v<L, uint8_t> ? _mm256_set1_epi32(0xff) : _mm256_set1_epi32(0xffff);
      const int shift = std::is_same_v<L, uint8_t> ? 8 : 16;
      own_lo = _mm256_castsi256_ps(_mm256_cmpeq_epi32(_mm256_and_si256(pairs, low), object_label));
      own_hi =
          _mm256_castsi256_ps(_mm256_cmpeq_epi32(_mm256_and_si256(_mm256_srli_epi32(pairs, shift), low), object_label));
    }
    k[2 * r] = _mm256_blendv_ps(_mm256_min_ps(k[2 * r], floor), _mm256_add_ps(k[2 * r], lift), own_lo);
    k[2 * r + 1] = _mm256_blendv_ps(_mm256_min_ps(k[2 * r + 1], floor), _mm256_add_ps(k[2 * r + 1], lift), own_hi);
  }
  // intersection.h's cell_cubic, lane by lane.
  __m256 rel[3], at[3], reach = _mm256_set1_ps(8.0f);
  for (int a = 0; a < 3; ++a) {
    rel[a] = _mm256_sub_ps(e[a], _mm256_cvtepi32_ps(c[a]));
    at[a] = fmadd(t_in, d[a], rel[a]);
    reach = _mm256_add_ps(reach, _mm256_add_ps(abs(rel[a]), abs(rel[a])));
  }
  __m256 l0[4], l1[4], largest = abs_iso;
  for (int edge = 0; edge < 4; ++edge) {
    const __m256 diff = _mm256_sub_ps(k[2 * edge + 1], k[2 * edge]);
    l0[edge] = fmadd(diff, at[0], k[2 * edge]);
    l1[edge] = _mm256_mul_ps(diff, d[0]);
    largest = _mm256_max_ps(largest, _mm256_max_ps(abs(k[2 * edge]), abs(k[2 * edge + 1])));
  }
  __m256 q[2][3];
  for (int f = 0; f < 2; ++f) {
    const __m256 a0 = l0[2 * f], a1 = l1[2 * f];
    const __m256 e0 = _mm256_sub_ps(l0[2 * f + 1], a0), e1 = _mm256_sub_ps(l1[2 * f + 1], a1);
    q[f][0] = fmadd(e0, at[1], a0);
    q[f][1] = fmadd(e1, at[1], fmadd(e0, d[1], a1));
    q[f][2] = _mm256_mul_ps(e1, d[1]);
  }
  const __m256 f0 = _mm256_sub_ps(q[1][0], q[0][0]), f1 = _mm256_sub_ps(q[1][1], q[0][1]),
               f2 = _mm256_sub_ps(q[1][2], q[0][2]);
  const __m256 k0 = _mm256_sub_ps(fmadd(f0, at[2], q[0][0]), viso);
  const __m256 k1 = fmadd(f1, at[2], fmadd(f0, d[2], q[0][1]));
  const __m256 k2 = fmadd(f2, at[2], fmadd(f1, d[2], q[0][2]));
  const __m256 k3 = _mm256_mul_ps(f2, d[2]);
  const __m256 len = _mm256_sub_ps(t_out, t_in), h = _mm256_mul_ps(len, third);
  const __m256 b1 = fmadd(k1, h, k0);
  const __m256 b2 = fmadd(fmadd(k2, len, k1), h, b1);
  const __m256 end = fmadd(fmadd(fmadd(k3, len, k2), len, k1), len, k0);
  const __m256 margin = _mm256_mul_ps(_mm256_mul_ps(margin_scale, _mm256_add_ps(largest, abs_iso)), reach);
  const __m256 neg_margin = _mm256_sub_ps(zero, margin);
  const __m256 above =
      _mm256_and_ps(_mm256_and_ps(_mm256_cmp_ps(k0, margin, _CMP_GT_OQ), _mm256_cmp_ps(b1, margin, _CMP_GT_OQ)),
                    _mm256_and_ps(_mm256_cmp_ps(b2, margin, _CMP_GT_OQ), _mm256_cmp_ps(end, margin, _CMP_GT_OQ)));
  const __m256 below = _mm256_and_ps(
      _mm256_and_ps(_mm256_cmp_ps(k0, neg_margin, _CMP_LT_OQ), _mm256_cmp_ps(b1, neg_margin, _CMP_LT_OQ)),
      _mm256_and_ps(_mm256_cmp_ps(b2, neg_margin, _CMP_LT_OQ), _mm256_cmp_ps(end, neg_margin, _CMP_LT_OQ)));
  CellCubics r{k0, k1, k2, k3, len, b1, b2, end, margin, _mm256_or_ps(above, below)};
  return r;
}
}  // namespace packet_detail

// Rows r[0..7] become columns: afterwards r[j] holds element j of every former row.
inline void transpose8(__m256 r[8]) {
  __m256 t[8], u[8];
  for (int i = 0; i < 8; i += 2) {
    t[i] = _mm256_unpacklo_ps(r[i], r[i + 1]);
    t[i + 1] = _mm256_unpackhi_ps(r[i], r[i + 1]);
  }
  for (int i = 0; i < 8; i += 4) {
    u[i] = _mm256_shuffle_ps(t[i], t[i + 2], _MM_SHUFFLE(1, 0, 1, 0));
    u[i + 1] = _mm256_shuffle_ps(t[i], t[i + 2], _MM_SHUFFLE(3, 2, 3, 2));
    u[i + 2] = _mm256_shuffle_ps(t[i + 1], t[i + 3], _MM_SHUFFLE(1, 0, 1, 0));
    u[i + 3] = _mm256_shuffle_ps(t[i + 1], t[i + 3], _MM_SHUFFLE(3, 2, 3, 2));
  }
  for (int i = 0; i < 4; ++i) {
    r[i] = _mm256_permute2f128_ps(u[i], u[i + 4], 0x20);
    r[i + 4] = _mm256_permute2f128_ps(u[i], u[i + 4], 0x31);
  }
}

// Each lane's ray (e, d, inv) and start cell c, as local_ray_start finds it: through the entry face in SIMD, and the
// scalar way for the lanes where that fails. Returns the lanes whose ray enters box b, as bits.
inline uint32_t packet_start(const PacketLane* lanes, int count, const IBox& b, __m256 e[3], __m256 d[3], __m256 inv[3],
                             __m256i c[3]) {
  using namespace packet_detail;
  alignas(32) int32_t c_in[3][kPacketLanes], face_in[kPacketLanes], side_in[kPacketLanes];
  // Each lane's ray as one 8-float row (e[1] to inv[2]) and e[0] on its own, the rows transposed in registers:
  // writing the rays lane by lane into arrays and loading those as vectors stalls on store forwarding, and gathers
  // are slower still on the machines measured here. Idle lanes take lane 0's ray and stay inactive.
  static_assert(sizeof(Ray<float>) == 9 * sizeof(float) && offsetof(Ray<float>, inv) == 6 * sizeof(float));
  __m256 row[kPacketLanes];
  const Ray<float>* ray[kPacketLanes];
  for (int lane = 0; lane < kPacketLanes; ++lane) {
    const PacketLane& l = lanes[lane < count ? lane : 0];
    ray[lane] = l.ray;
    row[lane] = _mm256_loadu_ps(&l.ray->e[1]);
    face_in[lane] = l.face_axis;
    side_in[lane] = l.face_side;
  }
  transpose8(row);
  e[0] = _mm256_setr_ps(ray[0]->e[0], ray[1]->e[0], ray[2]->e[0], ray[3]->e[0], ray[4]->e[0], ray[5]->e[0],
                        ray[6]->e[0], ray[7]->e[0]);
  e[1] = row[0];
  e[2] = row[1];
  for (int a = 0; a < 3; ++a) {
    d[a] = row[2 + a];
    inv[a] = row[5 + a];
  }
  const __m256 zero = _mm256_setzero_ps();
  __m256i lo[3], last[3];
  for (int a = 0; a < 3; ++a) {
    lo[a] = _mm256_set1_epi32(b.lo[a]);
    last[a] = _mm256_set1_epi32(b.hi[a] - 1);
  }
  const __m256i face = _mm256_load_si256(reinterpret_cast<const __m256i*>(face_in));
  const __m256i upper_side =
      _mm256_cmpgt_epi32(_mm256_load_si256(reinterpret_cast<const __m256i*>(side_in)), _mm256_setzero_si256());
  __m256 on[3];
  __m256 d_face = zero, e_face = zero, inv_face = zero, plane = zero;
  for (int a = 0; a < 3; ++a) {
    on[a] = _mm256_castsi256_ps(_mm256_cmpeq_epi32(face, _mm256_set1_epi32(a)));
    d_face = _mm256_blendv_ps(d_face, d[a], on[a]);
    e_face = _mm256_blendv_ps(e_face, e[a], on[a]);
    inv_face = _mm256_blendv_ps(inv_face, inv[a], on[a]);
    const __m256 face_plane = _mm256_blendv_ps(_mm256_set1_ps(float(b.lo[a])), _mm256_set1_ps(float(b.hi[a])),
                                               _mm256_castsi256_ps(upper_side));
    plane = _mm256_blendv_ps(plane, face_plane, on[a]);
  }
  const __m256 known = _mm256_or_ps(_mm256_or_ps(on[0], on[1]), on[2]);
  const __m256 toward = _mm256_xor_ps(_mm256_cmp_ps(d_face, zero, _CMP_GT_OQ), _mm256_castsi256_ps(upper_side));
  const __m256 t_entry = _mm256_mul_ps(_mm256_sub_ps(plane, e_face), inv_face);
  __m256 ok = _mm256_and_ps(_mm256_and_ps(known, toward), _mm256_and_ps(_mm256_cmp_ps(d_face, zero, _CMP_NEQ_OQ),
                                                                        _mm256_cmp_ps(t_entry, zero, _CMP_GE_OQ)));
  for (int a = 0; a < 3; ++a) {
    const __m256i boundary =
        _mm256_blendv_epi8(last[a], lo[a], _mm256_castps_si256(_mm256_cmp_ps(d[a], zero, _CMP_GT_OQ)));
    c[a] = _mm256_blendv_epi8(cells_on_axis(fmadd(t_entry, d[a], e[a]), d[a]), boundary, _mm256_castps_si256(on[a]));
    ok = _mm256_andnot_ps(
        _mm256_castsi256_ps(_mm256_or_si256(_mm256_cmpgt_epi32(lo[a], c[a]), _mm256_cmpgt_epi32(c[a], last[a]))), ok);
  }
  const uint32_t all = (1u << count) - 1;
  uint32_t started = static_cast<uint32_t>(_mm256_movemask_ps(ok)) & all;
  if (uint32_t rest = all & ~started) {
    for (int a = 0; a < 3; ++a) _mm256_store_si256(reinterpret_cast<__m256i*>(c_in[a]), c[a]);
    for (; rest; rest &= rest - 1) {
      const int lane = __builtin_ctz(rest);
      int32_t cell[3];
      if (!local_ray_start(*lanes[lane].ray, b, -1, 0, cell)) continue;
      for (int a = 0; a < 3; ++a) c_in[a][lane] = cell[a];
      started |= 1u << lane;
    }
    for (int a = 0; a < 3; ++a) c[a] = _mm256_load_si256(reinterpret_cast<const __m256i*>(c_in[a]));
  }
  return started;
}

// packet_start's cells, stored (for the tests).
inline uint32_t packet_start_cells(const PacketLane* lanes, int count, const IBox& b, int32_t cells[3][kPacketLanes]) {
  __m256 e[3], d[3], inv[3];
  __m256i c[3];
  const uint32_t started = packet_start(lanes, count, b, e, d, inv, c);
  for (int a = 0; a < 3; ++a) _mm256_storeu_si256(reinterpret_cast<__m256i*>(cells[a]), c[a]);
  return started;
}

template <class T, class L, class Visit, class Hit>
uint32_t walk_packet_simd(const PacketLane* lanes, int count, const IBox& b, const int32_t origin[3],
                          const int32_t stride[3], const uint64_t* mask, const PacketSurface<T, L>* surfaces,
                          int nsurfaces, bool roots, Visit& visit, Hit& hit) {
  using namespace packet_detail;
  __m256 e[3], d[3], inv[3];
  __m256i c[3], lo[3], last[3];
  const uint32_t started = packet_start(lanes, count, b, e, d, inv, c);
  const __m256 zero = _mm256_setzero_ps();
  for (int a = 0; a < 3; ++a) {
    lo[a] = _mm256_set1_epi32(b.lo[a]);
    last[a] = _mm256_set1_epi32(b.hi[a] - 1);
  }
  if (!started) return 0;
  const __m256 inf = _mm256_set1_ps(std::numeric_limits<float>::infinity());
  const __m256i one = _mm256_set1_epi32(1);
  __m256 t_next[3];
  __m256i step[3], index_step[3], up[3];  // up: 1 where the axis steps upwards
  __m256 t_in = zero;
  __m256i index = _mm256_setzero_si256();
  for (int a = 0; a < 3; ++a) {
    const __m256 pos = _mm256_cmp_ps(d[a], zero, _CMP_GT_OQ), neg = _mm256_cmp_ps(d[a], zero, _CMP_LT_OQ);
    const __m256 moving = _mm256_or_ps(pos, neg);
    step[a] = _mm256_sub_epi32(_mm256_castps_si256(neg), _mm256_castps_si256(pos));
    index_step[a] = _mm256_mullo_epi32(step[a], _mm256_set1_epi32(stride[a]));
    index = _mm256_add_epi32(
        index, _mm256_mullo_epi32(_mm256_sub_epi32(c[a], _mm256_set1_epi32(origin[a])), _mm256_set1_epi32(stride[a])));
    up[a] = _mm256_and_si256(_mm256_castps_si256(pos), one);
    // As walk_cells_indexed: the next plane ahead, and the last one crossed (a running maximum from 0).
    const __m256 ahead = _mm256_mul_ps(_mm256_sub_ps(_mm256_cvtepi32_ps(_mm256_add_epi32(c[a], up[a])), e[a]), inv[a]);
    t_next[a] = _mm256_blendv_ps(inf, ahead, moving);
    const __m256 behind = _mm256_mul_ps(
        _mm256_sub_ps(_mm256_cvtepi32_ps(_mm256_sub_epi32(_mm256_add_epi32(c[a], one), up[a])), e[a]), inv[a]);
    // max_ps returns its second operand unless the first is greater: t_in stays where the scalar `>` keeps it.
    t_in = _mm256_max_ps(_mm256_blendv_ps(t_in, behind, moving), t_in);
  }
  __m256i active = _mm256_cmpgt_epi32(
      _mm256_and_si256(_mm256_set1_epi32(static_cast<int>(started)), _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128)),
      _mm256_setzero_si256());
  while (!_mm256_testz_si256(active, active)) {
    const __m256 lt01 = _mm256_cmp_ps(t_next[0], t_next[1], _CMP_LT_OQ),
                 lt02 = _mm256_cmp_ps(t_next[0], t_next[2], _CMP_LT_OQ),
                 lt12 = _mm256_cmp_ps(t_next[1], t_next[2], _CMP_LT_OQ);
    const __m256 sel0 = _mm256_and_ps(lt01, lt02), sel1 = _mm256_andnot_ps(lt01, lt12);
    const __m256 sel2 = _mm256_andnot_ps(_mm256_or_ps(sel0, sel1), _mm256_castsi256_ps(_mm256_set1_epi32(-1)));
    const __m256 t_out = _mm256_blendv_ps(_mm256_blendv_ps(t_next[2], t_next[1], sel1), t_next[0], sel0);
    __m256i candidate = _mm256_and_si256(mask_bits(mask, index, active), active);
    candidate = _mm256_and_si256(candidate, _mm256_castps_si256(_mm256_cmp_ps(t_out, t_in, _CMP_GT_OQ)));
    if (!_mm256_testz_si256(candidate, candidate)) {
      __m256i maybe = _mm256_setzero_si256();
      CellCubics cubic;
      if (nsurfaces == 1) {
        cubic = cell_cubics(surfaces[0].field, surfaces[0].iso, c, e, d, t_in, t_out, candidate);
        maybe = _mm256_andnot_si256(_mm256_castps_si256(cubic.one_side), candidate);
      } else {
        for (int i = 0; i < nsurfaces; ++i) {
          const __m256i in_surface = _mm256_and_si256(candidate, mask_bits(surfaces[i].mask, index, candidate));
          if (_mm256_testz_si256(in_surface, in_surface)) continue;
          const CellCubics ci = cell_cubics(surfaces[i].field, surfaces[i].iso, c, e, d, t_in, t_out, in_surface);
          maybe = _mm256_or_si256(maybe, _mm256_andnot_si256(_mm256_castps_si256(ci.one_side), in_surface));
        }
      }

      // The commonest surface cell with a hit: a clear sign change over a cubic whose control points are in order,
      // so one crossing, which intersection.h's exact method would refine at once; refined here for all such lanes.
      __m256i refined = _mm256_setzero_si256();
      if (roots && nsurfaces == 1 && !_mm256_testz_si256(maybe, maybe)) {
        const __m256 k0 = cubic.k0, b1 = cubic.b1, b2 = cubic.b2, end = cubic.end, margin = cubic.margin;
        const __m256 neg_margin = _mm256_sub_ps(zero, margin);
        const __m256 enters =
            _mm256_and_ps(_mm256_cmp_ps(k0, margin, _CMP_GT_OQ), _mm256_cmp_ps(end, neg_margin, _CMP_LT_OQ));
        const __m256 leaves =
            _mm256_and_ps(_mm256_cmp_ps(k0, neg_margin, _CMP_LT_OQ), _mm256_cmp_ps(end, margin, _CMP_GT_OQ));
        const __m256 rising =
            _mm256_and_ps(_mm256_and_ps(_mm256_cmp_ps(k0, b1, _CMP_LE_OQ), _mm256_cmp_ps(b1, b2, _CMP_LE_OQ)),
                          _mm256_cmp_ps(b2, end, _CMP_LE_OQ));
        const __m256 falling =
            _mm256_and_ps(_mm256_and_ps(_mm256_cmp_ps(k0, b1, _CMP_GE_OQ), _mm256_cmp_ps(b1, b2, _CMP_GE_OQ)),
                          _mm256_cmp_ps(b2, end, _CMP_GE_OQ));
        refined = _mm256_and_si256(
            maybe, _mm256_castps_si256(_mm256_or_ps(_mm256_and_ps(enters, falling), _mm256_and_ps(leaves, rising))));
        maybe = _mm256_andnot_si256(refined, maybe);
      }
      const int refined_lanes = _mm256_movemask_ps(_mm256_castsi256_ps(refined));
      int lanes_left = _mm256_movemask_ps(_mm256_castsi256_ps(maybe));
      if (refined_lanes | lanes_left) {
        alignas(32) int32_t cx[3][kPacketLanes], ix[kPacketLanes];
        alignas(32) float tin_x[kPacketLanes], tout_x[kPacketLanes], t_hit[kPacketLanes];
        for (int a = 0; a < 3; ++a) _mm256_store_si256(reinterpret_cast<__m256i*>(cx[a]), c[a]);
        _mm256_store_si256(reinterpret_cast<__m256i*>(ix), index);
        _mm256_store_ps(tin_x, t_in);
        _mm256_store_ps(tout_x, t_out);
        int ended = refined_lanes;
        if (refined_lanes) {
          _mm256_store_ps(t_hit, _mm256_add_ps(t_in, refine_roots(cubic.k0, cubic.k1, cubic.k2, cubic.k3, cubic.len,
                                                                  cubic.end, _mm256_castsi256_ps(refined))));
          for (int r = refined_lanes; r; r &= r - 1) {
            const int lane = __builtin_ctz(static_cast<unsigned>(r));
            const int32_t cell[3] = {cx[0][lane], cx[1][lane], cx[2][lane]};
            hit(lane, cell, t_hit[lane]);
          }
        }
        for (; lanes_left; lanes_left &= lanes_left - 1) {
          const int lane = __builtin_ctz(static_cast<unsigned>(lanes_left));
          const int32_t cell[3] = {cx[0][lane], cx[1][lane], cx[2][lane]};
          if (!visit(lane, cell, ix[lane], tin_x[lane], tout_x[lane])) ended |= 1 << lane;
        }
        if (ended) {
          const __m256i bits =
              _mm256_and_si256(_mm256_set1_epi32(ended), _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128));
          active = _mm256_andnot_si256(_mm256_cmpgt_epi32(bits, _mm256_setzero_si256()), active);
        }
      }
    }
    // The step, as walk_cells_indexed takes it: out of the walk after an infinite exit or beyond the box.
    active = _mm256_and_si256(active, _mm256_castps_si256(_mm256_cmp_ps(t_out, inf, _CMP_LT_OQ)));
    const __m256i s0 = _mm256_castps_si256(sel0), s1 = _mm256_castps_si256(sel1), s2 = _mm256_castps_si256(sel2);
    c[0] = _mm256_add_epi32(c[0], _mm256_and_si256(s0, step[0]));
    c[1] = _mm256_add_epi32(c[1], _mm256_and_si256(s1, step[1]));
    c[2] = _mm256_add_epi32(c[2], _mm256_and_si256(s2, step[2]));
    index = _mm256_add_epi32(index, _mm256_or_si256(_mm256_and_si256(s0, index_step[0]),
                                                    _mm256_or_si256(_mm256_and_si256(s1, index_step[1]),
                                                                    _mm256_and_si256(s2, index_step[2]))));
    __m256i outside = _mm256_setzero_si256();
    for (int a = 0; a < 3; ++a)
      outside =
          _mm256_or_si256(outside, _mm256_or_si256(_mm256_cmpgt_epi32(lo[a], c[a]), _mm256_cmpgt_epi32(c[a], last[a])));
    active = _mm256_andnot_si256(outside, active);
    t_in = _mm256_max_ps(t_out, t_in);
    // The stepped axis's next plane, from its own cell, sign and ray.
    const __m256i c_sel = _mm256_blendv_epi8(_mm256_blendv_epi8(c[2], c[1], s1), c[0], s0);
    const __m256i up_sel = _mm256_blendv_epi8(_mm256_blendv_epi8(up[2], up[1], s1), up[0], s0);
    const __m256 e_sel = _mm256_blendv_ps(_mm256_blendv_ps(e[2], e[1], sel1), e[0], sel0);
    const __m256 inv_sel = _mm256_blendv_ps(_mm256_blendv_ps(inv[2], inv[1], sel1), inv[0], sel0);
    const __m256 ahead =
        _mm256_mul_ps(_mm256_sub_ps(_mm256_cvtepi32_ps(_mm256_add_epi32(c_sel, up_sel)), e_sel), inv_sel);
    t_next[0] = _mm256_blendv_ps(t_next[0], ahead, sel0);
    t_next[1] = _mm256_blendv_ps(t_next[1], ahead, sel1);
    t_next[2] = _mm256_blendv_ps(t_next[2], ahead, sel2);
  }
  return started;
}
#endif

// The walks of lanes[0, count) into box b, each from its start cell (local_ray_start), with the cells' indices in
// the caller's masks (index of cell c: sum over the axes of (c - origin) * stride), and the lanes that entered the
// box as bits. `mask` is the union of the surfaces' masks. visit(lane, cell, index, t_in, t_out) is called, in each
// lane's own order, for every cell of `mask` where the trilinear interpolant of a surface whose mask holds the cell
// may cross that surface's threshold; it returns false to end that lane's walk. With one surface and `roots` (for
// the exact intersection), a cell whose crossing is certain and unique is refined in SIMD instead and reported as
// hit(lane, cell, t), which ends the lane. The scalar path visits every cell of `mask`.
template <class T, class L, class Visit, class Hit>
uint32_t walk_packet(const PacketLane* lanes, int count, const IBox& b, const int32_t origin[3],
                     const int32_t stride[3], const uint64_t* mask, const PacketSurface<T, L>* surfaces,
                     int nsurfaces, bool roots, Visit&& visit, Hit&& hit) {
#ifdef VE_PACKET_SIMD
  if constexpr (packet_simd_scan<T> && packet_simd_labels<L>) {
    // 32-bit voxel offsets, and the gathers of eight-bit scans and labels (which read two voxels past the pair) in
    // bounds.
    bool fits = true;
    for (int i = 0; i < nsurfaces; ++i) {
      const PacketField<T, L>& f = surfaces[i].field;
      const int64_t last = b.hi[0] + b.hi[1] * f.sy + b.hi[2] * f.sz;
      const bool narrow = sizeof(T) == 1 || (f.labels && sizeof(L) == 1);
      fits = fits && f.voxels < (int64_t{1} << 31) && (!narrow || last + 2 < f.voxels);
    }
    if (fits) return walk_packet_simd(lanes, count, b, origin, stride, mask, surfaces, nsurfaces, roots, visit, hit);
  }
#endif
  (void)surfaces, (void)nsurfaces, (void)roots, (void)hit;
  uint32_t started = 0;
  for (int lane = 0; lane < count; ++lane) {
    int32_t c[3];
    if (!local_ray_start(*lanes[lane].ray, b, lanes[lane].face_axis, lanes[lane].face_side, c)) continue;
    started |= 1u << lane;
    const int32_t index0 =
        (c[0] - origin[0]) * stride[0] + (c[1] - origin[1]) * stride[1] + (c[2] - origin[2]) * stride[2];
    walk_cells_indexed(*lanes[lane].ray, b, c, stride, index0,
                       [&](const int32_t* cell, int32_t index, float t_in, float t_out) {
                         if (!((mask[index >> 6] >> (index & 63)) & 1)) return true;
                         return visit(lane, cell, index, t_in, t_out);
                       });
  }
  return started;
}

}  // namespace ve
