// Sequences for vecompare: frames of two folders matched by name, of two printf patterns by number, and the
// metrics as JSON.
#include <cmath>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "compare/image_compare.h"
#include "core/error.h"

namespace ve {

namespace {

namespace fs = std::filesystem;

nlohmann::json number_or_null(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

bool has_image_extension(const fs::path& p) {
  static const char* const kExtensions[] = {".png", ".tif", ".tiff", ".exr", ".jpg",  ".jpeg", ".hdr",  ".tga",
                                            ".bmp", ".dpx", ".pfm",  ".ppm", ".pgm",  ".pnm",  ".webp", ".sgi",
                                            ".rgb", ".cin", ".psd",  ".dds", ".fits", ".jp2",  ".j2k",  ".iff"};
  std::string ext = p.extension().string();
  for (char& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  for (const char* e : kExtensions)
    if (ext == e) return true;
  return false;
}

std::vector<std::string> list_images(const std::string& dir) {
  std::vector<std::string> names;
  std::error_code ec;
  fs::directory_iterator it(dir, ec);
  if (ec) throw InputError(dir, "cannot list the folder: " + ec.message());
  for (const auto& entry : it) {
    const std::string name = entry.path().filename().string();
    if (name.empty() || name[0] == '.') continue;
    std::error_code ec2;
    if (!entry.is_regular_file(ec2) || !has_image_extension(entry.path())) continue;
    names.push_back(name);
  }
  std::sort(names.begin(), names.end());
  return names;
}

struct Pattern {
  std::string dir, prefix, suffix;
  int width = 0;  // the N of %0Nd; 0 for %d
  bool zero = false;
};

// Finds the single %d / %0Nd in the file-name part; false when there is none.
bool parse_pattern(const std::string& path, Pattern& out) {
  const fs::path p(path);
  const std::string name = p.filename().string();
  std::size_t at = std::string::npos;
  std::size_t end = 0;
  for (std::size_t i = 0; i < name.size(); ++i) {
    if (name[i] != '%') continue;
    if (i + 1 < name.size() && name[i + 1] == '%') {
      ++i;
      continue;
    }
    std::size_t j = i + 1;
    while (j < name.size() && std::isdigit(static_cast<unsigned char>(name[j]))) ++j;
    if (j < name.size() && name[j] == 'd') {
      if (at != std::string::npos) return false;  // two numbers: not a frame pattern we handle
      at = i;
      end = j + 1;
      i = j;
    }
  }
  if (at == std::string::npos) return false;
  auto unescape = [](std::string s) {
    std::string r;
    for (std::size_t i = 0; i < s.size(); ++i) {
      if (s[i] == '%' && i + 1 < s.size() && s[i + 1] == '%') ++i;
      r += s[i];
    }
    return r;
  };
  const std::string spec = name.substr(at + 1, end - at - 2);
  out.dir = p.parent_path().string();
  out.prefix = unescape(name.substr(0, at));
  out.suffix = unescape(name.substr(end));
  out.zero = !spec.empty() && spec[0] == '0';
  out.width = spec.empty() ? 0 : std::stoi(spec);
  return true;
}

std::string format_frame(const Pattern& p, long long index) {
  std::string digits = std::to_string(index);
  if (static_cast<int>(digits.size()) < p.width)
    digits.insert(0, static_cast<std::size_t>(p.width) - digits.size(), p.zero ? '0' : ' ');
  return p.prefix + digits + p.suffix;
}

std::map<long long, std::string> pattern_frames(const std::string& pattern) {
  Pattern p;
  parse_pattern(pattern, p);
  const std::string dir = p.dir.empty() ? "." : p.dir;
  std::map<long long, std::string> frames;
  std::error_code ec;
  fs::directory_iterator it(dir, ec);
  if (ec) throw InputError(dir, "cannot list the folder: " + ec.message());
  for (const auto& entry : it) {
    const std::string name = entry.path().filename().string();
    if (name.size() <= p.prefix.size() + p.suffix.size()) continue;
    if (name.compare(0, p.prefix.size(), p.prefix) != 0) continue;
    if (name.compare(name.size() - p.suffix.size(), p.suffix.size(), p.suffix) != 0) continue;
    std::string digits = name.substr(p.prefix.size(), name.size() - p.prefix.size() - p.suffix.size());
    std::size_t lead = 0;
    while (lead < digits.size() && digits[lead] == ' ') ++lead;
    if (lead == digits.size() || digits.size() - lead > 15) continue;
    if (!std::all_of(digits.begin() + static_cast<std::ptrdiff_t>(lead), digits.end(),
                     [](char ch) { return std::isdigit(static_cast<unsigned char>(ch)); }))
      continue;
    const long long index = std::stoll(digits.substr(lead));
    // Only names the pattern itself would produce, so frame_1.png and frame_0001.png are not both frame 1.
    if (format_frame(p, index) != name) continue;
    frames[index] = (fs::path(p.dir) / name).string();
  }
  return frames;
}

bool is_directory(const std::string& path) {
  std::error_code ec;
  return fs::is_directory(path, ec);
}

}  // namespace

nlohmann::json metrics_to_json(const CompareMetrics& m, const std::string& max_error_channel_name) {
  const auto window_json = [](const ImageWindow& w) {
    return nlohmann::json{{"x", w.x}, {"y", w.y}, {"width", w.width}, {"height", w.height}, {"channels", w.channels}};
  };
  nlohmann::json j;
  j["width"] = m.width;
  j["height"] = m.height;
  j["channels"] = m.channels;
  j["origin"] = {m.origin_x, m.origin_y};
  j["size_mismatch"] = m.size_mismatch;
  j["a_window"] = window_json(m.a_window);
  j["b_window"] = window_json(m.b_window);
  j["result"] = status_name(m.status);
  if (m.status == CompareStatus::SizeMismatch || m.status == CompareStatus::FileError) return j;
  j["mean_error"] = number_or_null(m.mean_error);
  j["rms_error"] = number_or_null(m.rms_error);
  j["psnr"] = number_or_null(m.psnr);
  j["max_error"] = number_or_null(m.max_error);
  j["max_error_pixel"] = {m.max_error_x, m.max_error_y};
  j["max_error_channel"] = m.max_error_channel;
  if (!max_error_channel_name.empty()) j["max_error_channel_name"] = max_error_channel_name;
  j["warn_pixels"] = m.warn_pixels;
  j["warn_percent"] = m.warn_percent;
  j["fail_pixels"] = m.fail_pixels;
  j["fail_percent"] = m.fail_percent;
  j["ssim"] = number_or_null(m.ssim);
  j["nonfinite_mismatch_pixels"] = m.nonfinite_mismatch_pixels;
  j["warn_threshold"] = m.warn_threshold;
  j["fail_threshold"] = m.fail_threshold;
  return j;
}

bool looks_like_frame_pattern(const std::string& path) {
  Pattern p;
  return parse_pattern(path, p);
}

std::vector<FramePair> match_frames(const std::string& a, const std::string& b) {
  std::vector<FramePair> frames;
  if (is_directory(a) && is_directory(b)) {
    const auto na = list_images(a), nb = list_images(b);
    std::vector<std::string> all;
    std::set_union(na.begin(), na.end(), nb.begin(), nb.end(), std::back_inserter(all));
    for (const auto& name : all) {
      FramePair f;
      f.name = name;
      if (std::binary_search(na.begin(), na.end(), name)) f.a = (fs::path(a) / name).string();
      if (std::binary_search(nb.begin(), nb.end(), name)) f.b = (fs::path(b) / name).string();
      frames.push_back(std::move(f));
    }
    return frames;
  }
  if (looks_like_frame_pattern(a) && looks_like_frame_pattern(b)) {
    const auto fa = pattern_frames(a), fb = pattern_frames(b);
    std::map<long long, FramePair> all;
    for (const auto& [i, path] : fb) {
      all[i].b = path;
      all[i].name = fs::path(path).filename().string();
    }
    for (const auto& [i, path] : fa) {
      all[i].a = path;
      all[i].name = fs::path(path).filename().string();
    }
    for (auto& [i, f] : all) frames.push_back(std::move(f));
    return frames;
  }
  throw UsageError("a sequence needs two folders or two frame patterns such as out/frame_%04d.png; got \"" + a +
                   "\" and \"" + b + "\"");
}

}  // namespace ve
