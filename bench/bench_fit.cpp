// Twin experiments over many seeds (a program, not a test): hidden parameters drawn at random make
// the healthy sample's end-inspiration diaphragm; a reference remeshed with vertices of its own,
// with Gaussian noise, is fitted from the scene's own values. Prints, per seed, the recovery error
// and the deviation the fit reports, the fitted diaphragm's distance to the truth and the time,
// then their distribution.
//
// The tests (tests/test_fit.cpp) use refine 0, seeds 11–16 and one hidden pair; this program's
// seeds start at 1000 and its hidden values are drawn, so that it reports on cases the tests did
// not see.
//
// usage: bench_fit [--refine N] [--seeds K] [--noise MM] [--threads T]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "bench_main.hpp"
#include "pipeline/compare.hpp"
#include "pipeline/fit.hpp"
#include "pipeline/simulate.hpp"
#include "sim/model.hpp"
#include "tests/twin_surfaces.hpp"

namespace fs = std::filesystem;
using namespace phrenic;

namespace {

// The healthy sample at `refine`, written to a temporary folder with its PML's path made absolute.
std::string healthy_at(int refine) {
  std::ifstream in(PHRENIC_SAMPLES "/trunk-healthy.yaml");
  std::stringstream text;
  text << in.rdbuf();
  std::string s = text.str();
  auto replace = [&](const std::string& from, const std::string& to) {
    const auto at = s.find(from);
    if (at == std::string::npos) {
      std::fprintf(stderr, "bench_fit: trunk-healthy.yaml has no '%s'\n", from.c_str());
      std::exit(1);
    }
    s.replace(at, from.size(), to);
  };
  replace("refine: 1", "refine: " + std::to_string(refine));
  replace("pml: human-trunk.pml", "pml: " PHRENIC_SAMPLES "/human-trunk.pml");
  const fs::path path = fs::temp_directory_path() / ("bench_fit_r" + std::to_string(refine) + ".yaml");
  std::ofstream(path) << s;
  return path.string();
}

io::Surface end_inspiration(const pipeline::LoadedScene& scene, const std::vector<std::string>& names, const Eigen::VectorXd& values) {
  const pipeline::LoadedScene s = pipeline::with_parameters(scene, names, values);
  pipeline::SimulateOptions o;
  o.frames = false;
  const pipeline::SimulateResult r = pipeline::simulate(s, sim::compile(s.spec), o);
  if (!r.status.ok()) {
    std::fprintf(stderr, "bench_fit: the hidden scene does not run: %s\n", r.status.message.c_str());
    std::exit(1);
  }
  return pipeline::diaphragm_mesh(s).at(r.end_inspiration_x);
}

double two_way_mean(const io::Surface& a, const io::Surface& b) {
  const pipeline::CompareResult c = pipeline::compare_surfaces(a, b);
  return 0.5 * (c.predicted_to_reference.area_weighted.mean + c.reference_to_predicted.area_weighted.mean);
}

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v.empty() ? NAN : v[std::min(v.size() - 1, size_t(q * double(v.size() - 1) + 0.5))];
}

}  // namespace

int run(int argc, char** argv) {
  int refine = 1, seeds = 5, threads = 0;
  double noise = 0.5;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "error: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--refine") refine = std::atoi(next().c_str());
    else if (a == "--seeds") seeds = std::atoi(next().c_str());
    else if (a == "--noise") noise = std::atof(next().c_str());
    else if (a == "--threads") threads = std::atoi(next().c_str());
    else if (a == "--help" || a == "-h") {
      std::printf("usage: bench_fit [--refine N] [--seeds K] [--noise MM] [--threads T]\n"
                  "Fits on noisy twins: the recovered parameters against the hidden ones, and the time.\n"
                  "Exit status: 0; 1 when a fit fails to run; 2 for a bad argument.\n");
      return 0;
    } else {
      std::fprintf(stderr, "error: unknown argument %s; usage: bench_fit [--refine N] [--seeds K] [--noise MM] [--threads T]\n", a.c_str());
      return 2;
    }
  }
  const pipeline::LoadedScene scene = pipeline::load_scene(healthy_at(refine));
  const std::vector<std::string> names{"active_tension", "bending_rigidity.diaphragme"};
  std::printf("healthy sample, refine %d (%zu particles), noise %.2f mm, free: %s, %s\n", refine,
              scene.spec.geometry.positions.size(), noise, names[0].c_str(), names[1].c_str());
  std::printf("seed | hidden tension, D | fitted error %% (std %%) | fitted vs truth mm | evaluations | s\n");
  std::vector<double> errors, z, distance, times;
  int converged = 0;
  for (int k = 0; k < seeds; ++k) {
    const std::uint32_t seed = 1000 + std::uint32_t(k);
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> factor(-0.3, 0.3);
    const Eigen::Vector2d hidden(0.2 * std::exp(factor(rng)), 1500 * std::exp(factor(rng)));
    const io::Surface truth = end_inspiration(scene, names, hidden);
    pipeline::FitTargets targets;
    targets.reference = test::noisy(test::remeshed(truth, seed), noise, seed + 7919);
    pipeline::FitOptions options;
    options.free = pipeline::parse_free(scene.spec, {names[0] + "," + names[1]});
    options.threads = threads;
    const auto t0 = std::chrono::steady_clock::now();
    const pipeline::FitResult r = pipeline::fit(scene, targets, options);
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double d = two_way_mean(end_inspiration(scene, names, r.value), truth);
    std::printf("%u | %.4f, %.0f |", seed, hidden[0], hidden[1]);
    for (int j = 0; j < 2; ++j) {
      const double e = 100 * (r.value[j] / hidden[j] - 1);
      errors.push_back(std::abs(e));
      z.push_back(std::abs(r.value[j] - hidden[j]) / r.std[j]);
      std::printf(" %+.2f (%.2f)", e, 100 * r.std[j] / r.value[j]);
    }
    std::printf(" | %.3f | %d | %.1f%s\n", d, r.evaluations, wall, r.converged ? "" : " (not converged)");
    distance.push_back(d);
    times.push_back(wall);
    converged += r.converged;
  }
  int within = 0;
  for (double v : z) within += v <= 2;
  std::printf("\n|error| %%: median %.2f, max %.2f; |error| <= 2 std: %d of %zu; fitted vs truth: median %.3f, max %.3f mm; "
              "%d of %d converged; %.1f s per fit (median)\n",
              quantile(errors, 0.5), quantile(errors, 1), within, z.size(), quantile(distance, 0.5), quantile(distance, 1), converged,
              seeds, quantile(times, 0.5));
  return 0;
}

int main(int argc, char** argv) { return phrenic::bench::guarded_main(run, argc, argv); }
