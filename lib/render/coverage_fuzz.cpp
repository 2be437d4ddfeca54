// libFuzzer target: the coverage JSON reader (verender --coverage-overlay, verender merge-coverage), and the unseen
// patches computed from what it accepts.
#include <cstddef>
#include <cstdint>
#include <string>

#include "core/error.h"
#include "io/json_util.h"
#include "render/coverage.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const ve::CoverageRecord r = ve::parse_coverage(ve::parse_json_text(text, "fuzz-coverage.json"), "fuzz-coverage.json");
    // Everything indexed by wall cell must have one entry a cell.
    if (r.first_seen.size() != r.wall.cell.size() || r.wall.area_mm2.size() != r.wall.cell.size()) __builtin_trap();
    const auto patches = r.unseen_patches();
    (void)ve::coverage_json(r);
    (void)patches;
  } catch (const ve::InputError&) {
  } catch (const ve::UsageError&) {
  }
  return 0;
}
