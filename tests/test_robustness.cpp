// Hostile and broken inputs (docs/robustness.md): JSON outputs never hold a lost number, and the
// limits of io/input_limits.hpp refuse what a file claims before memory is taken for it.
#include <fcntl.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <functional>
#include <limits>
#include <regex>
#include <string>

#include "io/input_limits.hpp"
#include "io/json_text.hpp"
#include "io/lml.hpp"
#include "io/pml.hpp"
#include "io/surface_io.hpp"
#include "io/trace.hpp"
#include "pipeline/case.hpp"
#include "pipeline/compare.hpp"
#include "pipeline/scene.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace phrenic;
using nlohmann::json;

namespace {

bool has(const std::string& text, const std::string& what) { return text.find(what) != std::string::npos; }

// A file of `bytes` bytes that holds no data (a hole): a 2 GiB input that costs no disk.
void sparse_file(const std::string& path, off_t bytes) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(::ftruncate(fd, bytes), 0);
  ::close(fd);
}

}  // namespace

// ---- JSON -------------------------------------------------------------------------------------

TEST(JsonText, AFiniteDocumentIsWrittenAsNlohmannIndentsIt) {
  const json j = {{"a", 1.5}, {"b", {1, 2, 3}}, {"c", {{"d", "text"}}}, {"e", nullptr}};
  EXPECT_EQ(io::json_text(j, "x.json"), j.dump(2) + "\n");
  EXPECT_EQ(io::json_text(j, "x.json", -1), j.dump());
}

// nlohmann writes NaN and ±inf as null without a word: refused instead, naming the file and where.
TEST(JsonText, RefusesNaNAndInfinityNamingTheirPlace) {
  for (double bad : {std::nan(""), double(INFINITY), -double(INFINITY)}) {
    const json j = {{"measures", {{"delta_V_ml", 406.0}, {"apex", {1.0, bad}}}}, {"a/b", 1}};
    try {
      io::json_text(j, "out/summary.json");
      ADD_FAILURE() << "accepted " << bad;
    } catch (const std::runtime_error& e) {
      EXPECT_TRUE(has(e.what(), "out/summary.json: /measures/apex/1 is not a finite number")) << e.what();
    }
  }
  json keyed = {{"a/b", NAN}};
  EXPECT_THROW(io::json_text(keyed, "k.json"), std::runtime_error);
  try {
    io::json_text(keyed, "k.json");
  } catch (const std::runtime_error& e) {
    EXPECT_TRUE(has(e.what(), "/a~1b")) << e.what();   // RFC 6901's escape of '/'
  }
  EXPECT_THROW(io::json_text(json(NAN), "top.json"), std::runtime_error);
}

// A record that must be written though its run failed nulls the lost numbers and lists them.
TEST(JsonText, NullNonFiniteListsWhatItNulled) {
  json j = {{"stable", false}, {"measures", {{"dV", NAN}, {"dL", 3.0}}}, {"apex", {INFINITY, 2.0}}};
  const auto places = io::null_non_finite(j);
  EXPECT_EQ(places, (std::vector<std::string>{"/apex/0", "/measures/dV"}));
  EXPECT_TRUE(j["measures"]["dV"].is_null());
  EXPECT_EQ(j["measures"]["dL"], 3.0);
  EXPECT_NO_THROW(io::json_text(j, "s.json"));
}

// ---- limits: what a file claims ------------------------------------------------------------------

class HostileInput : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = test::make_temp_dir("hostile"); }
  void TearDown() override { fs::remove_all(dir_); }
  std::string file(const std::string& name, const std::string& bytes) {
    const std::string p = (dir_ / name).string();
    test::write_file(p, bytes);
    return p;
  }
  std::string surface_error(const std::string& name, const std::string& bytes) {
    const std::string p = file(name, bytes);
    return test::input_error([&] { io::read_surface(p); });
  }
  fs::path dir_;
};

// Headers claiming 10⁹ vertices are refused by the element limit, naming the file and the line.
TEST_F(HostileInput, AHeaderClaimingABillionVerticesIsRefusedByTheLimit) {
  const std::string over = "1000000000 is over the limit of 100000000 (PHRENIC_LIMITS=elements=N raises it)";
  std::string e = surface_error("a.ply", "ply\nformat ascii 1.0\nelement vertex 1000000000\nproperty float x\nproperty float y\n"
                                         "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n");
  EXPECT_TRUE(has(e, "a.ply:3: element vertex count: " + over)) << e;
  e = surface_error("a.off", "OFF\n1000000000 1 0\n0 0 0\n");
  EXPECT_TRUE(has(e, "a.off:2: vertex count: " + over)) << e;
  e = surface_error("a.vtk", "# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\nPOINTS 1000000000 float\n0 0 0\n");
  EXPECT_TRUE(has(e, "a.vtk:5: POINTS count: " + over)) << e;
  e = surface_error("a.vtp", "<VTKFile type=\"PolyData\"><PolyData><Piece NumberOfPoints=\"1000000000\" NumberOfPolys=\"1\">"
                             "</Piece></PolyData></VTKFile>");
  EXPECT_TRUE(has(e, "a.vtp: <Piece> NumberOfPoints: " + over)) << e;
}

// A 2 GiB file (a 2 GB line, a huge mesh) is refused by its size before a byte is read.
TEST_F(HostileInput, ATwoGigabyteFileIsRefusedBeforeItIsRead) {
  for (const std::string name : {"huge.obj", "huge.csv"}) {
    const std::string p = (dir_ / name).string();
    sparse_file(p, off_t(2) << 30);
    const std::string e = test::input_error([&] {
      if (name == "huge.obj") io::read_surface(p);
      else io::read_trace(p);
    });
    EXPECT_TRUE(has(e, p + ": file size in bytes: 2147483648 is over the limit of 1073741824 (PHRENIC_LIMITS=file_bytes=N")) << e;
  }
}

// A line longer than 16 MiB inside an acceptable file: refused with its line number.
TEST_F(HostileInput, ALineOverTheLimitIsRefusedWithItsNumber) {
  const std::string line(std::size_t(17) << 20, '1');
  std::string p = file("long.csv", "time,RESP\n0,1\n" + line + "\n");
  std::string e = test::input_error([&] { io::read_trace(p); });
  EXPECT_TRUE(has(e, p + ":3: bytes in one line: 17825792 is over the limit of 16777216")) << e;
  p = file("long.xyz", "0 0 0\n" + line);
  e = test::input_error([&] { pipeline::read_points(p); });
  EXPECT_TRUE(has(e, p + ":2: bytes in one line: 17825792")) << e;
  e = surface_error("long.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n# " + line + "\n");
  EXPECT_TRUE(has(e, "long.obj:5: bytes in one line")) << e;
}

// More value events than the limit (10⁶) are refused before the XML's tree is built.
TEST_F(HostileInput, AnLmlWithMoreEventsThanTheLimitIsRefused) {
  std::string text = "<loads><load xsi:type=\"Translation\"><appliedTo>0</appliedTo>\n";
  text.reserve(40u * 1000001u + 200);
  for (int i = 0; i <= 1000000; ++i) text += "<valueEvent date=\"0\" value=\"1\"/>\n";
  text += "</load></loads>\n";
  const std::string e = test::input_error([&] { io::parse_lml(text, "events.lml"); });
  EXPECT_TRUE(has(e, "events.lml: value events: 1000001 is over the limit of 1000000")) << e;
}

// Aliases that double at every level (9 levels of 9 make 9⁹ nodes) are refused by the node count,
// quickly, whatever the scene's keys.
TEST_F(HostileInput, AYamlAnchorBombIsRefused) {
  std::string text = "a0: &a0 [x, x, x, x, x, x, x, x, x]\n";
  for (int level = 1; level <= 9; ++level) {
    const std::string prev = "*a" + std::to_string(level - 1);
    text += "a" + std::to_string(level) + ": &a" + std::to_string(level) + " [";
    for (int k = 0; k < 9; ++k) text += (k ? ", " : "") + prev;
    text += "]\n";
  }
  const std::string p = file("bomb.yaml", text);
  const std::string e = test::input_error([&] { pipeline::load_scene(p); });
  EXPECT_TRUE(has(e, p + ": YAML nodes (aliases expanded): 1000001 is over the limit of 1000000 (PHRENIC_LIMITS=yaml_nodes=N")) << e;
}

// PHRENIC_LIMITS overrides a limit for a run; a typo in it is an error naming the variable.
TEST_F(HostileInput, PhrenicLimitsOverridesALimitAndRefusesATypo) {
  const std::string mesh = std::string(PHRENIC_TEST_DATA) + "/bad-meshes/joined_tetrahedra.obj";
  test::CliRun r = test::run_cli("check " + mesh, dir_);
  ASSERT_NE(r.status, 2) << r.err;   // read under the defaults
  const std::string env = "env PHRENIC_LIMITS=file_bytes=10 ";
  const std::string cmd = std::string(PHRENIC_EXE) + " check " + mesh + " > /dev/null 2> " + (dir_ / "err.txt").string();
  int status = std::system((env + cmd).c_str());
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 2);
  std::string err = test::read_file((dir_ / "err.txt").string());
  EXPECT_TRUE(has(err, "file size in bytes:") && has(err, "over the limit of 10 (PHRENIC_LIMITS=file_bytes=N")) << err;
  status = std::system(("env PHRENIC_LIMITS=file_byte=10 " + cmd).c_str());
  EXPECT_EQ(WEXITSTATUS(status), 2);
  err = test::read_file((dir_ / "err.txt").string());
  EXPECT_TRUE(has(err, "error: PHRENIC_LIMITS: 'file_byte=10': expected NAME=N")) << err;
  status = std::system(("env PHRENIC_LIMITS=elements=-3 " + cmd).c_str());
  EXPECT_EQ(WEXITSTATUS(status), 2);
}

// ---- numbers: past the double range, or with trailing garbage -----------------------------------

// Each reader, on a file whose first number is `token`: read when it is a plain number, refused
// (InputError) when it lies past the double range or has trailing garbage.
TEST_F(HostileInput, EveryReaderRefusesANumberPastTheRangeOrWithTrailingGarbage) {
  auto replaced = [](std::string text, const std::string& from, const std::string& to) {
    const auto at = text.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    if (at != std::string::npos) text.replace(at, from.size(), to);
    return text;
  };
  const std::string pml = test::read_file(test::camitk("cube1.pml")), lml = test::read_file(test::camitk("cube.lml"));
  std::string scene = test::read_file(PHRENIC_SAMPLES "/trunk-paper.yaml");
  scene = replaced(replaced(scene, "pml: human-trunk.pml", "pml: " PHRENIC_SAMPLES "/human-trunk.pml"), "pressure: -45", "pressure: @");
  std::string twin = test::read_file(PHRENIC_SAMPLES "/case-twin.yaml");
  twin = std::regex_replace(twin, std::regex("twin/"), PHRENIC_SAMPLES "/twin/");
  twin = replaced(replaced(twin, "template: trunk-healthy.yaml", "template: " PHRENIC_SAMPLES "/trunk-healthy.yaml"),
                  "delta_V_ml: 520.215", "delta_V_ml: @");
  const std::size_t x = pml.find(" x=\"") + 4, event = lml.find("value=\"") + 7;
  struct Reader {
    std::string file, text;
    std::function<void(const std::string&)> read;
  };
  const auto surface = [](const std::string& p) { io::read_surface(p); };
  const std::vector<Reader> readers = {
      {"a.obj", "v @ 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", surface},
      {"a.off", "OFF\n3 1 0\n@ 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", surface},
      {"a.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty double x\nproperty double y\nproperty double z\nelement face 1\n"
                "property list uchar int vertex_indices\nend_header\n@ 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", surface},
      {"a.vtk", "# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\nPOINTS 3 double\n@ 0 0 1 0 0 0 1 0\nPOLYGONS 1 4\n3 0 1 2\n", surface},
      {"a.pml", pml.substr(0, x) + "@" + pml.substr(pml.find('"', x)), [](const std::string& p) { io::read_pml(p); }},
      {"a.lml", lml.substr(0, event) + "@" + lml.substr(lml.find('"', event)), [](const std::string& p) { io::read_lml(p); }},
      {"a.csv", "t,RESP\n0,@\n1,2\n2,3\n3,4\n4,5\n", [](const std::string& p) { io::read_trace(p); }},
      {"a.xyz", "@ 0 0\n1 2 3\n", [](const std::string& p) { pipeline::read_points(p); }},
      {"a.yaml", scene, [](const std::string& p) { pipeline::load_scene(p); }},
      {"case.yaml", twin, [](const std::string& p) { pipeline::load_case(p); }},
  };
  for (const Reader& r : readers) {
    SCOPED_TRACE(r.file);
    const auto with = [&](const std::string& token) {
      std::string text = r.text;
      text.replace(text.find('@'), 1, token);
      return file(r.file, text);
    };
    EXPECT_NO_THROW(r.read(with("1.5")));   // the control: the file is good with a plain number
    for (const std::string bad : {"1e999", "-1e999", "1.5x", "1.5.2"}) {
      const std::string p = with(bad);
      const std::string e = test::input_error([&] { r.read(p); });
      EXPECT_TRUE(has(e, r.file)) << bad << ": " << e;
    }
  }
}

// A control byte in a name, raw or as a character reference, is refused by every reader that takes
// names: XML cannot hold it (other XML readers refuse the file) and phrenic would write it back.
TEST_F(HostileInput, ANameWithAControlByteIsRefusedWhicheverRoadItTakes) {
  const std::string pml = test::read_file(test::camitk("cube1.pml")), lml = test::read_file(test::camitk("cube.lml"));
  io::Surface tri;
  tri.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  tri.triangles = {{0, 1, 2}};
  tri.point_data = {{"@", 1, {1, 2, 3}}};
  const std::string vtp = (dir_ / "written.vtp").string();
  io::write_surface(vtp, tri);
  const std::string vtp_text = test::read_file(vtp);
  tri.triangle_region = {0};
  tri.region_names = {"@"};
  const std::string surface_pml = (dir_ / "written.pml").string();
  io::write_surface(surface_pml, tri);
  const std::string surface_pml_text = test::read_file(surface_pml);
  struct Reader {
    std::string file, text, control, bad;   // `@` becomes `control` (reads) or `bad` (refused)
    std::function<void(const std::string&)> read;
  };
  const auto surface = [](const std::string& p) { io::read_surface(p); };
  const auto replaced = [](std::string text, const std::string& from, const std::string& to) {
    const auto at = text.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return at == std::string::npos ? text : text.replace(at, from.size(), to);
  };
  const std::vector<Reader> readers = {
      {"a.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\ng @\nf 1 2 3\n", "lung", "lu\x01ng", surface},
      {"a.vtk", "# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\nPOINTS 3 double\n0 0 0 1 0 0 0 1 0\nPOLYGONS 1 4\n3 0 1 2\n"
                "POINT_DATA 3\nSCALARS @ double 1\nLOOKUP_TABLE default\n1 2 3\n", "dist", "di%01st", surface},
      {"a.vtp", vtp_text, "dist", "di&#1;st", surface},
      {"b.vtp", vtp_text, "dist", "di\x02st", surface},
      {"a.pml", replaced(pml, "name=\"element list\"", "name=\"@\""), "elements", "elem&#2;ents", [](const std::string& p) { io::read_pml(p); }},
      {"b.pml", surface_pml_text, "liver", "li&#31;ver", surface},
      {"a.lml", replaced(lml, "<unit>nm</unit", "<unit>@</unit"), "nm", "n&#27;m", [](const std::string& p) { io::read_lml(p); }},
  };
  for (const Reader& r : readers) {
    SCOPED_TRACE(r.file);
    const auto with = [&](const std::string& name) { return file(r.file, replaced(r.text, "@", name)); };
    EXPECT_NO_THROW(r.read(with(r.control)));   // the control: the same file with a plain name
    const std::string p = with(r.bad);
    const std::string e = test::input_error([&] { r.read(p); });
    EXPECT_TRUE(has(e, r.file) && has(e, "control character 0x")) << e;
  }
}
