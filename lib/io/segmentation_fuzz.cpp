// libFuzzer target: the segmentation readers. An input starting with "NRRD" is a .seg.nrrd (Slicer's keys, layers,
// extents); anything else a TotalSegmentator multilabel NIfTI, whose bytes also go straight to the label-table
// parser. What a reader accepts is flattened and written back as a .seg.nrrd, which must read back the same.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

#include "core/error.h"
#include "core/fuzz_scratch.h"
#include "io/segmentation_detail.h"
#include "io/segmentation_io.h"

namespace {

struct Scratch : ve::fuzzing::ScratchFolder {
  Scratch() : ScratchFolder("segmentation") {}
};

void round_trip(const ve::Segmentation& seg, const Scratch& scratch) {
  const ve::FlatSegmentation flat = ve::flatten(seg);
  (void)flat;
  if (seg.segments.empty()) return;
  const std::string out = (scratch.path() / "again.seg.nrrd").string();
  ve::write_slicer_segmentation(seg, out);
  const ve::Segmentation back = ve::read_slicer_segmentation(out);
  if (back.segments.size() != seg.segments.size()) __builtin_trap();
  for (std::size_t s = 0; s < seg.segments.size(); ++s)
    if (back.voxel_count(s) != seg.voxel_count(s)) __builtin_trap();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const Scratch scratch;
  ve::ReadOptions options;
  // A header may announce any size; the fuzzer's memory limit must be hit by a bug, not by an honest allocation.
  options.max_bytes = 8u << 20;
  const bool nrrd = size >= 4 && std::string(reinterpret_cast<const char*>(data), 4) == "NRRD";
  try {
    if (nrrd) {
      round_trip(ve::read_slicer_segmentation(scratch.write("input.seg.nrrd", data, size), options), scratch);
    } else {
      try {
        (void)ve::io::parse_caret_label_table(std::string(reinterpret_cast<const char*>(data), size), "input.xml");
      } catch (const ve::InputError&) {
      }
      round_trip(ve::read_multilabel_nifti(scratch.write("input.nii", data, size), options), scratch);
    }
  } catch (const ve::InputError&) {
  } catch (const ve::UsageError&) {
  }
  return 0;
}
