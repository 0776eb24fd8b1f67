// Volume of a closed triangle mesh and its exact projection onto a target volume.
//
// V(P) = 1/6 Σ_t (a − o)·((b − o)×(c − o)) about a reference point o near the mesh (the result
// does not depend on o for a closed mesh, but a far-away origin eats the digits). Moving every
// particle along the gradient, P_i = P̂_i + λ w_i ∂V/∂P̂_i, makes V a cubic in λ, solved exactly.
#pragma once
#include "sim/spec.hpp"
#include <array>
#include <vector>

namespace phrenic::sim {

using Triangles = std::vector<std::array<int, 3>>;

// The centroid of the triangles' corners: the reference point for volumes (the volume itself is
// mesh::signed_volume about it).
Vec3 reference_point(const std::vector<Vec3>& x, const Triangles& tris);

// Volume between an open surface and the plane s·x = top, closed by walls parallel to s from
// the surface's rim: Σ_t (top − s·centroid_t) (s·area_t), exact for flat triangles (the walls
// and the plane add nothing). The surface's orientation sets the sign.
double plane_capped_volume(const std::vector<Vec3>& x, const Triangles& tris, const Vec3& s, double top);

// scale · ∂V/∂x_i of plane_capped_volume accumulated into grad.
void plane_capped_gradient(const std::vector<Vec3>& x, const Triangles& tris, const Vec3& s,
                           double top, double scale, std::vector<Vec3>& grad);

// scale · ∂V/∂x_i accumulated into grad (sized like x, zeroed by the caller).
void volume_gradient(const std::vector<Vec3>& x, const Triangles& tris, const Vec3& origin,
                     std::vector<Vec3>& grad, double scale = 1);

// Coefficients c[k] of V(P̂ + λ g) = c0 + c1 λ + c2 λ² + c3 λ³ for a direction field g.
std::array<double, 4> volume_cubic(const std::vector<Vec3>& x, const std::vector<Vec3>& g,
                                   const Triangles& tris, const Vec3& origin);

// The real root of c0 + c1 λ + c2 λ² + c3 λ³ = 0 nearest 0; false when there is none.
bool cubic_root_nearest_zero(const std::array<double, 4>& c, double& root);

// Moves the particles of x along w_i ∂V/∂x_i so that the volume becomes target (w_i ∈ [0, 1]
// per axis: relative inverse masses, 0 on held axes). Returns false when no real root exists (the surface cannot reach
// the target along its gradient).
// `before` receives the volume before the projection.
bool project_volume(std::vector<Vec3>& x, const Triangles& tris, const std::vector<Vec3>& weights,
                    const std::vector<int>& particles, double target, std::vector<Vec3>& scratch,
                    double& before);

}  // namespace phrenic::sim
