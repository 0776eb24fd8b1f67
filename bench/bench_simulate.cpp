// Benchmark of the simulator (a program, not a test): steps per second for the authors' 252-particle
// trunk with the paper's per-particle parameters (samples/trunk-paper.yaml) and its refinements,
// with ratios to the 252-particle baseline measured in the same run, and error against run time
// at several time steps and resolutions. The physical samples' convergence: bench_convergence.
//
// usage: bench_simulate [SAMPLES_DIR] [--quick]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "bench_main.hpp"
#include "pipeline/scene.hpp"
#include "sim/model.hpp"
#include "sim/monitors.hpp"
#include "sim/step.hpp"

namespace fs = std::filesystem;
using namespace phrenic;

namespace {

// The paper's model at a given refinement, written beside a copy of the trunk model.
pipeline::LoadedScene paper_scene(const fs::path& samples, int refine) {
  std::ifstream in(samples / "trunk-paper.yaml");
  std::stringstream text;
  text << in.rdbuf();
  std::string yaml = text.str();
  const std::string key = "pml: human-trunk.pml";
  yaml.replace(yaml.find(key), key.size(), key + "\n  refine: " + std::to_string(refine));
  const fs::path dir = fs::temp_directory_path() / "phrenic-bench";
  fs::create_directories(dir);
  fs::copy_file(samples / "human-trunk.pml", dir / "human-trunk.pml", fs::copy_options::overwrite_existing);
  const fs::path path = dir / ("healthy-r" + std::to_string(refine) + ".yaml");
  std::ofstream(path) << yaml;
  return pipeline::load_scene(path.string());
}

struct Run {
  double wall_s = 0;
  long steps = 0;
  bool ok = true;
  double delta_V_ml = 0;
  std::vector<sim::Vec3> end_inspiration;   // positions at the end of inspiration
};

// Simulates up to `until` seconds, timing the steps only.
Run simulate(const sim::Model& m, double until) {
  Run r;
  sim::State s = sim::initial_state(m);
  const sim::MeasureBaseline base = sim::measure_baseline(m);
  const long steps = std::lround(until / m.integrator.time_step);
  const auto t0 = std::chrono::steady_clock::now();
  long k = 0;
  for (; k < steps && r.ok; ++k) r.ok = sim::step(m, s).ok();
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  r.steps = k;   // the steps actually taken, if the run stopped early
  r.delta_V_ml = sim::sample(m, s, base).measures.delta_V_ml;
  r.end_inspiration = s.x;
  return r;
}

sim::Model compile_with(pipeline::LoadedScene scene, double dt) {
  scene.spec.integrator.time_step = dt;
  return sim::compile(scene.spec);
}

}  // namespace

int run(int argc, char** argv) {
  fs::path samples = PHRENIC_SAMPLES;
  bool quick = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::printf("usage: bench_simulate [SAMPLES_DIR] [--quick]\n"
                  "Steps per second of the paper's trunk and its refinements, and error against run time.\n"
                  "Exit status: 0; 1 when a sample cannot be read or run; 2 for a bad argument.\n");
      return 0;
    }
    if (a == "--quick") quick = true;
    else if (!a.empty() && a[0] == '-') {
      std::fprintf(stderr, "error: unknown argument %s (see --help)\n", a.c_str());
      return 2;
    } else if (!fs::is_directory(a)) {
      std::fprintf(stderr, "error: %s: not a folder (SAMPLES_DIR holds trunk-paper.yaml)\n", a.c_str());
      return 2;
    } else {
      samples = a;
    }
  }
  const int max_refine = quick ? 3 : 5;

  std::printf("# Throughput: the paper's per-particle model's inspiration (0-2 s, dt = 1 ms), one core\n");
  std::printf("%8s %10s %9s %12s %14s %16s %10s\n", "refine", "particles", "moving", "substeps", "steps/s",
              "ns/particle/sub", "vs 252");
  double baseline = 0;
  for (int refine = 0; refine <= max_refine; ++refine) {
    const auto scene = paper_scene(samples, refine);
    const sim::Model m = sim::compile(scene.spec);
    // short scenes repeat until they have run at least half a second
    const double until = m.activation.end_inspiration();
    Run r = simulate(m, until);
    while (r.wall_s < 0.5 && refine < 3) {
      const Run again = simulate(m, until);
      r.wall_s += again.wall_s;
      r.steps += again.steps;
    }
    const double sps = r.steps / r.wall_s;
    if (refine == 0) baseline = sps;
    const int moving = int(m.active.size());
    std::printf("%8d %10d %9d %12d %14.0f %16.1f %10.4f%s\n", refine, m.n, moving, m.substeps, sps,
                1e9 / (sps * m.substeps * moving), sps / baseline, r.ok ? "" : "  (diverged)");
  }

  std::printf("\n# Error against run time: end of inspiration (t = 2 s), reference dt = 1e-5 s\n");
  std::printf("%8s %10s %10s %10s %12s %14s %18s\n", "refine", "particles", "dt_s", "substeps", "run_s",
              "dV_error_ml", "max_vertex_err_mm");
  const std::vector<int> resolutions = quick ? std::vector<int>{0} : std::vector<int>{0, 1, 2};
  for (int refine : resolutions) {
    const auto scene = paper_scene(samples, refine);
    const double t_ei = scene.spec.activation.end_inspiration();
    const Run ref = simulate(compile_with(scene, 1e-5), t_ei);
    for (double dt : {8e-3, 4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4}) {
      const sim::Model m = compile_with(scene, dt);
      const Run r = simulate(m, t_ei);
      double worst = 0;
      for (int p = 0; p < m.n; ++p) worst = std::max(worst, (r.end_inspiration[p] - ref.end_inspiration[p]).norm());
      std::printf("%8d %10d %10.2e %10d %12.5f %14.3e %18.3e%s\n", refine, m.n, dt, m.substeps, r.wall_s,
                  std::abs(r.delta_V_ml - ref.delta_V_ml), worst, r.ok ? "" : "  (diverged)");
    }
    std::printf("%8d %10s %10.2e %10s %12.5f %14s %18s  (reference, dV = %.3f ml)\n", refine, "", 1e-5, "",
                ref.wall_s, "", "", ref.delta_V_ml);
  }
  return 0;
}

int main(int argc, char** argv) { return phrenic::bench::guarded_main(run, argc, argv); }
