#include "io/vtk.hpp"

#include "io/errors.hpp"
#include "test_util.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <filesystem>
#include <limits>
#include <regex>
#include <stdexcept>
#include <string>
#include <vector>

namespace phrenic::io {
namespace {

namespace fs = std::filesystem;

// Each test gets a fresh directory, removed afterwards.
class VtkTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = test::make_temp_dir("phrenic_vtk_");
    ASSERT_FALSE(dir_.empty());
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string path(const std::string& name) const { return dir_ + "/" + name; }

  std::vector<std::string> files() const { return test::file_names(dir_); }

  std::string dir_;
};

using test::bits;
using test::read_file;
using test::write_file;

// Values that a short or locale-dependent printer would not bring back bit for bit.
const std::vector<double> kAwkward = {
    0.1, 1e-300, -0.0, 123456.789012345678, 1.0 / 3, std::nextafter(1.0, 2.0),
    std::numeric_limits<double>::denorm_min(), -2.5e-310, std::numeric_limits<double>::max(),
    -std::numeric_limits<double>::min(), 0.0, -1e22};

// Four vertices, two triangles, a polyline of two segments, a scalar and a 3-vector array.
Surface sample_surface() {
  Surface s;
  s.vertices = {{kAwkward[0], kAwkward[1], kAwkward[2]},
                {kAwkward[3], kAwkward[4], kAwkward[5]},
                {kAwkward[6], kAwkward[7], kAwkward[8]},
                {kAwkward[9], kAwkward[10], kAwkward[11]}};
  s.triangles = {{0, 1, 2}, {0, 2, 3}};
  s.lines = {{0, 1}, {1, 3}};
  s.point_data.push_back({"pressure & <flow>", 1, {kAwkward[3], kAwkward[2], kAwkward[1], 7}});
  DataArray displacement{"displacement", 3, {}};
  for (int i = 0; i < 12; ++i) displacement.values.push_back(kAwkward[(i * 5) % 12]);
  s.point_data.push_back(displacement);
  return s;
}

void expect_bitwise_equal(const std::vector<double>& a, const std::vector<double>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_EQ(bits(a[i]), bits(b[i])) << "value " << i;
}

void expect_same(const Surface& expected, const Surface& actual) {
  ASSERT_EQ(expected.vertices.size(), actual.vertices.size());
  for (std::size_t i = 0; i < expected.vertices.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      EXPECT_EQ(bits(expected.vertices[i][k]), bits(actual.vertices[i][k])) << "vertex " << i;
    }
  }
  EXPECT_EQ(expected.triangles, actual.triangles);
  EXPECT_EQ(expected.lines, actual.lines);
  ASSERT_EQ(expected.point_data.size(), actual.point_data.size());
  for (std::size_t i = 0; i < expected.point_data.size(); ++i) {
    EXPECT_EQ(expected.point_data[i].name, actual.point_data[i].name);
    EXPECT_EQ(expected.point_data[i].components, actual.point_data[i].components);
    expect_bitwise_equal(expected.point_data[i].values, actual.point_data[i].values);
  }
}

// Reads path expecting an InputError that names the file and contains `expected`.
void expect_input_error(const std::string& path, const std::string& expected) {
  try {
    read_vtp(path);
    ADD_FAILURE() << "no InputError reading " << path;
  } catch (const InputError& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find(path), std::string::npos) << message;
    EXPECT_NE(message.find(expected), std::string::npos) << message;
  }
}

// A hand-written PolyData file: `piece` holds the Piece attributes, `body` its elements.
std::string polydata(const std::string& piece, const std::string& body) {
  return "<?xml version=\"1.0\"?>\n"
         "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\">\n"
         "<PolyData><Piece " + piece + ">\n" + body + "</Piece></PolyData></VTKFile>\n";
}

// <Points> with n points on the x axis.
std::string points(int n) {
  std::string text =
      "<Points><DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n";
  for (int i = 0; i < n; ++i) text += std::to_string(i) + " 0 0\n";
  return text + "</DataArray></Points>\n";
}

std::string cells(const std::string& element, const std::string& connectivity,
                  const std::string& offsets) {
  return "<" + element + ">" +
         "<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">" + connectivity +
         "</DataArray><DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">" + offsets +
         "</DataArray></" + element + ">\n";
}

TEST_F(VtkTest, RoundTripKeepsEveryBit) {
  const Surface surface = sample_surface();
  write_vtp(path("mesh.vtp"), surface);
  expect_same(surface, read_vtp(path("mesh.vtp")));
  EXPECT_EQ(files(), std::vector<std::string>{"mesh.vtp"});
  EXPECT_TRUE(std::signbit(read_vtp(path("mesh.vtp")).vertices[0].z()));
}

TEST_F(VtkTest, WritesAsciiPolyDataLayout) {
  write_vtp(path("mesh.vtp"), sample_surface());
  const std::string text = read_file(path("mesh.vtp"));
  for (const char* expected :
       {"<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\">",
        "NumberOfPoints=\"4\" NumberOfPolys=\"2\" NumberOfLines=\"2\"",
        "<DataArray type=\"Float64\" Name=\"Points\" NumberOfComponents=\"3\" format=\"ascii\">",
        "<DataArray type=\"Int64\" Name=\"connectivity\"",
        "<DataArray type=\"Int64\" Name=\"offsets\"",
        "Name=\"pressure &amp; &lt;flow&gt;\" NumberOfComponents=\"1\"",
        "Name=\"displacement\" NumberOfComponents=\"3\"", "0.10000000000000001"}) {
    EXPECT_NE(text.find(expected), std::string::npos) << expected;
  }
}

TEST_F(VtkTest, RoundTripOfEmptyArrays) {
  Surface empty;
  write_vtp(path("empty.vtp"), empty);
  expect_same(empty, read_vtp(path("empty.vtp")));

  Surface no_vertices;
  no_vertices.point_data.push_back({"velocity", 3, {}});
  write_vtp(path("arrays.vtp"), no_vertices);
  expect_same(no_vertices, read_vtp(path("arrays.vtp")));

  Surface no_cells;
  no_cells.vertices = {{1, 2, 3}, {4, 5, 6}};
  write_vtp(path("points.vtp"), no_cells);
  expect_same(no_cells, read_vtp(path("points.vtp")));
}

TEST_F(VtkTest, RefusesNonFiniteCoordinateWithoutWritingAFile) {
  Surface surface = sample_surface();
  surface.vertices[2].y() = std::nan("");
  try {
    write_vtp(path("mesh.vtp"), surface);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("'Points'"), std::string::npos) << message;
    EXPECT_NE(message.find("vertex 2"), std::string::npos) << message;
  }
  EXPECT_TRUE(files().empty());
}

TEST_F(VtkTest, RefusesNonFiniteDataAndKeepsTheOldFile) {
  const Surface good = sample_surface();
  write_vtp(path("mesh.vtp"), good);
  Surface bad = good;
  bad.point_data[1].values[7] = -std::numeric_limits<double>::infinity();   // vertex 2, y
  try {
    write_vtp(path("mesh.vtp"), bad);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("'displacement'"), std::string::npos) << message;
    EXPECT_NE(message.find("vertex 2"), std::string::npos) << message;
  }
  EXPECT_EQ(files(), std::vector<std::string>{"mesh.vtp"});
  expect_same(good, read_vtp(path("mesh.vtp")));
}

TEST_F(VtkTest, RefusesInconsistentSurface) {
  Surface surface = sample_surface();
  surface.triangles.push_back({0, 1, 4});
  EXPECT_THROW(write_vtp(path("mesh.vtp"), surface), std::invalid_argument);
  surface = sample_surface();
  surface.point_data[0].values.pop_back();
  EXPECT_THROW(write_vtp(path("mesh.vtp"), surface), std::invalid_argument);
  EXPECT_TRUE(files().empty());
}

TEST_F(VtkTest, FailedRenameRemovesTheTemporary) {
  // A non-empty directory where the file should go: the rename onto it fails.
  fs::create_directories(path("taken/inside"));
  try {
    write_vtp(path("taken"), sample_surface());
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path("taken")), std::string::npos) << e.what();
  }
  EXPECT_EQ(files(), std::vector<std::string>{"taken"});
}

TEST_F(VtkTest, UnwritableDirectoryIsARuntimeError) {
  EXPECT_THROW(write_vtp(path("missing/mesh.vtp"), sample_surface()), std::runtime_error);
}

TEST_F(VtkTest, ReadsGeneralPolyData) {
  // Int32 cells, Float32 and Int32 point data, a polyline of four points, verts ignored.
  write_file(path("general.vtp"),
             polydata("NumberOfPoints=\"4\" NumberOfVerts=\"1\" NumberOfLines=\"1\" "
                      "NumberOfPolys=\"1\"",
                      "<PointData Scalars=\"t\">"
                      "<DataArray type=\"Float32\" Name=\"t\" format=\"ascii\">0.5 1 1.5 2"
                      "</DataArray>"
                      "<DataArray type=\"Int32\" Name=\"label\" NumberOfComponents=\"2\" "
                      "format=\"ascii\">1 2\n3 4\n5 6\n7 -8</DataArray></PointData>" +
                          points(4) +
                          "<Verts><DataArray type=\"Int32\" Name=\"connectivity\" "
                          "format=\"ascii\">0</DataArray><DataArray type=\"Int32\" "
                          "Name=\"offsets\" format=\"ascii\">1</DataArray></Verts>" +
                          cells("Lines", "0 1 2 3", "4") + cells("Polys", "3 2 1", "3")));
  const Surface s = read_vtp(path("general.vtp"));
  ASSERT_EQ(s.vertices.size(), 4u);
  EXPECT_EQ(s.vertices[3].x(), 3.0);
  EXPECT_EQ(s.triangles, (std::vector<std::array<int, 3>>{{3, 2, 1}}));
  EXPECT_EQ(s.lines, (std::vector<std::array<int, 2>>{{0, 1}, {1, 2}, {2, 3}}));
  ASSERT_EQ(s.point_data.size(), 2u);
  EXPECT_EQ(s.point_data[0].name, "t");
  EXPECT_EQ(s.point_data[0].components, 1);
  EXPECT_EQ(s.point_data[0].values, (std::vector<double>{0.5, 1, 1.5, 2}));
  EXPECT_EQ(s.point_data[1].components, 2);
  EXPECT_EQ(s.point_data[1].values, (std::vector<double>{1, 2, 3, 4, 5, 6, 7, -8}));
}

TEST_F(VtkTest, TruncatedFileIsAnInputError) {
  write_vtp(path("mesh.vtp"), sample_surface());
  const std::string text = read_file(path("mesh.vtp"));
  write_file(path("truncated.vtp"), text.substr(0, text.size() / 2));
  expect_input_error(path("truncated.vtp"), "not well-formed XML");
}

TEST_F(VtkTest, MissingFileIsAnInputError) {
  expect_input_error(path("absent.vtp"), "absent.vtp: no such file");
}

TEST_F(VtkTest, WrongPointCountIsAnInputError) {
  write_file(path("bad.vtp"), polydata("NumberOfPoints=\"12\"", points(11)));
  expect_input_error(path("bad.vtp"), "has 33 values, expected 36");
}

TEST_F(VtkTest, WrongCellCountIsAnInputError) {
  write_file(path("bad.vtp"), polydata("NumberOfPoints=\"12\" NumberOfPolys=\"2\"",
                                       points(12) + cells("Polys", "0 1 2", "3")));
  expect_input_error(path("bad.vtp"), "<Polys><DataArray Name='offsets'> has 1 values, expected 2");
}

TEST_F(VtkTest, OutOfRangeIndexIsAnInputError) {
  write_file(path("bad.vtp"), polydata("NumberOfPoints=\"12\" NumberOfPolys=\"2\"",
                                       points(12) + cells("Polys", "0 1 2 3 4 17", "3 6")));
  expect_input_error(path("bad.vtp"),
                     "<DataArray Name='connectivity'> index 17 out of range (0..11) at position 5");
}

TEST_F(VtkTest, QuadPolygonIsAnInputError) {
  write_file(path("bad.vtp"), polydata("NumberOfPoints=\"12\" NumberOfPolys=\"2\"",
                                       points(12) + cells("Polys", "0 1 2 3 4 5 6", "3 7")));
  expect_input_error(path("bad.vtp"), "polygon 1 has 4 vertices");
}

TEST_F(VtkTest, BadOffsetsAreAnInputError) {
  write_file(path("decreasing.vtp"),
             polydata("NumberOfPoints=\"12\" NumberOfLines=\"2\"",
                      points(12) + cells("Lines", "0 1 2 3", "4 2")));
  expect_input_error(path("decreasing.vtp"), "offset 2 at position 1 is less than");
  write_file(path("short.vtp"), polydata("NumberOfPoints=\"12\" NumberOfPolys=\"1\"",
                                         points(12) + cells("Polys", "0 1 2 3", "3")));
  expect_input_error(path("short.vtp"), "ends at 3 but connectivity has 4 values");
}

TEST_F(VtkTest, WrongPointDataCountIsAnInputError) {
  write_file(path("bad.vtp"),
             polydata("NumberOfPoints=\"2\"",
                      "<PointData><DataArray type=\"Float64\" Name=\"v\" NumberOfComponents=\"3\" "
                      "format=\"ascii\">1 2 3 4 5</DataArray></PointData>" + points(2)));
  expect_input_error(path("bad.vtp"), "<PointData><DataArray Name='v'> has 5 values, expected 6");
}

TEST_F(VtkTest, BadNumberIsAnInputError) {
  write_file(path("bad.vtp"), polydata("NumberOfPoints=\"1\"",
                                       "<Points><DataArray type=\"Float64\" "
                                       "NumberOfComponents=\"3\" format=\"ascii\">1 2,5 3"
                                       "</DataArray></Points>"));
  expect_input_error(path("bad.vtp"), "value 1 '2,5' is not a number");
  write_file(path("nan.vtp"), polydata("NumberOfPoints=\"1\"",
                                       "<Points><DataArray type=\"Float64\" "
                                       "NumberOfComponents=\"3\" format=\"ascii\">1 nan 3"
                                       "</DataArray></Points>"));
  expect_input_error(path("nan.vtp"), "value 1 'nan' is not finite");
}

TEST_F(VtkTest, BinaryDataIsAnInputError) {
  write_file(path("bad.vtp"), polydata("NumberOfPoints=\"1\"",
                                       "<Points><DataArray type=\"Float64\" "
                                       "NumberOfComponents=\"3\" format=\"binary\">AAAA"
                                       "</DataArray></Points>"));
  expect_input_error(path("bad.vtp"), "only ascii is supported");
}

TEST_F(VtkTest, OtherDatasetIsAnInputError) {
  write_file(path("grid.vtu"), "<VTKFile type=\"UnstructuredGrid\"><UnstructuredGrid/></VTKFile>");
  expect_input_error(path("grid.vtu"), "expected <VTKFile type=\"PolyData\">");
}

// ---------------------------------------------------------------------------------------------
// Regions: the cell array Region and the field data string array RegionNames

// sample_surface() with its two triangles in two regions of three names: one with XML's special
// characters, one beyond ASCII (UTF-8 bytes, written as negative chars as VTK does), one empty.
Surface labelled_surface() {
  Surface s = sample_surface();
  s.region_names = {"diaphragme & <dome>", "c\xC5\x93ur", ""};
  s.triangle_region = {2, 1};
  return s;
}

TEST_F(VtkTest, RegionsSurviveARoundTrip) {
  const Surface s = labelled_surface();
  write_vtp(path("regions.vtp"), s);
  const Surface back = read_vtp(path("regions.vtp"));
  expect_same(s, back);
  EXPECT_EQ(back.triangle_region, s.triangle_region);
  EXPECT_EQ(back.region_names, s.region_names);
  const std::string text = read_file(path("regions.vtp"));
  // one value per cell, the two line cells first (-1), then the triangles
  const std::regex region(
      "<CellData>\\s*<DataArray type=\"Int32\" Name=\"Region\" NumberOfComponents=\"1\" "
      "format=\"ascii\">\\s*-1 -1 2 1\\s*</DataArray>");
  EXPECT_TRUE(std::regex_search(text, region)) << text;
  EXPECT_NE(text.find("<FieldData>"), std::string::npos) << text;
  EXPECT_NE(text.find("type=\"String\" Name=\"RegionNames\" NumberOfTuples=\"3\""),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("99 -59 -109 117 114 0"), std::string::npos) << text;   // "cœur"
  EXPECT_LT(text.find("<FieldData>"), text.find("<Piece"));   // the dataset's, not the piece's
}

TEST_F(VtkTest, ASurfaceWithoutRegionsWritesNoRegionArray) {
  Surface s = sample_surface();
  s.region_names = {"names alone are no labels"};
  write_vtp(path("plain.vtp"), s);
  const std::string text = read_file(path("plain.vtp"));
  EXPECT_EQ(text.find("Region"), std::string::npos) << text;
  EXPECT_EQ(text.find("<CellData"), std::string::npos) << text;
  EXPECT_EQ(text.find("<FieldData"), std::string::npos) << text;
  const Surface back = read_vtp(path("plain.vtp"));
  EXPECT_TRUE(back.triangle_region.empty());
  EXPECT_TRUE(back.region_names.empty());
}

TEST_F(VtkTest, RefusesRegionsItCannotWrite) {
  Surface s = labelled_surface();
  s.triangle_region.pop_back();
  EXPECT_THROW(write_vtp(path("mesh.vtp"), s), std::invalid_argument);
  s = labelled_surface();
  s.triangle_region[1] = 3;   // 3 names
  try {
    write_vtp(path("mesh.vtp"), s);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("triangle 1 has region 3 but there are 3 region names"),
              std::string::npos)
        << e.what();
  }
  s = labelled_surface();
  s.region_names[0] = std::string("a\0b", 3);
  EXPECT_THROW(write_vtp(path("mesh.vtp"), s), std::invalid_argument);
  EXPECT_TRUE(files().empty());
}

// A PolyData file with field data `fields`, 12 points, a line, two triangles and `cell_data`.
std::string labelled_polydata(const std::string& fields, const std::string& cell_data) {
  return "<?xml version=\"1.0\"?>\n"
         "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\">\n"
         "<PolyData>" + fields +
         "<Piece NumberOfPoints=\"12\" NumberOfLines=\"1\" NumberOfPolys=\"2\">\n" +
         "<CellData>" + cell_data + "</CellData>" + points(12) + cells("Lines", "7 8", "2") +
         cells("Polys", "0 1 2 3 4 5", "3 6") + "</Piece></PolyData></VTKFile>\n";
}

const std::string kTwoNames =
    "<FieldData><DataArray type=\"String\" Name=\"RegionNames\" NumberOfTuples=\"2\" "
    "format=\"ascii\">97 0 98 99 0</DataArray></FieldData>";

std::string region_array(const std::string& values) {
  return "<DataArray type=\"Int32\" Name=\"Region\" format=\"ascii\">" + values + "</DataArray>";
}

TEST_F(VtkTest, ReadsRegionsWrittenByHand) {
  write_file(path("ok.vtp"), labelled_polydata(kTwoNames, region_array("-1 1 0")));
  const Surface s = read_vtp(path("ok.vtp"));
  EXPECT_EQ(s.region_names, (std::vector<std::string>{"a", "bc"}));
  EXPECT_EQ(s.triangle_region, (std::vector<int>{1, 0}));
}

// As VTK 9 (ParaView) writes them back: RegionNames an <Array>, on one row; every count given.
TEST_F(VtkTest, ReadsRegionsAsVtkWritesThem) {
  write_file(path("vtk.vtp"),
             "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\">\n<PolyData>"
             "<FieldData><Array type=\"String\" Name=\"RegionNames\" NumberOfTuples=\"2\" "
             "format=\"ascii\">\n 97 0 98 99 0\n</Array></FieldData>"
             "<Piece NumberOfPoints=\"12\" NumberOfVerts=\"0\" NumberOfLines=\"1\" "
             "NumberOfStrips=\"0\" NumberOfPolys=\"2\"><CellData>"
             "<DataArray type=\"Int32\" Name=\"Region\" format=\"ascii\" RangeMin=\"-1\" "
             "RangeMax=\"1\">-1 1 0</DataArray></CellData>" +
                 points(12) + cells("Lines", "7 8", "2") + cells("Polys", "0 1 2 3 4 5", "3 6") +
                 "</Piece></PolyData></VTKFile>\n");
  const Surface s = read_vtp(path("vtk.vtp"));
  EXPECT_EQ(s.region_names, (std::vector<std::string>{"a", "bc"}));
  EXPECT_EQ(s.triangle_region, (std::vector<int>{1, 0}));
}

TEST_F(VtkTest, RegionArrayOfTheWrongLengthIsAnInputError) {
  // one value per polygon only: the line cell's is missing
  write_file(path("short.vtp"), labelled_polydata(kTwoNames, region_array("1 0")));
  expect_input_error(path("short.vtp"),
                     "<CellData><DataArray Name='Region'> has 2 values, expected 3 (one per cell");
}

TEST_F(VtkTest, RegionPastRegionNamesIsAnInputError) {
  write_file(path("past.vtp"), labelled_polydata(kTwoNames, region_array("-1 0 2")));
  expect_input_error(path("past.vtp"),
                     "<CellData><DataArray Name='Region'> value 2 of polygon 1 is not an index "
                     "into RegionNames (0..1)");
  write_file(path("negative.vtp"), labelled_polydata(kTwoNames, region_array("0 -1 0")));
  expect_input_error(path("negative.vtp"), "value -1 of polygon 0 is not an index");
  write_file(path("nameless.vtp"), labelled_polydata("", region_array("-1 0 0")));
  expect_input_error(path("nameless.vtp"),
                     "value 0 of polygon 0 is not an index into RegionNames (the file has no "
                     "<FieldData><DataArray Name='RegionNames'>)");
}

TEST_F(VtkTest, BadRegionNamesAreAnInputError) {
  const auto names = [](const std::string& tuples, const std::string& values) {
    return "<FieldData><DataArray type=\"String\" Name=\"RegionNames\" NumberOfTuples=\"" +
           tuples + "\" format=\"ascii\">" + values + "</DataArray></FieldData>";
  };
  write_file(path("open.vtp"), labelled_polydata(names("2", "97 0 98"), region_array("-1 0 0")));
  expect_input_error(path("open.vtp"), "the last name is not ended by a 0");
  write_file(path("count.vtp"), labelled_polydata(names("3", "97 0 98 0"), region_array("-1 0 0")));
  expect_input_error(path("count.vtp"), "holds 2 names but NumberOfTuples='3'");
  write_file(path("byte.vtp"), labelled_polydata(names("1", "300 0"), region_array("-1 0 0")));
  expect_input_error(path("byte.vtp"), "(300) is not a byte");
}

TEST_F(VtkTest, PvdListsTheFramesInOrder) {
  const std::vector<PvdEntry> entries = {
      {0.0, "frame_0000.vtp"}, {0.1, "frame_0001.vtp"}, {1e-300, "frame_0002.vtp"},
      {2.5, "frames/frame_0003.vtp"}};
  write_pvd(path("series.pvd"), entries);
  EXPECT_EQ(files(), std::vector<std::string>{"series.pvd"});

  const std::string text = read_file(path("series.pvd"));
  EXPECT_NE(text.find("<VTKFile type=\"Collection\" version=\"0.1\">"), std::string::npos);
  EXPECT_NE(text.find("<Collection>"), std::string::npos);
  const std::regex dataset(
      "<DataSet timestep=\"([^\"]*)\" group=\"\" part=\"0\" file=\"([^\"]*)\"/>");
  std::vector<PvdEntry> listed;
  for (auto it = std::sregex_iterator(text.begin(), text.end(), dataset);
       it != std::sregex_iterator(); ++it) {
    listed.push_back({std::strtod((*it)[1].str().c_str(), nullptr), (*it)[2].str()});
  }
  ASSERT_EQ(listed.size(), entries.size());
  for (std::size_t i = 0; i < entries.size(); ++i) {
    EXPECT_EQ(bits(listed[i].time), bits(entries[i].time)) << "entry " << i;
    EXPECT_EQ(listed[i].file, entries[i].file);
  }
}

TEST_F(VtkTest, PvdRefusesNonFiniteTime) {
  EXPECT_THROW(write_pvd(path("series.pvd"), {{0, "a.vtp"}, {INFINITY, "b.vtp"}}),
               std::invalid_argument);
  EXPECT_TRUE(files().empty());
}

}  // namespace
}  // namespace phrenic::io
