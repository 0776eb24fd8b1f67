// Scene files (YAML) → sim::SceneSpec, with every default filled in.
//
// The schema (type, default, range of every key) is in docs/scene.md. Unknown keys and
// out-of-range values are errors naming the file, the line, the key and what was expected.
// A PML model given in place of a scene gets the default scene of load_pml_scene().
#pragma once
#include "sim/spec.hpp"
#include <string>

namespace phrenic::pipeline {

struct LoadedScene {
  sim::SceneSpec spec;
  std::string path;                 // the scene file
  std::string geometry_path;        // the PML model it uses
  int refine = 0;                   // midpoint subdivisions applied to the geometry
  // The factor loading applied to per-particle k_elasticity and particle_mass on a refined
  // geometry (1 otherwise): a value in the spec is the file's times this.
  double per_particle_scale = 1;
  std::vector<std::string> notes;   // what loading changed (refinement, derived closures)
};

// Throws io::InputError with "FILE:LINE: key: message". `extra_refine` refines the geometry that
// many times more than the file asks (an error estimate's finer run).
LoadedScene load_scene(const std::string& path, int extra_refine = 0);

// The scene as YAML that load_scene() reads back to the same spec: every key written (materials
// one per component, selections as the spec holds them), `geometry_pml` as the file's
// geometry.pml, refined `refine` times; per-particle k and masses divided by `per_particle_scale`
// (LoadedScene's), as a file states them. `comment` becomes # lines on top. The boundaries an LML
// gave (named lml:N) are written as boundaries, or, with `loads`, left to that file (loads: LOADS).
std::string scene_yaml(const sim::SceneSpec& spec, const std::string& geometry_pml, int refine,
                       double per_particle_scale = 1, const std::string& comment = "", const std::string& loads = "");

// A PML model simulated as it is: each region's kind from its phymulType (solid → rigid), the
// default k_elasticity, loads from `loads` (an LML file) when given.
LoadedScene load_pml_scene(const std::string& pml_path, const std::string& loads);

}  // namespace phrenic::pipeline
