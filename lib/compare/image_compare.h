// Numeric comparison of two images with OpenImageIO idiff's definitions, plus SSIM, depth and id-image modes.
//
// Definitions (idiff's, so the same pair gives the same numbers), over every channel of every pixel:
//   error e = |a - b| computed in float; mean_error = sum(e) / (pixels * channels);
//   rms_error = sqrt(sum(e^2) / (pixels * channels)); psnr = 20 log10(peak / rms_error), where peak is 1 or the
//   largest |value| met in either image if that is larger (HDR images); max_error is the largest e, at the first
//   pixel in scan order (row by row, channel by channel) that reaches it.
//   A pixel warns / fails when any of its channels has e > threshold (and, when a relative threshold is set,
//   e / mean(|a|, |b|) > that too). warn_percent and fail_percent are 100 * count / pixels.
//   NaN matches NaN and Inf matches Inf. The first value that is non-finite in one image and not (or NaN
//   against Inf) makes max_error infinite at that place and is otherwise left out, as idiff does; the modes
//   below count such pixels properly.
// Verdict, in idiff's order: ok when fail_pixels <= allow_failures; else failure when fail_pixels exceed
// fail_percent of the pixels or max_error > hard_fail; else warning when warn_pixels exceed warn_percent of the
// pixels or max_error > hard_warn; else ok. (So with allow_failures 0 a pair with no failing pixel is ok even
// when pixels exceed the warning threshold: warnings need fail_percent, hard limits or allow_failures in play.)
//
// Images of different sizes or channel counts (idiff's rule, from ImageBufAlgo::compare): each image lies at
// its data window (the pixel origin a file such as OpenEXR records; 0, 0 for most formats), the pair is compared
// over the union of the two windows and over as many channels as the image with more has, and a pixel outside an
// image's window or a channel beyond its count reads as 0. Every metric, SSIM and the difference outputs included,
// is taken over that union; max_error_x / y are in the files' own pixel coordinates, and warn_percent and
// fail_percent (and so the percentages of the verdict) are taken of A's pixel count, as idiff does, so they can
// pass 100 when A is the smaller. CompareOptions::strict_size refuses such a pair instead (status SizeMismatch).
//
// SSIM (not part of idiff): on luminance Y = 0.2126 R + 0.7152 G + 0.0722 B of the first three channels as
// stored (channel 0 for one- or two-channel images; alpha never enters), a 7 x 7 box window with sample
// (N - 1) covariances, K1 = 0.01, K2 = 0.03, dynamic range 1, averaged over every window position that lies
// inside the image (the window shrinks to the image on smaller images). That is the definition of
// scikit-image's structural_similarity(win_size=7, data_range=1) applied to Y. Non-finite samples count as 0.
#pragma once
#include <cstdint>
#include <limits>
#include <memory>
#include <nlohmann/json_fwd.hpp>
#include <string>
#include <vector>

#include "io/image_io.h"

namespace ve {

// idiff's exit codes, in order of severity.
enum class CompareStatus : int { Ok = 0, Warning = 1, Failure = 2, SizeMismatch = 3, FileError = 4 };
const char* status_name(CompareStatus s);  // "ok", "warning", "failure", "size_mismatch", "file_error"

enum class CompareMode {
  Numeric,  // idiff's rules
  Depth,    // float depth: |a - b| > depth_tolerance fails; non-finite (no hit) matches only non-finite
  Exact,    // object ids: any difference fails, every threshold and allowance is zero
};

struct CompareOptions {
  float fail = 1e-6f;
  float fail_relative = 0.0f;
  float fail_percent = 0.0f;
  float hard_fail = std::numeric_limits<float>::infinity();
  int allow_failures = 0;
  float warn = 1e-6f;
  float warn_relative = 0.0f;
  float warn_percent = 0.0f;
  float hard_warn = std::numeric_limits<float>::infinity();
  CompareMode mode = CompareMode::Numeric;
  float depth_tolerance = 0.0f;  // Depth mode: replaces fail and warn
  bool ssim = true;
  bool want_magnitude = false;  // fill CompareMetrics::difference_magnitude
  bool want_signed = false;     // fill CompareMetrics::signed_difference
  bool strict_size = false;     // refuse a pair whose windows or channel counts differ (status SizeMismatch)
};

// Where an image's pixels lie (its data window) and how many channels it has.
struct ImageWindow {
  int x = 0, y = 0, width = 0, height = 0, channels = 0;
  bool operator==(const ImageWindow&) const = default;
};

struct CompareMetrics {
  // The window compared: the union of A's and B's, with the larger channel count. The difference buffers below
  // have its size, with (origin_x, origin_y) at their first pixel.
  int width = 0, height = 0, channels = 0;
  int origin_x = 0, origin_y = 0;
  ImageWindow a_window, b_window;
  bool size_mismatch = false;   // the windows or the channel counts differ
  // What warn_percent, fail_percent and the verdict's percentages are of: A's pixel count, idiff's npels (at
  // least 1).
  int64_t percent_of_pixels = 0;
  double mean_error = 0, rms_error = 0, psnr = 0, max_error = 0;
  int max_error_x = 0, max_error_y = 0, max_error_channel = 0;
  int64_t warn_pixels = 0, fail_pixels = 0;
  double warn_percent = 0, fail_percent = 0;
  double ssim = std::numeric_limits<double>::quiet_NaN();  // NaN when not computed (depth mode, or switched off)
  int64_t nonfinite_mismatch_pixels = 0;                   // finite in one image and not in the other
  CompareStatus status = CompareStatus::Ok;
  // The thresholds the verdict used (after the mode applied its own).
  float fail_threshold = 0, warn_threshold = 0;
  // With want_magnitude: per pixel, the largest |a - b| over its channels (+inf where a non-finite value meets
  // a finite one). With want_signed: a - b per channel, interleaved (0 where non-finite values match).
  std::vector<float> difference_magnitude;
  std::vector<float> signed_difference;
};

// An image as its file stores it (8 or 16 bit, half or float), so that comparing a pair reads and converts
// each sample once and holds no float copy; other sample types are converted to float on reading. Values seen through
// it are exactly the ones read_image() returns.
class StoredImage {
 public:
  enum class Type { UInt8, UInt16, Half, Float32 };
  static StoredImage read(const std::string& path);  // throws InputError(path, problem)
  // A view: `image` must outlive it. Its first pixel lies at (origin_x, origin_y).
  static StoredImage wrap(const Image& image, int origin_x = 0, int origin_y = 0);

  int width() const { return width_; }
  int height() const { return height_; }
  int channels() const { return channels_; }
  int origin_x() const { return origin_x_; }  // the data window's first pixel, in the file's pixel coordinates
  int origin_y() const { return origin_y_; }
  ImageWindow window() const { return {origin_x_, origin_y_, width_, height_, channels_}; }
  Type type() const { return type_; }
  const void* data() const { return data_; }
  const std::vector<std::string>& channel_names() const { return channel_names_; }
  int subimages() const { return subimages_; }  // in the file; only the first is read and compared, as by idiff
  std::string channel_name(int c) const;
  float value(int x, int y, int c) const;  // x, y from the window's first pixel
  // As idiff reads a pixel: at file coordinates (x, y), 0 outside the window or beyond the last channel.
  float value_or_zero(int x, int y, int c) const;
  // The same pixels, in the same sample type, over `window`: zeros where this image has no pixel or channel.
  StoredImage padded_to(const ImageWindow& window) const;
  Image to_image() const;

 private:
  int width_ = 0, height_ = 0, channels_ = 0;
  int origin_x_ = 0, origin_y_ = 0;
  int subimages_ = 1;
  Type type_ = Type::Float32;
  std::vector<std::string> channel_names_;
  std::shared_ptr<unsigned char[]> owned_;
  const void* data_ = nullptr;
};

// Compares a pair over the union of their windows (see the top of this file); with options.strict_size, a pair
// whose windows or channel counts differ gets status SizeMismatch and no metrics. Uses up to two threads for
// large images.
CompareMetrics compare_images(const StoredImage& a, const StoredImage& b, const CompareOptions& options);
CompareMetrics compare_images(const Image& a, const Image& b, const CompareOptions& options);

// idiff's name for channel c of a compared pair: A's when A has that channel, else B's.
std::string compared_channel_name(const StoredImage& a, const StoredImage& b, int c);

// The verdict from counts, in idiff's order (see the top of this file).
CompareStatus verdict(const CompareMetrics& m, const CompareOptions& options);

// A picture of the difference for people: heat_color(scale * magnitude) per pixel, 8-bit-ready RGB in [0,1].
// scale <= 0 picks 1 / max finite magnitude (or 1 when there is no difference). Non-finite magnitudes show at
// the top of the ramp.
Image difference_picture(const CompareMetrics& m, double scale);

// Mean SSIM of two single-channel images (see the top of this file), exposed for tests.
double ssim_luminance(const std::vector<float>& a, const std::vector<float>& b, int width, int height);

// The report of one comparison: mean_error, rms_error, psnr, max_error, max_error_pixel [x, y],
// max_error_channel (index) and max_error_channel_name, warn_pixels, warn_percent, fail_pixels, fail_percent,
// ssim, nonfinite_mismatch_pixels, width, height, channels and origin [x, y] of the compared window,
// size_mismatch, a_window and b_window ({x, y, width, height, channels}), fail_threshold, warn_threshold and
// result (status_name). Infinite or undefined numbers (psnr of identical images, ssim when off) are null.
nlohmann::json metrics_to_json(const CompareMetrics& m, const std::string& max_error_channel_name = "");

// Frame sequences: `a` and `b` both folders (frames matched by file name; names starting with '.' and files
// that are not images by extension are skipped) or both printf patterns with one %d or %0Nd in the file name
// (frames matched by number). One entry per frame found on either side, in name or number order; `a` or `b`
// is empty where that side lacks the frame. Throws UsageError for any other pairing, InputError when a folder
// cannot be listed.
struct FramePair {
  std::string name;  // the file name on A's side (B's when A lacks it)
  std::string a, b;
};
bool looks_like_frame_pattern(const std::string& path);
std::vector<FramePair> match_frames(const std::string& a, const std::string& b);

}  // namespace ve
