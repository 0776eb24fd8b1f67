// OFF: phrenic's own reader (assimp clamps a bad vertex index and reads a truncated file without
// an error). Read only.
//
// ASCII 3-D OFF and its ST/C/N prefixes ("OFF", "COFF", "NOFF", ..., or the counts alone); every
// vertex in file order with the exact double the text holds; polygons split as a fan from their
// first vertex (a note counts them); per-vertex values after x y z and per-face colours ignored
// (noted). Binary OFF and 4-D/n-D OFF are refused.
#include <algorithm>
#include <climits>
#include <string>
#include <string_view>
#include <vector>

#include "io/formats.hpp"
#include "io/input_limits.hpp"

namespace phrenic::io::formats {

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
  check_limit(path + ":" + str(number), "vertex count", std::uint64_t(nv), &Limits::elements);
  check_limit(path + ":" + str(number), "face count", std::uint64_t(nf), &Limits::elements);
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

}  // namespace phrenic::io::formats
