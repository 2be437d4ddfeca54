// The min-max octree of macro-cells (paper section 5): leaves are macro-cells of N^3 data cells ((N+1)^3 voxels,
// sharing boundary voxels with their neighbours). Every node keeps the range of the organ field (the scan) in the
// scan's own type; each object keeps a sparse tree of its own that holds nodes only where the object exists.
// Nothing depends on a threshold: any threshold per object works without a rebuild.
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "octree/object_field.h"
#include "core/volume.h"

namespace ve {

using Int3 = std::array<int32_t, 3>;

struct OctreeLevel {
  Int3 dims{0, 0, 0};   // nodes per axis
  int64_t offset = 0;   // index of this level's first node in the organ range arrays
  int64_t count() const { return int64_t(dims[0]) * dims[1] * dims[2]; }
  int64_t linear(const Int3& c) const { return (int64_t(c[2]) * dims[1] + c[1]) * dims[0] + c[0]; }
};

// A node of an object's sparse tree. Children present are stored consecutively from `first_child`, in the order of
// their bit (x + 2y + 4z) in `child_mask`; leaves (macro-cells) have no children.
struct ObjectNode {
  float min = 0, max = 0;
  uint32_t first_child = 0;
  uint8_t child_mask = 0;
};

struct ObjectTree {
  ObjectField field;
  std::vector<ObjectNode> nodes;  // nodes[0] is the root (the top level's only node) when the object exists
};

// A box of cells [lo, hi) in cell indices (cell (i,j,k) spans voxels i..i+1).
// The levels of an octree over `cells` data cells with macro-cells of n^3 cells: level 0 holds the macro-cells,
// each level above halves the node counts (rounding up) until one node is left.
std::vector<OctreeLevel> make_octree_levels(const Int3& cells, int n);

struct CellBox {
  Int3 lo{0, 0, 0}, hi{0, 0, 0};
  bool empty() const { return lo[0] >= hi[0] || lo[1] >= hi[1] || lo[2] >= hi[2]; }
  bool operator==(const CellBox&) const = default;
};

struct OctreeBuildStats {
  double seconds = 0;
  int64_t organ_nodes = 0, object_nodes = 0;
  std::size_t bytes_in_memory = 0;
};

class Octree {
 public:
  static constexpr int kMinMacroCell = 2, kMaxMacroCell = 16;

  Octree() = default;
  // `labels` may be null (organ only). `objects` empty with labels given: every label becomes a masked object.
  // The leaves are built on `threads` threads, with the same result as one.
  static Octree build(const Volume& scan, const Volume* labels, std::vector<ObjectField> objects, int macro_cell,
                      OctreeBuildStats* stats = nullptr, int threads = 1);

  const Grid& grid() const { return grid_; }
  ScalarType scan_type() const { return scan_type_; }
  int macro_cell() const { return n_; }
  const Int3& cells() const { return cells_; }  // data cells per axis: size - 1
  const std::vector<OctreeLevel>& levels() const { return levels_; }
  int top_level() const { return static_cast<int>(levels_.size()) - 1; }
  const std::vector<ObjectTree>& objects() const { return objects_; }
  const ObjectTree* object(uint32_t label) const;  // null when no such object
  uint32_t volume_crc() const { return volume_crc_; }
  uint32_t labels_crc() const { return labels_crc_; }
  bool has_labels() const { return has_labels_; }

  // Cells covered by node `c` of `level` (clipped to the grid).
  CellBox node_cells(int level, const Int3& c) const;
  // The organ field's range of a node, as doubles (the arrays hold the scan's own type).
  std::pair<double, double> organ_range(int level, const Int3& c) const;
  template <class T>
  const T* organ_ranges() const {  // interleaved min, max per node, level by level
    return reinterpret_cast<const T*>(organ_ranges_.data());
  }

  // Macro-cells whose field (object 0 = organ, else a label) contains the iso-surface at `threshold`, in
  // front-to-back order as seen from `eye_index` (continuous voxel index coordinates; any position, inside or
  // outside the volume). No macro-cell comes after one that occludes it.
  std::vector<Int3> active_macro_cells(uint32_t object, double threshold, const Vec3& eye_index) const;

  std::size_t bytes_in_memory() const;

  // Serialisation (octree_io.cpp). `path` names the file in errors.
  std::string serialize() const;
  static Octree deserialize(const std::string& bytes, const std::string& path);
  void write(const std::string& path) const;  // atomic
  static Octree read(const std::string& path);
  // Throws InputError (naming `octree_path`) when the octree was not built from this scan and these labels.
  void check_matches(const Volume& scan, const Volume* labels, const std::string& octree_path) const;

 private:
  friend struct OctreeAccess;
  Grid grid_;
  ScalarType scan_type_ = ScalarType::Int16;
  int n_ = 4;
  Int3 cells_{0, 0, 0};
  std::vector<OctreeLevel> levels_;
  std::vector<std::byte> organ_ranges_;
  std::vector<ObjectTree> objects_;
  uint32_t volume_crc_ = 0, labels_crc_ = 0;
  bool has_labels_ = false;
};

// The cells of one macro-cell that contain the iso-surface, and the smallest box holding them (the paper's
// trimming), computed by visiting every cell: the renderer's and the tests' common definition.
struct SurfaceCells {
  CellBox box;                   // empty when the macro-cell holds no surface cell
  std::vector<uint64_t> bits;    // bit (x + N(y + N z)) for local cell (x,y,z)
};
SurfaceCells surface_cells(const Volume& scan, const Volume* labels, const ObjectField* object, int macro_cell,
                           const Int3& macro_coord, double threshold);

}  // namespace ve
