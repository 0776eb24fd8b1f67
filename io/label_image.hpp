// Label images: a segmentation as a 3-D grid of integer labels (NIfTI-1/2, .nii or .nii.gz,
// through Debian's nifticlib), with the transform that takes a voxel to the patient frame.
//
// The world frame is NIfTI's (nifti1.h: "+x = Right +y = Anterior +z = Superior"), axes code RAS,
// in mm.
#pragma once
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace phrenic::io {

struct LabelImage {
  std::string path;
  std::array<std::int64_t, 3> size{};     // voxels along i, j, k
  Eigen::Vector3d spacing;                // mm along i, j, k
  Eigen::Matrix4d voxel_to_world;         // (i, j, k, 1) → (x, y, z, 1), mm, voxel centres at integers
  std::string frame = "RAS";              // the axes code of the world coordinates
  std::string transform;                  // where voxel_to_world came from: "sform", "qform" or "pixdim"
  std::vector<std::int32_t> labels;       // i fastest, then j, then k
  std::vector<std::string> notes;

  std::int32_t at(std::int64_t i, std::int64_t j, std::int64_t k) const { return labels[std::size_t(i + size[0] * (j + size[1] * k))]; }
  Eigen::Vector3d world(double i, double j, double k) const { return (voxel_to_world * Eigen::Vector4d(i, j, k, 1)).head<3>(); }
  double voxel_volume_mm3() const { return spacing.prod(); }
};

// Reads a NIfTI-1 or NIfTI-2 label volume. InputError naming the file for: a file that is not a
// readable NIfTI image (truncated, a header whose dimensions disagree with its data), a 4-D image
// with more than one volume, a zero, negative or non-finite spacing, a non-invertible transform,
// scaled values (scl_slope/scl_inter) or values that are not whole numbers.
LabelImage read_nifti_labels(const std::string& path);

// Each label present with its number of voxels, in increasing label order.
std::map<std::int32_t, std::int64_t> label_counts(const LabelImage& image);

// The indicator of `labels` (empty: every label but 0), one byte per voxel in the image's order,
// and how many voxels it holds.
std::vector<std::uint8_t> label_indicator(const LabelImage& image, const std::vector<int>& labels, std::int64_t* count = nullptr);

// Whether the path names a NIfTI file (.nii, .nii.gz).
bool is_nifti_path(const std::string& path);

}  // namespace phrenic::io
