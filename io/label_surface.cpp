// The faces of a label surface (the meshing itself is label_surface_vdb.cpp).
#include "io/label_surface.hpp"

#include "io/errors.hpp"
#include "mesh/facing.hpp"

namespace phrenic::io {

Face parse_face(const std::string& text, const std::string& where) {
  if (text.empty() || text == "all") return Face::All;
  if (text == "superior") return Face::Superior;
  if (text == "inferior") return Face::Inferior;
  throw InputError(where + ": face '" + text + "': expected superior, inferior or all");
}

const char* face_name(Face face) { return face == Face::Superior ? "superior" : face == Face::Inferior ? "inferior" : "all"; }

Surface facing_part(const Surface& surface, Face face, const std::string& name, int max_pieces) {
  if (face == Face::All) return surface;
  const Eigen::Vector3d up(0, 0, face == Face::Superior ? 1 : -1);
  mesh::FacingOptions options;
  options.max_pieces = max_pieces;
  const std::vector<int> kept = mesh::facing_triangles(surface.vertices, surface.triangles, up, options);
  if (kept.empty()) throw InputError(name + ": no part of its surface faces " + face_name(face));
  Surface out;
  std::vector<int> index(surface.vertices.size(), -1);
  for (int f : kept) {
    std::array<int, 3> t{};
    for (int c = 0; c < 3; ++c) {
      int& i = index[size_t(surface.triangles[size_t(f)][size_t(c)])];
      if (i < 0) {
        i = int(out.vertices.size());
        out.vertices.push_back(surface.vertices[size_t(surface.triangles[size_t(f)][size_t(c)])]);
      }
      t[size_t(c)] = i;
    }
    out.triangles.push_back(t);
  }
  return out;
}

}  // namespace phrenic::io
