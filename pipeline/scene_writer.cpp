// SceneSpec → scene YAML: the inverse of load_scene (scene.cpp), key for key (docs/scene.md).
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "pipeline/scene.hpp"

namespace phrenic::pipeline {

namespace {

// A number as its shortest text that reads back to the same double.
std::string exact(double x) {
  char buffer[32];
  for (int digits = 6; digits <= 17; ++digits) {
    std::snprintf(buffer, sizeof buffer, "%.*g", digits, x);
    if (std::strtod(buffer, nullptr) == x) break;
  }
  return buffer;
}

YAML::Node flow(YAML::Node n) {
  n.SetStyle(YAML::EmitterStyle::Flow);
  return n;
}

// [x, y, z]; an infinite entry (a box's open side) as null.
YAML::Node vector_node(const sim::Vec3& v) {
  YAML::Node n(YAML::NodeType::Sequence);
  for (int a = 0; a < 3; ++a) {
    if (std::isinf(v[a])) n.push_back(YAML::Node(YAML::NodeType::Null));
    else n.push_back(exact(v[a]));
  }
  return flow(n);
}

template <class T>
YAML::Node list(const std::vector<T>& values) {
  YAML::Node n(YAML::NodeType::Sequence);
  for (const auto& v : values) n.push_back(v);
  return flow(n);
}

YAML::Node table_node(const sim::Table& t) {
  YAML::Node n(YAML::NodeType::Sequence);
  for (const auto& p : t.points) n.push_back(flow(list(std::vector<std::string>{exact(p[0]), exact(p[1])})));
  return n;
}

YAML::Node selection_node(const sim::Selection& s) {
  YAML::Node n(YAML::NodeType::Map);
  if (!s.components.empty()) n["components"] = list(s.components);
  if (!s.ids.empty()) n["ids"] = list(s.ids);
  if (s.boundary_only) n["boundary_only"] = true;
  if (s.min != sim::Vec3::Constant(-sim::kInf)) n["min"] = vector_node(s.min);
  if (s.max != sim::Vec3::Constant(sim::kInf)) n["max"] = vector_node(s.max);
  return flow(n);
}

YAML::Node material_node(const sim::MaterialSpec& m, double per_particle_scale) {
  YAML::Node n(YAML::NodeType::Map);
  n["kind"] = m.kind == sim::Kind::Rigid ? "rigid" : m.kind == sim::Kind::Muscular ? "muscular" : "elastic";
  if (m.bending_rigidity) n["bending_rigidity"] = exact(*m.bending_rigidity);
  else if (m.kind != sim::Kind::Rigid) n["k_elasticity"] = exact(m.k_elasticity / per_particle_scale);
  if (m.surface_density) n["surface_density"] = exact(*m.surface_density);
  if (m.membrane_modulus) n["membrane_modulus"] = exact(*m.membrane_modulus);
  if (m.poisson_ratio != sim::MaterialSpec{}.poisson_ratio) n["poisson_ratio"] = exact(m.poisson_ratio);
  // a refined per-particle material's k and mass are the file's times the refinement's factor
  const bool scaled = !m.bending_rigidity && m.kind != sim::Kind::Rigid;
  if (m.particle_mass) n["mass"] = exact(*m.particle_mass / (scaled ? per_particle_scale : 1));
  return flow(n);
}

YAML::Node fibres_node(const sim::FibreSpec& f) {
  YAML::Node n(YAML::NodeType::Map);
  if (f.active_tension) n["active_tension"] = exact(*f.active_tension);
  else n["k_muscle"] = exact(f.k_muscle);
  if (!f.pairs.empty()) {
    YAML::Node pairs(YAML::NodeType::Sequence);
    for (const auto& p : f.pairs) pairs.push_back(list(std::vector<int>{p[0], p[1]}));
    n["pairs"] = flow(pairs);
  }
  if (f.insertion) n["insertion"] = selection_node(*f.insertion);
  if (f.generate) {
    YAML::Node g(YAML::NodeType::Map);
    g["component"] = f.generate->component;
    g["axis"] = vector_node(f.generate->axis);
    g["max_angle_deg"] = exact(f.generate->max_angle_deg);
    g["insertion"] = selection_node(f.generate->insertion);
    if (f.generate->exclude) g["exclude"] = selection_node(*f.generate->exclude);
    n["generate"] = g;
  }
  if (!f.activation_scale.empty()) {
    YAML::Node scales(YAML::NodeType::Sequence);
    for (const auto& s : f.activation_scale) {
      YAML::Node e(YAML::NodeType::Map);
      e["where"] = selection_node(s.where);
      e["factor"] = exact(s.factor);
      scales.push_back(flow(e));
    }
    n["activation_scale"] = scales;
  }
  return n;
}

YAML::Node volume_node(const sim::VolumeSpec& v) {
  YAML::Node n(YAML::NodeType::Map);
  n["components"] = list(v.components);
  if (v.cap_apex) n["cap_apex"] = *v.cap_apex;
  if (v.cap_plane) n["cap_plane"] = *v.cap_plane;
  if (v.constrained) n["constrained"] = true;
  if (v.rest_scale) n["rest_scale"] = flow(table_node(*v.rest_scale));
  if (v.pressure != 0) n["pressure"] = exact(v.pressure);
  if (v.elastance != 0) n["elastance"] = exact(v.elastance);
  return n;
}

YAML::Node boundary_node(const sim::BoundarySpec& b) {
  using Type = sim::BoundarySpec::Type;
  YAML::Node n(YAML::NodeType::Map);
  n["where"] = selection_node(b.where);
  if (b.type == Type::Force) n["type"] = "force";
  if (b.type == Type::Acceleration) n["type"] = "acceleration";
  const bool fixed = b.type == Type::Displacement && b.direction == sim::Vec3::Zero() && !b.toward && b.value.points.size() == 1 &&
                     b.value.points[0][0] == 0 && b.value.points[0][1] == 0;
  if (fixed) {
    n["fixed"] = true;
    if (b.clamped) n["clamped"] = true;
  } else {
    if (b.direction != sim::Vec3::Zero() || !b.toward) n["direction"] = vector_node(b.direction);
    if (b.toward) n["toward"] = *b.toward;
    n["value"] = flow(table_node(b.value));
  }
  if (!(b.imposed[0] && b.imposed[1] && b.imposed[2])) {
    std::vector<std::string> axes;
    for (int a = 0; a < 3; ++a)
      if (b.imposed[a]) axes.push_back(std::string(1, char('x' + a)));
    n["axes"] = list(axes);
  }
  return n;
}

// A boundary the scene's LML loads gave (boundaries_from_lml names them lml:N).
bool is_from_loads(const sim::BoundarySpec& b) { return b.name.rfind("lml:", 0) == 0; }

const char* integrator_name(sim::IntegratorType t) {
  return t == sim::IntegratorType::SemiImplicitEuler ? "semi_implicit_euler" : t == sim::IntegratorType::ImplicitEuler ? "implicit_euler" : "auto";
}

}  // namespace

std::string scene_yaml(const sim::SceneSpec& s, const std::string& geometry_pml, int refine, double per_particle_scale,
                       const std::string& comment, const std::string& loads) {
  YAML::Node root(YAML::NodeType::Map);
  root["name"] = s.name;
  YAML::Node geometry(YAML::NodeType::Map);
  geometry["pml"] = geometry_pml;
  if (refine) geometry["refine"] = refine;
  root["geometry"] = flow(geometry);
  if (!loads.empty()) root["loads"] = loads;
  root["elasticity"] = flow(YAML::Node(YAML::NodeType::Map));
  root["elasticity"]["reactions"] = s.reactions == sim::Reactions::Gradient ? "gradient" : "equal";
  for (const auto& m : s.materials) root["materials"][m.component] = material_node(m, per_particle_scale);
  for (const auto& r : s.stiffness) {
    root["stiffness"][r.name]["where"] = selection_node(r.where);
    root["stiffness"][r.name]["factor"] = exact(r.factor);
  }
  if (s.fibres) root["fibres"] = fibres_node(*s.fibres);
  for (const auto& v : s.volumes) root["volumes"][v.name] = volume_node(v);
  for (const auto& b : s.boundaries)
    if (loads.empty() || !is_from_loads(b)) root["boundaries"][b.name] = boundary_node(b);
  if (s.gravity != sim::Vec3::Zero()) root["gravity"] = vector_node(s.gravity);
  YAML::Node activation(YAML::NodeType::Map);
  if (s.activation.table) {
    activation["profile"] = "table";
    activation["table"] = flow(table_node(*s.activation.table));
  } else {
    activation["profile"] = "paper";
    activation["rise_s"] = exact(s.activation.rise_s);
    activation["fast_fall_s"] = exact(s.activation.fast_fall_s);
    activation["fast_fall_to"] = exact(s.activation.fast_fall_to);
    activation["slow_fall_s"] = exact(s.activation.slow_fall_s);
    activation = flow(activation);
  }
  root["activation"] = activation;
  const auto& i = s.integrator;
  YAML::Node integrator(YAML::NodeType::Map);
  integrator["type"] = integrator_name(i.type);
  integrator["auto_substeps"] = i.auto_substeps;
  integrator["time_step"] = exact(i.time_step);
  integrator["duration"] = exact(i.duration);
  integrator["damping"] = exact(i.damping);
  integrator["safety"] = exact(i.safety);
  integrator["max_substeps"] = i.max_substeps;
  root["integrator"] = flow(integrator);
  YAML::Node measures(YAML::NodeType::Map);
  if (!s.measures.diaphragm.empty()) measures["diaphragm"] = s.measures.diaphragm;
  if (!s.measures.pulmonary_volume.empty()) measures["pulmonary_volume"] = s.measures.pulmonary_volume;
  measures["superior"] = vector_node(s.measures.superior);
  measures["left"] = vector_node(s.measures.left);
  root["measures"] = measures;
  root["output"] = flow(YAML::Node(YAML::NodeType::Map));
  root["output"]["frame_every"] = s.output.frame_every;
  root["output"]["monitor_every"] = s.output.monitor_every;

  YAML::Emitter out;
  out << root;
  std::string header;
  for (size_t at = 0; at < comment.size();) {
    const size_t end = comment.find('\n', at);
    header += "# " + comment.substr(at, end == std::string::npos ? std::string::npos : end - at) + "\n";
    at = end == std::string::npos ? comment.size() : end + 1;
  }
  return header + out.c_str() + "\n";
}

}  // namespace phrenic::pipeline
