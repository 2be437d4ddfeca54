// libFuzzer target: the DICOM structure walk (io/dicom_structure.h) on any bytes. GDCM itself is not fuzzed here:
// an assertion inside it ends the process through the abort guard of io/dicom.cpp, by design.
#include <cstddef>
#include <cstdint>

#include "core/error.h"
#include "core/fuzz_scratch.h"
#include "io/dicom_structure.h"

namespace {

struct Scratch : ve::fuzzing::ScratchFolder {
  Scratch() : ScratchFolder("dicom") {}
};

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const Scratch scratch;
  try {
    (void)ve::io::check_dicom_structure(scratch.write("slice.dcm", data, size));
  } catch (const ve::InputError&) {
  }
  return 0;
}
