// The convergence study (a program, not a test): the healthy and paralysis samples at refine
// 0..N (physical parameters, the integrator and time step compile chooses), their measures at the
// end of inspiration, the end-inspiration diaphragm's distance to the finest level's, the run time,
// and the observed order of convergence. Timings are also given as ratios to refine 0's.
//
// With --error-vs-time: the healthy sample's error against run time instead, at refine 0..N ×
// time steps × both integrators, against the finest level at the finest step, and the Pareto front.
//
// usage: bench_convergence [SAMPLES_DIR] [--max-refine N] [--only healthy|hemiparalysis]
//                          [--full-run N [--until S]]   (also runs refine N over the whole
//                          4.5 s cycle, or to S seconds; progress on stderr)
//                          [--error-vs-time]
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "bench_main.hpp"
#include "io/surface.hpp"
#include "pipeline/scene.hpp"
#include "pipeline/simulate.hpp"
#include "registration/distance.hpp"
#include "sim/coefficients.hpp"
#include "sim/geometry.hpp"
#include "sim/model.hpp"
#include "sim/monitors.hpp"
#include "sim/step.hpp"

namespace fs = std::filesystem;
using namespace phrenic;

namespace {

// A sample at a given refinement: its file with `refine: 1` replaced, beside a copy of the trunk.
pipeline::LoadedScene sample_at(const fs::path& samples, const std::string& name, int refine) {
  std::ifstream in(samples / ("trunk-" + name + ".yaml"));
  std::stringstream text;
  text << in.rdbuf();
  std::string yaml = text.str();
  const std::string key = "refine: 1";
  if (yaml.find(key) == std::string::npos) throw std::runtime_error("the sample has no 'refine: 1' to replace");
  yaml.replace(yaml.find(key), key.size(), "refine: " + std::to_string(refine));
  const fs::path dir = fs::temp_directory_path() / "phrenic-bench-convergence";
  fs::create_directories(dir);
  fs::copy_file(samples / "human-trunk.pml", dir / "human-trunk.pml", fs::copy_options::overwrite_existing);
  const fs::path path = dir / (name + "-r" + std::to_string(refine) + ".yaml");
  std::ofstream(path) << yaml;
  return pipeline::load_scene(path.string());
}

struct Level {
  int refine = 0, particles = 0, moving = 0;
  std::string integrator;
  int substeps = 1;
  double time_step = 0;                 // s
  double compile_s = 0, run_s = 0;
  bool ok = true;
  std::string error;
  sim::Measures measures;
  io::Surface diaphragm;                // at the end of inspiration
  std::vector<double> area;             // its vertices' barycentric areas at rest
  double newton = 0, solver = 0;        // implicit: per step
};

// How a level is integrated: the scene's own choice, or an integrator with a time step and safety.
struct Setting {
  sim::IntegratorType type = sim::IntegratorType::Auto;
  double time_step = 0;   // s; 0: the scene's
  double safety = 0;      // 0: the scene's
};

Level run_level(const fs::path& samples, const std::string& name, int refine, double until, bool progress = false,
                const Setting& setting = {}) {
  Level l;
  l.refine = refine;
  auto scene = sample_at(samples, name, refine);
  scene.spec.integrator.type = setting.type;
  if (setting.time_step > 0) scene.spec.integrator.time_step = setting.time_step;
  if (setting.safety > 0) scene.spec.integrator.safety = setting.safety;
  auto t0 = std::chrono::steady_clock::now();
  const sim::Model m = sim::compile(scene.spec);
  l.compile_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  l.particles = m.n;
  l.moving = int(m.active.size());
  l.integrator = m.integrator_type == sim::IntegratorType::ImplicitEuler ? "implicit" : "explicit";
  l.substeps = m.substeps;
  l.time_step = m.integrator.time_step;
  sim::State s = sim::initial_state(m);
  const sim::MeasureBaseline base = sim::measure_baseline(m);
  const long steps = std::lround(until / m.integrator.time_step);
  const long inspiration = std::lround(m.activation.end_inspiration() / m.integrator.time_step);
  t0 = std::chrono::steady_clock::now();
  for (long k = 0; k < steps; ++k) {
    const sim::Status status = sim::step(m, s);
    if (!status.ok()) {
      l.ok = false;
      l.error = status.message;
      break;
    }
    if (progress && (k + 1) % 100 == 0)
      std::fprintf(stderr, "  t = %.3f s, %.0f s elapsed\n", s.t,
                   std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    if (k + 1 == inspiration) {
      l.measures = sim::sample(m, s, base).measures;
      l.diaphragm = pipeline::diaphragm_surface(scene, s.x);
    }
  }
  l.run_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  l.newton = double(s.newton_iterations) / std::max(1L, steps);
  l.solver = double(s.solver_iterations) / std::max(1L, steps);
  l.area = sim::barycentric_areas(m.rest, l.diaphragm.triangles);
  return l;
}

// Area-weighted mean and max distance from a level's diaphragm vertices to the finest diaphragm.
std::pair<double, double> distance_to(const Level& coarse, const registration::SurfaceDistance& finest) {
  double sum = 0, area = 0, worst = 0;
  for (size_t v = 0; v < coarse.diaphragm.vertices.size(); ++v) {
    if (!(coarse.area[v] > 0)) continue;
    const double d = finest.closest(coarse.diaphragm.vertices[v]).distance;
    sum += coarse.area[v] * d;
    area += coarse.area[v];
    worst = std::max(worst, d);
  }
  return {area > 0 ? sum / area : 0, worst};
}

// log2 of the ratio of successive differences: the observed order for a refinement that halves h.
double order(double a, double b, double c) {
  const double d1 = std::abs(b - a), d2 = std::abs(c - b);
  return d1 > 0 && d2 > 0 ? std::log2(d1 / d2) : NAN;
}

void study(const fs::path& samples, const std::string& name, int max_refine) {
  std::vector<Level> levels;
  for (int r = 0; r <= max_refine; ++r) {
    std::fprintf(stderr, "bench_convergence: %s, refine %d\n", name.c_str(), r);
    levels.push_back(run_level(samples, name, r, 2.0));
  }
  const Level& finest = levels.back();
  const registration::SurfaceDistance query(finest.diaphragm);
  std::printf("\n# %s: end of inspiration (t = 2 s)\n", name.c_str());
  std::printf("| refine | particles | moving | integrator | substeps | dV ml | dL mm | dH mm | dH left | dH right | dR mm "
              "| to finest mean mm | max mm | compile s | run s | run vs refine 0 | newton/step | cg/step |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (const Level& l : levels) {
    const auto [mean, worst] = distance_to(l, query);
    const auto& ms = l.measures;
    std::printf("| %d | %d | %d | %s | %d | %.1f | %.2f | %.2f | %.2f | %.2f | %.2f | %.3f | %.3f | %.2f | %.2f | %.1f | %.2f | %.2f |%s\n",
                l.refine, l.particles, l.moving, l.integrator.c_str(), l.substeps, ms.delta_V_ml, ms.delta_L_mm,
                ms.delta_H_mm, ms.delta_H_left_mm, ms.delta_H_right_mm, ms.delta_R_mm, mean, worst, l.compile_s, l.run_s,
                l.run_s / levels[0].run_s, l.newton, l.solver, l.ok ? "" : ("  FAILED: " + l.error).c_str());
  }
  std::printf("\nchange from the level before, and the observed order log2(|q(N-1) - q(N-2)| / |q(N) - q(N-1)|):\n");
  std::printf("| refine | dV %% | dL mm | dH mm | dR mm | order dV | order dL | order dH | order dR |\n|---|---|---|---|---|---|---|---|---|\n");
  for (size_t i = 1; i < levels.size(); ++i) {
    const auto &a = levels[i - 1].measures, &b = levels[i].measures;
    std::printf("| %d | %+.2f | %+.2f | %+.2f | %+.2f |", levels[i].refine, 100 * (b.delta_V_ml - a.delta_V_ml) / a.delta_V_ml,
                b.delta_L_mm - a.delta_L_mm, b.delta_H_mm - a.delta_H_mm, b.delta_R_mm - a.delta_R_mm);
    if (i >= 2) {
      const auto& z = levels[i - 2].measures;
      std::printf(" %.2f | %.2f | %.2f | %.2f |\n", order(z.delta_V_ml, a.delta_V_ml, b.delta_V_ml),
                  order(z.delta_L_mm, a.delta_L_mm, b.delta_L_mm), order(z.delta_H_mm, a.delta_H_mm, b.delta_H_mm),
                  order(z.delta_R_mm, a.delta_R_mm, b.delta_R_mm));
    } else {
      std::printf(" | | | |\n");
    }
  }
  std::fflush(stdout);
}

// The healthy sample's end-inspiration error against run time: explicit at safety 0.5 and 0.25
// (refine 0–2: its substeps grow 4× per level), implicit at 10, 4, 1 and 0.25 ms; the reference
// is the finest level, implicit at the finest step. Pareto: no other setting is as fast and as
// close (by the diaphragm's max distance) and better in one of them.
void error_vs_time(const fs::path& samples, int max_refine) {
  struct Run {
    std::string label;
    Level level;
  };
  std::vector<Run> runs;
  const double steps_ms[] = {10, 4, 1, 0.25};
  for (int r = 0; r <= max_refine; ++r) {
    for (double safety : {0.5, 0.25}) {
      if (r > 2) break;
      std::fprintf(stderr, "bench_convergence: error vs time, refine %d, explicit, safety %g\n", r, safety);
      char label[64];
      std::snprintf(label, sizeof label, "explicit, safety %g", safety);
      runs.push_back({label, run_level(samples, "healthy", r, 2.0, false, {sim::IntegratorType::SemiImplicitEuler, 1e-3, safety})});
    }
    for (double ms : steps_ms) {
      std::fprintf(stderr, "bench_convergence: error vs time, refine %d, implicit, dt %g ms\n", r, ms);
      char label[64];
      std::snprintf(label, sizeof label, "implicit, dt %g ms", ms);
      runs.push_back({label, run_level(samples, "healthy", r, 2.0, false, {sim::IntegratorType::ImplicitEuler, ms * 1e-3, 0})});
    }
  }
  const Level& reference = runs.back().level;
  const registration::SurfaceDistance query(reference.diaphragm);
  std::printf("\n# healthy: error against run time at the end of inspiration; reference refine %d, %s (dV %.3f ml)\n",
              reference.refine, runs.back().label.c_str(), reference.measures.delta_V_ml);
  std::printf("| refine | particles | setting | substep ms | run s | dV error ml | diaphragm mean mm | max mm | Pareto |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|\n");
  std::vector<std::array<double, 3>> points;   // run s, max, dV error
  for (const Run& r : runs) {
    const auto [mean, worst] = distance_to(r.level, query);
    points.push_back({r.level.run_s, worst, std::abs(r.level.measures.delta_V_ml - reference.measures.delta_V_ml)});
  }
  for (size_t i = 0; i + 1 < runs.size(); ++i) {
    const Run& r = runs[i];
    const auto [mean, worst] = distance_to(r.level, query);
    // dominated: another is no slower and no farther (to the 0.001 mm printed), and better in one
    auto farther = [](double a, double b) { return std::round(1e3 * a) > std::round(1e3 * b); };
    bool front = r.level.ok;
    for (size_t j = 0; j + 1 < runs.size(); ++j) {
      if (j == i || !runs[j].level.ok) continue;
      const bool no_worse = points[j][0] <= points[i][0] && !farther(points[j][1], points[i][1]);
      const bool better = points[j][0] < points[i][0] || farther(points[i][1], points[j][1]);
      front = front && !(no_worse && better);
    }
    std::printf("| %d | %d | %s | %.4f | %.2f | %.3f | %.3f | %.3f | %s |%s\n", r.level.refine, r.level.particles, r.label.c_str(),
                1e3 * r.level.time_step / r.level.substeps, r.level.run_s, points[i][2], mean, worst, front ? "yes" : "",
                r.level.ok ? "" : ("  FAILED: " + r.level.error).c_str());
  }
  std::fflush(stdout);
}

}  // namespace

int run(int argc, char** argv) {
  fs::path samples = PHRENIC_SAMPLES;
  int max_refine = 4, full_run = -1;
  double until = 4.5;
  bool error_study = false;
  std::vector<std::string> names = {"healthy", "hemiparalysis"};
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--max-refine" && i + 1 < argc) max_refine = std::atoi(argv[++i]);
    else if (a == "--full-run" && i + 1 < argc) full_run = std::atoi(argv[++i]);
    else if (a == "--only" && i + 1 < argc) names = {argv[++i]};
    else if (a == "--until" && i + 1 < argc) until = std::atof(argv[++i]);
    else if (a == "--error-vs-time") error_study = true;
    else if (a == "--help" || a == "-h") {
      std::printf("usage: bench_convergence [SAMPLES_DIR] [--max-refine N] [--only NAME] [--full-run REFINE] [--until S] [--error-vs-time]\n"
                  "The physical samples' convergence with refinement; with --error-vs-time, the error against run time.\n"
                  "Exit status: 0; 1 when a sample cannot be read or run; 2 for a bad argument.\n");
      return 0;
    } else if (!a.empty() && a[0] == '-') {
      std::fprintf(stderr, "error: unknown argument %s, or its value is missing (see --help)\n", a.c_str());
      return 2;
    } else if (!fs::is_directory(a)) {
      std::fprintf(stderr, "error: %s: not a folder (SAMPLES_DIR holds the samples)\n", a.c_str());
      return 2;
    } else {
      samples = a;
    }
  }
  if (error_study) {
    error_vs_time(samples, max_refine);
    return 0;
  }
  for (const auto& name : names) study(samples, name, max_refine);
  if (full_run >= 0) {
    std::fprintf(stderr, "bench_convergence: healthy, refine %d, to t = %g s\n", full_run, until);
    const Level l = run_level(samples, "healthy", full_run, until, true);
    std::printf("\n# healthy, refine %d, to t = %g s: %d particles (%d moving), %s, %s%s; compile %.1f s, run %.1f s; "
                "newton %.2f and cg %.2f per step; end of inspiration dV %.1f ml, dL %.2f, dH %.2f, dR %.2f mm\n",
                full_run, until, l.particles, l.moving, l.integrator.c_str(), l.ok ? "ran to completion" : "FAILED: ",
                l.ok ? "" : l.error.c_str(), l.compile_s, l.run_s, l.newton, l.solver, l.measures.delta_V_ml,
                l.measures.delta_L_mm, l.measures.delta_H_mm, l.measures.delta_R_mm);
  }
  return 0;
}

int main(int argc, char** argv) { return phrenic::bench::guarded_main(run, argc, argv); }
