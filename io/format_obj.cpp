// OBJ: phrenic's own reader (not assimp's, which keeps float32 and makes a vertex per face
// corner: io/assimp_reader.hpp) and writer.
//
// Read: every vertex in file order, duplicated and unused ones included, with the exact double
// the text holds. Groups and objects (the last `g` or `o` before a face) become regions; faces
// before the first `g`/`o` go to region "default". Polygons are split as a fan from their first
// vertex (a note counts them); `p` elements, texture and normal statements and free-form
// geometry are ignored (noted).
// Write: ASCII, coordinates as %.17g (exact), "g NAME" before each run of triangles of one
// region, lines as "l a b". Point data is not stored.
#include <algorithm>
#include <climits>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "io/atomic_write.hpp"
#include "io/formats.hpp"

namespace phrenic::io::formats {

namespace {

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

}  // namespace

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

void write_obj(const std::string& path, const Surface& surface) {
  check_writable(path, surface, false, false);
  write_atomically(path, obj_text(surface));
}

}  // namespace phrenic::io::formats
