// Writing output files so that a failure leaves nothing behind.
#pragma once
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>
#include <system_error>

namespace phrenic::pipeline {

// SHA-256 (hex) of a file's bytes, or of text: the run's cache keys and its provenance.
// std::runtime_error naming the path when the file cannot be read.
std::string sha256_file(const std::string& path);
std::string sha256_text(const std::string& text);

// A JSON file phrenic wrote (a stage's record, a report); std::runtime_error naming the path when
// it cannot be read, nlohmann::json's parse error when it is not JSON.
nlohmann::json read_json_file(const std::filesystem::path& path);

// A JSON document written atomically, as io::json_text gives it (NaN or infinity refused).
void write_json_atomically(const std::string& path, const nlohmann::json& j);

// Writes text to path.tmp-PID, then renames it onto path; throws std::runtime_error naming the
// path when it cannot, leaving no temporary behind (io::write_atomically, the one copy).
void write_file_atomically(const std::string& path, const std::string& text);

// Removes the hidden output folders (".partial-PID", ".NAME.partial-PID", ".partial-NAME-PID") in
// `folder` that a run left when it was killed: those whose process PID no longer exists. Returns
// the paths removed.
std::vector<std::filesystem::path> remove_stale_partials(const std::filesystem::path& folder);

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

// A stage's output folder, written atomically: files go into the hidden folder
// out_dir/.partial-PID (made here, empty) and move into out_dir only at publish(); the hidden
// folder goes away however the stage ends.
class StagingFolder {
 public:
  explicit StagingFolder(const std::filesystem::path& out_dir);
  const std::filesystem::path& path() const { return hidden_.path; }
  std::filesystem::path operator/(const std::string& name) const { return hidden_.path / name; }
  // Moves each named entry (file or folder) into out_dir, replacing what is there. A name that was
  // not written removes out_dir's, so that no earlier run's file stays beside the new results.
  void publish(const std::vector<std::string>& names) const;

 private:
  std::filesystem::path out_;
  RemovedFolder hidden_;
};

}  // namespace phrenic::pipeline
