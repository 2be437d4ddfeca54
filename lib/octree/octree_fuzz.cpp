// libFuzzer target: Octree::deserialize, then the traversal the renderer runs on what it accepted. A mutated file
// almost never keeps its CRC, so most inputs are payloads that this target wraps in a valid preamble and checksum
// itself; that way the fuzzer reaches the validation of the payload, which is where a renderer-crashing octree
// would slip through. The first byte chooses:
//   0: the rest is the whole file, as read from disk;
//   1: the rest is the uncompressed payload, wrapped with its true size;
//   2: the next 8 bytes are the payload size the preamble claims (little-endian), the rest the payload.
#include <zlib.h>

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>

#include "core/error.h"
#include "octree/octree.h"

namespace {

std::string wrap(const std::string& payload, uint64_t claimed_size) {
  uLongf bound = compressBound(static_cast<uLong>(payload.size()));
  std::string packed(bound, '\0');
  if (compress2(reinterpret_cast<Bytef*>(packed.data()), &bound, reinterpret_cast<const Bytef*>(payload.data()),
                static_cast<uLong>(payload.size()), 1) != Z_OK)
    __builtin_trap();
  packed.resize(bound);
  std::string file("VEOCTREE", 8);
  const auto put = [&](auto v) { file.append(reinterpret_cast<const char*>(&v), sizeof v); };
  put(uint32_t{1});
  put(uint32_t{0x01020304});
  put(claimed_size);
  put(static_cast<uint64_t>(packed.size()));
  file += packed;
  put(static_cast<uint32_t>(crc32(0L, reinterpret_cast<const Bytef*>(file.data()), static_cast<uInt>(file.size()))));
  return file;
}

void traverse(const ve::Octree& t) {
  const auto& size = t.grid().size;
  const ve::Vec3 inside{0.5 * double(size[0] - 1), 0.3 * double(size[1] - 1), 0.7 * double(size[2] - 1)};
  const ve::Vec3 outside{-50.0, double(size[1]) + 20.0, -3.0};
  const auto [lo, hi] = t.organ_range(t.top_level(), {0, 0, 0});
  for (const double threshold : {lo, 0.5 * (lo + hi), hi}) {
    (void)t.active_macro_cells(0, threshold, inside);
    (void)t.active_macro_cells(0, threshold, outside);
  }
  for (const auto& o : t.objects()) {
    const double mid = o.nodes.empty() ? 0.0 : 0.5 * (double(o.nodes[0].min) + double(o.nodes[0].max));
    (void)t.active_macro_cells(o.field.label, mid, inside);
    (void)t.active_macro_cells(o.field.label, mid, outside);
  }
  for (int level = 0; level <= t.top_level(); ++level) (void)t.node_cells(level, {0, 0, 0});
  (void)t.bytes_in_memory();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const int mode = data[0] % 3;
  std::string rest(reinterpret_cast<const char*>(data + 1), size - 1);
  std::string file;
  if (mode == 0) {
    file = std::move(rest);
  } else if (mode == 1) {
    file = wrap(rest, rest.size());
  } else {
    if (rest.size() < 8) return 0;
    uint64_t claimed;
    std::memcpy(&claimed, rest.data(), 8);
    file = wrap(rest.substr(8), claimed);
  }
  try {
    traverse(ve::Octree::deserialize(file, "fuzz.veoct"));
  } catch (const ve::InputError&) {
  } catch (const ve::UsageError&) {
  }
  return 0;
}
