// libFuzzer target: vebuild-octree's object fields JSON (--fields). The parser reads a file and resolves field
// volumes relative to it, so each input is written to objects.json in a folder of this process's own that also
// holds field.nrrd, a small float field on the scan's lattice that seeds name as a "volume" field.
#include <unistd.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

#include "core/error.h"
#include "octree/object_field.h"
#include "io/volume_io.h"

namespace {

ve::Grid scan_grid() {
  ve::Grid g;
  g.size = {16, 12, 10};
  g.spacing = {0.7, 0.7, 1.25};
  g.origin = {-5.0, 8.0, 100.0};
  return g;
}

struct Scratch {
  std::filesystem::path dir;
  std::string json;
  Scratch() {
    dir = std::filesystem::temp_directory_path() / ("ve-fuzz-fields-" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    json = (dir / "objects.json").string();
    // A 4 x 3 x 2 box of the scan's lattice starting at voxel (2, 1, 3).
    const ve::Grid scan = scan_grid();
    ve::Grid g = scan;
    g.size = {4, 3, 2};
    g.origin = scan.index_to_world({2, 1, 3});
    ve::Volume field(g, ve::ScalarType::Float32);
    for (int64_t i = 0; i < g.voxel_count(); ++i) field.set_value(i, double(i) - 10.0);
    ve::write_volume(field, (dir / "field.nrrd").string());
  }
  ~Scratch() {
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
  }
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const Scratch scratch;
  static const ve::Grid grid = scan_grid();
  {
    // A new file rather than a truncated one: ext4 flushes a file that is truncated and rewritten on close.
    std::error_code ec;
    std::filesystem::remove(scratch.json, ec);
    std::ofstream f(scratch.json, std::ios::binary | std::ios::trunc);
    f.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  try {
    for (const ve::ObjectField& o : ve::read_object_fields(scratch.json, grid)) {
      if (o.label < 1 || o.label > 65535) __builtin_trap();
      if (o.kind == ve::FieldKind::Volume) {
        // The octree builder indexes the scan by box_origin + field index: the parser must keep that inside.
        for (int a = 0; a < 3; ++a)
          if (o.box_origin[a] < 0 || o.box_origin[a] + o.field.grid().size[a] > grid.size[a]) __builtin_trap();
      }
    }
  } catch (const ve::InputError&) {
  } catch (const ve::UsageError&) {
  }
  return 0;
}
