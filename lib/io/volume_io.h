// Reading and writing volumes: NIfTI-1/2, NRRD, MetaImage, DICOM series (through GDCM).
#pragma once
#include <cstdint>
#include <string>

#include "core/volume.h"

namespace ve {

struct ReadOptions {
  // Largest voxel buffer a header may ask for; larger headers are refused before any allocation.
  uint64_t max_bytes = default_memory_limit();
  static uint64_t default_memory_limit();  // half the machine's physical memory
};

// Chooses the reader from the path: a directory is a DICOM series; otherwise .nii, .nii.gz, .nrrd, .nhdr,
// .mha, .mhd. World coordinates come out in LPS millimetres (NIfTI's RAS is converted). Throws InputError.
Volume read_volume(const std::string& path, const ReadOptions& options = {});

Volume read_nifti(const std::string& path, const ReadOptions& options = {});
Volume read_nrrd(const std::string& path, const ReadOptions& options = {});
Volume read_metaimage(const std::string& path, const ReadOptions& options = {});
Volume read_dicom_series(const std::string& directory, const ReadOptions& options = {});

// Writes by extension: .nrrd (gzip), .nhdr is refused, .nii / .nii.gz, .mha (zlib). Written to a temporary
// file in the same folder and renamed when complete. Throws InputError on failure.
void write_volume(const Volume& volume, const std::string& path);

}  // namespace ve
