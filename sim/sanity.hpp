// Whether a state is physically sane, beyond finite: a run whose triangles turn over or whose
// volumes collapse has failed, whatever its numbers (docs/model.md, "Physically sane").
// Faces that pass through each other need CGAL: pipeline/sanity.hpp.
#pragma once
#include <vector>

#include "sim/step.hpp"
#include "sim/volume.hpp"

namespace phrenic::sim {

// Triangles of `tris` whose normal at `now` points against their normal at `rest` (turned by 90°
// or more: folded over); triangles degenerate at rest are skipped. `first` gets up to 10 of them.
int flipped_triangles(const Triangles& tris, const std::vector<Vec3>& rest, const std::vector<Vec3>& now,
                      std::vector<int>* first = nullptr);

// A volume is sane within [kVolumeRange⁻¹, kVolumeRange] times its rest volume (no breath halves
// or doubles a cavity; a sign change is a surface turned inside out).
constexpr double kVolumeRange = 2;

// Ok, or Unphysical naming the first cause: surface triangles turned over (their indices), or a
// volume out of range (its name, its value and its rest value).
Status check_sane(const Model& model, const State& state);

}  // namespace phrenic::sim
