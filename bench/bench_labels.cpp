// A label volume of CT size to its contours and its surface: the 512 x 512 x 300 voxels.
//
// The volume is a real lung mask (tests/data, or the NIfTI file given) resampled by nearest
// neighbour onto 512 x 512 x 300 voxels over the same extent, so its boundary is a real one at
// CT resolution. Prints each step's wall time, the sizes and the peak memory (getrusage).
//   bench_labels [MASK.nii.gz] [--adaptivity A]
#include <sys/resource.h>

#include <chrono>
#include <cstring>
#include <iostream>
#include <string>

#include "bench_main.hpp"
#include "io/errors.hpp"
#include "io/label_contours.hpp"
#include "io/label_image.hpp"
#include "io/label_surface.hpp"

using namespace phrenic;

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

double peak_mb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return double(u.ru_maxrss) / 1024;
}

int run(int argc, char** argv) {
  std::string mask = std::string(PHRENIC_TEST_DATA) + "/lung-masks/case_01_exp_mask.nii.gz";
  io::LabelSurfaceOptions surface;
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    if (arg == "--help" || arg == "-h") {
      std::cout << "usage: bench_labels [MASK.nii.gz] [--adaptivity A]\n"
                   "A lung mask resampled to 512 x 512 x 300 voxels, then its contours and its surface, timed.\n"
                   "Exit status: 0, or 2 for a bad argument or an unreadable mask.\n";
      return 0;
    }
    if (arg == "--adaptivity" && a + 1 < argc) {
      surface.adaptivity = std::stod(argv[++a]);
    } else if (!arg.empty() && arg[0] != '-') {
      mask = arg;
    } else {
      std::cerr << "error: unknown argument " << arg << " (see --help)\n";
      return 2;
    }
  }
  const io::LabelImage source = io::read_nifti_labels(mask);
  // the same extent on 512 x 512 x 300 voxels
  io::LabelImage big;
  big.path = mask + " resampled";
  big.size = {512, 512, 300};
  Eigen::Vector3d scale;
  for (int a = 0; a < 3; ++a) scale[a] = double(source.size[a]) / double(big.size[a]);
  big.spacing = source.spacing.cwiseProduct(scale);
  big.voxel_to_world = source.voxel_to_world;
  big.voxel_to_world.topLeftCorner<3, 3>() = source.voxel_to_world.topLeftCorner<3, 3>() * scale.asDiagonal();
  big.labels.resize(std::size_t(512) * 512 * 300);
  for (std::int64_t k = 0; k < 300; ++k)
    for (std::int64_t j = 0; j < 512; ++j)
      for (std::int64_t i = 0; i < 512; ++i)
        big.labels[std::size_t(i + 512 * (j + 512 * k))] =
            source.at(std::int64_t(double(i) * scale.x()), std::int64_t(double(j) * scale.y()), std::int64_t(double(k) * scale.z()));
  std::cout << "volume: 512 x 512 x 300 voxels of " << big.spacing.transpose() << " mm (" << mask << ")\n";
  auto t0 = std::chrono::steady_clock::now();
  const io::SliceContours contours = io::label_contours(big);
  const double contour_s = seconds_since(t0);
  size_t points = 0;
  for (const auto& c : contours.contours) points += c.points.size();
  std::cout << "contours: " << contours.contours.size() << " polygons, " << points << " points, " << contours.specks << " specks, "
            << contour_s << " s\n";
  t0 = std::chrono::steady_clock::now();
  const io::Surface s = io::label_surface(big, surface);
  const double surface_s = seconds_since(t0);
  std::cout << "surface: " << s.vertices.size() << " vertices, " << s.triangles.size() << " triangles, " << surface_s << " s\n"
            << "total " << contour_s + surface_s << " s (target < 10 s), peak memory " << peak_mb() << " MB\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) { return phrenic::bench::guarded_main(run, argc, argv); }
