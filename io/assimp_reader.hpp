// Internal to phrenic_io (io/surface_io.cpp, io/format_stl.cpp and the tests include it; nothing
// else should): the one place that sees assimp. This header does not include assimp, so including
// it needs no assimp include path.
//
// read_surface() uses assimp for STL (ASCII and binary) and glTF/GLB. OBJ, PLY and OFF have
// phrenic's own readers, although assimp reads them too, because assimp (Debian's libassimp is
// built with single-precision ai_real) cannot give them back as the file holds them:
//  - it stores coordinates as float32, so a double written to an OBJ or a binary PLY with 17
//    digits does not come back bit for bit;
//  - its OBJ importer makes one vertex per face corner (a cube's 8 vertices come back as 36) and
//    drops vertices no face uses, so the duplicated vertices the validator must report vanish,
//    and a file holding only points comes back as a scene with 0 meshes and no vertex count;
//  - its OFF importer clamps an out-of-range vertex index to the last vertex and reads a
//    truncated file without an error.
// read_with_assimp() still accepts those formats ("obj", "ply", "off"), which the tests use to
// check the polygon counting below on an OBJ with an n-gon.
#pragma once
#include <cstddef>
#include <string>
#include <vector>

#include "io/surface.hpp"

namespace phrenic::io::detail {

struct AssimpRead {
  // Every mesh of the scene, concatenated in scene-graph order (depth first from the root, a
  // node's meshes before its children), each placed by its node's accumulated transform
  // (computed in double; for STL, OBJ, PLY and OFF the transform is the identity, for glTF it
  // is what places the meshes in the scene). A mesh referenced by several nodes appears once
  // per node; a mesh referenced by none is added untransformed, with a note. Vertices are
  // assimp's, in its order (float32 values widened to double): no vertex is joined or dropped.
  // Faces with more than 3 vertices are counted, then split by aiProcess_Triangulate (no other
  // post-processing). Each mesh holding triangles is one region, named after the mesh ("mesh N"
  // when it has no name; " #2", " #3" added to a repeated name).
  Surface surface;
  std::vector<std::string> notes;  // "N polygons split into triangles", transforms applied, ...
  std::size_t points = 0;          // point primitives (their vertices are kept, they are not)
};

// `format` says what the file must be: "stl", "gltf" (also GLB), "obj", "ply" or "off". The
// scene must come from that assimp importer (assimp falls back to guessing the format from the
// content, which can read a file as something else). Throws InputError "path: ..." when assimp
// cannot read the file, a face refers to a vertex the mesh lacks, or a coordinate is not finite
// (naming the vertex). Does not check that there are triangles: read_surface() does.
AssimpRead read_with_assimp(const std::string& path, const std::string& format);

}  // namespace phrenic::io::detail
