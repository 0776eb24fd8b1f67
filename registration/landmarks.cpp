#include "registration/landmarks.hpp"

#include <Eigen/Dense>
#include <Eigen/Geometry>

namespace phrenic::registration {
namespace {

// The singular values of the landmarks' moving points about their centroid, largest first.
Eigen::Vector3d spread(const std::vector<Landmark>& landmarks) {
  Eigen::Matrix3Xd centred(3, landmarks.size());
  for (std::size_t k = 0; k < landmarks.size(); ++k) centred.col(Eigen::Index(k)) = landmarks[k].moving;
  centred = centred.colwise() - centred.rowwise().mean();
  return Eigen::JacobiSVD<Eigen::Matrix3Xd>(centred).singularValues();
}

}  // namespace

std::optional<Similarity> landmark_alignment(const std::vector<Landmark>& landmarks, bool similarity) {
  if (landmarks.size() < 3) return std::nullopt;
  const Eigen::Vector3d s = spread(landmarks);
  if (!(s[1] > 1e-3 * s[0])) return std::nullopt;
  Eigen::Matrix3Xd from(3, landmarks.size()), to(3, landmarks.size());
  for (std::size_t k = 0; k < landmarks.size(); ++k) {
    from.col(Eigen::Index(k)) = landmarks[k].moving;
    to.col(Eigen::Index(k)) = landmarks[k].target;
  }
  const Eigen::Matrix4d T = Eigen::umeyama(from, to, similarity);
  Similarity out;
  out.scale = similarity ? std::cbrt(T.topLeftCorner<3, 3>().determinant()) : 1.0;
  out.rotation = T.topLeftCorner<3, 3>() / out.scale;
  out.translation = T.topRightCorner<3, 1>();
  return out;
}

}  // namespace phrenic::registration
