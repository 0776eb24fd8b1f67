// STL: binary STL by a direct pass over its bytes (several times faster than assimp on a million
// facets), ASCII STL through assimp (io/assimp_reader.cpp); both then welded. Binary writer.
//
// Read: STL stores every facet's three corners: they are welded where their coordinates are
// bit-identical, in order of first appearance, and a note says so. The file is one region
// ("mesh 0", as assimp names an STL's single mesh; ASCII: one per solid).
// Write: binary. STL stores float32, so every coordinate is rounded to the nearest float (a
// coordinate beyond the float range is refused); reading it back gives those float values, and
// writing and reading again is then exact. Normals are computed from the rounded corners.
// Lines, point data and regions are not stored; vertices no triangle uses are lost, and the
// vertex order on reading back is the order of first use by the triangles.
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <unordered_map>
#include <vector>

#include "io/assimp_reader.hpp"
#include "io/atomic_write.hpp"
#include "io/formats.hpp"

namespace phrenic::io::formats {

namespace {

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

}  // namespace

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

void write_stl(const std::string& path, const Surface& surface) {
  check_writable(path, surface, false, true);
  write_atomically(path, stl_bytes(surface));
}

}  // namespace phrenic::io::formats
