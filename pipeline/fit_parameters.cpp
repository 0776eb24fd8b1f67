#include "pipeline/fit_parameters.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>


#include "io/errors.hpp"
#include "pipeline/fit.hpp"

namespace phrenic::pipeline {

namespace {

// "kind.what" → {kind, what}; {name, ""} without a dot.
std::pair<std::string, std::string> split(const std::string& name) {
  const auto dot = name.find('.');
  if (dot == std::string::npos) return {name, ""};
  return {name.substr(0, dot), name.substr(dot + 1)};
}

const sim::MaterialSpec* material(const sim::SceneSpec& s, const std::string& component) {
  for (const auto& m : s.materials)
    if (m.component == component) return &m;
  return nullptr;
}

std::string list(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : ", ") + n;
  return out;
}

// The parameter's slot in the spec, or nullptr when the scene has no such parameter.
double* slot(sim::SceneSpec& s, const std::string& name) {
  const auto [kind, what] = split(name);
  if (name == "active_tension") return s.fibres && s.fibres->active_tension ? &*s.fibres->active_tension : nullptr;
  if (name == "k_muscle") return s.fibres && !s.fibres->active_tension ? &s.fibres->k_muscle : nullptr;
  if (name == "damping") return &s.integrator.damping;
  for (auto& m : s.materials) {
    if (m.component != what || m.kind == sim::Kind::Rigid) continue;
    if (kind == "bending_rigidity" && m.bending_rigidity) return &*m.bending_rigidity;
    if (kind == "membrane_modulus" && m.membrane_modulus) return &*m.membrane_modulus;
    if (kind == "k_elasticity" && !m.bending_rigidity) return &m.k_elasticity;
  }
  if (kind == "stiffness")
    for (auto& r : s.stiffness)
      if (r.name == what) return &r.factor;
  for (auto& v : s.volumes) {
    if (v.name != what || v.constrained) continue;
    if (kind == "pressure") return &v.pressure;
    if (kind == "elastance") return &v.elastance;
  }
  return nullptr;
}

double parse_number(const std::string& text, const std::string& what) {
  const std::optional<double> v = parse_finite(text);
  if (!v) throw io::InputError("--free " + what + ": '" + text + "' is not a finite number");
  return *v;
}

}  // namespace

std::vector<std::string> parameter_names(const sim::SceneSpec& spec) {
  std::vector<std::string> out;
  if (spec.fibres) out.push_back(spec.fibres->active_tension ? "active_tension" : "k_muscle");
  for (const auto& m : spec.materials) {
    if (m.kind == sim::Kind::Rigid) continue;
    if (m.bending_rigidity) {
      out.push_back("bending_rigidity." + m.component);
      if (m.membrane_modulus) out.push_back("membrane_modulus." + m.component);
    } else {
      out.push_back("k_elasticity." + m.component);
    }
  }
  for (const auto& r : spec.stiffness) out.push_back("stiffness." + r.name);
  for (const auto& v : spec.volumes)
    if (!v.constrained) {
      out.push_back("pressure." + v.name);
      out.push_back("elastance." + v.name);
    }
  out.push_back("damping");
  return out;
}

std::vector<std::string> default_free_parameters(const sim::SceneSpec& spec) {
  std::vector<std::string> out;
  if (spec.fibres) out.push_back(spec.fibres->active_tension ? "active_tension" : "k_muscle");
  auto stiffness_of = [&](const std::string& component) {
    const sim::MaterialSpec* m = material(spec, component);
    if (!m || m->kind == sim::Kind::Rigid) return;
    const std::string name = (m->bending_rigidity ? "bending_rigidity." : "k_elasticity.") + component;
    if (std::find(out.begin(), out.end(), name) == out.end()) out.push_back(name);
  };
  const std::string& diaphragm = spec.measures.diaphragm;
  stiffness_of(diaphragm);
  for (const auto& v : spec.volumes) {
    if (!v.constrained || std::find(v.components.begin(), v.components.end(), diaphragm) == v.components.end()) continue;
    for (const auto& c : v.components)
      if (c != diaphragm) stiffness_of(c);
  }
  return out;
}

ParameterInfo describe_parameter(const sim::SceneSpec& spec, const std::string& name) {
  sim::SceneSpec copy = spec;   // slot() takes a mutable spec; the copy keeps this function pure
  const double* value = slot(copy, name);
  if (!value)
    throw io::InputError("--free: the scene has no parameter '" + name + "' (it has: " + list(parameter_names(spec)) + ")");
  ParameterInfo p;
  p.name = name;
  p.value = *value;
  const auto [kind, what] = split(name);
  if (name == "active_tension") p = {name, "N/mm", *value};
  else if (name == "k_muscle") p = {name, "g/s^2", *value};
  else if (name == "damping") p = {name, "1/s", *value};
  else if (kind == "bending_rigidity") p = {name, "N mm", *value};
  else if (kind == "membrane_modulus") p = {name, "N/mm", *value};
  else if (kind == "k_elasticity") p = {name, "g/s^2", *value};
  else if (kind == "stiffness") p = {name, "1", *value};
  else if (kind == "pressure") p = {name, "Pa", *value};
  else if (kind == "elastance") p = {name, "Pa/mm^3", *value};
  if (kind == "pressure") {
    p.positive = false;
    p.scale = std::max(100.0, std::abs(p.value));
    p.lower = p.value - 5000;
    p.upper = p.value + 5000;
  } else {
    if (!(p.value > 0))
      throw io::InputError("--free " + name + ": is " + std::to_string(p.value) +
                           " in the scene; a fit scales a positive parameter from its value, so give it a starting value > 0");
    p.positive = true;
    p.lower = p.value / 10;
    p.upper = p.value * 10;
  }
  return p;
}

void set_parameter(sim::SceneSpec& spec, const std::string& name, double value) {
  double* s = slot(spec, name);
  if (!s) throw io::InputError("the scene has no parameter '" + name + "'");
  *s = value;
}

std::optional<double> parse_finite(const std::string& text) {
  size_t used = 0;
  double v = 0;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    return std::nullopt;
  }
  if (used == 0 || used != text.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

std::vector<FreeParameter> parse_free(const sim::SceneSpec& spec, const std::vector<std::string>& names) {
  std::vector<std::string> items;
  for (const auto& n : names) {
    std::stringstream in(n);
    for (std::string item; std::getline(in, item, ',');)
      if (!item.empty()) items.push_back(item);
  }
  if (items.empty()) items = default_free_parameters(spec);
  if (items.empty()) throw io::InputError("--free: the scene has no parameter a fit frees by default; name some");
  std::vector<FreeParameter> out;
  for (const auto& item : items) {
    const auto eq = item.find('=');
    const std::string name = item.substr(0, eq);
    for (const auto& f : out)
      if (f.info.name == name) throw io::InputError("--free: '" + name + "' is named twice");
    FreeParameter f{describe_parameter(spec, name), 0, 0};
    f.lower = f.info.lower;
    f.upper = f.info.upper;
    if (eq != std::string::npos) {
      const std::string bounds = item.substr(eq + 1);
      const auto colon = bounds.find(':');
      if (colon == std::string::npos) throw io::InputError("--free " + item + ": expected NAME=LOWER:UPPER");
      f.lower = parse_number(bounds.substr(0, colon), name);
      f.upper = parse_number(bounds.substr(colon + 1), name);
    }
    if (!(f.lower < f.upper)) throw io::InputError("--free " + item + ": the lower bound must be below the upper one");
    if (f.info.positive && !(f.lower > 0))
      throw io::InputError("--free " + item + ": " + name + " is positive; its lower bound must be > 0");
    out.push_back(f);
  }
  return out;
}

LoadedScene with_parameters(const LoadedScene& scene, const std::vector<std::string>& names, const Eigen::VectorXd& values) {
  LoadedScene s = scene;
  for (size_t j = 0; j < names.size(); ++j) set_parameter(s.spec, names[j], values[j]);
  return s;
}

}  // namespace phrenic::pipeline
