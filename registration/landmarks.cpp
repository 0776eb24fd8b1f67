#include "registration/landmarks.hpp"

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>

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

std::vector<Eigen::Vector3d> landmark_field(const std::vector<Landmark>& landmarks, const std::vector<Eigen::Vector3d>& points) {
  const Eigen::Index n = Eigen::Index(landmarks.size());
  std::vector<Eigen::Vector3d> out(points.size(), Eigen::Vector3d::Zero());
  if (n == 0) return out;
  std::vector<double> nearest;
  for (Eigen::Index i = 0; i < n; ++i) {
    double d = std::numeric_limits<double>::infinity();
    for (Eigen::Index j = 0; j < n; ++j)
      if (j != i) d = std::min(d, (landmarks[std::size_t(i)].moving - landmarks[std::size_t(j)].moving).norm());
    if (std::isfinite(d) && d > 0) nearest.push_back(d);
  }
  if (nearest.empty()) nearest.push_back(50);   // one landmark: a 50 mm patch
  std::nth_element(nearest.begin(), nearest.begin() + nearest.size() / 2, nearest.end());
  const double width = nearest[nearest.size() / 2];
  const auto phi = [&](const Eigen::Vector3d& a, const Eigen::Vector3d& b) { return std::exp(-(a - b).squaredNorm() / (2 * width * width)); };
  Eigen::MatrixXd K(n, n), d(n, 3);
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j < n; ++j) K(i, j) = phi(landmarks[std::size_t(i)].moving, landmarks[std::size_t(j)].moving);
    K(i, i) += 1e-9;
    d.row(i) = (landmarks[std::size_t(i)].target - landmarks[std::size_t(i)].moving).transpose();
  }
  const Eigen::MatrixXd w = K.ldlt().solve(d);
  if (!w.allFinite()) return out;
  for (std::size_t p = 0; p < points.size(); ++p)
    for (Eigen::Index i = 0; i < n; ++i) out[p] += phi(points[p], landmarks[std::size_t(i)].moving) * w.row(i).transpose();
  return out;
}

}  // namespace phrenic::registration
