// libFuzzer target: the NIfTI-1/2 reader (plain and gzip) on arbitrary bytes. The reader only takes a path, so each
// input goes through a file of this process's own; a refusal (InputError) is the expected outcome of most inputs.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

#include "core/error.h"
#include "io/volume_io.h"

namespace {

struct Scratch {
  std::filesystem::path dir;
  Scratch() {
    dir = std::filesystem::temp_directory_path() / ("ve-fuzz-nifti-" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
  }
  ~Scratch() {
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
  }
  std::string write(const std::string& name, const uint8_t* data, size_t size) const {
    const std::string path = (dir / name).string();
    // A new file rather than a truncated one: ext4 flushes a file that is truncated and rewritten on close,
    // which made each input cost milliseconds.
    std::error_code ec;
    std::filesystem::remove(path, ec);
    std::ofstream f(path, std::ios::binary | std::ios::trunc);
    f.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
    return path;
  }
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
