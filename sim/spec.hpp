// The scene spec: a plain description of what to simulate, with every default filled in.
//
// The spec is what a scene file (pipeline/scene.cpp) or a test produces; compile() (model.hpp)
// validates it and turns it into an immutable Model. The sim library knows nothing of files:
// the geometry arrives here already in memory.
#pragma once
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <limits>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace phrenic::sim {

using Vec3 = Eigen::Vector3d;
constexpr double kInf = std::numeric_limits<double>::infinity();

// Particles and the named components that group them (a PML model's regions and facets).
struct GeometrySpec {
  struct Component {
    std::string name;
    std::vector<int> particles;                  // indices into positions
    std::vector<std::array<int, 3>> triangles;   // indices into positions
    std::vector<std::array<int, 2>> segments;    // polylines, as segments
  };
  std::vector<Vec3> positions;   // rest positions, mm
  std::vector<int> ids;          // each particle's id in its source file (PML atom index)
  std::vector<double> masses;    // g; NaN where the source gave none
  std::vector<Component> components;
  // Particles made by refinement (sim/refine.hpp): parents[p] is the edge particle p splits,
  // {-1, -1} for the source's own particles. Empty when the geometry was not refined.
  std::vector<std::array<int, 2>> parents;
  // For each edge of the refined triangles and segments, (smaller, larger) particle index: the
  // source's edge it comes from (a half of it, or a midline parallel to it). Empty when not refined.
  std::map<std::array<int, 2>, std::array<int, 2>> source_edge;
};

// A set of particles: those of the named components (all particles when no component and no id
// is named) plus the listed ids, optionally only those on a boundary edge of the components'
// triangles, kept when their rest position lies inside the box [min, max]. On a refined
// geometry the ids also pick every particle that splits an edge between two picked particles.
struct Selection {
  std::vector<std::string> components;
  std::vector<int> ids;
  bool boundary_only = false;
  Vec3 min = Vec3::Constant(-kInf);
  Vec3 max = Vec3::Constant(kInf);
};

enum class Kind { Rigid, Elastic, Muscular };

// How a component behaves. Rigid components are held where they are (skeleton).
//
// A scene states its materials one of two ways (never mixed; docs/model.md):
// - physical: bending_rigidity and surface_density, from which compile() derives each particle's
//   shape-memory stiffness and mass from its rest neighbourhood, so that the answer does not
//   depend on the mesh's resolution;
// - per particle (the paper's): k_elasticity and the geometry's masses (or particle_mass), which
//   describe one mesh.
struct MaterialSpec {
  std::string component;
  Kind kind = Kind::Elastic;
  double k_elasticity = 0;                  // g/s² (force per mm of shape-memory error)
  std::optional<double> particle_mass;      // g; overrides the masses of the geometry
  std::optional<double> bending_rigidity;   // D, N·mm
  std::optional<double> surface_density;    // ρ·thickness, g/mm²
  // physical, optional: in-plane stiffness (stretch and shear), a membrane of modulus E·t
  std::optional<double> membrane_modulus;   // Y = E·t, N/mm
  double poisson_ratio = 0.45;              // of the membrane, [0, 0.5]
};

// Multiplies k_elasticity of the selected particles (central tendon ×2, a paralysed side ×0.5).
struct StiffnessRegion {
  std::string name;
  Selection where;
  double factor = 1;
};

// A piecewise-linear function of time: held before the first and after the last point.
struct Table {
  std::vector<std::array<double, 2>> points;   // (t, value), t increasing
  double at(double t) const;
};

// Muscle fibres: linear actuators between particle pairs, F_i = A(t) s k (P_j − P_i). k is
// given per fibre (k_muscle, the paper's) or derived from the muscle's maximal active tension per
// unit width (active_tension, physical: k = T a / ℓ², a the fibre's share of the muscle's area,
// ℓ its rest length).
struct FibreSpec {
  double k_muscle = 0;                        // g/s²
  std::optional<double> active_tension;       // T, N/mm
  std::vector<std::array<int, 2>> pairs;      // explicit pairs, by particle id: (moving i, target j)
  // The explicit pairs with an end here start the apposition zone's chains (ΔL); without it each
  // pair is a chain of its own.
  std::optional<Selection> insertion;
  // Generated fibres: every edge of `component`'s triangles whose rest direction lies within
  // max_angle_deg of `axis` and that does not have both ends in `insertion` (chains of such
  // edges run up from the insertion); the first end of each fibre is its upper end along axis.
  // Edges with an end in `exclude` are skipped.
  struct Generator {
    std::string component;
    Vec3 axis = Vec3::UnitY();
    double max_angle_deg = 30;
    Selection insertion;
    std::optional<Selection> exclude;
  };
  std::optional<Generator> generate;
  // Scales the activation of the fibres with a particle in the selection (0 = inactive).
  struct Scale {
    Selection where;
    double factor = 1;
  };
  std::vector<Scale> activation_scale;
};

// A closed surface: the union of the named components' triangles, each boundary loop closed by a
// fan to the particle cap_apex when given, or (cap_plane) an open surface closed by walls
// parallel to the superior axis from its rim up to the plane through a particle, and that plane.
// Constrained ones keep their volume exactly.
struct VolumeSpec {
  std::string name;
  std::vector<std::string> components;
  std::optional<int> cap_apex;         // particle id
  std::optional<int> cap_plane;        // particle id; the plane is normal to measures.superior
  bool constrained = false;
  std::optional<Table> rest_scale;     // volume control: V0(t) = V0 · rest_scale(t)
  // Unconstrained volumes may hold a pressure that acts on their surface, f_i = p ∂V/∂x_i:
  // p = pressure · A(t) − elastance (V − V0), an inspiratory pressure that follows the activation
  // (pleural pressure from the rib-cage muscles: negative) and an elastic cavity's resistance.
  double pressure = 0;                 // Pa (g mm⁻¹ s⁻²)
  double elastance = 0;                // Pa per mm³ (g mm⁻⁴ s⁻²)
};

// Boundary conditions with LML semantics. Displacement: each axis is free, or imposed as
// value(t) · direction[axis] (a held axis has direction 0). Force: value(t) · direction on each
// selected particle. Acceleration: value(t) · direction on each selected particle.
struct BoundarySpec {
  enum class Type { Displacement, Force, Acceleration } type = Type::Displacement;
  std::string name;
  Selection where;
  std::array<bool, 3> imposed = {true, true, true};   // Displacement: which axes are set
  Vec3 direction = Vec3::Zero();
  std::optional<int> toward;                            // Force: points at this particle id
  Table value{{{0.0, 1.0}}};
  // Displacement, held on every axis: a hinge (the held particles' shape memory is left out, so
  // the surface turns freely about them: a simply supported edge) or a clamp (it is kept and
  // resists the surface's turning next to them).
  bool clamped = false;
};

// A(t) ∈ [0, 1]. The paper's profile: linear rise over rise_s, fast decrease to fast_fall_to
// over fast_fall_s, then normal decrease to 0 over slow_fall_s. Or a table.
struct ActivationSpec {
  double rise_s = 2.0;
  double fast_fall_s = 0.5;
  double fast_fall_to = 0.5;
  double slow_fall_s = 2.0;
  std::optional<Table> table;
  double at(double t) const;
  double end_inspiration() const;   // time of the first maximum of A
};

// The integrator: explicit (semi-implicit Euler, sub-stepped below its stability bound),
// implicit (backward Euler, stable at any step for conservative forces), or chosen by compile:
// implicit when the explicit bound would ask for more than auto_substeps substeps and the forces
// derive from an energy (gradient reactions), explicit otherwise.
enum class IntegratorType { Auto, SemiImplicitEuler, ImplicitEuler };

struct IntegratorSpec {
  IntegratorType type = IntegratorType::Auto;
  int auto_substeps = 4;
  double time_step = 1e-3;     // s, the output step; sub-stepped when the stability bound asks
  double duration = 4.5;       // s
  double damping = 20;         // 1/s, viscous damping rate (a = F/m − damping · v)
  double safety = 0.5;         // fraction of the explicit stability bound used
  int max_substeps = 10000;    // per step; more is a compile error naming the cause
};

// Anatomical axes (unit vectors in model coordinates) and what the paper's measures use.
struct MeasureSpec {
  std::string diaphragm;              // component; empty: no ΔH, ΔR
  std::string pulmonary_volume;       // volume name; empty: no ΔV
  Vec3 superior = Vec3::UnitY();
  Vec3 left = Vec3::UnitX();
};

struct OutputSpec {
  int frame_every = 100;       // steps between .vtp frames; 0 writes none
  int monitor_every = 10;      // steps between monitors.csv rows
};

// How shape memory's reaction reaches the neighbours (sim/shape_memory.hpp): shared equally
// (the paper's model) or as the gradient of its energy (conservative).
enum class Reactions { Equal, Gradient };

struct SceneSpec {
  std::string name;
  GeometrySpec geometry;
  std::vector<MaterialSpec> materials;
  Reactions reactions = Reactions::Equal;
  std::vector<StiffnessRegion> stiffness;
  std::optional<FibreSpec> fibres;
  std::vector<VolumeSpec> volumes;
  std::vector<BoundarySpec> boundaries;
  Vec3 gravity = Vec3::Zero();        // mm/s²
  ActivationSpec activation;
  IntegratorSpec integrator;
  MeasureSpec measures;
  OutputSpec output;
};

}  // namespace phrenic::sim
