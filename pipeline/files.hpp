// Writing output files so that a failure leaves nothing behind.
#pragma once
#include <filesystem>
#include <string>
#include <system_error>

namespace phrenic::pipeline {

// Writes text to path.tmp-PID, then renames it onto path; throws std::runtime_error naming the
// path when it cannot, leaving no temporary behind.
void write_file_atomically(const std::string& path, const std::string& text);

// A folder (a stage's hidden output folder) removed with everything in it when the guard goes
// out of scope, by return or by exception; an empty path removes nothing.
struct RemovedFolder {
  std::filesystem::path path;
  RemovedFolder() = default;
  explicit RemovedFolder(std::filesystem::path p) : path(std::move(p)) {}
  RemovedFolder(const RemovedFolder&) = delete;
  RemovedFolder& operator=(const RemovedFolder&) = delete;
  ~RemovedFolder() {
    std::error_code ignored;
    if (!path.empty()) std::filesystem::remove_all(path, ignored);
  }
};

}  // namespace phrenic::pipeline
