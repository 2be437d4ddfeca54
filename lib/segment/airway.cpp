#include "segment/airway.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numeric>
#include <thread>

#include "core/huge_pages.h"
#include "core/error.h"
#include "core/interrupt.h"
#include "core/parallel.h"
#include "segment/gradient.h"

#include "segment/airway_anatomy.h"
#include "segment/airway_extension.h"
#include "segment/airway_waves.h"
#include "segment/trachea_finder.h"
#include "segment/window_inversion.h"

namespace ve {

namespace {

using namespace airway_internal;

// The landmarks from a grown tree whose seed is the trachea's top (wave 0): the first split of significant pieces
// is the carina, its two largest children the main bronchi (left: the one further to the patient's left, +x in LPS).
template <class InLumen>
AirwayTree landmarks(const Grid& g, const Growth& gr, InLumen&& lumen_of) {
  AirwayTree t;
  const Branch& root = gr.branches[0];
  // A front's centroid is sub-voxel, so that a landmark does not move with the grid by up to a voxel; its
  // representative voxel stands in where the centroid falls outside the lumen (a curved front).
  auto front_point = [&](const Branch& br, std::size_t wave) {
    const Vec3& c = br.centroids[wave];
    const int64_t ci = g.linear_index(std::llround(c[0]), std::llround(c[1]), std::llround(c[2]));
    return lumen_of(ci) ? g.index_to_world(c) : g.linear_to_world(br.representatives[wave]);
  };
  t.trachea_top = root.representatives.empty() ? g.linear_to_world(gr.voxels.front()) : front_point(root, 0);
  // Follow the trachea down through minor side pieces to its first real split.
  int b = 0;
  while (true) {
    const Branch& br = gr.branches[static_cast<std::size_t>(b)];
    std::vector<int> kids;
    for (int c : br.children)
      if (gr.branches[static_cast<std::size_t>(c)].sizes.size() >= 3) kids.push_back(c);
    if (br.split && kids.size() >= 2 && !br.representatives.empty()) {
      std::sort(kids.begin(), kids.end(), [&](int a, int c) {
        const auto& A = gr.branches[static_cast<std::size_t>(a)].sizes;
        const auto& C = gr.branches[static_cast<std::size_t>(c)].sizes;
        return std::accumulate(A.begin(), A.end(), int64_t{0}) > std::accumulate(C.begin(), C.end(), int64_t{0});
      });
      const Vec3 split = front_point(br, br.representatives.size() - 1);
      Vec3 p[2];
      for (int k = 0; k < 2; ++k) {
        // A point well inside the bronchus: its front 20 mm from the split, or half way along it where it parts
        // again sooner. In millimetres, not waves, so that the point does not move with the grid's orientation.
        const Branch& child = gr.branches[static_cast<std::size_t>(kids[static_cast<std::size_t>(k)])];
        std::vector<double> along;
        for (int64_t v : child.representatives) {
          const Vec3 w = g.linear_to_world(v);
          along.push_back(std::hypot(w[0] - split[0], w[1] - split[1], w[2] - split[2]));
        }
        const double reach = std::min(20.0, 0.5 * *std::max_element(along.begin(), along.end()));
        std::size_t at = 0;
        while (at + 1 < along.size() && along[at] < reach) ++at;
        p[k] = front_point(child, at);
      }
      // The main bronchi part left and right (world x in LPS) more than front and back, by a centimetre at least,
      // and both run down from the split (world z is superior); any other split (a front broken by a leak stopped
      // on one side, a stub of air through a hole in the wall, a pocket's front parting round its floor) is passed
      // through.
      const double dx = std::abs(p[0][0] - p[1][0]), dy = std::abs(p[0][1] - p[1][1]);
      const bool down = split[2] - p[0][2] >= kMinBronchusDropMm && split[2] - p[1][2] >= kMinBronchusDropMm;
      if (dx >= 10.0 && dx > dy && down) {
        t.carina = split;
        const bool first_left = p[0][0] > p[1][0];
        t.left_main_bronchus = first_left ? p[0] : p[1];
        t.right_main_bronchus = first_left ? p[1] : p[0];
        break;
      }
    }
    if (br.children.empty()) break;
    // No split yet: the largest child carries the trachea on.
    int next = br.children.front();
    for (int c : br.children)
      if (gr.branches[static_cast<std::size_t>(c)].sizes.size() > gr.branches[static_cast<std::size_t>(next)].sizes.size()) next = c;
    b = next;
  }
  for (const Branch& br : gr.branches)
    if (br.children.empty() && !br.leaked && !br.representatives.empty() && br.sizes.size() >= 3)
      t.branch_ends.push_back(g.linear_to_world(br.representatives.back()));
  return t;
}

// Small holes in the lumen's axial cross-sections (noise above the threshold inside the air) are closed.
void close_holes(std::vector<uint8_t>& lumen, const Grid& g, const AxialFrame& f, double max_hole_mm2) {
  const int64_t nu = g.size[static_cast<std::size_t>(f.u)], nv = g.size[static_cast<std::size_t>(f.v)];
  const double pixel = g.spacing[static_cast<std::size_t>(f.u)] * g.spacing[static_cast<std::size_t>(f.v)];
  std::vector<uint8_t> outside;
  std::vector<int32_t> labels;
  DisjointSets sets;
  for (int64_t k = 0; k < f.slices; ++k) {
    int64_t u0 = nu, u1 = -1, v0 = nv, v1 = -1;
    for (int64_t v = 0; v < nv; ++v)
      for (int64_t u = 0; u < nu; ++u)
        if (lumen[static_cast<std::size_t>(linear(g, f, u, v, k))]) u0 = std::min(u0, u), u1 = std::max(u1, u), v0 = std::min(v0, v), v1 = std::max(v1, v);
    if (u1 < u0) continue;
    // The lumen's bounding box and a ring around it: holes are the non-lumen pieces that do not reach the ring.
    u0 = std::max<int64_t>(0, u0 - 1), v0 = std::max<int64_t>(0, v0 - 1);
    u1 = std::min(nu - 1, u1 + 1), v1 = std::min(nv - 1, v1 + 1);
    const int64_t bu = u1 - u0 + 1, bv = v1 - v0 + 1;
    outside.assign(static_cast<std::size_t>(bu * bv), 0);
    for (int64_t v = 0; v < bv; ++v)
      for (int64_t u = 0; u < bu; ++u)
        outside[static_cast<std::size_t>(v * bu + u)] = !lumen[static_cast<std::size_t>(linear(g, f, u0 + u, v0 + v, k))];
    const auto comps = label_slice(outside, bu, bv, labels, sets);
    for (const SliceComponent& c : comps) {
      if (c.touches_border || static_cast<double>(c.pixels) * pixel > max_hole_mm2) continue;
      for (int64_t v = c.v0; v <= c.v1; ++v)
        for (int64_t u = c.u0; u <= c.u1; ++u)
          if (labels[static_cast<std::size_t>(v * bu + u)] == c.root) lumen[static_cast<std::size_t>(linear(g, f, u0 + u, v0 + v, k))] = 1;
    }
  }
}

}  // namespace

double stored_hounsfield_offset(const Volume& ct, double lo, double hi) {
  if (lo < -200 || hi < 1500) return 0;
  int64_t tissue = 0, air = 0;
  visit_scalars(ct, [&](const auto* data) {
    for (int64_t i = 0, n = ct.grid().voxel_count(); i < n; ++i) {
      const double v = static_cast<double>(data[i]);
      tissue += v >= 900 && v <= 1200;
      air += v < 300;
    }
  });
  const double n = static_cast<double>(ct.grid().voxel_count());
  return static_cast<double>(tissue) >= 0.2 * n && static_cast<double>(air) >= 0.05 * n ? 1024.0 : 0.0;
}

double stored_hounsfield_offset(const Volume& ct) {
  const auto [lo, hi] = ct.value_range();
  return stored_hounsfield_offset(ct, lo, hi);
}

namespace {

// The seed given as a voxel index: its air region in the axial slice, or the voxel alone where that region is the
// lung or the outside.
std::vector<int64_t> seed_at_index(const Volume& ct, const AxialFrame& f, const TracheaFinder& finder,
                                   const AirTest& detect, const Vec3& p, const std::string& file) {
  const Grid& g = ct.grid();
  if (!g.contains_index(p)) throw InputError(file, "the seed lies outside the scan (" + g.describe() + ")");
  const int64_t i = std::llround(p[0]), j = std::llround(p[1]), k = std::llround(p[2]);
  if (!detect(ct.value(i, j, k)))
    throw InputError(file, "the seed " + std::to_string(i) + "," + std::to_string(j) + "," + std::to_string(k) +
                               " is not in air (value " + std::to_string(ct.value(i, j, k)) + ")");
  std::vector<uint8_t> inside;
  std::vector<int32_t> labels;
  DisjointSets sets;
  const int64_t ijk[3] = {i, j, k};
  const int64_t s = f.superior_at_high ? f.slices - 1 - ijk[f.axial] : ijk[f.axial];
  finder.air_slice(s, inside);
  const auto comps = label_slice(inside, finder.nu(), finder.nv(), labels, sets);
  const int32_t root = labels[static_cast<std::size_t>(ijk[f.v] * finder.nu() + ijk[f.u])];
  for (const SliceComponent& c : comps)
    if (c.root == root && (c.touches_border || static_cast<double>(c.pixels) * finder.spacing_u() * finder.spacing_v() > 1500))
      return {g.linear_index(i, j, k)};  // the lung or the outside: start from the seed voxel alone
  std::vector<int64_t> seed;
  for (int64_t v = 0; v < finder.nv(); ++v)
    for (int64_t u = 0; u < finder.nu(); ++u)
      if (labels[static_cast<std::size_t>(v * finder.nu() + u)] == root) seed.push_back(linear(g, f, u, v, slice_from_top(f, s)));
  return seed;
}

// The trachea found with no seed: of the trachea-like runs (trachea_finder.h), the first that is a tube through
// the top of the chest between the lungs (airway_anatomy.h); its cross-section a quarter of the way down, clear of
// the larynx above and of the carina below, is the seed.
struct FoundTrachea {
  std::vector<int64_t> seed;
  RunAnatomy anatomy;
};

FoundTrachea find_trachea(const Grid& g, const AxialFrame& f, const TracheaFinder& finder, const AirTest& lung_air,
                          bool windowed, const std::string& file) {
  std::vector<Candidate> cands = finder.all_candidates();
  const double axial_mm = g.spacing[static_cast<std::size_t>(f.axial)];
  const std::vector<Chain> chains = trachea_like_chains(cands, finder.spacing_u(), finder.spacing_v(), axial_mm);
  if (chains.empty())
    throw InputError("", "no trachea found in " + file +
                             ": no run of axial slices holds a round air region 8 to 32 mm across near the "
                             "left-right middle and in front of the spine over 15 mm or more");
  // Of the runs refused, the message names the one that came nearest to a trachea (between the lungs first).
  std::string why;
  int why_rank = -1;
  for (const Chain& chain : chains) {
    const RunAnatomy a = run_anatomy(finder, cands, chain, lung_air, axial_mm, windowed);
    if (!a.is_chest_tube()) {
      const int rank = a.between_lungs() ? 1 : 0;
      if (rank > why_rank) {
        why_rank = rank;
        const Candidate& top = cands[static_cast<std::size_t>(chain.members.front())];
        why = "the run of air most like a trachea (" + std::to_string(std::lround(chain.length_mm)) +
                    " mm, from axial slice " + std::to_string(slice_from_top(f, top.slice)) + ") is no trachea: " +
                    not_a_chest_tube(a);
      }
      continue;
    }
    FoundTrachea out;
    out.anatomy = a;
    const Candidate& c = cands[static_cast<std::size_t>(chain.members[chain.members.size() / 4])];
    std::vector<uint8_t> inside;
    std::vector<int32_t> labels;
    DisjointSets sets;
    finder.air_slice(c.slice, inside);
    label_slice(inside, finder.nu(), finder.nv(), labels, sets);
    for (int64_t v = 0; v < finder.nv(); ++v)
      for (int64_t u = 0; u < finder.nu(); ++u)
        if (labels[static_cast<std::size_t>(v * finder.nu() + u)] == c.root) out.seed.push_back(linear(g, f, u, v, slice_from_top(f, c.slice)));
    return out;
  }
  throw InputError("", "no trachea found in " + file + ": " + why);
}

// A tree grown from a run found with no seed must branch into the lungs: two main bronchi leaving the carina left
// and right. Or the scan is cut above the carina: the run reaches the scan's last slices, or (display-windowed) it
// runs into air-dark fat. Otherwise the tube ends blind, as a gas pocket does.
void check_the_tree_branches(AirwaySegmentation& out, const RunAnatomy& a, const std::string& file) {
  if (bronchi_leave_the_carina(out.tree)) return;
  const bool cut_above = a.reaches_bottom || a.ends_open;
  if (!cut_above)
    throw InputError("", "no trachea found in " + file +
                             ": the air tube between the lungs ends blind inside the scan: it neither splits into "
                             "two main bronchi parting left and right nor reaches the scan's last slices");
  out.tree.carina.reset(), out.tree.left_main_bronchus.reset(), out.tree.right_main_bronchus.reset();
}

}  // namespace

AirwaySegmentation segment_airway(const Volume& ct, const AirwayOptions& options, const std::string& file) {
  const Grid& g = ct.grid();
  if (g.voxel_count() <= 0) throw InputError(file, "the scan is empty");
  const AxialFrame f = axial_frame(g);
  const auto [lo, hi] = ct.value_range();
  AirwaySegmentation out;
  // A scan whose values reach down to air in Hounsfield units, or the same stored without its rescale (1024 up);
  // otherwise display-windowed, air at its lowest value.
  out.hounsfield_offset = lo <= -500 ? 0.0 : stored_hounsfield_offset(ct, lo, hi);
  out.hounsfield = lo <= -500 || out.hounsfield_offset != 0;
  if (!out.hounsfield)
    if (std::optional<WindowInversion> w = window_as_hounsfield(ct, lo, hi)) {
      AirwaySegmentation r = segment_airway(w->hounsfield, options, file);
      r.window_air_value = w->air_value;
      r.window_tissue_value = w->tissue_value;
      char line[256];
      std::snprintf(line, sizeof line,
                    "display-windowed, its air above the window's floor (a lung window): read as Hounsfield units "
                    "through its air at %.1f (-1000 HU) and its body tissue at %.1f (0 HU); thresholds are in those units",
                    w->air_value, w->tissue_value);
      r.warnings.insert(r.warnings.begin(), line);
      return r;
    }
  const double hu = out.hounsfield_offset;
  const AirTest detect{out.hounsfield ? -900.0 + hu : lo + 0.01 * (hi - lo), out.hounsfield};
  const AirTest lung_air{out.hounsfield ? kLungHounsfield + hu : detect.threshold, out.hounsfield};
  TracheaFinder finder(ct, f, detect, options.threads);

  // The seed: the trachea's cross-section in one axial slice.
  std::optional<RunAnatomy> anatomy;
  std::vector<int64_t> seed;
  if (options.seed_index) {
    seed = seed_at_index(ct, f, finder, detect, *options.seed_index, file);
  } else {
    FoundTrachea found = find_trachea(g, f, finder, lung_air, !out.hounsfield, file);
    seed = std::move(found.seed);
    anatomy = found.anatomy;
  }

  // The threshold sweep: raised step by step; the last threshold before the volume jumps (or before the first
  // leak, when the first step did not leak) is kept.
  std::vector<double> thresholds;
  if (out.hounsfield) {
    for (double t = -950; t <= -700 + 1e-9; t += 25) thresholds.push_back(t + hu);
  } else {
    for (double frac : {0.0, 0.01, 0.02, 0.03, 0.05, 0.08}) thresholds.push_back(lo + frac * (hi - lo));
  }
  // Noise in Hounsfield scans (the trachea's air at -960 +- 40 HU in a contrast CT) cuts fronts into pieces and
  // lets the lung's -850 reach the threshold voxel by voxel: the tree grows on the scan smoothed with a Gaussian
  // of 1 mm. A windowed scan's air is clamped to one value and needs none.
  std::vector<float> field;
  if (out.hounsfield) {
    field = huge_vector<float>(static_cast<std::size_t>(g.voxel_count()));
    visit_scalars(ct, [&](const auto* data) {
      parallel_blocks(static_cast<int64_t>(field.size()), int64_t{1} << 20, options.threads, [&](int64_t b, int64_t e) {
        for (int64_t i = b; i < e; ++i) field[static_cast<std::size_t>(i)] = static_cast<float>(data[i]);
      });
    });
    gaussian_smooth(field, g.size, g.spacing, 1.0, options.threads);
  }
  std::vector<int32_t> order_of = huge_vector<int32_t>(static_cast<std::size_t>(g.voxel_count()), -1);
  std::optional<Growth> chosen;
  double chosen_threshold = thresholds.front();
  auto sweep = [&](const auto* data) {
    for (double t : thresholds) {
      const AirTest air{t, out.hounsfield};
      Growth gr = grow_tree(g, seed, [&](int64_t v) { return air(static_cast<double>(data[v])); }, options, true,
                            order_of);
      out.sweep.push_back({t, gr.kept, gr.leaks});
      const bool explosion = gr.exploded || (chosen && static_cast<double>(gr.kept) >
                                                           options.explosion_factor * static_cast<double>(chosen->kept));
      if (explosion || (chosen && gr.leaks > chosen->leaks)) {
        out.leak_stopped = true;
        break;
      }
      chosen = std::move(gr);
      chosen_threshold = t;
    }
  };
  if (out.hounsfield)
    sweep(field.data());
  else
    visit_scalars(ct, sweep);
  if (!chosen || chosen->kept == 0)
    throw InputError("", "no trachea found in " + file + ": the air at the trachea's place does not grow into a tube");
  std::vector<float>().swap(field);
  out.threshold = chosen_threshold;
  out.leak_stopped = out.leak_stopped || chosen->leaks > 0;
  out.lumen = huge_vector<uint8_t>(static_cast<std::size_t>(g.voxel_count()));
  for (std::size_t i = 0; i < chosen->voxels.size(); ++i)
    if (chosen->branch[i] >= 0) out.lumen[static_cast<std::size_t>(chosen->voxels[i])] = 1;
  if (options.extend_ends && out.hounsfield) {
    std::vector<double> local;
    for (double t = kExtensionFirstHounsfield; t <= kExtensionLastHounsfield + 1e-9; t += kExtensionStepHounsfield)
      local.push_back(t + hu);
    const ExtensionResult ext = extend_branch_ends(ct, *chosen, local, out.hounsfield, options, out.lumen, order_of);
    out.extension_voxels = ext.added_voxels;
    out.ends_tried = ext.ends_tried;
    out.ends_extended = ext.ends_extended;
  }
  close_holes(out.lumen, g, f, 20.0);
  out.voxels = std::count(out.lumen.begin(), out.lumen.end(), uint8_t{1});
  out.volume_ml = static_cast<double>(out.voxels) * g.spacing[0] * g.spacing[1] * g.spacing[2] / 1000.0;
  // The sweep's scratch (4 bytes a voxel, all -1 again) serves the landmarks' and the branches' growths too.
  out.tree = airway_tree(out.lumen, g, file, &order_of);
  if (options.branches) out.branches = airway_branches(out.lumen, g, file, &order_of);
  if (anatomy) check_the_tree_branches(out, *anatomy, file);
  if (!out.tree.carina)
    out.warnings.push_back("no carina: the trachea does not split within the scan (cut above the carina?); the "
                           "trachea alone is segmented");
  return out;
}

std::vector<int64_t> airway_internal::lumen_top_seed(const std::vector<uint8_t>& lumen, const Grid& g) {
  const AxialFrame f = axial_frame(g);
  const int64_t nu = g.size[static_cast<std::size_t>(f.u)], nv = g.size[static_cast<std::size_t>(f.v)];
  std::vector<uint8_t> inside(static_cast<std::size_t>(nu * nv));
  std::vector<int32_t> labels;
  DisjointSets sets;
  for (int64_t s = 0; s < f.slices; ++s) {
    const int64_t k = slice_from_top(f, s);
    bool any = false;
    for (int64_t v = 0; v < nv; ++v)
      for (int64_t u = 0; u < nu; ++u) {
        const uint8_t in = lumen[static_cast<std::size_t>(linear(g, f, u, v, k))] != 0;
        inside[static_cast<std::size_t>(v * nu + u)] = in;
        any = any || in;
      }
    if (!any) continue;
    const auto comps = label_slice(inside, nu, nv, labels, sets);
    const SliceComponent* big = &comps.front();
    for (const SliceComponent& c : comps)
      if (c.pixels > big->pixels) big = &c;
    std::vector<int64_t> seed;
    for (int64_t v = 0; v < nv; ++v)
      for (int64_t u = 0; u < nu; ++u)
        if (labels[static_cast<std::size_t>(v * nu + u)] == big->root) seed.push_back(linear(g, f, u, v, k));
    return seed;
  }
  return {};
}

AirwayTree airway_tree(const std::vector<uint8_t>& lumen, const Grid& g, const std::string& file,
                       std::vector<int32_t>* order_scratch) {
  // The topmost axial slice holding lumen; its largest piece is the trachea's top.
  const std::vector<int64_t> seed = lumen_top_seed(lumen, g);
  if (seed.empty()) throw InputError(file, "the airway mask is empty");
  std::vector<int32_t> own;
  if (!order_scratch) own = huge_vector<int32_t>(static_cast<std::size_t>(g.voxel_count()), -1);
  const Growth gr = grow_tree(g, seed, [&](int64_t v) { return lumen[static_cast<std::size_t>(v)] != 0; }, AirwayOptions{},
                              false, order_scratch ? *order_scratch : own);
  return landmarks(g, gr, [&](int64_t v) { return lumen[static_cast<std::size_t>(v)] != 0; });
}

}  // namespace ve
