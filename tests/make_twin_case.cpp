// Writes the twin case's surfaces (samples/case-twin.yaml, docs/case.md): the healthy sample's rest
// diaphragm and its end-inspiration diaphragm simulated with a known active tension (the sample's
// × 1.3), both moved by the same translation, remeshed with vertices of their own and given 0.3 mm
// of noise. The truth is printed. Usage: make_twin_case FOLDER (patient.vtp, reference.vtp).
#include <filesystem>
#include <iostream>

#include "io/vtk.hpp"
#include "pipeline/fit.hpp"
#include "pipeline/simulate.hpp"
#include "sim/model.hpp"
#include "twin_surfaces.hpp"

using namespace phrenic;

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: make_twin_case FOLDER\n";
    return 2;
  }
  try {
    const std::filesystem::path out(argv[1]);
    std::filesystem::create_directories(out);
    const pipeline::LoadedScene sample = pipeline::load_scene(PHRENIC_SAMPLES "/trunk-healthy.yaml");
    const double truth = 1.3 * pipeline::describe_parameter(sample.spec, "active_tension").value;
    const pipeline::LoadedScene twin = pipeline::with_parameters(sample, {"active_tension"}, Eigen::VectorXd::Constant(1, truth));
    const pipeline::SimulateResult run = pipeline::simulate(twin, sim::compile(twin.spec), {});
    if (!run.status.ok()) throw std::runtime_error("the twin does not simulate: " + run.status.message);
    const pipeline::DiaphragmMesh d = pipeline::diaphragm_mesh(twin);
    const Eigen::Vector3d shift(12, -8, 5);
    auto moved = [&](io::Surface s) {
      for (auto& v : s.vertices) v += shift;
      return s;
    };
    io::write_vtp((out / "patient.vtp").string(), test::noisy(test::remeshed(moved(d.at(twin.spec.geometry.positions)), 1), 0.3, 11));
    io::write_vtp((out / "reference.vtp").string(), test::noisy(test::remeshed(moved(d.at(run.end_inspiration_x)), 2), 0.3, 12));
    std::cout << "active_tension " << truth << " N/mm; delta_V_ml " << run.end_inspiration.measures.delta_V_ml << "; delta_L_mm "
              << run.end_inspiration.measures.delta_L_mm << "; delta_H_mm " << run.end_inspiration.measures.delta_H_mm << "; delta_R_mm "
              << run.end_inspiration.measures.delta_R_mm << "\n";
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "error: " << e.what() << "\n";
    return 1;
  }
}
