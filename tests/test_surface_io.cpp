// read_surface() and write_surface(): round trips through every writable format, every file of
// tests/data/bad-meshes and bodyparts3d, and the files that must be refused.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "io/assimp_reader.hpp"
#include "io/errors.hpp"
#include "io/surface_io.hpp"
#include "test_util.hpp"

namespace phrenic::io {
namespace {

namespace fs = std::filesystem;

const std::string kData = PHRENIC_TEST_DATA;
const std::string kBad = kData + "/bad-meshes/";
const std::string kDiaphragm = kData + "/bodyparts3d/diaphragm_FMA13295.obj";

// Each test gets a fresh directory, removed afterwards.
class SurfaceIoTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = test::make_temp_dir("phrenic_surface_io_");
    ASSERT_FALSE(dir_.empty());
  }
  void TearDown() override {
    std::error_code ignored;
    for (const auto& entry : fs::recursive_directory_iterator(dir_, ignored)) {
      fs::permissions(entry.path(), fs::perms::owner_all, fs::perm_options::add, ignored);
    }
    fs::remove_all(dir_, ignored);
  }

  std::string path(const std::string& name) const { return dir_ + "/" + name; }

  std::vector<std::string> files() const { return test::file_names(dir_); }

  std::string dir_;
};

using SurfaceIoRoundTrip = SurfaceIoTest;
using SurfaceIoRefuses = SurfaceIoTest;
using SurfaceIoWrite = SurfaceIoTest;
using SurfaceIoRead = SurfaceIoTest;

using test::bits;
using test::contains;
using test::read_file;
using test::write_file;

// The InputError read_surface(path) throws; fails the test when it throws none, or a message
// that does not start with "path:" or lacks `expected`.
std::string refusal(const std::string& path, const std::string& expected = "") {
  try {
    const ReadResult r = read_surface(path);
    ADD_FAILURE() << path << ": read " << r.surface.vertices.size() << " vertices and "
                  << r.surface.triangles.size() << " triangles, expected an InputError";
  } catch (const InputError& e) {
    const std::string message = e.what();
    EXPECT_EQ(message.rfind(path + ":", 0), 0u) << message;
    EXPECT_NE(message.find(expected), std::string::npos)
        << "expected '" << expected << "' in: " << message;
    return message;
  }
  return "";
}

std::string notes_of(const ReadResult& r) {
  std::string out;
  for (const std::string& n : r.notes) out += "[" + n + "] ";
  return out;
}

void expect_same_vertices(const std::vector<Eigen::Vector3d>& expected,
                          const std::vector<Eigen::Vector3d>& actual) {
  ASSERT_EQ(expected.size(), actual.size());
  std::size_t differing = 0;
  for (std::size_t i = 0; i < expected.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      if (bits(expected[i][k]) != bits(actual[i][k]) && differing++ < 5) {
        ADD_FAILURE() << "vertex " << i << " coordinate " << k << ": " << expected[i][k]
                      << " became " << actual[i][k];
      }
    }
  }
  EXPECT_EQ(differing, 0u);
}

void expect_same_data(const std::vector<DataArray>& expected,
                      const std::vector<DataArray>& actual) {
  ASSERT_EQ(expected.size(), actual.size());
  for (std::size_t i = 0; i < expected.size(); ++i) {
    EXPECT_EQ(expected[i].name, actual[i].name);
    EXPECT_EQ(expected[i].components, actual[i].components);
    ASSERT_EQ(expected[i].values.size(), actual[i].values.size());
    for (std::size_t j = 0; j < expected[i].values.size(); ++j) {
      EXPECT_EQ(bits(expected[i].values[j]), bits(actual[i].values[j]))
          << expected[i].name << " value " << j;
    }
  }
}

// Values that a short or locale-dependent printer would not bring back bit for bit.
const std::vector<double> kAwkward = {0.1,
                                      1e-300,
                                      -0.0,
                                      123456.789012345678,
                                      1.0 / 3,
                                      std::nextafter(1.0, 2.0),
                                      std::numeric_limits<double>::denorm_min(),
                                      -2.5e-310,
                                      1e300,
                                      -std::numeric_limits<double>::min(),
                                      0.0,
                                      -1e22,
                                      std::acos(-1.0),
                                      -std::sqrt(2.0)};

// A 5 x 4 grid sheet with awkward coordinates (none a float), two regions of contiguous
// triangles, a polyline and point data of 1, 3 and 2 components.
Surface generated() {
  Surface s;
  const int nx = 5, ny = 4;
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const double a = kAwkward[(i + 3 * j) % kAwkward.size()];
      s.vertices.push_back({i + 0.1 * j + 1.0 / 3, j * std::sqrt(2.0) - 0.7, a});
    }
  }
  for (int j = 0; j + 1 < ny; ++j) {
    for (int i = 0; i + 1 < nx; ++i) {
      const int v = j * nx + i;
      s.triangles.push_back({v, v + 1, v + nx + 1});
      s.triangles.push_back({v, v + nx + 1, v + nx});
      s.triangle_region.push_back(j < 2 ? 0 : 1);
      s.triangle_region.push_back(j < 2 ? 0 : 1);
    }
  }
  s.region_names = {"upper sheet", "lower"};
  s.lines = {{0, 1}, {1, 2}, {2, 7}};
  const std::size_t n = s.vertices.size();
  DataArray pressure{"pressure kPa", 1, {}}, displacement{"displacement", 3, {}},
      pair{"pair %", 2, {}};
  for (std::size_t i = 0; i < n; ++i) {
    pressure.values.push_back(kAwkward[i % kAwkward.size()]);
    for (int k = 0; k < 3; ++k)
      displacement.values.push_back(kAwkward[(5 * i + k) % kAwkward.size()] / 7);
    for (int k = 0; k < 2; ++k) pair.values.push_back(std::exp(-double(i + k)));
  }
  s.point_data = {pressure, displacement, pair};
  return s;
}

// Each coordinate rounded to float. Through a volatile: GCC 12 at -O3 may vectorize a
// double(float(x)) round trip away.
Eigen::Vector3d to_float(const Eigen::Vector3d& v) {
  Eigen::Vector3d out;
  for (int k = 0; k < 3; ++k) {
    volatile float f = static_cast<float>(v[k]);
    out[k] = f;
  }
  return out;
}

const std::vector<std::string> kExactFormats = {".vtp", ".ply", ".obj", ".vtk", ".pml"};

// ---------------------------------------------------------------------------------------------
// Round trips

TEST_F(SurfaceIoRoundTrip, GeneratedMeshThroughEveryExactFormat) {
  const Surface s = generated();
  for (const std::string& ext : kExactFormats) {
    SCOPED_TRACE(ext);
    const std::string file = path("generated" + ext);
    write_surface(file, s);
    const ReadResult r = read_surface(file);
    EXPECT_EQ(r.format, ext.substr(1));
    expect_same_vertices(s.vertices, r.surface.vertices);
    EXPECT_EQ(s.triangles, r.surface.triangles);
    EXPECT_EQ(s.lines, r.surface.lines);
    if (ext == ".vtp" || ext == ".vtk") expect_same_data(s.point_data, r.surface.point_data);
    if (ext == ".obj" || ext == ".pml" || ext == ".vtp") {
      EXPECT_EQ(s.region_names, r.surface.region_names);
      EXPECT_EQ(s.triangle_region, r.surface.triangle_region);
    }
  }
  EXPECT_EQ(files().size(), kExactFormats.size());  // no temporary left behind
}

TEST_F(SurfaceIoRoundTrip, BinaryPlyIsBitwiseAndSmall) {
  const Surface s = generated();
  write_surface(path("g.ply"), s);
  const std::string bytes = read_file(path("g.ply"));
  const std::size_t header = bytes.find("end_header\n") + 11;
  EXPECT_NE(bytes.find("format binary_little_endian 1.0"), std::string::npos);
  EXPECT_NE(bytes.find("property double x"), std::string::npos);
  EXPECT_NE(bytes.find("property list uchar int vertex_indices"), std::string::npos);
  EXPECT_EQ(bytes.size() - header,
            24 * s.vertices.size() + 13 * s.triangles.size() + 8 * s.lines.size());
  const ReadResult r = read_surface(path("g.ply"));
  expect_same_vertices(s.vertices, r.surface.vertices);
  EXPECT_EQ(s.triangles, r.surface.triangles);
}

// STL holds float32: the first write rounds every coordinate to a float; from there on, writing
// and reading are exact.
void check_stl_round_trip(const Surface& s, const std::string& first, const std::string& second) {
  write_surface(first, s);
  const ReadResult r1 = read_surface(first);
  EXPECT_EQ(r1.format, "stl");
  ASSERT_EQ(r1.surface.triangles.size(), s.triangles.size());
  EXPECT_TRUE(contains(r1.notes, "welded")) << notes_of(r1);
  EXPECT_TRUE(r1.surface.lines.empty());
  std::size_t differing = 0;
  for (std::size_t t = 0; t < s.triangles.size(); ++t) {
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d expected = to_float(s.vertices[s.triangles[t][k]]);
      const Eigen::Vector3d actual = r1.surface.vertices[r1.surface.triangles[t][k]];
      for (int c = 0; c < 3; ++c) differing += bits(expected[c]) != bits(actual[c]);
    }
  }
  EXPECT_EQ(differing, 0u) << "corners that are not the float rounding of the original";
  write_surface(second, r1.surface);
  const ReadResult r2 = read_surface(second);
  expect_same_vertices(r1.surface.vertices, r2.surface.vertices);
  EXPECT_EQ(r1.surface.triangles, r2.surface.triangles);
  EXPECT_EQ(read_file(first), read_file(second));
}

TEST_F(SurfaceIoRoundTrip, StlIsExactAfterTheFirstFloatRounding) {
  Surface s = generated();
  s.vertices[0].z() = 1e300;  // beyond float: refused, below
  EXPECT_THROW(write_surface(path("too_big.stl"), s), std::invalid_argument);
  EXPECT_TRUE(files().empty());
  s = generated();
  for (auto& v : s.vertices) v.z() = std::max(-1e30, std::min(1e30, v.z()));
  check_stl_round_trip(s, path("a.stl"), path("b.stl"));
  const std::string bytes = read_file(path("a.stl"));
  EXPECT_EQ(bytes.size(), 84 + 50 * s.triangles.size());
  EXPECT_NE(bytes.compare(0, 5, "solid"), 0);  // a binary STL must not look ASCII
}

TEST_F(SurfaceIoRoundTrip, RealDiaphragmThroughEveryFormat) {
  const ReadResult original = read_surface(kDiaphragm);
  const Surface& s = original.surface;
  ASSERT_EQ(s.vertices.size(), 12280u);
  ASSERT_EQ(s.triangles.size(), 24374u);
  for (const std::string& ext : kExactFormats) {
    SCOPED_TRACE(ext);
    const std::string file = path("diaphragm" + ext);
    write_surface(file, s);
    const ReadResult r = read_surface(file);
    expect_same_vertices(s.vertices, r.surface.vertices);
    EXPECT_EQ(s.triangles, r.surface.triangles);
  }
  SCOPED_TRACE(".stl");
  check_stl_round_trip(s, path("d1.stl"), path("d2.stl"));
  // The 95 vertices the diaphragm stores twice are welded in STL, and only there.
  EXPECT_LT(read_surface(path("d1.stl")).surface.vertices.size(), s.vertices.size());
}

TEST_F(SurfaceIoRoundTrip, PointDataSurvivesVtpAndVtk) {
  const Surface s = generated();
  for (const std::string ext : {".vtp", ".vtk"}) {
    SCOPED_TRACE(ext);
    write_surface(path("data" + std::string(ext)), s);
    const ReadResult r = read_surface(path("data" + std::string(ext)));
    expect_same_data(s.point_data, r.surface.point_data);
    ASSERT_EQ(r.surface.point_data.size(), 3u);
    EXPECT_EQ(r.surface.point_data[0].name, "pressure kPa");  // a blank in a VTK name: %20
    EXPECT_EQ(r.surface.point_data[2].components, 2);         // VTK: a FIELD array
  }
  const std::string vtk = read_file(path("data.vtk"));
  EXPECT_NE(vtk.find("SCALARS pressure%20kPa double 1\nLOOKUP_TABLE default\n"), std::string::npos);
  EXPECT_NE(vtk.find("VECTORS displacement double\n"), std::string::npos);
  EXPECT_NE(vtk.find("FIELD FieldData 1\npair%20%25 2 20 double\n"), std::string::npos);
}

// ---------------------------------------------------------------------------------------------
// tests/data/bad-meshes: every file loads with known counts or is refused with its reason.
//
// Loads (vertices, triangles; what the notes and regions say):
//   7_8ths_cube.stl               14, 24  binary STL, 72 corners welded into 14 vertices
//   origin_inside.STL             16, 28  binary STL whose header starts with "solid"
//   shared.STL                    14, 24  binary STL, welded
//   two_objects_mixed_case_names.stl 16, 24  ASCII STL, two solids = two regions
//   comments.off                   8, 12  6 quads split, per-face RGBA ignored
//   joined_tetrahedra.obj          5,  8  f v//vn; regions "default" and "bottom" (an o mid-file)
//   not_convex.obj               288, 96  (every vertex kept as stored)
//   obj_with_no_face_in_chunk.obj  3,  1  region "group2" only (group1 has no face)
//   polygonfaces.obj               5,  3  one pentagon split into 3 triangles
//   singlevn.obj                   4,  2  one normal for all, ignored
//   two_objects.obj               12, 16  objects "cube" and "tetra" = two regions
// Refused (InputError "FILE: ..."):
//   empty.obj, emptyIO_obj_empty.obj         no triangles (0 vertices, 0 lines ...)
//   empty.ply, emptyIO_ply_empty_ascii.ply, emptyIO_ply_empty_bin.ply   (0 vertices, 0 lines)
//   empty.stl, emptyIO_stl_empty_ascii.stl   ASCII STL with no facet: (0 vertices, 0 lines)
//   emptyIO_stl_empty_bin.stl                binary STL with 0 facets: (0 vertices, 0 lines)
//   emptyIO_obj_points.obj                   (8 vertices, 0 lines ...)
//   emptyIO_obj_wireframe.obj                (8 vertices, 12 lines ...)
//   face_in_group_name.obj                   (1 vertices, 0 lines ...): "g An f Three ..." is
//                                            a group name, not a face
//   points_ascii.ply, points_bin.ply         (5 vertices, 0 lines ...)
//   LICENSE-trimesh-MIT.md, SOURCE.md        unknown extension '.md'

struct Loads {
  std::size_t vertices, triangles;
  std::vector<std::string> notes;    // each must be in some note
  std::vector<std::string> regions;  // region_names, when not empty
};

const std::map<std::string, Loads> kLoads = {
    {"7_8ths_cube.stl", {14, 24, {"72 corners welded into 14 vertices"}, {"mesh 0"}}},
    {"origin_inside.STL", {16, 28, {"84 corners welded into 16 vertices"}, {"mesh 0"}}},
    {"shared.STL", {14, 24, {"72 corners welded into 14 vertices"}, {"mesh 0"}}},
    {"two_objects_mixed_case_names.stl",
     {16,
      24,
      {"72 corners welded into 16 vertices"},
      {"CubeExportedFromCAD", "TranslatedCubeExportedFromCAD"}}},
    {"comments.off", {8, 12, {"6 polygons split into triangles", "per-face colours ignored"}, {}}},
    {"joined_tetrahedra.obj", {5, 8, {}, {"default", "bottom"}}},
    {"not_convex.obj", {288, 96, {}, {}}},
    {"obj_with_no_face_in_chunk.obj", {3, 1, {}, {"group2"}}},
    {"polygonfaces.obj", {5, 3, {"1 polygons split into triangles"}, {"textureSurface"}}},
    {"singlevn.obj", {4, 2, {}, {"textureSurface"}}},
    {"two_objects.obj", {12, 16, {}, {"cube", "tetra"}}},
};

const std::map<std::string, std::string> kRefused = {
    {"empty.obj", "no triangles (0 vertices, 0 lines: a point cloud/polyline, not a surface)"},
    {"emptyIO_obj_empty.obj", "no triangles (0 vertices, 0 lines"},
    {"empty.ply", "no triangles (0 vertices, 0 lines"},
    {"emptyIO_ply_empty_ascii.ply", "no triangles (0 vertices, 0 lines"},
    {"emptyIO_ply_empty_bin.ply", "no triangles (0 vertices, 0 lines"},
    {"empty.stl", "no triangles (0 vertices, 0 lines"},
    {"emptyIO_stl_empty_ascii.stl", "no triangles (0 vertices, 0 lines"},
    {"emptyIO_stl_empty_bin.stl", "no triangles (0 vertices, 0 lines"},
    {"emptyIO_obj_points.obj", "no triangles (8 vertices, 0 lines"},
    {"emptyIO_obj_wireframe.obj", "no triangles (8 vertices, 12 lines"},
    {"face_in_group_name.obj", "no triangles (1 vertices, 0 lines"},
    {"points_ascii.ply", "no triangles (5 vertices, 0 lines"},
    {"points_bin.ply", "no triangles (5 vertices, 0 lines"},
    {"LICENSE-trimesh-MIT.md", "unknown extension '.md'"},
    {"SOURCE.md", "unknown extension '.md'"},
};

TEST(SurfaceIoBadMeshes, EveryFileLoadsOrIsRefusedWithItsReason) {
  std::size_t seen = 0;
  for (const auto& entry : fs::directory_iterator(kBad)) {
    const std::string name = entry.path().filename();
    const std::string file = entry.path().string();
    SCOPED_TRACE(name);
    ++seen;
    const auto loads = kLoads.find(name);
    const auto refused = kRefused.find(name);
    if (refused != kRefused.end()) {
      refusal(file, refused->second);
      continue;
    }
    ASSERT_NE(loads, kLoads.end()) << "a new file in bad-meshes: list it in this test";
    const ReadResult r = read_surface(file);
    EXPECT_EQ(r.surface.vertices.size(), loads->second.vertices);
    EXPECT_EQ(r.surface.triangles.size(), loads->second.triangles);
    for (const std::string& note : loads->second.notes) {
      EXPECT_TRUE(contains(r.notes, note)) << "no note '" << note << "' in " << notes_of(r);
    }
    EXPECT_EQ(r.surface.region_names, loads->second.regions);
    if (!r.surface.region_names.empty()) {
      EXPECT_EQ(r.surface.triangle_region.size(), r.surface.triangles.size());
    }
  }
  EXPECT_EQ(seen, kLoads.size() + kRefused.size());
}

TEST(SurfaceIoBadMeshes, DetailsOfWhatIsInterpreted) {
  // STL: the two cubes of two solids, 8 distinct corners each, welded per bit pattern.
  const ReadResult two = read_surface(kBad + "two_objects_mixed_case_names.stl");
  EXPECT_EQ(two.format, "stl");
  EXPECT_EQ(std::count(two.surface.triangle_region.begin(), two.surface.triangle_region.end(), 0),
            12);
  // OBJ: every combination of position and normal, but only the 5 positions are vertices, and
  // the triangle listed twice stays twice (the validator reports it).
  const ReadResult tetra = read_surface(kBad + "joined_tetrahedra.obj");
  EXPECT_EQ(tetra.surface.triangles[3], (std::array<int, 3>{2, 1, 0}));
  EXPECT_EQ(tetra.surface.triangles[7], (std::array<int, 3>{2, 0, 1}));
  EXPECT_EQ(tetra.surface.triangle_region, (std::vector<int>{0, 0, 0, 0, 1, 1, 1, 1}));
  // OBJ pentagon: a fan from its first vertex.
  const ReadResult pentagon = read_surface(kBad + "polygonfaces.obj");
  EXPECT_EQ(pentagon.surface.triangles,
            (std::vector<std::array<int, 3>>{{0, 1, 2}, {0, 2, 3}, {0, 3, 4}}));
  // OFF: the comment after a vertex is not read as data.
  const ReadResult off = read_surface(kBad + "comments.off");
  EXPECT_EQ(off.surface.vertices[1], Eigen::Vector3d(0.0, 1.632993, 1.154701));
  EXPECT_EQ(off.surface.triangles[0], (std::array<int, 3>{0, 1, 2}));
  EXPECT_EQ(off.surface.triangles[1], (std::array<int, 3>{0, 2, 3}));
}

// assimp's own triangulation (aiProcess_Triangulate after counting the faces with more than 3
// vertices), checked on the n-gons of polygonfaces.obj and comments.off through assimp.
TEST(SurfaceIoAssimp, CountsPolygonsBeforeTriangulating) {
  const detail::AssimpRead obj = detail::read_with_assimp(kBad + "polygonfaces.obj", "obj");
  EXPECT_EQ(obj.surface.vertices.size(), 5u);  // triangulation adds no vertex
  EXPECT_EQ(obj.surface.triangles.size(), 3u);
  ASSERT_EQ(obj.notes.size(), 1u);
  EXPECT_EQ(obj.notes[0], "1 polygons split into triangles");
  EXPECT_EQ(obj.surface.region_names, std::vector<std::string>{"textureSurface"});

  const detail::AssimpRead off = detail::read_with_assimp(kBad + "comments.off", "off");
  EXPECT_EQ(off.surface.vertices.size(), 8u);
  EXPECT_EQ(off.surface.triangles.size(), 12u);
  EXPECT_EQ(off.notes, std::vector<std::string>{"6 polygons split into triangles"});

  // A triangle mesh gets no note.
  const detail::AssimpRead stl = detail::read_with_assimp(kBad + "shared.STL", "stl");
  EXPECT_TRUE(stl.notes.empty());
  EXPECT_EQ(stl.surface.vertices.size(), 72u);  // per facet: read_surface welds them
}

TEST(SurfaceIoAssimp, RefusesAFileAnotherImporterWouldRead) {
  try {
    detail::read_with_assimp(kBad + "two_objects.obj", "stl");
    ADD_FAILURE() << "an OBJ read as STL";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("not a STL file"), std::string::npos) << e.what();
  }
}

// Why OBJ has its own reader: assimp returns a vertex per face corner (the cube's 8 vertices as
// 36) and single-precision coordinates.
TEST(SurfaceIoAssimp, ObjThroughAssimpWouldLoseTheFilesVertices) {
  const detail::AssimpRead a = detail::read_with_assimp(kBad + "two_objects.obj", "obj");
  EXPECT_EQ(a.surface.vertices.size(), 48u);
  EXPECT_EQ(read_surface(kBad + "two_objects.obj").surface.vertices.size(), 12u);
}

// ---------------------------------------------------------------------------------------------
// bodyparts3d: every OBJ loads, every vertex and face of the file kept.

TEST(SurfaceIoBodyParts3d, EveryObjLoadsWithAllItsVerticesAndFaces) {
  std::size_t seen = 0;
  for (const auto& entry : fs::directory_iterator(kData + "/bodyparts3d")) {
    if (entry.path().extension() != ".obj") continue;
    SCOPED_TRACE(entry.path().filename().string());
    ++seen;
    std::size_t v = 0, f = 0, o = 0;
    std::ifstream in(entry.path());
    for (std::string line; std::getline(in, line);) {
      v += line.rfind("v ", 0) == 0;
      f += line.rfind("f ", 0) == 0;
      o += line.rfind("o ", 0) == 0;
    }
    const ReadResult r = read_surface(entry.path().string());
    EXPECT_EQ(r.format, "obj");
    EXPECT_GT(r.surface.triangles.size(), 0u);
    EXPECT_EQ(r.surface.vertices.size(), v);
    EXPECT_EQ(r.surface.triangles.size(), f);  // all triangles in these files
    EXPECT_EQ(r.surface.region_names.size(), o);
    EXPECT_TRUE(r.notes.empty()) << notes_of(r);
  }
  EXPECT_EQ(seen, 13u);
}

// ---------------------------------------------------------------------------------------------
// Files that must be refused

TEST_F(SurfaceIoRefuses, TruncatedBinaryStl) {
  const std::string bytes = read_file(kBad + "shared.STL");
  write_file(path("truncated.stl"), bytes.substr(0, bytes.size() - 10));
  refusal(path("truncated.stl"), "declares 24 facets");
  write_file(path("short.stl"), bytes.substr(0, 60));
  refusal(path("short.stl"), "too short for a binary STL");
  // A binary STL whose header begins with "solid", truncated: not taken for ASCII.
  const std::string solid = read_file(kBad + "origin_inside.STL");
  write_file(path("solid_truncated.stl"), solid.substr(0, solid.size() - 50));
  refusal(path("solid_truncated.stl"), "holds binary data");
}

TEST_F(SurfaceIoRefuses, GarbageWithASurfaceExtension) {
  std::mt19937 random(12345);
  std::string noise(700, '\0');
  for (char& c : noise) c = static_cast<char>(random() & 0xff);
  const std::string text = "hello world\nthis is not a mesh at all\n";
  for (const std::string ext :
       {".stl", ".ply", ".obj", ".vtk", ".off", ".pml", ".vtp", ".gltf", ".glb"}) {
    SCOPED_TRACE(ext);
    write_file(path(std::string("noise") + ext), noise);
    refusal(path(std::string("noise") + ext));
    write_file(path(std::string("text") + ext), text);
    refusal(path(std::string("text") + ext));
  }
  write_file(path("solid.stl"), "solid x\nfoo bar baz\n");
  refusal(path("solid.stl"), "no triangles");
}

TEST_F(SurfaceIoRefuses, DirectoryMissingEmptyUnknown) {
  fs::create_directory(path("folder.stl"));
  refusal(path("folder.stl"), "is a directory");
  refusal(path("missing.obj"), "no such file");
  for (const std::string ext : {".stl", ".obj", ".ply", ".off", ".vtk", ".vtp", ".pml", ".glb"}) {
    write_file(path(std::string("empty") + ext), "");
    refusal(path(std::string("empty") + ext), "empty file (0 bytes)");
  }
  fs::copy_file(kBad + "two_objects.obj", path("mesh.xyz"));
  refusal(path("mesh.xyz"), "unknown extension '.xyz' (expected .stl, .obj, .ply");
}

TEST_F(SurfaceIoRefuses, UnreadableFile) {
  fs::copy_file(kBad + "two_objects.obj", path("locked.obj"));
  ASSERT_EQ(::chmod(path("locked.obj").c_str(), 0), 0);
  if (::geteuid() == 0) {
    GTEST_SKIP() << "running as root, which reads a file whatever its permissions: chmod 000 "
                    "cannot make one unreadable";
  }
  refusal(path("locked.obj"), "cannot be read: Permission denied");
}

TEST_F(SurfaceIoRefuses, NonFiniteCoordinates) {
  write_file(path("nan.obj"), "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n");
  refusal(path("nan.obj"), ":2: vertex 1 has a non-finite coordinate");
  write_file(path("inf.off"), "OFF\n3 1 0\n0 0 0\n1 inf 0\n0 1 0\n3 0 1 2\n");
  refusal(path("inf.off"), ":4: vertex 1 has a non-finite coordinate");
  write_file(path("nan.vtk"),
              "# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\nPOINTS 3 float\n"
              "0 0 0 1 0 0 0 nan 0\nPOLYGONS 1 4\n3 0 1 2\n");
  refusal(path("nan.vtk"), "point 2 has a non-finite coordinate");
  // Binary STL: facet 1, corner 2.
  std::string stl(80, ' ');
  const std::uint32_t facets = 2;
  stl.append(reinterpret_cast<const char*>(&facets), 4);
  for (int f = 0; f < 2; ++f) {
    float values[12] = {0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0};
    if (f == 1) values[11] = std::numeric_limits<float>::quiet_NaN();
    stl.append(reinterpret_cast<const char*>(values), sizeof values);
    stl.append(2, '\0');
  }
  write_file(path("nan.stl"), stl);
  refusal(path("nan.stl"), "facet 1 vertex 2 has a non-finite coordinate");
  // Binary PLY with double coordinates.
  Surface s;
  s.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  s.triangles = {{0, 1, 2}};
  write_surface(path("ok.ply"), s);
  std::string ply = read_file(path("ok.ply"));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::memcpy(&ply[ply.find("end_header\n") + 11 + 24 + 8], &nan, 8);
  write_file(path("nan.ply"), ply);
  refusal(path("nan.ply"), "vertex 1 has a non-finite coordinate");
}

TEST_F(SurfaceIoRefuses, ObjErrorsNameTheLine) {
  write_file(path("range.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
  refusal(path("range.obj"), ":4: refers to vertex 9 but the file has 3 vertices");
  write_file(path("zero.obj"), "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n");
  refusal(path("zero.obj"), ":4: vertex index 0");
  write_file(path("before.obj"), "v 0 0 0\nf -1 -2 -3\n");
  refusal(path("before.obj"), ":2: relative vertex index -2 reaches before the first vertex");
  write_file(path("word.obj"), "v 0 0 0\nv 1 0 x\n");
  refusal(path("word.obj"), ":2: vertex 1: 'x' is not a number");
  write_file(path("two.obj"), "v 0 0 0\nv 1 0 0\nf 1 2\n");
  refusal(path("two.obj"), ":3: a face needs at least 3 vertices");
  write_file(path("statement.obj"), "v 0 0 0\nvertex 1 2 3\n");
  refusal(path("statement.obj"), ":2: 'vertex' is not an OBJ statement");
  write_file(path("binary.obj"), std::string("v 0 0 0\n\0\1\2", 11));
  refusal(path("binary.obj"), "binary data");
}

TEST_F(SurfaceIoRead, ObjSyntax) {
  // Negative indices, v/vt/vn forms, a continued line, comments, a line element, groups.
  write_file(path("syntax.obj"),
              "# comment\nv 0 0 0\nv 1 0 0 # a comment\nv 0 1 0\nv 0 0 1 1.0\nvt 0 0\n"
              "vn 0 0 1\ng one\nf -4/1/1 -3/1/1 \\\n -2/1/1\ng two\nf 1//1 2//1 4//1\n"
              "l 1 2 3\ng one\nf 1 3 4\nv 1 1 1\nv 1 1 1\n");
  const ReadResult r = read_surface(path("syntax.obj"));
  EXPECT_EQ(r.surface.vertices.size(), 6u);  // the duplicate stays
  EXPECT_EQ(r.surface.triangles,
            (std::vector<std::array<int, 3>>{{0, 1, 2}, {0, 1, 3}, {0, 2, 3}}));
  EXPECT_EQ(r.surface.lines, (std::vector<std::array<int, 2>>{{0, 1}, {1, 2}}));
  EXPECT_EQ(r.surface.region_names, (std::vector<std::string>{"one", "two"}));
  EXPECT_EQ(r.surface.triangle_region, (std::vector<int>{0, 1, 0}));
  EXPECT_EQ(r.surface.vertices[1].x(), 1.0);
  // A byte order mark and CRLF line ends.
  write_file(path("bom.obj"), "\xEF\xBB\xBFv 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nf 1 2 3\r\n");
  EXPECT_EQ(read_surface(path("bom.obj")).surface.triangles.size(), 1u);
}

TEST_F(SurfaceIoRefuses, PlyProblems) {
  Surface s = generated();
  write_surface(path("good.ply"), s);
  const std::string good = read_file(path("good.ply"));
  write_file(path("truncated.ply"), good.substr(0, good.size() - 20));
  refusal(path("truncated.ply"), "truncated: the header declares 3 edge elements");
  write_file(path("cut_face.ply"), good.substr(0, good.size() - 24 - 5));
  refusal(path("cut_face.ply"), "truncated: the data ends in face 23 of 24");
  write_file(path("very_truncated.ply"), good.substr(0, good.find("end_header\n") + 40));
  refusal(path("very_truncated.ply"), "truncated: the header declares 20 vertex elements");
  write_file(path("longer.ply"), good + "xyz");
  refusal(path("longer.ply"), "3 bytes after the last element");
  write_file(path("no_end.ply"), good.substr(0, good.find("end_header")));
  refusal(path("no_end.ply"), "no end_header");
  const std::string header =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  write_file(path("range.ply"), header + "0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n");
  refusal(path("range.ply"), "face 0 refers to vertex 3 but there are 3 vertices");
  write_file(path("short.ply"), header + "0 0 0\n1 0 0\n0 1 0\n");
  refusal(path("short.ply"), "truncated: the data ends in face 0 of 1");
  write_file(path("word.ply"), header + "0 0 0\n1 zero 0\n0 1 0\n3 0 1 2\n");
  refusal(path("word.ply"), ":11: vertex 1 property y: 'zero' is not a number");
  write_file(path("extra.ply"), header + "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n4\n");
  refusal(path("extra.ply"), "'4' after the last element");
  write_file(path("format.ply"), "ply\nformat binary_middle_endian 1.0\nend_header\n");
  refusal(path("format.ply"), ":2: format 'binary_middle_endian'");
}

TEST_F(SurfaceIoRead, PlyAsciiBigEndianAndQuads) {
  const std::string header =
      "ply\nformat ascii 1.0\ncomment a quad\nelement vertex 4\nproperty double x\n"
      "property double y\nproperty double z\nproperty uchar red\nelement face 1\n"
      "property list uchar int vertex_index\nend_header\n";
  write_file(path("quad.ply"), header + "0 0 0 1\n1 0 0 2\n1 1 0.1 3\n0 1 0 4\n4 0 1 2 3\n");
  const ReadResult quad = read_surface(path("quad.ply"));
  EXPECT_EQ(quad.surface.triangles, (std::vector<std::array<int, 3>>{{0, 1, 2}, {0, 2, 3}}));
  EXPECT_EQ(quad.surface.vertices[2].z(), 0.1);
  EXPECT_TRUE(contains(quad.notes, "1 polygons split into triangles")) << notes_of(quad);
  EXPECT_TRUE(contains(quad.notes, "vertex.red")) << notes_of(quad);

  // Big-endian float coordinates, a uint index list, an extra element.
  std::string be =
      "ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar uint vertex_indices\n"
      "element material 1\nproperty short shine\nend_header\n";
  const auto put = [&](const void* value, int size) {
    const auto* bytes = static_cast<const unsigned char*>(value);
    for (int i = size - 1; i >= 0; --i) be += static_cast<char>(bytes[i]);
  };
  const float xyz[9] = {0.1f, 0, 0, 1, 0, 0, 0, 1, -2.5f};
  for (const float& v : xyz) put(&v, 4);
  be += '\3';
  for (std::uint32_t i : {2u, 1u, 0u}) put(&i, 4);
  const std::int16_t shine = 7;
  put(&shine, 2);
  write_file(path("be.ply"), be);
  const ReadResult r = read_surface(path("be.ply"));
  ASSERT_EQ(r.surface.vertices.size(), 3u);
  EXPECT_EQ(r.surface.vertices[0].x(), double(0.1f));
  EXPECT_EQ(r.surface.vertices[2].z(), -2.5);
  EXPECT_EQ(r.surface.triangles, (std::vector<std::array<int, 3>>{{2, 1, 0}}));
  EXPECT_TRUE(contains(r.notes, "elements ignored: material (1)")) << notes_of(r);
}

TEST_F(SurfaceIoRefuses, OffProblems) {
  write_file(path("range.off"), "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n");
  refusal(path("range.off"), ":6: face 0 refers to vertex 7 but there are 3 vertices");
  write_file(path("truncated.off"), "OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 1 2\n");
  refusal(path("truncated.off"), "truncated: the file ends after 1 faces");
  write_file(path("few.off"), "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n");
  refusal(path("few.off"), ":6: face 0 has 4 vertices but the line lists 3");
  write_file(path("more.off"), "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 2\n");
  refusal(path("more.off"), ":7: '3' after the last face");
  write_file(path("binary.off"), "OFF BINARY\n3 1 0\n");
  refusal(path("binary.off"), "binary OFF is not supported");
  write_file(path("four.off"), "4OFF\n3 1 0\n");
  refusal(path("four.off"), "only 3-D OFF");
  // Counts on the OFF line, no keyword at all, colours: all read.
  write_file(path("inline.off"),
              "COFF 3 1 0\n0 0 0 1 0 0 1\n1 0 0 1 0 0 1\n0 1 0 1 0 0 1\n3 0 1 2\n");
  EXPECT_EQ(read_surface(path("inline.off")).surface.triangles.size(), 1u);
  write_file(path("bare.off"), "3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  EXPECT_EQ(read_surface(path("bare.off")).surface.vertices.size(), 3u);
}

const std::string kVtkHeader = "# vtk DataFile Version 3.0\ntitle\nASCII\nDATASET POLYDATA\n";

TEST_F(SurfaceIoRead, VtkPolygonsStripsLinesAndData) {
  write_file(path("mixed.vtk"),
              kVtkHeader +
                  "FIELD FieldData 1\nTIME 1 1 double\n0.5\n"
                  "POINTS 5 float\n0 0 0 1 0 0 1 1 0\n0 1 0 0.5 0.5 1\n"
                  "VERTICES 1 2\n1 4\n"
                  "LINES 1 4\n3 0 1 2\n"
                  "POLYGONS 2 9\n4 0 1 2 3\n3 0 1 4\n"
                  "TRIANGLE_STRIPS 1 5\n4 0 1 3 2\n"
                  "CELL_DATA 5\nSCALARS id int 1\nLOOKUP_TABLE default\n0 1 2 3 4\n"
                  "POINT_DATA 5\nSCALARS t double\nLOOKUP_TABLE default\n1 2 3 4 5\n"
                  "METADATA\nINFORMATION 0\n\n"
                  "NORMALS n float\n0 0 1 0 0 1 0 0 1 0 0 1 0 0 1\n"
                  "FIELD FieldData 1\nuv 2 5 float\n0 0 1 0 1 1 0 1 0.5 0.5\n");
  const ReadResult r = read_surface(path("mixed.vtk"));
  EXPECT_EQ(r.format, "vtk");
  EXPECT_EQ(r.surface.vertices.size(), 5u);
  EXPECT_EQ(r.surface.triangles, (std::vector<std::array<int, 3>>{
                                     {0, 1, 2}, {0, 2, 3}, {0, 1, 4}, {0, 1, 3}, {3, 1, 2}}));
  EXPECT_EQ(r.surface.lines, (std::vector<std::array<int, 2>>{{0, 1}, {1, 2}}));
  ASSERT_EQ(r.surface.point_data.size(), 3u);
  EXPECT_EQ(r.surface.point_data[0].name, "t");
  EXPECT_EQ(r.surface.point_data[0].values, (std::vector<double>{1, 2, 3, 4, 5}));
  EXPECT_EQ(r.surface.point_data[1].components, 3);
  EXPECT_EQ(r.surface.point_data[2].name, "uv");
  EXPECT_EQ(r.surface.point_data[2].components, 2);
  EXPECT_TRUE(contains(r.notes, "1 polygons split into triangles")) << notes_of(r);
  EXPECT_TRUE(contains(r.notes, "1 triangle strips split into 2 triangles")) << notes_of(r);
  EXPECT_TRUE(contains(r.notes, "1 VERTICES cells ignored")) << notes_of(r);
  EXPECT_TRUE(contains(r.notes, "ignored: TIME, id")) << notes_of(r);
}

TEST_F(SurfaceIoRead, VtkVersion5OffsetsAndConnectivity) {
  write_file(path("v5.vtk"),
              "# vtk DataFile Version 5.1\nvtk output\nASCII\nDATASET POLYDATA\n"
              "POINTS 4 float\n0 0 0 1 0 0 1 1 0 0 1 0\n\n"
              "POLYGONS 3 6\nOFFSETS vtktypeint64\n0 3 6\nCONNECTIVITY vtktypeint64\n"
              "0 1 2 0 2 3\n");
  const ReadResult r = read_surface(path("v5.vtk"));
  EXPECT_EQ(r.surface.triangles, (std::vector<std::array<int, 3>>{{0, 1, 2}, {0, 2, 3}}));
}

TEST_F(SurfaceIoRefuses, VtkProblems) {
  write_file(path("binary.vtk"), "# vtk DataFile Version 3.0\nx\nBINARY\nDATASET POLYDATA\n");
  refusal(path("binary.vtk"), ":3: only ASCII POLYDATA is supported (this file is BINARY)");
  write_file(path("grid.vtk"),
              "# vtk DataFile Version 3.0\nx\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 0 float\n");
  refusal(path("grid.vtk"),
          "only ASCII POLYDATA is supported (this file holds DATASET "
          "UNSTRUCTURED_GRID)");
  write_file(path("size.vtk"),
              kVtkHeader + "POINTS 3 float\n0 0 0 1 0 0 0 1 0\nPOLYGONS 1 5\n3 0 1 2\n");
  refusal(path("size.vtk"), "POLYGONS: the 1 cells hold 4 numbers, not the 5 declared");
  write_file(path("range.vtk"),
              kVtkHeader + "POINTS 3 float\n0 0 0 1 0 0 0 1 0\nPOLYGONS 1 4\n3 0 1 3\n");
  refusal(path("range.vtk"), "POLYGONS cell 0 refers to point 3 but there are 3 points");
  write_file(path("short.vtk"), kVtkHeader + "POINTS 4 float\n0 0 0 1 0 0 0 1 0\n");
  refusal(path("short.vtk"), "the file ends where point 3 coordinate was expected");
  write_file(path("data.vtk"), kVtkHeader +
                                    "POINTS 3 float\n0 0 0 1 0 0 0 1 0\nPOLYGONS 1 4\n"
                                    "3 0 1 2\nPOINT_DATA 4\n");
  refusal(path("data.vtk"), "POINT_DATA 4 but there are 3 points");
  write_file(path("word.vtk"), kVtkHeader + "POINTS 3 float\n0 0 0 1 0 0 0 1 0\nPOLYHEDRA 1 4\n");
  refusal(path("word.vtk"), ":7: unexpected 'POLYHEDRA'");
  write_file(path("header.vtk"), "# not vtk\n");
  refusal(path("header.vtk"), ":1: not a VTK legacy file");
}

TEST_F(SurfaceIoRead, GltfPlacesMeshesByTheirNodes) {
  // One triangle mesh (4 vertices: a duplicate of the first, unused) used by two nodes, the
  // second translated by 10 along x.
  const std::string gltf = R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0,1]}],
    "nodes":[{"mesh":0,"name":"a"},{"mesh":0,"translation":[10,0,0],"name":"b"}],
    "meshes":[{"name":"tri","primitives":[{"attributes":{"POSITION":0},"indices":1}]}],
    "buffers":[{"byteLength":56,"uri":"data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAAAAAAAAAAAAAAAAAAAAABAAIAAAA="}],
    "bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":48},{"buffer":0,"byteOffset":48,"byteLength":6}],
    "accessors":[{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[0,0,0],"max":[1,1,0]},
                 {"bufferView":1,"componentType":5123,"count":3,"type":"SCALAR"}]})";
  write_file(path("two.gltf"), gltf);
  const ReadResult r = read_surface(path("two.gltf"));
  EXPECT_EQ(r.format, "gltf");
  ASSERT_EQ(r.surface.vertices.size(), 8u);
  EXPECT_EQ(r.surface.vertices[3], Eigen::Vector3d(0, 0, 0));
  EXPECT_EQ(r.surface.vertices[5], Eigen::Vector3d(11, 0, 0));
  EXPECT_EQ(r.surface.triangles, (std::vector<std::array<int, 3>>{{0, 1, 2}, {4, 5, 6}}));
  EXPECT_EQ(r.surface.region_names, (std::vector<std::string>{"tri", "tri #2"}));
  EXPECT_TRUE(contains(r.notes, "node transforms applied to 1 of 2 mesh instances")) << notes_of(r);
}

TEST(SurfaceIoPml, TrianglesOfEveryComponentOneRegionEach) {
  const ReadResult r = read_surface(kData + "/camitk/icosahedron.pml");
  EXPECT_EQ(r.format, "pml");
  EXPECT_EQ(r.surface.vertices.size(), 12u);
  EXPECT_EQ(r.surface.vertices[1], Eigen::Vector3d(40.4508, 77.8211, -13.143));
  EXPECT_EQ(r.surface.triangles.size(), 20u);
  EXPECT_EQ(r.surface.region_names,
            (std::vector<std::string>{"Facet of region #0 (icosahedron)", "Facet of Chapeau(5)"}));
  EXPECT_TRUE(contains(r.notes, "13 POLY_VERTEX")) << notes_of(r);
  const ReadResult trunk = read_surface(kData + "/camitk/human-trunk.pml");
  EXPECT_EQ(trunk.surface.triangles.size(), 168u);
  EXPECT_EQ(trunk.surface.lines.size(), 149u);
  // A model of hexahedra holds no surface.
  refusal(kData + "/camitk/cube1.pml", "no triangles (8 vertices, 0 lines");
}

// ---------------------------------------------------------------------------------------------
// Writing

TEST_F(SurfaceIoWrite, NonFiniteLeavesNoFileAndKeepsTheOldOne) {
  Surface s = generated();
  s.vertices[7].y() = std::numeric_limits<double>::quiet_NaN();
  for (const std::string ext : {".vtp", ".stl", ".ply", ".obj", ".vtk", ".pml"}) {
    SCOPED_TRACE(ext);
    EXPECT_THROW(write_surface(path(std::string("nan") + ext), s), std::invalid_argument);
  }
  EXPECT_TRUE(files().empty());
  write_file(path("old.obj"), "old");
  EXPECT_THROW(write_surface(path("old.obj"), s), std::invalid_argument);
  EXPECT_EQ(read_file(path("old.obj")), "old");
  EXPECT_EQ(files(), std::vector<std::string>{"old.obj"});

  Surface infinite_data = generated();
  infinite_data.point_data[0].values[3] = std::numeric_limits<double>::infinity();
  EXPECT_THROW(write_surface(path("inf.vtk"), infinite_data), std::invalid_argument);
  Surface bad_index = generated();
  bad_index.triangles[2][1] = 99;
  EXPECT_THROW(write_surface(path("index.ply"), bad_index), std::invalid_argument);
  EXPECT_EQ(files(), std::vector<std::string>{"old.obj"});
}

TEST_F(SurfaceIoWrite, UnknownExtensionIsAnInputErrorListingTheFormats) {
  try {
    write_surface(path("mesh.off"), generated());
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    const std::string message = e.what();
    EXPECT_EQ(message.rfind(path("mesh.off") + ":", 0), 0u) << message;
    EXPECT_NE(message.find(".vtp, .stl, .ply, .obj, .vtk or .pml"), std::string::npos) << message;
  }
  EXPECT_THROW(write_surface(path("mesh"), generated()), InputError);
  EXPECT_TRUE(files().empty());
}

// A temporary that a killed writer left (its process gone) is removed by the next write of that
// file; one whose process lives (this one's parent, say) is left alone.
TEST_F(SurfaceIoWrite, AKilledWritersTemporaryIsRemovedByTheNextWrite) {
  test::write_file(path("mesh.obj.tmp-4194302"), "half a mesh");
  test::write_file(path("mesh.obj.tmp-" + std::to_string(::getppid())), "someone else's");
  test::write_file(path("other.obj.tmp-4194302"), "another file's");
  write_surface(path("mesh.obj"), generated());
  EXPECT_EQ(files(), (std::vector<std::string>{"mesh.obj", "mesh.obj.tmp-" + std::to_string(::getppid()), "other.obj.tmp-4194302"}));
}

TEST_F(SurfaceIoWrite, FailedWriteLeavesNothing) {
  EXPECT_THROW(write_surface(path("no/such/dir/mesh.obj"), generated()), std::runtime_error);
  EXPECT_TRUE(files().empty());
}

TEST_F(SurfaceIoWrite, ObjAndVtkText) {
  Surface s;
  s.vertices = {{0.1, -0.0, 1e-300}, {1, 0, 0}, {0, 1, 0}};
  s.triangles = {{0, 1, 2}};
  write_surface(path("t.obj"), s);
  EXPECT_EQ(read_file(path("t.obj")),
            "# written by phrenic: 3 vertices, 1 triangles, 0 lines\n"
            "v 0.10000000000000001 -0 1e-300\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  write_surface(path("t.vtk"), s);
  EXPECT_EQ(read_file(path("t.vtk")),
            "# vtk DataFile Version 3.0\nphrenic surface\nASCII\nDATASET POLYDATA\n"
            "POINTS 3 double\n0.10000000000000001 -0 1e-300\n1 0 0\n0 1 0\n"
            "POLYGONS 1 4\n3 0 1 2\n");
  write_surface(path("t.pml"), s);
  const std::string pml = read_file(path("t.pml"));
  EXPECT_NE(pml.find("x=\"0.10000000000000001\""), std::string::npos) << pml;
  EXPECT_NE(pml.find("<structuralComponent name=\"surface\">"), std::string::npos) << pml;
  EXPECT_NE(pml.find("type=\"TRIANGLE\""), std::string::npos) << pml;
}

}  // namespace
}  // namespace phrenic::io
