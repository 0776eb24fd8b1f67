#include "registration/slices.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>
#include <stdexcept>

#include "mesh/topology.hpp"
#include "registration/distance.hpp"

namespace phrenic::registration {
namespace {

using Eigen::Vector3d;

void check(const SliceOptions& o) {
  std::ostringstream why;
  if (!(o.flat_angle_deg > 0 && o.flat_angle_deg < 45)) why << "flat_angle_deg = " << o.flat_angle_deg << ", expected in (0, 45)";
  else if (!(o.min_terrace_share > 0 && o.min_terrace_share <= 1)) why << "min_terrace_share = " << o.min_terrace_share << ", expected in (0, 1]";
  else if (o.min_levels < 2) why << "min_levels = " << o.min_levels << ", expected >= 2";
  else if (!(o.spacing_tolerance > 0 && o.spacing_tolerance < 0.5)) why << "spacing_tolerance = " << o.spacing_tolerance << ", expected in (0, 0.5)";
  else if (!(o.contour_step_mm > 0) || !std::isfinite(o.contour_step_mm)) why << "contour_step_mm = " << o.contour_step_mm << ", expected a finite value > 0";
  if (!why.str().empty()) throw std::invalid_argument("slice detection: " + why.str());
}

struct Face {
  Vector3d normal;     // unit
  Vector3d centroid;
  double area = 0;
  double longest_edge = 0;
};

std::vector<Face> faces_of(const io::Surface& s) {
  std::vector<Face> faces;
  faces.reserve(s.triangles.size());
  for (std::size_t k = 0; k < s.triangles.size(); ++k) {
    const auto& t = s.triangles[k];
    for (int c : t)
      if (c < 0 || c >= int(s.vertices.size()))
        throw std::invalid_argument("slice detection: triangle " + std::to_string(k) + " refers to vertex " + std::to_string(c) +
                                    " of " + std::to_string(s.vertices.size()));
    const Vector3d &a = s.vertices[t[0]], &b = s.vertices[t[1]], &c = s.vertices[t[2]];
    const Vector3d n = (b - a).cross(c - a);
    Face f;
    f.area = 0.5 * n.norm();
    f.normal = f.area > 0 ? Vector3d(n.normalized()) : Vector3d::Zero();
    f.centroid = (a + b + c) / 3;
    f.longest_edge = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()});
    faces.push_back(f);
  }
  return faces;
}

// n or −n: the one whose largest component is positive (the same stack, the same direction).
Vector3d canonical(const Vector3d& n) {
  Eigen::Index largest = 0;
  n.cwiseAbs().maxCoeff(&largest);
  return n[largest] < 0 ? Vector3d(-n) : n;
}

// The faces within `min_cos` of ±d.
std::vector<int> terraces_along(const std::vector<Face>& faces, const Vector3d& d, double min_cos) {
  std::vector<int> flat;
  for (std::size_t t = 0; t < faces.size(); ++t)
    if (faces[t].area > 0 && std::abs(faces[t].normal.dot(d)) >= min_cos) flat.push_back(int(t));
  return flat;
}

// Heights (height, area) merged where consecutive ones lie within `tolerance`: the
// area-weighted height and the area of each group, ascending.
std::vector<std::pair<double, double>> group_heights(std::vector<std::pair<double, double>> by_height, double tolerance) {
  std::sort(by_height.begin(), by_height.end());
  std::vector<std::pair<double, double>> groups;   // (height, area)
  double sum_h = 0, sum_a = 0, last = 0;
  for (const auto& [h, a] : by_height) {
    if (sum_a > 0 && h - last > tolerance) {
      groups.push_back({sum_h / sum_a, sum_a});
      sum_h = sum_a = 0;
    }
    sum_h += a * h;
    sum_a += a;
    last = h;
  }
  if (sum_a > 0) groups.push_back({sum_h / sum_a, sum_a});
  return groups;
}

// The planes first + j spacing (0 <= j < planes) that heights from lo to hi may cross: [j0, j1].
std::pair<int, int> planes_between(double lo, double hi, double first, double spacing, int planes) {
  return {std::max(0, int(std::ceil((lo - first) / spacing))), std::min(planes - 1, int(std::floor((hi - first) / spacing)))};
}

// Where triangle (a, b, c), with heights h above a plane, crosses it: false when it does not.
bool cut(const std::array<Vector3d, 3>& x, const std::array<double, 3>& h, Vector3d& from, Vector3d& to) {
  Vector3d ends[2];
  int found = 0;
  for (int k = 0; k < 3 && found < 2; ++k) {
    const double ha = h[k], hb = h[(k + 1) % 3];
    if ((ha < 0) == (hb < 0)) continue;   // a vertex on the plane counts as above it
    ends[found++] = x[k] + (x[(k + 1) % 3] - x[k]) * (ha / (ha - hb));
  }
  if (found < 2) return false;
  from = ends[0];
  to = ends[1];
  return true;
}

// The stack along (about) d: its terraces, levels, spacing, contours and rim crossings (on
// `boundary`, the surface's boundary edges), or found = false and why not.
SliceStack stack_along(const io::Surface& surface, const std::vector<Face>& faces, const std::vector<std::array<int, 3>>& boundary,
                       Vector3d d, const SliceOptions& o) {
  SliceStack stack;
  const auto not_found = [&](const std::string& why) {
    stack.found = false;
    stack.why_not = why;
    stack.contour.clear();
    return stack;
  };
  const double min_cos = std::cos(o.flat_angle_deg * M_PI / 180);
  std::vector<int> flat = terraces_along(faces, d, min_cos);
  stack.flat_angle_deg = o.flat_angle_deg;
  Vector3d mean = Vector3d::Zero();
  for (int t : flat) mean += faces[t].area * (faces[t].normal.dot(d) < 0 ? -1.0 : 1.0) * faces[t].normal;
  if (mean.norm() > 0) d = canonical(mean.normalized());
  flat = terraces_along(faces, d, min_cos);
  stack.direction = d;
  double flat_area = 0, footprint = 0;
  for (const Face& f : faces) footprint += f.area * std::abs(f.normal.dot(d));
  std::vector<double> edges;
  std::vector<std::pair<double, double>> by_height;
  for (int t : flat) {
    flat_area += faces[t].area;
    edges.push_back(faces[t].longest_edge);
    by_height.push_back({d.dot(faces[t].centroid), faces[t].area});
  }
  stack.terrace_share = footprint > 0 ? flat_area / footprint : 0.0;
  if (stack.terrace_share < o.min_terrace_share) {
    std::ostringstream why;
    why << "terraces (normals within " << o.flat_angle_deg << " degrees of one direction) cover " << 100 * stack.terrace_share
        << " % of the surface's footprint along it, not " << 100 * o.min_terrace_share << " %";
    return not_found(why.str());
  }

  // Terrace heights: one terrace's triangles lie within its tilt over one triangle of each other.
  std::nth_element(edges.begin(), edges.begin() + edges.size() / 2, edges.end());
  double low = d.dot(surface.vertices.front()), high = low;
  for (const auto& x : surface.vertices) low = std::min(low, d.dot(x)), high = std::max(high, d.dot(x));
  const double tolerance = edges[edges.size() / 2] * std::sin(o.flat_angle_deg * M_PI / 180) + 1e-9 * (high - low);
  // Groups of a tiny share of the terraces are specks of flatness, not slices, unless they sit on
  // the spacing the others give (a small top terrace); many specks left mean the terraces do not
  // sit at a few heights.
  std::vector<std::pair<double, double>> specks;
  for (const auto& [h, a] : group_heights(by_height, tolerance)) {
    if (a >= 0.002 * flat_area) stack.levels.push_back(h);
    else specks.push_back({h, a});
  }
  if (int(stack.levels.size()) < o.min_levels)
    return not_found("the terraces lie at " + std::to_string(stack.levels.size()) + " heights, not " +
                     std::to_string(o.min_levels) + " or more");

  // One spacing: every gap a multiple of the smallest, then the spacing fitted to all of them.
  double smallest = stack.levels[1] - stack.levels[0];
  for (std::size_t k = 1; k < stack.levels.size(); ++k) smallest = std::min(smallest, stack.levels[k] - stack.levels[k - 1]);
  double gaps = 0, steps = 0;
  for (std::size_t k = 1; k < stack.levels.size(); ++k) {
    const double gap = stack.levels[k] - stack.levels[k - 1];
    gaps += gap;
    steps += std::round(gap / smallest);
  }
  stack.spacing_mm = gaps / steps;
  for (std::size_t k = 1; k < stack.levels.size(); ++k) {
    const double gap = stack.levels[k] - stack.levels[k - 1];
    if (std::abs(gap - std::round(gap / stack.spacing_mm) * stack.spacing_mm) > o.spacing_tolerance * stack.spacing_mm) {
      std::ostringstream why;
      why << "the terraces are not evenly spaced: a gap of " << gap << " mm against a spacing of " << stack.spacing_mm << " mm";
      return not_found(why.str());
    }
  }
  double speck_area = 0;
  const double base = stack.levels.front();
  for (const auto& speck : specks) {
    const double h = speck.first, a = speck.second;   // (no structured binding: a lambda uses h)
    const double steps_from_base = std::round((h - base) / stack.spacing_mm);
    const bool on_grid = std::abs(h - base - steps_from_base * stack.spacing_mm) <= o.spacing_tolerance * stack.spacing_mm;
    const bool known = std::any_of(stack.levels.begin(), stack.levels.end(),
                                   [&](double l) { return std::abs(l - h) <= o.spacing_tolerance * stack.spacing_mm; });
    if (on_grid && !known) stack.levels.push_back(h);
    else if (!on_grid) speck_area += a;
  }
  std::sort(stack.levels.begin(), stack.levels.end());
  if (speck_area > 0.05 * flat_area) return not_found("the flat triangles lie at scattered heights");

  // The contours: every triangle cut by the planes between the slices (halfway between the levels
  // of the regular grid the terraces sit on, from the lowest to the highest).
  const double first = stack.levels.front() + 0.5 * stack.spacing_mm;
  const int planes = int(std::lround((stack.levels.back() - stack.levels.front()) / stack.spacing_mm));
  for (std::size_t t = 0; t < surface.triangles.size(); ++t) {
    if (!(faces[t].area > 0)) continue;
    const std::array<Vector3d, 3> x = {surface.vertices[surface.triangles[t][0]], surface.vertices[surface.triangles[t][1]],
                                       surface.vertices[surface.triangles[t][2]]};
    const double lo = std::min({d.dot(x[0]), d.dot(x[1]), d.dot(x[2])}), hi = std::max({d.dot(x[0]), d.dot(x[1]), d.dot(x[2])});
    const auto [j0, j1] = planes_between(lo, hi, first, stack.spacing_mm, planes);
    for (int j = j0; j <= j1; ++j) {
      const double plane = first + j * stack.spacing_mm;
      Vector3d from, to;
      if (!cut(x, {d.dot(x[0]) - plane, d.dot(x[1]) - plane, d.dot(x[2]) - plane}, from, to)) continue;
      const double length = (to - from).norm();
      if (!(length > 0)) continue;
      const int pieces = int(std::ceil(length / o.contour_step_mm));
      for (int k = 0; k < pieces; ++k)
        stack.contour.push_back({from + (to - from) * ((k + 0.5) / pieces), faces[t].normal, length / pieces});
    }
  }
  if (stack.contour.empty()) return not_found("no riser crosses the planes between the terraces");
  // The rim crossings: every boundary edge cut by the same planes.
  for (const auto& edge : boundary) {
    const Vector3d &a = surface.vertices[edge[0]], &b = surface.vertices[edge[1]];
    const double ha = d.dot(a), hb = d.dot(b);
    const auto [j0, j1] = planes_between(std::min(ha, hb), std::max(ha, hb), first, stack.spacing_mm, planes);
    for (int j = j0; j <= j1; ++j) {
      const double plane = first + j * stack.spacing_mm;
      if ((ha < plane) != (hb < plane)) stack.rim_crossings.push_back(a + (b - a) * ((plane - ha) / (hb - ha)));
    }
  }
  stack.found = true;
  return stack;
}

}  // namespace

SliceStack detect_slices(const io::Surface& surface, const SliceOptions& o) {
  check(o);
  const std::vector<Face> faces = faces_of(surface);
  double total_area = 0;
  for (const Face& f : faces) total_area += f.area;
  if (!(total_area > 0)) {
    SliceStack none;
    none.why_not = "the surface has no area";
    return none;
  }
  // Candidate directions: the heaviest bins of the normals (up to sign, 0.6° bins), at most three
  // 10° or more apart. The terraces are one bin; a steep organ's risers may outweigh them, and a
  // voxel surface's walls are bins too (stacks along the in-plane voxel size): of the stacks the
  // candidates give, the one of the thickest slices is taken.
  std::map<std::array<int, 3>, double> bins;
  for (const Face& f : faces)
    if (f.area > 0) {
      const Vector3d n = canonical(f.normal);
      bins[{int(std::lround(100 * n.x())), int(std::lround(100 * n.y())), int(std::lround(100 * n.z()))}] += f.area;
    }
  std::vector<std::pair<double, Vector3d>> by_weight;
  for (const auto& [key, area] : bins) by_weight.push_back({area, Vector3d(key[0], key[1], key[2]).normalized()});
  std::sort(by_weight.begin(), by_weight.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  std::vector<Vector3d> candidates;
  for (const auto& weighted : by_weight) {
    const Vector3d& n = weighted.second;
    if (candidates.size() == 3) break;
    if (std::all_of(candidates.begin(), candidates.end(), [&](const Vector3d& c) { return std::abs(c.dot(n)) < std::cos(10 * M_PI / 180); }))
      candidates.push_back(n);
  }
  const std::vector<std::array<int, 3>> boundary = mesh::boundary_edges(surface.triangles);
  SliceStack best = stack_along(surface, faces, boundary, candidates.front(), o);
  for (std::size_t k = 1; k < candidates.size(); ++k) {
    SliceStack other = stack_along(surface, faces, boundary, candidates[k], o);
    if (other.found && (!best.found || other.spacing_mm > best.spacing_mm)) best = std::move(other);
  }
  return best;
}

SliceStack contour_stack(const io::SliceContours& contours, const io::Surface& surface, double contour_step_mm) {
  if (!(contour_step_mm > 0)) throw std::invalid_argument("contour_stack: contour_step_mm must be > 0");
  SliceStack stack;
  stack.direction = contours.normal;
  stack.spacing_mm = contours.slice_spacing_mm;
  stack.levels = contours.heights;
  stack.flat_angle_deg = SliceOptions().flat_angle_deg;
  stack.smooth_surface = true;
  if (surface.triangles.empty() || contours.contours.empty()) {
    stack.why_not = surface.triangles.empty() ? "the surface has no triangle" : "there is no contour";
    return stack;
  }
  // each polygon in pieces of at most contour_step_mm: the point nearest the piece's middle
  for (const io::Contour& c : contours.contours) {
    const size_t n = c.points.size();
    double perimeter = 0;
    for (size_t a = 0; a < n; ++a) perimeter += (c.points[(a + 1) % n] - c.points[a]).norm();
    const int pieces = std::max(1, int(std::ceil(perimeter / contour_step_mm)));
    const double length = perimeter / pieces;
    double along = 0;
    int next = 0;   // the piece whose middle comes next
    for (size_t a = 0; a < n && next < pieces; ++a) {
      const double step = (c.points[(a + 1) % n] - c.points[a]).norm();
      while (next < pieces && along + step >= (next + 0.5) * length) {
        stack.contour.push_back({c.points[a], c.normals[a], length});
        ++next;
      }
      along += step;
    }
  }
  // kept where the surface is
  std::vector<Vector3d> points;
  for (const ContourPoint& p : stack.contour) points.push_back(p.point);
  const SurfaceDistance distance(surface);
  const std::vector<Closest> closest = distance.closest_all(points);
  std::vector<ContourPoint> kept;
  const double reach = std::max(stack.spacing_mm, 1e-9);
  for (size_t k = 0; k < closest.size(); ++k)
    if (closest[k].distance <= reach && !closest[k].on_boundary) kept.push_back(stack.contour[k]);
  stack.contour = std::move(kept);
  if (stack.contour.empty()) {
    stack.why_not = "no contour point lies on the surface";
    return stack;
  }
  // No rim crossings: the surface's own boundary is the rim, matched by the rim pairs (a staircase
  // knows its rim's height only to a slice; a smooth surface knows it everywhere). Crossings of a
  // rim that runs nearly along the slices bunch up and pull it off (on the label dome of
  // RegisterLabels: 1.67 mm mean vertex error with them, 1.12 without).
  stack.found = true;
  return stack;
}

}  // namespace phrenic::registration
