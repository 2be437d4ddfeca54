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
#include "core/fuzz_scratch.h"
#include "io/volume_io.h"

namespace {

constexpr std::string_view kSeparator = "\n----DATA----\n";

struct Scratch : ve::fuzzing::ScratchFolder {
  Scratch() : ScratchFolder("mha") {}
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
