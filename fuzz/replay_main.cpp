// Runs a harness over kept inputs, as a test: each file named, and each file under each folder
// named whose extension is one of --ext's. Used where libFuzzer is not (a gcc build): the seed
// corpora and every input a fuzzer once failed on (fuzz/regressions/) run on every build.
#include <algorithm>
#include <cctype>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <set>
#include <string>
#include <vector>

#include "fuzz/fuzz_common.hpp"

namespace fs = std::filesystem;

namespace {

std::string lower(std::string s) {
  for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

void replay(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  const std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  LLVMFuzzerTestOneInput(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
}

}  // namespace

int main(int argc, char** argv) {
  std::set<std::string> extensions;
  std::vector<fs::path> roots;
  std::size_t max_bytes = 1 << 20;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help") {
      std::cout << "usage: " << argv[0] << " [--ext .a,.b] [--max-bytes N] FILE|FOLDER...\n"
                << "Runs the harness on each file (folders: their files with one of the extensions, up to N bytes).\n"
                << "Exit status 0: every input read or refused cleanly; a failure aborts.\n";
      return 0;
    }
    if ((a == "--ext" || a == "--max-bytes") && i + 1 < argc) {
      const std::string v = argv[++i];
      if (a == "--max-bytes") {
        max_bytes = std::stoul(v);
        continue;
      }
      std::size_t start = 0;
      while (start <= v.size()) {
        const std::size_t end = std::min(v.find(',', start), v.size());
        if (end > start) extensions.insert(lower(v.substr(start, end - start)));
        start = end + 1;
      }
      continue;
    }
    roots.emplace_back(a);
  }
  std::size_t count = 0;
  for (const auto& root : roots) {
    if (!fs::exists(root)) continue;   // an empty regressions folder is not kept by git
    if (fs::is_regular_file(root)) {
      replay(root);
      ++count;
      continue;
    }
    std::vector<fs::path> files;
    for (const auto& e : fs::recursive_directory_iterator(root))
      if (e.is_regular_file() && e.file_size() <= max_bytes &&
          (extensions.empty() || extensions.count(lower(e.path().extension().string()))))
        files.push_back(e.path());
    std::sort(files.begin(), files.end());
    for (const auto& f : files) {
      replay(f);
      ++count;
    }
  }
  std::cout << count << " inputs replayed\n";
  return count > 0 ? 0 : 1;
}
