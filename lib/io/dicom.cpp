// A DICOM series folder, through GDCM (which also decodes JPEG 2000 and the other compressed transfer syntaxes).
// Slices are ordered along the normal of their orientation; the slice step comes from Image Position (Patient)
// differences, never from SliceThickness, which is the thickness of the reconstruction, not the spacing.
#include <gdcmImage.h>
#include <gdcmImageReader.h>
#include <gdcmScanner.h>
#include <gdcmTag.h>
#include <gdcmTrace.h>

#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <set>

#include "io/dicom_structure.h"
#include "io/volume_io.h"
#include "io/volume_io_detail.h"

namespace ve {

namespace {

namespace fs = std::filesystem;

const gdcm::Tag kSeriesUid(0x0020, 0x000e);
const gdcm::Tag kPosition(0x0020, 0x0032);
const gdcm::Tag kOrientation(0x0020, 0x0037);
const gdcm::Tag kRows(0x0028, 0x0010);
const gdcm::Tag kColumns(0x0028, 0x0011);
const gdcm::Tag kPixelSpacing(0x0028, 0x0030);
const gdcm::Tag kFrames(0x0028, 0x0008);

std::string clean(const char* v) {
  if (v == nullptr) return {};
  std::string s(v);
  while (!s.empty() && (s.back() == '\0' || s.back() == ' ')) s.pop_back();
  return std::string(io::trim(s));
}

// A DICOM multi-valued decimal string: "a\b\c".
std::vector<double> decimals(const std::string& s) {
  std::vector<double> out;
  std::size_t start = 0;
  while (start <= s.size()) {
    const std::size_t bs = s.find('\\', start);
    const auto v = io::parse_double(std::string_view(s).substr(start, bs == std::string::npos ? std::string::npos : bs - start));
    if (!v || !std::isfinite(*v)) return {};
    out.push_back(*v);
    if (bs == std::string::npos) break;
    start = bs + 1;
  }
  return out;
}

struct Slice {
  std::string file;
  Vec3 position{};
  double along_normal = 0;
};

Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
double dot(const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

ScalarType stored_type(const gdcm::PixelFormat& pf, const std::string& file) {
  if (pf.GetSamplesPerPixel() != 1)
    throw InputError(file, std::to_string(pf.GetSamplesPerPixel()) + " samples a pixel: only grey-scale images are read");
  const bool is_signed = pf.GetPixelRepresentation() == 1;
  switch (pf.GetBitsAllocated()) {
    case 8: return is_signed ? ScalarType::Int8 : ScalarType::UInt8;
    case 16: return is_signed ? ScalarType::Int16 : ScalarType::UInt16;
    case 32:
      if (is_signed) return ScalarType::Int32;
      break;
    default: break;
  }
  throw InputError(file, std::to_string(pf.GetBitsAllocated()) + "-bit " + (is_signed ? "signed" : "unsigned") +
                             " pixels are not supported");
}

// Debian builds GDCM with its assertions on, and some malformed files (a wrong Recognition Code, an unknown
// media storage) fail one deep in the reader: abort() would end the tool with a crash and a line of GDCM's source.
// While GDCM reads a file, this guard turns that abort into the tools' one line, naming the folder and the file,
// and exit code 1 (bad input). GDCM's own message goes to /dev/null for that time. The structure walk
// (io/dicom_structure.h) refuses what it can with an ordinary InputError first; this is for the rest.
class GdcmAbortGuard {
 public:
  // `subject` is what the message names, e.g. "FOLDER: its slice file NAME".
  explicit GdcmAbortGuard(const std::string& subject) {
    const std::string line = std::string(program_invocation_short_name) + ": " + subject +
                             ": GDCM cannot read it (an internal check failed on a malformed header)\n";
    std::snprintf(message_, sizeof message_, "%s", line.c_str());
    std::fflush(stderr);
    saved_stderr_ = ::dup(2);
    const int null = ::open("/dev/null", O_WRONLY);
    if (saved_stderr_ >= 0 && null >= 0) ::dup2(null, 2);
    if (null >= 0) ::close(null);
    struct sigaction action {};
    action.sa_handler = &GdcmAbortGuard::on_abort;
    sigemptyset(&action.sa_mask);
    ::sigaction(SIGABRT, &action, &previous_);
  }
  ~GdcmAbortGuard() {
    ::sigaction(SIGABRT, &previous_, nullptr);
    std::fflush(stderr);
    if (saved_stderr_ >= 0) {
      ::dup2(saved_stderr_, 2);
      ::close(saved_stderr_);
    }
  }
  GdcmAbortGuard(const GdcmAbortGuard&) = delete;
  GdcmAbortGuard& operator=(const GdcmAbortGuard&) = delete;

 private:
  static void on_abort(int) {
    if (saved_stderr_ >= 0) ::dup2(saved_stderr_, 2);
    const ssize_t written = ::write(2, message_, std::strlen(message_));
    (void)written;
    ::_exit(1);
  }

  // Read by the signal handler: plain static storage, set before the handler can run.
  static inline char message_[2048] = {};
  static inline int saved_stderr_ = -1;
  struct sigaction previous_ {};
};

std::string slice_subject(const std::string& folder, const std::string& file) {
  return folder + ": its slice file " + fs::path(file).filename().string();
}

const gdcm::Image& decode(gdcm::ImageReader& reader, const std::string& folder, const std::string& file) {
  reader.SetFileName(file.c_str());
  const GdcmAbortGuard guard(slice_subject(folder, file));
  if (!reader.Read()) throw InputError(file, "GDCM cannot read this file's image");
  return reader.GetImage();
}

// Copies one file's pixels into `dst`, which holds exactly `bytes`.
void copy_pixels(const gdcm::Image& img, std::byte* dst, std::size_t bytes, const std::string& folder,
                 const std::string& file) {
  if (img.GetBufferLength() != bytes)
    throw InputError(file, "pixel data of " + std::to_string(img.GetBufferLength()) + " bytes, " +
                               std::to_string(bytes) + " expected");
  const GdcmAbortGuard guard(slice_subject(folder, file));
  if (!img.GetBuffer(reinterpret_cast<char*>(dst))) throw InputError(file, "GDCM cannot decode the pixel data");
}

Volume read_single_file(const std::string& dir, const std::string& file, const ReadOptions& options) {
  gdcm::ImageReader reader;
  const gdcm::Image& img = decode(reader, dir, file);
  if (img.GetNumberOfDimensions() < 3 || img.GetDimension(2) < 2)
    throw InputError(dir, "a single 2-D slice: a volume needs at least two");
  Grid g;
  for (int a = 0; a < 3; ++a) {
    g.size[a] = img.GetDimension(static_cast<unsigned>(a));
    g.origin[a] = img.GetOrigin(static_cast<unsigned>(a));
  }
  const double* dc = img.GetDirectionCosines();
  const Vec3 row{dc[0], dc[1], dc[2]}, col{dc[3], dc[4], dc[5]};
  const Vec3 normal = cross(row, col);
  Mat3 m{};
  for (int r = 0; r < 3; ++r) {
    m[r * 3 + 0] = row[r] * img.GetSpacing(0);
    m[r * 3 + 1] = col[r] * img.GetSpacing(1);
    m[r * 3 + 2] = normal[r] * img.GetSpacing(2);
  }
  io::set_axes_from_matrix(g, m, file);
  const ScalarType type = stored_type(img.GetPixelFormat(), file);
  const std::uint64_t bytes = io::checked_byte_count(g.size, scalar_size(type), options.max_bytes, file);
  Volume v(g, type);
  copy_pixels(img, v.bytes(), bytes, dir, file);
  const io::Rescale r{img.GetSlope(), img.GetIntercept()};
  return io::apply_rescale(std::move(v), std::span<const io::Rescale>(&r, 1), file);
}

Volume read_series(const std::string& dir, const ReadOptions& options) {
  std::error_code ec;
  if (!fs::exists(dir, ec)) throw InputError(dir, "no such folder");
  if (!fs::is_directory(dir, ec)) throw InputError(dir, "not a folder of DICOM files");
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    if (name.empty() || name[0] == '.' || name == "DICOMDIR") continue;
    if (e.is_regular_file(ec)) files.push_back(e.path().string());
  }
  if (ec) throw InputError(dir, "cannot list the folder: " + ec.message());
  std::sort(files.begin(), files.end());
  if (files.empty()) throw InputError(dir, "empty folder: no DICOM files");

  // GDCM reports oddities of real-world files on stderr; our errors say what matters.
  gdcm::Trace::WarningOff();
  gdcm::Trace::ErrorOff();
  gdcm::Trace::DebugOff();

  // Before GDCM sees a file: its assertions abort on a file cut inside the header.
  std::erase_if(files, [](const std::string& f) { return !io::check_dicom_structure(f); });
  if (files.empty()) throw InputError(dir, "no DICOM files in the folder");
  gdcm::Scanner scanner;
  for (const gdcm::Tag& t : {kSeriesUid, kPosition, kOrientation, kRows, kColumns, kPixelSpacing, kFrames})
    scanner.AddTag(t);
  {
    const GdcmAbortGuard guard(dir + ": one of its files");
    scanner.Scan(files);
  }
  std::vector<std::string> dicom;
  for (const std::string& f : files)
    if (scanner.IsKey(f.c_str())) dicom.push_back(f);
  if (dicom.empty()) throw InputError(dir, "no DICOM files in the folder");

  std::set<std::string> series;
  for (const std::string& f : dicom) series.insert(clean(scanner.GetValue(f.c_str(), kSeriesUid)));
  if (series.size() > 1)
    throw InputError(dir, "the folder mixes " + std::to_string(series.size()) +
                              " series (different SeriesInstanceUID); give one series a folder");

  if (dicom.size() == 1) return read_single_file(dir, dicom[0], options);

  const auto value = [&](const std::string& f, const gdcm::Tag& t) { return clean(scanner.GetValue(f.c_str(), t)); };
  const std::string first = dicom[0];
  const std::string rows = value(first, kRows), cols = value(first, kColumns);
  const std::vector<double> iop = decimals(value(first, kOrientation));
  const std::vector<double> spacing = decimals(value(first, kPixelSpacing));
  if (iop.size() != 6) throw InputError(first, "no valid Image Orientation (Patient)");
  if (spacing.size() != 2 || !(spacing[0] > 0) || !(spacing[1] > 0)) throw InputError(first, "no valid Pixel Spacing");
  const Vec3 row{iop[0], iop[1], iop[2]}, col{iop[3], iop[4], iop[5]};
  const Vec3 normal = cross(row, col);

  std::vector<Slice> slices;
  for (const std::string& f : dicom) {
    if (value(f, kRows).empty() || value(f, kColumns).empty())
      throw InputError(f, "no image size (Rows, Columns) in its header: not an image, or cut short");
    if (value(f, kRows) != rows || value(f, kColumns) != cols)
      throw InputError(dir, "the folder mixes image sizes (" + cols + " x " + rows + " in " + fs::path(first).filename().string() +
                                ", " + value(f, kColumns) + " x " + value(f, kRows) + " in " +
                                fs::path(f).filename().string() + ")");
    const std::string frames = value(f, kFrames);
    if (!frames.empty() && frames != "1")
      throw InputError(f, "a multi-frame file in a folder of several files");
    const std::vector<double> o = decimals(value(f, kOrientation));
    if (o.size() != 6) throw InputError(f, "no valid Image Orientation (Patient)");
    for (int i = 0; i < 6; ++i)
      if (std::abs(o[i] - iop[i]) > 1e-4) throw InputError(dir, "the folder mixes slice orientations");
    const std::vector<double> s = decimals(value(f, kPixelSpacing));
    if (s.size() != 2 || std::abs(s[0] - spacing[0]) > 1e-4 * spacing[0] || std::abs(s[1] - spacing[1]) > 1e-4 * spacing[1])
      throw InputError(dir, "the folder mixes pixel spacings");
    const std::vector<double> p = decimals(value(f, kPosition));
    if (p.size() != 3) throw InputError(f, "no valid Image Position (Patient)");
    Slice sl{f, {p[0], p[1], p[2]}, 0};
    sl.along_normal = dot(sl.position, normal);
    slices.push_back(std::move(sl));
  }
  std::sort(slices.begin(), slices.end(), [](const Slice& a, const Slice& b) { return a.along_normal < b.along_normal; });

  const auto n = static_cast<int64_t>(slices.size());
  for (int64_t k = 1; k < n; ++k) {
    if (slices[k].along_normal - slices[k - 1].along_normal < 1e-3) {
      throw InputError(dir, "two slices at the same position (" + fs::path(slices[k - 1].file).filename().string() +
                                " and " + fs::path(slices[k].file).filename().string() + ")");
    }
  }
  const double mean_step = (slices.back().along_normal - slices.front().along_normal) / static_cast<double>(n - 1);
  for (int64_t k = 1; k < n; ++k) {
    const double step = slices[k].along_normal - slices[k - 1].along_normal;
    if (std::abs(step - mean_step) > std::max(0.05 * mean_step, 0.01))
      throw InputError(dir, "uneven slice spacing (" + std::to_string(step) + " mm against " +
                                std::to_string(mean_step) + " mm on average): a slice may be missing");
  }

  Grid g;
  const auto ncols = io::parse_int(cols), nrows = io::parse_int(rows);
  if (!ncols || !nrows) throw InputError(first, "no valid Rows / Columns");
  g.size = {*ncols, *nrows, n};
  g.origin = slices.front().position;
  // The third axis follows the slice positions themselves, so a tilted gantry's shear is kept.
  const Vec3& last = slices.back().position;
  Mat3 m{};
  for (int r = 0; r < 3; ++r) {
    m[r * 3 + 0] = row[r] * spacing[1];  // Pixel Spacing is (between rows, between columns)
    m[r * 3 + 1] = col[r] * spacing[0];
    m[r * 3 + 2] = (last[r] - g.origin[r]) / static_cast<double>(n - 1);
  }
  io::set_axes_from_matrix(g, m, dir);

  Volume v;
  std::uint64_t slice_bytes = 0;
  std::vector<io::Rescale> rescale;
  for (int64_t k = 0; k < n; ++k) {
    const std::string& f = slices[k].file;
    gdcm::ImageReader reader;
    const gdcm::Image& img = decode(reader, dir, f);
    if (img.GetDimension(0) != static_cast<unsigned>(g.size[0]) || img.GetDimension(1) != static_cast<unsigned>(g.size[1]))
      throw InputError(f, "image size differs from its header");
    const ScalarType t = stored_type(img.GetPixelFormat(), f);
    if (k == 0) {
      io::checked_byte_count(g.size, scalar_size(t), options.max_bytes, dir);
      v = Volume(g, t);
      slice_bytes = static_cast<std::uint64_t>(g.size[0] * g.size[1]) * scalar_size(t);
    } else if (t != v.type()) {
      throw InputError(dir, "the folder mixes pixel types");
    }
    copy_pixels(img, v.bytes() + static_cast<std::size_t>(k) * slice_bytes, slice_bytes, dir, f);
    rescale.push_back({img.GetSlope(), img.GetIntercept()});
  }
  return io::apply_rescale(std::move(v), rescale, dir);
}

}  // namespace

#if defined(__SANITIZE_ADDRESS__)
// OpenJPEG (Debian's 2.5, through GDCM's JPEG 2000 codec) keeps one small allocation for the life of the
// process; LeakSanitizer would fail every sanitized run that reads a JPEG 2000 series because of it.
extern "C" const char* __lsan_default_suppressions() { return "leak:libopenjp2.so\n"; }
#endif

Volume read_dicom_series(const std::string& directory, const ReadOptions& options) {
  return io::guarded(directory, [&] {
    return naming_the_referring_file(directory, "its slice file", [&] { return read_series(directory, options); });
  });
}

}  // namespace ve
