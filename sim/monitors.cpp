#include "sim/monitors.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include "sim/geometry.hpp"
#include "sim/step.hpp"
#include "sim/volume.hpp"

namespace phrenic::sim {

namespace {

struct Shape {
  double volume = 0, fibre_length = 0, height = -kInf, height_left = -kInf, height_right = -kInf;
  double width = 0;
};

// Is the rest position on the left of the diaphragm's rest centroid?
bool on_left(const Model& m, const Vec3& rest, const Vec3& centre) {
  return m.measures.left.dot(rest - centre) > 0;
}

// The quantities the measures compare, for positions x.
Shape shape_of(const Model& m, const std::vector<Vec3>& x) {
  Shape s;
  if (m.pulmonary >= 0) {
    s.volume = volume_of(m, m.volumes[m.pulmonary], x);
  }
  s.fibre_length = apposition_length(m, x);
  if (m.diaphragm.empty()) return s;
  Vec3 centre = Vec3::Zero();
  for (int p : m.diaphragm) centre += m.rest[p];
  centre /= double(m.diaphragm.size());
  double lo = kInf, hi = -kInf;
  for (int p : m.diaphragm) {
    const double h = m.measures.superior.dot(x[p]);
    s.height = std::max(s.height, h);
    if (on_left(m, m.rest[p], centre)) s.height_left = std::max(s.height_left, h);
    else s.height_right = std::max(s.height_right, h);
    const double w = m.measures.left.dot(x[p]);
    lo = std::min(lo, w);
    hi = std::max(hi, w);
  }
  s.width = hi > lo ? hi - lo : 0;
  return s;
}

// b − a, or 0 when either is undefined (no NaN reaches an output).
double change(double a, double b) { return std::isfinite(a) && std::isfinite(b) ? b - a : 0; }

// The point where segment p → q crosses the level where d (linear along it) is 0; dp, dq of
// opposite signs or one of them 0.
Vec3 crossing(const Vec3& p, const Vec3& q, double dp, double dq) {
  return dp == dq ? p : Vec3(p + (q - p) * (dp / (dp - dq)));
}

}  // namespace

DomeShape dome_shape(const std::vector<Vec3>& x, const std::vector<std::array<int, 3>>& triangles,
                     const DomeTop& top, const DomeFrame& f) {
  DomeShape d;
  if (triangles.empty()) return d;
  const Vec3& s = f.superior;
  const Vec3& l = f.left;
  const Vec3 a = l.cross(s).normalized();
  auto side = [&](const Vec3& p) { return l.dot(p) - f.midline; };   // > 0: left
  auto keep_max = [](double& m, double v) { m = std::isfinite(m) ? std::max(m, v) : v; };

  // The apexes: the surface's highest points, whole and on each side of the midline plane (a
  // side's highest point is a vertex or where an edge crosses the midline).
  const auto edges = mesh::edge_counts(triangles);
  std::set<int> used;
  for (const auto& t : triangles) used.insert(t.begin(), t.end());
  for (int v : used) {
    const double h = s.dot(x[v]), u = side(x[v]);
    keep_max(d.apex, h);
    if (u >= 0) keep_max(d.apex_left, h);
    if (u <= 0) keep_max(d.apex_right, h);
  }
  for (const auto& [e, count] : edges) {
    (void)count;
    const double ui = side(x[e.first]), uj = side(x[e.second]);
    if (ui * uj < 0) {
      const double h = s.dot(crossing(x[e.first], x[e.second], ui, uj));
      keep_max(d.apex_left, h);
      keep_max(d.apex_right, h);
    }
  }

  // The top of the apposition zone: its weighted mean height, whole and each side's.
  double w = 0, wl = 0, wr = 0, h = 0, hl = 0, hr = 0;
  auto top_side = [&](size_t i) {
    if (i < top.sides.size()) return double(top.sides[i]);
    return side(x[top.vertices[i]]);
  };
  for (size_t i = 0; i < top.vertices.size(); ++i) {
    const Vec3& p = x[top.vertices[i]];
    const double wi = top.weights[i], hi = s.dot(p), u = top_side(i);
    w += wi;
    h += wi * hi;
    if (u > 0) wl += wi, hl += wi * hi;
    if (u < 0) wr += wi, hr += wi * hi;
  }
  if (w > 0) d.top = h / w;
  if (wl > 0) d.top_left = hl / wl;
  if (wr > 0) d.top_right = hr / wr;

  // The rim (edges used once): its mean height along its length.
  double length = 0, rim = 0;
  for (const auto& [e, count] : edges) {
    if (count != 1) continue;
    const double le = (x[e.first] - x[e.second]).norm();
    length += le;
    rim += le * s.dot(x[e.first] + x[e.second]) / 2;
  }
  if (length > 0) d.rim = rim / length;
  d.height = d.apex - d.top;
  d.height_left = d.apex_left - d.top_left;
  d.height_right = d.apex_right - d.top_right;
  d.height_insertion = d.apex - d.rim;

  // The coronal section a·x = coronal: its points (where edges cross it, and the vertices on it),
  // and where its pieces cross the midline.
  auto depth = [&](const Vec3& p) { return a.dot(p) - f.coronal; };
  std::vector<Vec3> section;
  for (const auto& t : triangles) {
    std::vector<Vec3> pts;
    for (int k = 0; k < 3; ++k) {
      const Vec3 &p = x[t[k]], &q = x[t[(k + 1) % 3]];
      const double dp = depth(p), dq = depth(q);
      if (dp == 0) pts.push_back(p);
      if (dp * dq < 0) pts.push_back(crossing(p, q, dp, dq));
    }
    for (size_t i = 0; i < pts.size(); ++i) {
      section.push_back(pts[i]);
      for (size_t j = i + 1; j < pts.size(); ++j) {
        const double ui = side(pts[i]), uj = side(pts[j]);
        if (ui * uj < 0) section.push_back(crossing(pts[i], pts[j], ui, uj));
      }
    }
  }
  if (section.empty()) return d;
  double lo = kInf, hi = -kInf;
  for (const Vec3& p : section) lo = std::min(lo, l.dot(p)), hi = std::max(hi, l.dot(p));
  d.width_coronal = hi - lo;
  // the rim's crossings: the lateral insertions in the section
  lo = kInf, hi = -kInf;
  for (const auto& [e, count] : edges) {
    if (count != 1) continue;
    const Vec3 &p = x[e.first], &q = x[e.second];
    const double dp = depth(p), dq = depth(q);
    if (dp * dq > 0 || (dp == 0 && dq == 0)) continue;
    const double u = l.dot(crossing(p, q, dp, dq));
    lo = std::min(lo, u), hi = std::max(hi, u);
  }
  if (hi > lo) d.width_insertion = hi - lo;

  // The costophrenic points: where each side's top crosses the section.
  auto costophrenic = [&](double sign, Vec3& c) {
    int above = -1, below = -1;   // the side's nearest tops with depth >= 0 and <= 0
    for (size_t i = 0; i < top.vertices.size(); ++i) {
      const int v = top.vertices[i];
      if (!(sign * top_side(i) > 0)) continue;
      const double dv = depth(x[v]);
      if (dv >= 0 && (above < 0 || dv < depth(x[above]))) above = v;
      if (dv <= 0 && (below < 0 || dv > depth(x[below]))) below = v;
    }
    if (above < 0 && below < 0) return false;
    if (above < 0) c = x[below];
    else if (below < 0) c = x[above];
    else c = crossing(x[above], x[below], depth(x[above]), depth(x[below]));
    return true;
  };
  Vec3 cl, cr;
  if (!costophrenic(1, cl) || !costophrenic(-1, cr)) return d;
  const double ll = l.dot(cl), lr = l.dot(cr);
  if (!(ll > lr)) return d;
  d.width_apposition = ll - lr;
  // heights above the line joining them, in the section's (l, s) coordinates
  const double sl = s.dot(cl), sr = s.dot(cr);
  for (const Vec3& p : section) {
    const double u = l.dot(p), above_line = s.dot(p) - (sr + (sl - sr) * (u - lr) / (ll - lr));
    keep_max(d.coronal_height, above_line);
    if (side(p) >= 0) keep_max(d.coronal_height_left, above_line);
    if (side(p) <= 0) keep_max(d.coronal_height_right, above_line);
  }
  return d;
}

DomeTop apposition_top(const Model& m) {
  const auto& f = m.fibres;
  const Vec3& s = m.measures.superior;
  // each fibre's ends, upper first (superior·x at rest)
  std::vector<std::array<int, 2>> ends(f.size());
  std::set<int> lower;
  bool areas = false;
  for (size_t e = 0; e < f.size(); ++e) {
    auto [i, j] = f.ends[e];
    if (s.dot(m.rest[i]) < s.dot(m.rest[j])) std::swap(i, j);
    ends[e] = {i, j};
    lower.insert(j);
    areas = areas || (e < f.area.size() && f.area[e] > 0);
  }
  std::map<int, double> width;
  for (size_t e = 0; e < f.size(); ++e) {
    if (lower.count(ends[e][0])) continue;   // the chain goes on above it
    const double we = areas ? (e < f.area.size() ? f.area[e] : 0) / f.rest_length[e] : 1;
    if (we > 0) width[ends[e][0]] += we;
  }
  DomeTop top;
  for (const auto& [v, we] : width) {
    top.vertices.push_back(v);
    top.weights.push_back(we);
  }
  return top;
}

double apposition_length(const Model& m, const std::vector<Vec3>& x) {
  const auto& f = m.fibres;
  double area = 0, stretch = 0, width = 0, total = 0;
  for (size_t e = 0; e < f.size(); ++e) {
    const double length = (x[f.ends[e][0]] - x[f.ends[e][1]]).norm();
    total += length;
    area += f.area[e];
    stretch += f.area[e] * length / f.rest_length[e];
    if (f.foot[e]) width += f.area[e] / f.rest_length[e];
  }
  if (width > 0) return area / width * (stretch / area);   // L0 · the mean stretch
  return m.fibre_chains > 0 ? total / m.fibre_chains : 0;  // fibres on no triangle: the mean chain
}

MeasureBaseline measure_baseline(const Model& m) {
  const Shape s = shape_of(m, m.rest);
  MeasureBaseline b{s.volume, s.fibre_length, s.height, s.height_left, s.height_right, s.width, {}, {}, {}, {}};
  if (m.diaphragm.empty()) return b;
  std::vector<char> in(m.n, 0);
  for (int p : m.diaphragm) in[p] = 1;
  for (const auto& t : m.surface)
    if (in[t[0]] && in[t[1]] && in[t[2]]) b.dome_triangles.push_back(t);
  if (b.dome_triangles.empty()) return b;
  b.dome_top = apposition_top(m);
  // the frame at rest: the coronal section through the surface's centroid (area-weighted), the
  // midline halfway across
  DomeFrame& f = b.dome_frame;
  f.superior = m.measures.superior;
  f.left = m.measures.left;
  const Vec3 a = f.left.cross(f.superior).normalized();
  double lo = kInf, hi = -kInf, area = 0;
  Vec3 centroid = Vec3::Zero();
  for (const auto& t : b.dome_triangles) {
    const Vec3 &p = m.rest[t[0]], &q = m.rest[t[1]], &r = m.rest[t[2]];
    const double at = (q - p).cross(r - p).norm() / 2;
    area += at;
    centroid += at * (p + q + r) / 3;
    for (int v : t) {
      lo = std::min(lo, f.left.dot(m.rest[v]));
      hi = std::max(hi, f.left.dot(m.rest[v]));
    }
  }
  f.coronal = area > 0 ? a.dot(centroid / area) : 0;
  f.midline = (lo + hi) / 2;
  for (int v : b.dome_top.vertices) {
    const double u = f.left.dot(m.rest[v]) - f.midline;
    b.dome_top.sides.push_back(u > 0 ? 1 : u < 0 ? -1 : 0);
  }
  b.dome = dome_shape(m.rest, b.dome_triangles, b.dome_top, f);
  return b;
}

Sample sample(const Model& m, const State& st, const MeasureBaseline& b) {
  Sample out;
  out.t = st.t;
  out.activation = m.activation.at(st.t);
  out.kinetic_energy = kinetic_energy(m, st.v);
  for (int p : m.active) out.max_displacement = std::max(out.max_displacement, (st.x[p] - m.rest[p]).norm());
  for (const auto& v : m.volumes) out.volumes.push_back(volume_of(m, v, st.x));
  const Shape s = shape_of(m, st.x);
  Measures& ms = out.measures;
  if (m.pulmonary >= 0) {
    ms.delta_V_ml = (s.volume - b.volume) / 1000;
    ms.delta_V_percent = 100 * (s.volume - b.volume) / b.volume;
  }
  if (m.fibres.size()) ms.delta_L_mm = b.fibre_length - s.fibre_length;
  if (!m.diaphragm.empty()) {
    ms.delta_H_mm = b.height - s.height;
    ms.delta_H_left_mm = std::isfinite(b.height_left) ? b.height_left - s.height_left : 0;
    ms.delta_H_right_mm = std::isfinite(b.height_right) ? b.height_right - s.height_right : 0;
    ms.delta_R_mm = s.width - b.width;
  }
  if (!b.dome_triangles.empty()) {
    const DomeShape& r = b.dome;
    const DomeShape d = dome_shape(st.x, b.dome_triangles, b.dome_top, b.dome_frame);
    ms.delta_H_dome_mm = change(d.height, r.height);
    ms.delta_H_dome_left_mm = change(d.height_left, r.height_left);
    ms.delta_H_dome_right_mm = change(d.height_right, r.height_right);
    ms.delta_H_insertion_mm = change(d.height_insertion, r.height_insertion);
    ms.delta_H_coronal_mm = change(d.coronal_height, r.coronal_height);
    ms.delta_H_coronal_left_mm = change(d.coronal_height_left, r.coronal_height_left);
    ms.delta_H_coronal_right_mm = change(d.coronal_height_right, r.coronal_height_right);
    ms.delta_R_apposition_mm = change(r.width_apposition, d.width_apposition);
    ms.delta_R_insertion_mm = change(r.width_insertion, d.width_insertion);
    ms.delta_R_coronal_mm = change(r.width_coronal, d.width_coronal);
  }
  return out;
}

}  // namespace phrenic::sim
