// Reading and writing surfaces in every supported format, into the one Surface type.
//
// Read: ASCII STL and glTF/GLB through assimp; binary STL (a direct pass over its bytes, several
// times faster than assimp on a million facets), OBJ, PLY (ASCII and binary), OFF,
// VTK legacy PolyData (.vtk, ASCII), VTP and PML (the TRIANGLE cells of every structural
// component, one region per component) by phrenic's own readers, because Debian's assimp keeps
// coordinates in float32 and gives OBJ one vertex per face corner, which would hide the
// duplicate vertices the validator must report. Write: VTP, STL (binary, float32), PLY (binary,
// double coordinates), OBJ, VTK legacy and PML, chosen by the extension.
//
// Reading reports what it had to interpret (an STL's per-facet vertices welded where they are
// bit-identical, polygons split into triangles, points and lines without faces) in `notes`, and
// throws InputError ("FILE: what is wrong") for a file that cannot be used: missing, unreadable,
// a directory, empty, truncated, garbage, or holding no triangle. Writing goes to a temporary
// name, then renames; non-finite coordinates are refused before anything is written.
#pragma once
#include <string>
#include <vector>

#include "io/surface.hpp"

namespace phrenic::io {

struct ReadResult {
  Surface surface;
  std::string format;                 // "stl", "obj", "ply", "off", "gltf", "vtk", "vtp", "pml"
  std::vector<std::string> notes;
};

ReadResult read_surface(const std::string& path);

// The formats write_surface() accepts, by extension (".vtp", ".stl", ".ply", ".obj", ".vtk",
// ".pml"); anything else is an InputError naming the extensions.
void write_surface(const std::string& path, const Surface& surface);

}  // namespace phrenic::io
