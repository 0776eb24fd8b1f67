// phrenic: the command-line tool. Exit status 0 on success, 2 for bad usage or bad input (one
// "error:" line naming the file, the place and what was expected), 1 for a failure while running,
// 130 / 143 when interrupted by SIGINT / SIGTERM (every --help says so).
#include <CLI/CLI.hpp>
#include <Eigen/Geometry>

#include <unistd.h>

#include <algorithm>
#include <csignal>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <tuple>

#include "io/errors.hpp"
#include "io/label_image.hpp"
#include "io/label_surface.hpp"
#include "io/slice_stack.hpp"
#include "io/lml.hpp"
#include "io/pml.hpp"
#include "io/surface_io.hpp"
#include "io/validate.hpp"
#include "io/json_text.hpp"
#include "pipeline/commands.hpp"
#include "pipeline/compare.hpp"
#include "pipeline/files.hpp"
#include "pipeline/labels.hpp"
#include "pipeline/mesh_stage.hpp"
#include "pipeline/register.hpp"
#include "pipeline/run.hpp"
#include "pipeline/scene.hpp"
#include "pipeline/simulate.hpp"
#include "registration/distance.hpp"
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
                 bool no_frames, bool quiet, pipeline::ErrorEstimate error_estimate) {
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
  pipeline::check_error_estimate(scene, error_estimate);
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
  options.error_estimate = error_estimate;
  const pipeline::SimulateResult r = pipeline::simulate(scene, model, options);
  if (out_dir.empty()) std::cout << io::json_text(r.summary, "the standard output");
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
    if (r.summary.contains("error_estimate")) {
      const auto& e = r.summary["error_estimate"];
      if (e.contains("error")) std::cerr << "simulate: no error estimate: " << e["error"].get<std::string>() << "\n";
      else
        std::cerr << "simulate: estimated error: dV " << e["delta_V_ml"].get<double>() << " ml, diaphragm "
                  << e["diaphragm_max_mm"].get<double>() << " mm at most (" << e["method"].get<std::string>() << ")\n";
    }
    if (!out_dir.empty()) std::cerr << "simulate: wrote " << out_dir << "/summary.json\n";
  }
  return 0;
}

// The options of a label image taken as a surface: --label, --face and how the surface and the
// contours are made; `prefix` names them for one input (register's "target-").
void add_label_options(CLI::App* app, pipeline::LabelInput& in, std::string& face, const std::string& prefix) {
  const std::string p = "--" + prefix;
  app->add_option(p + "label", in.labels, "a label image: the labels inside (comma-separated; default: every label but 0)")->delimiter(',');
  app->add_option(p + "face", face, "a label image: superior or inferior, the part of its surface facing that way (a lung mask's inferior face is the diaphragm's upper face)");
  app->add_option(p + "face-pieces", in.face_pieces, "a label image's face: keep its N largest pieces (default 0: all; a lung mask's bases: 2)");
  app->add_option(p + "adaptivity", in.surface.adaptivity, "a label image's surface: OpenVDB's adaptivity, 0 to 1 (default 0: a vertex in every crossed voxel; more: fewer triangles on flat parts)");
  app->add_option(p + "smoothing", in.surface.smoothing_mm, "a label image's surface: the Gaussian's sigma on the labels, mm (default 0.5 x the smallest spacing)");
  app->add_option(p + "min-contour-area", in.contours.min_area_mm2, "a label image's contours: smaller polygons are specks, dropped and counted, mm² (default 4 pixels)");
}

// A label image: its grid, its frame, its labels with their volumes.
int run_check_labels(const std::string& path, bool json, const std::vector<int>& wanted) {
  const io::LabelImage image = io::read_label_image(path);
  pipeline::check_labels_present(image, wanted);
  const auto counts = io::label_counts(image);
  nlohmann::json labels = nlohmann::json::object();
  for (const auto& [label, n] : counts)
    if (wanted.empty() || std::find(wanted.begin(), wanted.end(), label) != wanted.end())
      labels[std::to_string(label)] = {{"voxels", n}, {"volume_ml", double(n) * image.voxel_volume_mm3() / 1000}};
  nlohmann::json transform = nlohmann::json::array();
  for (int r = 0; r < 4; ++r) transform.push_back({image.voxel_to_world(r, 0), image.voxel_to_world(r, 1), image.voxel_to_world(r, 2), image.voxel_to_world(r, 3)});
  const nlohmann::json j = {{"file", path},
                            {"format", io::is_nifti_path(path) ? "nifti" : "slice stack"},
                            {"size", image.size},
                            {"spacing_mm", {image.spacing.x(), image.spacing.y(), image.spacing.z()}},
                            {"frame", image.frame},
                            {"transform_source", image.transform},
                            {"voxel_to_world", transform},
                            {"labels", labels},
                            {"notes", image.notes}};
  if (json) {
    std::cout << io::json_text(j, "the standard output");
    return 0;
  }
  std::cout << path << ": " << (io::is_nifti_path(path) ? "NIfTI" : "slice stack") << " label image, " << image.size[0] << " x " << image.size[1] << " x " << image.size[2] << " voxels of "
            << image.spacing.x() << " x " << image.spacing.y() << " x " << image.spacing.z() << " mm, " << image.frame << " frame from its "
            << image.transform << "\n";
  for (const auto& [label, v] : labels.items())
    std::cout << "  label " << label << ": " << v["voxels"].get<std::int64_t>() << " voxels, " << v["volume_ml"].get<double>() << " ml\n";
  for (const auto& n : image.notes) std::cout << "  note: " << n << "\n";
  return 0;
}

int run_check(const std::string& path, bool json, bool no_self_intersections) {
  const io::ReadResult read = io::read_surface(path);
  io::ValidateOptions options;
  options.self_intersections = !no_self_intersections;
  const io::MeshReport report = io::validate(read.surface, options);
  const nlohmann::json j = pipeline::report_json(path, read, report);
  if (json) {
    std::cout << io::json_text(j, "the standard output");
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

// A label image to its labels' surface or face (io/label_surface.hpp), or to its contours
// (io/label_contours.hpp), in the image's RAS frame.
int run_convert_labels(const std::string& in, const std::string& out, const pipeline::LabelInput& labels, bool contours, bool quiet) {
  const auto start = std::chrono::steady_clock::now();
  const io::LabelImage image = io::read_label_image(in);
  std::ostringstream what;
  if (contours) {
    if (labels.face != io::Face::All) throw io::InputError("--face: the contours are every slice's whole boundary; --face is for the surface");
    const io::SliceContours c = pipeline::label_image_contours(image, labels);
    const io::Surface lines = io::contour_lines(c);
    io::write_surface(out, lines);
    what << c.contours.size() << " contours on " << c.heights.size() << " slices, " << lines.vertices.size() << " points, " << c.specks
         << " specks under " << c.min_area_mm2 << " mm² dropped";
  } else {
    const io::Surface surface = pipeline::label_image_surface(image, labels);
    io::write_surface(out, surface);
    what << surface.vertices.size() << " vertices, " << surface.triangles.size() << " triangles, face " << io::face_name(labels.face);
  }
  if (!quiet)
    std::cerr << "convert: wrote " << out << " (" << what.str() << ", RAS frame, "
              << std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() << " s)\n";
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

// A number as the command line gave it.
std::string text(double x) {
  std::ostringstream out;
  out << x;
  return out.str();
}

// --threads N: 0 (every core) or more.
void check_threads(int threads) {
  if (threads < 0) throw io::InputError("--threads: expected 0 (every core) or a positive count, got " + std::to_string(threads));
}

// A surface to measure distances to: read, with triangles of positive area.
int run_distance(const std::string& surface_path, const std::string& points_path, const std::string& out, int threads) {
  check_threads(threads);
  if (!out.empty() && fs::is_directory(out)) throw io::InputError("--out " + out + ": is a folder; expected a CSV file name");
  const auto start = std::chrono::steady_clock::now();
  const io::Surface surface = pipeline::read_measurable_surface(surface_path);
  const std::vector<Eigen::Vector3d> points = pipeline::read_points(points_path);
  const registration::SurfaceDistance to(surface);
  const std::vector<registration::Closest> closest = to.closest_all(points, threads);
  if (!out.empty()) {
    pipeline::write_file_atomically(out, pipeline::distance_csv(points, closest));
    std::cerr << "distance: wrote " << out << " (" << points.size() << " points)\n";
    return 0;
  }
  std::vector<double> d(closest.size());
  for (std::size_t i = 0; i < closest.size(); ++i) d[i] = closest[i].distance;
  nlohmann::json j = pipeline::stats_json(pipeline::summarize(d), false);
  j["signed_available"] = to.signed_available();
  j["units"] = "mm";
  j["surface"] = surface_path;
  j["points"] = points_path;
  j["wall_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::cout << io::json_text(j, "the standard output");
  return 0;
}

int run_compare(const std::string& predicted_path, const std::string& reference_path, const std::string& out_dir,
                const pipeline::CompareOptions& options, const pipeline::LabelInput& labels, bool quiet) {
  if (!(options.density_per_mm2 > 0) || !std::isfinite(options.density_per_mm2))
    throw io::InputError("--sample-density: expected a number of samples per mm² > 0, got " + text(options.density_per_mm2));
  if (!(options.cutoff_mm >= 0)) throw io::InputError("--cutoff: expected a distance ≥ 0 mm, got " + text(options.cutoff_mm));
  for (double t : options.tolerances_mm)
    if (!(t >= 0) || !std::isfinite(t)) throw io::InputError("--tolerances: expected distances ≥ 0 mm, got " + text(t));
  check_threads(options.threads);
  if (!out_dir.empty() && fs::exists(out_dir) && !fs::is_directory(out_dir))
    throw io::InputError("--out " + out_dir + ": exists and is not a folder");
  const io::Surface predicted = pipeline::read_measurable_surface(predicted_path, labels);
  const io::Surface reference = pipeline::read_measurable_surface(reference_path, labels);
  const pipeline::CompareResult r = pipeline::compare_surfaces(predicted, reference, options);
  nlohmann::json j = pipeline::compare_json(r, options);
  j["files"] = {{"predicted", predicted_path}, {"reference", reference_path}};
  std::cout << io::json_text(j, "the standard output");
  if (out_dir.empty()) return 0;
  // Three files, each written atomically; if one fails, those already written go too.
  fs::create_directories(out_dir);
  const fs::path dir(out_dir);
  std::vector<fs::path> written;
  try {
    for (const auto& [name, surface, d] : {std::tuple{"predicted.vtp", &predicted, &r.predicted_to_reference},
                                           std::tuple{"reference.vtp", &reference, &r.reference_to_predicted}}) {
      io::write_surface((dir / name).string(), pipeline::with_distances(*surface, *d));
      written.push_back(dir / name);
    }
    pipeline::write_json_atomically((dir / "compare.json").string(), j);
  } catch (...) {
    std::error_code ignored;
    for (const auto& p : written) fs::remove(p, ignored);
    throw;
  }
  if (!quiet) std::cerr << "compare: wrote " << (dir / "compare.json").string() << ", predicted.vtp, reference.vtp\n";
  return 0;
}

// phrenic register: the template aligned and elastically matched to the target (docs/registration.md).
struct RegisterArgs {
  std::string template_path, target_path, out_dir, template_axes, target_axes, diaphragm, landmarks;
  std::vector<std::string> target_repairs;
  bool similarity = false, quiet = false, no_self_intersections = false, no_rim_pairs = false, no_slices = false;
  int threads = 0;
  int match_vertices = pipeline::RegisterOptions{}.match_vertices;
  pipeline::LabelInput target_labels;
  std::string target_face;
};

// One line on the target's slice stack when it has one, else nothing.
std::string slice_summary(const pipeline::RegisterResult& r, bool from_labels) {
  const registration::SliceStack& stack = r.slices;
  if (!stack.found) return "";
  std::ostringstream line;
  if (from_labels) {
    line << "register: target: a label image's contours on " << stack.levels.size() << " slices of " << stack.spacing_mm << " mm along ("
         << stack.direction.transpose() << "); matched through " << r.nonrigid.contour_pairs << " of " << r.nonrigid.contour_points
         << " contour points (rms " << r.nonrigid.contour_rms_mm << " mm) and " << r.nonrigid.rim_crossing_pairs << " of "
         << stack.rim_crossings.size() << " rim crossings\n";
    return line.str();
  }
  line << "register: target: a stack of " << stack.spacing_mm << " mm slices along (" << stack.direction.transpose() << "), "
       << stack.levels.size() << " terraces (" << std::round(1000 * stack.terrace_share) / 10 << " % of its footprint); matched through "
       << r.nonrigid.contour_pairs << " of " << r.nonrigid.contour_points << " contour points (rms " << r.nonrigid.contour_rms_mm
       << " mm) and " << r.nonrigid.rim_crossing_pairs << " of " << stack.rim_crossings.size() << " rim crossings\n";
  return line.str();
}

int run_register(const RegisterArgs& a) {
  check_threads(a.threads);
  if (!a.out_dir.empty() && fs::exists(a.out_dir) && !fs::is_directory(a.out_dir))
    throw io::InputError("--out " + a.out_dir + ": exists and is not a folder");
  const auto start = std::chrono::steady_clock::now();
  pipeline::RegisterInputs inputs;
  inputs.templ = pipeline::load_template(a.template_path, a.template_axes, a.diaphragm);
  pipeline::LabelInput labels = a.target_labels;
  labels.face = io::parse_face(a.target_face, "--target-face");
  inputs.target = pipeline::load_target(a.target_path, a.target_axes, a.target_repairs, labels);
  if (!a.landmarks.empty()) {
    inputs.landmarks = pipeline::read_landmarks(a.landmarks);
    inputs.landmarks_path = a.landmarks;
  }
  pipeline::RegisterOptions options;
  options.similarity = a.similarity;
  options.threads = a.threads;
  options.self_intersections = !a.no_self_intersections;
  if (a.no_rim_pairs) options.nonrigid.rim_distance_mm = 0;
  options.detect_slices = !a.no_slices;
  if (a.match_vertices < 1) throw io::InputError("--match-vertices: expected a count >= 1, got " + std::to_string(a.match_vertices));
  options.match_vertices = a.match_vertices;
  const double read_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  pipeline::RegisterResult r = pipeline::register_template(inputs, options);
  r.timings.read_s = read_s;
  const nlohmann::json j = pipeline::write_registration(a.out_dir, inputs, options, r);
  if (a.out_dir.empty()) std::cout << io::json_text(j, "the standard output");
  if (!a.quiet) {
    const auto& t = inputs.templ;
    const auto& rigid = r.rigid;
    const auto& to = r.residuals.predicted_to_reference.area_weighted;
    const auto& back = r.residuals.reference_to_predicted.area_weighted;
    std::cerr << "register: template " << t.surface.vertices.size() << " particles, diaphragm "
              << (t.diaphragm_name.empty() ? "" : "'" + t.diaphragm_name + "' ") << t.diaphragm.size() << " particles; target "
              << inputs.target.surface.vertices.size() << " vertices, " << inputs.target.surface.triangles.size() << " triangles\n"
              << "register: " << (a.similarity ? "similarity" : "rigid") << " (" << rigid.initialisation << "): "
              << rigid.iterations << " iterations, rms " << rigid.rms_mm << " mm, scale " << rigid.transform.scale << "\n"
              << slice_summary(r, inputs.target.contours.has_value())
              << "register: non-rigid: " << r.nonrigid.global_steps << " " << r.nonrigid.global_model << " steps (" << r.nonrigid.rim_pairs_at_start << " of "
              << r.nonrigid.rim_vertices << " rim vertices paired), " << r.nonrigid.steps << " steps, rms "
              << (r.nonrigid.rms_history.empty() ? 0.0 : r.nonrigid.rms_history.back()) << " mm\n"
              << "register: residual (area-weighted, mm) registered->target mean " << to.mean << " rms " << to.rms << " p95 " << to.p95
              << " max " << to.max << "; target->registered mean " << back.mean << " rms " << back.rms << " p95 " << back.p95 << "\n"
              << "register: quality: " << r.flipped_triangles << " flipped triangles, self-intersections " << r.before.self_intersections
              << " -> " << r.after.self_intersections << ", min triangle quality " << r.before.min_triangle_quality << " -> "
              << r.after.min_triangle_quality << "\n";
    if (!r.nonrigid.landmark_after_mm.empty()) {
      const auto largest = [](const std::vector<double>& d) { return *std::max_element(d.begin(), d.end()); };
      std::cerr << "register: " << inputs.landmarks.size() << " landmarks, farthest from its target " << largest(r.landmarks_after_rigid_mm)
                << " mm after the rigid stage, " << largest(r.nonrigid.landmark_after_mm) << " mm registered\n";
    }
    if (j.contains("scene")) std::cerr << "register: registered scene compiles: " << (j["scene"]["compiled"].get<bool>() ? "yes" : "no") << "\n";
    for (const auto& w : r.warnings) std::cerr << "register: warning: " << w << "\n";
    if (!a.out_dir.empty()) {
      std::string files;
      for (const auto& f : j["files"]) files += (files.empty() ? "" : ", ") + f.get<std::string>();
      std::cerr << "register: wrote " << files << " in " << a.out_dir << " ("
                << std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() << " s)\n";
    }
  }
  if (!r.ok) {
    std::string why;
    for (const auto& f : r.failures) why += (why.empty() ? "" : "; ") + f;
    std::cerr << "error: " << a.template_path << ": the registered model is rejected: " << why << "\n";
    return 1;
  }
  return 0;
}

}  // namespace

// SIGINT and SIGTERM end the command at once with 130 / 143 and one error line. What it was
// writing stays in a hidden .partial-PID folder (the next run into the same place removes it,
// pipeline/files.hpp) or a FILE.tmp-PID file (the next write of FILE removes it,
// io/atomic_write.hpp); nothing half-written takes a final name.
extern "C" void on_stop_signal(int sig) {
  static const char interrupted[] = "error: interrupted (SIGINT); nothing half-written was left under a final name\n";
  static const char terminated[] = "error: terminated (SIGTERM); nothing half-written was left under a final name\n";
  const ssize_t ignored = sig == SIGINT ? write(2, interrupted, sizeof interrupted - 1) : write(2, terminated, sizeof terminated - 1);
  (void)ignored;
  _exit(128 + sig);
}

int main(int argc, char** argv) {
  std::signal(SIGINT, on_stop_signal);
  std::signal(SIGTERM, on_stop_signal);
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
  bool error_estimate = false, error_estimate_refine = false;
  simulate->add_flag("--error-estimate", error_estimate,
                     "run again at half the time step and write the estimated error of dV and the diaphragm "
                     "into summary.json (error_estimate)");
  simulate->add_flag("--error-estimate-refine", error_estimate_refine,
                     "with --error-estimate: also one refinement finer (physical scenes)");

  std::string mesh;
  bool json = false, no_self = false;
  CLI::App* check = app.add_subcommand("check", "Read and validate a surface (STL, OBJ, PLY, OFF, glTF, VTK, VTP, PML), or report a label image (NIfTI)");
  check->add_option("MESH", mesh, "the surface file, or a label image (.nii, .nii.gz)")->required();
  check->add_flag("--json", json, "print the report as JSON");
  check->add_flag("--no-self-intersections", no_self, "skip the self-intersection test (the slowest)");
  std::vector<int> check_labels;
  check->add_option("--label", check_labels, "a label image: the labels to report (default: every one); an absent one is an error")
      ->delimiter(',');

  std::string in, out;
  std::vector<std::string> repairs;
  std::vector<double> superior;
  CLI::App* convert = app.add_subcommand("convert", "Convert a surface between formats, optionally repaired; PML/LML to canonical form; a label image to its surface, face or contours");
  convert->add_option("IN", in, "input file: a surface, PML/LML, or a label image (.nii, .nii.gz, or a slice stack's .json)")->required();
  convert->add_option("OUT", out, "output file (.vtp .stl .ply .obj .vtk .pml)")->required();
  convert->add_option("--repair", repairs,
                      "weld[=TOL_MM], drop-degenerate, orient, keep-largest[=N], fill-holes[=MAX_EDGES], scale=FACTOR, thoracic-face");
  convert->add_option("--superior", superior, "superior axis for thoracic-face (default 0 0 1)")->expected(3);
  pipeline::LabelInput convert_labels;
  std::string convert_face;
  bool contours = false;
  add_label_options(convert, convert_labels, convert_face, "");
  convert->add_flag("--contours", contours, "a label image in: write its contours, slice by slice, as polylines (.vtp/.vtk lines)");
  convert->add_flag("--quiet", quiet, "no report on stderr");

  std::string surface_path, points_path, distance_out;
  int threads = 0;
  CLI::App* distance = app.add_subcommand("distance", "Distance from points (a mesh's vertices, or a CSV/XYZ file) to a surface");
  distance->add_option("SURFACE", surface_path, "the surface measured to")->required();
  distance->add_option("POINTS", points_path, "a surface file (its vertices) or a text file of points x,y,z (.csv .xyz .txt .pts)")->required();
  distance->add_option("--out", distance_out, "CSV file: index,x,y,z,distance,signed_distance,closest_x,closest_y,closest_z (default: print summary JSON)");
  distance->add_option("--threads", threads, "threads (0: every core)");

  std::string predicted_path, reference_path, compare_out;
  pipeline::CompareOptions compare_options;
  CLI::App* compare = app.add_subcommand("compare", "Distances between two surfaces, both ways, area-weighted and per vertex");
  compare->add_option("PREDICTED", predicted_path, "the predicted surface")->required();
  compare->add_option("REFERENCE", reference_path, "the reference surface")->required();
  compare->add_option("--out", compare_out, "folder for compare.json, predicted.vtp and reference.vtp (arrays Distance, Signed)");
  compare->add_option("--sample-density", compare_options.density_per_mm2, "area samples per mm² (default 2; at most about 1e6 per surface)");
  compare->add_option("--seed", compare_options.seed, "seed of the area sampling (default 1)");
  compare->add_option("--cutoff", compare_options.cutoff_mm, "mm: farther than this a point has no counterpart (default 10)");
  compare->add_option("--tolerances", compare_options.tolerances_mm, "mm, comma-separated: the distances within_mm and surface Dice are taken at (default 1,2,3)")
      ->delimiter(',');
  compare->add_option("--threads", compare_options.threads, "threads (0: every core)");
  pipeline::LabelInput compare_labels;
  std::string compare_face;
  add_label_options(compare, compare_labels, compare_face, "");
  compare->add_flag("--quiet", quiet, "no report on stderr");

  RegisterArgs reg;
  CLI::App* registration = app.add_subcommand("register", "Align and elastically match a template (scene, PML or surface) to a diaphragm surface");
  registration->add_option("--template", reg.template_path, "scene (.yaml), PML model or surface")->required();
  registration->add_option("--target", reg.target_path, "the patient's diaphragm: a surface (any format, PML too) or a label image (.nii, .nii.gz, a slice stack's .json)")->required();
  registration->add_option("--out", reg.out_dir, "folder for registration.json and the registered model (default: print the JSON)");
  registration->add_option("--template-axes", reg.template_axes, "template axes code, e.g. LSA (+x left, +y superior, +z anterior); a scene's measures by default");
  registration->add_option("--target-axes", reg.target_axes, "target axes code, e.g. LPS (+x left, +y posterior, +z superior)");
  registration->add_option("--diaphragm", reg.diaphragm, "the template's diaphragm component (default: the one named *diaphragm*)");
  registration->add_option("--target-repair", reg.target_repairs, "repairs of the target, as convert --repair (thoracic-face uses --target-axes)");
  registration->add_flag("--similarity", reg.similarity, "estimate a uniform scale too");
  registration->add_flag("--no-self-intersections", reg.no_self_intersections, "skip the self-intersection check");
  registration->add_flag("--no-rim-pairs", reg.no_rim_pairs,
                         "do not pair the template's rim with the target's, and so no global affine or rigid stage (for a target whose boundary is a cut, not the diaphragm's edge)");
  registration->add_flag("--no-slices", reg.no_slices,
                         "match the target's surface even when it is a stack of thick slices (terraces and risers), not its contours");
  registration->add_option("--landmarks", reg.landmarks,
                           "CSV of landmark pairs: template x,y,z then target x,y,z a line (points of both diaphragms, each in its own frame; 3+ give the rigid stage its start)");
  registration->add_option("--match-vertices", reg.match_vertices, "a diaphragm with fewer vertices is matched subdivided (default 500)");
  registration->add_option("--threads", reg.threads, "threads (0: every core)");
  add_label_options(registration, reg.target_labels, reg.target_face, "target-");
  registration->add_flag("--quiet", reg.quiet, "no summary on stderr");

  pipeline::FitArgs fit;
  CLI::App* fitting = app.add_subcommand("fit", "Fit a scene's parameters to measurements by bounded least squares (analysis by synthesis)");
  fitting->add_option("SCENE", fit.scene, "scene file (.yaml)")->required();
  fitting->add_option("--out", fit.out_dir, "folder for fit.json, fitted.yaml and the fitted run's summary.json")->required();
  fitting->add_option("--delta-v", fit.delta_v, "target: end-inspiration dV (ml)")->each([&](const std::string&) { fit.has_delta_v = true; });
  fitting->add_option("--measures", fit.measures, "targets: the paper's measures in mm, e.g. dL=9.13,dH=2,dR=0");
  fitting->add_option("--reference", fit.reference, "target: an end-inspiration diaphragm surface, in the scene's frame");
  fitting->add_option("--reference-axes", fit.reference_axes, "the reference's axes code (must agree with the scene's measures axes)");
  fitting->add_option("--trace", fit.trace, "target: a measured volume curve (CSV; see --volume-column)");
  fitting->add_option("--volume-column", fit.volume_column, "the trace's column of dV (ml)");
  fitting->add_option("--time-column", fit.time_column, "the trace's time column (default: the first with 'time' in its name)");
  fitting->add_option("--free", fit.free,
                      "free parameters, NAME or NAME=LOWER:UPPER, comma-separated (default: the muscle's strength and the "
                      "diaphragm's and abdomen's stiffness; docs/fit.md lists the names)");
  fitting->add_option("--sigma", fit.sigma, "measurement uncertainties, e.g. dV=5,measures=0.5,surface=0.5,curve=5 (ml, mm)");
  fitting->add_option("--threads", fit.threads, "simulations at once (0: every core)");
  fitting->add_option("--max-iterations", fit.max_iterations, "solver iterations at most (default 30)");
  fitting->add_option("--fd-step", fit.fd_step, "finite-difference step of the scaled parameters (default 1e-3: 0.1 % of a positive one)");
  fitting->add_flag("--quiet", fit.quiet, "no progress on stderr");

  pipeline::PredictArgs pred;
  CLI::App* predicting = app.add_subcommand("predict", "Predict the diaphragm over a breathing trace (phases, apex motion, envelope)");
  predicting->add_option("SCENE", pred.scene, "scene file (.yaml)")->required();
  predicting->add_option("--trace", pred.trace, "breathing trace (ExtMarker CSV, PhysioNet-style CSV, or t,value)")->required();
  predicting->add_option("--out", pred.out_dir, "folder for predict.json, apex.csv, envelope.vtp, phases/")->required();
  predicting->add_option("--column", pred.column, "the trace's signal column (default: chosen, see docs/trace.md)");
  predicting->add_option("--time-column", pred.time_column, "the trace's time column");
  predicting->add_flag("--invert", pred.invert, "the signal falls on inspiration (default: detected)");
  predicting->add_flag("--no-invert", pred.no_invert, "the signal rises on inspiration (default: detected)");
  predicting->add_option("--tidal-volume", pred.tidal_volume, "calibrate the activation to this mean tidal volume (ml)")
      ->each([&](const std::string&) { pred.has_tidal_volume = true; });
  predicting->add_option("--fit", pred.fit, "a fit.json of this scene: its parameters, and their uncertainty as a per-vertex Sigma");
  predicting->add_option("--time-step", pred.time_step, "s (default: 0.01, or the scene's step when coarser)");
  predicting->add_option("--max-duration", pred.max_duration, "simulate at most this many seconds of the trace");
  predicting->add_option("--threads", pred.threads, "simulations at once (0: every core)");
  predicting->add_flag("--quiet", pred.quiet, "no progress on stderr");

  std::string case_path;
  pipeline::RunOptions run_options;
  CLI::App* running = app.add_subcommand("run", "The whole pipeline for one case: check, register, fit, simulate, predict, compare, report.html");
  running->add_option("CASE", case_path, "case file (.yaml, docs/case.md)")->required();
  running->add_option("--out", run_options.out_dir, "folder for report.json, report.html and the stages' folders")->required();
  running->add_option("--threads", run_options.threads, "threads (default: the case's; 0: every core)");
  running->add_flag("--quiet", run_options.quiet, "no progress on stderr");

  const std::string exit_codes =
      "Exit status: 0 success; 1 a failure while running, or a result rejected by its checks; 2 bad usage or bad input "
      "(one error: line naming the file); 130 / 143 interrupted by SIGINT / SIGTERM.";
  app.footer(exit_codes);
  for (CLI::App* sub : app.get_subcommands({})) sub->footer(exit_codes);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  try {
    if (*simulate) {
      if (error_estimate_refine && !error_estimate) throw io::InputError("--error-estimate-refine: only with --error-estimate");
      const auto estimate = !error_estimate           ? pipeline::ErrorEstimate::None
                            : error_estimate_refine ? pipeline::ErrorEstimate::TimeStepAndRefine
                                                    : pipeline::ErrorEstimate::TimeStep;
      return run_simulate(scene, loads, out_dir, no_frames, quiet, estimate);
    }
    if (*check) {
      if (io::is_label_image_path(mesh)) return run_check_labels(mesh, json, check_labels);
      if (!check_labels.empty()) throw io::InputError("--label: only for a label image (.nii, .nii.gz, a slice stack's .json)");
      return run_check(mesh, json, no_self);
    }
    if (*convert) {
      convert_labels.face = io::parse_face(convert_face, "--face");
      if (io::is_label_image_path(in)) {
        if (!repairs.empty()) throw io::InputError("--repair: a label image's surface is made closed and oriented; repair it in a second convert");
        return run_convert_labels(in, out, convert_labels, contours, quiet);
      }
      pipeline::refuse_label_options(convert_labels, in);
      if (contours) throw io::InputError("--contours: only for a label image");
      return run_convert(in, out, repairs, superior, quiet);
    }
    if (*distance) return run_distance(surface_path, points_path, distance_out, threads);
    if (*compare) {
      compare_labels.face = io::parse_face(compare_face, "--face");
      if (!io::is_label_image_path(predicted_path) && !io::is_label_image_path(reference_path))
        pipeline::refuse_label_options(compare_labels, reference_path);
      return run_compare(predicted_path, reference_path, compare_out, compare_options, compare_labels, quiet);
    }
    if (*registration) return run_register(reg);
    if (*fitting) return pipeline::run_fit(fit);
    if (*predicting) return pipeline::run_predict(pred);
    if (*running) {
      if (run_options.threads < -1) check_threads(run_options.threads);
      return pipeline::run_case(case_path, run_options);
    }
  } catch (const io::InputError& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
