// libFuzzer target: the scene JSON parser (surfaces, thresholds, colours, opacities, light).
#include <cstddef>
#include <cstdint>
#include <string>

#include "core/error.h"
#include "render/scene.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const ve::Scene s = ve::parse_scene(text, "fuzz-scene.json");
    // The renderer indexes fixed arrays by surface; the parser's bound is what keeps that in range.
    if (s.surfaces.empty() || s.surfaces.size() > ve::Scene::kMaxSurfaces) __builtin_trap();
  } catch (const ve::InputError&) {
  } catch (const ve::UsageError&) {
  }
  return 0;
}
