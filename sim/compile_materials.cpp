// compile()'s materials: kinds, masses, shape memory, membranes and fibres, from physical or
// per-particle parameters (docs/model.md, "Physical parameters → coefficients").
#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include "sim/coefficients.hpp"
#include "sim/compile_parts.hpp"
#include "sim/shape_memory.hpp"

namespace phrenic::sim::detail {

namespace {

// Physical or per particle: every non-rigid material says the same, and the fibres agree.
bool check_parametrization(const SceneSpec& s) {
  std::string physical, per_particle;
  for (const auto& mat : s.materials) {
    if (mat.kind == Kind::Rigid) continue;
    const std::string where = "materials." + mat.component;
    if (mat.bending_rigidity) {
      if (mat.k_elasticity != 0) fail(where, ": give bending_rigidity (physical) or k_elasticity (per particle), not both");
      if (!(*mat.bending_rigidity >= 0) || !std::isfinite(*mat.bending_rigidity))
        fail(where, ".bending_rigidity: ", *mat.bending_rigidity, " is not >= 0");
      if (!mat.surface_density) fail(where, ".surface_density: missing (a physical material's mass per area, g/mm2)");
      if (!(*mat.surface_density > 0) || !std::isfinite(*mat.surface_density))
        fail(where, ".surface_density: ", *mat.surface_density, " is not > 0");
      if (mat.particle_mass) fail(where, ".mass: a physical material's masses come from its surface_density");
      if (mat.membrane_modulus && (!(*mat.membrane_modulus >= 0) || !std::isfinite(*mat.membrane_modulus)))
        fail(where, ".membrane_modulus: ", *mat.membrane_modulus, " is not >= 0");
      if (!(mat.poisson_ratio >= 0 && mat.poisson_ratio <= 0.5)) fail(where, ".poisson_ratio: ", mat.poisson_ratio, " is not in [0, 0.5]");
      physical = mat.component;
    } else {
      if (mat.surface_density) fail(where, ".surface_density: needs bending_rigidity (a per-particle material takes k_elasticity and mass)");
      if (mat.membrane_modulus) fail(where, ".membrane_modulus: needs bending_rigidity and surface_density (a physical material)");
      per_particle = mat.component;
    }
  }
  if (!physical.empty() && !per_particle.empty())
    fail("materials.", per_particle, ": per particle (no bending_rigidity) while materials.", physical,
         " is physical: a scene states all its non-rigid materials one way");
  if (s.fibres) {
    const auto& f = *s.fibres;
    if (!physical.empty()) {
      if (f.k_muscle != 0) fail("fibres.k_muscle: a physical scene's fibres take active_tension (N/mm), not a per-fibre k");
      if (!f.active_tension) fail("fibres.active_tension: missing (the muscle's maximal active tension per unit width, N/mm)");
    } else if (f.active_tension) {
      fail("fibres.active_tension: needs physical materials (bending_rigidity, surface_density); per particle, give k_muscle");
    }
    if (f.active_tension && (!(*f.active_tension >= 0) || !std::isfinite(*f.active_tension)))
      fail("fibres.active_tension: ", *f.active_tension, " is not >= 0");
  }
  return !physical.empty();
}

// An explicit fibre (a, b) on a refined geometry: the chain of edges it was split into, each with
// its share of the fibre's length (the chain is as stiff as the fibre when each piece gets k ℓ/ℓ_piece).
void split_fibre(int a, int b, const std::map<std::pair<int, int>, int>& midpoint, std::vector<std::array<int, 2>>& out) {
  const auto it = midpoint.find({std::min(a, b), std::max(a, b)});
  if (it == midpoint.end()) {
    out.push_back({a, b});
    return;
  }
  split_fibre(a, it->second, midpoint, out);
  split_fibre(it->second, b, midpoint, out);
}

}  // namespace

// Per-particle kind, stiffness and mass from the materials; particles no material names stay
// held (they are not simulated).
ParticleMaterials assign_materials(const SceneSpec& s, const Index& index, Model& m) {
  const auto& g = s.geometry;
  ParticleMaterials out;
  out.physical = check_parametrization(s);
  m.kind.assign(m.n, Kind::Rigid);
  out.k.assign(m.n, 0);
  out.factor.assign(m.n, 1);
  std::vector<double> mass(g.masses);
  std::vector<char> covered(m.n, 0);
  std::set<std::string> named;
  // physical: each triangle's rigidity and density (the largest of the materials it belongs to)
  std::map<std::array<int, 3>, int> slot;
  std::vector<Tri> tris;
  std::vector<double> rigidity, density;
  auto rank = [](Kind kind) { return kind == Kind::Rigid ? 2 : kind == Kind::Muscular ? 1 : 0; };
  for (const auto& mat : s.materials) {
    const std::string where = "materials." + mat.component;
    if (!named.insert(mat.component).second) fail(where, ": given twice");
    if (!(mat.k_elasticity >= 0) || !std::isfinite(mat.k_elasticity)) fail(where, ".k_elasticity: ", mat.k_elasticity, " is not >= 0");
    if (mat.particle_mass && !(*mat.particle_mass > 0)) fail(where, ".mass: ", *mat.particle_mass, " is not > 0");
    Selection all;
    all.components = {mat.component};
    for (int p : resolve(index, all, where)) {
      // A particle shared by components: rigid wins, then muscular; the stiffer k is kept.
      if (!covered[p] || rank(mat.kind) > rank(m.kind[p])) m.kind[p] = mat.kind;
      covered[p] = 1;
      out.k[p] = std::max(out.k[p], mat.k_elasticity);
      if (mat.particle_mass) mass[p] = *mat.particle_mass;
    }
    if (!out.physical || mat.kind == Kind::Rigid) continue;
    for (Tri t : clean_triangles(index.named(mat.component, where), nullptr)) {
      std::array<int, 3> key = t;
      std::sort(key.begin(), key.end());
      auto [it, fresh] = slot.emplace(key, int(tris.size()));
      if (fresh) {
        tris.push_back(t);
        rigidity.push_back(0);
        density.push_back(0);
      }
      rigidity[it->second] = std::max(rigidity[it->second], *mat.bending_rigidity);
      density[it->second] = std::max(density[it->second], *mat.surface_density);
    }
  }
  int uncovered = 0;
  for (int p = 0; p < m.n; ++p) uncovered += !covered[p];
  if (uncovered) m.notes.push_back(std::to_string(uncovered) + " particles belong to no material and are held");

  for (const auto& region : s.stiffness) {
    if (!(region.factor >= 0) || !std::isfinite(region.factor)) fail("stiffness.", region.name, ".factor: ", region.factor, " is not >= 0");
    const auto chosen = resolve(index, region.where, "stiffness." + region.name);
    if (chosen.empty()) fail("stiffness.", region.name, ": selects no particle");
    for (int p : chosen) out.factor[p] *= region.factor;
  }

  if (out.physical) {
    out.rigidity_area = barycentric_areas(m.rest, tris, rigidity);
    const std::vector<double> surface_mass = barycentric_areas(m.rest, tris, density);
    for (int p = 0; p < m.n; ++p)
      if (covered[p] && m.kind[p] != Kind::Rigid) {
        if (!(surface_mass[p] > 0))
          fail("particle id ", g.ids[p], ": no triangle of its material's surface has area around it, so it has no mass "
               "(physical materials need triangles; polylines take per-particle parameters)");
        mass[p] = surface_mass[p];
      }
  }
  m.mass.resize(m.n);
  m.inv_mass.assign(m.n, 0);
  m.free_axes.assign(m.n, Vec3::Zero());
  for (int p = 0; p < m.n; ++p) {
    const bool simulated = covered[p] && m.kind[p] != Kind::Rigid;
    if (simulated && !(mass[p] > 0 && std::isfinite(mass[p])))
      fail("particle id ", g.ids[p], ": no positive mass (give the file's masses or materials.<component>.mass)");
    m.mass[p] = std::isfinite(mass[p]) ? mass[p] : 0;
    if (simulated) {
      m.inv_mass[p] = 1 / mass[p];
      m.free_axes[p] = Vec3::Ones();
    }
  }
  return out;
}

// Shape memory over the triangles and segments of the non-rigid components.
void compile_shape_memory(const SceneSpec& s, const ParticleMaterials& pm, Model& m) {
  std::vector<Tri> tris;
  std::vector<std::array<int, 2>> segments;
  for (const auto& mat : s.materials) {
    if (mat.kind == Kind::Rigid) continue;
    for (const auto& c : s.geometry.components)
      if (c.name == mat.component) {
        auto t = clean_triangles(c, &m.notes);
        tris.insert(tris.end(), t.begin(), t.end());
        segments.insert(segments.end(), c.segments.begin(), c.segments.end());
      }
  }
  mesh::drop_degenerate_and_duplicate(tris);
  if (!mesh::orient_consistently(tris)) m.notes.push_back("elastic surfaces are not orientable: some neighbourhoods are unordered");
  const Neighbourhoods nb = one_rings(m.n, tris, segments);

  Model::ShapeMemory& sm = m.shape;
  sm = {};
  sm.gradient_reactions = s.reactions == Reactions::Gradient;
  sm.offset.push_back(0);
  int fallbacks = 0, unordered = 0, isolated = 0;
  std::vector<const Vec3*> q;
  for (int p = 0; p < m.n; ++p) {
    // a held particle's memory matters only to its neighbours, and only where it clamps
    if (m.kind[p] == Kind::Rigid || (m.free_axes[p].isZero() && !m.clamped[p])) continue;
    const int begin = nb.offset[p], count = nb.offset[p + 1] - begin;
    q.clear();
    for (int i = 0; i < count; ++i) q.push_back(&m.rest[nb.neighbours[begin + i]]);
    const double k = pm.factor[p] * (pm.physical ? shape_memory_stiffness(1, pm.rigidity_area[p], neighbourhood_spread(q.data(), count))
                                                 : pm.k[p]);
    if (count == 0 || !(k > 0)) {
      isolated += count == 0;
      continue;
    }
    const int ref = choose_reference(q.data(), count);
    LocalFrame f;
    const bool full = neighbourhood_frame(q.data(), count, ref, f);
    const Vec3 g = full ? f.g : neighbourhood_centre(q.data(), count);
    const Vec3 d = m.rest[p] - g;
    sm.particle.push_back(p);
    sm.neighbours.insert(sm.neighbours.end(), nb.neighbours.begin() + begin, nb.neighbours.begin() + begin + count);
    sm.offset.push_back(int(sm.neighbours.size()));
    sm.ref.push_back(ref);
    sm.local.push_back(full ? Vec3(d.dot(f.t1), d.dot(f.t2), d.dot(f.n)) : Vec3::Zero());
    sm.gamma0.push_back(d.norm());
    sm.k.push_back(k);
    sm.full_frame.push_back(full ? 1 : 0);
    fallbacks += !full;
    unordered += !nb.ordered[p] && count >= 3;
  }
  if (fallbacks) m.notes.push_back(std::to_string(fallbacks) + " particles with fewer than three or collinear neighbours use distance memory");
  if (unordered) m.notes.push_back(std::to_string(unordered) + " particles have a non-manifold fan: neighbours taken in index order");
  if (isolated) m.notes.push_back(std::to_string(isolated) + " free particles have no neighbours and feel no elastic force");
}

// Membranes: the triangles of every material with a membrane_modulus (the stiffest one, where
// materials share a triangle), with at least one corner that moves; a stiffness region scales a
// triangle by the mean of its corners' factors.
void compile_membranes(const SceneSpec& s, const Index& index, const ParticleMaterials& pm, Model& m) {
  std::map<std::array<int, 3>, std::pair<Tri, const MaterialSpec*>> chosen;
  for (const auto& mat : s.materials) {
    if (mat.kind == Kind::Rigid || !mat.membrane_modulus || *mat.membrane_modulus == 0) continue;
    for (const Tri& t : clean_triangles(index.named(mat.component, "materials." + mat.component), nullptr)) {
      std::array<int, 3> key = t;
      std::sort(key.begin(), key.end());
      auto [it, fresh] = chosen.emplace(key, std::pair{t, &mat});
      if (!fresh && *mat.membrane_modulus > *it->second.second->membrane_modulus) it->second.second = &mat;
    }
  }
  int degenerate = 0;
  for (const auto& [key, entry] : chosen) {
    const auto& [t, mat] = entry;
    if (m.inv_mass[t[0]] == 0 && m.inv_mass[t[1]] == 0 && m.inv_mass[t[2]] == 0) continue;
    const double factor = (pm.factor[t[0]] + pm.factor[t[1]] + pm.factor[t[2]]) / 3;
    const MembraneTriangle tri = membrane_triangle(m.rest, t, factor * *mat->membrane_modulus, mat->poisson_ratio);
    if (tri.area == 0) {
      ++degenerate;
      continue;
    }
    m.membrane.push_back(tri);
  }
  if (degenerate) m.notes.push_back(std::to_string(degenerate) + " degenerate triangles carry no membrane stress");
}

void compile_fibres(const SceneSpec& s, const Index& index, bool physical, Model& m) {
  if (!s.fibres) return;
  const FibreSpec& fs = *s.fibres;
  if (!(fs.k_muscle >= 0) || !std::isfinite(fs.k_muscle)) fail("fibres.k_muscle: ", fs.k_muscle, " is not >= 0");
  std::map<std::pair<int, int>, int> midpoint;   // refinement: the particle that splits an edge
  for (size_t p = 0; p < s.geometry.parents.size(); ++p) {
    const auto [a, b] = s.geometry.parents[p];
    if (a >= 0) midpoint[{std::min(a, b), std::max(a, b)}] = int(p);
  }
  // fibre → its per-fibre k (per-particle scenes) and whether it starts a chain
  std::map<std::array<int, 2>, std::pair<double, bool>> ends;
  std::set<int> pair_insertion;
  if (fs.insertion) {
    const auto ins = resolve(index, *fs.insertion, "fibres.insertion");
    if (ins.empty()) fail("fibres.insertion: selects no particle");
    pair_insertion.insert(ins.begin(), ins.end());
  }
  for (size_t i = 0; i < fs.pairs.size(); ++i) {
    const std::string where = "fibres.pairs[" + std::to_string(i) + "]";
    const int a = index.by_id(fs.pairs[i][0], where), b = index.by_id(fs.pairs[i][1], where);
    if (a == b) fail(where, ": a fibre joins two different particles");
    std::vector<std::array<int, 2>> pieces;
    split_fibre(a, b, midpoint, pieces);
    const double length = (m.rest[a] - m.rest[b]).norm();
    for (size_t k = 0; k < pieces.size(); ++k) {
      const auto& e = pieces[k];
      const bool foot = fs.insertion ? pair_insertion.count(e[0]) || pair_insertion.count(e[1]) : k == 0;
      ends[e] = {fs.k_muscle * length / (m.rest[e[0]] - m.rest[e[1]]).norm(), foot};
    }
  }
  if (fs.generate) {
    const auto& gen = *fs.generate;
    const auto& c = index.named(gen.component, "fibres.generate.component");
    if (!(gen.axis.norm() > 0)) fail("fibres.generate.axis: zero vector");
    if (!(gen.max_angle_deg >= 0 && gen.max_angle_deg <= 90)) fail("fibres.generate.max_angle_deg: ", gen.max_angle_deg, " is not in [0, 90]");
    const auto ins = resolve(index, gen.insertion, "fibres.generate.insertion");
    if (ins.empty()) fail("fibres.generate.insertion: selects no particle");
    const std::set<int> insertion(ins.begin(), ins.end());
    std::set<int> excluded;
    if (gen.exclude) {
      const auto ex = resolve(index, *gen.exclude, "fibres.generate.exclude");
      excluded.insert(ex.begin(), ex.end());
    }
    const Vec3 axis = gen.axis.normalized();
    const double cos_max = std::cos(gen.max_angle_deg * M_PI / 180);
    // The rule picks the source's edges, the anatomy the scene was written for; on a refined
    // geometry the fibres are the edges that come from them (their halves and the midlines
    // parallel to them), so that the muscle is the same at every resolution.
    auto source_of = [&](int a, int b) {
      const auto it = s.geometry.source_edge.find({std::min(a, b), std::max(a, b)});
      return it == s.geometry.source_edge.end() ? std::array<int, 2>{std::min(a, b), std::max(a, b)} : it->second;
    };
    const auto edges = mesh::edge_counts(clean_triangles(c, nullptr));
    std::set<std::array<int, 2>> chosen;
    for (const auto& [edge, count] : edges) {
      (void)count;
      const auto [a, b] = source_of(edge.first, edge.second);
      if (excluded.count(a) || excluded.count(b)) continue;
      if (insertion.count(a) && insertion.count(b)) continue;
      if (std::abs((m.rest[b] - m.rest[a]).normalized().dot(axis)) >= cos_max) chosen.insert({a, b});
    }
    for (const auto& [edge, count] : edges) {
      (void)count;
      if (!chosen.count(source_of(edge.first, edge.second))) continue;
      auto [a, b] = edge;
      if (axis.dot(m.rest[a]) < axis.dot(m.rest[b])) std::swap(a, b);   // a is the upper end
      ends.emplace(std::array<int, 2>{a, b}, std::pair{fs.k_muscle, insertion.count(a) || insertion.count(b)});
    }
  }
  if (ends.empty()) fail("fibres: the scene asks for fibres but none were found (check fibres.generate)");
  for (const auto& [e, value] : ends) {
    m.fibres.ends.push_back(e);
    m.fibres.k.push_back(value.first);
    m.fibres.scale.push_back(1);
    m.fibres.rest_length.push_back((m.rest[e[0]] - m.rest[e[1]]).norm());
    m.fibres.foot.push_back(value.second);
    m.fibre_chains += value.second;
  }
  if (m.fibre_chains == 0) fail("fibres.generate: no fibre starts at the insertion, so the apposition zone has no length");
  // each fibre's share of the muscular surfaces' area (for k = T a / ℓ², and for ΔL)
  std::vector<Tri> muscle;
  for (const auto& mat : s.materials)
    if (mat.kind == Kind::Muscular)
      for (const Tri& t : clean_triangles(index.named(mat.component, "materials." + mat.component), nullptr)) muscle.push_back(t);
  mesh::drop_degenerate_and_duplicate(muscle);
  m.fibres.area = fibre_areas(m.rest, muscle, m.fibres.ends);
  if (physical) {
    for (size_t f = 0; f < m.fibres.size(); ++f) {
      const auto [i, j] = m.fibres.ends[f];
      if (!(m.fibres.area[f] > 0))
        fail("fibres: the fibre between particle ids ", m.ids[i], " and ", m.ids[j], " is no edge of a muscular surface, so it "
             "stands for no area of muscle (active_tension needs fibres along the muscle's triangle edges)");
      m.fibres.k[f] = fibre_stiffness(*fs.active_tension, m.fibres.area[f], m.fibres.rest_length[f]);
    }
  }
  for (size_t i = 0; i < fs.activation_scale.size(); ++i) {
    const auto& sc = fs.activation_scale[i];
    const std::string where = "fibres.activation_scale[" + std::to_string(i) + "]";
    if (!(sc.factor >= 0 && sc.factor <= 1)) fail(where, ".factor: ", sc.factor, " is not in [0, 1]");
    const auto sel = resolve(index, sc.where, where);
    if (sel.empty()) fail(where, ": selects no particle");
    const std::set<int> chosen(sel.begin(), sel.end());
    for (size_t f = 0; f < m.fibres.size(); ++f)
      if (chosen.count(m.fibres.ends[f][0]) || chosen.count(m.fibres.ends[f][1])) m.fibres.scale[f] *= sc.factor;
  }
}

}  // namespace phrenic::sim::detail
