// One surface format (FUZZ_EXTENSION, set by the build): read or refused. A surface that is read
// is written in every format phrenic writes and read back: the triangles' corners come back exactly
// (STL: rounded to float32, its type), or the writer refuses (std::invalid_argument) a coordinate it
// cannot store: a non-finite one, or for STL one beyond float32's range. The triangles
// are compared as a sorted list: PML stores them by component, so interleaved groups come back
// grouped.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <string>

#include "fuzz/fuzz_common.hpp"
#include "io/errors.hpp"
#include "io/surface_io.hpp"

namespace {

using phrenic::io::Surface;

// Whether every coordinate can be written in the format: finite, and for STL within float32's range.
bool writable(const Surface& s, bool float32) {
  for (const auto& v : s.vertices)
    if (!v.allFinite() || (float32 && v.cwiseAbs().maxCoeff() > std::numeric_limits<float>::max())) return false;
  return true;
}

// x as the format stores it. The float goes through memory: GCC 12 at -O3 drops the rounding of
// double(float(x)) in some vector lanes (io/format_stl.cpp says the same of the writer).
double as_stored(double x, bool float32) {
  if (!float32) return x;
  volatile float stored = static_cast<float>(x);
  return stored;
}

// Each triangle's nine coordinates (as the format stores them), sorted.
std::vector<std::array<double, 9>> corners(const Surface& s, bool float32) {
  std::vector<std::array<double, 9>> all;
  for (const auto& t : s.triangles) {
    std::array<double, 9> c;
    for (int k = 0; k < 3; ++k)
      for (int d = 0; d < 3; ++d) c[std::size_t(3 * k + d)] = as_stored(s.vertices[std::size_t(t[std::size_t(k)])][d], float32);
    all.push_back(c);
  }
  std::sort(all.begin(), all.end());
  return all;
}

void round_trip(const Surface& s, const std::string& extension) {
  using namespace phrenic;
  const std::string path = fuzz::work_folder() + "/written" + extension;
  const bool float32 = extension == ".stl";
  try {
    io::write_surface(path, s);
  } catch (const std::invalid_argument& e) {   // a writer's refusal of what it cannot store
    if (writable(s, float32)) fuzz::violated("writing " + extension + " refused a writable surface: " + e.what());
    return;
  }
  if (!writable(s, float32)) fuzz::violated("writing " + extension + " accepted a coordinate it cannot store");
  io::ReadResult back;
  try {
    back = io::read_surface(path);
  } catch (const io::InputError& e) {
    fuzz::violated("a written " + extension + " is refused: " + e.what());
  }
  if (back.surface.triangles.size() != s.triangles.size())
    fuzz::violated(extension + " round trip: " + std::to_string(s.triangles.size()) + " triangles became " +
                   std::to_string(back.surface.triangles.size()));
  const auto written = corners(s, float32), read = corners(back.surface, false);
  for (std::size_t t = 0; t < written.size(); ++t)
    if (written[t] != read[t]) {
      std::string values;
      for (std::size_t k = 0; k < 9; ++k) { char b[96]; std::snprintf(b, sizeof b, " %a/%a", written[t][k], read[t][k]); values += b; }
      fuzz::violated(extension + " round trip moved a corner of the sorted triangle " + std::to_string(t) + ":" + values);
    }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace phrenic;
  io::ReadResult read;
  try {
    read = io::read_surface(fuzz::input_file(data, size, std::string("input") + FUZZ_EXTENSION));
  } catch (const io::InputError&) {
    return 0;
  }
  for (const char* extension : {".vtp", ".ply", ".obj", ".vtk", ".pml", ".stl"}) round_trip(read.surface, extension);
  return 0;
}
