// vecompare: compares two images, or two frame sequences, with OpenImageIO idiff's metrics, thresholds and
// exit codes, plus SSIM, depth and object-id modes, JSON/CSV reports, difference pictures and contact sheets.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <new>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "io/atomic_file.h"
#include "compare/contact_sheet.h"
#include "core/error.h"
#include "compare/image_compare.h"
#include "io/image_io.h"
#include "core/interrupt.h"
#include "core/progress.h"

namespace fs = std::filesystem;

namespace {

constexpr const char* kName = "vecompare";

constexpr const char* kDescription = R"(Compares image A with image B, or every frame of two sequences.

Numbers and verdicts are OpenImageIO idiff's, so a pair gives the same numbers and exit code as
`idiff -v` with the same thresholds: over every channel of every pixel (alpha is compared as a channel
like any other; PNG and TIFF colour is associated with its alpha on reading, as OpenImageIO does),
mean_error = mean |A-B|, rms_error, psnr = 20 log10(peak / rms) with peak 1 (or the largest |value| when
larger), max_error and where; a pixel warns or fails when any channel differs by more than the threshold.
Verdict, in idiff's order: OK when at most --allowfailures pixels fail; else FAILURE when more than
--failpercent of the pixels fail or max_error > --hardfail; else WARNING when more than --warnpercent warn or
max_error > --hardwarn; else OK. (idiff 2.4 does this too: with no failing pixel the pair passes whatever
the warnings.) idiff's single-dash spellings (-fail 0.01, -o diff.png, ...) are accepted.
SSIM (not in idiff): luminance 0.2126 R + 0.7152 G + 0.0722 B (channel 0 of grey images), 7x7 box window,
sample covariances, K1 0.01, K2 0.03, range 1, mean over windows inside the image.

Sequences: A and B both folders (frames matched by file name) or both patterns such as out/frame_%04d.png
(matched by number). A table, one row a frame; the exit code is the worst frame's. If B is a folder and A a
file, B/<A's file name> is compared (idiff 2.4 refuses the folder with exit 4).

Images of different sizes or channel counts are compared as idiff compares them: each image lies at its
data window (the pixel origin OpenEXR and some other formats record), the pair is compared over the union
of the two windows and of their channels, a pixel or channel one image lacks reads as 0, and the
percentages are of A's pixel count (so they pass 100% when A is the smaller). Such a pair usually fails
(exit 2), and the JSON report says "size_mismatch": true. --strict-size refuses it instead, with exit 3.

Exit codes (idiff's): 0 OK, 1 warning, 2 failure (also a wrong command line, so it never passes; idiff
itself exits 1 there), 3 different size or channel count, only with --strict-size, 4 a file missing or
unreadable (also a damaged file that idiff reads as black), 130 interrupted.)";

struct Options {
  std::string a, b;
  ve::CompareOptions cmp;
  bool exact = false;
  double depth_tolerance = -1;
  bool abs = false;
  double scale = 0;  // 0: automatic for pictures, 1 for raw differences
  std::string diff, json, csv, sheet;
  int sheet_frames = 4;
  int sheet_width = 192;
  bool no_ssim = false;
  bool quiet = false;
};

// std::cout's default 6 significant digits, as idiff prints, with its spelling of non-finite values.
std::string g6(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

std::string g3(double v) {
  if (!std::isfinite(v)) return g6(v);
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

std::string full(double v) {
  if (!std::isfinite(v)) return g6(v);
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

std::string shortest(float v) {
  if (!std::isfinite(v)) return g6(v);
  char buf[32];
  auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

std::string lower_ext(const std::string& path) {
  std::string e = fs::path(path).extension().string();
  for (char& ch : e) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return e;
}

bool is_float_format(const std::string& path) {
  const std::string e = lower_ext(path);
  return e == ".exr" || e == ".hdr" || e == ".pfm";
}

void write_text(const std::string& path, const std::string& text) {
  if (path == "-") {
    std::cout << text << std::flush;
    return;
  }
  ve::write_file_atomically(path, text);
}

struct Pair {
  ve::StoredImage a, b;
};

// Both files at once: decoding dominates, and the two are independent.
Pair read_pair(const std::string& pa, const std::string& pb) {
  Pair p;
  std::exception_ptr error_b;
  std::thread reader([&] {
    try {
      p.b = ve::StoredImage::read(pb);
    } catch (...) {
      error_b = std::current_exception();
    }
  });
  try {
    p.a = ve::StoredImage::read(pa);
  } catch (...) {
    reader.join();
    throw;
  }
  reader.join();
  if (error_b) std::rethrow_exception(error_b);
  return p;
}

std::string size_text(const ve::ImageWindow& w) {
  std::string text = std::to_string(w.width) + " x " + std::to_string(w.height);
  if (w.x != 0 || w.y != 0) text += " at (" + std::to_string(w.x) + ", " + std::to_string(w.y) + ")";
  return text + " with " + std::to_string(w.channels) + (w.channels == 1 ? " channel" : " channels");
}

std::string size_mismatch_text(const std::string& pa, const ve::ImageWindow& a, const std::string& pb,
                               const ve::ImageWindow& b) {
  return pa + " is " + size_text(a) + " but " + pb + " is " + size_text(b) + " (--strict-size)";
}

void write_difference(const std::string& path, const ve::CompareMetrics& m, const Options& o) {
  if (is_float_format(path)) {
    ve::Image raw;
    raw.width = m.width;
    raw.height = m.height;
    raw.channels = m.channels;
    raw.pixels = m.signed_difference;
    const float scale = o.scale > 0 ? static_cast<float>(o.scale) : 1.0f;
    for (float& v : raw.pixels) v = (o.abs ? std::abs(v) : v) * scale;
    ve::write_image(path, raw, ve::PixelFormat::Float32);
  } else {
    ve::write_image(path, ve::difference_picture(m, o.scale), ve::PixelFormat::UInt8);
  }
}

void print_report(const std::string& pa, const std::string& pb, const Pair& p, const ve::CompareMetrics& m,
                  const Options& o) {
  std::ostringstream out;
  out << "Comparing \"" << pa << "\" and \"" << pb << "\"\n";
  out << "  " << m.width << " x " << m.height;
  if (m.origin_x != 0 || m.origin_y != 0) out << " at (" << m.origin_x << ", " << m.origin_y << ")";
  out << ", " << m.channels << (m.channels == 1 ? " channel\n" : " channels\n");
  if (m.size_mismatch)
    out << "  sizes differ: A " << size_text(m.a_window) << ", B " << size_text(m.b_window)
        << "; compared over their union as idiff does, missing pixels and channels as 0, percentages of A's pixels\n";
  out << "  Mean error = " << g6(m.mean_error) << "\n";
  out << "  RMS error = " << g6(m.rms_error) << "\n";
  out << "  Peak SNR = " << g6(m.psnr) << "\n";
  out << "  Max error  = " << g6(m.max_error);
  if (m.max_error != 0) {
    out << " @ (" << m.max_error_x << ", " << m.max_error_y << ", "
        << ve::compared_channel_name(p.a, p.b, m.max_error_channel) << ")  values are ";
    // Each image's own channels, 0 where it has no pixel, as idiff prints them.
    for (int c = 0; c < p.a.channels(); ++c)
      out << (c ? ", " : "") << shortest(p.a.value_or_zero(m.max_error_x, m.max_error_y, c));
    out << " vs ";
    for (int c = 0; c < p.b.channels(); ++c)
      out << (c ? ", " : "") << shortest(p.b.value_or_zero(m.max_error_x, m.max_error_y, c));
  }
  out << "\n";
  out << "  " << m.warn_pixels << " pixels (" << g3(m.warn_percent) << "%) over " << shortest(m.warn_threshold) << "\n";
  out << "  " << m.fail_pixels << " pixels (" << g3(m.fail_percent) << "%) over " << shortest(m.fail_threshold) << "\n";
  if (o.cmp.mode != ve::CompareMode::Numeric || m.nonfinite_mismatch_pixels > 0)
    out << "  " << m.nonfinite_mismatch_pixels << " pixels finite in one image and not in the other\n";
  if (!std::isnan(m.ssim)) out << "  SSIM = " << g6(m.ssim) << " (luminance, 7x7 box window)\n";
  if (p.a.subimages() > 1 || p.b.subimages() > 1)
    out << "Only compared the first subimage (of " << p.a.subimages() << " and " << p.b.subimages()
        << ", respectively)\n";  // idiff's words
  const char* verdict = m.status == ve::CompareStatus::Ok        ? "PASS"
                        : m.status == ve::CompareStatus::Warning ? "WARNING"
                                                                 : "FAILURE";
  out << verdict << "\n";
  std::cout << out.str() << std::flush;
}

std::string csv_quote(const std::string& s) {
  std::string r = "\"";
  for (char ch : s) r += ch == '"' ? std::string("\"\"") : std::string(1, ch);
  return r + "\"";
}

int compare_pair(std::string pa, std::string pb, const Options& o) {
  {
    std::error_code ec;
    if (fs::is_directory(pb, ec) && !fs::is_directory(pa, ec)) pb = (fs::path(pb) / fs::path(pa).filename()).string();
  }
  for (const std::string* out : {&o.diff, &o.json, &o.csv, &o.sheet})
    if (!out->empty() && *out != "-") ve::refuse_overwriting_inputs(*out, {pa, pb});

  Pair p;
  try {
    p = read_pair(pa, pb);
  } catch (const ve::InputError& e) {
    std::fprintf(stderr, "%s: %s\n", kName, e.what());
    return static_cast<int>(ve::CompareStatus::FileError);
  }
  ve::CompareOptions cmp = o.cmp;
  cmp.want_magnitude = !o.sheet.empty() || (!o.diff.empty() && !is_float_format(o.diff));
  cmp.want_signed = !o.diff.empty() && is_float_format(o.diff);
  ve::CompareMetrics m;
  try {
    m = ve::compare_images(p.a, p.b, cmp);
  } catch (const ve::InputError& e) {  // data windows too far apart to compare
    std::fprintf(stderr, "%s: %s and %s: %s\n", kName, pa.c_str(), pb.c_str(), e.what());
    return static_cast<int>(ve::CompareStatus::FileError);
  }
  if (m.status == ve::CompareStatus::SizeMismatch) {
    std::fprintf(stderr, "%s: %s\n", kName, size_mismatch_text(pa, m.a_window, pb, m.b_window).c_str());
    if (!o.json.empty()) {
      nlohmann::json j = ve::metrics_to_json(m);
      j["a"] = pa;
      j["b"] = pb;
      write_text(o.json, j.dump(2) + "\n");
    }
    return static_cast<int>(m.status);
  }
  if (!o.quiet) print_report(pa, pb, p, m, o);
  if (!o.diff.empty()) write_difference(o.diff, m, o);
  nlohmann::json j = ve::metrics_to_json(m, ve::compared_channel_name(p.a, p.b, m.max_error_channel));
  j["a"] = pa;
  j["b"] = pb;
  if (!o.json.empty()) write_text(o.json, j.dump(2) + "\n");
  if (!o.csv.empty()) {
    std::string csv =
        "a,b,result,mean_error,rms_error,psnr,max_error,max_error_x,max_error_y,max_error_channel,"
        "warn_pixels,warn_percent,fail_pixels,fail_percent,ssim\n";
    csv += csv_quote(pa) + "," + csv_quote(pb) + "," + ve::status_name(m.status) + "," + full(m.mean_error) + "," +
           full(m.rms_error) + "," + full(m.psnr) + "," + full(m.max_error) + "," + std::to_string(m.max_error_x) +
           "," + std::to_string(m.max_error_y) + "," + std::to_string(m.max_error_channel) + "," +
           std::to_string(m.warn_pixels) + "," + full(m.warn_percent) + "," + std::to_string(m.fail_pixels) + "," +
           full(m.fail_percent) + "," + full(m.ssim) + "\n";
    write_text(o.csv, csv);
  }
  if (!o.sheet.empty()) {
    const ve::Image sheet = ve::make_contact_sheet({p.a.to_image(), p.b.to_image(), ve::difference_picture(m, o.scale)},
                                                   3, o.sheet_width, {"A", "B", "DIFF MAX " + g6(m.max_error)});
    ve::write_image(o.sheet, sheet, ve::PixelFormat::UInt8);
  }
  return static_cast<int>(m.status);
}

struct FrameResult {
  ve::FramePair frame;
  ve::CompareMetrics metrics;
  std::string channel_name;
  std::string error;  // for file errors and size mismatches
};

// Worse first: by verdict, then by failing pixels, then by RMS error.
bool worse(const FrameResult& x, const FrameResult& y) {
  if (x.metrics.status != y.metrics.status) return x.metrics.status > y.metrics.status;
  if (x.metrics.fail_pixels != y.metrics.fail_pixels) return x.metrics.fail_pixels > y.metrics.fail_pixels;
  return x.metrics.rms_error > y.metrics.rms_error;
}

std::string pad(std::string s, std::size_t width) {
  if (s.size() < width) s.append(width - s.size(), ' ');
  return s;
}

int compare_sequence(const Options& o) {
  const std::vector<ve::FramePair> frames = ve::match_frames(o.a, o.b);
  if (frames.empty()) {
    std::fprintf(stderr, "%s: %s: no image frames found (nor in %s)\n", kName, o.a.c_str(), o.b.c_str());
    return static_cast<int>(ve::CompareStatus::FileError);
  }
  for (const std::string* out : {&o.json, &o.csv, &o.sheet})
    if (!out->empty() && *out != "-")
      for (const auto& f : frames) ve::refuse_overwriting_inputs(*out, {f.a, f.b});
  if (!o.diff.empty()) {
    std::error_code ec;
    fs::create_directories(o.diff, ec);
    if (ec) throw ve::InputError(o.diff, "cannot create the folder for difference pictures: " + ec.message());
  }

  std::size_t name_width = 5;
  for (const auto& f : frames) name_width = std::max(name_width, f.name.size());
  if (!o.quiet)
    std::cout << pad("frame", name_width)
              << "  result         mean_error   rms_error    psnr         max_error    "
                 "fail%        ssim\n";

  std::vector<FrameResult> results;
  ve::Progress progress("comparing frames", static_cast<int64_t>(frames.size()));
  for (const auto& f : frames) {
    ve::check_interrupted();
    FrameResult r;
    r.frame = f;
    if (f.a.empty() || f.b.empty()) {
      r.metrics.status = ve::CompareStatus::FileError;
      r.error = (f.a.empty() ? "missing in " + o.a : "missing in " + o.b);
    } else {
      try {
        const Pair p = read_pair(f.a, f.b);
        ve::CompareOptions cmp = o.cmp;
        cmp.want_magnitude = !o.diff.empty();
        r.metrics = ve::compare_images(p.a, p.b, cmp);
        r.channel_name = ve::compared_channel_name(p.a, p.b, r.metrics.max_error_channel);
        if (r.metrics.status == ve::CompareStatus::SizeMismatch)
          r.error = size_mismatch_text(f.a, r.metrics.a_window, f.b, r.metrics.b_window);
        if (!o.diff.empty() && r.metrics.status != ve::CompareStatus::SizeMismatch)
          ve::write_image((fs::path(o.diff) / (fs::path(f.name).stem().string() + ".png")).string(),
                          ve::difference_picture(r.metrics, o.scale), ve::PixelFormat::UInt8);
        r.metrics.difference_magnitude = {};
      } catch (const ve::InputError& e) {
        r.metrics.status = ve::CompareStatus::FileError;
        r.error = e.what();
      }
    }
    if (!o.quiet) {
      std::ostringstream line;
      line << pad(f.name, name_width) << "  " << pad(ve::status_name(r.metrics.status), 13);
      if (r.error.empty()) {
        line << "  " << pad(g6(r.metrics.mean_error), 11) << "  " << pad(g6(r.metrics.rms_error), 11) << "  "
             << pad(g6(r.metrics.psnr), 11) << "  " << pad(g6(r.metrics.max_error), 11) << "  "
             << pad(g3(r.metrics.fail_percent), 11) << "  " << g6(r.metrics.ssim);
      } else {
        line << "  " << r.error;
      }
      std::cout << line.str() << "\n" << std::flush;
    }
    results.push_back(std::move(r));
    progress.update(static_cast<int64_t>(results.size()));
  }

  int counts[5] = {0, 0, 0, 0, 0};
  ve::CompareStatus worst = ve::CompareStatus::Ok;
  for (const auto& r : results) {
    ++counts[static_cast<int>(r.metrics.status)];
    worst = std::max(worst, r.metrics.status);
  }
  if (!o.quiet)
    std::cout << results.size() << " frames: " << counts[0] << " ok, " << counts[1] << " warning, " << counts[2]
              << " failure, " << counts[3] << " size mismatch, " << counts[4]
              << " file error; worst: " << ve::status_name(worst) << "\n";

  if (!o.json.empty()) {
    nlohmann::json j;
    j["a"] = o.a;
    j["b"] = o.b;
    j["result"] = ve::status_name(worst);
    j["counts"] = {{"ok", counts[0]},
                   {"warning", counts[1]},
                   {"failure", counts[2]},
                   {"size_mismatch", counts[3]},
                   {"file_error", counts[4]}};
    j["frames"] = nlohmann::json::array();
    for (const auto& r : results) {
      nlohmann::json f = ve::metrics_to_json(r.metrics, r.channel_name);
      if (r.metrics.status == ve::CompareStatus::FileError) f = {{"result", "file_error"}};
      f["frame"] = r.frame.name;
      f["a"] = r.frame.a;
      f["b"] = r.frame.b;
      if (!r.error.empty()) f["error"] = r.error;
      j["frames"].push_back(std::move(f));
    }
    write_text(o.json, j.dump(2) + "\n");
  }
  if (!o.csv.empty()) {
    std::string csv =
        "frame,a,b,result,mean_error,rms_error,psnr,max_error,max_error_x,max_error_y,"
        "max_error_channel,warn_pixels,warn_percent,fail_pixels,fail_percent,ssim,error\n";
    for (const auto& r : results) {
      const auto& m = r.metrics;
      csv += csv_quote(r.frame.name) + "," + csv_quote(r.frame.a) + "," + csv_quote(r.frame.b) + "," +
             ve::status_name(m.status) + ",";
      if (r.error.empty())
        csv += full(m.mean_error) + "," + full(m.rms_error) + "," + full(m.psnr) + "," + full(m.max_error) + "," +
               std::to_string(m.max_error_x) + "," + std::to_string(m.max_error_y) + "," +
               std::to_string(m.max_error_channel) + "," + std::to_string(m.warn_pixels) + "," + full(m.warn_percent) +
               "," + std::to_string(m.fail_pixels) + "," + full(m.fail_percent) + "," + full(m.ssim) + ",";
      else
        csv += ",,,,,,,,,,,,";
      csv += csv_quote(r.error) + "\n";
    }
    write_text(o.csv, csv);
  }
  if (!o.sheet.empty()) {
    std::vector<const FrameResult*> comparable;
    for (const auto& r : results)
      if (r.error.empty()) comparable.push_back(&r);
    std::stable_sort(comparable.begin(), comparable.end(),
                     [](const FrameResult* x, const FrameResult* y) { return worse(*x, *y); });
    if (comparable.size() > static_cast<std::size_t>(o.sheet_frames))
      comparable.resize(static_cast<std::size_t>(o.sheet_frames));
    std::vector<ve::Image> tiles;
    std::vector<std::string> captions;
    // Read again rather than keep every frame: only the few worst are drawn.
    for (const FrameResult* r : comparable) {
      const Pair p = read_pair(r->frame.a, r->frame.b);
      ve::CompareOptions cmp = o.cmp;
      cmp.want_magnitude = true;
      cmp.ssim = false;
      const ve::CompareMetrics m = ve::compare_images(p.a, p.b, cmp);
      tiles.push_back(p.a.to_image());
      tiles.push_back(p.b.to_image());
      tiles.push_back(ve::difference_picture(m, o.scale));
      captions.push_back(r->frame.name);
      captions.push_back(std::string(ve::status_name(m.status)));
      captions.push_back("MAX " + g6(m.max_error) + " RMS " + g6(m.rms_error));
    }
    if (tiles.empty()) {
      std::fprintf(stderr, "%s: %s: no frame could be compared, so no contact sheet\n", kName, o.sheet.c_str());
    } else {
      ve::write_image(o.sheet, ve::make_contact_sheet(tiles, 3, o.sheet_width, captions), ve::PixelFormat::UInt8);
    }
  }
  return static_cast<int>(worst);
}

int run(Options o) {
  if (o.exact && o.depth_tolerance >= 0) throw ve::UsageError("--exact and --depth-tolerance-mm exclude each other");
  if (o.exact) o.cmp.mode = ve::CompareMode::Exact;
  if (o.depth_tolerance >= 0) {
    o.cmp.mode = ve::CompareMode::Depth;
    o.cmp.depth_tolerance = static_cast<float>(o.depth_tolerance);
  }
  o.cmp.ssim = !o.no_ssim;
  std::error_code ec;
  const bool dirs = fs::is_directory(o.a, ec) && fs::is_directory(o.b, ec);
  const bool patterns = ve::looks_like_frame_pattern(o.a) && ve::looks_like_frame_pattern(o.b) && !fs::exists(o.a, ec);
  if (dirs || patterns) return compare_sequence(o);
  if (ve::looks_like_frame_pattern(o.a) != ve::looks_like_frame_pattern(o.b) && !fs::exists(o.a, ec) &&
      !fs::exists(o.b, ec))
    throw ve::UsageError("a sequence needs two frame patterns (or two folders)");
  return compare_pair(o.a, o.b, o);
}

// idiff writes its long options with one dash; CLI11 would read "-fail" as -f -a -i -l.
std::vector<std::string> accept_idiff_spellings(int argc, char** argv) {
  static const char* const kLong[] = {"fail",          "failrelative", "failpercent",  "hardfail",
                                      "allowfailures", "warn",         "warnrelative", "warnpercent",
                                      "hardwarn",      "abs",          "scale"};
  std::vector<std::string> args;
  for (int i = 0; i < argc; ++i) {
    std::string s = argv[i];
    if (i > 0 && s.size() > 2 && s[0] == '-' && s[1] != '-')
      for (const char* name : kLong)
        if (s.substr(1) == name) s = "-" + s;
    args.push_back(std::move(s));
  }
  return args;
}

}  // namespace

int main(int argc, char** argv) {
  const std::vector<std::string> args = accept_idiff_spellings(argc, argv);
  std::vector<char*> argp;
  for (const auto& s : args) argp.push_back(const_cast<char*>(s.c_str()));

  CLI::App app(kDescription, kName);
  app.set_version_flag("--version", std::string(VE_VERSION));
  Options o;
  app.add_option("A", o.a, "First image, folder or frame pattern")->required();
  app.add_option("B", o.b, "Second image, folder or frame pattern")->required();
  auto* t = app.add_option_group("Thresholds (idiff's names and defaults)");
  t->add_option("--fail", o.cmp.fail, "Failure threshold on |A-B|")->default_val(1e-6f)->default_str("1e-06");
  t->add_option("--failrelative", o.cmp.fail_relative, "Also require |A-B| / mean(|A|,|B|) above this to fail");
  t->add_option("--failpercent", o.cmp.fail_percent, "Allow this percentage of pixels to fail (a warning)");
  t->add_option("--hardfail", o.cmp.hard_fail, "Fail if any one value differs by more than this")->default_str("inf");
  t->add_option("--allowfailures", o.cmp.allow_failures, "OK if at most this many pixels fail, by any amount")
      ->check(CLI::NonNegativeNumber);
  t->add_option("--warn", o.cmp.warn, "Warning threshold on |A-B|")->default_str("1e-06");
  t->add_option("--warnrelative", o.cmp.warn_relative, "Also require the relative difference above this to warn");
  t->add_option("--warnpercent", o.cmp.warn_percent, "Allow this percentage of pixels to warn");
  t->add_option("--hardwarn", o.cmp.hard_warn, "Warn if any one value differs by more than this")->default_str("inf");
  auto* modes = app.add_option_group("Modes");
  modes
      ->add_option("--depth-tolerance-mm", o.depth_tolerance,
                   "Depth images: fail where |A-B| > D; inf (or NaN, no hit) matches only inf or NaN, so a pixel "
                   "hit in one image and not the other fails")
      ->check(CLI::NonNegativeNumber);
  modes->add_flag("--exact", o.exact, "Object-id images: any difference fails; no allowances");
  modes->add_flag("--no-ssim", o.no_ssim, "Skip SSIM");
  modes->add_flag("--strict-size", o.cmp.strict_size,
                  "Refuse (exit 3) a pair of different sizes, data windows or channel counts, rather than compare it "
                  "over the union of the two as idiff does");
  auto* outs = app.add_option_group("Outputs");
  outs->add_option("-o,--diff", o.diff,
                   "Difference picture: heat map of the largest channel difference (PNG and the like); a float "
                   "format (.exr, .hdr, .pfm) gets idiff's raw A-B instead. For sequences: a folder, one PNG a "
                   "frame");
  outs->add_flag("--abs", o.abs, "Raw difference images hold |A-B| rather than A-B");
  outs->add_option("--scale", o.scale,
                   "Multiply differences by this in difference images (default: heat maps span the largest "
                   "difference; raw differences 1)")
      ->check(CLI::PositiveNumber);
  outs->add_option("--json", o.json, "Write the metrics as JSON (per frame for sequences); - for stdout");
  outs->add_option("--csv", o.csv, "Write the metrics as CSV, one row a frame; - for stdout");
  outs->add_option("--sheet", o.sheet, "Contact sheet: A, B and difference of the worst frames");
  outs->add_option("--sheet-frames", o.sheet_frames, "Frames on the contact sheet")
      ->default_val(4)
      ->check(CLI::PositiveNumber);
  outs->add_option("--sheet-width", o.sheet_width, "Width of one contact sheet tile in pixels")
      ->default_val(192)
      ->check(CLI::Range(16, 4096));
  app.add_flag("-q,--quiet", o.quiet, "Print nothing but errors");
  bool verbose = false;
  app.add_flag("-v", verbose, "Verbose (accepted for idiff compatibility: the report is always printed)");

  try {
    app.parse(static_cast<int>(argp.size()), argp.data());
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help, --version
    std::fprintf(stderr, "%s: %s\n", kName, e.what());
    return ve::kExitUsage;
  }
  ve::install_interrupt_handlers();
  try {
    return run(o);
  } catch (const ve::UsageError& e) {
    std::fprintf(stderr, "%s: %s\n", kName, e.what());
    return ve::kExitUsage;
  } catch (const ve::Interrupted&) {
    std::fprintf(stderr, "%s: interrupted; completed outputs were kept\n", kName);
    return ve::kExitInterrupted;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "%s: out of memory\n", kName);
    return static_cast<int>(ve::CompareStatus::FileError);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s\n", kName, e.what());
    return static_cast<int>(ve::CompareStatus::FileError);
  }
}
