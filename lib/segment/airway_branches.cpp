#include "segment/airway_branches.h"

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>

#include "core/error.h"
#include "core/huge_pages.h"
#include "core/vec3_ops.h"
#include "segment/airway_waves.h"

namespace ve {

namespace {

using namespace airway_internal;
using vec3::norm;
using vec3::sub;

// A branch of the growth while stubs are given back and single children joined to their parents.
struct Node {
  int parent = -1;
  std::vector<int> children;
  std::vector<Vec3> centres;  // world, per wave
  std::vector<int64_t> representatives;
  int64_t voxels = 0;
  int merged_into = -1;  // another node now holds this one's voxels
};

// The length of a node's centre line, from its parent's last centre (where it leaves the parent) on.
double length_of(const std::vector<Node>& nodes, const Node& n) {
  double l = vec3::polyline_length(n.centres);
  if (n.parent >= 0 && !nodes[static_cast<std::size_t>(n.parent)].centres.empty() && !n.centres.empty())
    l += norm(sub(n.centres.front(), nodes[static_cast<std::size_t>(n.parent)].centres.back()));
  return l;
}

double mean_diameter(const Grid& g, int64_t voxels, double length_mm) {
  const double volume = static_cast<double>(voxels) * g.spacing[0] * g.spacing[1] * g.spacing[2];
  return length_mm > 0 ? 2.0 * std::sqrt(volume / (kPi * length_mm)) : 0.0;
}

std::vector<Node> nodes_of(const Grid& g, const Growth& gr) {
  std::vector<Node> nodes(gr.branches.size());
  for (std::size_t b = 0; b < gr.branches.size(); ++b) {
    const Branch& br = gr.branches[b];
    Node& n = nodes[b];
    n.parent = br.parent;
    n.children = br.children;
    for (const Vec3& c : br.centroids) n.centres.push_back(g.index_to_world(c));
    n.representatives = br.representatives;
    for (int64_t s : br.sizes) n.voxels += s;
  }
  return nodes;
}

void remove_child(Node& parent, int child) {
  parent.children.erase(std::remove(parent.children.begin(), parent.children.end(), child), parent.children.end());
}

// Stubs go back to their parents; a parent left with one child goes on as it. Until nothing changes.
void prune(const Grid& g, std::vector<Node>& nodes) {
  for (bool changed = true; changed;) {
    changed = false;
    for (std::size_t b = 1; b < nodes.size(); ++b) {
      Node& n = nodes[b];
      if (n.merged_into >= 0 || !n.children.empty() || n.parent < 0) continue;
      const double length = length_of(nodes, n);
      const double diameter = mean_diameter(g, n.voxels, length);
      if (length >= std::max(kMinBranchLengthMm, kMinBranchLengthDiameters * diameter)) continue;
      Node& p = nodes[static_cast<std::size_t>(n.parent)];
      p.voxels += n.voxels;
      remove_child(p, static_cast<int>(b));
      n.merged_into = n.parent;
      changed = true;
    }
    for (std::size_t b = 0; b < nodes.size(); ++b) {
      Node& n = nodes[b];
      if (n.merged_into >= 0 || n.children.size() != 1) continue;
      const int c = n.children.front();
      Node& child = nodes[static_cast<std::size_t>(c)];
      n.centres.insert(n.centres.end(), child.centres.begin(), child.centres.end());
      n.representatives.insert(n.representatives.end(), child.representatives.begin(), child.representatives.end());
      n.voxels += child.voxels;
      n.children = child.children;
      for (int gc : n.children) nodes[static_cast<std::size_t>(gc)].parent = static_cast<int>(b);
      child.children.clear();
      child.merged_into = static_cast<int>(b);
      changed = true;
    }
  }
}

int resolve(const std::vector<Node>& nodes, int b) {
  while (nodes[static_cast<std::size_t>(b)].merged_into >= 0) b = nodes[static_cast<std::size_t>(b)].merged_into;
  return b;
}

}  // namespace

AirwayBranches airway_branches(const std::vector<uint8_t>& lumen, const Grid& g, const std::string& file,
                               std::vector<int32_t>* order_scratch) {
  const std::vector<int64_t> seed = lumen_top_seed(lumen, g);
  if (seed.empty()) throw InputError(file, "the airway mask is empty");
  AirwayOptions options;
  options.min_branch_diameter_mm = kMinLabelledBranchDiameterMm;
  Growth gr;
  {
    std::vector<int32_t> own;
    if (!order_scratch) own = huge_vector<int32_t>(static_cast<std::size_t>(g.voxel_count()), -1);
    gr = grow_tree(g, seed, [&](int64_t v) { return lumen[static_cast<std::size_t>(v)] != 0; }, options, false,
                   order_scratch ? *order_scratch : own);
  }
  std::vector<Node> nodes = nodes_of(g, gr);
  prune(g, nodes);
  // Numbered breadth first from the trachea, so that parents come before their children.
  AirwayBranches out;
  std::vector<int> id_of(nodes.size(), -1);
  std::deque<int> queue{0};
  while (!queue.empty()) {
    const int b = queue.front();
    queue.pop_front();
    const Node& n = nodes[static_cast<std::size_t>(b)];
    AirwayBranch br;
    br.id = static_cast<int>(out.branches.size());
    id_of[static_cast<std::size_t>(b)] = br.id;
    if (n.parent >= 0) {
      br.parent = id_of[static_cast<std::size_t>(n.parent)];
      br.generation = out.branches[static_cast<std::size_t>(br.parent)].generation + 1;
      out.branches[static_cast<std::size_t>(br.parent)].children.push_back(br.id);
      const Node& p = nodes[static_cast<std::size_t>(n.parent)];
      if (!p.centres.empty()) br.centre_line.push_back(p.centres.back());
    }
    br.centre_line.insert(br.centre_line.end(), n.centres.begin(), n.centres.end());
    br.length_mm = vec3::polyline_length(br.centre_line);
    br.voxels = n.voxels;
    br.mean_diameter_mm = mean_diameter(g, n.voxels, br.length_mm);
    for (auto r = n.representatives.rbegin(); r != n.representatives.rend(); ++r)
      if (*r >= 0) {
        br.end = g.linear_to_world(*r);
        break;
      }
    out.branches.push_back(std::move(br));
    for (int c : n.children) queue.push_back(c);
  }
  out.label = huge_vector<int32_t>(static_cast<std::size_t>(g.voxel_count()), 0);
  for (std::size_t i = 0; i < gr.voxels.size(); ++i)
    if (gr.branch[i] >= 0) out.label[static_cast<std::size_t>(gr.voxels[i])] = id_of[static_cast<std::size_t>(resolve(nodes, gr.branch[i]))] + 1;
  return out;
}

Volume branch_label_volume(const AirwayBranches& branches, const Grid& grid) {
  const bool narrow = branches.branches.size() <= std::numeric_limits<uint16_t>::max();
  Volume v(grid, narrow ? ScalarType::UInt16 : ScalarType::Int32);
  const std::size_t n = branches.label.size();
  if (narrow) {
    uint16_t* d = v.data<uint16_t>();
    for (std::size_t i = 0; i < n; ++i) d[i] = static_cast<uint16_t>(branches.label[i]);
  } else {
    std::copy(branches.label.begin(), branches.label.end(), v.data<int32_t>());
  }
  return v;
}

TreeImage generation_image(const AirwayBranches& branches, const Grid& g) {
  // The world box of the labelled voxels, projected onto x (columns) and z (rows), nearest y (front) wins.
  Vec3 lo{1e300, 1e300, 1e300}, hi{-1e300, -1e300, -1e300};
  for (int64_t v = 0; v < g.voxel_count(); ++v) {
    if (branches.label[static_cast<std::size_t>(v)] == 0) continue;
    const Vec3 w = g.linear_to_world(v);
    for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], w[k]), hi[k] = std::max(hi[k], w[k]);
  }
  TreeImage out;
  if (hi[0] < lo[0]) return out;
  const double pixel = std::min({g.spacing[0], g.spacing[1], g.spacing[2]});
  const double margin = 4 * std::max({g.spacing[0], g.spacing[1], g.spacing[2]});
  out.width = static_cast<int>(std::ceil((hi[0] - lo[0] + 2 * margin) / pixel)) + 1;
  out.height = static_cast<int>(std::ceil((hi[2] - lo[2] + 2 * margin) / pixel)) + 1;
  // A voxel's half extent along world x and z (through the direction matrix: the sum of its axes' projections).
  const Mat3 m = g.index_to_world_linear();
  const Vec3 half{0.5 * (std::abs(m[0]) + std::abs(m[1]) + std::abs(m[2])), 0,
                  0.5 * (std::abs(m[6]) + std::abs(m[7]) + std::abs(m[8]))};
  std::vector<double> depth(static_cast<std::size_t>(out.width) * static_cast<std::size_t>(out.height), 1e300);
  std::vector<int> generation(depth.size(), -1);
  for (int64_t v = 0; v < g.voxel_count(); ++v) {
    const int32_t l = branches.label[static_cast<std::size_t>(v)];
    if (l == 0) continue;
    // Each voxel covers its own footprint, so that thick slices leave no gaps between them.
    const Vec3 w = g.linear_to_world(v);
    const int c0 = static_cast<int>(std::lround((w[0] - half[0] - lo[0] + margin) / pixel));
    const int c1 = static_cast<int>(std::lround((w[0] + half[0] - lo[0] + margin) / pixel));
    const int r0 = static_cast<int>(std::lround((hi[2] + margin - w[2] - half[2]) / pixel));
    const int r1 = static_cast<int>(std::lround((hi[2] + margin - w[2] + half[2]) / pixel));
    for (int row = std::max(0, r0); row <= std::min(out.height - 1, r1); ++row)
      for (int col = std::max(0, c0); col <= std::min(out.width - 1, c1); ++col) {
        const std::size_t at = static_cast<std::size_t>(row) * static_cast<std::size_t>(out.width) + static_cast<std::size_t>(col);
        if (w[1] < depth[at]) depth[at] = w[1], generation[at] = branches.branches[static_cast<std::size_t>(l - 1)].generation;
      }
  }
  out.rgb.assign(depth.size() * 3, 0);
  const double span = std::max(hi[1] - lo[1], pixel);
  for (std::size_t i = 0; i < depth.size(); ++i) {
    if (generation[i] < 0) continue;
    const auto& c = kGenerationColours[std::min(generation[i], 9)];
    const double shade = 1.0 - 0.55 * (depth[i] - lo[1]) / span;
    for (int k = 0; k < 3; ++k) out.rgb[3 * i + static_cast<std::size_t>(k)] = static_cast<uint8_t>(std::lround(c[k] * shade));
  }
  return out;
}

}  // namespace ve
