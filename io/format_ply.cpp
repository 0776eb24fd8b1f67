// PLY: phrenic's own reader (assimp keeps float32) and writer.
//
// Read: ASCII, binary_little_endian and binary_big_endian; element vertex (x, y, z, exact as the
// file holds them), element face (list vertex_indices or vertex_index, polygons split as a fan
// and counted in a note), element edge (vertex1, vertex2) as lines; other elements and
// properties are skipped, and noted. A header that promises more than the file holds is refused
// before anything is reserved.
// Write: binary_little_endian, double x/y/z, faces as "list uchar int vertex_indices", lines as
// an "edge" element (vertex1, vertex2). Exact. Point data and regions are not stored.
#include <algorithm>
#include <climits>
#include <cstdint>
#include <cstring>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "io/atomic_write.hpp"
#include "io/formats.hpp"
#include "io/input_limits.hpp"

namespace phrenic::io::formats {

namespace {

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

}  // namespace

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
      check_limit(path + ":" + str(number), "element " + std::string(tokens[1]) + " count", std::uint64_t(count), &Limits::elements);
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

void write_ply(const std::string& path, const Surface& surface) {
  check_writable(path, surface, false, false);
  write_atomically(path, ply_bytes(surface));
}

}  // namespace phrenic::io::formats
