#include "pipeline/register.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <unistd.h>

#include "io/errors.hpp"
#include "io/lml.hpp"
#include "io/surface_io.hpp"
#include "io/vtk.hpp"
#include "mesh/topology.hpp"
#include "pipeline/files.hpp"
#include "pipeline/mesh_stage.hpp"
#include "pipeline/pml_geometry.hpp"
#include "pipeline/sanity.hpp"
#include "pipeline/yaml_reader.hpp"
#include "registration/distance.hpp"
#include "sim/geometry.hpp"
#include "sim/model.hpp"
#include "sim/sanity.hpp"
#include "sim/volume.hpp"

namespace phrenic::pipeline {

namespace fs = std::filesystem;
using nlohmann::json;
using Eigen::Vector3d;
using Tri = std::array<int, 3>;

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

std::string lower(std::string s) {
  for (auto& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string fmt(double x) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.4g", x);
  return buffer;
}

registration::AnatomicalAxes axes_from_code(const std::string& code, const std::string& option) {
  try {
    return registration::parse_axes(code);
  } catch (const std::invalid_argument& e) {
    throw io::InputError(option + ": " + e.what());
  }
}

// ---- geometry of triangle lists --------------------------------------------------------------

double triangle_area(const std::vector<Vector3d>& x, const Tri& t) {
  return 0.5 * (x[t[1]] - x[t[0]]).cross(x[t[2]] - x[t[0]]).norm();
}

double total_area(const std::vector<Vector3d>& x, const std::vector<Tri>& tris) {
  double a = 0;
  for (const auto& t : tris) a += triangle_area(x, t);
  return a;
}

// The largest extent of the points the triangles use.
double extent(const std::vector<Vector3d>& x, const std::vector<Tri>& tris) {
  Vector3d lo = Vector3d::Constant(1e300), hi = Vector3d::Constant(-1e300);
  for (const auto& t : tris)
    for (int p : t) {
      lo = lo.cwiseMin(x[p]);
      hi = hi.cwiseMax(x[p]);
    }
  return tris.empty() ? 0 : (hi - lo).maxCoeff();
}

// Signed volume enclosed by closed triangles (divergence theorem about their corners' centroid).
double enclosed_volume(const std::vector<Vector3d>& x, const std::vector<Tri>& tris) {
  return mesh::signed_volume(x, tris, sim::reference_point(x, tris));
}

bool closes(const std::vector<Tri>& tris) {
  if (tris.empty()) return false;
  for (const auto& [edge, count] : mesh::edge_counts(tris))
    if (count != 2) return false;
  return true;
}

// 4√3·area / Σ edge²: 1 for an equilateral triangle, 0 for a degenerate one.
double triangle_quality(const std::vector<Vector3d>& x, const Tri& t) {
  const double e2 = (x[t[1]] - x[t[0]]).squaredNorm() + (x[t[2]] - x[t[1]]).squaredNorm() +
                    (x[t[0]] - x[t[2]]).squaredNorm();
  return e2 > 0 ? 4 * std::sqrt(3.0) * triangle_area(x, t) / e2 : 0;
}

// The sub-surface made of `tris` (indices into x), renumbered; `vertices` receives the original
// index of each new vertex, increasing.
io::Surface sub_surface(const std::vector<Vector3d>& x, const std::vector<Tri>& tris, std::vector<int>* vertices) {
  std::set<int> used;
  for (const auto& t : tris) used.insert(t.begin(), t.end());
  std::map<int, int> local;
  io::Surface s;
  for (int p : used) {
    local[p] = int(s.vertices.size());
    s.vertices.push_back(x[p]);
  }
  for (const auto& t : tris) s.triangles.push_back({local[t[0]], local[t[1]], local[t[2]]});
  if (vertices) vertices->assign(used.begin(), used.end());
  return s;
}

// ---- templates -------------------------------------------------------------------------------

std::vector<Tri> sorted_key(std::vector<Tri> tris) {
  for (auto& t : tris) std::sort(t.begin(), t.end());
  std::sort(tris.begin(), tris.end());
  return tris;
}

// The triangles of a component: its own, or (a node list such as CamiTK's) every triangle of
// `all` whose three particles belong to it.
std::vector<Tri> component_triangles(const sim::GeometrySpec::Component& c, const std::vector<Tri>& all) {
  std::vector<Tri> tris = c.triangles;
  mesh::drop_degenerate_and_duplicate(tris);
  if (!tris.empty()) return tris;
  const std::set<int> members(c.particles.begin(), c.particles.end());
  for (const auto& t : all)
    if (members.count(t[0]) && members.count(t[1]) && members.count(t[2])) tris.push_back(t);
  return tris;
}

std::string component_list(const sim::GeometrySpec& g) {
  std::string names;
  for (const auto& c : g.components) names += (names.empty() ? "'" : ", '") + c.name + "'";
  return names;
}

// Which component is the diaphragm: the one named, or among those whose name contains
// "diaphragm" (any case) and that have triangles, the largest, when every other one is part of it.
const sim::GeometrySpec::Component& find_diaphragm(const sim::GeometrySpec& g, const std::vector<Tri>& all,
                                                   const std::string& requested, const std::string& origin,
                                                   const std::string& how) {
  if (!requested.empty()) {
    for (const auto& c : g.components)
      if (c.name == requested) {
        if (component_triangles(c, all).empty())
          throw io::InputError(origin + ": " + how + " '" + requested + "' has no triangles (the diaphragm must be a surface)");
        return c;
      }
    throw io::InputError(origin + ": " + how + " '" + requested + "': no such component (components: " + component_list(g) + ")");
  }
  std::vector<const sim::GeometrySpec::Component*> candidates;
  for (const auto& c : g.components)
    if (lower(c.name).find("diaphragm") != std::string::npos && !component_triangles(c, all).empty())
      candidates.push_back(&c);
  if (candidates.empty())
    throw io::InputError(origin + ": no diaphragm: no component with triangles has 'diaphragm' in its name (components: " +
                         component_list(g) + "); name it with --diaphragm");
  std::stable_sort(candidates.begin(), candidates.end(), [](const auto* a, const auto* b) {
    return a->particles.size() != b->particles.size() ? a->particles.size() > b->particles.size()
                                                      : a->name.size() < b->name.size();
  });
  const std::set<int> best(candidates[0]->particles.begin(), candidates[0]->particles.end());
  for (const auto* c : candidates)
    for (int p : c->particles)
      if (!best.count(p))
        throw io::InputError(origin + ": several components could be the diaphragm ('" + candidates[0]->name + "', '" +
                             c->name + "'); name one with --diaphragm");
  return *candidates[0];
}

void set_diaphragm(RegisterTemplate& t, const std::string& name, const std::vector<Tri>& tris) {
  t.diaphragm_name = name;
  t.diaphragm_triangles = tris;
  std::set<int> used;
  for (const auto& tri : tris) used.insert(tri.begin(), tri.end());
  t.diaphragm.assign(used.begin(), used.end());
  if (!(total_area(t.surface.vertices, tris) > 0))
    throw io::InputError(t.path + ": the diaphragm" + (name.empty() ? "" : " '" + name + "'") +
                         " has no triangle of positive area");
}

// Particles, triangles (repeats dropped), segments and closed parts of a PML geometry.
void fill_from_geometry(RegisterTemplate& t, const sim::GeometrySpec& g) {
  t.surface.vertices = g.positions;
  t.ids = g.ids;
  std::vector<Tri> all;
  std::set<std::pair<int, int>> seen_segments;
  std::set<std::vector<Tri>> seen_parts;
  std::set<Tri> seen_triangles;
  for (const auto& c : g.components) {
    for (const Tri& tri : c.triangles) {
      Tri key = tri;
      std::sort(key.begin(), key.end());
      if (key[0] == key[1] || key[1] == key[2] || !seen_triangles.insert(key).second) continue;
      all.push_back(tri);
      t.triangle_component.push_back(c.name);   // the first component that has it
    }
    for (const auto& s : c.segments)
      if (s[0] != s[1] && seen_segments.insert({std::min(s[0], s[1]), std::max(s[0], s[1])}).second)
        t.surface.lines.push_back(s);
    std::vector<Tri> own = c.triangles;
    mesh::drop_degenerate_and_duplicate(own);
    if (closes(own) && seen_parts.insert(sorted_key(own)).second) t.closed_parts.push_back({c.name, own});
  }
  size_t listed = 0;
  for (const auto& c : g.components) listed += c.triangles.size();
  const size_t dropped = listed - all.size();
  t.surface.triangles = all;
  if (dropped) t.notes.push_back("template: " + std::to_string(dropped) + " repeated or degenerate triangles counted once");
}

std::optional<registration::AnatomicalAxes> axes_from_measures(const sim::MeasureSpec& m, const std::string& origin) {
  registration::AnatomicalAxes a;
  a.superior = m.superior.normalized();
  const Vector3d left = m.left - m.left.dot(a.superior) * a.superior;
  if (!(left.norm() > 1e-9 * m.left.norm()))
    throw io::InputError(origin + ": measures.left is parallel to measures.superior");
  a.left = left.normalized();
  return a;
}

}  // namespace

RegisterTemplate load_template(const std::string& path, const std::string& axes_code, const std::string& diaphragm,
                               int extra_refine) {
  RegisterTemplate t;
  t.path = path;
  const std::string ext = lower(fs::path(path).extension().string());
  if (ext == ".yaml" || ext == ".yml" || ext == ".pml") {
    t.form = ext == ".pml" ? TemplateForm::Pml : TemplateForm::Scene;
    std::string requested = diaphragm, how = "--diaphragm";
    std::string pml_path = path;
    if (t.form == TemplateForm::Scene) {
      t.scene = load_scene(path, extra_refine);
      pml_path = t.scene->geometry_path;
      if (requested.empty() && !t.scene->spec.measures.diaphragm.empty()) {
        requested = t.scene->spec.measures.diaphragm;
        how = "measures.diaphragm";
      }
      if (axes_code.empty()) {
        t.axes = axes_from_measures(t.scene->spec.measures, path);
        t.axes_source = "measures.superior/left";
      }
      // the loads the scene names, to be rotated with it
      const YAML::Node root = load_yaml_file(path, "scene");
      if (root["loads"]) {
        const fs::path p(root["loads"].Scalar());
        t.lml_path = p.is_absolute() ? p.string() : (fs::path(path).parent_path() / p).lexically_normal().string();
      }
      // what a refined template cannot carry into its registered model
      if (t.scene->refine > 0 && root["loads"])
        throw io::InputError(path + ": loads: an LML file's targets name the file's particles, which a refined registered "
                             "model renumbers; give the loads as boundaries (their ids carry over) or register the unrefined scene");
      const auto& mats = t.scene->spec.materials;
      const bool physical = std::any_of(mats.begin(), mats.end(), [](const sim::MaterialSpec& m) { return m.bending_rigidity.has_value(); });
      if (t.scene->refine > 0 && !physical && t.scene->spec.fibres && !t.scene->spec.fibres->pairs.empty())
        throw io::InputError(path + ": fibres.pairs: a refined per-particle scene splits each pair into pieces with k "
                             "of their own, which registered.yaml cannot state; give the materials in physical units "
                             "(bending_rigidity, active_tension) or register the unrefined scene");
    } else {
      const fs::path beside = fs::path(path).replace_extension(".lml");
      if (fs::exists(beside)) t.lml_path = beside.string();
    }
    t.pml = io::read_pml(pml_path);
    // a scene's geometry as it simulates it (refined when it says so)
    const sim::GeometrySpec g = t.scene ? t.scene->spec.geometry : geometry_from_pml(*t.pml, pml_path);
    fill_from_geometry(t, g);
    const auto& c = find_diaphragm(g, t.surface.triangles, requested, path, how);
    set_diaphragm(t, c.name, component_triangles(c, t.surface.triangles));
  } else {
    io::ReadResult read = io::read_surface(path);
    t = template_from_surface(read.surface, path, "", diaphragm);
    for (const auto& n : read.notes) t.notes.push_back("template: " + n);
  }
  if (!axes_code.empty()) {
    t.axes = axes_from_code(axes_code, "--template-axes");
    t.axes_source = "--template-axes " + axes_code;
  }
  return t;
}

RegisterTemplate template_from_surface(const io::Surface& surface, const std::string& name, const std::string& axes_code,
                                       const std::string& region) {
  RegisterTemplate t;
  t.path = name;
  t.extension = lower(fs::path(name).extension().string());
  t.surface = surface;
  t.ids.resize(surface.vertices.size());
  for (size_t i = 0; i < t.ids.size(); ++i) t.ids[i] = int(i);
  std::vector<Tri> tris = surface.triangles;
  if (!region.empty()) {
    const auto& names = surface.region_names;
    const auto it = std::find(names.begin(), names.end(), region);
    if (it == names.end() || surface.triangle_region.empty()) {
      std::string known;
      for (const auto& n : names) known += (known.empty() ? "'" : ", '") + n + "'";
      throw io::InputError(name + ": --diaphragm '" + region + "': no such region" +
                           (known.empty() ? " (the surface has no named regions)" : " (regions: " + known + ")"));
    }
    tris.clear();
    for (size_t f = 0; f < surface.triangles.size(); ++f)
      if (surface.triangle_region[f] == int(it - names.begin())) tris.push_back(surface.triangles[f]);
  }
  mesh::drop_degenerate_and_duplicate(tris);
  if (closes(surface.triangles)) t.closed_parts.push_back({"surface", surface.triangles});
  set_diaphragm(t, region, tris);
  if (!axes_code.empty()) {
    t.axes = axes_from_code(axes_code, "--template-axes");
    t.axes_source = "--template-axes " + axes_code;
  }
  return t;
}

namespace {

void check_target(const RegisterTarget& t) {
  const auto& s = t.surface;
  for (size_t i = 0; i < s.vertices.size(); ++i)
    if (!s.vertices[i].allFinite())
      throw io::InputError(t.path + ": vertex " + std::to_string(i) + " is not finite");
  const double size = extent(s.vertices, s.triangles);
  if (s.triangles.empty() || !(total_area(s.vertices, s.triangles) > 1e-12 * size * size))
    throw io::InputError(t.path + ": a degenerate target: no triangle of positive area (all points on a line or at one place)");
}

}  // namespace

RegisterTarget load_target(const std::string& path, const std::string& axes_code, const std::vector<std::string>& repairs,
                           const LabelInput& labels) {
  RegisterTarget t;
  t.path = path;
  if (io::is_label_image_path(path)) {
    if (!repairs.empty()) throw io::InputError(path + ": a label image's surface is made closed and oriented; it takes no repair");
    const io::LabelImage image = io::read_label_image(path);
    if (!axes_code.empty() && axes_code != image.frame)
      throw io::InputError(path + ": a label image's world frame is " + image.frame + "; the axes code " + axes_code + " contradicts it");
    t.axes_code = image.frame;
    t.axes = axes_from_code(t.axes_code, path);
    t.surface = label_image_surface(image, labels);
    const io::SliceContours contours = label_image_contours(image, labels);
    t.contours = registration::contour_stack(contours, t.surface);
    for (const auto& n : image.notes) t.notes.push_back("read: " + n);
    t.notes.push_back("label image: surface of " + std::to_string(t.surface.triangles.size()) + " triangles (face " +
                      io::face_name(labels.face) + "), " + std::to_string(contours.contours.size()) + " contours (" +
                      std::to_string(contours.specks) + " specks dropped), " + std::to_string(t.contours->contour.size()) +
                      " contour points on it");
    if (!t.contours->found) throw io::InputError(path + ": its contours cannot be matched: " + t.contours->why_not);
    check_target(t);
    return t;
  }
  refuse_label_options(labels, path);
  if (!axes_code.empty()) {
    t.axes = axes_from_code(axes_code, "--target-axes");
    t.axes_code = axes_code;
  }
  io::ReadResult read = io::read_surface(path);
  for (const auto& n : read.notes) t.notes.push_back("read: " + n);
  t.surface = std::move(read.surface);
  io::RepairOptions clean;
  clean.weld = true;
  clean.drop_degenerate = true;
  for (const auto& line : io::repair(t.surface, clean)) t.notes.push_back("repair: " + line);
  if (!repairs.empty()) {
    io::RepairOptions asked = parse_repairs(repairs);
    if (asked.thoracic_face) {
      if (!t.axes) throw io::InputError("--target-repair thoracic-face: give --target-axes (which way is superior)");
      asked.superior = {t.axes->superior.x(), t.axes->superior.y(), t.axes->superior.z()};
    }
    for (const auto& line : io::repair(t.surface, asked)) t.notes.push_back("repair: " + line);
  }
  check_target(t);
  return t;
}

RegisterTarget target_from_surface(const io::Surface& surface, const std::string& name, const std::string& axes_code) {
  RegisterTarget t;
  t.path = name;
  t.surface = surface;
  if (!axes_code.empty()) {
    t.axes = axes_from_code(axes_code, "--target-axes");
    t.axes_code = axes_code;
  }
  check_target(t);
  return t;
}

// ---- the stage -------------------------------------------------------------------------------

MeshQuality measure_quality(const RegisterTemplate& t, const std::vector<Vector3d>& x, bool self_intersections) {
  MeshQuality q;
  q.min_triangle_quality = 1;
  for (const auto& tri : t.surface.triangles) {
    if (!(triangle_area(t.surface.vertices, tri) > 0)) continue;   // degenerate in the template already
    const double v = triangle_quality(x, tri);
    q.min_triangle_quality = std::min(q.min_triangle_quality, v);
    q.poor_triangles += v < 0.1;
  }
  for (const auto& part : t.closed_parts) q.volumes_mm3.push_back({part.name, enclosed_volume(x, part.triangles)});
  if (self_intersections && !t.surface.triangles.empty()) {
    const Crossings c = crossings(t.surface.triangles, t.surface.vertices, x);
    q.self_intersections = int(c.pairs.size());
    q.intersections_apart = c.apart;
    for (const auto& [f, g] : c.pairs) {
      std::string a = t.triangle_component.empty() ? "surface" : t.triangle_component[f];
      std::string b = t.triangle_component.empty() ? "surface" : t.triangle_component[g];
      if (b < a) std::swap(a, b);
      ++q.intersections_between[a + "|" + b];
    }
  }
  return q;
}

int flipped_triangles(const RegisterTemplate& t, const std::vector<Vector3d>& before, const std::vector<Vector3d>& after,
                      std::vector<int>* first) {
  return sim::flipped_triangles(t.surface.triangles, before, after, first);
}

namespace {

std::string index_list(const std::vector<int>& v) {
  std::string s;
  for (int i : v) s += (s.empty() ? "" : ", ") + std::to_string(i);
  return s;
}

io::Surface diaphragm_at(const RegisterTemplate& t, const std::vector<Vector3d>& x) {
  return sub_surface(x, t.diaphragm_triangles, nullptr);
}

// Midpoint subdivision until the surface has at least `min_vertices` vertices (at most 4 levels);
// the first vertices stay the surface's own. Returns the levels applied.
int refine_to(io::Surface& s, int min_vertices) {
  int levels = 0;
  while (int(s.vertices.size()) < min_vertices && levels < 4) {
    std::vector<std::array<int, 2>> parents;
    sim::subdivide(s.vertices, {&s.triangles}, {}, parents);
    ++levels;
  }
  return levels;
}

// The displacement known on the whole diaphragm, not only at its vertices: the midpoint of every
// edge and the centroid of every triangle, displaced as the flat triangles between the matched
// vertices are. A spline through these follows the surface itself, so points near the diaphragm
// move with it and stay on their side of it. Appended to `points` and `values` (per vertex on entry).
void surface_sources(const io::Surface& s, std::vector<Vector3d>& points, std::vector<Vector3d>& values) {
  for (const auto& t : s.triangles) {
    points.push_back((s.vertices[t[0]] + s.vertices[t[1]] + s.vertices[t[2]]) / 3);
    values.push_back((values[t[0]] + values[t[1]] + values[t[2]]) / 3);
  }
  for (const auto& [edge, count] : mesh::edge_counts(s.triangles)) {
    const auto [a, b] = edge;
    points.push_back(0.5 * (s.vertices[a] + s.vertices[b]));
    values.push_back(0.5 * (values[a] + values[b]));
  }
}

}  // namespace

std::vector<registration::Landmark> read_landmarks(const std::string& path) {
  std::vector<registration::Landmark> landmarks;
  for (const std::vector<double>& r : read_number_rows(path, 6, "template x, y, z, target x, y, z", "landmarks", "landmark")) {
    const registration::Landmark l{Vector3d(r[0], r[1], r[2]), Vector3d(r[3], r[4], r[5])};
    for (std::size_t k = 0; k < landmarks.size(); ++k)
      if (landmarks[k].moving == l.moving)
        throw io::InputError(path + ": landmarks " + std::to_string(k + 1) + " and " + std::to_string(landmarks.size() + 1) +
                             " are at the same template point (expected one target point per template point)");
    landmarks.push_back(l);
  }
  return landmarks;
}

RegisterResult register_template(const RegisterInputs& in, const RegisterOptions& opt) {
  const auto start = std::chrono::steady_clock::now();
  const RegisterTemplate& T = in.templ;
  const RegisterTarget& S = in.target;
  RegisterResult r;
  const std::vector<Vector3d>& x0 = T.surface.vertices;

  // Stage 1: rigid (or similarity) alignment of the diaphragm onto the target. A coarse diaphragm
  // is matched refined (midpoint subdivision: the same surface with more vertices, its own first).
  auto t0 = std::chrono::steady_clock::now();
  io::Surface diaphragm = diaphragm_at(T, x0);
  r.match_levels = refine_to(diaphragm, opt.match_vertices);
  r.match_vertices = int(diaphragm.vertices.size());
  const registration::SurfaceDistance target_distance(S.surface);
  if (S.contours) r.slices = *S.contours;
  else if (opt.detect_slices) r.slices = registration::detect_slices(S.surface, opt.slices);
  r.timings.target_query_s = seconds_since(t0);
  t0 = std::chrono::steady_clock::now();
  // Each landmark on both surfaces, or the file is in another frame than its surfaces.
  const registration::SurfaceDistance template_distance(diaphragm);
  for (std::size_t k = 0; k < in.landmarks.size(); ++k)
    for (const bool on_template : {true, false}) {
      const Vector3d& p = on_template ? in.landmarks[k].moving : in.landmarks[k].target;
      const double d = (on_template ? template_distance : target_distance).closest(p).distance;
      if (d <= opt.nonrigid.max_landmark_distance_mm) continue;
      std::ostringstream why;
      why << in.landmarks_path << ": landmark " << k + 1 << ": its " << (on_template ? "template" : "target") << " point ("
          << p.transpose() << ") lies " << d << " mm from the " << (on_template ? "template's diaphragm" : "target")
          << " (expected on it, within " << opt.nonrigid.max_landmark_distance_mm << " mm: are its "
          << (on_template ? "first" : "last") << " three numbers in the " << (on_template ? "template's" : "target's") << " frame?)";
      throw io::InputError(why.str());
    }
  registration::RigidOptions rigid = opt.rigid;
  rigid.similarity = opt.similarity;
  rigid.moving_axes = T.axes;
  rigid.target_axes = S.axes;
  rigid.threads = opt.threads;
  if (!rigid.initial) rigid.initial = registration::landmark_alignment(in.landmarks, opt.similarity);
  r.rigid = registration::align_rigid(diaphragm, S.surface, target_distance, rigid);
  if (r.rigid.initialisation == "given" && !opt.rigid.initial) r.rigid.initialisation = "landmarks";
  if (!r.rigid.ok)
    throw io::InputError(S.path + ": the template's diaphragm cannot be aligned to this target: " + r.rigid.message);
  r.rigid_positions.resize(x0.size());
  for (size_t i = 0; i < x0.size(); ++i) r.rigid_positions[i] = r.rigid.transform.apply(x0[i]);
  r.timings.rigid_s = seconds_since(t0);

  // Stage 2: elastic matching of the rigidly moved diaphragm.
  t0 = std::chrono::steady_clock::now();
  io::Surface moved = diaphragm;
  for (auto& v : moved.vertices) v = r.rigid.transform.apply(v);
  registration::NonrigidOptions nonrigid = opt.nonrigid;
  nonrigid.threads = opt.threads;
  for (const registration::Landmark& l : in.landmarks) {
    nonrigid.landmarks.push_back({r.rigid.transform.apply(l.moving), l.target});
    r.landmarks_after_rigid_mm.push_back((nonrigid.landmarks.back().moving - l.target).norm());
  }
  // With landmarks the matching starts from the smooth field through them (landmark_field):
  // closest points cannot see a slide along the surface, the field between the landmarks can.
  io::Surface warped = moved;
  if (!nonrigid.landmarks.empty()) {
    const std::vector<Vector3d> shift = registration::landmark_field(nonrigid.landmarks, moved.vertices);
    for (std::size_t i = 0; i < shift.size(); ++i) warped.vertices[i] += shift[i];
    std::vector<Vector3d> from;
    for (const registration::Landmark& l : nonrigid.landmarks) from.push_back(l.moving);
    const std::vector<Vector3d> own = registration::landmark_field(nonrigid.landmarks, from);
    for (std::size_t k = 0; k < own.size(); ++k) nonrigid.landmarks[k].moving += own[k];   // where the field put them
  }
  r.nonrigid = registration::match_nonrigid(warped, S.surface, target_distance, nonrigid, r.slices);
  if (!r.nonrigid.ok) throw std::runtime_error(S.path + ": " + r.nonrigid.message);
  if (r.nonrigid.vertices.size() != moved.vertices.size())
    throw std::runtime_error("match_nonrigid returned " + std::to_string(r.nonrigid.vertices.size()) + " vertices for " +
                             std::to_string(moved.vertices.size()));
  r.timings.nonrigid_s = seconds_since(t0);

  // Stage 3: the diaphragm's displacement carried to every other particle (after the similarity);
  // the diaphragm's particles get their matched positions exactly.
  t0 = std::chrono::steady_clock::now();
  std::vector<Vector3d> displacement(moved.vertices.size());
  for (size_t k = 0; k < moved.vertices.size(); ++k) displacement[k] = r.nonrigid.vertices[k] - moved.vertices[k];
  std::vector<char> on_diaphragm(x0.size(), 0);
  for (int p : T.diaphragm) on_diaphragm[p] = 1;
  std::vector<int> others;
  std::vector<Vector3d> other_points;
  for (size_t i = 0; i < x0.size(); ++i)
    if (!on_diaphragm[i]) {
      others.push_back(int(i));
      other_points.push_back(r.rigid_positions[i]);
    }
  r.positions = r.rigid_positions;
  if (!others.empty()) {
    std::vector<Vector3d> sources = moved.vertices;
    surface_sources(moved, sources, displacement);
    const std::vector<Vector3d> carried = registration::carry_displacement(sources, displacement, other_points, opt.carry);
    for (size_t k = 0; k < others.size(); ++k) r.positions[others[k]] += carried[k];
    r.carry_centres = int(std::min<size_t>(sources.size(), size_t(opt.carry.max_centres)));
  }
  for (size_t k = 0; k < T.diaphragm.size(); ++k) r.positions[T.diaphragm[k]] = r.nonrigid.vertices[k];
  // Particles at one place in the template (CamiTK repeats a particle in each region that uses it)
  // stay at one place: a diaphragm particle's matched position, else the first one's.
  std::map<std::array<double, 3>, int> first_at;
  for (int pass = 0; pass < 2; ++pass)
    for (size_t i = 0; i < x0.size(); ++i) {
      if (pass == 0 && !on_diaphragm[i]) continue;
      const auto [it, fresh] = first_at.insert({{x0[i].x(), x0[i].y(), x0[i].z()}, int(i)});
      if (!fresh) r.positions[i] = r.positions[it->second];
    }
  r.timings.carry_s = seconds_since(t0);

  // Residuals: the registered diaphragm against the target, both ways (and after the rigid stage).
  t0 = std::chrono::steady_clock::now();
  CompareOptions compare = opt.residuals;
  compare.threads = opt.threads;
  const io::Surface registered = diaphragm_at(T, r.positions);
  r.residuals = compare_surfaces(registered, S.surface, target_distance, compare);
  const io::Surface rigid_only = diaphragm_at(T, r.rigid_positions);
  r.residuals_rigid = directed(S.surface, target_distance, rigid_only,
                               registration::sample_surface(rigid_only, r.residuals.predicted.density_per_mm2, compare.seed),
                               compare);
  r.residual.assign(x0.size(), -1.0);
  const auto& d = r.residuals.predicted_to_reference.vertex_distance;
  for (size_t k = 0; k < T.diaphragm.size() && k < d.size(); ++k) r.residual[T.diaphragm[k]] = d[k];
  r.timings.residuals_s = seconds_since(t0);

  // Quality checks: the rigidly moved template (same shape as the template) against the result.
  t0 = std::chrono::steady_clock::now();
  r.before = measure_quality(T, r.rigid_positions, opt.self_intersections);
  r.after = measure_quality(T, r.positions, opt.self_intersections);
  std::vector<int> first_flipped;
  r.flipped_triangles = flipped_triangles(T, r.rigid_positions, r.positions, &first_flipped);
  if (r.flipped_triangles > 0)
    r.failures.push_back(std::to_string(r.flipped_triangles) + " triangle(s) flipped (first: " + index_list(first_flipped) + ")");
  // New self-intersections are a failure where the triangles were apart in the template; where
  // they were within an edge of each other (the authors' trunk has components that touch, at
  // coincident particles or a few mm apart), a change is reported.
  if (r.after.intersections_apart > r.before.intersections_apart)
    r.failures.push_back("self-intersections: " + std::to_string(r.after.intersections_apart) +
                         " intersecting pairs of triangles that are apart in the template (it has " +
                         std::to_string(r.before.intersections_apart) + ")");
  else if (r.after.self_intersections > r.before.self_intersections)
    for (const auto& [pair, count] : r.after.intersections_between) {
      const auto before = r.before.intersections_between.find(pair);
      const int was = before == r.before.intersections_between.end() ? 0 : before->second;
      if (count > was)
        r.warnings.push_back("self-intersections between " + pair + ": " + std::to_string(was) + " -> " + std::to_string(count) +
                             " pairs of triangles, all within an edge of each other in the template");
    }
  for (size_t p = 0; p < r.before.volumes_mm3.size(); ++p) {
    const auto& [name, v0] = r.before.volumes_mm3[p];
    const double v1 = r.after.volumes_mm3[p].second;
    const double ratio = v0 != 0 ? v1 / v0 : 0;
    if (!(ratio > 0))
      r.failures.push_back("closed part '" + name + "': its volume turned inside out (" + fmt(v0) + " → " + fmt(v1) + " mm³)");
    else if (ratio < 0.5 || ratio > 2)
      r.warnings.push_back("closed part '" + name + "': volume ×" + fmt(ratio) + " (" + fmt(v0) + " → " + fmt(v1) + " mm³)");
  }
  // The target must be reached: a registered diaphragm whose target lies on average farther from
  // it than max_target_mean_mm has not matched it (RegisterOptions).
  const auto& reach = r.residuals.reference_to_predicted.area_weighted;
  if (!(reach.mean <= opt.max_target_mean_mm))
    r.failures.push_back("the registered diaphragm does not reach its target: the target lies " + fmt(reach.mean) +
                         " mm from it on average (more than " + fmt(opt.max_target_mean_mm) + " mm)");
  else if (!(reach.p95 <= opt.max_target_p95_mm))
    r.failures.push_back("the registered diaphragm does not reach its target: 5 % of the target lies more than " + fmt(reach.p95) +
                         " mm from it (more than " + fmt(opt.max_target_p95_mm) + " mm)");
  r.timings.quality_s = seconds_since(t0);
  r.ok = r.failures.empty();
  r.timings.total_s = seconds_since(start);
  return r;
}

// ---- registration.json -----------------------------------------------------------------------

namespace {

json vec_json(const Vector3d& v) { return {v.x(), v.y(), v.z()}; }

json axes_json(const std::optional<registration::AnatomicalAxes>& a) {
  if (!a) return nullptr;
  return {{"superior", vec_json(a->superior)}, {"left", vec_json(a->left)}, {"anterior", vec_json(a->anterior())}};
}

json quality_json(const MeshQuality& q) {
  json volumes = json::object();
  for (const auto& [name, v] : q.volumes_mm3) volumes[name] = v;
  return {{"self_intersections", q.self_intersections < 0 ? json(nullptr) : json(q.self_intersections)},
          {"self_intersections_apart_in_template", q.intersections_apart < 0 ? json(nullptr) : json(q.intersections_apart)},
          {"self_intersections_between", q.intersections_between},
          {"min_triangle_quality", q.min_triangle_quality},
          {"poor_triangles", q.poor_triangles},
          {"closed_volumes_mm3", volumes}};
}

const char* form_name(TemplateForm f) {
  return f == TemplateForm::Scene ? "scene" : f == TemplateForm::Pml ? "pml" : "surface";
}

}  // namespace

json registration_json(const RegisterInputs& in, const RegisterOptions& opt, const RegisterResult& r) {
  const RegisterTemplate& T = in.templ;
  const auto& tr = r.rigid.transform;
  json rotation = json::array();
  for (int i = 0; i < 3; ++i) rotation.push_back({tr.rotation(i, 0), tr.rotation(i, 1), tr.rotation(i, 2)});
  double max_diaphragm = 0, max_other = 0;
  for (size_t i = 0; i < r.positions.size(); ++i) {
    const double d = (r.positions[i] - r.rigid_positions[i]).norm();
    double& largest = r.residual[i] >= 0 ? max_diaphragm : max_other;
    largest = std::max(largest, d);
  }
  json j;
  j["ok"] = r.ok;
  j["failures"] = r.failures;
  j["warnings"] = r.warnings;
  j["inputs"] = {
      {"template", {{"path", T.path},
                    {"form", form_name(T.form)},
                    {"particles", T.surface.vertices.size()},
                    {"triangles", T.surface.triangles.size()},
                    {"segments", T.surface.lines.size()},
                    {"diaphragm", {{"component", T.diaphragm_name},
                                   {"particles", T.diaphragm.size()},
                                   {"triangles", T.diaphragm_triangles.size()}}},
                    {"axes", axes_json(T.axes)},
                    {"axes_from", T.axes_source},
                    {"notes", T.notes}}},
      {"target", {{"path", in.target.path},
                  {"vertices", in.target.surface.vertices.size()},
                  {"triangles", in.target.surface.triangles.size()},
                  {"axes", axes_json(in.target.axes)},
                  {"axes_code", in.target.axes_code},
                  {"notes", in.target.notes}}}};
  j["rigid"] = {{"similarity", opt.similarity},
                {"rotation", rotation},
                {"scale", tr.scale},
                {"translation_mm", vec_json(tr.translation)},
                {"initialisation", r.rigid.initialisation},
                {"iterations", r.rigid.iterations},
                {"rms_mm", r.rigid.rms_mm},
                {"rms_history_mm", r.rigid.rms_history},
                {"correspondences", r.rigid.correspondences}};
  j["nonrigid"] = {{"matched_vertices", r.match_vertices},
                   {"subdivisions", r.match_levels},
                   {"steps", r.nonrigid.steps},
                   {"global_steps", r.nonrigid.global_steps},
                   {"global_model", r.nonrigid.global_model},
                   {"rim_distance_mm", opt.nonrigid.rim_distance_mm},
                   {"rim_vertices", r.nonrigid.rim_vertices},
                   {"rim_pairs_at_start", r.nonrigid.rim_pairs_at_start},
                   {"solver_iterations", r.nonrigid.solver_iterations},
                   {"stiffness", opt.nonrigid.stiffness},
                   {"rms_history_mm", r.nonrigid.rms_history},
                   {"rejected", r.nonrigid.rejected}};
  if (!in.landmarks.empty())
    j["landmarks"] = {{"path", in.landmarks_path},
                      {"count", in.landmarks.size()},
                      {"weight", opt.nonrigid.landmark_weight},
                      {"after_rigid_mm", r.landmarks_after_rigid_mm},
                      {"registered_mm", r.nonrigid.landmark_after_mm}};
  const registration::SliceStack& stack = r.slices;
  j["slices"] = {{"detected", opt.detect_slices && !in.target.contours},
                 {"from_label_contours", bool(in.target.contours)},
                 {"found", stack.found},
                 {"why_not", stack.found || !opt.detect_slices ? "" : stack.why_not},
                 {"terrace_share", stack.terrace_share}};
  if (stack.found)
    j["slices"].update({{"direction", vec_json(stack.direction)},
                        {"spacing_mm", stack.spacing_mm},
                        {"levels_mm", stack.levels},
                        {"contour_points", r.nonrigid.contour_points},
                        {"contour_pairs", r.nonrigid.contour_pairs},
                        {"contour_rms_mm", r.nonrigid.contour_rms_mm},
                        {"rim_crossings", stack.rim_crossings.size()},
                        {"rim_crossing_pairs", r.nonrigid.rim_crossing_pairs}});
  j["carry"] = {{"centres", r.carry_centres},
                {"regularisation", opt.carry.regularisation},
                {"carried_particles", T.surface.vertices.size() - T.diaphragm.size()},
                {"max_elastic_displacement_diaphragm_mm", max_diaphragm},
                {"max_elastic_displacement_others_mm", max_other}};
  j["residuals"] = compare_json(r.residuals, opt.residuals);
  const DirectedStats& d = r.residuals_rigid;
  j["residuals_rigid_only"] = {{"predicted_to_reference", {{"area_weighted", stats_json(d.area_weighted, true)},
                                                           {"vertices", stats_json(d.vertices, false)},
                                                           {"matched", stats_json(d.matched, true)},
                                                           {"unmatched_area_share", d.unmatched_area_share},
                                                           {"max", d.max}}}};
  j["quality"] = {{"before", quality_json(r.before)},
                  {"after", quality_json(r.after)},
                  {"flipped_triangles", r.flipped_triangles}};
  j["timings_s"] = {{"read", r.timings.read_s},
                    {"target_query", r.timings.target_query_s},
                    {"rigid", r.timings.rigid_s},
                    {"nonrigid", r.timings.nonrigid_s},
                    {"carry", r.timings.carry_s},
                    {"residuals", r.timings.residuals_s},
                    {"quality", r.timings.quality_s},
                    {"total", r.timings.total_s}};
  return j;
}

// ---- writing the registered model --------------------------------------------------------------

namespace {

// A rotation that maps each coordinate axis onto a coordinate axis (±): axis a goes to map[a]
// with sign[a]. False when it does not (to 1e-6).
bool axis_permutation(const Eigen::Matrix3d& rot, std::array<int, 3>& map, std::array<double, 3>& sign) {
  for (int a = 0; a < 3; ++a) {
    int k = 0;
    rot.col(a).cwiseAbs().maxCoeff(&k);
    if (std::abs(std::abs(rot(k, a)) - 1) > 1e-6) return false;
    map[a] = k;
    sign[a] = rot(k, a) > 0 ? 1 : -1;
  }
  return true;
}

// An LML direction in the registered frame: rotated when every axis carries a value (or it points
// toward an atom); a direction with held (NULL) or free axes only under an axis permutation.
io::LmlDirection rotate_direction(const io::LmlDirection& d, const Eigen::Matrix3d& rot, const std::string& where) {
  if (d.toward) return d;
  const io::LmlAxis* axes[3] = {&d.x, &d.y, &d.z};
  io::LmlDirection out = d;
  io::LmlAxis* to[3] = {&out.x, &out.y, &out.z};
  bool all_values = true, none_values = true;
  for (const auto* a : axes) {
    all_values = all_values && a->state == io::LmlAxis::State::Value;
    none_values = none_values && a->state != io::LmlAxis::State::Value;
  }
  bool uniform = true;
  for (const auto* a : axes) uniform = uniform && a->state == axes[0]->state;
  if (all_values) {
    const Vector3d v = rot * Vector3d(d.x.value, d.y.value, d.z.value);
    for (int a = 0; a < 3; ++a) to[a]->value = v[a];
    return out;
  }
  if (none_values && uniform) return out;   // all held or all free: the same in any frame
  std::array<int, 3> map;
  std::array<double, 3> sign;
  if (!axis_permutation(rot, map, sign))
    throw io::InputError(where + ": a direction with held or free axes cannot be rotated into the target's frame "
                         "(the rotation does not map coordinate axes onto coordinate axes)");
  for (int a = 0; a < 3; ++a) {
    *to[map[a]] = *axes[a];
    to[map[a]]->value = sign[a] * axes[a]->value;
  }
  return out;
}

std::string rotated_lml(const std::string& path, const Eigen::Matrix3d& rot) {
  io::LmlLoads loads = io::read_lml(path);
  for (size_t i = 0; i < loads.loads.size(); ++i)
    loads.loads[i].direction = rotate_direction(loads.loads[i].direction, rot, path + ": load " + std::to_string(i + 1));
  return io::to_lml_string(loads);
}

// A selection with a box, which holds in the template's frame only, as the explicit ids it picks
// there; on a refined template also a selection by ids, which named the file's particles only.
void resolve_box(sim::Selection& s, const sim::GeometrySpec& g) {
  const bool box = s.min != sim::Vec3::Constant(-sim::kInf) || s.max != sim::Vec3::Constant(sim::kInf);
  if (!box && !(!g.parents.empty() && !s.ids.empty())) return;
  std::vector<int> picked;
  for (int p : sim::select_particles(g, s)) picked.push_back(g.ids[p]);
  std::sort(picked.begin(), picked.end());
  s = sim::Selection();
  s.ids = picked;
}

// The scene for the registered geometry (registered.pml holds a refined template's particles):
// selections by box resolved to ids, fibres found in the template's shape carried as the pairs the
// template compiles to (a generator only without a compiled template, its axis rotated), direction
// vectors rotated, the loads left to registered.lml. Everything else is the template's spec.
sim::SceneSpec registered_spec(const RegisterTemplate& t, const Eigen::Matrix3d& rot, const sim::Model* template_model) {
  const sim::SceneSpec& spec = t.scene->spec;
  const sim::GeometrySpec& g = spec.geometry;
  const bool refined = t.scene->refine > 0;
  sim::SceneSpec out = spec;
  out.name = spec.name + "-registered";
  for (auto& region : out.stiffness) resolve_box(region.where, g);
  if (out.fibres) {
    sim::FibreSpec& f = *out.fibres;
    const bool carry = template_model && (f.generate || (refined && !f.pairs.empty()));
    if (carry) {
      // the template's muscle: its compiled pairs (a refined template's pairs are chains of
      // pieces), starting where the generator's or the pairs' chains did
      f.pairs.clear();
      for (const auto& e : template_model->fibres.ends) f.pairs.push_back({template_model->ids[e[0]], template_model->ids[e[1]]});
      if (f.generate) {
        sim::Selection insertion;
        for (int p : sim::select_particles(g, f.generate->insertion)) insertion.ids.push_back(g.ids[p]);
        f.insertion = insertion;
      } else if (f.insertion) {
        resolve_box(*f.insertion, g);
      }
      f.generate.reset();
    } else if (f.generate) {
      f.generate->axis = rot * f.generate->axis;
      resolve_box(f.generate->insertion, g);
      if (f.generate->exclude) resolve_box(*f.generate->exclude, g);
    }
    for (auto& scale : f.activation_scale) resolve_box(scale.where, g);
  }
  for (auto& b : out.boundaries) {
    resolve_box(b.where, g);
    const bool all = b.imposed[0] && b.imposed[1] && b.imposed[2];
    if (b.type == sim::BoundarySpec::Type::Displacement && !all) {
      std::array<int, 3> map;
      std::array<double, 3> sign;
      if (!axis_permutation(rot, map, sign))
        throw io::InputError(t.path + ": boundaries." + b.name + ".axes: a condition on some axes only cannot be rotated into "
                             "the target's frame (the rotation does not map coordinate axes onto coordinate axes)");
      std::array<bool, 3> imposed = {false, false, false};
      for (int a = 0; a < 3; ++a)
        if (b.imposed[a]) imposed[map[a]] = true;
      b.imposed = imposed;
    }
    b.direction = rot * b.direction;
  }
  out.gravity = rot * spec.gravity;
  out.measures.superior = rot * spec.measures.superior;
  out.measures.left = rot * spec.measures.left;
  return out;
}

std::string registered_scene(const RegisterTemplate& t, const Eigen::Matrix3d& rot, const std::string& target,
                             bool with_lml, const sim::Model* template_model) {
  // the spec's values as they are (a refined per-particle one's scaled k included): registered.pml
  // holds the refined particles, so the registered scene is not refined again
  return scene_yaml(registered_spec(t, rot, template_model), "registered.pml", 0, 1,
                    t.scene->spec.name + " registered onto " + target + " by phrenic register (see registration.json).\n"
                    "Selections given by boxes are resolved to ids, generated fibres to pairs (both hold in the\n"
                    "template's frame and shape only); direction vectors are rotated.",
                    with_lml ? "registered.lml" : "");
}

// The registered surface: all of the template's triangles and segments in its vertex order, with
// Residual (mm to the target, −1 off the diaphragm), Displacement (the elastic part, registered −
// rigidly moved template) and Diaphragm (1 on it).
io::Surface registered_surface(const RegisterTemplate& t, const RegisterResult& r) {
  io::Surface s = t.surface;
  s.vertices = r.positions;
  io::DataArray residual{"Residual", 1, r.residual}, displacement{"Displacement", 3, {}}, diaphragm{"Diaphragm", 1, {}};
  for (size_t i = 0; i < r.positions.size(); ++i) {
    const Vector3d d = r.positions[i] - r.rigid_positions[i];
    displacement.values.insert(displacement.values.end(), {d.x(), d.y(), d.z()});
    diaphragm.values.push_back(r.residual[i] >= 0 ? 1 : 0);
  }
  std::vector<io::DataArray> arrays;
  for (const auto& a : s.point_data)
    if (a.name != "Residual" && a.name != "Displacement" && a.name != "Diaphragm") arrays.push_back(a);
  arrays.push_back(residual);
  arrays.push_back(displacement);
  arrays.push_back(diaphragm);
  s.point_data = arrays;
  return s;
}

// The registered model as a PML: the template's (a refined scene's particles all atoms of it)
// with the registered positions.
io::PmlModel registered_pml(const RegisterTemplate& t, const RegisterResult& r) {
  io::PmlModel model = t.scene && t.scene->refine > 0 ? refined_pml(*t.pml, t.scene->spec.geometry) : *t.pml;
  for (size_t k = 0; k < model.atom_list.size(); ++k) model.atom_list[k].position = r.positions[k];
  return model;
}

// The template scene compiled, or nothing when it does not compile (its fibres then stay a
// generator; compile_check reports it).
std::optional<sim::Model> compiled_template(const RegisterTemplate& t) {
  try {
    return sim::compile(t.scene->spec);
  } catch (const sim::CompileError&) {
    return std::nullopt;
  }
}

const std::set<std::string> kWritable = {".vtp", ".stl", ".ply", ".obj", ".vtk", ".pml"};

}  // namespace

std::vector<std::string> write_registered_model(const std::string& folder, const RegisterInputs& in, const RegisterResult& r) {
  const RegisterTemplate& T = in.templ;
  const fs::path dir(folder);
  const Eigen::Matrix3d& rot = r.rigid.transform.rotation;
  std::vector<std::string> written;
  io::write_vtp((dir / "registered.vtp").string(), registered_surface(T, r));
  written.push_back("registered.vtp");
  if (T.pml) {
    write_file_atomically((dir / "registered.pml").string(), io::to_pml_string(registered_pml(T, r), 17));
    written.push_back("registered.pml");
  }
  if (!T.lml_path.empty()) {
    write_file_atomically((dir / "registered.lml").string(), rotated_lml(T.lml_path, rot));
    written.push_back("registered.lml");
  }
  if (T.form == TemplateForm::Scene) {
    const std::optional<sim::Model> compiled = compiled_template(T);
    write_file_atomically((dir / "registered.yaml").string(),
                          registered_scene(T, rot, fs::path(in.target.path).filename().string(), !T.lml_path.empty(),
                                           compiled ? &*compiled : nullptr));
    written.push_back("registered.yaml");
  }
  if (T.form == TemplateForm::Surface && T.extension != ".vtp" && kWritable.count(T.extension)) {
    io::Surface s = T.surface;
    s.vertices = r.positions;
    io::write_surface((dir / ("registered" + T.extension)).string(), s);
    written.push_back("registered" + T.extension);
  }
  return written;
}

LoadedScene registered_scene(const RegisterInputs& in, const RegisterResult& r, const std::string& folder) {
  const RegisterTemplate& T = in.templ;
  if (T.form != TemplateForm::Scene) throw std::invalid_argument("registered_scene: the template is not a scene");
  const Eigen::Matrix3d& rot = r.rigid.transform.rotation;
  const std::optional<sim::Model> compiled = compiled_template(T);
  const fs::path dir(folder);
  LoadedScene out;
  out.path = (dir / "registered.yaml").string();
  out.geometry_path = (dir / "registered.pml").string();
  out.spec = registered_spec(T, rot, compiled ? &*compiled : nullptr);
  out.spec.geometry = geometry_from_pml(registered_pml(T, r), out.geometry_path);
  if (!T.lml_path.empty()) {
    // the loads as registered.lml states them, after the scene's own boundaries (as load_scene)
    auto& b = out.spec.boundaries;
    b.erase(std::remove_if(b.begin(), b.end(), [](const sim::BoundarySpec& x) { return x.name.rfind("lml:", 0) == 0; }), b.end());
    const std::string lml = (dir / "registered.lml").string();
    for (auto& load : boundaries_from_lml(io::parse_lml(rotated_lml(T.lml_path, rot), lml), lml)) b.push_back(load);
  }
  return out;
}

namespace {

bool is_register_output(const std::string& name) {
  return name == "registration.json" || name.rfind("registered.", 0) == 0;
}

// The registered scene loaded from the files written and compiled, against the template's.
json compile_check(const std::string& folder, const RegisterInputs& in, RegisterResult& r) {
  json j;
  sim::Model before;
  try {
    before = sim::compile(in.templ.scene->spec);
  } catch (const std::exception& e) {
    j["template_compiled"] = false;
    j["template_error"] = e.what();
  }
  try {
    const LoadedScene scene = load_scene((fs::path(folder) / "registered.yaml").string());
    const sim::Model after = sim::compile(scene.spec);
    j["compiled"] = true;
    j["particles"] = after.n;
    j["fibres"] = {{"template", before.fibres.size()}, {"registered", after.fibres.size()}};
    json volumes = json::object();
    for (size_t v = 0; v < after.volumes.size(); ++v) {
      json entry = {{"registered_mm3", after.volumes[v].rest}};
      if (v < before.volumes.size()) {
        const double ratio = after.volumes[v].rest / before.volumes[v].rest;
        entry["template_mm3"] = before.volumes[v].rest;
        entry["ratio"] = ratio;
        if (!(ratio > 0)) {
          r.failures.push_back("volume '" + after.volumes[v].name + "' turned inside out");
          r.ok = false;
        } else if (ratio < 0.5 || ratio > 2) {
          r.warnings.push_back("volume '" + after.volumes[v].name + "': rest volume ×" + fmt(ratio));
        }
      }
      volumes[after.volumes[v].name] = entry;
    }
    j["rest_volumes"] = volumes;
    j["substeps"] = after.substeps;
    j["notes"] = after.notes;
  } catch (const std::exception& e) {
    j["compiled"] = false;
    j["error"] = e.what();
    r.failures.push_back(std::string("the registered scene does not compile: ") + e.what());
    r.ok = false;
  }
  return j;
}

}  // namespace

json write_registration(const std::string& out_dir, const RegisterInputs& in, const RegisterOptions& opt, RegisterResult& r) {
  const auto t0 = std::chrono::steady_clock::now();
  RemovedFolder folder;
  const std::string tag = "register-" + std::to_string(::getpid());
  if (!out_dir.empty()) {
    fs::create_directories(out_dir);
    folder.path = fs::path(out_dir) / (".partial-" + tag);
  } else {
    folder.path = fs::temp_directory_path() / ("phrenic-" + tag);
  }
  fs::remove_all(folder.path);
  fs::create_directories(folder.path);
  std::vector<std::string> written;
  json scene_check;
  if (r.ok) {
    written = write_registered_model(folder.path.string(), in, r);
    if (in.templ.form == TemplateForm::Scene) scene_check = compile_check(folder.path.string(), in, r);
  }
  json j = registration_json(in, opt, r);
  if (!scene_check.is_null()) j["scene"] = scene_check;
  j["timings_s"]["write"] = seconds_since(t0);
  if (!r.ok) written.clear();
  written.push_back("registration.json");
  j["files"] = out_dir.empty() ? json::array() : json(written);
  if (out_dir.empty()) return j;

  write_json_atomically((folder.path / "registration.json").string(), j);
  const fs::path out(out_dir);
  for (const auto& entry : fs::directory_iterator(out))
    if (entry.is_regular_file() && is_register_output(entry.path().filename().string())) fs::remove(entry.path());
  for (const auto& name : written) fs::rename(folder.path / name, out / name);
  return j;
}

}  // namespace phrenic::pipeline
