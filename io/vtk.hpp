// VTK XML PolyData (.vtp) surfaces and ParaView .pvd time series.
#pragma once
#include "io/surface.hpp"
#include <string>
#include <vector>

namespace phrenic::io {

// Writes ASCII VTK XML PolyData: points, triangles as polys, segments as lines, every
// point_data array and, when triangle_region is not empty, the regions: the cell data array
// Region (Int32, one value per cell: -1 on the line cells, the triangle's region on the polys)
// and region_names as the field data string array RegionNames. Doubles are written with 17
// significant digits, so read_vtp() gets the same bits back. Refuses (std::invalid_argument,
// before anything is written) what it cannot write; writes to a temporary name, then renames, so
// no partial file is left behind.
void write_vtp(const std::string& path, const Surface& surface);

// Reads what write_vtp() writes (and any ASCII PolyData with Points, Polys of triangles, Lines,
// PointData arrays, and Region/RegionNames as write_vtp() writes them). Throws InputError naming
// the file and what was expected.
Surface read_vtp(const std::string& path);

struct PvdEntry {
  double time = 0;
  std::string file;   // path relative to the .pvd
};
// A ParaView collection file listing the frames of a time series.
void write_pvd(const std::string& path, const std::vector<PvdEntry>& entries);

}  // namespace phrenic::io
