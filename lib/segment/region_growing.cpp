#include "segment/region_growing.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "core/huge_pages.h"
#include "core/error.h"
#include "core/interrupt.h"
#include "core/parallel.h"
#include "segment/threshold_components.h"
#include "segment/watershed.h"

namespace ve {

namespace {

constexpr uint16_t kContested = 0xFFFF;  // reached by two objects at once: belongs to neither, blocks both
constexpr uint16_t kContest = 0xFFFE;    // claimed in this layer by several objects, or opened by the level: vote
constexpr uint16_t kQueued = 0xFFFC;     // waits in the bucket of a lower level
constexpr uint16_t kNever = 0xFFFB;      // touches an object but lies below the stop level
constexpr uint16_t kClaimedBy = 0x8000;  // | label: claimed in this layer by that object alone
constexpr uint32_t kMaxObjects = 32000;

std::string voxel_text(const Grid& g, int64_t v) {
  const int64_t k = v / (g.size[0] * g.size[1]), rem = v - k * g.size[0] * g.size[1];
  std::ostringstream s;
  s << "(" << rem % g.size[0] << ", " << rem / g.size[0] << ", " << k << ")";
  return s.str();
}

std::vector<double> growth_levels(const GrowOptions& o) {
  std::vector<double> levels{o.start};
  // A step that does not divide the range exactly still ends on the stop level itself.
  for (int64_t n = 1;; ++n) {
    const double l = o.start - static_cast<double>(n) * o.step;
    if (l <= o.stop + 1e-9 * std::max(1.0, std::abs(o.stop))) break;
    levels.push_back(l);
  }
  if (o.stop < o.start) levels.push_back(o.stop);
  return levels;
}

template <class T>
GrowResult grow_impl(const T* p, const Grid& grid, const ThresholdComponents& tc, const GrowOptions& o,
                     const std::string& file) {
  GrowResult r;
  r.levels = growth_levels(o);
  const std::vector<double>& levels = r.levels;
  const std::size_t n = static_cast<std::size_t>(grid.voxel_count());
  const Neighbourhood nb(grid.size, o.connectivity);
  std::vector<uint16_t>& lab = r.labels;
  lab = huge_vector<uint16_t>(n);
  auto value = [&](std::size_t v) { return static_cast<double>(p[v]); };

  // Each voxel below the level at hand that touches an object waits in the bucket of the first level that admits
  // it, so a level starts from exactly the voxels it opens: no object surface is scanned again level after level.
  std::vector<std::vector<uint32_t>> buckets(levels.size());
  // The first level index li with levels[li] <= x (levels.size() if none): arithmetic on the regular levels,
  // then corrected by one either way against the levels themselves.
  auto level_of = [&](double x) -> std::size_t {
    if (!(x >= levels.back())) return levels.size();  // below every level, or NaN
    auto li = static_cast<std::size_t>(
        std::clamp(std::ceil((o.start - x) / o.step), 0.0, static_cast<double>(levels.size() - 1)));
    while (li > 0 && levels[li - 1] <= x) --li;
    while (levels[li] > x) ++li;
    return li;
  };
  std::vector<std::vector<GrowContact>> contacts;  // by provisional id
  auto meet = [&](uint16_t a, uint16_t b, double level) {
    for (uint16_t x : {a, b}) {
      const uint16_t y = x == a ? b : a;
      auto& c = contacts[x];
      if (std::none_of(c.begin(), c.end(), [&](const GrowContact& e) { return e.label == y; }))
        c.push_back({y, level});  // levels fall, so the first contact recorded is at the highest level
    }
  };
  std::vector<uint32_t> claimed;
  // A voxel that has just joined object `a` looks at its neighbours once. Free ones at or above `level` are
  // claimed for the next layer (marked with the claimer, or for a vote when a second object claims them too);
  // free ones below wait in their level's bucket; other objects are recorded as met.
  auto visit = [&](uint32_t v, uint16_t a, double level) {
    nb.for_each(v, [&](int64_t w64) {
      const auto w = static_cast<std::size_t>(w64);
      const uint16_t l = lab[w];
      if (l == 0) {
        const double x = value(w);
        if (x >= level) {
          lab[w] = static_cast<uint16_t>(kClaimedBy | a);
          claimed.push_back(static_cast<uint32_t>(w));
        } else {
          const std::size_t lw = level_of(x);
          if (lw < levels.size()) {
            lab[w] = kQueued;
            buckets[lw].push_back(static_cast<uint32_t>(w));
          } else {
            lab[w] = kNever;
          }
        }
      } else if (l <= kMaxObjects) {
        if (l != a) meet(a, l, level);
      } else if (l > kClaimedBy && l < kNever && l != (kClaimedBy | a)) {
        lab[w] = kContest;  // a second object reached it in the same layer
      }
    });
  };

  // Objects at the start threshold (scan-line labelled, see threshold_components.h): with seeds only those
  // containing a seed, in the order of their first seed, else the n biggest.
  struct Component {
    int64_t size;
    uint32_t index;  // into tc.components
  };
  std::vector<Component> kept;
  std::vector<uint16_t> seed_object(o.seeds.size(), 0);
  std::vector<uint16_t> object_of_component(tc.components.size(), 0);
  if (o.seeds.empty()) {
    r.components_at_start = static_cast<int64_t>(tc.components.size());
    std::vector<Component> sorted(tc.components.size());
    for (std::size_t c = 0; c < sorted.size(); ++c) sorted[c] = {tc.components[c].size, static_cast<uint32_t>(c)};
    // Size, then position: components come in scan order of their first voxel, which only breaks exact ties.
    std::stable_sort(sorted.begin(), sorted.end(), [](const auto& a, const auto& b) { return a.size > b.size; });
    for (const auto& c : sorted) {
      if (kept.size() >= static_cast<std::size_t>(o.objects) || c.size < o.min_voxels) break;
      kept.push_back(c);
    }
    if (kept.empty())
      throw InputError(file, sorted.empty() ? "no voxel lies at or above the start threshold " +
                                                  std::to_string(o.start)
                                            : "no object at the start threshold has --min-voxels " +
                                                  std::to_string(o.min_voxels) + " voxels (the largest has " +
                                                  std::to_string(sorted.front().size) + ")");
    if (kept.size() > kMaxObjects) throw UsageError("too many objects (at most 32000)");
    for (std::size_t i = 0; i < kept.size(); ++i) object_of_component[kept[i].index] = static_cast<uint16_t>(i + 1);
  } else {
    for (std::size_t s = 0; s < o.seeds.size(); ++s) {
      const int64_t v = o.seeds[s];
      if (v < 0 || v >= static_cast<int64_t>(n)) throw InputError(file, "seed " + std::to_string(s) + " lies outside the volume");
      if (!(value(static_cast<std::size_t>(v)) >= o.start)) {  // NaN is never above
        std::ostringstream m;
        m << "seed " << s << " at voxel " << voxel_text(grid, v) << " has the value " << value(static_cast<std::size_t>(v))
          << ", below the start threshold " << o.start;
        throw InputError(file, m.str());
      }
      const auto c = static_cast<std::size_t>(tc.component_of(v));
      if (object_of_component[c] == 0) {  // else a second seed in an object already kept
        if (kept.size() >= kMaxObjects) throw UsageError("too many seeded objects (at most 32000)");
        kept.push_back({tc.components[c].size, static_cast<uint32_t>(c)});
        object_of_component[c] = static_cast<uint16_t>(kept.size());
      }
      seed_object[s] = object_of_component[c];
    }
    r.components_at_start = static_cast<int64_t>(kept.size());
  }

  // Kept objects become 1..m (in order of start size, or of seeds); everything else stays free. Then each object
  // voxel looks at its neighbours once, which queues the voxels below the start threshold in their levels'
  // buckets (a free neighbour at or above it would belong to the same component).
  const std::size_t m = kept.size();
  for (const auto& run : tc.runs)
    if (const uint16_t id = object_of_component[run.component]; id != 0)
      std::fill(lab.begin() + run.begin, lab.begin() + run.end, id);
  for (const auto& run : tc.runs)
    if (const uint16_t id = object_of_component[run.component]; id != 0)
      for (uint32_t v = run.begin; v < run.end; ++v) visit(v, id, o.start);
  if (!claimed.empty()) throw std::logic_error("region growing: a start component is not closed under its neighbours");
  std::vector<int64_t> start_voxels(m);
  for (std::size_t i = 0; i < m; ++i) start_voxels[i] = kept[i].size;
  contacts.assign(m + 1, {});

  // Lowering the threshold: per level, lock-step layers (see the header for the fairness rule).
  std::vector<double> last_growth(m + 1, o.start);
  std::vector<uint16_t> decision;
  std::vector<std::pair<uint16_t, int>> votes;
  std::vector<uint32_t> layer;
  for (std::size_t li = 1; li < levels.size(); ++li) {
    const double level = levels[li];
    claimed.swap(buckets[li]);
    buckets[li].clear();
    buckets[li].shrink_to_fit();
    // The voxels this level opens were queued without knowing by whom: they all go to the vote.
    for (uint32_t w : claimed) lab[w] = kContest;
    while (!claimed.empty()) {
      check_interrupted();
      // Decide the whole layer from the labels of the previous layers only, then write: order-independent.
      decision.resize(claimed.size());
      for (std::size_t c = 0; c < claimed.size(); ++c) {
        const uint16_t mark = lab[claimed[c]];
        if (mark != kContest) {  // claimed by one object alone: no other labelled neighbour can exist
          decision[c] = static_cast<uint16_t>(mark & ~kClaimedBy);
          continue;
        }
        votes.clear();
        nb.for_each(claimed[c], [&](int64_t w) {
          const uint16_t l = lab[static_cast<std::size_t>(w)];
          if (l == 0 || l > kMaxObjects) return;
          auto it = std::find_if(votes.begin(), votes.end(), [&](const auto& e) { return e.first == l; });
          if (it == votes.end())
            votes.emplace_back(l, 1);
          else
            ++it->second;
        });
        int best = 0, ties = 0;
        uint16_t who = 0;  // no object touches it (queued by a component that was not kept): free again
        for (const auto& [l, count] : votes) {
          if (count > best) {
            best = count;
            who = l;
            ties = 1;
          } else if (count == best) {
            ++ties;
          }
        }
        if (ties > 1) {
          for (const auto& [l, count] : votes)
            for (const auto& [l2, count2] : votes)
              if (count == best && count2 == best && l < l2) meet(l, l2, level);
          who = kContested;
        }
        decision[c] = who;
      }
      layer.clear();
      for (std::size_t c = 0; c < claimed.size(); ++c) {
        lab[claimed[c]] = decision[c];
        if (decision[c] == 0 || decision[c] == kContested) continue;
        last_growth[decision[c]] = level;
        layer.push_back(claimed[c]);
      }
      claimed.clear();
      for (uint32_t v : layer) visit(v, lab[v], level);
    }
  }

  // Final labels by final size, largest first (ties by provisional id, i.e. by start size).
  // Counted per block of voxels on o.threads threads, then summed: exact in any order.
  constexpr int64_t kBlock = int64_t{1} << 22;
  const auto nblocks = static_cast<std::size_t>((static_cast<int64_t>(n) + kBlock - 1) / kBlock);
  std::vector<std::vector<int64_t>> block_size(nblocks, std::vector<int64_t>(m + 1, 0));
  std::vector<int64_t> block_contested(nblocks, 0);
  parallel_blocks(static_cast<int64_t>(n), kBlock, o.threads, [&](int64_t b, int64_t e) {
    const auto at = static_cast<std::size_t>(b / kBlock);
    for (int64_t v = b; v < e; ++v) {
      uint16_t& l = lab[static_cast<std::size_t>(v)];
      if (l == kContested) ++block_contested[at];
      if (l > kMaxObjects) l = 0;
      ++block_size[at][l];
    }
  });
  std::vector<int64_t> size(m + 1, 0);
  for (std::size_t b = 0; b < nblocks; ++b) {
    r.contested_voxels += block_contested[b];
    for (std::size_t l = 0; l <= m; ++l) size[l] += block_size[b][l];
  }
  std::vector<uint16_t> order(m);
  for (std::size_t i = 0; i < m; ++i) order[i] = static_cast<uint16_t>(i + 1);
  std::stable_sort(order.begin(), order.end(), [&](uint16_t a, uint16_t b) { return size[a] > size[b]; });
  std::vector<uint16_t> final_id(m + 1, 0);
  for (std::size_t i = 0; i < m; ++i) final_id[order[i]] = static_cast<uint16_t>(i + 1);
  parallel_blocks(static_cast<int64_t>(n), kBlock, o.threads, [&](int64_t b, int64_t e) {
    for (int64_t v = b; v < e; ++v) lab[static_cast<std::size_t>(v)] = final_id[lab[static_cast<std::size_t>(v)]];
  });

  r.objects.resize(m);
  for (std::size_t i = 0; i < m; ++i) {
    GrownObject& ob = r.objects[i];
    const uint16_t prov = order[i];
    ob.label = static_cast<uint32_t>(i + 1);
    ob.start_voxels = start_voxels[prov - 1];
    ob.voxels = size[prov];
    ob.last_growth = last_growth[prov];
    for (const auto& c : contacts[prov]) ob.met.push_back({final_id[c.label], c.threshold});
    ob.stopped_by_contact = !ob.met.empty();
    std::sort(ob.met.begin(), ob.met.end(), [](const auto& x, const auto& y) { return x.label < y.label; });
  }
  for (std::size_t s = 0; s < o.seeds.size(); ++s) r.objects[final_id[seed_object[s]] - 1].seeds.push_back(s);
  return r;
}

}  // namespace

GrowResult grow_regions(const Volume& volume, const GrowOptions& o, const std::string& file) {
  if (!std::isfinite(o.start) || !std::isfinite(o.stop) || !std::isfinite(o.step))
    throw UsageError("thresholds must be finite numbers");
  if (o.start < o.stop)
    throw UsageError("thresholds in the wrong order: --start (" + std::to_string(o.start) +
                     ") must be at or above --stop (" + std::to_string(o.stop) + "); growth lowers the threshold");
  if (!(o.step > 0)) throw UsageError("--step must be positive");
  if ((o.start - o.stop) / o.step > 1e6) throw UsageError("--step too small: more than a million levels");
  if (o.seeds.empty() && o.objects < 1) throw UsageError("--objects must be at least 1");
  if (o.min_voxels < 1) throw UsageError("--min-voxels must be at least 1");
  // Also refuses volumes of 4G voxels or more, which the uint32 voxel indices below could not address.
  const ThresholdComponents tc = threshold_components(volume, o.start, o.connectivity, file);
  return visit_scalars(volume, [&](const auto* p) { return grow_impl(p, volume.grid(), tc, o, file); });
}

}  // namespace ve
