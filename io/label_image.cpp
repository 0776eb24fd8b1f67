// NIfTI label volumes through nifticlib (nifti2_io reads NIfTI-1 and NIfTI-2); the only file that
// includes it.
#include "io/label_image.hpp"

#include <nifti2_io.h>

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <cstdlib>
#include <memory>
#include <sstream>

#include "io/errors.hpp"
#include "io/input_limits.hpp"

namespace phrenic::io {

namespace {

struct FreeImage {
  void operator()(nifti_image* image) const { nifti_image_free(image); }
};

Eigen::Matrix4d matrix(const nifti_dmat44& m) {
  Eigen::Matrix4d out;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) out(r, c) = m.m[r][c];
  return out;
}

// The voxel values as whole numbers; false when one is not.
template <class T>
bool copy_labels(const void* data, std::int64_t n, std::vector<std::int32_t>& out) {
  const T* v = static_cast<const T*>(data);
  out.resize(std::size_t(n));
  for (std::int64_t i = 0; i < n; ++i) {
    const double x = double(v[i]);
    if (!(x == std::floor(x)) || std::abs(x) > 2147483647.0) return false;
    out[std::size_t(i)] = std::int32_t(x);
  }
  return true;
}

bool labels_of(const nifti_image& im, std::vector<std::int32_t>& out) {
  switch (im.datatype) {
    case DT_UINT8: return copy_labels<std::uint8_t>(im.data, im.nvox, out);
    case DT_INT8: return copy_labels<std::int8_t>(im.data, im.nvox, out);
    case DT_UINT16: return copy_labels<std::uint16_t>(im.data, im.nvox, out);
    case DT_INT16: return copy_labels<std::int16_t>(im.data, im.nvox, out);
    case DT_UINT32: return copy_labels<std::uint32_t>(im.data, im.nvox, out);
    case DT_INT32: return copy_labels<std::int32_t>(im.data, im.nvox, out);
    case DT_UINT64: return copy_labels<std::uint64_t>(im.data, im.nvox, out);
    case DT_INT64: return copy_labels<std::int64_t>(im.data, im.nvox, out);
    case DT_FLOAT32: return copy_labels<float>(im.data, im.nvox, out);
    case DT_FLOAT64: return copy_labels<double>(im.data, im.nvox, out);
    default: return false;
  }
}

}  // namespace

bool is_nifti_path(const std::string& path) {
  auto ends = [&](const std::string& e) {
    if (path.size() < e.size()) return false;
    for (size_t i = 0; i < e.size(); ++i)
      if (std::tolower(static_cast<unsigned char>(path[path.size() - e.size() + i])) != e[i]) return false;
    return true;
  };
  return ends(".nii") || ends(".nii.gz");
}

LabelImage read_nifti_labels(const std::string& path) {
  nifti_set_debug_level(0);   // its messages go to stderr; ours name the file
  std::unique_ptr<nifti_image, FreeImage> header(nifti_image_read(path.c_str(), 0));
  if (!header) throw InputError(path + ": not a readable NIfTI image (no file, or not a NIfTI-1/2 header)");
  const nifti_image& h = *header;
  if (h.ndim > 3) {
    std::int64_t volumes = 1;
    for (int d = 4; d <= h.ndim && d < 8; ++d) volumes *= std::max<std::int64_t>(1, h.dim[d]);
    if (volumes > 1)
      throw InputError(path + ": a " + std::to_string(h.ndim) + "-D image with " + std::to_string(volumes) +
                       " volumes; a label image has one (extract the phase first)");
  }
  // the spacing as the file states it (nifticlib turns a zero or non-finite one into 1 mm), in the
  // CPU's byte order; an axis past the image's dimensions has none and is given 1
  std::array<double, 3> stated = {h.dx, h.dy, h.dz};
  int version = 0;
  if (void* raw = nifti_read_header(path.c_str(), &version, 0)) {
    const bool swapped = h.byteorder != nifti_short_order();
    for (int a = 0; a < 3; ++a) {
      if (version == 2) {
        double d = static_cast<nifti_2_header*>(raw)->pixdim[a + 1];
        if (swapped) nifti_swap_8bytes(1, &d);
        stated[std::size_t(a)] = d;
      } else {
        float d = static_cast<nifti_1_header*>(raw)->pixdim[a + 1];
        if (swapped) nifti_swap_4bytes(1, &d);
        stated[std::size_t(a)] = d;
      }
    }
    free(raw);
  }
  for (std::int64_t a = std::max<std::int64_t>(1, h.ndim); a < 3; ++a) stated[std::size_t(a)] = 1;
  for (const auto& [d, name] : {std::pair{stated[0], "x"}, {stated[1], "y"}, {stated[2], "z"}})
    if (!(std::isfinite(d) && d > 0)) {
      std::ostringstream out;
      out << path << ": spacing along " << name << " is " << d << " (expected a finite spacing > 0)";
      throw InputError(out.str());
    }
  if ((h.scl_slope != 0 && h.scl_slope != 1) || (h.scl_slope != 0 && h.scl_inter != 0))
    throw InputError(path + ": its values are scaled (scl_slope, scl_inter): a label image holds the labels themselves");
  // what the data will take, refused before nifticlib allocates it
  check_limit(path, "voxels", std::uint64_t(std::max<std::int64_t>(0, h.nvox)), &Limits::voxels);
  if (const std::string gz = ".gz"; path.size() < gz.size() || path.compare(path.size() - gz.size(), gz.size(), gz) != 0) {
    std::error_code error;
    const auto bytes = std::filesystem::file_size(path, error);
    const double needed = double(h.iname_offset) + double(h.nvox) * double(h.nbyper);
    if (!error && double(bytes) < needed)
      throw InputError(path + ": truncated: its header's " + std::to_string(h.nx) + " x " + std::to_string(h.ny) + " x " +
                       std::to_string(h.nz) + " voxels of " + std::to_string(h.nbyper) + " bytes need " +
                       std::to_string(std::uint64_t(needed)) + " bytes, the file has " + std::to_string(bytes));
  }
  std::unique_ptr<nifti_image, FreeImage> image(nifti_image_read(path.c_str(), 1));
  if (!image || !image->data)
    throw InputError(path + ": its voxel data cannot be read: the file is truncated, or shorter than its header's " +
                     std::to_string(h.nx) + " x " + std::to_string(h.ny) + " x " + std::to_string(h.nz) + " voxels");
  LabelImage out;
  out.path = path;
  // the grid: dimensions past ndim are 1, whatever the header's dim[] holds there
  out.size = {h.nx, h.ndim >= 2 ? std::max<std::int64_t>(1, h.ny) : 1, h.ndim >= 3 ? std::max<std::int64_t>(1, h.nz) : 1};
  if (out.size[0] < 1 || out.size[0] * out.size[1] * out.size[2] != image->nvox)
    throw InputError(path + ": its header's " + std::to_string(h.ndim) + "-D grid of " + std::to_string(out.size[0]) + " x " +
                     std::to_string(out.size[1]) + " x " + std::to_string(out.size[2]) + " voxels disagrees with its " +
                     std::to_string(image->nvox) + " voxels of data");
  double unit = 1;   // to mm
  if (h.xyz_units == NIFTI_UNITS_METER) unit = 1000;
  else if (h.xyz_units == NIFTI_UNITS_MICRON) unit = 1e-3;
  else if (h.xyz_units != NIFTI_UNITS_MM) out.notes.push_back("no spatial unit in the header: taken as mm");
  out.spacing = Eigen::Vector3d(stated[0], stated[1], stated[2]) * unit;
  if (!out.spacing.allFinite() || (out.spacing.array() <= 0).any())
    throw InputError(path + ": its spacing in mm is not finite and positive (a unit that over- or underflows it)");
  if (h.sform_code > 0) {
    out.voxel_to_world = matrix(h.sto_xyz);
    out.transform = "sform";
  } else if (h.qform_code > 0) {
    out.voxel_to_world = matrix(h.qto_xyz);
    out.transform = "qform";
  } else {
    out.voxel_to_world = Eigen::Matrix4d::Identity();
    out.voxel_to_world.diagonal().head<3>() = Eigen::Vector3d(stated[0], stated[1], stated[2]);
    out.transform = "pixdim";
    out.notes.push_back("no qform or sform: the voxel axes are taken as the world's (RAS), scaled by the spacing");
  }
  out.voxel_to_world.topRows<3>() *= unit;
  out.voxel_to_world.row(3) << 0, 0, 0, 1;
  if (!(std::abs(out.voxel_to_world.topLeftCorner<3, 3>().determinant()) > 0) || !out.voxel_to_world.allFinite())
    throw InputError(path + ": its " + out.transform + " transform is not invertible");
  if (!labels_of(*image, out.labels))
    throw InputError(path + ": its voxels hold values that are not whole numbers (datatype " + std::to_string(image->datatype) +
                     "): a label image holds integer labels");
  return out;
}

std::map<std::int32_t, std::int64_t> label_counts(const LabelImage& image) {
  std::map<std::int32_t, std::int64_t> counts;
  for (std::int32_t v : image.labels) ++counts[v];
  return counts;
}

std::vector<std::uint8_t> label_indicator(const LabelImage& image, const std::vector<int>& labels, std::int64_t* count) {
  std::vector<int> wanted(labels);
  std::sort(wanted.begin(), wanted.end());
  std::vector<std::uint8_t> out(image.labels.size());
  std::int64_t n = 0;
  for (size_t v = 0; v < out.size(); ++v) {
    const std::int32_t label = image.labels[v];
    const bool in = wanted.empty() ? label != 0
                    : wanted.size() == 1 ? label == wanted[0]
                                         : std::binary_search(wanted.begin(), wanted.end(), label);
    out[v] = in;
    n += in;
  }
  if (count) *count = n;
  return out;
}

}  // namespace phrenic::io
