#include "io/atomic_file.h"

#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "core/error.h"

namespace ve {
namespace fs = std::filesystem;

static std::string make_temp_name(const std::string& final_path) {
  static std::atomic<unsigned> counter{0};
  const fs::path p(final_path);
  // Keep the real extension last: writers such as OpenImageIO choose the format from it.
  std::string name = "." + p.stem().string() + ".tmp" + std::to_string(::getpid()) + "_" +
                     std::to_string(counter++) + p.extension().string();
  if (p.stem().extension() == ".nii") name = "." + p.stem().stem().string() + ".tmp" + std::to_string(::getpid()) +
                                             "_" + std::to_string(counter++) + ".nii.gz";
  return (p.parent_path() / name).string();
}

AtomicFile::AtomicFile(std::string final_path) : final_path_(std::move(final_path)) {
  ensure_parent_directory(final_path_);
  temp_path_ = make_temp_name(final_path_);
}

AtomicFile::~AtomicFile() {
  if (!committed_) std::remove(temp_path_.c_str());
}

void AtomicFile::commit() {
  if (std::rename(temp_path_.c_str(), final_path_.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    throw InputError(final_path_, "cannot write: " + why);
  }
  committed_ = true;
}

void write_file_atomically(const std::string& path, std::string_view bytes) {
  AtomicFile out(path);
  {
    std::ofstream f(out.temp_path(), std::ios::binary | std::ios::trunc);
    if (!f) throw InputError(path, "cannot open for writing");
    f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    f.flush();
    if (!f) throw InputError(path, "write failed (disk full?)");
  }
  out.commit();
}

void refuse_overwriting_inputs(const std::string& output, const std::vector<std::string>& inputs) {
  std::error_code ec;
  const fs::path out = fs::weakly_canonical(fs::absolute(output), ec);
  for (const auto& in : inputs) {
    if (in.empty()) continue;
    std::error_code ec2;
    const fs::path ip = fs::weakly_canonical(fs::absolute(in), ec2);
    bool same = !ec && !ec2 && out == ip;
    if (!same && fs::exists(output) && fs::exists(in)) same = fs::equivalent(output, in, ec2) && !ec2;
    if (same) throw UsageError(output + ": output would replace the input " + in);
  }
}

void ensure_parent_directory(const std::string& path) {
  const fs::path parent = fs::path(path).parent_path();
  if (parent.empty()) return;
  std::error_code ec;
  fs::create_directories(parent, ec);
  if (ec) throw InputError(path, "cannot create folder " + parent.string() + ": " + ec.message());
}

}  // namespace ve
