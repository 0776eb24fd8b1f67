// VTK XML PolyData and PVD (see vtk.hpp). The regions of a Surface travel as VTK keeps labels:
// triangle_region as the cell data array Region (Int32, one value per cell in VTK's cell order,
// Verts, Lines, Polys: -1 on the line cells), region_names as the field data string array
// RegionNames (ASCII: each name's bytes as numbers, each name ended by a 0, as VTK writes them).
#include "io/vtk.hpp"
#include "io/xml_util.hpp"

#include "io/atomic_write.hpp"
#include "io/errors.hpp"
#include "io/input_limits.hpp"

#include <pugixml.hpp>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <climits>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <iomanip>
#include <locale>
#include <sstream>
#include <stdexcept>
#include <iterator>
#include <system_error>
#include <type_traits>

namespace phrenic::io {

namespace {

// ---------------------------------------------------------------------------------------------
// Writing

std::string to_text(double value) {
  std::ostringstream out;
  out.imbue(std::locale::classic());
  out << value;
  return out.str();
}

// Writes through `fill` (doubles at 17 digits, whatever the locale) with io::write_atomically, so
// readers never see a partial file.
template <class Fill>
void write_text_atomically(const std::string& path, const Fill& fill) {
  std::ostringstream out;
  out.imbue(std::locale::classic());
  out << std::setprecision(17);
  fill(out);
  write_atomically(path, out.str());
}

void require_finite(const std::string& path, const std::string& array, double value,
                    std::size_t vertex) {
  if (std::isfinite(value)) return;
  throw std::invalid_argument(path + ": array '" + array + "' has a non-finite value (" +
                              to_text(value) + ") at vertex " + std::to_string(vertex));
}

template <std::size_t N>
void check_cells(const std::string& path, const char* kind,
                 const std::vector<std::array<int, N>>& cells, std::size_t n_vertices) {
  for (std::size_t i = 0; i < cells.size(); ++i) {
    for (int v : cells[i]) {
      if (v >= 0 && static_cast<std::size_t>(v) < n_vertices) continue;
      throw std::invalid_argument(path + ": " + kind + " " + std::to_string(i) +
                                  " refers to vertex " + std::to_string(v) + " but there are " +
                                  std::to_string(n_vertices) + " vertices");
    }
  }
}

// Region labels, when there are any: one per triangle, each naming one of region_names, and names
// without a NUL (which ends a name in RegionNames).
void check_regions(const std::string& path, const Surface& surface) {
  if (surface.triangle_region.empty()) return;
  const std::size_t n_names = surface.region_names.size();
  if (surface.triangle_region.size() != surface.triangles.size()) {
    throw std::invalid_argument(path + ": " + std::to_string(surface.triangle_region.size()) +
                                " region labels for " + std::to_string(surface.triangles.size()) +
                                " triangles");
  }
  for (std::size_t t = 0; t < surface.triangle_region.size(); ++t) {
    const int r = surface.triangle_region[t];
    if (r >= 0 && static_cast<std::size_t>(r) < n_names) continue;
    throw std::invalid_argument(path + ": triangle " + std::to_string(t) + " has region " +
                                std::to_string(r) + " but there are " + std::to_string(n_names) +
                                " region names");
  }
  for (std::size_t r = 0; r < n_names; ++r) {
    if (surface.region_names[r].find('\0') == std::string::npos) continue;
    throw std::invalid_argument(path + ": region name " + std::to_string(r) + " holds a NUL byte");
  }
}

// Everything write_vtp() refuses, checked before anything is written.
void check_writable(const std::string& path, const Surface& surface) {
  const std::size_t n = surface.vertices.size();
  for (std::size_t i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) require_finite(path, "Points", surface.vertices[i][k], i);
  }
  for (const DataArray& array : surface.point_data) {
    if (array.components < 1 || array.values.size() != n * array.components) {
      throw std::invalid_argument(path + ": array '" + array.name + "' has " +
                                  std::to_string(array.values.size()) + " values with " +
                                  std::to_string(array.components) + " components, for " +
                                  std::to_string(n) + " vertices");
    }
    for (std::size_t j = 0; j < array.values.size(); ++j) {
      require_finite(path, array.name, array.values[j], j / array.components);
    }
  }
  check_cells(path, "triangle", surface.triangles, n);
  check_cells(path, "line", surface.lines, n);
  check_regions(path, surface);
}

constexpr const char* kArrayIndent = "          ";

void begin_array(std::ostream& out, const char* type, const std::string& name, int components) {
  out << "        <DataArray type=\"" << type << "\" Name=\"" << xml::escaped(name)
      << "\" NumberOfComponents=\"" << components << "\" format=\"ascii\">\n";
}

void end_array(std::ostream& out) { out << "        </DataArray>\n"; }

// One row per vertex (or cell), `per_row` values to a row.
template <class T>
void write_rows(std::ostream& out, const T* values, std::size_t count, std::size_t per_row) {
  for (std::size_t i = 0; i < count; i += per_row) {
    out << kArrayIndent;
    for (std::size_t k = i; k < std::min(count, i + per_row); ++k) {
      out << (k == i ? "" : " ") << values[k];
    }
    out << '\n';
  }
}

void write_points(std::ostream& out, const std::vector<Eigen::Vector3d>& vertices) {
  out << "      <Points>\n";
  begin_array(out, "Float64", "Points", 3);
  for (const Eigen::Vector3d& v : vertices) write_rows(out, v.data(), 3, 3);
  end_array(out);
  out << "      </Points>\n";
}

// <Polys> or <Lines>: the cells' vertex indices, then the end offset of every cell.
template <std::size_t N>
void write_cells(std::ostream& out, const char* element,
                 const std::vector<std::array<int, N>>& cells) {
  out << "      <" << element << ">\n";
  begin_array(out, "Int64", "connectivity", 1);
  for (const auto& cell : cells) write_rows(out, cell.data(), N, N);
  end_array(out);
  begin_array(out, "Int64", "offsets", 1);
  std::vector<std::int64_t> offsets(cells.size());
  for (std::size_t i = 0; i < cells.size(); ++i) {
    offsets[i] = static_cast<std::int64_t>((i + 1) * N);
  }
  write_rows(out, offsets.data(), offsets.size(), 10);
  end_array(out);
  out << "      </" << element << ">\n";
}

void write_point_data(std::ostream& out, const std::vector<DataArray>& arrays) {
  out << "      <PointData>\n";
  for (const DataArray& array : arrays) {
    begin_array(out, "Float64", array.name, array.components);
    write_rows(out, array.values.data(), array.values.size(), array.components);
    end_array(out);
  }
  out << "      </PointData>\n";
}

// RegionNames, a string array of the dataset's field data: each name as its bytes (as signed
// chars, the way VTK writes a string array in ASCII) and a 0, one name to a row.
void write_region_names(std::ostream& out, const std::vector<std::string>& names) {
  out << "    <FieldData>\n"
      << "      <DataArray type=\"String\" Name=\"RegionNames\" NumberOfTuples=\"" << names.size()
      << "\" format=\"ascii\">\n";
  for (const std::string& name : names) {
    out << "        ";
    for (char c : name) out << int(static_cast<signed char>(c)) << ' ';
    out << "0\n";
  }
  out << "      </DataArray>\n"
      << "    </FieldData>\n";
}

// Region, one value per cell in VTK's cell order: the line cells (-1), then the triangles.
void write_region_cells(std::ostream& out, const Surface& surface) {
  std::vector<std::int32_t> region(surface.lines.size(), -1);
  region.insert(region.end(), surface.triangle_region.begin(), surface.triangle_region.end());
  out << "      <CellData>\n";
  begin_array(out, "Int32", "Region", 1);
  write_rows(out, region.data(), region.size(), 10);
  end_array(out);
  out << "      </CellData>\n";
}

void write_polydata(std::ostream& out, const Surface& surface) {
  const bool regions = !surface.triangle_region.empty();
  out << "<?xml version=\"1.0\"?>\n"
      << "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\">\n"
      << "  <PolyData>\n";
  if (regions) write_region_names(out, surface.region_names);
  out << "    <Piece NumberOfPoints=\"" << surface.vertices.size() << "\" NumberOfPolys=\""
      << surface.triangles.size() << "\" NumberOfLines=\"" << surface.lines.size() << "\">\n";
  write_point_data(out, surface.point_data);
  if (regions) write_region_cells(out, surface);
  write_points(out, surface.vertices);
  write_cells(out, "Lines", surface.lines);
  write_cells(out, "Polys", surface.triangles);
  out << "    </Piece>\n"
      << "  </PolyData>\n"
      << "</VTKFile>\n";
}

// ---------------------------------------------------------------------------------------------
// Reading

[[noreturn]] void fail(const std::string& path, const std::string& message) {
  throw InputError(path + ": " + message);
}

// "<Polys><DataArray Name='offsets'>": an array and the element holding it.
std::string describe(const pugi::xml_node& array) {
  std::string text = "<" + std::string(array.parent().name()) + "><" + array.name();
  if (const auto name = array.attribute("Name")) {
    text += " Name='" + std::string(name.value()) + "'";
  }
  return text + ">";
}

void load_xml(const std::string& path, pugi::xml_document& doc) {
  const std::string text = read_input_file(path, "VTP");
  const pugi::xml_parse_result result = doc.load_buffer(text.data(), text.size());
  if (!result) {
    const int line = xml::Source{text, path}.line_at(result.offset);   // clamped: pugixml's may lie past the end
    throw InputError(path + ":" + std::to_string(line) +
                     ": not well-formed XML: " + result.description());
  }
  xml::refuse_forbidden_bytes(xml::Source{text, path}, doc);
}

// A count attribute of <Piece> such as NumberOfPoints; 0 when absent unless required.
int count_attribute(const std::string& path, const pugi::xml_node& piece, const char* name,
                    bool required) {
  const pugi::xml_attribute attribute = piece.attribute(name);
  if (!attribute) {
    if (required) fail(path, std::string("<Piece> has no ") + name);
    return 0;
  }
  const char* text = attribute.value();
  const char* end = text + std::strlen(text);
  long long value = -1;
  const auto [ptr, ec] = std::from_chars(text, end, value);
  if (ec != std::errc() || ptr != end || value < 0 || value > INT_MAX) {
    fail(path, std::string("<Piece> ") + name + "='" + text + "' is not a count");
  }
  check_limit(path, std::string("<Piece> ") + name, std::uint64_t(value), &Limits::elements);
  return static_cast<int>(value);
}

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; }

// One number of an ascii DataArray. from_chars is exact and ignores the locale.
template <class T>
T parse_number(const char* first, const char* last, const std::string& where, std::size_t index) {
  const auto refuse = [&](const char* what) {
    throw InputError(where + " value " + std::to_string(index) + " '" + std::string(first, last) +
                     "' is not " + what);
  };
  const char* digits = *first == '+' ? first + 1 : first;   // from_chars takes no '+'
  T value{};
  const auto [ptr, ec] = std::from_chars(digits, last, value);
  if (ec != std::errc() || ptr != last) refuse(std::is_integral_v<T> ? "an integer" : "a number");
  if constexpr (std::is_floating_point_v<T>) {
    if (!std::isfinite(value)) refuse("finite");
  }
  return value;
}

template <class T>
std::vector<T> parse_numbers(const char* text, const std::string& where) {
  std::vector<T> values;
  const char* p = text;
  const char* end = text + std::strlen(text);
  while (true) {
    while (p != end && is_space(*p)) ++p;
    if (p == end) return values;
    const char* token = p;
    while (p != end && !is_space(*p)) ++p;
    values.push_back(parse_number<T>(token, p, where, values.size()));
  }
}

bool is_integer_type(const std::string& type) { return type == "Int32" || type == "Int64"; }
bool is_real_type(const std::string& type) { return type == "Float32" || type == "Float64"; }

// The type of an ascii DataArray, after refusing binary and appended data.
std::string array_type(const std::string& path, const pugi::xml_node& array) {
  const std::string format = array.attribute("format").value();
  if (format != "ascii") {
    fail(path, describe(array) + " format='" + format + "': only ascii is supported");
  }
  return array.attribute("type").value();
}

// An array of any supported type, as doubles (Float32 text is read at double precision).
std::vector<double> read_reals(const std::string& path, const pugi::xml_node& array) {
  const std::string type = array_type(path, array);
  const std::string where = path + ": " + describe(array);
  if (is_real_type(type)) return parse_numbers<double>(array.child_value(), where);
  if (!is_integer_type(type)) {
    fail(path, describe(array) + " type='" + type +
                   "' is not supported (Float32, Float64, Int32 or Int64)");
  }
  const std::vector<std::int64_t> ints = parse_numbers<std::int64_t>(array.child_value(), where);
  return std::vector<double>(ints.begin(), ints.end());
}

std::vector<std::int64_t> read_integers(const std::string& path, const pugi::xml_node& array) {
  const std::string type = array_type(path, array);
  if (!is_integer_type(type)) {
    fail(path, describe(array) + " type='" + type + "' is not an integer type (Int32 or Int64)");
  }
  return parse_numbers<std::int64_t>(array.child_value(), path + ": " + describe(array));
}

int components_of(const std::string& path, const pugi::xml_node& array) {
  const int components = array.attribute("NumberOfComponents").as_int(1);
  if (components < 1) fail(path, describe(array) + " NumberOfComponents must be at least 1");
  return components;
}

void check_count(const std::string& path, const pugi::xml_node& array, std::size_t actual,
                 std::size_t expected, const std::string& why) {
  if (actual == expected) return;
  fail(path, describe(array) + " has " + std::to_string(actual) + " values, expected " +
                 std::to_string(expected) + " (" + why + ")");
}

std::vector<Eigen::Vector3d> read_points(const std::string& path, const pugi::xml_node& piece,
                                         int n_points) {
  const pugi::xml_node array = piece.child("Points").child("DataArray");
  if (!array) {
    if (n_points == 0) return {};
    fail(path, "<Piece> has no <Points><DataArray>");
  }
  if (components_of(path, array) != 3) fail(path, describe(array) + " must have 3 components");
  const std::vector<double> values = read_reals(path, array);
  check_count(path, array, values.size(), 3 * static_cast<std::size_t>(n_points),
              "3 per point, NumberOfPoints=" + std::to_string(n_points));
  std::vector<Eigen::Vector3d> vertices(n_points);
  for (int i = 0; i < n_points; ++i) {
    vertices[i] = {values[3 * i], values[3 * i + 1], values[3 * i + 2]};
  }
  return vertices;
}

// Cells as VTK stores them: all vertex indices, and where each cell ends in them.
struct Cells {
  std::vector<std::int64_t> connectivity;
  std::vector<std::int64_t> offsets;
  std::int64_t begin(std::size_t i) const { return i == 0 ? 0 : offsets[i - 1]; }
  std::int64_t size(std::size_t i) const { return offsets[i] - begin(i); }
};

pugi::xml_node named_array(const std::string& path, const pugi::xml_node& cells, const char* name) {
  const pugi::xml_node array = cells.find_child_by_attribute("DataArray", "Name", name);
  if (!array) {
    fail(path, "<" + std::string(cells.name()) + "> has no <DataArray Name='" + name + "'>");
  }
  return array;
}

void check_indices(const std::string& path, const pugi::xml_node& array,
                   const std::vector<std::int64_t>& connectivity, int n_points) {
  for (std::size_t i = 0; i < connectivity.size(); ++i) {
    const std::int64_t v = connectivity[i];
    if (v >= 0 && v < n_points) continue;
    const std::string range =
        n_points == 0 ? "there are no points" : "0.." + std::to_string(n_points - 1);
    fail(path, describe(array) + " index " + std::to_string(v) + " out of range (" + range +
                   ") at position " + std::to_string(i));
  }
}

// Offsets never decrease and the last one is the end of the connectivity.
void check_offsets(const std::string& path, const pugi::xml_node& array, const Cells& cells) {
  std::int64_t previous = 0;
  for (std::size_t i = 0; i < cells.offsets.size(); ++i) {
    if (cells.offsets[i] < previous) {
      fail(path, describe(array) + " offset " + std::to_string(cells.offsets[i]) + " at position " +
                     std::to_string(i) + " is less than the one before (" +
                     std::to_string(previous) + ")");
    }
    previous = cells.offsets[i];
  }
  if (previous != static_cast<std::int64_t>(cells.connectivity.size())) {
    fail(path, describe(array) + " ends at " + std::to_string(previous) + " but connectivity has " +
                   std::to_string(cells.connectivity.size()) + " values");
  }
}

// The <Polys> or <Lines> of a piece, checked against its NumberOfPolys or NumberOfLines.
Cells read_cells(const std::string& path, const pugi::xml_node& piece, const char* element,
                 const char* count_name, int n_points) {
  const int n_cells = count_attribute(path, piece, count_name, false);
  const pugi::xml_node node = piece.child(element);
  if (!node) {
    if (n_cells == 0) return {};
    fail(path, std::string("<Piece> has ") + count_name + "=" + std::to_string(n_cells) +
                   " but no <" + element + ">");
  }
  const pugi::xml_node connectivity = named_array(path, node, "connectivity");
  const pugi::xml_node offsets = named_array(path, node, "offsets");
  Cells cells{read_integers(path, connectivity), read_integers(path, offsets)};
  check_count(path, offsets, cells.offsets.size(), n_cells,
              std::string("one per cell, ") + count_name + "=" + std::to_string(n_cells));
  check_offsets(path, offsets, cells);
  check_indices(path, connectivity, cells.connectivity, n_points);
  return cells;
}

std::vector<std::array<int, 3>> read_triangles(const std::string& path, const pugi::xml_node& piece,
                                               int n_points) {
  const Cells cells = read_cells(path, piece, "Polys", "NumberOfPolys", n_points);
  std::vector<std::array<int, 3>> triangles(cells.offsets.size());
  for (std::size_t i = 0; i < triangles.size(); ++i) {
    if (cells.size(i) != 3) {
      fail(path, "<Polys> polygon " + std::to_string(i) + " has " + std::to_string(cells.size(i)) +
                     " vertices; only triangles are supported");
    }
    for (int k = 0; k < 3; ++k) {
      triangles[i][k] = static_cast<int>(cells.connectivity[cells.begin(i) + k]);
    }
  }
  return triangles;
}

// Each polyline of n points becomes n - 1 segments.
std::vector<std::array<int, 2>> read_segments(const std::string& path, const pugi::xml_node& piece,
                                              int n_points) {
  const Cells cells = read_cells(path, piece, "Lines", "NumberOfLines", n_points);
  std::vector<std::array<int, 2>> segments;
  for (std::size_t i = 0; i < cells.offsets.size(); ++i) {
    if (cells.size(i) < 2) {
      fail(path, "<Lines> line " + std::to_string(i) + " has " + std::to_string(cells.size(i)) +
                     " points; a line needs at least 2");
    }
    for (std::int64_t k = cells.begin(i); k + 1 < cells.offsets[i]; ++k) {
      segments.push_back({static_cast<int>(cells.connectivity[k]),
                          static_cast<int>(cells.connectivity[k + 1])});
    }
  }
  return segments;
}

std::vector<DataArray> read_point_data(const std::string& path, const pugi::xml_node& piece,
                                       int n_points) {
  std::vector<DataArray> arrays;
  for (const pugi::xml_node& node : piece.child("PointData").children("DataArray")) {
    DataArray array{node.attribute("Name").value(), components_of(path, node),
                    read_reals(path, node)};
    check_count(path, node, array.values.size(),
                static_cast<std::size_t>(n_points) * array.components,
                "NumberOfComponents=" + std::to_string(array.components) +
                    " per point, NumberOfPoints=" + std::to_string(n_points));
    arrays.push_back(std::move(array));
  }
  return arrays;
}

// RegionNames from the dataset's <FieldData>: names, each ended by a 0, their bytes as numbers
// (-128..255: VTK writes them as signed chars). A <DataArray>, as write_vtp() writes it, or an
// <Array>, as VTK 9 writes a string array. Empty when the file has none.
std::vector<std::string> read_region_names(const std::string& path, const pugi::xml_node& polydata) {
  const pugi::xml_node fields = polydata.child("FieldData");
  pugi::xml_node node = fields.find_child_by_attribute("DataArray", "Name", "RegionNames");
  if (!node) node = fields.find_child_by_attribute("Array", "Name", "RegionNames");
  if (!node) return {};
  const std::string type = array_type(path, node);
  if (type != "String") fail(path, describe(node) + " type='" + type + "' (expected String)");
  const std::vector<std::int64_t> codes =
      parse_numbers<std::int64_t>(node.child_value(), path + ": " + describe(node));
  std::vector<std::string> names;
  std::string name;
  for (std::size_t i = 0; i < codes.size(); ++i) {
    if (codes[i] < -128 || codes[i] > 255) {
      fail(path, describe(node) + " value " + std::to_string(i) + " (" + std::to_string(codes[i]) +
                     ") is not a byte (-128..255)");
    }
    if (codes[i] == 0) {
      names.push_back(std::move(name));
      name.clear();
    } else {
      name += static_cast<char>(codes[i]);
    }
  }
  if (!name.empty()) fail(path, describe(node) + ": the last name is not ended by a 0");
  if (const pugi::xml_attribute tuples = node.attribute("NumberOfTuples")) {
    if (tuples.as_llong(-1) != static_cast<long long>(names.size())) {
      fail(path, describe(node) + " holds " + std::to_string(names.size()) +
                     " names but NumberOfTuples='" + tuples.value() + "'");
    }
  }
  return names;
}

// The Region cell array, one value per cell (Verts, Lines, then Polys, as VTK orders cells): the
// triangles' values, each an index into `names`. Empty when the piece has no Region array.
std::vector<int> read_triangle_regions(const std::string& path, const pugi::xml_node& piece,
                                       std::size_t n_triangles,
                                       const std::vector<std::string>& names) {
  const pugi::xml_node node =
      piece.child("CellData").find_child_by_attribute("DataArray", "Name", "Region");
  if (!node) return {};
  if (components_of(path, node) != 1) fail(path, describe(node) + " must have 1 component");
  const std::vector<std::int64_t> values = read_integers(path, node);
  const int n_verts = count_attribute(path, piece, "NumberOfVerts", false);
  const int n_lines = count_attribute(path, piece, "NumberOfLines", false);
  const std::size_t before = static_cast<std::size_t>(n_verts) + n_lines;
  check_count(path, node, values.size(), before + n_triangles,
              "one per cell: NumberOfVerts=" + std::to_string(n_verts) + " + NumberOfLines=" +
                  std::to_string(n_lines) + " + NumberOfPolys=" + std::to_string(n_triangles));
  std::vector<int> regions(n_triangles);
  for (std::size_t t = 0; t < n_triangles; ++t) {
    const std::int64_t r = values[before + t];
    if (r < 0 || static_cast<std::uint64_t>(r) >= names.size()) {
      const std::string range = names.empty()
                                    ? "the file has no <FieldData><DataArray Name='RegionNames'>"
                                    : "0.." + std::to_string(names.size() - 1);
      fail(path, describe(node) + " value " + std::to_string(r) + " of polygon " +
                     std::to_string(t) + " is not an index into RegionNames (" + range + ")");
    }
    regions[t] = static_cast<int>(r);
  }
  return regions;
}

// The one <Piece> of a PolyData file. Verts need nothing (their points are in vertices
// anyway); strips, and cell and field data other than Region and RegionNames, have no place in
// a Surface and are not read.
pugi::xml_node the_piece(const std::string& path, const pugi::xml_document& doc) {
  const pugi::xml_node root = doc.child("VTKFile");
  if (!root || std::strcmp(root.attribute("type").value(), "PolyData") != 0) {
    fail(path, "expected <VTKFile type=\"PolyData\">");
  }
  const pugi::xml_node piece = root.child("PolyData").child("Piece");
  if (!piece) fail(path, "expected <PolyData><Piece>");
  if (piece.next_sibling("Piece")) fail(path, "several <Piece>s are not supported");
  if (count_attribute(path, piece, "NumberOfStrips", false) != 0) {
    fail(path, "<Piece> has triangle strips; only Polys and Lines are supported");
  }
  return piece;
}

}  // namespace

void write_vtp(const std::string& path, const Surface& surface) {
  check_writable(path, surface);
  write_text_atomically(path, [&](std::ostream& out) { write_polydata(out, surface); });
}

Surface read_vtp(const std::string& path) {
  pugi::xml_document doc;
  load_xml(path, doc);
  const pugi::xml_node piece = the_piece(path, doc);
  const int n_points = count_attribute(path, piece, "NumberOfPoints", true);
  Surface surface;
  surface.vertices = read_points(path, piece, n_points);
  surface.triangles = read_triangles(path, piece, n_points);
  surface.lines = read_segments(path, piece, n_points);
  surface.point_data = read_point_data(path, piece, n_points);
  std::vector<std::string> names = read_region_names(path, piece.parent());
  surface.triangle_region = read_triangle_regions(path, piece, surface.triangles.size(), names);
  if (!surface.triangle_region.empty()) surface.region_names = std::move(names);
  return surface;
}

void write_pvd(const std::string& path, const std::vector<PvdEntry>& entries) {
  for (std::size_t i = 0; i < entries.size(); ++i) {
    if (!std::isfinite(entries[i].time)) {
      throw std::invalid_argument(path + ": entry " + std::to_string(i) +
                                  " has a non-finite time (" + to_text(entries[i].time) + ")");
    }
  }
  write_text_atomically(path, [&](std::ostream& out) {
    out << "<?xml version=\"1.0\"?>\n"
        << "<VTKFile type=\"Collection\" version=\"0.1\">\n"
        << "  <Collection>\n";
    for (const PvdEntry& entry : entries) {
      out << "    <DataSet timestep=\"" << entry.time << "\" group=\"\" part=\"0\" file=\""
          << xml::escaped(entry.file) << "\"/>\n";
    }
    out << "  </Collection>\n"
        << "</VTKFile>\n";
  });
}

}  // namespace phrenic::io
