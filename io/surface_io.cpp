// Reading and writing surfaces in every supported format (see surface_io.hpp).
//
// What each reader keeps, and the decisions behind it:
// - STL and glTF/GLB are read by assimp (io/assimp_reader.cpp, the only file that sees assimp).
//   STL stores every facet's three corners: they are welded where their coordinates are
//   bit-identical, in order of first appearance, and a note says so. glTF keeps its vertices as
//   stored; meshes are placed by their node transforms (the identity for STL). Each assimp mesh
//   (an STL solid, a glTF primitive) is one region.
// - OBJ, PLY and OFF have their own readers here, not assimp: Debian's assimp holds coordinates
//   in float32 and its OBJ importer makes a vertex per face corner (io/assimp_reader.hpp has the
//   details), so it cannot return the vertices as the file holds them. These readers keep every
//   vertex in file order, duplicated and unused ones included, with the exact double the text
//   (or the binary double) holds. OBJ groups and objects (the last `g` or `o` before a face)
//   become regions; faces before the first `g`/`o` go to region "default".
// - VTK legacy (.vtk): ASCII POLYDATA only; POINTS, VERTICES (ignored), LINES, POLYGONS,
//   TRIANGLE_STRIPS, in the classic "n size" form and the VTK 5 OFFSETS/CONNECTIVITY form;
//   POINT_DATA arrays kept (SCALARS, COLOR_SCALARS, VECTORS, NORMALS, TEXTURE_COORDINATES,
//   TENSORS, FIELD), CELL_DATA read and ignored.
// - VTP through io::read_vtp; PML through io::read_pml: vertices are the atoms in file order,
//   triangles the TRIANGLE cells of every structural component (exclusive, then informative),
//   one region per component holding triangles; POLY_LINE cells become line segments.
// - Polygons with more than 3 vertices (OBJ, PLY, OFF, VTK) are split as a fan from their first
//   vertex, and a note counts them; assimp's formats go through aiProcess_Triangulate.
// - A file that yields no triangle is refused ("no triangles (N vertices, M lines: ...)"), and so
//   is a non-finite coordinate, with the vertex (and line) where it is.
//
// Writers, chosen by extension, all through a temporary name and a rename, after checking that
// every coordinate is finite and every index in range (std::invalid_argument otherwise, before
// anything is written):
// - .vtp: io::write_vtp (17 digits, point data and lines kept; regions are not).
// - .stl: binary. STL stores float32, so every coordinate is rounded to the nearest float (a
//   coordinate beyond the float range is refused); reading it back gives those float values, and
//   writing and reading again is then exact. Normals are computed from the rounded corners.
//   Lines, point data and regions are not stored; vertices no triangle uses are lost, and the
//   vertex order on reading back is the order of first use by the triangles.
// - .ply: binary_little_endian, double x/y/z, faces as "list uchar int vertex_indices", lines as
//   an "edge" element (vertex1, vertex2). Exact. Point data and regions are not stored.
// - .obj: ASCII, coordinates as %.17g (exact), "g NAME" before each run of triangles of one
//   region, lines as "l a b".
// - .vtk: ASCII legacy POLYDATA 3.0, %.17g, POINT_DATA arrays (SCALARS for 1 component,
//   VECTORS for 3, a FIELD for the others; names with blanks or '%' are %XX-encoded as VTK does).
// - .pml: one atom per vertex (index = vertex index), one structural component per region holding
//   its TRIANGLE cells (one component "surface" without regions), lines as POLY_LINE cells in a
//   component "lines", written with io::write_pml at precision 17 (exact). Triangles come back
//   grouped by region, so their order survives only when each region's triangles are contiguous.
#include "io/surface_io.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <climits>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>
#include <unordered_map>
#include <vector>

#include "io/assimp_reader.hpp"
#include "io/errors.hpp"
#include "io/pml.hpp"
#include "io/vtk.hpp"

namespace phrenic::io {

namespace {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------------
// Small helpers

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

// A token as a message can show it: at most 32 characters, other bytes than printable ASCII as
// \xNN.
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

// A double as %.17g prints it (every double distinct), whatever the locale.
std::string real17(double value) {
  char buf[64];
  const auto result = std::to_chars(buf, buf + sizeof buf, value, std::chars_format::general, 17);
  return std::string(buf, result.ptr);
}

// A double for messages (shortest form that reads back the same).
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

// The whole token as a double (std::from_chars: no locale; "nan" and "inf" are numbers here, so
// that a non-finite value is reported as such). A leading '+' is accepted.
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

// The lines of a text, numbered from 1, without their '\n' (nor a '\r' before it).
class Lines {
 public:
  explicit Lines(std::string_view text, std::size_t start = 0) : text_(text), pos_(start) {}
  bool next(std::string_view& line) {
    if (pos_ >= text_.size()) return false;
    std::size_t end = text_.find('\n', pos_);
    if (end == std::string_view::npos) end = text_.size();
    line = text_.substr(pos_, end - pos_);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    pos_ = end + 1;
    ++number_;
    return true;
  }
  std::size_t number() const { return number_; }  // of the line next() returned last
  std::size_t offset() const { return std::min(pos_, text_.size()); }  // where the next starts

 private:
  std::string_view text_;
  std::size_t pos_ = 0;
  std::size_t number_ = 0;
};

// Where the text starts: after a UTF-8 byte order mark, if there is one.
std::size_t text_start(const std::string& text) {
  return text.compare(0, 3, "\xEF\xBB\xBF") == 0 ? 3 : 0;
}

// Text formats hold no NUL byte: one means a binary or garbage file.
void require_text(const std::string& path, const std::string& text, const char* format) {
  const std::size_t nul = text.find('\0');
  if (nul != std::string::npos) {
    fail(path, std::string("byte ") + str(nul) + " is a NUL: binary data, not an ASCII " + format +
                   " file");
  }
}

void add_fan(Surface& s, const std::vector<int>& polygon) {
  for (std::size_t i = 1; i + 1 < polygon.size(); ++i) {
    s.triangles.push_back({polygon[0], polygon[i], polygon[i + 1]});
  }
}

std::string polygons_note(std::size_t polygons) {
  return str(polygons) + " polygons split into triangles (a fan from each polygon's first vertex)";
}

// ---------------------------------------------------------------------------------------------
// The checks every reader's result goes through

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
  for (const DataArray& a : s.point_data) {
    if (a.components < 1 || a.values.size() != n * static_cast<std::size_t>(a.components)) {
      fail(path, "array '" + a.name + "' has " + str(a.values.size()) + " values with " +
                     std::to_string(a.components) + " components, for " + str(n) + " vertices");
    }
  }
}

// ---------------------------------------------------------------------------------------------
// OBJ

bool obj_statement_ignored(std::string_view keyword, bool& freeform) {
  static const char* const kIgnored[] = {
      "vt",     "vn",    "vp",    "s",        "usemtl",   "mtllib",     "usemap",
      "maplib", "lod",   "bevel", "c_interp", "d_interp", "shadow_obj", "trace_obj",
      "ctech",  "stech", "mg",    "call",     "csh"};
  static const char* const kFreeform[] = {"cstype", "deg",  "bmat", "step", "curv", "curv2", "surf",
                                          "parm",   "trim", "hole", "scrv", "sp",   "end",   "con"};
  for (const char* k : kIgnored) {
    if (keyword == k) return true;
  }
  for (const char* k : kFreeform) {
    if (keyword == k) {
      freeform = true;
      return true;
    }
  }
  return false;
}

ReadResult read_obj(const std::string& path, const std::string& text) {
  require_text(path, text, "OBJ");
  ReadResult result;
  result.format = "obj";
  Surface& s = result.surface;

  std::vector<std::string_view> tokens;
  std::vector<int> polygon;
  std::vector<int> triangle_region;  // -1: before any g/o
  std::map<std::string, int> region_ids;
  bool grouped = false;
  std::string group;
  int current_region = -1;  // of `group`, made at its first face
  std::size_t polygons = 0, point_elements = 0;
  bool freeform = false;
  struct Forward {
    std::size_t line;
    long long index;
  };
  std::vector<Forward> forward;  // positive indices beyond the vertices read so far

  const auto reference = [&](std::string_view token, std::size_t line) -> int {
    const std::string_view head = token.substr(0, token.find('/'));
    long long v = 0;
    if (!parse_integer(head, v)) {
      fail_line(
          path, line,
          "'" + shown(token) + "' is not a vertex reference (expected v, v/vt, v//vn or v/vt/vn)");
    }
    const long long count = static_cast<long long>(s.vertices.size());
    if (v == 0) fail_line(path, line, "vertex index 0 (OBJ indices start at 1)");
    if (v < 0) {
      if (-v > count) {
        fail_line(path, line,
                  "relative vertex index " + std::to_string(v) +
                      " reaches before the first vertex (" + std::to_string(count) +
                      " defined so far)");
      }
      return static_cast<int>(count + v);
    }
    if (v > INT_MAX) fail_line(path, line, "vertex index " + std::to_string(v) + " is too large");
    if (v > count) forward.push_back({line, v});
    return static_cast<int>(v - 1);
  };
  const auto region_now = [&]() -> int {
    if (!grouped) return -1;
    if (current_region < 0) {
      const auto [it, inserted] =
          region_ids.emplace(group, static_cast<int>(s.region_names.size()));
      if (inserted) s.region_names.push_back(group);
      current_region = it->second;
    }
    return current_region;
  };

  Lines lines(text, text_start(text));
  std::string_view raw;
  std::string joined;  // a statement continued over lines ending in '\'
  std::size_t joined_line = 0;
  while (lines.next(raw)) {
    std::string_view line = raw;
    const std::string_view trimmed = trim(line);
    if (joined.empty() && (trimmed.empty() || trimmed.front() == '#')) continue;
    if (!trimmed.empty() && trimmed.back() == '\\') {
      if (joined.empty()) joined_line = lines.number();
      joined.append(trimmed.substr(0, trimmed.size() - 1));
      joined += ' ';
      continue;
    }
    std::size_t number = lines.number();
    if (!joined.empty()) {
      joined.append(line);
      line = joined;
      number = joined_line;
    }
    line = strip_comment(line);
    split(line, tokens);
    if (tokens.empty()) {
      joined.clear();
      continue;
    }
    const std::string_view keyword = tokens[0];
    if (keyword == "v") {
      if (tokens.size() < 4) {
        fail_line(path, number,
                  "a vertex needs x y z (found " + str(tokens.size() - 1) + " numbers)");
      }
      Eigen::Vector3d p;
      for (int k = 0; k < 3; ++k) {
        if (!parse_real(tokens[1 + k], p[k])) {
          fail_line(path, number,
                    "vertex " + str(s.vertices.size()) + ": '" + shown(tokens[1 + k]) +
                        "' is not a number");
        }
      }
      if (!p.allFinite()) {
        fail_line(path, number,
                  "vertex " + str(s.vertices.size()) + " has a non-finite coordinate (" +
                      std::string(tokens[1]) + " " + std::string(tokens[2]) + " " +
                      std::string(tokens[3]) + ")");
      }
      s.vertices.push_back(p);
    } else if (keyword == "f" || keyword == "fo") {
      if (tokens.size() < 4) {
        fail_line(path, number,
                  "a face needs at least 3 vertices (found " + str(tokens.size() - 1) + ")");
      }
      polygon.clear();
      for (std::size_t k = 1; k < tokens.size(); ++k) {
        polygon.push_back(reference(tokens[k], number));
      }
      if (polygon.size() > 3) ++polygons;
      add_fan(s, polygon);
      triangle_region.resize(s.triangles.size(), region_now());
    } else if (keyword == "l") {
      if (tokens.size() < 3) {
        fail_line(path, number,
                  "a line needs at least 2 vertices (found " + str(tokens.size() - 1) + ")");
      }
      int previous = reference(tokens[1], number);
      for (std::size_t k = 2; k < tokens.size(); ++k) {
        const int v = reference(tokens[k], number);
        s.lines.push_back({previous, v});
        previous = v;
      }
    } else if (keyword == "p") {
      for (std::size_t k = 1; k < tokens.size(); ++k) reference(tokens[k], number);
      ++point_elements;
    } else if (keyword == "o" || keyword == "g") {
      // The name is the rest of the line: "g An f Three Other Things" is one group.
      std::string_view name = trim(line);
      name = trim(name.substr(keyword.size()));
      grouped = true;
      group = name.empty() ? "default" : std::string(name);
      current_region = -1;
    } else if (!obj_statement_ignored(keyword, freeform)) {
      fail_line(path, number,
                "'" + shown(keyword) +
                    "' is not an OBJ statement (expected v, vt, vn, f, l, p, o, g, "
                    "s, usemtl, mtllib, ...)");
    }
    joined.clear();
  }
  if (!joined.empty()) fail_line(path, joined_line, "the file ends inside a continued line");

  for (const Forward& f : forward) {
    if (f.index > static_cast<long long>(s.vertices.size())) {
      fail_line(path, f.line,
                "refers to vertex " + std::to_string(f.index) + " but the file has " +
                    str(s.vertices.size()) + " vertices");
    }
  }
  if (!s.region_names.empty()) {
    // Faces before the first g/o: region "default" (the group OBJ gives them), first in the
    // region list because they come first in the file, unless a group is named so.
    if (std::find(triangle_region.begin(), triangle_region.end(), -1) != triangle_region.end()) {
      const auto named = region_ids.find("default");
      int id = 0;
      if (named != region_ids.end()) {
        id = named->second;
      } else {
        s.region_names.insert(s.region_names.begin(), "default");
        for (int& r : triangle_region) r += r >= 0;
      }
      for (int& r : triangle_region) r = r < 0 ? id : r;
    }
    s.triangle_region = std::move(triangle_region);
  }
  if (polygons > 0) result.notes.push_back(polygons_note(polygons));
  if (point_elements > 0) {
    result.notes.push_back(str(point_elements) +
                           " point elements (p) ignored; their vertices are kept");
  }
  if (freeform) result.notes.push_back("free-form curves and surfaces ignored");
  return result;
}

// ---------------------------------------------------------------------------------------------
// PLY

enum class PlyType { Int8, UInt8, Int16, UInt16, Int32, UInt32, Float32, Float64 };

std::optional<PlyType> ply_type(std::string_view name) {
  if (name == "char" || name == "int8") return PlyType::Int8;
  if (name == "uchar" || name == "uint8") return PlyType::UInt8;
  if (name == "short" || name == "int16") return PlyType::Int16;
  if (name == "ushort" || name == "uint16") return PlyType::UInt16;
  if (name == "int" || name == "int32") return PlyType::Int32;
  if (name == "uint" || name == "uint32") return PlyType::UInt32;
  if (name == "float" || name == "float32") return PlyType::Float32;
  if (name == "double" || name == "float64") return PlyType::Float64;
  return std::nullopt;
}

std::size_t ply_size(PlyType t) {
  switch (t) {
    case PlyType::Int8:
    case PlyType::UInt8:
      return 1;
    case PlyType::Int16:
    case PlyType::UInt16:
      return 2;
    case PlyType::Int32:
    case PlyType::UInt32:
    case PlyType::Float32:
      return 4;
    case PlyType::Float64:
      return 8;
  }
  return 0;
}

bool ply_integral(PlyType t) { return t != PlyType::Float32 && t != PlyType::Float64; }

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::Float32;
  bool list = false;
  PlyType count_type = PlyType::UInt8;
};

struct PlyElement {
  std::string name;
  std::uint64_t count = 0;
  std::vector<PlyProperty> properties;
  std::size_t line = 0;
};

enum class PlyFormat { Ascii, BinaryLittle, BinaryBig };

bool host_little_endian() {
  const std::uint16_t one = 1;
  unsigned char first;
  std::memcpy(&first, &one, 1);
  return first == 1;
}

// The values after the header, one at a time, binary or ASCII.
class PlyValues {
 public:
  enum class Got { Value, End, Bad };

  PlyValues(const std::string& text, std::size_t start, std::size_t line, PlyFormat format)
      : text_(text),
        pos_(start),
        line_(line),
        format_(format),
        swap_(format != PlyFormat::Ascii &&
              (format == PlyFormat::BinaryLittle) != host_little_endian()) {}

  Got next(PlyType type, double& value) {
    if (format_ == PlyFormat::Ascii) return next_text(type, value);
    const std::size_t size = ply_size(type);
    if (text_.size() - pos_ < size) return Got::End;
    unsigned char bytes[8];
    std::memcpy(bytes, text_.data() + pos_, size);
    pos_ += size;
    if (swap_) std::reverse(bytes, bytes + size);
    switch (type) {
      case PlyType::Int8:
        value = static_cast<std::int8_t>(bytes[0]);
        break;
      case PlyType::UInt8:
        value = bytes[0];
        break;
      case PlyType::Int16:
        value = load<std::int16_t>(bytes);
        break;
      case PlyType::UInt16:
        value = load<std::uint16_t>(bytes);
        break;
      case PlyType::Int32:
        value = load<std::int32_t>(bytes);
        break;
      case PlyType::UInt32:
        value = load<std::uint32_t>(bytes);
        break;
      case PlyType::Float32:
        value = load<float>(bytes);
        break;
      case PlyType::Float64:
        value = load<double>(bytes);
        break;
    }
    return Got::Value;
  }

  std::size_t line() const { return line_; }         // ASCII: of the last token
  std::string_view token() const { return token_; }  // ASCII: the last token
  std::size_t remaining() const { return text_.size() - pos_; }

  // After the last element: the bytes (binary) or the first token (ASCII) left over.
  bool leftover(std::string& what) {
    if (format_ != PlyFormat::Ascii) {
      if (pos_ == text_.size()) return false;
      what = str(text_.size() - pos_) + " bytes";
      return true;
    }
    double ignored;
    if (next_text(PlyType::Float64, ignored) == Got::End) return false;
    what = "'" + shown(token_) + "'";
    return true;
  }

 private:
  template <class T>
  static T load(const unsigned char* bytes) {
    T value;
    std::memcpy(&value, bytes, sizeof value);
    return value;
  }

  Got next_text(PlyType type, double& value) {
    while (pos_ < text_.size() && is_blank(text_[pos_])) {
      if (text_[pos_] == '\n') ++line_;
      ++pos_;
    }
    if (pos_ >= text_.size()) return Got::End;
    const std::size_t start = pos_;
    while (pos_ < text_.size() && !is_blank(text_[pos_])) ++pos_;
    token_ = std::string_view(text_).substr(start, pos_ - start);
    if (ply_integral(type)) {
      long long integer = 0;
      if (!parse_integer(token_, integer)) return Got::Bad;
      value = static_cast<double>(integer);
      return Got::Value;
    }
    return parse_real(token_, value) ? Got::Value : Got::Bad;
  }

  const std::string& text_;
  std::size_t pos_;
  std::size_t line_;
  PlyFormat format_;
  bool swap_;
  std::string_view token_;
};

ReadResult read_ply(const std::string& path, const std::string& text) {
  ReadResult result;
  result.format = "ply";
  Surface& s = result.surface;

  // Header
  Lines lines(text);
  std::string_view line;
  if (!lines.next(line) || trim(line) != "ply") {
    fail(path, "not a PLY file (the first line is '" + shown(trim(line)) + "', expected 'ply')");
  }
  std::optional<PlyFormat> format;
  std::vector<PlyElement> elements;
  std::vector<std::string_view> tokens;
  bool ended = false;
  while (lines.next(line)) {
    split(line, tokens);
    const std::size_t number = lines.number();
    if (tokens.empty()) continue;
    const std::string_view keyword = tokens[0];
    if (keyword == "end_header") {
      ended = true;
      break;
    }
    if (keyword == "comment" || keyword == "obj_info") continue;
    if (keyword == "format") {
      if (tokens.size() < 2) fail_line(path, number, "'format' without a format");
      if (tokens[1] == "ascii") {
        format = PlyFormat::Ascii;
      } else if (tokens[1] == "binary_little_endian") {
        format = PlyFormat::BinaryLittle;
      } else if (tokens[1] == "binary_big_endian") {
        format = PlyFormat::BinaryBig;
      } else {
        fail_line(path, number,
                  "format '" + shown(tokens[1]) +
                      "' (expected ascii, binary_little_endian or "
                      "binary_big_endian)");
      }
    } else if (keyword == "element") {
      long long count = 0;
      if (tokens.size() != 3 || !parse_integer(tokens[2], count) || count < 0) {
        fail_line(path, number, "expected 'element NAME COUNT'");
      }
      elements.push_back({std::string(tokens[1]), static_cast<std::uint64_t>(count), {}, number});
    } else if (keyword == "property") {
      if (elements.empty()) fail_line(path, number, "a property before any element");
      PlyProperty p;
      if (tokens.size() == 5 && tokens[1] == "list") {
        const auto count_type = ply_type(tokens[2]);
        const auto type = ply_type(tokens[3]);
        if (!count_type || !type || !ply_integral(*count_type)) {
          fail_line(path, number,
                    "expected 'property list COUNT_TYPE TYPE NAME' with an "
                    "integer COUNT_TYPE");
        }
        p = {std::string(tokens[4]), *type, true, *count_type};
      } else if (tokens.size() == 3) {
        const auto type = ply_type(tokens[1]);
        if (!type) fail_line(path, number, "unknown property type '" + shown(tokens[1]) + "'");
        p = {std::string(tokens[2]), *type, false, PlyType::UInt8};
      } else {
        fail_line(path, number,
                  "expected 'property TYPE NAME' or 'property list COUNT_TYPE "
                  "TYPE NAME'");
      }
      elements.back().properties.push_back(p);
    } else {
      fail_line(path, number,
                "'" + shown(keyword) +
                    "' in the header (expected format, element, property, comment "
                    "or end_header)");
    }
  }
  if (!ended) fail(path, "the header has no end_header line (a truncated or damaged PLY file)");
  if (!format) fail(path, "the header has no format line");

  // Roles of the elements and properties
  const PlyElement* vertex_element = nullptr;
  for (const PlyElement& e : elements) {
    if (e.name == "vertex") vertex_element = &e;
  }
  if (vertex_element == nullptr) fail(path, "the header declares no 'element vertex'");
  if (vertex_element->count > static_cast<std::uint64_t>(INT_MAX)) {
    fail_line(path, vertex_element->line, "too many vertices");
  }
  const long long n_vertices = static_cast<long long>(vertex_element->count);

  PlyValues values(text, lines.offset(), lines.number() + 1, *format);
  std::vector<std::string> ignored_properties, ignored_elements;
  std::vector<int> polygon;
  std::size_t polygons = 0;
  for (const PlyElement& e : elements) {
    const bool is_vertex = &e == vertex_element;
    const bool is_face = e.name == "face";
    const bool is_edge = e.name == "edge";
    int role[3] = {-1, -1, -1};  // vertex: x y z; edge: vertex1 vertex2
    int index_list = -1;         // face: vertex_indices
    for (std::size_t k = 0; k < e.properties.size(); ++k) {
      const PlyProperty& p = e.properties[k];
      bool used = false;
      if (is_vertex && !p.list) {
        for (int c = 0; c < 3; ++c) {
          if (p.name == std::string(1, static_cast<char>('x' + c))) {
            role[c] = int(k);
            used = true;
          }
        }
      } else if (is_face && p.list && (p.name == "vertex_indices" || p.name == "vertex_index")) {
        if (!ply_integral(p.type)) {
          fail_line(path, e.line, "face property '" + p.name + "' must hold integers");
        }
        index_list = int(k);
        used = true;
      } else if (is_edge && !p.list && (p.name == "vertex1" || p.name == "vertex2")) {
        role[p.name == "vertex1" ? 0 : 1] = int(k);
        used = true;
      }
      if (!used && (is_vertex || is_face)) ignored_properties.push_back(e.name + "." + p.name);
    }
    if (is_vertex) {
      for (int c = 0; c < 3; ++c) {
        if (role[c] < 0) {
          fail_line(path, e.line,
                    std::string("element vertex has no property ") + char('x' + c) +
                        " (expected x, y and z)");
        }
      }
    }
    if (is_face && index_list < 0) {
      fail_line(path, e.line, "element face has no list property vertex_indices");
    }
    const bool edges = is_edge && role[0] >= 0 && role[1] >= 0;
    if (!is_vertex && !is_face && !edges) {
      ignored_elements.push_back(e.name + " (" + std::to_string(e.count) + ")");
    }

    const auto truncated = [&](std::uint64_t instance) {
      std::string declared;
      for (const PlyElement& d : elements) {
        declared += (declared.empty() ? "" : ", ") + std::to_string(d.count) + " " + d.name;
      }
      fail(path, "truncated: the data ends in " + e.name + " " + std::to_string(instance) + " of " +
                     std::to_string(e.count) + " (the header declares " + declared + ")");
    };
    // Binary: refuse a header that promises more than the file holds before reserving room.
    std::size_t least = 0;  // bytes per instance at the least (scalars and list counts)
    for (const PlyProperty& p : e.properties) least += ply_size(p.list ? p.count_type : p.type);
    if (*format != PlyFormat::Ascii && least > 0 && e.count > values.remaining() / least) {
      std::string declared;
      for (const PlyElement& d : elements) {
        declared += (declared.empty() ? "" : ", ") + std::to_string(d.count) + " " + d.name;
      }
      fail(path, "truncated: the header declares " + std::to_string(e.count) + " " + e.name +
                     " elements (at least " + std::to_string(e.count * least) +
                     " bytes; it "
                     "declares " +
                     declared + ") but only " + str(values.remaining()) +
                     " bytes of data are left");
    }
    if (is_vertex) s.vertices.reserve(std::min<std::uint64_t>(e.count, values.remaining()));

    for (std::uint64_t i = 0; i < e.count; ++i) {
      Eigen::Vector3d position = Eigen::Vector3d::Zero();
      long long ends[2] = {0, 0};
      for (std::size_t k = 0; k < e.properties.size(); ++k) {
        const PlyProperty& p = e.properties[k];
        double value = 0;
        const auto get = [&](PlyType type) {
          const PlyValues::Got got = values.next(type, value);
          if (got == PlyValues::Got::End) truncated(i);
          if (got == PlyValues::Got::Bad) {
            fail_line(path, values.line(),
                      e.name + " " + std::to_string(i) + " property " + p.name + ": '" +
                          shown(values.token()) + "' is not " +
                          (ply_integral(type) ? "an integer" : "a number"));
          }
        };
        if (p.list) {
          get(p.count_type);
          if (value < 0) {
            fail(path,
                 e.name + " " + std::to_string(i) + ": negative list length " + real_text(value));
          }
          const auto n = static_cast<std::size_t>(value);
          if (int(k) == index_list) {
            if (n < 3) {
              fail(path, "face " + std::to_string(i) + " has " + str(n) +
                             " vertices (expected at least 3)");
            }
            polygon.clear();
            for (std::size_t j = 0; j < n; ++j) {
              get(p.type);
              if (value < 0 || value >= static_cast<double>(n_vertices)) {
                fail(path, "face " + std::to_string(i) + " refers to vertex " + real_text(value) +
                               " but there are " + std::to_string(n_vertices) + " vertices");
              }
              polygon.push_back(static_cast<int>(value));
            }
            if (n > 3) ++polygons;
            add_fan(s, polygon);
          } else {
            for (std::size_t j = 0; j < n; ++j) get(p.type);
          }
        } else {
          get(p.type);
          if (is_vertex) {
            for (int c = 0; c < 3; ++c) {
              if (role[c] == int(k)) position[c] = value;
            }
          } else if (edges) {
            for (int c = 0; c < 2; ++c) {
              if (role[c] == int(k)) {
                if (!ply_integral(p.type) || value < 0 ||
                    value >= static_cast<double>(n_vertices)) {
                  fail(path, "edge " + std::to_string(i) + " refers to vertex " + real_text(value) +
                                 " but there are " + std::to_string(n_vertices) + " vertices");
                }
                ends[c] = static_cast<long long>(value);
              }
            }
          }
        }
      }
      if (is_vertex) {
        if (!position.allFinite()) {
          fail(path, "vertex " + std::to_string(i) + " has a non-finite coordinate (" +
                         real_text(position.x()) + ", " + real_text(position.y()) + ", " +
                         real_text(position.z()) + ")");
        }
        s.vertices.push_back(position);
      } else if (edges) {
        s.lines.push_back({static_cast<int>(ends[0]), static_cast<int>(ends[1])});
      }
    }
  }
  std::string left;
  if (values.leftover(left)) {
    fail(path, left +
                   " after the last element the header declares (the header and the data do "
                   "not agree)");
  }
  if (polygons > 0) result.notes.push_back(polygons_note(polygons));
  const auto join = [](const std::vector<std::string>& items) {
    std::string out;
    for (const std::string& item : items) out += (out.empty() ? "" : ", ") + item;
    return out;
  };
  if (!ignored_properties.empty()) {
    result.notes.push_back("properties ignored: " + join(ignored_properties));
  }
  if (!ignored_elements.empty()) {
    result.notes.push_back("elements ignored: " + join(ignored_elements));
  }
  return result;
}

// ---------------------------------------------------------------------------------------------
// OFF

ReadResult read_off(const std::string& path, const std::string& text) {
  require_text(path, text, "OFF");
  ReadResult result;
  result.format = "off";
  Surface& s = result.surface;

  Lines lines(text, text_start(text));
  std::vector<std::string_view> tokens;
  std::size_t number = 0;
  // The next line with something else than a comment, split into `tokens`.
  const auto next = [&]() {
    std::string_view line;
    while (lines.next(line)) {
      split(strip_comment(line), tokens);
      if (!tokens.empty()) {
        number = lines.number();
        return true;
      }
    }
    return false;
  };
  if (!next()) fail(path, "no OFF header and no counts");
  std::size_t first = 0;  // where the counts start in `tokens`
  const std::string keyword(tokens[0]);
  long long probe = 0;
  if (keyword.size() >= 3 && keyword.substr(keyword.size() - 3) == "OFF") {
    const std::string prefix = keyword.substr(0, keyword.size() - 3);
    if (prefix.find('4') != std::string::npos || prefix.find('n') != std::string::npos) {
      fail_line(path, number, "only 3-D OFF is supported (this file is " + shown(keyword) + ")");
    }
    for (char c : prefix) {
      if (std::string_view("STCN").find(c) == std::string_view::npos) {
        fail_line(path, number, "unknown OFF variant '" + shown(keyword) + "'");
      }
    }
    if (tokens.size() > 1 && upper(tokens[1]) == "BINARY") {
      fail_line(path, number, "binary OFF is not supported (only ASCII OFF)");
    }
    if (tokens.size() > 1) {
      first = 1;  // "OFF nv nf ne" on one line
    } else if (!next()) {
      fail(path, "the file ends before the vertex and face counts");
    }
  } else if (!parse_integer(keyword, probe)) {
    fail_line(path, number,
              "not an OFF file: expected 'OFF' or the vertex, face and edge counts, "
              "found '" +
                  shown(keyword) + "'");
  }
  const std::size_t header_line = number;
  long long nv = -1, nf = -1;
  if (tokens.size() < first + 2 || !parse_integer(tokens[first], nv) ||
      !parse_integer(tokens[first + 1], nf) || nv < 0 || nf < 0 || nv > INT_MAX) {
    fail_line(path, number, "expected the vertex, face and edge counts");
  }
  const auto declared = [&]() {
    return " (line " + str(header_line) + " declares " + std::to_string(nv) + " vertices and " +
           std::to_string(nf) + " faces)";
  };
  s.vertices.reserve(static_cast<std::size_t>(std::min<long long>(nv, text.size())));
  bool vertex_extras = false, face_extras = false;
  for (long long v = 0; v < nv; ++v) {
    if (!next())
      fail(path, "truncated: the file ends after " + std::to_string(v) + " vertices" + declared());
    if (tokens.size() < 3) {
      fail_line(path, number, "vertex " + std::to_string(v) + ": expected x y z");
    }
    Eigen::Vector3d p;
    for (int k = 0; k < 3; ++k) {
      if (!parse_real(tokens[k], p[k])) {
        fail_line(path, number,
                  "vertex " + std::to_string(v) + ": '" + shown(tokens[k]) + "' is not a number");
      }
    }
    if (!p.allFinite()) {
      fail_line(path, number, "vertex " + std::to_string(v) + " has a non-finite coordinate");
    }
    vertex_extras = vertex_extras || tokens.size() > 3;
    s.vertices.push_back(p);
  }
  std::vector<int> polygon;
  std::size_t polygons = 0;
  for (long long f = 0; f < nf; ++f) {
    if (!next())
      fail(path, "truncated: the file ends after " + std::to_string(f) + " faces" + declared());
    long long n = 0;
    if (!parse_integer(tokens[0], n) || n < 0) {
      fail_line(path, number,
                "face " + std::to_string(f) + ": expected its vertex count, found '" +
                    shown(tokens[0]) + "'");
    }
    if (n < 3) {
      fail_line(path, number,
                "face " + std::to_string(f) + " has " + std::to_string(n) +
                    " vertices (expected at least 3)");
    }
    if (static_cast<long long>(tokens.size()) < n + 1) {
      fail_line(path, number,
                "face " + std::to_string(f) + " has " + std::to_string(n) +
                    " vertices but the line lists " + str(tokens.size() - 1));
    }
    polygon.clear();
    for (long long k = 1; k <= n; ++k) {
      long long index = 0;
      if (!parse_integer(tokens[k], index)) {
        fail_line(
            path, number,
            "face " + std::to_string(f) + ": '" + shown(tokens[k]) + "' is not a vertex index");
      }
      if (index < 0 || index >= nv) {
        fail_line(path, number,
                  "face " + std::to_string(f) + " refers to vertex " + std::to_string(index) +
                      " but there are " + std::to_string(nv) + " vertices");
      }
      polygon.push_back(static_cast<int>(index));
    }
    if (n > 3) ++polygons;
    face_extras = face_extras || static_cast<long long>(tokens.size()) > n + 1;
    add_fan(s, polygon);
  }
  if (next()) {
    fail_line(path, number, "'" + shown(tokens[0]) + "' after the last face" + declared());
  }
  if (polygons > 0) result.notes.push_back(polygons_note(polygons));
  if (vertex_extras) result.notes.push_back("per-vertex values after x y z ignored");
  if (face_extras) result.notes.push_back("per-face colours ignored");
  return result;
}

// ---------------------------------------------------------------------------------------------
// VTK legacy, ASCII POLYDATA

// VTK's legacy writer encodes blanks, '%' and non-ASCII bytes in names as %XX.
std::string vtk_decode(std::string_view name) {
  std::string out;
  for (std::size_t i = 0; i < name.size(); ++i) {
    if (name[i] == '%' && i + 2 < name.size() &&
        std::isxdigit(static_cast<unsigned char>(name[i + 1])) &&
        std::isxdigit(static_cast<unsigned char>(name[i + 2]))) {
      out += static_cast<char>(std::stoi(std::string(name.substr(i + 1, 2)), nullptr, 16));
      i += 2;
    } else {
      out += name[i];
    }
  }
  return out;
}

std::string vtk_encode(const std::string& name) {
  if (name.empty()) return "unnamed";
  std::string out;
  for (char ch : name) {
    const auto c = static_cast<unsigned char>(ch);
    if (c <= ' ' || c > '~' || c == '%') {
      char buf[4];
      std::snprintf(buf, sizeof buf, "%%%02X", c);
      out += buf;
    } else {
      out += ch;
    }
  }
  return out;
}

bool vtk_numeric_type(const std::string& type) {
  static const char* const kTypes[] = {"bit",
                                       "unsigned_char",
                                       "char",
                                       "unsigned_short",
                                       "short",
                                       "unsigned_int",
                                       "int",
                                       "unsigned_long",
                                       "long",
                                       "float",
                                       "double",
                                       "vtkidtype",
                                       "vtktypeint8",
                                       "vtktypeuint8",
                                       "vtktypeint16",
                                       "vtktypeuint16",
                                       "vtktypeint32",
                                       "vtktypeuint32",
                                       "vtktypeint64",
                                       "vtktypeuint64",
                                       "vtktypefloat32",
                                       "vtktypefloat64"};
  const std::string t = lower(type);
  for (const char* k : kTypes) {
    if (t == k) return true;
  }
  return false;
}

class VtkReader {
 public:
  VtkReader(const std::string& path, const std::string& text) : path_(path), text_(text) {}

  ReadResult read() {
    require_text(path_, text_, "VTK");
    Lines header(text_, text_start(text_));
    std::string_view line;
    header.next(line);
    if (lower(std::string(line.substr(0, 22))) != "# vtk datafile version") {
      fail_line(path_, 1,
                "not a VTK legacy file (expected '# vtk DataFile Version x.x', found '" +
                    shown(line) + "')");
    }
    if (!header.next(line)) fail(path_, "the file ends after its first line (expected a title)");
    if (!header.next(line)) fail(path_, "the file ends after its title (expected ASCII)");
    const std::string encoding = upper(trim(line));
    if (encoding == "BINARY") {
      fail_line(path_, 3, "only ASCII POLYDATA is supported (this file is BINARY)");
    }
    if (encoding != "ASCII") {
      fail_line(path_, 3, "expected ASCII or BINARY, found '" + shown(trim(line)) + "'");
    }
    pos_ = header.offset();
    line_ = 4;

    std::string_view token;
    if (!next(token)) fail(path_, "no DATASET after the header (expected DATASET POLYDATA)");
    if (upper(token) != "DATASET") {
      fail_line(path_, line_,
                "only ASCII POLYDATA is supported (expected DATASET POLYDATA, found '" +
                    shown(token) + "')");
    }
    if (!next(token)) fail(path_, "the file ends after DATASET");
    if (upper(token) != "POLYDATA") {
      fail_line(path_, line_,
                "only ASCII POLYDATA is supported (this file holds DATASET " + shown(token) + ")");
    }

    Section section = Section::None;
    long long section_count = 0;
    while (next(token)) {
      const std::string keyword = upper(token);
      const std::size_t at = line_;
      if (keyword == "POINTS") {
        read_points();
      } else if (keyword == "VERTICES" || keyword == "LINES" || keyword == "POLYGONS" ||
                 keyword == "TRIANGLE_STRIPS") {
        read_cell_section(keyword);
      } else if (keyword == "POINT_DATA" || keyword == "CELL_DATA") {
        section_count = count(keyword.c_str());
        section = keyword == "POINT_DATA" ? Section::Point : Section::Cell;
        if (section == Section::Point) {
          if (!have_points_) fail_line(path_, at, "POINT_DATA before POINTS");
          if (section_count != static_cast<long long>(result_.surface.vertices.size())) {
            fail_line(path_, at,
                      "POINT_DATA " + std::to_string(section_count) + " but there are " +
                          str(result_.surface.vertices.size()) + " points");
          }
        }
      } else if (keyword == "FIELD") {
        read_field(section, section_count);
      } else if (keyword == "METADATA") {
        skip_metadata();
      } else if (keyword == "SCALARS" || keyword == "COLOR_SCALARS" || keyword == "VECTORS" ||
                 keyword == "NORMALS" || keyword == "TEXTURE_COORDINATES" || keyword == "TENSORS" ||
                 keyword == "TENSORS6" || keyword == "GLOBAL_IDS" || keyword == "PEDIGREE_IDS" ||
                 keyword == "LOOKUP_TABLE") {
        if (section == Section::None) {
          fail_line(path_, at, keyword + " outside POINT_DATA and CELL_DATA");
        }
        read_attribute(keyword, section, section_count);
      } else {
        fail_line(path_, at,
                  "unexpected '" + shown(token) +
                      "' (expected POINTS, VERTICES, LINES, POLYGONS, TRIANGLE_STRIPS, "
                      "POINT_DATA, CELL_DATA or a data attribute)");
      }
    }
    if (!have_points_) fail(path_, "no POINTS section");
    build();
    return std::move(result_);
  }

 private:
  enum class Section { None, Point, Cell };
  struct Cells {
    std::string keyword;
    std::size_t line = 0;
    std::vector<long long> offsets;  // cells + 1
    std::vector<long long> connectivity;
  };

  bool next(std::string_view& token) {
    while (pos_ < text_.size() && is_blank(text_[pos_])) {
      if (text_[pos_] == '\n') ++line_;
      ++pos_;
    }
    if (pos_ >= text_.size()) return false;
    const std::size_t start = pos_;
    while (pos_ < text_.size() && !is_blank(text_[pos_])) ++pos_;
    token = std::string_view(text_).substr(start, pos_ - start);
    return true;
  }
  std::string_view need(const std::string& what) {
    std::string_view token;
    if (!next(token)) fail(path_, "the file ends where " + what + " was expected");
    return token;
  }
  // The next token, without taking it.
  std::string_view peek() {
    const std::size_t pos = pos_, line = line_;
    std::string_view token;
    if (!next(token)) token = {};
    pos_ = pos;
    line_ = line;
    return token;
  }
  // What is left of the current line (and moves to the next one).
  std::string_view rest_of_line() {
    std::size_t end = text_.find('\n', pos_);
    if (end == std::string::npos) end = text_.size();
    const std::string_view rest = std::string_view(text_).substr(pos_, end - pos_);
    pos_ = end;
    return trim(rest);
  }
  long long count(const std::string& what) {
    const std::string_view token = need(what + " count");
    long long n = 0;
    if (!parse_integer(token, n) || n < 0) {
      fail_line(path_, line_, what + ": expected a count, found '" + shown(token) + "'");
    }
    return n;
  }
  void data_type(const std::string& what) {
    const std::string_view token = need(what + " data type");
    const std::string type(token);
    if (lower(type) == "string" || lower(type) == "utf8_string") {
      fail_line(path_, line_, what + ": string arrays are not supported");
    }
    if (!vtk_numeric_type(type)) {
      fail_line(path_, line_, what + ": unknown data type '" + shown(token) + "'");
    }
  }
  double value(const std::string& what) {
    const std::string_view token = need(what);
    double v = 0;
    if (!parse_real(token, v)) {
      fail_line(path_, line_, what + ": '" + shown(token) + "' is not a number");
    }
    return v;
  }
  long long integer(const std::string& what) {
    const std::string_view token = need(what);
    long long v = 0;
    if (!parse_integer(token, v)) {
      fail_line(path_, line_, what + ": '" + shown(token) + "' is not an integer");
    }
    return v;
  }
  // Values are read one by one: a header that promises more than the file holds ends in a
  // "file ends" error, not in a huge allocation.
  std::size_t reservable(long long n) const {
    return static_cast<std::size_t>(std::min<long long>(n, (text_.size() - pos_) / 2 + 1));
  }

  void read_points() {
    if (have_points_) fail_line(path_, line_, "a second POINTS section");
    const long long n = count("POINTS");
    if (n > INT_MAX) fail_line(path_, line_, "too many points");
    data_type("POINTS");
    Surface& s = result_.surface;
    s.vertices.reserve(reservable(n));
    for (long long i = 0; i < n; ++i) {
      Eigen::Vector3d p;
      for (int k = 0; k < 3; ++k) p[k] = value("point " + std::to_string(i) + " coordinate");
      if (!p.allFinite()) {
        fail_line(path_, line_,
                  "point " + std::to_string(i) + " has a non-finite coordinate (" +
                      real_text(p.x()) + ", " + real_text(p.y()) + ", " + real_text(p.z()) + ")");
      }
      s.vertices.push_back(p);
    }
    have_points_ = true;
  }

  void read_cell_section(const std::string& keyword) {
    Cells cells;
    cells.keyword = keyword;
    cells.line = line_;
    const long long n = count(keyword);
    const long long size = count(keyword + " size");
    if (upper(peek()) == "OFFSETS") {
      // VTK 5: "KEYWORD n_offsets n_connectivity", OFFSETS type, values, CONNECTIVITY type, values
      std::string_view token;
      next(token);
      data_type(keyword + " OFFSETS");
      cells.offsets.reserve(reservable(n));
      for (long long i = 0; i < n; ++i) cells.offsets.push_back(integer(keyword + " offset"));
      const std::string_view word = need("CONNECTIVITY");
      if (upper(word) != "CONNECTIVITY") {
        fail_line(path_, line_, keyword + ": expected CONNECTIVITY, found '" + shown(word) + "'");
      }
      data_type(keyword + " CONNECTIVITY");
      cells.connectivity.reserve(reservable(size));
      for (long long i = 0; i < size; ++i) {
        cells.connectivity.push_back(integer(keyword + " connectivity"));
      }
      if (cells.offsets.empty()) cells.offsets.push_back(0);
      if (cells.offsets.front() != 0 || cells.offsets.back() != size) {
        fail_line(path_, cells.line,
                  keyword + ": the offsets must run from 0 to " + std::to_string(size));
      }
      for (std::size_t i = 1; i < cells.offsets.size(); ++i) {
        if (cells.offsets[i] < cells.offsets[i - 1]) {
          fail_line(path_, cells.line, keyword + ": offset " + str(i) + " decreases");
        }
      }
    } else {
      // Classic: "KEYWORD n size", then n cells "k i1 ... ik" holding `size` numbers in all.
      cells.offsets.reserve(reservable(n) + 1);
      cells.offsets.push_back(0);
      long long read = 0;
      for (long long c = 0; c < n; ++c) {
        const long long k = integer(keyword + " cell " + std::to_string(c) + " size");
        if (k < 0 || read + 1 + k > size) {
          fail_line(path_, line_,
                    keyword + ": cell " + std::to_string(c) + " has " + std::to_string(k) +
                        " points, beyond the size " + std::to_string(size) + " declared at line " +
                        str(cells.line));
        }
        for (long long j = 0; j < k; ++j) {
          cells.connectivity.push_back(integer(keyword + " cell " + std::to_string(c)));
        }
        read += 1 + k;
        cells.offsets.push_back(static_cast<long long>(cells.connectivity.size()));
      }
      if (read != size) {
        fail_line(path_, cells.line,
                  keyword + ": the " + std::to_string(n) + " cells hold " + std::to_string(read) +
                      " numbers, not the " + std::to_string(size) + " declared");
      }
    }
    cells_.push_back(std::move(cells));
  }

  // "SCALARS name type [components]" + optional "LOOKUP_TABLE name", "VECTORS name type", ...
  void read_attribute(const std::string& keyword, Section section, long long n) {
    const std::size_t at = line_;
    const std::string name = vtk_decode(need(keyword + " name"));
    int components = 1;
    if (keyword == "LOOKUP_TABLE") {
      // A colour table: "LOOKUP_TABLE name size", then size RGBA values.
      const long long size = count("LOOKUP_TABLE size");
      for (long long i = 0; i < 4 * size; ++i) value("LOOKUP_TABLE value");
      return;
    }
    if (keyword == "SCALARS") {
      data_type(keyword);
      const std::string_view rest = rest_of_line();
      if (!rest.empty()) {
        long long c = 0;
        if (!parse_integer(rest, c) || c < 1 || c > 4) {
          fail_line(
              path_, at,
              "SCALARS " + name + ": expected 1 to 4 components, found '" + shown(rest) + "'");
        }
        components = static_cast<int>(c);
      }
      if (upper(peek()) == "LOOKUP_TABLE") {
        std::string_view token;
        next(token);
        need("LOOKUP_TABLE name");
      }
    } else if (keyword == "COLOR_SCALARS") {
      const long long c = count("COLOR_SCALARS components");
      if (c < 1 || c > 16) fail_line(path_, at, "COLOR_SCALARS " + name + ": bad component count");
      components = static_cast<int>(c);
    } else if (keyword == "TEXTURE_COORDINATES") {
      const long long c = count("TEXTURE_COORDINATES dimension");
      if (c < 1 || c > 3)
        fail_line(path_, at, "TEXTURE_COORDINATES " + name + ": dimension 1 to 3");
      components = static_cast<int>(c);
      data_type(keyword);
    } else {
      data_type(keyword);
      if (keyword == "VECTORS" || keyword == "NORMALS") components = 3;
      if (keyword == "TENSORS") components = 9;
      if (keyword == "TENSORS6") components = 6;
    }
    read_array(name, components, n, section);
  }

  void read_array(const std::string& name, int components, long long tuples, Section section) {
    DataArray array;
    array.name = name;
    array.components = components;
    const long long total = tuples * components;
    if (section == Section::Point) array.values.reserve(reservable(total));
    for (long long i = 0; i < total; ++i) {
      const double v = value("array '" + name + "' value");
      if (section == Section::Point) {
        if (!std::isfinite(v)) {
          fail_line(path_, line_,
                    "array '" + name + "' has a non-finite value at point " +
                        std::to_string(i / components));
        }
        array.values.push_back(v);
      }
    }
    if (section == Section::Point) {
      result_.surface.point_data.push_back(std::move(array));
    } else {
      ignored_.push_back(name);
    }
  }

  // "FIELD name n", then n arrays "name components tuples type" + values.
  void read_field(Section section, long long n) {
    need("FIELD name");
    const long long arrays = count("FIELD arrays");
    for (long long a = 0; a < arrays; ++a) {
      const std::size_t at = line_;
      const std::string name = vtk_decode(need("FIELD array name"));
      const long long components = count("FIELD array " + name + " components");
      const long long tuples = count("FIELD array " + name + " tuples");
      data_type("FIELD array " + name);
      if (components < 1 || components > 1000) {
        fail_line(path_, at, "FIELD array " + name + ": bad component count");
      }
      if (section == Section::Point && tuples != n) {
        fail_line(path_, at,
                  "FIELD array " + name + " has " + std::to_string(tuples) +
                      " tuples but there are " + std::to_string(n) + " points");
      }
      read_array(name, static_cast<int>(components), tuples,
                 section == Section::Point ? Section::Point : Section::Cell);
    }
  }

  // VTK 8+ writes "METADATA" blocks after arrays; they end at an empty line.
  void skip_metadata() {
    rest_of_line();
    while (pos_ < text_.size()) {
      ++pos_;  // the '\n'
      ++line_;
      const std::string_view line = rest_of_line();
      if (line.empty()) return;
    }
  }

  void build() {
    Surface& s = result_.surface;
    const long long n = static_cast<long long>(s.vertices.size());
    std::size_t polygons = 0, strips = 0, strip_triangles = 0, vertex_cells = 0;
    std::vector<int> polygon;
    for (const Cells& cells : cells_) {
      const std::size_t n_cells = cells.offsets.size() - 1;
      for (std::size_t c = 0; c < n_cells; ++c) {
        polygon.clear();
        for (long long j = cells.offsets[c]; j < cells.offsets[c + 1]; ++j) {
          const long long v = cells.connectivity[j];
          if (v < 0 || v >= n) {
            fail_line(path_, cells.line,
                      cells.keyword + " cell " + str(c) + " refers to point " + std::to_string(v) +
                          " but there are " + std::to_string(n) + " points");
          }
          polygon.push_back(static_cast<int>(v));
        }
        const std::size_t k = polygon.size();
        if (cells.keyword == "VERTICES") {
          ++vertex_cells;
        } else if (cells.keyword == "LINES") {
          if (k < 2) {
            fail_line(path_, cells.line,
                      "LINES cell " + str(c) + " has " + str(k) + " points (expected at least 2)");
          }
          for (std::size_t j = 0; j + 1 < k; ++j) s.lines.push_back({polygon[j], polygon[j + 1]});
        } else if (cells.keyword == "POLYGONS") {
          if (k < 3) {
            fail_line(
                path_, cells.line,
                "POLYGONS cell " + str(c) + " has " + str(k) + " points (expected at least 3)");
          }
          if (k > 3) ++polygons;
          add_fan(s, polygon);
        } else {  // TRIANGLE_STRIPS
          if (k < 3) {
            fail_line(path_, cells.line,
                      "TRIANGLE_STRIPS cell " + str(c) + " has " + str(k) +
                          " points (expected at least 3)");
          }
          ++strips;
          for (std::size_t j = 0; j + 2 < k; ++j) {
            if (j % 2 == 0) {
              s.triangles.push_back({polygon[j], polygon[j + 1], polygon[j + 2]});
            } else {
              s.triangles.push_back({polygon[j + 1], polygon[j], polygon[j + 2]});
            }
            ++strip_triangles;
          }
        }
      }
    }
    if (polygons > 0) result_.notes.push_back(polygons_note(polygons));
    if (strips > 0) {
      result_.notes.push_back(str(strips) + " triangle strips split into " + str(strip_triangles) +
                              " triangles");
    }
    if (vertex_cells > 0) result_.notes.push_back(str(vertex_cells) + " VERTICES cells ignored");
    if (!ignored_.empty()) {
      std::string names;
      for (const std::string& name : ignored_) names += (names.empty() ? "" : ", ") + name;
      result_.notes.push_back("cell and field data ignored: " + names);
    }
  }

  const std::string& path_;
  const std::string& text_;
  std::size_t pos_ = 0;
  std::size_t line_ = 1;
  bool have_points_ = false;
  std::vector<Cells> cells_;
  std::vector<std::string> ignored_;
  ReadResult result_{{}, "vtk", {}};
};

// ---------------------------------------------------------------------------------------------
// STL (assimp, then welding)

// Checks that the bytes are a binary or an ASCII STL; returns true for binary.
bool check_stl(const std::string& path, const std::string& bytes) {
  const std::size_t size = bytes.size();
  if (size >= 84) {
    std::uint32_t facets = 0;
    std::memcpy(&facets, bytes.data() + 80, 4);  // little endian, as the host
    if (!host_little_endian()) {
      facets =
          (facets >> 24) | ((facets >> 8) & 0xff00u) | ((facets << 8) & 0xff0000u) | (facets << 24);
    }
    const std::uint64_t expected = 84 + 50ull * facets;
    if (expected == size) {
      if (facets == 0) {
        fail(path, "no triangles (0 vertices, 0 lines: a point cloud/polyline, not a surface)");
      }
      return true;  // binary
    }
    const std::size_t start = bytes.find_first_not_of(" \t\r\n");
    const bool solid = start != std::string::npos && bytes.compare(start, 5, "solid") == 0;
    if (solid && bytes.find('\0') == std::string::npos) return false;  // ASCII
    fail(path, "not a valid STL file: as binary STL, its header declares " +
                   std::to_string(facets) + " facets, which take 84 + 50 x " +
                   std::to_string(facets) + " = " + std::to_string(expected) +
                   " bytes, but the file has " + str(size) + " bytes (truncated or not an STL)" +
                   (solid ? "; it begins with 'solid' but holds binary data, so it is not ASCII STL"
                          : "; and it does not begin with 'solid' as ASCII STL does"));
  }
  const std::size_t start = bytes.find_first_not_of(" \t\r\n");
  if (start == std::string::npos || bytes.compare(start, 5, "solid") != 0 ||
      bytes.find('\0') != std::string::npos) {
    fail(path, "not a valid STL file: " + str(size) +
                   " bytes, too short for a binary STL (an 80-byte header and a facet count "
                   "come first) and not ASCII STL (which begins with 'solid')");
  }
  return false;
}

// The corners of a binary STL's facets, in file order (3 per facet), as doubles. assimp reads
// the same, but a direct pass over the bytes already in memory is several times faster.
Surface binary_stl_corners(const std::string& path, const std::string& bytes) {
  std::uint32_t facets = 0;
  std::memcpy(&facets, bytes.data() + 80, 4);
  Surface raw;
  raw.vertices.reserve(3 * std::size_t(facets));
  raw.triangles.reserve(facets);
  for (std::uint32_t f = 0; f < facets; ++f) {
    const char* corner = bytes.data() + 84 + 50 * std::size_t(f) + 12;   // after the normal
    for (int c = 0; c < 3; ++c) {
      float xyz[3];
      std::memcpy(xyz, corner + 12 * c, 12);
      const Eigen::Vector3d v(xyz[0], xyz[1], xyz[2]);
      if (!v.allFinite())
        fail(path, "facet " + std::to_string(f) + " vertex " + std::to_string(c) + " has a non-finite coordinate");
      raw.vertices.push_back(v);
    }
    const int first = int(3 * f);
    raw.triangles.push_back({first, first + 1, first + 2});
  }
  // one region, named as assimp names an STL's single mesh
  raw.region_names = {"mesh 0"};
  raw.triangle_region.assign(raw.triangles.size(), 0);
  return raw;
}

struct BitsHash {
  std::size_t operator()(const std::array<std::uint64_t, 3>& b) const {
    std::uint64_t h = 1469598103934665603ull;
    for (std::uint64_t x : b) {
      h ^= x;
      h *= 1099511628211ull;
      h ^= h >> 29;
    }
    return static_cast<std::size_t>(h);
  }
};

ReadResult read_stl(const std::string& path, const std::string& bytes) {
  const bool binary = check_stl(path, bytes) && host_little_endian();
  detail::AssimpRead read;
  if (binary) read.surface = binary_stl_corners(path, bytes);
  else read = detail::read_with_assimp(path, "stl");
  ReadResult result;
  result.format = "stl";
  result.notes = std::move(read.notes);
  Surface& s = result.surface;
  const Surface& raw = read.surface;
  // Weld: one vertex per distinct bit pattern, in order of first appearance.
  std::unordered_map<std::array<std::uint64_t, 3>, int, BitsHash> index;
  index.reserve(raw.vertices.size());
  std::vector<int> map(raw.vertices.size());
  for (std::size_t i = 0; i < raw.vertices.size(); ++i) {
    std::array<std::uint64_t, 3> bits;
    for (int k = 0; k < 3; ++k) std::memcpy(&bits[k], &raw.vertices[i][k], 8);
    const auto [it, inserted] = index.emplace(bits, static_cast<int>(s.vertices.size()));
    if (inserted) s.vertices.push_back(raw.vertices[i]);
    map[i] = it->second;
  }
  for (const auto& t : raw.triangles) s.triangles.push_back({map[t[0]], map[t[1]], map[t[2]]});
  for (const auto& l : raw.lines) s.lines.push_back({map[l[0]], map[l[1]]});
  s.triangle_region = raw.triangle_region;
  s.region_names = raw.region_names;
  if (!raw.triangles.empty()) {
    result.notes.push_back(str(raw.triangles.size()) + " facets: their " +
                           str(raw.vertices.size()) + " corners welded into " +
                           str(s.vertices.size()) +
                           " vertices where bit-identical (STL stores no connectivity)");
  }
  return result;
}

// ---------------------------------------------------------------------------------------------
// PML

ReadResult read_pml_surface(const std::string& path) {
  const PmlModel model = read_pml(path);
  ReadResult result;
  result.format = "pml";
  Surface& s = result.surface;
  std::unordered_map<int, int> position;
  position.reserve(model.atom_list.size());
  for (const PmlAtom& atom : model.atom_list) {
    position.emplace(atom.index, static_cast<int>(s.vertices.size()));
    s.vertices.push_back(atom.position);
  }
  for (std::size_t i = 0; i < s.vertices.size(); ++i) {
    if (!s.vertices[i].allFinite()) {
      fail(path,
           "atom " + std::to_string(model.atom_list[i].index) + " has a non-finite coordinate");
    }
  }
  std::map<std::string, std::size_t> ignored;
  std::size_t poly_lines = 0;
  for (const PmlStructuralComponent* sc : model.structural_components()) {
    int region = -1;
    for (const PmlCell& cell : sc->cells) {
      const bool triangle = cell.type == "TRIANGLE";
      const bool poly_line = cell.type == "POLY_LINE";
      if (!triangle && !poly_line) {
        ++ignored[cell.type];
        continue;
      }
      std::vector<int> at;
      for (int index : cell.atoms) {
        const auto it = position.find(index);
        if (it == position.end()) {
          fail(path, "component '" + sc->name + "' cell " + std::to_string(cell.index) +
                         " refers to atom " + std::to_string(index) +
                         ", which is not in the atom list");
        }
        at.push_back(it->second);
      }
      if (triangle) {
        if (at.size() != 3) {
          fail(path, "component '" + sc->name + "' cell " + std::to_string(cell.index) +
                         " is a TRIANGLE with " + str(at.size()) + " atoms (expected 3)");
        }
        if (region < 0) {
          region = static_cast<int>(s.region_names.size());
          s.region_names.push_back(sc->name);
        }
        s.triangles.push_back({at[0], at[1], at[2]});
        s.triangle_region.push_back(region);
      } else {
        if (at.size() < 2) {
          fail(path, "component '" + sc->name + "' cell " + std::to_string(cell.index) +
                         " is a POLY_LINE with " + str(at.size()) + " atoms (expected 2 or more)");
        }
        ++poly_lines;
        for (std::size_t j = 0; j + 1 < at.size(); ++j) s.lines.push_back({at[j], at[j + 1]});
      }
    }
  }
  if (poly_lines > 0) {
    result.notes.push_back(str(poly_lines) + " POLY_LINE cells read as " + str(s.lines.size()) +
                           " line segments");
  }
  if (!ignored.empty()) {
    std::string list;
    for (const auto& [type, n] : ignored) list += (list.empty() ? "" : ", ") + str(n) + " " + type;
    result.notes.push_back("cells other than TRIANGLE and POLY_LINE ignored: " + list);
  }
  return result;
}

// ---------------------------------------------------------------------------------------------
// Reading: the file itself

const char* const kReadable = ".stl, .obj, .ply, .off, .gltf, .glb, .vtk, .vtp or .pml";
const char* const kWritable = ".vtp, .stl, .ply, .obj, .vtk or .pml";

// Missing, a directory, not a regular file, unreadable, empty: refused before any parsing.
std::string read_bytes(const std::string& path) {
  if (path.empty()) throw InputError("(no file name): expected a surface file");
  struct stat info {};
  if (::stat(path.c_str(), &info) != 0) {
    if (errno == ENOENT) fail(path, "no such file");
    fail(path, std::string("cannot be accessed: ") + std::strerror(errno));
  }
  if (S_ISDIR(info.st_mode)) fail(path, "is a directory, not a surface file");
  if (!S_ISREG(info.st_mode)) fail(path, "not a regular file");
  std::FILE* file = std::fopen(path.c_str(), "rb");
  if (file == nullptr) fail(path, std::string("cannot be read: ") + std::strerror(errno));
  std::string bytes;
  bytes.reserve(static_cast<std::size_t>(info.st_size));
  char buffer[1 << 16];
  std::size_t got;
  while ((got = std::fread(buffer, 1, sizeof buffer, file)) > 0) bytes.append(buffer, got);
  const bool failed = std::ferror(file) != 0;
  const int error = errno;
  std::fclose(file);
  if (failed) fail(path, std::string("reading failed: ") + std::strerror(error));
  if (bytes.empty()) fail(path, "empty file (0 bytes)");
  return bytes;
}

// ---------------------------------------------------------------------------------------------
// Writing

// Refuses (std::invalid_argument, before anything is written) what the file could not hold.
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
        if (!std::isfinite(static_cast<float>(v[k]))) {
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

// Writes `bytes` to "<path>.tmp-<pid>", then renames it onto `path`; on failure the temporary
// is removed and nothing is left behind.
void write_atomically(const std::string& path, const std::string& bytes) {
  const std::string tmp = path + ".tmp-" + std::to_string(::getpid());
  std::FILE* file = std::fopen(tmp.c_str(), "wb");
  if (file == nullptr) {
    throw std::runtime_error(path + ": cannot create " + tmp + ": " + std::strerror(errno));
  }
  bool ok = std::fwrite(bytes.data(), 1, bytes.size(), file) == bytes.size();
  int error = errno;
  ok = std::fflush(file) == 0 && ok;
  if (!ok) error = errno;
  if (std::fclose(file) != 0 && ok) {
    ok = false;
    error = errno;
  }
  if (!ok) {
    std::remove(tmp.c_str());
    throw std::runtime_error(path + ": writing " + tmp + " failed: " + std::strerror(error));
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    error = errno;
    std::remove(tmp.c_str());
    throw std::runtime_error(path + ": cannot rename " + tmp + " onto it: " + std::strerror(error));
  }
}

template <class T>
void put_le(std::string& out, T value) {
  unsigned char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  if (!host_little_endian()) std::reverse(bytes, bytes + sizeof(T));
  out.append(reinterpret_cast<const char*>(bytes), sizeof(T));
}

std::string stl_bytes(const Surface& s) {
  std::string out;
  out.reserve(84 + 50 * s.triangles.size());
  std::string header = "phrenic binary STL, float32 coordinates";
  header.resize(80, ' ');
  out += header;
  put_le<std::uint32_t>(out, static_cast<std::uint32_t>(s.triangles.size()));
  for (const auto& t : s.triangles) {
    // The corners as stored (float), and the normal computed from them in float. Not in double
    // from double(float(x)): GCC 12 at -O3 vectorizes such a round trip away (the normal then
    // came from the unrounded doubles, and writing the read-back mesh changed its bytes).
    float corner[3][3];
    for (int c = 0; c < 3; ++c) {
      for (int k = 0; k < 3; ++k) corner[c][k] = static_cast<float>(s.vertices[t[c]][k]);
    }
    float a[3], b[3];
    for (int k = 0; k < 3; ++k) {
      a[k] = corner[1][k] - corner[0][k];
      b[k] = corner[2][k] - corner[0][k];
    }
    float normal[3] = {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                       a[0] * b[1] - a[1] * b[0]};
    const float length =
        std::sqrt(normal[0] * normal[0] + normal[1] * normal[1] + normal[2] * normal[2]);
    for (float& n : normal) n = length > 0 && std::isfinite(length) ? n / length : 0.0f;
    for (float n : normal) put_le<float>(out, n);
    for (int c = 0; c < 3; ++c) {
      for (int k = 0; k < 3; ++k) put_le<float>(out, corner[c][k]);
    }
    put_le<std::uint16_t>(out, 0);
  }
  return out;
}

std::string ply_bytes(const Surface& s) {
  std::string out =
      "ply\nformat binary_little_endian 1.0\ncomment written by phrenic\nelement vertex " +
      str(s.vertices.size()) +
      "\nproperty double x\nproperty double y\nproperty double z\nelement face " +
      str(s.triangles.size()) + "\nproperty list uchar int vertex_indices\n";
  if (!s.lines.empty()) {
    out += "element edge " + str(s.lines.size()) + "\nproperty int vertex1\nproperty int vertex2\n";
  }
  out += "end_header\n";
  out.reserve(out.size() + 24 * s.vertices.size() + 13 * s.triangles.size() + 8 * s.lines.size());
  for (const Eigen::Vector3d& v : s.vertices) {
    for (int k = 0; k < 3; ++k) put_le<double>(out, v[k]);
  }
  for (const auto& t : s.triangles) {
    put_le<std::uint8_t>(out, 3);
    for (int v : t) put_le<std::int32_t>(out, v);
  }
  for (const auto& l : s.lines) {
    for (int v : l) put_le<std::int32_t>(out, v);
  }
  return out;
}

// A region name on one line (OBJ "g", PML names are escaped by write_pml).
std::string one_line(const std::string& name) {
  std::string out = name;
  for (char& c : out) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  const std::string_view t = trim(out);
  return t.empty() ? "default" : std::string(t);
}

std::string obj_text(const Surface& s) {
  std::string out = "# written by phrenic: " + str(s.vertices.size()) + " vertices, " +
                    str(s.triangles.size()) + " triangles, " + str(s.lines.size()) + " lines\n";
  for (const Eigen::Vector3d& v : s.vertices) {
    out += "v " + real17(v.x()) + " " + real17(v.y()) + " " + real17(v.z()) + "\n";
  }
  int region = -1;
  const bool regions = !s.triangle_region.empty();
  for (std::size_t t = 0; t < s.triangles.size(); ++t) {
    if (regions && s.triangle_region[t] != region) {
      region = s.triangle_region[t];
      out += "g " + one_line(s.region_names[region]) + "\n";
    }
    const auto& tri = s.triangles[t];
    out += "f " + std::to_string(tri[0] + 1) + " " + std::to_string(tri[1] + 1) + " " +
           std::to_string(tri[2] + 1) + "\n";
  }
  for (const auto& l : s.lines) {
    out += "l " + std::to_string(l[0] + 1) + " " + std::to_string(l[1] + 1) + "\n";
  }
  return out;
}

std::string vtk_text(const Surface& s) {
  const std::size_t n = s.vertices.size();
  std::string out = "# vtk DataFile Version 3.0\nphrenic surface\nASCII\nDATASET POLYDATA\n";
  out += "POINTS " + str(n) + " double\n";
  for (const Eigen::Vector3d& v : s.vertices) {
    out += real17(v.x()) + " " + real17(v.y()) + " " + real17(v.z()) + "\n";
  }
  if (!s.lines.empty()) {
    out += "LINES " + str(s.lines.size()) + " " + str(3 * s.lines.size()) + "\n";
    for (const auto& l : s.lines)
      out += "2 " + std::to_string(l[0]) + " " + std::to_string(l[1]) + "\n";
  }
  if (!s.triangles.empty()) {
    out += "POLYGONS " + str(s.triangles.size()) + " " + str(4 * s.triangles.size()) + "\n";
    for (const auto& t : s.triangles) {
      out += "3 " + std::to_string(t[0]) + " " + std::to_string(t[1]) + " " + std::to_string(t[2]) +
             "\n";
    }
  }
  if (s.point_data.empty()) return out;
  out += "POINT_DATA " + str(n) + "\n";
  std::vector<const DataArray*> others;
  const auto values = [&](const DataArray& a) {
    const auto c = static_cast<std::size_t>(a.components);
    for (std::size_t i = 0; i < n; ++i) {
      for (std::size_t k = 0; k < c; ++k) out += (k ? " " : "") + real17(a.values[i * c + k]);
      out += "\n";
    }
  };
  for (const DataArray& a : s.point_data) {
    if (a.components == 1) {
      out += "SCALARS " + vtk_encode(a.name) + " double 1\nLOOKUP_TABLE default\n";
      values(a);
    } else if (a.components == 3) {
      out += "VECTORS " + vtk_encode(a.name) + " double\n";
      values(a);
    } else {
      others.push_back(&a);
    }
  }
  if (!others.empty()) {
    out += "FIELD FieldData " + str(others.size()) + "\n";
    for (const DataArray* a : others) {
      out += vtk_encode(a->name) + " " + std::to_string(a->components) + " " + str(n) + " double\n";
      values(*a);
    }
  }
  return out;
}

std::string pml_text(const std::string& path, const Surface& s) {
  PmlModel model;
  model.name = fs::path(path).stem().string();
  model.atoms.name = "element list";
  model.atom_list.reserve(s.vertices.size());
  for (std::size_t i = 0; i < s.vertices.size(); ++i) {
    PmlAtom atom;
    atom.index = static_cast<int>(i);
    atom.position = s.vertices[i];
    model.atom_list.push_back(atom);
  }
  PmlMultiComponent regions;
  regions.name = "Regions";
  const bool labelled = !s.triangle_region.empty();
  const std::size_t n_components = labelled ? s.region_names.size() : 1;
  std::vector<PmlStructuralComponent> components(n_components);
  for (std::size_t r = 0; r < n_components; ++r) {
    components[r].name = labelled ? s.region_names[r] : "surface";
  }
  int cell_index = 0;
  for (std::size_t t = 0; t < s.triangles.size(); ++t) {
    PmlCell cell;
    cell.type = "TRIANGLE";
    cell.atoms.assign(s.triangles[t].begin(), s.triangles[t].end());
    components[labelled ? s.triangle_region[t] : 0].cells.push_back(std::move(cell));
  }
  if (!s.lines.empty()) {
    PmlStructuralComponent lines;
    lines.name = "lines";
    for (const auto& l : s.lines) {
      PmlCell cell;
      cell.type = "POLY_LINE";
      cell.atoms = {l[0], l[1]};
      lines.cells.push_back(std::move(cell));
    }
    components.push_back(std::move(lines));
  }
  for (PmlStructuralComponent& sc : components) {
    if (sc.cells.empty()) continue;
    for (PmlCell& cell : sc.cells) cell.index = cell_index++;
    regions.components.push_back(std::move(sc));
    regions.order.push_back(true);
  }
  model.exclusive = std::move(regions);
  return to_pml_string(model, 17);
}

}  // namespace

ReadResult read_surface(const std::string& path) {
  const std::string bytes = read_bytes(path);
  const std::string ext = extension_of(path);
  ReadResult result;
  if (ext == ".stl") {
    result = read_stl(path, bytes);
  } else if (ext == ".gltf" || ext == ".glb") {
    detail::AssimpRead read = detail::read_with_assimp(path, "gltf");
    result.surface = std::move(read.surface);
    result.notes = std::move(read.notes);
    result.format = "gltf";
  } else if (ext == ".obj") {
    result = read_obj(path, bytes);
  } else if (ext == ".ply") {
    result = read_ply(path, bytes);
  } else if (ext == ".off") {
    result = read_off(path, bytes);
  } else if (ext == ".vtk") {
    result = VtkReader(path, bytes).read();
  } else if (ext == ".vtp") {
    result.surface = read_vtp(path);
    result.format = "vtp";
  } else if (ext == ".pml") {
    result = read_pml_surface(path);
  } else {
    fail(path, (ext.empty() ? std::string("no extension") : "unknown extension '" + ext + "'") +
                   " (expected " + kReadable + ")");
  }
  finish(path, result);
  return result;
}

void write_surface(const std::string& path, const Surface& surface) {
  const std::string ext = extension_of(path);
  if (ext == ".vtp") {
    write_vtp(path, surface);
    return;
  }
  std::string bytes;
  if (ext == ".stl") {
    check_writable(path, surface, false, true);
    bytes = stl_bytes(surface);
  } else if (ext == ".ply") {
    check_writable(path, surface, false, false);
    bytes = ply_bytes(surface);
  } else if (ext == ".obj") {
    check_writable(path, surface, false, false);
    bytes = obj_text(surface);
  } else if (ext == ".vtk") {
    check_writable(path, surface, true, false);
    bytes = vtk_text(surface);
  } else if (ext == ".pml") {
    check_writable(path, surface, false, false);
    bytes = pml_text(path, surface);
  } else {
    fail(path, "cannot write " +
                   (ext.empty() ? std::string("a file without extension") : "'" + ext + "' files") +
                   " (expected " + kWritable + ")");
  }
  write_atomically(path, bytes);
}

}  // namespace phrenic::io
