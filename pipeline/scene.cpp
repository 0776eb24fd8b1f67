#include "pipeline/scene.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>

#include "io/errors.hpp"
#include "io/lml.hpp"
#include "io/pml.hpp"
#include "pipeline/pml_geometry.hpp"
#include "pipeline/yaml_reader.hpp"
#include "sim/geometry.hpp"
#include "sim/refine.hpp"

namespace phrenic::pipeline {

namespace fs = std::filesystem;
using sim::Vec3;
using Reader = YamlReader;

namespace {

// Component names, with '*' matching any run of characters.
bool glob_match(const std::string& pattern, const std::string& name) {
  size_t p = 0, n = 0, star = std::string::npos, mark = 0;
  while (n < name.size()) {
    if (p < pattern.size() && pattern[p] == name[n]) {
      ++p;
      ++n;
    } else if (p < pattern.size() && pattern[p] == '*') {
      star = p++;
      mark = n;
    } else if (star != std::string::npos) {
      p = star + 1;
      n = ++mark;
    } else {
      return false;
    }
  }
  while (p < pattern.size() && pattern[p] == '*') ++p;
  return p == pattern.size();
}

struct Context {
  const Reader& in;
  const sim::GeometrySpec& geometry;

  std::vector<std::string> components_matching(const YAML::Node& at, const std::string& key,
                                               const std::string& pattern) const {
    std::vector<std::string> out;
    for (const auto& c : geometry.components)
      if (glob_match(pattern, c.name)) out.push_back(c.name);
    if (out.empty()) {
      std::string known;
      for (const auto& c : geometry.components)
        if (c.name.find('#') == std::string::npos) known += (known.empty() ? "" : ", ") + c.name;
      in.fail(at, key, "no component matches '" + pattern + "' (components: " + known + ")");
    }
    return out;
  }

  sim::Selection selection(const YAML::Node& node, const std::string& key) const {
    in.keys(node, key, {"components", "ids", "boundary_only", "min", "max"});
    sim::Selection s;
    if (node["components"]) {
      for (const auto& pattern : in.texts(node["components"], key + ".components"))
        for (const auto& name : components_matching(node["components"], key + ".components", pattern))
          s.components.push_back(name);
    }
    if (const YAML::Node ids = node["ids"]) {
      if (ids.IsScalar()) {
        // LML style: "1-10,19"
        for (const auto& t : io::parse_applied_to(ids.Scalar())) {
          if (!t.name.empty()) in.fail(ids, key + ".ids", "'" + t.name + "' is not an index or range");
          if (t.last < t.first) in.fail(ids, key + ".ids", "the range " + std::to_string(t.first) + "-" + std::to_string(t.last) + " is reversed");
          for (int id = t.first; id <= t.last; ++id) s.ids.push_back(id);
        }
      } else {
        if (!ids.IsSequence()) in.fail(ids, key + ".ids", "expected a list of particle ids or a range string");
        for (size_t i = 0; i < ids.size(); ++i) s.ids.push_back(in.id(ids[i], key + ".ids"));
      }
      if (s.ids.empty()) in.fail(ids, key + ".ids", "selects no particle");
      std::set<int> known(geometry.ids.begin(), geometry.ids.end());
      for (int id : s.ids)
        if (!known.count(id)) in.fail(ids, key + ".ids", "no particle has id " + std::to_string(id));
    }
    s.boundary_only = in.boolean(node, key, "boundary_only", false);
    if (node["min"]) s.min = in.vector3(node["min"], key + ".min", -sim::kInf);
    if (node["max"]) s.max = in.vector3(node["max"], key + ".max", sim::kInf);
    return s;
  }
};

constexpr double kBigStiffness = 1e12;

sim::Kind parse_kind(const Reader& in, const YAML::Node& node, const std::string& key) {
  const std::string k = in.text(node, key);
  if (k == "rigid") return sim::Kind::Rigid;
  if (k == "elastic") return sim::Kind::Elastic;
  if (k == "muscular") return sim::Kind::Muscular;
  in.fail(node, key, "'" + k + "' is not a kind (expected rigid, elastic or muscular)");
}

void parse_materials(const Context& cx, const YAML::Node& node, sim::SceneSpec& s) {
  const Reader& in = cx.in;
  if (!node.IsMap()) in.fail(node, "materials", "expected a map: component name (or pattern with *) → material");
  in.unique_names(node, "materials");
  for (auto it = node.begin(); it != node.end(); ++it) {
    const std::string pattern = it->first.as<std::string>();
    const std::string key = "materials." + pattern;
    const YAML::Node m = it->second;
    in.keys(m, key, {"kind", "k_elasticity", "mass", "bending_rigidity", "surface_density", "membrane_modulus", "poisson_ratio"});
    if (!m["kind"]) in.fail(m, key + ".kind", "missing (expected rigid, elastic or muscular)");
    sim::MaterialSpec base;
    base.kind = parse_kind(in, m["kind"], key + ".kind");
    const std::vector<std::string> names = cx.components_matching(it->first, key, pattern);
    // the paper's per-particle stiffness, or the physical one (docs/model.md)
    if (m["k_elasticity"] && m["bending_rigidity"])
      in.fail(m, key, "give bending_rigidity (N mm, physical) or k_elasticity (g/s^2 per particle), not both");
    if (base.kind != sim::Kind::Rigid && !m["k_elasticity"] && !m["bending_rigidity"])
      in.fail(m, key, "missing its stiffness: bending_rigidity (N mm, with surface_density: physical, the same at every "
                      "resolution) or k_elasticity (g/s^2 per particle, the paper's)");
    base.k_elasticity = in.number(m, key, "k_elasticity", 0, 0, kBigStiffness);
    if (m["bending_rigidity"]) base.bending_rigidity = in.number(m["bending_rigidity"], key + ".bending_rigidity", 0, 1e9);
    if (m["surface_density"]) base.surface_density = in.number(m["surface_density"], key + ".surface_density", 1e-12, 1e3);
    if (m["membrane_modulus"]) base.membrane_modulus = in.number(m["membrane_modulus"], key + ".membrane_modulus", 0, 1e9);
    base.poisson_ratio = in.number(m, key, "poisson_ratio", base.poisson_ratio, 0, 0.5);
    if (m["mass"]) base.particle_mass = in.number(m["mass"], key + ".mass", 1e-9, 1e9);
    for (const auto& name : names) {
      for (const auto& existing : s.materials)
        if (existing.component == name) in.fail(it->first, key, "component '" + name + "' already has a material");
      sim::MaterialSpec mat = base;
      mat.component = name;
      s.materials.push_back(mat);
    }
  }
}

void parse_stiffness(const Context& cx, const YAML::Node& node, sim::SceneSpec& s) {
  if (!node.IsMap()) cx.in.fail(node, "stiffness", "expected a map: region name → {where, factor}");
  cx.in.unique_names(node, "stiffness");
  for (auto it = node.begin(); it != node.end(); ++it) {
    const std::string key = "stiffness." + it->first.as<std::string>();
    cx.in.keys(it->second, key, {"where", "factor"});
    if (!it->second["where"]) cx.in.fail(it->second, key + ".where", "missing (expected a selection)");
    sim::StiffnessRegion r;
    r.name = it->first.as<std::string>();
    r.where = cx.selection(it->second["where"], key + ".where");
    r.factor = cx.in.number(it->second, key, "factor", 1, 0, 1e6);
    s.stiffness.push_back(r);
  }
}

void parse_fibres(const Context& cx, const YAML::Node& node, sim::SceneSpec& s) {
  const Reader& in = cx.in;
  in.keys(node, "fibres", {"k_muscle", "active_tension", "pairs", "insertion", "generate", "activation_scale"});
  sim::FibreSpec f;
  if (node["k_muscle"] && node["active_tension"])
    in.fail(node, "fibres", "give active_tension (N/mm, physical) or k_muscle (g/s^2 per fibre), not both");
  if (!node["k_muscle"] && !node["active_tension"])
    in.fail(node, "fibres", "missing the muscle's strength: active_tension (N/mm, physical) or k_muscle (g/s^2 per fibre, the paper's)");
  f.k_muscle = in.number(node, "fibres", "k_muscle", 0, 0, kBigStiffness);
  if (node["active_tension"]) f.active_tension = in.number(node["active_tension"], "fibres.active_tension", 0, 1e6);
  if (const YAML::Node pairs = node["pairs"]) {
    if (!pairs.IsSequence()) in.fail(pairs, "fibres.pairs", "expected a list of [moving id, target id]");
    for (size_t i = 0; i < pairs.size(); ++i) {
      const std::string key = "fibres.pairs[" + std::to_string(i) + "]";
      if (!pairs[i].IsSequence() || pairs[i].size() != 2) in.fail(pairs[i], key, "expected [moving id, target id]");
      f.pairs.push_back({in.id(pairs[i][0], key), in.id(pairs[i][1], key)});
    }
  }
  if (node["insertion"]) {
    if (!node["pairs"]) in.fail(node["insertion"], "fibres.insertion", "belongs to explicit pairs (a generator has its own)");
    f.insertion = cx.selection(node["insertion"], "fibres.insertion");
  }
  if (const YAML::Node g = node["generate"]) {
    in.keys(g, "fibres.generate", {"component", "axis", "max_angle_deg", "insertion", "exclude"});
    sim::FibreSpec::Generator gen;
    if (!g["component"]) in.fail(g, "fibres.generate.component", "missing");
    gen.component = in.text(g["component"], "fibres.generate.component");
    cx.components_matching(g["component"], "fibres.generate.component", gen.component);
    if (g["axis"]) gen.axis = in.vector3(g["axis"], "fibres.generate.axis");
    if (!(gen.axis.norm() > 0)) in.fail(g["axis"], "fibres.generate.axis", "must not be zero");
    gen.max_angle_deg = in.number(g, "fibres.generate", "max_angle_deg", 30, 0, 90);
    if (!g["insertion"]) in.fail(g, "fibres.generate.insertion", "missing (expected a selection)");
    gen.insertion = cx.selection(g["insertion"], "fibres.generate.insertion");
    if (g["exclude"]) gen.exclude = cx.selection(g["exclude"], "fibres.generate.exclude");
    f.generate = gen;
  }
  if (const YAML::Node scales = node["activation_scale"]) {
    if (!scales.IsSequence()) in.fail(scales, "fibres.activation_scale", "expected a list of {where, factor}");
    for (size_t i = 0; i < scales.size(); ++i) {
      const std::string key = "fibres.activation_scale[" + std::to_string(i) + "]";
      in.keys(scales[i], key, {"where", "factor"});
      if (!scales[i]["where"]) in.fail(scales[i], key + ".where", "missing (expected a selection)");
      f.activation_scale.push_back({cx.selection(scales[i]["where"], key + ".where"), in.number(scales[i], key, "factor", 1, 0, 1)});
    }
  }
  if (f.pairs.empty() && !f.generate) in.fail(node, "fibres", "give pairs or generate");
  s.fibres = f;
}

void parse_volumes(const Context& cx, const YAML::Node& node, sim::SceneSpec& s) {
  const Reader& in = cx.in;
  if (!node.IsMap()) in.fail(node, "volumes", "expected a map: volume name → {components, cap_apex, constrained}");
  in.unique_names(node, "volumes");
  for (auto it = node.begin(); it != node.end(); ++it) {
    const std::string key = "volumes." + it->first.as<std::string>();
    const YAML::Node v = it->second;
    in.keys(v, key, {"components", "cap_apex", "cap_plane", "constrained", "rest_scale", "pressure", "elastance"});
    sim::VolumeSpec vs;
    vs.name = it->first.as<std::string>();
    if (!v["components"]) in.fail(v, key + ".components", "missing (expected component names)");
    for (const auto& pattern : in.texts(v["components"], key + ".components"))
      for (const auto& name : cx.components_matching(v["components"], key + ".components", pattern))
        vs.components.push_back(name);
    if (v["cap_apex"]) vs.cap_apex = in.id(v["cap_apex"], key + ".cap_apex");
    if (v["cap_plane"]) vs.cap_plane = in.id(v["cap_plane"], key + ".cap_plane");
    vs.constrained = in.boolean(v, key, "constrained", false);
    vs.elastance = in.number(v, key, "elastance", 0, 0, 1e6);
    vs.pressure = in.number(v, key, "pressure", 0, -1e7, 1e7);
    if (v["rest_scale"]) vs.rest_scale = in.table(v["rest_scale"], key + ".rest_scale", 1e-3, 1e3);
    s.volumes.push_back(vs);
  }
}

void parse_boundaries(const Context& cx, const YAML::Node& node, sim::SceneSpec& s) {
  const Reader& in = cx.in;
  if (!node.IsMap()) in.fail(node, "boundaries", "expected a map: name → boundary condition");
  in.unique_names(node, "boundaries");
  for (auto it = node.begin(); it != node.end(); ++it) {
    const std::string key = "boundaries." + it->first.as<std::string>();
    const YAML::Node b = it->second;
    in.keys(b, key, {"where", "type", "fixed", "clamped", "axes", "direction", "toward", "value"});
    sim::BoundarySpec bs;
    bs.name = it->first.as<std::string>();
    if (!b["where"]) in.fail(b, key + ".where", "missing (expected a selection)");
    bs.where = cx.selection(b["where"], key + ".where");
    const bool fixed = in.boolean(b, key, "fixed", false);
    bs.clamped = in.boolean(b, key, "clamped", false);
    if (bs.clamped && (!fixed || b["axes"])) in.fail(b["clamped"], key + ".clamped", "needs fixed: true on every axis");
    const std::string type = b["type"] ? in.text(b["type"], key + ".type") : "displacement";
    if (type == "displacement") bs.type = sim::BoundarySpec::Type::Displacement;
    else if (type == "force") bs.type = sim::BoundarySpec::Type::Force;
    else if (type == "acceleration") bs.type = sim::BoundarySpec::Type::Acceleration;
    else in.fail(b["type"], key + ".type", "'" + type + "' is not displacement, force or acceleration");
    if (fixed) {
      if (bs.type != sim::BoundarySpec::Type::Displacement || b["direction"] || b["value"] || b["toward"])
        in.fail(b, key + ".fixed", "a fixed boundary takes only where and axes");
      bs.value.points = {{0.0, 0.0}};
    } else {
      if (!b["direction"] && !b["toward"]) in.fail(b, key + ".direction", "missing (or say fixed: true)");
      if (b["direction"]) bs.direction = in.vector3(b["direction"], key + ".direction");
      if (b["toward"]) {
        if (bs.type != sim::BoundarySpec::Type::Force) in.fail(b["toward"], key + ".toward", "only a force can point toward a particle");
        bs.toward = in.id(b["toward"], key + ".toward");
      }
      if (!b["value"]) in.fail(b, key + ".value", "missing (a number or a [t, value] table)");
      bs.value = in.table(b["value"], key + ".value", -1e15, 1e15);
    }
    if (const YAML::Node axes = b["axes"]) {
      if (bs.type != sim::BoundarySpec::Type::Displacement) in.fail(axes, key + ".axes", "only displacements have axes");
      bs.imposed = {false, false, false};
      for (const auto& a : in.texts(axes, key + ".axes")) {
        if (a != "x" && a != "y" && a != "z") in.fail(axes, key + ".axes", "'" + a + "' is not x, y or z");
        bs.imposed[a[0] - 'x'] = true;
      }
    }
    s.boundaries.push_back(bs);
  }
}

void parse_activation(const Reader& in, const YAML::Node& node, sim::SceneSpec& s) {
  in.keys(node, "activation", {"profile", "rise_s", "fast_fall_s", "fast_fall_to", "slow_fall_s", "table"});
  auto& a = s.activation;
  const std::string profile = node["profile"] ? in.text(node["profile"], "activation.profile") : (node["table"] ? "table" : "paper");
  if (profile == "paper") {
    if (node["table"]) in.fail(node["table"], "activation.table", "the paper profile takes no table (say profile: table)");
    a.rise_s = in.number(node, "activation", "rise_s", a.rise_s, 0, 1e4);
    a.fast_fall_s = in.number(node, "activation", "fast_fall_s", a.fast_fall_s, 0, 1e4);
    a.fast_fall_to = in.number(node, "activation", "fast_fall_to", a.fast_fall_to, 0, 1);
    a.slow_fall_s = in.number(node, "activation", "slow_fall_s", a.slow_fall_s, 0, 1e4);
  } else if (profile == "table") {
    for (const char* k : {"rise_s", "fast_fall_s", "fast_fall_to", "slow_fall_s"})
      if (node[k]) in.fail(node[k], std::string("activation.") + k, "belongs to the paper profile, not a table");
    if (!node["table"]) in.fail(node, "activation.table", "missing (a list of [t, A] pairs, A in [0, 1])");
    a.table = in.table(node["table"], "activation.table", 0, 1);
  } else {
    in.fail(node["profile"], "activation.profile", "'" + profile + "' is not paper or table");
  }
}

void parse_integrator(const Reader& in, const YAML::Node& node, sim::SceneSpec& s) {
  in.keys(node, "integrator", {"type", "auto_substeps", "time_step", "duration", "damping", "safety", "max_substeps"});
  auto& i = s.integrator;
  if (node["type"]) {
    const std::string type = in.text(node["type"], "integrator.type");
    if (type == "auto") i.type = sim::IntegratorType::Auto;
    else if (type == "semi_implicit_euler") i.type = sim::IntegratorType::SemiImplicitEuler;
    else if (type == "implicit_euler") i.type = sim::IntegratorType::ImplicitEuler;
    else in.fail(node["type"], "integrator.type", "'" + type + "' is not an integrator (expected auto, semi_implicit_euler or implicit_euler)");
  }
  i.auto_substeps = in.integer(node, "integrator", "auto_substeps", i.auto_substeps, 1, 10000000);
  i.time_step = in.number(node, "integrator", "time_step", i.time_step, 1e-9, 10);
  i.duration = in.number(node, "integrator", "duration", i.duration, 0, 3600);
  i.damping = in.number(node, "integrator", "damping", i.damping, 0, 1e6);
  i.safety = in.number(node, "integrator", "safety", i.safety, 1e-3, 1);
  i.max_substeps = in.integer(node, "integrator", "max_substeps", i.max_substeps, 1, 10000000);
}

void parse_measures(const Context& cx, const YAML::Node& node, sim::SceneSpec& s) {
  const Reader& in = cx.in;
  in.keys(node, "measures", {"diaphragm", "pulmonary_volume", "superior", "left"});
  if (node["diaphragm"]) {
    s.measures.diaphragm = in.text(node["diaphragm"], "measures.diaphragm");
    cx.components_matching(node["diaphragm"], "measures.diaphragm", s.measures.diaphragm);
  }
  if (node["pulmonary_volume"]) s.measures.pulmonary_volume = in.text(node["pulmonary_volume"], "measures.pulmonary_volume");
  if (node["superior"]) s.measures.superior = in.vector3(node["superior"], "measures.superior");
  if (node["left"]) s.measures.left = in.vector3(node["left"], "measures.left");
  if (!(s.measures.superior.norm() > 0)) in.fail(node["superior"], "measures.superior", "must not be zero");
  if (!(s.measures.left.norm() > 0)) in.fail(node["left"], "measures.left", "must not be zero");
}

void parse_output(const Reader& in, const YAML::Node& node, sim::SceneSpec& s) {
  in.keys(node, "output", {"frame_every", "monitor_every"});
  s.output.frame_every = in.integer(node, "output", "frame_every", s.output.frame_every, 0, 100000000);
  s.output.monitor_every = in.integer(node, "output", "monitor_every", s.output.monitor_every, 1, 100000000);
}

std::string resolve_path(const std::string& base_file, const std::string& relative) {
  const fs::path p(relative);
  return p.is_absolute() ? relative : (fs::path(base_file).parent_path() / p).lexically_normal().string();
}

}  // namespace

// The scene file itself; load_scene() turns yaml-cpp's own errors into InputError.
static LoadedScene load_scene_file(const std::string& path, int extra_refine) {
  const YAML::Node root = load_yaml_file(path, "scene");
  const Reader in(path);
  if (!root.IsMap()) in.fail(root, "scene", "expected a map of keys at the top level");
  in.keys(root, "", {"name", "geometry", "loads", "materials", "elasticity", "stiffness", "fibres", "volumes", "boundaries",
                     "gravity", "activation", "integrator", "measures", "output"});
  LoadedScene out;
  out.path = path;
  sim::SceneSpec& s = out.spec;
  s.name = root["name"] ? in.text(root["name"], "name") : fs::path(path).stem().string();

  // Geometry first: every other key refers to its components and particles.
  const YAML::Node geo = root["geometry"];
  if (!geo) in.fail(root, "geometry", "missing (expected {pml: FILE})");
  in.keys(geo, "geometry", {"pml", "refine"});
  if (!geo["pml"]) in.fail(geo, "geometry.pml", "missing (the PML model to simulate)");
  out.geometry_path = resolve_path(path, in.text(geo["pml"], "geometry.pml"));
  const io::PmlModel pml = io::read_pml(out.geometry_path);
  s.geometry = geometry_from_pml(pml, out.geometry_path);
  out.refine = in.integer(geo, "geometry", "refine", 0, 0, 6) + extra_refine;
  const double mass_ratio = sim::refine_geometry(s.geometry, out.refine);
  if (out.refine)
    out.notes.push_back("geometry refined " + std::to_string(out.refine) + " times: " +
                        std::to_string(s.geometry.positions.size()) + " particles");

  const Context cx{in, s.geometry};
  if (root["materials"]) parse_materials(cx, root["materials"], s);
  else in.fail(root, "materials", "missing (which components are rigid, elastic, muscular)");
  if (const YAML::Node e = root["elasticity"]) {
    in.keys(e, "elasticity", {"reactions"});
    if (e["reactions"]) {
      const std::string r = in.text(e["reactions"], "elasticity.reactions");
      if (r == "equal") s.reactions = sim::Reactions::Equal;
      else if (r == "gradient") s.reactions = sim::Reactions::Gradient;
      else in.fail(e["reactions"], "elasticity.reactions", "'" + r + "' is not equal or gradient");
    }
  }
  if (root["stiffness"]) parse_stiffness(cx, root["stiffness"], s);
  if (root["fibres"]) parse_fibres(cx, root["fibres"], s);
  if (root["volumes"]) parse_volumes(cx, root["volumes"], s);
  if (root["boundaries"]) parse_boundaries(cx, root["boundaries"], s);
  if (root["loads"]) {
    const std::string lml = resolve_path(path, in.text(root["loads"], "loads"));
    for (auto& b : boundaries_from_lml(io::read_lml(lml), lml)) s.boundaries.push_back(b);
  }
  if (root["gravity"]) s.gravity = in.vector3(root["gravity"], "gravity");
  if (root["activation"]) parse_activation(in, root["activation"], s);
  if (root["integrator"]) parse_integrator(in, root["integrator"], s);
  if (root["measures"]) parse_measures(cx, root["measures"], s);
  if (root["output"]) parse_output(in, root["output"], s);
  if (!s.measures.pulmonary_volume.empty()) {
    bool found = false;
    for (const auto& v : s.volumes) found = found || v.name == s.measures.pulmonary_volume;
    if (!found) in.fail(root["measures"]["pulmonary_volume"], "measures.pulmonary_volume", "no volume named '" + s.measures.pulmonary_volume + "'");
  }

  // Per-particle materials on a refined geometry keep k/m per particle as it was (no continuum
  // limit: docs/model.md). k_muscle stays: a chain of 2^N generated fibres in series is 2^N times
  // softer and there are about 2^N times more chains side by side. Physical materials need
  // nothing: compile derives every coefficient from the refined rest shape.
  bool scaled = false;
  if (out.refine) {
    for (auto& m : s.materials) {
      if (m.bending_rigidity || m.kind == sim::Kind::Rigid) continue;
      m.k_elasticity *= mass_ratio;
      if (m.particle_mass) *m.particle_mass *= mass_ratio;
      scaled = true;
    }
  }
  if (scaled) out.per_particle_scale = mass_ratio;
  if (scaled)
    out.notes.push_back("per-particle k_elasticity scaled by the mass ratio " + std::to_string(mass_ratio) +
                        " (a refined per-particle scene is not the same model at a finer resolution)");
  return out;
}

LoadedScene load_scene(const std::string& path, int extra_refine) {
  try {
    return load_scene_file(path, extra_refine);
  } catch (const YAML::Exception& e) {
    throw io::InputError(path + ":" + std::to_string(e.mark.line + 1) + ": " + e.msg);
  }
}

LoadedScene load_pml_scene(const std::string& pml_path, const std::string& loads) {
  LoadedScene out;
  out.path = pml_path;
  out.geometry_path = pml_path;
  sim::SceneSpec& s = out.spec;
  s.name = fs::path(pml_path).stem().string();
  const io::PmlModel pml = io::read_pml(pml_path);
  s.geometry = geometry_from_pml(pml, pml_path);
  for (const auto& [name, type] : pml_component_types(pml)) {
    sim::MaterialSpec m;
    m.component = name;
    m.kind = type == "solid" ? sim::Kind::Rigid : type == "muscular" ? sim::Kind::Muscular : sim::Kind::Elastic;
    m.k_elasticity = m.kind == sim::Kind::Rigid ? 0 : 1000;
    s.materials.push_back(m);
  }
  if (s.materials.empty()) {
    // No regions with types: every structural component with triangles is elastic.
    for (const auto& c : s.geometry.components)
      if (!c.triangles.empty()) {
        sim::MaterialSpec m;
        m.component = c.name;
        m.k_elasticity = 1000;
        m.particle_mass = 1;
        s.materials.push_back(m);
      }
    out.notes.push_back("no phymulType in the model: components with triangles are elastic, 1 g per particle");
  }
  if (!loads.empty())
    for (auto& b : boundaries_from_lml(io::read_lml(loads), loads)) s.boundaries.push_back(b);
  return out;
}

}  // namespace phrenic::pipeline
