// Outputs are written to a temporary file beside the target and renamed when complete, so a failed or
// interrupted run leaves no half-written file and never destroys an earlier good output.
#pragma once
#include <string>
#include <string_view>
#include <vector>

namespace ve {

class AtomicFile {
 public:
  explicit AtomicFile(std::string final_path);
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  ~AtomicFile();  // removes the temporary file unless commit() succeeded

  const std::string& temp_path() const { return temp_path_; }
  const std::string& final_path() const { return final_path_; }
  void commit();  // renames; throws InputError naming the final path on failure

 private:
  std::string final_path_;
  std::string temp_path_;
  bool committed_ = false;
};

void write_file_atomically(const std::string& path, std::string_view bytes);

// Throws UsageError when `output` names the same file as one of `inputs` (after resolving links and "..").
void refuse_overwriting_inputs(const std::string& output, const std::vector<std::string>& inputs);

// Creates the parent folder of `path` if it does not exist.
void ensure_parent_directory(const std::string& path);

}  // namespace ve
