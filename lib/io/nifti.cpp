// NIfTI-1 and NIfTI-2 single-file images (.nii, .nii.gz). NIfTI's world is RAS; ours is LPS, so the first two
// rows of every affine change sign on the way in and out.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "io/volume_io.h"
#include "io/volume_io_detail.h"

namespace ve {

namespace {

using io::FileType;

constexpr std::size_t kNifti1HeaderSize = 348;
constexpr std::size_t kNifti2HeaderSize = 540;
// Extensions sit between the header and vox_offset; inside a gzip stream they must be inflated to be skipped,
// so a bound keeps a corrupt vox_offset from costing minutes.
constexpr std::uint64_t kMaxExtensionBytes = 64u << 20;

// The fields we use, widened to the NIfTI-2 types.
struct Header {
  int version = 1;
  std::array<int64_t, 8> dim{};
  std::array<double, 8> pixdim{};
  int datatype = 0;
  double vox_offset = 0;
  double scl_slope = 0, scl_inter = 0;
  int xyzt_units = 0;
  int qform_code = 0, sform_code = 0;
  double quatern_b = 0, quatern_c = 0, quatern_d = 0;
  double qoffset[3] = {0, 0, 0};
  double srow[3][4] = {};
};

template <class T>
T get(const std::byte* h, std::size_t offset, bool swap) {
  T v;
  std::memcpy(&v, h + offset, sizeof(T));
  if (swap && sizeof(T) > 1) {
    auto* b = reinterpret_cast<unsigned char*>(&v);
    std::reverse(b, b + sizeof(T));
  }
  return v;
}

template <class T>
void put(std::byte* h, std::size_t offset, T v) {
  std::memcpy(h + offset, &v, sizeof(T));
}

Header parse_nifti1(const std::byte* h, bool swap) {
  Header r;
  r.version = 1;
  for (int i = 0; i < 8; ++i) r.dim[i] = get<int16_t>(h, 40 + 2 * i, swap);
  r.datatype = get<int16_t>(h, 70, swap);
  for (int i = 0; i < 8; ++i) r.pixdim[i] = get<float>(h, 76 + 4 * i, swap);
  r.vox_offset = get<float>(h, 108, swap);
  r.scl_slope = get<float>(h, 112, swap);
  r.scl_inter = get<float>(h, 116, swap);
  r.xyzt_units = static_cast<unsigned char>(h[123]);
  r.qform_code = get<int16_t>(h, 252, swap);
  r.sform_code = get<int16_t>(h, 254, swap);
  r.quatern_b = get<float>(h, 256, swap);
  r.quatern_c = get<float>(h, 260, swap);
  r.quatern_d = get<float>(h, 264, swap);
  for (int i = 0; i < 3; ++i) r.qoffset[i] = get<float>(h, 268 + 4 * i, swap);
  for (int row = 0; row < 3; ++row)
    for (int c = 0; c < 4; ++c) r.srow[row][c] = get<float>(h, 280 + 16 * row + 4 * c, swap);
  return r;
}

Header parse_nifti2(const std::byte* h, bool swap) {
  Header r;
  r.version = 2;
  r.datatype = get<int16_t>(h, 12, swap);
  for (int i = 0; i < 8; ++i) r.dim[i] = get<int64_t>(h, 16 + 8 * i, swap);
  for (int i = 0; i < 8; ++i) r.pixdim[i] = get<double>(h, 104 + 8 * i, swap);
  r.vox_offset = static_cast<double>(get<int64_t>(h, 168, swap));
  r.scl_slope = get<double>(h, 176, swap);
  r.scl_inter = get<double>(h, 184, swap);
  r.qform_code = get<int32_t>(h, 344, swap);
  r.sform_code = get<int32_t>(h, 348, swap);
  r.quatern_b = get<double>(h, 352, swap);
  r.quatern_c = get<double>(h, 360, swap);
  r.quatern_d = get<double>(h, 368, swap);
  for (int i = 0; i < 3; ++i) r.qoffset[i] = get<double>(h, 376 + 8 * i, swap);
  for (int row = 0; row < 3; ++row)
    for (int c = 0; c < 4; ++c) r.srow[row][c] = get<double>(h, 400 + 32 * row + 8 * c, swap);
  r.xyzt_units = get<int32_t>(h, 500, swap);
  return r;
}

FileType file_type_of(int datatype, const std::string& path) {
  switch (datatype) {
    case 2: return FileType::UInt8;
    case 4: return FileType::Int16;
    case 8: return FileType::Int32;
    case 16: return FileType::Float32;
    case 64: return FileType::Float64;
    case 256: return FileType::Int8;
    case 512: return FileType::UInt16;
    case 768: return FileType::UInt32;
    case 1024: return FileType::Int64;
    case 1280: return FileType::UInt64;
    default: break;
  }
  const char* name = datatype == 1      ? " (binary)"
                     : datatype == 32   ? " (complex64)"
                     : datatype == 128  ? " (RGB)"
                     : datatype == 1536 ? " (float128)"
                     : datatype == 1792 ? " (complex128)"
                     : datatype == 2048 ? " (complex256)"
                     : datatype == 2304 ? " (RGBA)"
                                        : "";
  throw InputError(path, "unsupported NIfTI datatype " + std::to_string(datatype) + name);
}

int datatype_of(ScalarType t) {
  switch (t) {
    case ScalarType::UInt8: return 2;
    case ScalarType::Int8: return 256;
    case ScalarType::UInt16: return 512;
    case ScalarType::Int16: return 4;
    case ScalarType::Int32: return 8;
    case ScalarType::Float32: return 16;
    case ScalarType::Float64: return 64;
  }
  return 0;
}

// Millimetres per unit of the spatial code in xyzt_units; unknown (0) is taken as millimetres, as everyone does.
double unit_to_mm(int xyzt_units) {
  switch (xyzt_units & 7) {
    case 1: return 1000.0;
    case 3: return 0.001;
    default: return 1.0;
  }
}

Grid geometry(const Header& h, const std::string& path) {
  Grid g;
  for (int a = 0; a < 3; ++a) g.size[a] = h.dim[a + 1];
  const double unit = unit_to_mm(h.xyzt_units);
  Mat3 ras{};
  double offset[3] = {0, 0, 0};
  if (h.sform_code > 0) {
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) ras[r * 3 + c] = h.srow[r][c] * unit;
      offset[r] = h.srow[r][3] * unit;
    }
  } else if (h.qform_code > 0) {
    double b = h.quatern_b, c = h.quatern_c, d = h.quatern_d;
    double a = 1.0 - (b * b + c * c + d * d);
    // Rotations by 180 degrees have a = 0, but b, c, d rounded to the header's precision leave a residue whose
    // square root would tilt the axes by up to 1e-3; within a few epsilons it is taken as 0.
    const double tiny = 3.0 * (h.version == 1 ? std::numeric_limits<float>::epsilon() : std::numeric_limits<double>::epsilon());
    if (a < tiny) {
      const double n = std::sqrt(b * b + c * c + d * d);
      if (!(n > 0)) throw InputError(path, "invalid qform quaternion");
      b /= n, c /= n, d /= n, a = 0.0;
    } else {
      a = std::sqrt(a);
    }
    const double R[9] = {a * a + b * b - c * c - d * d, 2 * (b * c - a * d),           2 * (b * d + a * c),
                         2 * (b * c + a * d),           a * a + c * c - b * b - d * d, 2 * (c * d - a * b),
                         2 * (b * d - a * c),           2 * (c * d + a * b),           a * a + d * d - c * c - b * b};
    const double qfac = h.pixdim[0] < 0 ? -1.0 : 1.0;
    const double scale[3] = {h.pixdim[1] * unit, h.pixdim[2] * unit, h.pixdim[3] * unit * qfac};
    for (int r = 0; r < 3; ++r) {
      for (int col = 0; col < 3; ++col) ras[r * 3 + col] = R[r * 3 + col] * scale[col];
      offset[r] = h.qoffset[r] * unit;
    }
  } else {
    // Neither transform: NIfTI's "method 1", pixdim scaling in RAS about the first voxel.
    for (int a = 0; a < 3; ++a) ras[a * 4] = std::abs(h.pixdim[a + 1]) * unit;
  }
  Mat3 lps = ras;
  for (int c = 0; c < 3; ++c) lps[c] = -ras[c], lps[3 + c] = -ras[3 + c];
  g.origin = {-offset[0], -offset[1], offset[2]};
  io::set_axes_from_matrix(g, lps, path);
  return g;
}

// The extensions between the header and vox_offset: 4 bytes whose first says whether any follow, then each as
// esize (a multiple of 16 by the standard, not insisted on), ecode and esize - 8 bytes of data. `read` reads the
// next bytes of the file (through the inflater for .nii.gz) and counts them in `consumed`. An esize of 0 ends the
// list (padding up to vox_offset); one below 8 or reaching past vox_offset is a corrupt header.
template <class Read>
void read_extensions(const std::string& path, const ReadOptions& options, bool swap, std::uint64_t vox_offset,
                     std::uint64_t& consumed, Read&& read, std::vector<io::NiftiExtension>& out) {
  if (vox_offset < consumed + 4) return;
  std::byte extender[4];
  read(extender, 4);
  if (extender[0] == std::byte{0}) return;
  while (vox_offset - consumed >= 8) {
    std::byte head[8];
    read(head, 8);
    const auto esize = get<int32_t>(head, 0, swap);
    const auto ecode = get<int32_t>(head, 4, swap);
    if (esize == 0) return;
    if (esize < 8 || static_cast<std::uint64_t>(esize) - 8 > vox_offset - consumed)
      throw InputError(path, "corrupt header: an extension of esize " + std::to_string(esize) +
                                 " does not fit between the header and vox_offset " + std::to_string(vox_offset));
    const auto length = static_cast<std::uint64_t>(esize) - 8;
    const bool keep = length <= io::kMaxKeptNiftiExtension && length <= options.max_bytes;
    io::NiftiExtension e;
    e.code = ecode;
    // In chunks, so that what is held never runs ahead of what the file actually delivered.
    std::byte chunk[1 << 16];
    for (std::uint64_t left = length; left > 0;) {
      const auto n = static_cast<std::size_t>(std::min<std::uint64_t>(left, sizeof chunk));
      read(chunk, n);
      if (keep) e.data.append(reinterpret_cast<const char*>(chunk), n);
      left -= n;
    }
    if (keep) out.push_back(std::move(e));
  }
}

// Reads the extensions when `extensions` is given; otherwise they are skipped unparsed, as most readers do.
Volume read_nifti_impl(const std::string& path, const ReadOptions& options,
                       std::vector<io::NiftiExtension>* extensions) {
  io::InputFile file(path);
  unsigned char magic[2] = {0, 0};
  file.read_some(reinterpret_cast<std::byte*>(magic), 2);
  file.seek(0);
  const bool gz = magic[0] == 0x1f && magic[1] == 0x8b;
  std::unique_ptr<InflateStream> z;
  if (gz) z = std::make_unique<InflateStream>(file.reader(), path);
  std::uint64_t consumed = 0;
  const auto read_header = [&](std::byte* dst, std::size_t n) {
    if (gz) {
      z->read_exact(dst, n, "NIfTI header");
    } else {
      file.read_exact(dst, n, "NIfTI header");
    }
    consumed += n;
  };

  std::array<std::byte, kNifti2HeaderSize> raw{};
  read_header(raw.data(), 4);
  const auto size_le = get<int32_t>(raw.data(), 0, false);
  const auto size_be = get<int32_t>(raw.data(), 0, true);
  const bool native_is_little = std::endian::native == std::endian::little;
  bool swap = false;
  int version = 0;
  if (size_le == static_cast<int32_t>(kNifti1HeaderSize) || size_be == static_cast<int32_t>(kNifti1HeaderSize)) {
    version = 1;
    swap = (size_le == static_cast<int32_t>(kNifti1HeaderSize)) != native_is_little;
  } else if (size_le == static_cast<int32_t>(kNifti2HeaderSize) ||
             size_be == static_cast<int32_t>(kNifti2HeaderSize)) {
    version = 2;
    swap = (size_le == static_cast<int32_t>(kNifti2HeaderSize)) != native_is_little;
  } else {
    throw InputError(path, "not a NIfTI file (header size field is neither 348 nor 540)");
  }
  const std::size_t header_size = version == 1 ? kNifti1HeaderSize : kNifti2HeaderSize;
  read_header(raw.data() + 4, header_size - 4);

  Header h;
  if (version == 1) {
    const auto* m = reinterpret_cast<const char*>(raw.data() + 344);
    if (std::memcmp(m, "ni1", 4) == 0) throw InputError(path, "a NIfTI .hdr/.img pair header; give a single-file .nii");
    if (std::memcmp(m, "n+1", 4) != 0) throw InputError(path, "not a NIfTI-1 file (no n+1 magic; Analyze 7.5 is not read)");
    h = parse_nifti1(raw.data(), swap);
  } else {
    const auto* m = reinterpret_cast<const char*>(raw.data() + 4);
    if (std::memcmp(m, "ni2", 4) == 0) throw InputError(path, "a NIfTI .hdr/.img pair header; give a single-file .nii");
    if (std::memcmp(m, "n+2\0\r\n\032\n", 8) != 0) throw InputError(path, "not a NIfTI-2 file (bad magic)");
    h = parse_nifti2(raw.data(), swap);
  }

  const int64_t ndim = h.dim[0];
  if (ndim < 1 || ndim > 7) throw InputError(path, "corrupt header: dim[0] = " + std::to_string(ndim));
  if (ndim < 3) throw InputError(path, std::to_string(ndim) + "-D image: only 3-D volumes are read");
  for (int64_t a = 1; a <= ndim; ++a)
    if (h.dim[a] <= 0) throw InputError(path, "corrupt header: dim[" + std::to_string(a) + "] = " + std::to_string(h.dim[a]));
  int64_t extra = 1;
  for (int64_t a = 4; a <= ndim; ++a) {
    if (__builtin_mul_overflow(extra, h.dim[a], &extra)) throw InputError(path, "image sizes overflow");
  }
  if (extra != 1) throw InputError(path, std::to_string(ndim) + "-D image with " + std::to_string(extra) +
                                             " volumes: only 3-D volumes are read");

  const FileType type = file_type_of(h.datatype, path);
  Grid grid = geometry(h, path);
  const std::uint64_t bytes = io::checked_byte_count(grid.size, io::file_type_size(type), options.max_bytes, path);

  const double vo = h.vox_offset;
  if (!std::isfinite(vo) || vo != std::floor(vo) || vo < static_cast<double>(header_size) || vo > 9.0e15)
    throw InputError(path, "corrupt header: vox_offset " + std::to_string(vo));
  const auto vox_offset = static_cast<std::uint64_t>(vo);

  if (gz) {
    if (vox_offset - consumed > kMaxExtensionBytes)
      throw InputError(path, "vox_offset " + std::to_string(vox_offset) + " leaves implausibly large extensions");
    io::check_compressed_size(file.size(), vox_offset + bytes, path);
  }
  if (extensions) read_extensions(path, options, swap, vox_offset, consumed, read_header, *extensions);

  Volume v;
  if (gz) {
    // The header came through a small zlib stream; the voxels are inflated from the file's start in one go.
    z.reset();
    file.seek(0);
    v = io::inflate_voxels(file, vox_offset, "NIfTI extensions", type, swap != (std::endian::native == std::endian::big),
                           grid, options, path);
  } else {
    file.seek(vox_offset);
    io::RawSource source(file, bytes, true);
    v = io::decode_voxels(source, type, swap != (std::endian::native == std::endian::big), grid, options, path);
  }

  // Slope 0 (or NaN) means "no scaling" in NIfTI.
  if (std::isfinite(h.scl_slope) && h.scl_slope != 0.0) {
    const io::Rescale r{h.scl_slope, std::isfinite(h.scl_inter) ? h.scl_inter : 0.0};
    v = io::apply_rescale(std::move(v), std::span<const io::Rescale>(&r, 1), path);
  }
  return v;
}

// The rotation part of a qform: NIfTI keeps it as a unit quaternion, which needs a proper rotation, so the
// directions are made orthonormal (the sform keeps the exact, possibly sheared, matrix) and a reflection is
// moved into qfac.
void quaternion_of(const Mat3& ras_direction, double q[3], double& qfac) {
  double col[3][3];
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < 3; ++r) col[c][r] = ras_direction[r * 3 + c];
  auto dot = [](const double* x, const double* y) { return x[0] * y[0] + x[1] * y[1] + x[2] * y[2]; };
  auto normalise = [&](double* x) {
    const double n = std::sqrt(dot(x, x));
    for (int i = 0; i < 3; ++i) x[i] /= n;
  };
  normalise(col[0]);
  for (int i = 0; i < 3; ++i) col[1][i] -= dot(col[0], col[1]) * col[0][i];
  normalise(col[1]);
  const double d02 = dot(col[0], col[2]), d12 = dot(col[1], col[2]);
  for (int i = 0; i < 3; ++i) col[2][i] -= d02 * col[0][i] + d12 * col[1][i];
  normalise(col[2]);
  const double cross[3] = {col[0][1] * col[1][2] - col[0][2] * col[1][1], col[0][2] * col[1][0] - col[0][0] * col[1][2],
                           col[0][0] * col[1][1] - col[0][1] * col[1][0]};
  qfac = dot(cross, col[2]) < 0 ? -1.0 : 1.0;
  for (int i = 0; i < 3; ++i) col[2][i] *= qfac;
  const auto R = [&](int r, int c) { return col[c][r]; };
  double a, b, c, d;
  const double trace = R(0, 0) + R(1, 1) + R(2, 2);
  if (trace > 0) {
    a = 0.5 * std::sqrt(1.0 + trace);
    b = (R(2, 1) - R(1, 2)) / (4 * a);
    c = (R(0, 2) - R(2, 0)) / (4 * a);
    d = (R(1, 0) - R(0, 1)) / (4 * a);
  } else if (R(0, 0) >= R(1, 1) && R(0, 0) >= R(2, 2)) {
    b = 0.5 * std::sqrt(1.0 + R(0, 0) - R(1, 1) - R(2, 2));
    a = (R(2, 1) - R(1, 2)) / (4 * b);
    c = (R(0, 1) + R(1, 0)) / (4 * b);
    d = (R(0, 2) + R(2, 0)) / (4 * b);
  } else if (R(1, 1) >= R(2, 2)) {
    c = 0.5 * std::sqrt(1.0 + R(1, 1) - R(0, 0) - R(2, 2));
    a = (R(0, 2) - R(2, 0)) / (4 * c);
    b = (R(0, 1) + R(1, 0)) / (4 * c);
    d = (R(1, 2) + R(2, 1)) / (4 * c);
  } else {
    d = 0.5 * std::sqrt(1.0 + R(2, 2) - R(0, 0) - R(1, 1));
    a = (R(1, 0) - R(0, 1)) / (4 * d);
    b = (R(0, 2) + R(2, 0)) / (4 * d);
    c = (R(1, 2) + R(2, 1)) / (4 * d);
  }
  // NIfTI stores only b, c, d and recovers a >= 0.
  if (a < 0) b = -b, c = -c, d = -d;
  q[0] = b, q[1] = c, q[2] = d;
}

}  // namespace

Volume read_nifti(const std::string& path, const ReadOptions& options) {
  return io::guarded(path, [&] { return read_nifti_impl(path, options, nullptr); });
}

namespace io {

NiftiContents read_nifti_contents(const std::string& path, const ReadOptions& options) {
  return guarded(path, [&] {
    NiftiContents c;
    c.volume = read_nifti_impl(path, options, &c.extensions);
    return c;
  });
}

void write_nifti(const Volume& v, const std::string& path, bool gzip) {
  check_writable(v, path);
  const Grid& g = v.grid();
  for (int a = 0; a < 3; ++a)
    if (g.size[a] > std::numeric_limits<int16_t>::max())
      throw InputError(path, "axis of " + std::to_string(g.size[a]) + " voxels is too long for NIfTI-1");

  // 348 bytes of header and 4 bytes of "no extensions".
  std::array<std::byte, 352> h{};
  std::byte* p = h.data();
  put<int32_t>(p, 0, 348);
  put<char>(p, 38, 'r');  // "regular", as Analyze readers expect
  const int16_t dims[8] = {3, static_cast<int16_t>(g.size[0]), static_cast<int16_t>(g.size[1]),
                           static_cast<int16_t>(g.size[2]), 1, 1, 1, 1};
  for (int i = 0; i < 8; ++i) put<int16_t>(p, 40 + 2 * i, dims[i]);
  put<int16_t>(p, 70, static_cast<int16_t>(datatype_of(v.type())));
  put<int16_t>(p, 72, static_cast<int16_t>(8 * scalar_size(v.type())));

  Mat3 ras_dir = g.direction;
  for (int c = 0; c < 3; ++c) ras_dir[c] = -ras_dir[c], ras_dir[3 + c] = -ras_dir[3 + c];
  const double ras_origin[3] = {-g.origin[0], -g.origin[1], g.origin[2]};
  double q[3], qfac;
  quaternion_of(ras_dir, q, qfac);

  const float pixdim[8] = {static_cast<float>(qfac), static_cast<float>(g.spacing[0]), static_cast<float>(g.spacing[1]),
                           static_cast<float>(g.spacing[2]), 1, 1, 1, 1};
  for (int i = 0; i < 8; ++i) put<float>(p, 76 + 4 * i, pixdim[i]);
  put<float>(p, 108, 352.0f);
  put<float>(p, 112, 1.0f);  // scl_slope
  put<float>(p, 116, 0.0f);  // scl_inter
  p[123] = std::byte{2};     // millimetres
  const char descrip[] = "virtual endoscopy volume_io";
  std::memcpy(p + 148, descrip, sizeof(descrip));
  put<int16_t>(p, 252, 1);  // qform_code: scanner
  put<int16_t>(p, 254, 1);  // sform_code: scanner
  for (int i = 0; i < 3; ++i) put<float>(p, 256 + 4 * i, static_cast<float>(q[i]));
  for (int i = 0; i < 3; ++i) put<float>(p, 268 + 4 * i, static_cast<float>(ras_origin[i]));
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) put<float>(p, 280 + 16 * r + 4 * c, static_cast<float>(ras_dir[r * 3 + c] * g.spacing[c]));
    put<float>(p, 280 + 16 * r + 12, static_cast<float>(ras_origin[r]));
  }
  std::memcpy(p + 344, "n+1", 4);

  OutputFile out(path);
  if (gzip) {
    DeflateStream z(out.writer(), DeflateFormat::Gzip, 1);
    z.write(h.data(), h.size());
    z.write(v.bytes(), v.byte_size());
    z.finish();
  } else {
    out.write(h.data(), h.size());
    out.write(v.bytes(), v.byte_size());
  }
  out.commit();
}

}  // namespace io
}  // namespace ve
