// VTK legacy (.vtk): phrenic's own reader and writer, ASCII POLYDATA only.
//
// Read: POINTS, VERTICES (ignored), LINES, POLYGONS, TRIANGLE_STRIPS, in the classic "n size"
// form and the VTK 5 OFFSETS/CONNECTIVITY form; POINT_DATA arrays kept (SCALARS, COLOR_SCALARS,
// VECTORS, NORMALS, TEXTURE_COORDINATES, TENSORS, FIELD), CELL_DATA read and ignored (noted).
// Polygons are split as a fan from their first vertex, strips into their triangles (noted).
// Write: ASCII legacy POLYDATA 3.0, %.17g (exact), POINT_DATA arrays (SCALARS for 1 component,
// VECTORS for 3, a FIELD for the others; names with blanks or '%' are %XX-encoded as VTK does).
// Regions are not stored.
#include <algorithm>
#include <cctype>
#include <climits>
#include <cmath>
#include <cstdio>
#include <string>
#include <string_view>
#include <vector>

#include "io/atomic_write.hpp"
#include "io/formats.hpp"
#include "io/input_limits.hpp"

namespace phrenic::io::formats {

namespace {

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
    check_limit(path_ + ":" + std::to_string(line_), what + " count", std::uint64_t(n), &Limits::elements);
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

  // An array's name, %XX-decoded. A control byte in it (%00, %0A, ...) has no place in a name, nor
  // in the XML formats it is written to: refused.
  std::string array_name(const std::string& what) {
    const std::string name = vtk_decode(need(what));
    if (const std::string byte = control_byte(name); !byte.empty())
      fail_line(path_, line_, what + ": '" + shown(name) + "' holds the control character " + byte);
    return name;
  }

  // "SCALARS name type [components]" + optional "LOOKUP_TABLE name", "VECTORS name type", ...
  void read_attribute(const std::string& keyword, Section section, long long n) {
    const std::size_t at = line_;
    const std::string name = array_name(keyword + " name");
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
      const std::string name = array_name("FIELD array name");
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

}  // namespace

ReadResult read_vtk(const std::string& path, const std::string& bytes) {
  return VtkReader(path, bytes).read();
}

void write_vtk(const std::string& path, const Surface& surface) {
  check_writable(path, surface, true, false);
  write_atomically(path, vtk_text(surface));
}

}  // namespace phrenic::io::formats
