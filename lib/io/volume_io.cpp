// Choosing a reader or writer for a path.
#include "io/volume_io.h"

#include <unistd.h>

#include <cstring>
#include <filesystem>

#include "io/volume_io_detail.h"

namespace ve {

namespace fs = std::filesystem;

uint64_t ReadOptions::default_memory_limit() {
  const long pages = ::sysconf(_SC_PHYS_PAGES);
  const long page = ::sysconf(_SC_PAGE_SIZE);
  if (pages <= 0 || page <= 0) return uint64_t{4} << 30;
  return static_cast<uint64_t>(pages) * static_cast<uint64_t>(page) / 2;
}

namespace {

bool ends_with(const std::string& s, std::string_view suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

enum class Format { Unknown, Nifti, Nrrd, MetaImage };

Format format_from_name(const std::string& path) {
  const std::string name = io::lower(fs::path(path).filename().string());
  if (ends_with(name, ".nii") || ends_with(name, ".nii.gz")) return Format::Nifti;
  if (ends_with(name, ".nrrd") || ends_with(name, ".nhdr")) return Format::Nrrd;
  if (ends_with(name, ".mha") || ends_with(name, ".mhd")) return Format::MetaImage;
  return Format::Unknown;
}

// For names without a known extension: the first bytes tell the formats apart.
Format format_from_content(const std::string& path) {
  io::InputFile f(path);
  const std::string head = f.read_prefix(512);
  if (head.compare(0, 7, "NRRD000") == 0) return Format::Nrrd;
  if (head.size() >= 2 && static_cast<unsigned char>(head[0]) == 0x1f && static_cast<unsigned char>(head[1]) == 0x8b)
    return Format::Nifti;
  if (head.size() >= 4) {
    int32_t n;
    std::memcpy(&n, head.data(), 4);
    const int32_t swapped = static_cast<int32_t>(__builtin_bswap32(static_cast<uint32_t>(n)));
    if (n == 348 || n == 540 || swapped == 348 || swapped == 540) return Format::Nifti;
  }
  const std::string low = io::lower(head);
  if (low.find("ndims") != std::string::npos && low.find('=') != std::string::npos) return Format::MetaImage;
  return Format::Unknown;
}

}  // namespace

Volume read_volume(const std::string& path, const ReadOptions& options) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) return read_dicom_series(path, options);
  if (!fs::exists(path, ec)) throw InputError(path, "no such file or folder");
  Format format = format_from_name(path);
  if (format == Format::Unknown) {
    const std::string name = io::lower(fs::path(path).filename().string());
    if (ends_with(name, ".dcm")) throw InputError(path, "a single DICOM file: give the folder of the series");
    format = io::guarded(path, [&] { return format_from_content(path); });
  }
  switch (format) {
    case Format::Nifti: return read_nifti(path, options);
    case Format::Nrrd: return read_nrrd(path, options);
    case Format::MetaImage: return read_metaimage(path, options);
    case Format::Unknown: break;
  }
  throw InputError(path, "unknown volume format (expected .nii, .nii.gz, .nrrd, .nhdr, .mha, .mhd or a DICOM folder)");
}

void write_volume(const Volume& volume, const std::string& path) {
  const std::string name = io::lower(fs::path(path).filename().string());
  io::guarded(path, [&] {
    if (ends_with(name, ".nrrd")) {
      io::write_nrrd(volume, path);
    } else if (ends_with(name, ".nii.gz")) {
      io::write_nifti(volume, path, true);
    } else if (ends_with(name, ".nii")) {
      io::write_nifti(volume, path, false);
    } else if (ends_with(name, ".mha")) {
      io::write_metaimage(volume, path);
    } else if (ends_with(name, ".nhdr") || ends_with(name, ".mhd")) {
      throw InputError(path, "detached-header output is not written; use .nrrd or .mha");
    } else {
      throw InputError(path, "unknown output format (write .nrrd, .nii, .nii.gz or .mha)");
    }
  });
}

}  // namespace ve
