// read_surface() and write_surface() (see surface_io.hpp): a dispatch by extension through
// formats::kFormats (io/formats.hpp), the file read once before any parsing, and the checks
// every reader's result goes through. Each format's reader and writer, and what it keeps, is in
// its own io/format_*.cpp; glTF/GLB (assimp) and VTP (io/vtk.hpp) are adapted here.
#include "io/surface_io.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "io/assimp_reader.hpp"
#include "io/errors.hpp"
#include "io/input_limits.hpp"
#include "io/formats.hpp"
#include "io/vtk.hpp"

namespace phrenic::io {

namespace formats {

ReadResult read_gltf(const std::string& path, const std::string& /*bytes*/) {
  detail::AssimpRead read = detail::read_with_assimp(path, "gltf");
  ReadResult result;
  result.surface = std::move(read.surface);
  result.notes = std::move(read.notes);
  result.format = "gltf";
  return result;
}

ReadResult read_vtp_surface(const std::string& path, const std::string& /*bytes*/) {
  ReadResult result;
  result.surface = read_vtp(path);
  result.format = "vtp";
  return result;
}

// write_vtp() checks what it writes itself.
void write_vtp_surface(const std::string& path, const Surface& surface) {
  write_vtp(path, surface);
}

}  // namespace formats

namespace {

using formats::fail;
using formats::Format;
using formats::kFormats;
using formats::real_text;
using formats::str;

// "a, b or c"
std::string listed(const std::vector<const char*>& items) {
  std::string out;
  for (std::size_t i = 0; i < items.size(); ++i) {
    if (i > 0) out += i + 1 == items.size() ? " or " : ", ";
    out += items[i];
  }
  return out;
}

// The extensions read_surface() reads, in the table's order.
std::string readable() {
  std::vector<const char*> extensions;
  for (const Format& f : kFormats) extensions.push_back(f.extension);
  return listed(extensions);
}

// The extensions write_surface() writes, by their write_rank.
std::string writable() {
  std::vector<const Format*> writers;
  for (const Format& f : kFormats) {
    if (f.write != nullptr) writers.push_back(&f);
  }
  std::stable_sort(writers.begin(), writers.end(),
                   [](const Format* a, const Format* b) { return a->write_rank < b->write_rank; });
  std::vector<const char*> extensions;
  for (const Format* f : writers) extensions.push_back(f->extension);
  return listed(extensions);
}

const Format* format_of(const std::string& extension) {
  for (const Format& f : kFormats) {
    if (extension == f.extension) return &f;
  }
  return nullptr;
}

// Missing, a directory, not a regular file, unreadable, empty: refused before any parsing.
std::string read_bytes(const std::string& path) {
  std::string bytes = read_input_file(path, "surface");
  if (bytes.empty()) fail(path, "empty file (0 bytes)");
  return bytes;
}

// The checks every reader's result goes through.
void finish(const std::string& path, ReadResult& result) {
  Surface& s = result.surface;
  const std::size_t n = s.vertices.size();
  if (s.triangles.empty()) {
    fail(path, "no triangles (" + str(n) + " vertices, " + str(s.lines.size()) +
                   " lines: a point cloud/polyline, not a surface)");
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (!s.vertices[i].allFinite()) {
      fail(path, "vertex " + str(i) + " has a non-finite coordinate (" +
                     real_text(s.vertices[i].x()) + ", " + real_text(s.vertices[i].y()) + ", " +
                     real_text(s.vertices[i].z()) + ")");
    }
  }
  for (std::size_t t = 0; t < s.triangles.size(); ++t) {
    for (int v : s.triangles[t]) {
      if (v < 0 || static_cast<std::size_t>(v) >= n) {
        fail(path, "triangle " + str(t) + " refers to vertex " + std::to_string(v) +
                       " but there are " + str(n) + " vertices");
      }
    }
  }
  for (std::size_t l = 0; l < s.lines.size(); ++l) {
    for (int v : s.lines[l]) {
      if (v < 0 || static_cast<std::size_t>(v) >= n) {
        fail(path, "line " + str(l) + " refers to vertex " + std::to_string(v) + " but there are " +
                       str(n) + " vertices");
      }
    }
  }
  if (!s.triangle_region.empty() && s.triangle_region.size() != s.triangles.size()) {
    throw std::logic_error(path + ": region labels do not match the triangles");
  }
  // A control byte has no place in a name, whichever format or character reference brought it.
  const auto check_name = [&](const std::string& what, const std::string& name) {
    if (const std::string byte = formats::control_byte(name); !byte.empty())
      fail(path, what + " '" + formats::shown(name) + "' holds the control character " + byte + " (expected printable characters)");
  };
  for (std::size_t r = 0; r < s.region_names.size(); ++r) check_name("region " + str(r), s.region_names[r]);
  for (const DataArray& a : s.point_data) check_name("array", a.name);
  for (const DataArray& a : s.point_data) {
    if (a.components < 1 || a.values.size() != n * static_cast<std::size_t>(a.components)) {
      fail(path, "array '" + a.name + "' has " + str(a.values.size()) + " values with " +
                     std::to_string(a.components) + " components, for " + str(n) + " vertices");
    }
  }
}

}  // namespace

ReadResult read_surface(const std::string& path) {
  const std::string bytes = read_bytes(path);
  const std::string ext = formats::extension_of(path);
  const Format* format = format_of(ext);
  if (format == nullptr) {
    fail(path, (ext.empty() ? std::string("no extension") : "unknown extension '" + ext + "'") +
                   " (expected " + readable() + ")");
  }
  ReadResult result = format->read(path, bytes);
  finish(path, result);
  return result;
}

void write_surface(const std::string& path, const Surface& surface) {
  const std::string ext = formats::extension_of(path);
  const Format* format = format_of(ext);
  if (format == nullptr || format->write == nullptr) {
    fail(path, "cannot write " +
                   (ext.empty() ? std::string("a file without extension") : "'" + ext + "' files") +
                   " (expected " + writable() + ")");
  }
  format->write(path, surface);
}

}  // namespace phrenic::io
