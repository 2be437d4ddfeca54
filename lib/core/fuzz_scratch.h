// A scratch folder for the fuzz targets whose parsers read files, not bytes: one folder a process, removed when
// the process ends.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

namespace ve::fuzzing {

class ScratchFolder {
 public:
  explicit ScratchFolder(const std::string& tag)
      : dir_(std::filesystem::temp_directory_path() / ("ve-fuzz-" + tag + "-" + std::to_string(::getpid()))) {
    std::filesystem::create_directories(dir_);
  }
  ~ScratchFolder() {
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
  ScratchFolder(const ScratchFolder&) = delete;
  ScratchFolder& operator=(const ScratchFolder&) = delete;

  const std::filesystem::path& path() const { return dir_; }

  std::string write(const std::string& name, std::string_view bytes) const {
    const std::string file = (dir_ / name).string();
    // A new file rather than a truncated one: ext4 flushes a file that is truncated and rewritten on close,
    // which made each input cost milliseconds.
    std::error_code ec;
    std::filesystem::remove(file, ec);
    std::ofstream f(file, std::ios::binary | std::ios::trunc);
    f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    return file;
  }
  std::string write(const std::string& name, const uint8_t* data, std::size_t size) const {
    return write(name, std::string_view(reinterpret_cast<const char*>(data), size));
  }

 private:
  std::filesystem::path dir_;
};

}  // namespace ve::fuzzing
