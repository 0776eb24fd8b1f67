// The scene parameters a fit may free, by name: what each one is, its unit and default bounds,
// and how it is set in a SceneSpec (to simulate; fitted.yaml is that spec, written by scene_yaml).
//
// Names (docs/fit.md): active_tension | k_muscle, bending_rigidity.C, membrane_modulus.C,
// k_elasticity.C (C a component with a material), stiffness.R (a stiffness region's factor),
// pressure.V, elastance.V (an unconstrained volume), damping.
#pragma once
#include <string>
#include <vector>

#include "sim/spec.hpp"

namespace phrenic::pipeline {

struct ParameterInfo {
  std::string name;
  std::string unit;
  double value = 0;         // the scene's own value
  double lower = 0, upper = 0;   // default bounds
  // Positive by nature (a stiffness, a tension): fitted on a log scale, bounds > 0. Otherwise
  // (a pressure) fitted on a linear scale of `scale`.
  bool positive = true;
  double scale = 1;
};

// Every parameter name the scene has, in a stable order.
std::vector<std::string> parameter_names(const sim::SceneSpec& spec);

// The muscle's strength and the stiffness of the diaphragm and of each other non-rigid component
// that encloses a constrained volume with it (the abdomen): what `phrenic fit` frees by default.
std::vector<std::string> default_free_parameters(const sim::SceneSpec& spec);

// The parameter's unit, present value and default bounds (positive ones: value / 10
// to value × 10; pressures: ±5000 Pa around the value). io::InputError naming `name` and listing
// the scene's parameters when the scene has no such parameter.
ParameterInfo describe_parameter(const sim::SceneSpec& spec, const std::string& name);

// Sets the parameter in the spec (the name must be one describe_parameter knows).
void set_parameter(sim::SceneSpec& spec, const std::string& name, double value);


}  // namespace phrenic::pipeline
