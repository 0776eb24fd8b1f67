// The text helpers and the write-side checks every surface format shares (declared, with what
// each does, in io/formats.hpp): one copy of each, so that every format tokenises, parses
// numbers and words its messages the same way.
#include <cctype>
#include <charconv>
#include <climits>
#include <cmath>
#include <limits>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <system_error>

#include "io/errors.hpp"
#include "io/formats.hpp"
#include "io/input_limits.hpp"

namespace phrenic::io::formats {

namespace fs = std::filesystem;

[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw InputError(path + ": " + what);
}

[[noreturn]] void fail_line(const std::string& path, std::size_t line, const std::string& what) {
  throw InputError(path + ":" + std::to_string(line) + ": " + what);
}

std::string lower(std::string text) {
  for (char& c : text) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return text;
}

std::string upper(std::string_view text) {
  std::string out(text);
  for (char& c : out) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return out;
}

std::string extension_of(const std::string& path) {
  return lower(fs::path(path).extension().string());
}

std::string str(std::size_t n) { return std::to_string(n); }

std::string control_byte(std::string_view name) {
  for (const char c : name) {
    const auto byte = static_cast<unsigned char>(c);
    if (byte >= 0x20 && byte != 0x7f) continue;
    char code[8];
    std::snprintf(code, sizeof code, "0x%02X", byte);
    return code;
  }
  return "";
}

std::string shown(std::string_view token) {
  std::string out;
  const std::size_t n = std::min<std::size_t>(token.size(), 32);
  for (std::size_t i = 0; i < n; ++i) {
    const auto c = static_cast<unsigned char>(token[i]);
    if (c >= 0x20 && c < 0x7f) {
      out += static_cast<char>(c);
    } else {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02X", c);
      out += buf;
    }
  }
  if (token.size() > n) out += "...";
  return out;
}

std::string real17(double value) {
  char buf[64];
  const auto result = std::to_chars(buf, buf + sizeof buf, value, std::chars_format::general, 17);
  return std::string(buf, result.ptr);
}

std::string real_text(double value) {
  char buf[64];
  const auto result = std::to_chars(buf, buf + sizeof buf, value);
  return std::string(buf, result.ptr);
}

bool is_blank(char c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v';
}

std::string_view trim(std::string_view text) {
  while (!text.empty() && is_blank(text.front())) text.remove_prefix(1);
  while (!text.empty() && is_blank(text.back())) text.remove_suffix(1);
  return text;
}

void split(std::string_view line, std::vector<std::string_view>& tokens) {
  tokens.clear();
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && is_blank(line[i])) ++i;
    const std::size_t start = i;
    while (i < line.size() && !is_blank(line[i])) ++i;
    if (i > start) tokens.push_back(line.substr(start, i - start));
  }
}

std::string_view strip_comment(std::string_view line) {
  const std::size_t hash = line.find('#');
  return hash == std::string_view::npos ? line : line.substr(0, hash);
}

bool parse_real(std::string_view token, double& value) {
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  if (token.empty()) return false;
  const auto [end, error] = std::from_chars(token.data(), token.data() + token.size(), value);
  return error == std::errc() && end == token.data() + token.size();
}

bool parse_integer(std::string_view token, long long& value) {
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  if (token.empty()) return false;
  const auto [end, error] = std::from_chars(token.data(), token.data() + token.size(), value);
  return error == std::errc() && end == token.data() + token.size();
}

std::size_t text_start(const std::string& text) {
  return text.compare(0, 3, "\xEF\xBB\xBF") == 0 ? 3 : 0;
}

void require_text(const std::string& path, const std::string& text, const char* format) {
  const std::size_t nul = text.find('\0');
  if (nul != std::string::npos) {
    fail(path, std::string("byte ") + str(nul) + " is a NUL: binary data, not an ASCII " + format +
                   " file");
  }
  check_line_lengths(path, text);
}

void add_fan(Surface& s, const std::vector<int>& polygon) {
  for (std::size_t i = 1; i + 1 < polygon.size(); ++i) {
    s.triangles.push_back({polygon[0], polygon[i], polygon[i + 1]});
  }
}

std::string polygons_note(std::size_t polygons) {
  return str(polygons) + " polygons split into triangles (a fan from each polygon's first vertex)";
}

bool host_little_endian() {
  const std::uint16_t one = 1;
  unsigned char first;
  std::memcpy(&first, &one, 1);
  return first == 1;
}

void check_writable(const std::string& path, const Surface& s, bool point_data, bool float32) {
  const std::size_t n = s.vertices.size();
  if (n > static_cast<std::size_t>(INT_MAX))
    throw std::invalid_argument(path + ": too many vertices");
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d& v = s.vertices[i];
    if (!v.allFinite()) {
      throw std::invalid_argument(path + ": vertex " + str(i) + " has a non-finite coordinate (" +
                                  real_text(v.x()) + ", " + real_text(v.y()) + ", " +
                                  real_text(v.z()) + "); nothing written");
    }
    if (float32) {
      for (int k = 0; k < 3; ++k) {
        if (std::abs(v[k]) > std::numeric_limits<float>::max()) {   // (casting it would be undefined)
          throw std::invalid_argument(path + ": vertex " + str(i) + " coordinate " +
                                      real_text(v[k]) +
                                      " is beyond the float32 range of STL; nothing written");
        }
      }
    }
  }
  // Every corner of every cell (triangles, line segments) names an existing vertex.
  const auto check_cells = [&](const auto& cells, const char* what) {
    for (std::size_t c = 0; c < cells.size(); ++c)
      for (int v : cells[c])
        if (v < 0 || static_cast<std::size_t>(v) >= n)
          throw std::invalid_argument(path + ": " + what + " " + str(c) + " refers to vertex " +
                                      std::to_string(v) + " but there are " + str(n) +
                                      " vertices; nothing written");
  };
  check_cells(s.triangles, "triangle");
  check_cells(s.lines, "line");
  if (!s.triangle_region.empty()) {
    if (s.triangle_region.size() != s.triangles.size()) {
      throw std::invalid_argument(path + ": " + str(s.triangle_region.size()) +
                                  " region labels for " + str(s.triangles.size()) +
                                  " triangles; nothing written");
    }
    for (std::size_t t = 0; t < s.triangle_region.size(); ++t) {
      const int r = s.triangle_region[t];
      if (r < 0 || static_cast<std::size_t>(r) >= s.region_names.size()) {
        throw std::invalid_argument(path + ": triangle " + str(t) + " has region " +
                                    std::to_string(r) + " but there are " +
                                    str(s.region_names.size()) + " region names; nothing written");
      }
    }
  }
  if (point_data) {
    for (const DataArray& a : s.point_data) {
      if (a.components < 1 || a.values.size() != n * static_cast<std::size_t>(a.components)) {
        throw std::invalid_argument(path + ": array '" + a.name + "' has " + str(a.values.size()) +
                                    " values with " + std::to_string(a.components) +
                                    " components, for " + str(n) + " vertices; nothing written");
      }
      for (std::size_t j = 0; j < a.values.size(); ++j) {
        if (!std::isfinite(a.values[j])) {
          throw std::invalid_argument(path + ": array '" + a.name +
                                      "' has a non-finite value at vertex " +
                                      str(j / a.components) + "; nothing written");
        }
      }
    }
  }
}

}  // namespace phrenic::io::formats
