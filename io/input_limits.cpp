#include "io/input_limits.hpp"

#include <sys/stat.h>

#include <cerrno>
#include <charconv>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <utility>

#include "io/errors.hpp"

namespace phrenic::io {

namespace {

const std::pair<const char*, std::uint64_t Limits::*> kNames[] = {
    {"file_bytes", &Limits::file_bytes}, {"line_bytes", &Limits::line_bytes}, {"elements", &Limits::elements},
    {"voxels", &Limits::voxels},         {"events", &Limits::events},         {"yaml_nodes", &Limits::yaml_nodes}};

const char* name_of(std::uint64_t Limits::*member) {
  for (const auto& [name, m] : kNames)
    if (m == member) return name;
  return "?";
}

Limits read_limits() {
  Limits l;
  const char* given = std::getenv("PHRENIC_LIMITS");
  if (given == nullptr) return l;
  const std::string text = given;
  std::size_t start = 0;
  while (start < text.size()) {
    const std::size_t end = std::min(text.find(',', start), text.size());
    const std::string item = text.substr(start, end - start);
    start = end + 1;
    const std::size_t eq = item.find('=');
    std::uint64_t Limits::*member = nullptr;
    for (const auto& [name, m] : kNames)
      if (eq != std::string::npos && item.compare(0, eq, name) == 0 && eq == std::strlen(name)) member = m;
    std::uint64_t value = 0;
    const char* first = item.data() + (eq == std::string::npos ? item.size() : eq + 1);
    const auto parsed = std::from_chars(first, item.data() + item.size(), value);
    if (member == nullptr || parsed.ec != std::errc() || parsed.ptr != item.data() + item.size() || value == 0) {
      std::string names;
      for (const auto& entry : kNames) names += (names.empty() ? "" : ", ") + std::string(entry.first);
      throw InputError("PHRENIC_LIMITS: '" + item + "': expected NAME=N, N a positive whole number, NAME one of: " + names);
    }
    l.*member = value;
  }
  return l;
}

}  // namespace

const Limits& limits() {
  static const Limits l = read_limits();
  return l;
}

void check_limit(const std::string& file, const std::string& what, std::uint64_t n, std::uint64_t Limits::*member) {
  const std::uint64_t limit = limits().*member;
  if (n <= limit) return;
  throw InputError(file + ": " + what + ": " + std::to_string(n) + " is over the limit of " + std::to_string(limit) +
                   " (PHRENIC_LIMITS=" + name_of(member) + "=N raises it)");
}

std::string read_input_file(const std::string& path, const std::string& kind) {
  if (path.empty()) throw InputError("(no file name): expected a " + kind + " file");
  struct stat info {};
  if (::stat(path.c_str(), &info) != 0) {
    if (errno == ENOENT) throw InputError(path + ": no such file");
    throw InputError(path + ": cannot be accessed: " + std::strerror(errno));
  }
  if (S_ISDIR(info.st_mode)) throw InputError(path + ": is a directory, not a " + kind + " file");
  if (!S_ISREG(info.st_mode)) throw InputError(path + ": not a regular file");
  check_limit(path, "file size in bytes", std::uint64_t(info.st_size), &Limits::file_bytes);
  std::FILE* file = std::fopen(path.c_str(), "rb");
  if (file == nullptr) throw InputError(path + ": cannot be read: " + std::strerror(errno));
  std::string bytes;
  bytes.reserve(static_cast<std::size_t>(info.st_size));
  char buffer[1 << 16];
  std::size_t got;
  while ((got = std::fread(buffer, 1, sizeof buffer, file)) > 0 && bytes.size() <= limits().file_bytes) bytes.append(buffer, got);
  const bool failed = std::ferror(file) != 0;
  const int error = errno;
  std::fclose(file);
  if (failed) throw InputError(path + ": reading failed: " + std::strerror(error));
  check_limit(path, "file size in bytes", bytes.size(), &Limits::file_bytes);   // it grew while read
  return bytes;
}

void check_line_lengths(const std::string& file, const std::string& text) {
  const std::uint64_t limit = limits().line_bytes;
  std::size_t start = 0, line = 1;
  while (start < text.size()) {
    const void* newline = std::memchr(text.data() + start, '\n', text.size() - start);
    const std::size_t end = newline ? std::size_t(static_cast<const char*>(newline) - text.data()) : text.size();
    if (end - start > limit) check_limit(file + ":" + std::to_string(line), "bytes in one line", end - start, &Limits::line_bytes);
    start = end + 1;
    ++line;
  }
}

}  // namespace phrenic::io
