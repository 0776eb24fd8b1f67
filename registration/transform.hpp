// A similarity transform x ↦ s R x + t (R a rotation, s > 0) and anatomical frames.
#pragma once
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

namespace phrenic::registration {

struct Similarity {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  double scale = 1;
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Eigen::Vector3d apply(const Eigen::Vector3d& x) const { return scale * (rotation * x) + translation; }
  // this ∘ first: x ↦ this(first(x))
  Similarity after(const Similarity& first) const {
    return {rotation * first.rotation, scale * first.scale, scale * (rotation * first.translation) + translation};
  }
};

// Where a file's patient directions point, in that file's coordinates (unit vectors).
// Coordinates are right-handed, so anterior = left × superior.
struct AnatomicalAxes {
  Eigen::Vector3d superior = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d left = Eigen::Vector3d::UnitX();
  Eigen::Vector3d anterior() const { return left.cross(superior); }
};

// "LPS" (DICOM: +x left, +y posterior, +z superior), "RAS" (+x right, +y anterior, +z superior),
// or three letters of L/R, P/A, S/I in any order ("LSA": +x left, +y superior, +z anterior);
// lower case is accepted. The patient's own frame (left, posterior, superior) is right-handed, so
// half of the 48 codes (e.g. "LAS", "RPS") would say the file holds a mirror image of the patient:
// no rotation maps such a file onto a true one and anterior() would point posterior, so they are
// refused, as are wrong lengths, unknown letters and an axis named twice.
// Throws std::invalid_argument naming what was expected.
AnatomicalAxes parse_axes(const std::string& code);

}  // namespace phrenic::registration
