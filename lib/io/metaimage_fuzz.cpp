// libFuzzer target: the MetaImage reader (.mha with LOCAL data, or .mhd naming a data file). An input is the
// header file, optionally followed by the line "----DATA----" and the bytes of "data.raw", which a header may name
// as its ElementDataFile; one input thus controls both files.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

#include "core/error.h"
#include "io/volume_io.h"

namespace {

constexpr std::string_view kSeparator = "\n----DATA----\n";

struct Scratch {
  std::filesystem::path dir;
  Scratch() {
    dir = std::filesystem::temp_directory_path() / ("ve-fuzz-mha-" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
  }
  ~Scratch() {
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
  }
  std::string write(const std::string& name, std::string_view bytes) const {
    const std::string path = (dir / name).string();
    // A new file rather than a truncated one: ext4 flushes a file that is truncated and rewritten on close,
    // which made each input cost milliseconds.
    std::error_code ec;
    std::filesystem::remove(path, ec);
    std::ofstream f(path, std::ios::binary | std::ios::trunc);
    f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    return path;
  }
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const Scratch scratch;
  const std::string_view all(reinterpret_cast<const char*>(data), size);
  const std::size_t cut = all.find(kSeparator);
  const std::string header = scratch.write("input.mha", all.substr(0, cut));
  // Without a separator the data file is empty rather than left over from an earlier input, so that every
  // input reproduces on its own.
  scratch.write("data.raw", cut == std::string_view::npos ? std::string_view() : all.substr(cut + kSeparator.size()));
  ve::ReadOptions options;
  options.max_bytes = 8u << 20;  // headers may announce any size; only a bug should reach the fuzzer's memory limit
  try {
    const ve::Volume v = ve::read_metaimage(header, options);
    (void)v.value_range();
  } catch (const ve::InputError&) {
  } catch (const ve::UsageError&) {
  }
  return 0;
}
