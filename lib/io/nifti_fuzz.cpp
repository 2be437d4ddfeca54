// libFuzzer target: the NIfTI-1/2 reader (plain and gzip) on arbitrary bytes. The reader only takes a path, so each
// input goes through a file of this process's own; a refusal (InputError) is the expected outcome of most inputs.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

#include "core/error.h"
#include "core/fuzz_scratch.h"
#include "io/volume_io.h"

namespace {

struct Scratch : ve::fuzzing::ScratchFolder {
  Scratch() : ScratchFolder("nifti") {}
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const Scratch scratch;
  const std::string path = scratch.write("input.nii", data, size);
  ve::ReadOptions options;
  // A header may announce any size; the fuzzer's memory limit must be hit by a bug, not by an honest allocation.
  options.max_bytes = 8u << 20;
  try {
    const ve::Volume v = ve::read_nifti(path, options);
    (void)v.value_range();
  } catch (const ve::InputError&) {
  } catch (const ve::UsageError&) {
  }
  return 0;
}
