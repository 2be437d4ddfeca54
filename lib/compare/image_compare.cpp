#include "compare/image_compare.h"

#include <OpenImageIO/imageio.h>
#include <sys/mman.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstddef>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <filesystem>
#include <iterator>
#include <map>
#include <nlohmann/json.hpp>
#include <thread>
#include <type_traits>

#include "core/colormap.h"
#include "compare/samples.h"
#include "core/error.h"

namespace ve {

using namespace compare_internal;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr int kSsimWindow = 7;
constexpr double kSsimK1 = 0.01, kSsimK2 = 0.03;
constexpr float kLumaR = 0.2126f, kLumaG = 0.7152f, kLumaB = 0.0722f;

template <class T>
struct Sampler {
  const T* data;
  const float* table;
  float operator()(std::size_t i) const {
    if constexpr (std::is_same_v<T, float>) {
      return data[i];
    } else if constexpr (std::is_same_v<T, Half>) {
      return table[data[i].bits];
    } else {
      return table[data[i]];
    }
  }
};

// Sliding 7 x 7 box sums of Y, Y^2 and the cross product, fed one row at a time; every window that has all its
// rows adds its SSIM to `sum`.
class SsimWindows {
 public:
  SsimWindows(int width, int height) : w_(width), s_(std::max(1, std::min({kSsimWindow, width, height}))) {
    const std::size_t w = static_cast<std::size_t>(w_);
    for (auto& col : cols_) col.assign(w, 0.0);
    ring_a_.assign(w * static_cast<std::size_t>(s_), 0.0f);
    ring_b_.assign(w * static_cast<std::size_t>(s_), 0.0f);
    const double n = static_cast<double>(s_) * s_;
    inv_n_ = 1.0 / n;
    cov_norm_ = n > 1 ? n / (n - 1) : 1.0;
  }

  int window() const { return s_; }

  void push(const float* la, const float* lb) {
    const std::size_t w = static_cast<std::size_t>(w_);
    float* ra = &ring_a_[(rows_ % static_cast<std::size_t>(s_)) * w];
    float* rb = &ring_b_[(rows_ % static_cast<std::size_t>(s_)) * w];
    if (rows_ >= static_cast<std::size_t>(s_)) {
      for (std::size_t x = 0; x < w; ++x) {
        const double a = ra[x], b = rb[x];
        cols_[0][x] -= a;
        cols_[1][x] -= b;
        cols_[2][x] -= a * a;
        cols_[3][x] -= b * b;
        cols_[4][x] -= a * b;
      }
    }
    for (std::size_t x = 0; x < w; ++x) {
      const double a = la[x], b = lb[x];
      ra[x] = la[x];
      rb[x] = lb[x];
      cols_[0][x] += a;
      cols_[1][x] += b;
      cols_[2][x] += a * a;
      cols_[3][x] += b * b;
      cols_[4][x] += a * b;
    }
    ++rows_;
    if (rows_ >= static_cast<std::size_t>(s_)) slide();
  }

  double sum = 0.0;
  int64_t count = 0;

 private:
  void slide() {
    const double c1 = kSsimK1 * kSsimK1, c2 = kSsimK2 * kSsimK2;
    std::array<double, 5> acc{};
    for (int x = 0; x < s_; ++x)
      for (int q = 0; q < 5; ++q) acc[q] += cols_[q][static_cast<std::size_t>(x)];
    for (int x0 = 0;; ++x0) {
      const double ua = acc[0] * inv_n_, ub = acc[1] * inv_n_;
      const double va = cov_norm_ * (acc[2] * inv_n_ - ua * ua);
      const double vb = cov_norm_ * (acc[3] * inv_n_ - ub * ub);
      const double vab = cov_norm_ * (acc[4] * inv_n_ - ua * ub);
      sum += ((2 * ua * ub + c1) * (2 * vab + c2)) / ((ua * ua + ub * ub + c1) * (va + vb + c2));
      ++count;
      if (x0 + s_ >= w_) break;
      const std::size_t in = static_cast<std::size_t>(x0 + s_), out = static_cast<std::size_t>(x0);
      for (int q = 0; q < 5; ++q) acc[q] += cols_[q][in] - cols_[q][out];
    }
  }

  int w_, s_;
  double inv_n_ = 1, cov_norm_ = 1;
  std::array<std::vector<double>, 5> cols_;
  std::vector<float> ring_a_, ring_b_;
  std::size_t rows_ = 0;
};

struct Tally {
  double sum_e = 0, sum_e2 = 0;
  float peak = 1.0f;
  double max_error = 0;
  int max_x = 0, max_y = 0, max_c = 0;
  int64_t warn = 0, fail = 0, nonfinite = 0;
  double ssim_sum = 0;
  int64_t ssim_count = 0;
};

struct Thresholds {
  double fail, warn, fail_rel, warn_rel;
  CompareMode mode;
};

template <class TA, class TB>
struct Kernel {
  Sampler<TA> a;
  Sampler<TB> b;
  int width, height, channels;
  Thresholds th;
  bool ssim;
  float* magnitude;  // may be null
  float* signed_diff;

  static constexpr bool kMayBeNonFinite =
      std::is_same_v<TA, float> || std::is_same_v<TB, float> || std::is_same_v<TA, Half> || std::is_same_v<TB, Half>;

  bool matching_nonfinite(float av, float bv) const {
    switch (th.mode) {
      case CompareMode::Numeric: return std::isnan(av) == std::isnan(bv) && std::isinf(av) == std::isinf(bv);
      case CompareMode::Depth: return !std::isfinite(av) && !std::isfinite(bv);
      case CompareMode::Exact: return av == bv || (std::isnan(av) && std::isnan(bv));
    }
    return false;
  }

  void luminance_row(int y, float* la, float* lb) const {
    const std::size_t nc = static_cast<std::size_t>(channels);
    const std::size_t row = static_cast<std::size_t>(y) * static_cast<std::size_t>(width) * nc;
    for (int x = 0; x < width; ++x) {
      const std::size_t p = row + static_cast<std::size_t>(x) * nc;
      la[x] = luma(a, p);
      lb[x] = luma(b, p);
    }
  }

  template <class S>
  float luma(const S& s, std::size_t p) const {
    float y = channels >= 3 ? kLumaR * s(p) + kLumaG * s(p + 1) + kLumaB * s(p + 2) : s(p);
    if constexpr (kMayBeNonFinite) {
      if (!std::isfinite(y)) y = 0.0f;
    }
    return y;
  }

  // idiff's per-value rule, including its order-dependent treatment of the first non-finite mismatch.
  void metrics_row(int y, Tally& t, bool& saw_nonfinite) const {
    const std::size_t nc = static_cast<std::size_t>(channels);
    const std::size_t row = static_cast<std::size_t>(y) * static_cast<std::size_t>(width) * nc;
    double row_e = 0, row_e2 = 0;
    for (int x = 0; x < width; ++x) {
      const std::size_t p = row + static_cast<std::size_t>(x) * nc;
      bool warned = false, failed = false, mismatch = false;
      float mag = 0.0f;
      for (int c = 0; c < channels; ++c) {
        const float av = a(p + static_cast<std::size_t>(c)), bv = b(p + static_cast<std::size_t>(c));
        if (signed_diff) signed_diff[p + static_cast<std::size_t>(c)] = 0.0f;
        if constexpr (kMayBeNonFinite) {
          if (!std::isfinite(av) || !std::isfinite(bv)) {
            if (matching_nonfinite(av, bv)) continue;
            mismatch = true;
            mag = std::numeric_limits<float>::infinity();
            if (signed_diff) signed_diff[p + static_cast<std::size_t>(c)] = av - bv;
            if (th.mode != CompareMode::Numeric) {
              warned = failed = true;
              if (std::isfinite(t.max_error)) set_max(t, kInf, x, y, c);
              continue;
            }
            saw_nonfinite = true;
            if (std::isfinite(t.max_error)) {
              set_max(t, kInf, x, y, c);
              continue;
            }
          }
        }
        const float aabs = std::abs(av), babs = std::abs(bv);
        const float meanabs = static_cast<float>(aabs * (1.0 - 0.5) + babs * 0.5);
        const float maxabs = std::max(aabs, babs);
        t.peak = std::max(t.peak, maxabs);
        const double f = std::abs(av - bv);
        row_e += f;
        row_e2 += f * f;
        if (signed_diff) signed_diff[p + static_cast<std::size_t>(c)] = av - bv;
        if (!(static_cast<float>(f) <= mag)) mag = static_cast<float>(f);
        if (!(f <= t.max_error)) set_max(t, f, x, y, c);
        if (!warned || !failed) {
          const double rel = meanabs > 0.0f ? f / meanabs : 0.0;
          if (!warned && !(f <= th.warn) && !(rel <= th.warn_rel)) warned = true;
          if (!failed && !(f <= th.fail) && !(rel <= th.fail_rel)) failed = true;
        }
      }
      t.warn += warned;
      t.fail += failed;
      t.nonfinite += mismatch;
      if (magnitude)
        magnitude[static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x)] = mag;
    }
    t.sum_e += row_e;
    t.sum_e2 += row_e2;
  }

  static void set_max(Tally& t, double f, int x, int y, int c) {
    t.max_error = f;
    t.max_x = x;
    t.max_y = y;
    t.max_c = c;
  }

  // Metrics over rows [y0, y1); SSIM over the windows whose top row is in [y0, y1).
  Tally band(int y0, int y1, bool& saw_nonfinite) const {
    Tally t;
    std::vector<float> la, lb;
    std::unique_ptr<SsimWindows> windows;
    int ssim_end = y0;
    if (ssim) {
      windows = std::make_unique<SsimWindows>(width, height);
      la.resize(static_cast<std::size_t>(width));
      lb.resize(static_cast<std::size_t>(width));
      const int s = windows->window();
      ssim_end = std::min(height, std::min(y1, height - s + 1) + s - 1);
      if (y0 > height - s) ssim_end = y0;  // no window starts here
    }
    for (int y = y0; y < std::max(y1, ssim_end); ++y) {
      if (y < y1) metrics_row(y, t, saw_nonfinite);
      if (y < ssim_end) {
        luminance_row(y, la.data(), lb.data());
        windows->push(la.data(), lb.data());
      }
    }
    if (windows) {
      t.ssim_sum = windows->sum;
      t.ssim_count = windows->count;
    }
    return t;
  }
};

void merge(Tally& into, const Tally& later) {
  into.sum_e += later.sum_e;
  into.sum_e2 += later.sum_e2;
  into.peak = std::max(into.peak, later.peak);
  if (later.max_error > into.max_error) {
    into.max_error = later.max_error;
    into.max_x = later.max_x;
    into.max_y = later.max_y;
    into.max_c = later.max_c;
  }
  into.warn += later.warn;
  into.fail += later.fail;
  into.nonfinite += later.nonfinite;
  into.ssim_sum += later.ssim_sum;
  into.ssim_count += later.ssim_count;
}

template <class TA, class TB>
Tally run(const Kernel<TA, TB>& k) {
  const int64_t values = static_cast<int64_t>(k.width) * k.height * k.channels;
  const bool split =
      values >= (int64_t{1} << 18) && k.height >= 4 * kSsimWindow && std::thread::hardware_concurrency() > 1;
  bool saw0 = false;
  if (!split) return k.band(0, k.height, saw0);
  const int mid = k.height / 2;
  bool saw1 = false;
  Tally lower;
  std::exception_ptr worker_error;
  std::thread worker([&] {
    try {
      lower = k.band(mid, k.height, saw1);
    } catch (...) {
      worker_error = std::current_exception();
    }
  });
  Tally upper;
  try {
    upper = k.band(0, mid, saw0);
  } catch (...) {
    worker.join();
    throw;
  }
  worker.join();
  if (worker_error) std::rethrow_exception(worker_error);
  // idiff's handling of a non-finite mismatch depends on everything before it in scan order.
  if (k.th.mode == CompareMode::Numeric && (saw0 || saw1)) {
    bool saw = false;
    return k.band(0, k.height, saw);
  }
  merge(upper, lower);
  return upper;
}

template <class TA, class TB>
Tally dispatch_b(const StoredImage& A, const StoredImage& B, Sampler<TA> sa, const Thresholds& th, bool ssim,
                 float* mag, float* sgn) {
  const Sampler<TB> sb{static_cast<const TB*>(B.data()), to_float_table<TB>()};
  const Kernel<TA, TB> k{sa, sb, A.width(), A.height(), A.channels(), th, ssim, mag, sgn};
  return run(k);
}

template <class TA>
Tally dispatch_a(const StoredImage& A, const StoredImage& B, const Thresholds& th, bool ssim, float* mag, float* sgn) {
  const Sampler<TA> sa{static_cast<const TA*>(A.data()), to_float_table<TA>()};
  switch (B.type()) {
    case StoredImage::Type::UInt8: return dispatch_b<TA, uint8_t>(A, B, sa, th, ssim, mag, sgn);
    case StoredImage::Type::UInt16: return dispatch_b<TA, uint16_t>(A, B, sa, th, ssim, mag, sgn);
    case StoredImage::Type::Half: return dispatch_b<TA, Half>(A, B, sa, th, ssim, mag, sgn);
    case StoredImage::Type::Float32: break;
  }
  return dispatch_b<TA, float>(A, B, sa, th, ssim, mag, sgn);
}

}  // namespace

const char* status_name(CompareStatus s) {
  switch (s) {
    case CompareStatus::Ok: return "ok";
    case CompareStatus::Warning: return "warning";
    case CompareStatus::Failure: return "failure";
    case CompareStatus::SizeMismatch: return "size_mismatch";
    case CompareStatus::FileError: return "file_error";
  }
  return "unknown";
}

CompareStatus verdict(const CompareMetrics& m, const CompareOptions& o) {
  if (m.status == CompareStatus::SizeMismatch || m.status == CompareStatus::FileError) return m.status;
  const double pixels = std::max<double>(1.0, static_cast<double>(m.percent_of_pixels));
  const int allow = o.mode == CompareMode::Exact ? 0 : o.allow_failures;
  const double fail_percent = o.mode == CompareMode::Exact ? 0.0 : o.fail_percent;
  const double hard_fail = o.mode == CompareMode::Exact ? kInf : o.hard_fail;
  if (m.fail_pixels <= static_cast<int64_t>(allow)) return CompareStatus::Ok;
  if (static_cast<double>(m.fail_pixels) > fail_percent / 100.0 * pixels || m.max_error > hard_fail)
    return CompareStatus::Failure;
  if (static_cast<double>(m.warn_pixels) > o.warn_percent / 100.0 * pixels || m.max_error > o.hard_warn)
    return CompareStatus::Warning;
  return CompareStatus::Ok;
}

namespace {

// The window idiff compares: the union of the two data windows, with the larger channel count.
ImageWindow union_window(const ImageWindow& a, const ImageWindow& b) {
  const int64_t x0 = std::min(a.x, b.x), y0 = std::min(a.y, b.y);
  const int64_t x1 = std::max(int64_t{a.x} + a.width, int64_t{b.x} + b.width);
  const int64_t y1 = std::max(int64_t{a.y} + a.height, int64_t{b.y} + b.height);
  // Data windows far apart would make a union of billions of empty pixels to scan.
  constexpr int64_t kMaxUnionPixels = int64_t{1} << 30;
  if (x1 - x0 > std::numeric_limits<int>::max() || y1 - y0 > std::numeric_limits<int>::max() ||
      (x1 - x0) * (y1 - y0) > kMaxUnionPixels)
    throw InputError("", "the union of the two images' data windows, " + std::to_string(x1 - x0) + " x " +
                             std::to_string(y1 - y0) + " pixels, is too large to compare (more than 2^30 pixels)");
  return {static_cast<int>(x0), static_cast<int>(y0), static_cast<int>(x1 - x0), static_cast<int>(y1 - y0),
          std::max(a.channels, b.channels)};
}

}  // namespace

std::string compared_channel_name(const StoredImage& a, const StoredImage& b, int c) {
  if (c < a.channels()) return a.channel_name(c);
  if (c < b.channels()) return b.channel_name(c);
  return "channel " + std::to_string(c);
}

CompareMetrics compare_images(const StoredImage& A_given, const StoredImage& B_given, const CompareOptions& o) {
  CompareMetrics m;
  m.a_window = A_given.window();
  m.b_window = B_given.window();
  m.size_mismatch = m.a_window != m.b_window;
  m.percent_of_pixels = static_cast<int64_t>(A_given.width()) * A_given.height();
  const ImageWindow u = m.size_mismatch ? union_window(m.a_window, m.b_window) : m.a_window;
  m.width = u.width;
  m.height = u.height;
  m.channels = u.channels;
  m.origin_x = u.x;
  m.origin_y = u.y;
  if (m.size_mismatch && o.strict_size) {
    m.status = CompareStatus::SizeMismatch;
    return m;
  }
  // A pair that differs is compared as idiff does, over the union with zeros; padding both images to it keeps one
  // kernel, and the pair of the same window (the usual case, and the large one) pays nothing for it.
  StoredImage A_padded, B_padded;
  if (m.size_mismatch) {
    A_padded = A_given.padded_to(u);
    B_padded = B_given.padded_to(u);
  }
  const StoredImage& A = m.size_mismatch ? A_padded : A_given;
  const StoredImage& B = m.size_mismatch ? B_padded : B_given;
  Thresholds th{o.fail, o.warn, o.fail_relative, o.warn_relative, o.mode};
  if (o.mode == CompareMode::Depth) th = {o.depth_tolerance, o.depth_tolerance, 0.0, 0.0, o.mode};
  if (o.mode == CompareMode::Exact) th = {0.0, 0.0, 0.0, 0.0, o.mode};
  // Thresholds are floats in idiff and compared against double errors; keep that rounding.
  m.fail_threshold = static_cast<float>(th.fail);
  m.warn_threshold = static_cast<float>(th.warn);
  th.fail = m.fail_threshold;
  th.warn = m.warn_threshold;
  th.fail_rel = static_cast<float>(th.fail_rel);
  th.warn_rel = static_cast<float>(th.warn_rel);

  const std::size_t pixels = static_cast<std::size_t>(A.width()) * static_cast<std::size_t>(A.height());
  if (o.want_magnitude) m.difference_magnitude.resize(pixels);
  if (o.want_signed) m.signed_difference.resize(pixels * static_cast<std::size_t>(A.channels()));
  float* mag = o.want_magnitude ? m.difference_magnitude.data() : nullptr;
  float* sgn = o.want_signed ? m.signed_difference.data() : nullptr;
  const bool ssim = o.ssim && o.mode != CompareMode::Depth;

  Tally t;
  switch (A.type()) {
    case StoredImage::Type::UInt8: t = dispatch_a<uint8_t>(A, B, th, ssim, mag, sgn); break;
    case StoredImage::Type::UInt16: t = dispatch_a<uint16_t>(A, B, th, ssim, mag, sgn); break;
    case StoredImage::Type::Half: t = dispatch_a<Half>(A, B, th, ssim, mag, sgn); break;
    case StoredImage::Type::Float32: t = dispatch_a<float>(A, B, th, ssim, mag, sgn); break;
  }

  const double values = static_cast<double>(pixels) * A.channels();
  const double npels = std::max<double>(1.0, static_cast<double>(m.percent_of_pixels));
  m.mean_error = t.sum_e / values;
  m.rms_error = std::sqrt(t.sum_e2 / values);
  m.psnr = 20.0 * std::log10(t.peak / m.rms_error);
  m.max_error = t.max_error;
  m.max_error_x = t.max_x + u.x;
  m.max_error_y = t.max_y + u.y;
  m.max_error_channel = t.max_c;
  m.warn_pixels = t.warn;
  m.fail_pixels = t.fail;
  m.nonfinite_mismatch_pixels = t.nonfinite;
  m.warn_percent = 100.0 * static_cast<double>(t.warn) / npels;
  m.fail_percent = 100.0 * static_cast<double>(t.fail) / npels;
  if (ssim && t.ssim_count > 0) m.ssim = t.ssim_sum / static_cast<double>(t.ssim_count);
  m.status = verdict(m, o);
  return m;
}

CompareMetrics compare_images(const Image& a, const Image& b, const CompareOptions& options) {
  return compare_images(StoredImage::wrap(a), StoredImage::wrap(b), options);
}

double ssim_luminance(const std::vector<float>& a, const std::vector<float>& b, int width, int height) {
  if (width <= 0 || height <= 0) return std::numeric_limits<double>::quiet_NaN();
  SsimWindows windows(width, height);
  for (int y = 0; y < height; ++y) {
    const std::size_t row = static_cast<std::size_t>(y) * static_cast<std::size_t>(width);
    windows.push(&a[row], &b[row]);
  }
  return windows.count > 0 ? windows.sum / static_cast<double>(windows.count)
                           : std::numeric_limits<double>::quiet_NaN();
}

Image difference_picture(const CompareMetrics& m, double scale) {
  Image out;
  out.width = m.width;
  out.height = m.height;
  out.channels = 3;
  const std::size_t n = static_cast<std::size_t>(m.width) * static_cast<std::size_t>(m.height);
  if (m.difference_magnitude.size() != n) return out;
  if (!(scale > 0)) {
    float top = 0.0f;
    for (float v : m.difference_magnitude)
      if (std::isfinite(v) && v > top) top = v;
    scale = top > 0.0f ? 1.0 / top : 1.0;
  }
  out.pixels.resize(n * 3);
  for (std::size_t i = 0; i < n; ++i) {
    const float v = m.difference_magnitude[i];
    const auto rgb = heat_color(std::isfinite(v) ? v * scale : 1.0);
    for (std::size_t c = 0; c < 3; ++c) out.pixels[i * 3 + c] = rgb[c] / 255.0f;
  }
  return out;
}

}  // namespace ve
