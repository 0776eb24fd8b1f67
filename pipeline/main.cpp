// phrenic: the command-line tool. Exit status 0 on success, 2 for bad usage or bad input (one
// "error:" line naming the file, the place and what was expected), 1 for a failure while running.
#include <CLI/CLI.hpp>

#include <filesystem>
#include <iostream>
#include <sstream>

#include "io/errors.hpp"
#include "io/lml.hpp"
#include "io/pml.hpp"
#include "io/surface_io.hpp"
#include "io/validate.hpp"
#include "pipeline/files.hpp"
#include "pipeline/mesh_stage.hpp"
#include "pipeline/scene.hpp"
#include "pipeline/simulate.hpp"
#include "sim/model.hpp"

namespace {

namespace fs = std::filesystem;
using namespace phrenic;

std::string extension(const std::string& path) {
  std::string e = fs::path(path).extension().string();
  for (auto& c : e) c = char(std::tolower(static_cast<unsigned char>(c)));
  return e;
}

int run_simulate(const std::string& scene_path, const std::string& loads, const std::string& out_dir,
                 bool no_frames, bool quiet) {
  if (!out_dir.empty() && fs::exists(out_dir) && !fs::is_directory(out_dir))
    throw io::InputError("--out " + out_dir + ": exists and is not a folder");
  pipeline::LoadedScene scene;
  if (extension(scene_path) == ".pml") {
    std::string lml = loads;
    const fs::path beside = fs::path(scene_path).replace_extension(".lml");
    if (lml.empty() && fs::exists(beside)) lml = beside.string();
    scene = pipeline::load_pml_scene(scene_path, lml);
  } else {
    if (!loads.empty()) throw io::InputError("--loads: only for a PML model; a scene file names its loads itself");
    scene = pipeline::load_scene(scene_path);
  }
  sim::Model model;
  try {
    model = sim::compile(scene.spec);
  } catch (const sim::CompileError& e) {
    throw io::InputError(scene_path + ": " + e.what());
  }
  if (!quiet)
    std::cerr << "simulate: " << model.n << " particles, " << model.fibres.size() << " fibres, "
              << model.substeps << " substep(s) per " << model.integrator.time_step << " s step\n";
  pipeline::SimulateOptions options;
  options.out_dir = out_dir;
  options.frames = !no_frames;
  options.progress = !quiet;
  const pipeline::SimulateResult r = pipeline::simulate(scene, model, options);
  if (out_dir.empty()) std::cout << r.summary.dump(2) << "\n";
  if (!r.status.ok()) {
    std::cerr << "error: " << scene_path << ": " << r.status.message << "\n";
    return 1;
  }
  if (!quiet) {
    const auto& ms = r.summary["measures"];
    std::cerr << "simulate: " << r.steps << " steps in " << r.wall_s << " s ("
              << r.summary["steps_per_s"].get<double>() << " steps/s); end-inspiration dV = "
              << ms["delta_V_ml"].get<double>() << " ml, dH = " << ms["delta_H_mm"].get<double>()
              << " mm, dL = " << ms["delta_L_mm"].get<double>() << " mm\n";
    if (!out_dir.empty()) std::cerr << "simulate: wrote " << out_dir << "/summary.json\n";
  }
  return 0;
}

int run_check(const std::string& path, bool json, bool no_self_intersections) {
  const io::ReadResult read = io::read_surface(path);
  io::ValidateOptions options;
  options.self_intersections = !no_self_intersections;
  const io::MeshReport report = io::validate(read.surface, options);
  const nlohmann::json j = pipeline::report_json(path, read, report);
  if (json) {
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  std::cout << path << ": " << read.format << ", " << report.vertices << " vertices, " << report.faces
            << " faces, " << report.components << " component(s), " << report.boundary_edges
            << " boundary edges, " << (report.closed ? "closed" : "open") << ", "
            << (report.manifold ? "manifold" : "not manifold");
  if (report.closed) std::cout << ", volume " << report.volume_mm3 / 1000 << " ml";
  std::cout << "\n";
  for (const auto& n : read.notes) std::cout << "  note: " << n << "\n";
  for (const auto& w : report.warnings) std::cout << "  warning: " << w << "\n";
  for (const auto& p : report.problems) std::cout << "  problem: " << p << "\n";
  return 0;
}

int run_convert(const std::string& in, const std::string& out, const std::vector<std::string>& repairs,
                const std::vector<double>& superior, bool quiet) {
  const std::string ein = extension(in), eout = extension(out);
  // PML and LML to themselves: CamiTK's canonical form, everything the file holds kept.
  if ((ein == ".pml" && eout == ".pml") || (ein == ".lml" && eout == ".lml")) {
    if (!repairs.empty()) throw io::InputError("--repair: a PML or LML model is converted as it is");
    pipeline::write_file_atomically(out, ein == ".pml" ? io::to_pml_string(io::read_pml(in)) : io::to_lml_string(io::read_lml(in)));
    if (!quiet) std::cerr << "convert: wrote " << out << " (canonical " << (ein == ".pml" ? "PML" : "LML") << ")\n";
    return 0;
  }
  io::ReadResult read = io::read_surface(in);
  io::RepairOptions options = pipeline::parse_repairs(repairs);
  if (superior.size() == 3) {
    if (!(std::abs(superior[0]) + std::abs(superior[1]) + std::abs(superior[2]) > 0))
      throw io::InputError("--superior: the axis must not be zero");
    options.superior = {superior[0], superior[1], superior[2]};
  }
  const std::vector<std::string> done = io::repair(read.surface, options);
  io::write_surface(out, read.surface);
  if (!quiet) {
    for (const auto& n : read.notes) std::cerr << "convert: read: " << n << "\n";
    for (const auto& d : done) std::cerr << "convert: repair: " << d << "\n";
    std::cerr << "convert: wrote " << out << " (" << read.surface.vertices.size() << " vertices, "
              << read.surface.triangles.size() << " triangles)\n";
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"phrenic: patient-specific diaphragm and trunk model"};
  app.require_subcommand(1);

  std::string scene, loads, out_dir;
  bool no_frames = false, quiet = false;
  CLI::App* simulate = app.add_subcommand("simulate", "Simulate a scene (YAML) or a PML model");
  simulate->add_option("SCENE", scene, "scene file (.yaml) or PML model (.pml)")->required();
  simulate->add_option("--out", out_dir, "folder for summary.json, monitors.csv and frames (default: print the summary)");
  simulate->add_option("--loads", loads, "LML loads for a PML model (default: the .lml beside it)");
  simulate->add_flag("--no-frames", no_frames, "write no .vtp frames");
  simulate->add_flag("--quiet", quiet, "no progress on stderr");

  std::string mesh;
  bool json = false, no_self = false;
  CLI::App* check = app.add_subcommand("check", "Read and validate a surface (STL, OBJ, PLY, OFF, glTF, VTK, VTP, PML)");
  check->add_option("MESH", mesh, "the surface file")->required();
  check->add_flag("--json", json, "print the report as JSON");
  check->add_flag("--no-self-intersections", no_self, "skip the self-intersection test (the slowest)");

  std::string in, out;
  std::vector<std::string> repairs;
  std::vector<double> superior;
  CLI::App* convert = app.add_subcommand("convert", "Convert a surface between formats, optionally repaired; PML/LML to canonical form");
  convert->add_option("IN", in, "input file")->required();
  convert->add_option("OUT", out, "output file (.vtp .stl .ply .obj .vtk .pml)")->required();
  convert->add_option("--repair", repairs,
                      "weld[=TOL_MM], drop-degenerate, orient, keep-largest[=N], fill-holes[=MAX_EDGES], scale=FACTOR, thoracic-face");
  convert->add_option("--superior", superior, "superior axis for thoracic-face (default 0 0 1)")->expected(3);
  convert->add_flag("--quiet", quiet, "no report on stderr");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  try {
    if (*simulate) return run_simulate(scene, loads, out_dir, no_frames, quiet);
    if (*check) return run_check(mesh, json, no_self);
    if (*convert) return run_convert(in, out, repairs, superior, quiet);
  } catch (const io::InputError& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
