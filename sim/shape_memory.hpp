// Elasticity as local shape memory (paper §1.3, Fig. 3).
//
// For a particle P with neighbours Q_1..Q_m: G is their centre, n the unit vector area of the
// polygon Q_1..Q_m (the neighbourhood's normal, oriented by the neighbours' order), t1 the unit
// tangent part of Q_r − G (r, the reference neighbour, is chosen at rest: the first neighbour
// not along n), t2 = n × t1. At rest P − G = (local[0] t1 + local[1] t2 + local[2] n), that is
// γ0 (sin α0 cos β0, sin α0 sin β0, cos α0). The target P_minE = G + the same combination of the
// current frame: equal to P at rest and unchanged by rigid motions.
//
// The force k (P_minE − P) acts on P. Its reaction on the neighbours is, by the scene's choice:
// - Equal (the paper's model): −F/m on each, which conserves momentum but is not the gradient
//   of an energy: M⁻¹∂F/∂x is not symmetric, and on the trunk it has complex and small positive
//   real eigenvalues, modes that grow at rest unless damped (compile checks, sim/stability.hpp);
// - Gradient: −(∂P_minE/∂Q_j)ᵀ F on neighbour j, so that the forces are minus the gradient of
//   E = ½ k |P − P_minE|²: momentum and angular momentum are conserved and the rest shape is a
//   stable equilibrium. This version resists less the sliding of a surface along itself.
//
// Fallback (one or two neighbours, collinear neighbours, a frame that degenerates while
// running): distance memory, P_minE = G + γ0 (P − G)/|P − G|, which keeps |P − G| = γ0; its
// energy ½ k (|P − G| − γ0)² makes the reactions the equal shares −F/m.
#pragma once
#include "sim/spec.hpp"

namespace phrenic::sim {

struct LocalFrame {
  Vec3 g, t1, t2, n;
  Vec3 r;                    // Q_ref − G
  double area_norm = 0;      // |vector area|
  double tangent_norm = 0;   // |tangent part of r|
};

// Builds the frame of neighbours q[0..m); false when it degenerates (fewer than three
// neighbours, a vanishing vector area or a reference neighbour along the normal).
bool neighbourhood_frame(const Vec3* const* q, int m, int ref, LocalFrame& frame);

// Centre of the neighbours.
Vec3 neighbourhood_centre(const Vec3* const* q, int m);

// Picks the reference neighbour at rest: the first whose offset from G is not along n.
int choose_reference(const Vec3* const* q, int m);

// P_minE from a frame and the rest local coordinates.
inline Vec3 shape_target(const LocalFrame& f, const Vec3& local) {
  return f.g + local[0] * f.t1 + local[1] * f.t2 + local[2] * f.n;
}

// reaction[j] = −(∂P_minE/∂Q_j)ᵀ force, for the frame f of neighbours q[0..m) (reverse-mode
// derivative of G, n, t1 and t2).
void frame_reactions(const Vec3* const* q, int m, int ref, const LocalFrame& f, const Vec3& local,
                     const Vec3& force, Vec3* reaction);

// The distance-memory target; P itself when P sits on G.
Vec3 distance_target(const Vec3& g, const Vec3& p, double gamma0);

}  // namespace phrenic::sim
