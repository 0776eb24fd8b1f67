#include "fuzz/fuzz_common.hpp"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iostream>

namespace fs = std::filesystem;

namespace phrenic::fuzz {

namespace {

// The folder, removed with what is in it when the program ends.
struct WorkFolder {
  std::string path;
  WorkFolder() {
    const char* tmp = std::getenv("TMPDIR");
    const fs::path dir = fs::path(tmp && *tmp ? tmp : "/tmp") / ("phrenic-fuzz-" + std::to_string(::getpid()));
    fs::create_directories(dir);
    // The samples and test data a scene or case may name ("human-trunk.pml", "camitk/...").
    for (const char* source : {PHRENIC_SAMPLES, PHRENIC_TEST_DATA}) {
      for (const auto& entry : fs::directory_iterator(source)) {
        std::error_code ignored;
        fs::create_symlink(entry.path(), dir / entry.path().filename(), ignored);
      }
    }
    path = dir.string();
  }
  ~WorkFolder() {
    std::error_code ignored;
    fs::remove_all(path, ignored);
  }
};

}  // namespace

const std::string& work_folder() {
  static const WorkFolder folder;
  return folder.path;
}

std::string input_file(const std::uint8_t* data, std::size_t size, const std::string& name) {
  const std::string path = work_folder() + "/" + name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), std::streamsize(size));
  if (!out) violated("cannot write " + path);
  return path;
}

void violated(const std::string& what) {
  std::cerr << "fuzz: " << what << "\n";
  std::abort();
}

}  // namespace phrenic::fuzz
