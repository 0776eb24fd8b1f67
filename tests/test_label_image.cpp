// NIfTI label images (io/label_image.hpp): images written here with nifticlib itself, their
// grid, transform and labels read back; every malformed one refused naming the file; the real
// lung mask's volume.
#include <gtest/gtest.h>
#include <nifti2_io.h>

#include <Eigen/Geometry>
#include <chrono>
#include <filesystem>
#include <iostream>
#include <sstream>
#include <fstream>
#include <nlohmann/json.hpp>

#include "io/errors.hpp"
#include "io/label_image.hpp"
#include "io/label_surface.hpp"
#include "mesh/topology.hpp"
#include "label_fixtures.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace phrenic;

namespace {

struct Written {
  std::int64_t nx = 40, ny = 30, nz = 20, nt = 1;
  double dx = 1, dy = 1, dz = 2.5;
  int datatype = DT_INT16;
  double slope = 0;
  bool qform = true;
  Eigen::Quaterniond rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()));
  Eigen::Vector3d offset = {-12.5, 40, 7};
};

// A ball of label 3 (radius 8 mm about the grid's centre, in voxel units times spacing) in label 0,
// written with nifticlib.
std::string write_nifti(const fs::path& path, const Written& w) {
  const std::int64_t dims[8] = {w.nt > 1 ? 4 : 3, w.nx, w.ny, w.nz, w.nt, 1, 1, 1};
  nifti_image* im = nifti_make_new_nim(dims, w.datatype, 1);
  im->dx = im->pixdim[1] = w.dx;
  im->dy = im->pixdim[2] = w.dy;
  im->dz = im->pixdim[3] = w.dz;
  im->xyz_units = NIFTI_UNITS_MM;
  im->scl_slope = w.slope;
  if (w.qform) {
    im->qform_code = NIFTI_XFORM_SCANNER_ANAT;
    im->quatern_b = w.rotation.x();
    im->quatern_c = w.rotation.y();
    im->quatern_d = w.rotation.z();
    im->qoffset_x = w.offset.x();
    im->qoffset_y = w.offset.y();
    im->qoffset_z = w.offset.z();
    im->qfac = 1;
    im->qto_xyz = nifti_quatern_to_dmat44(im->quatern_b, im->quatern_c, im->quatern_d, im->qoffset_x, im->qoffset_y, im->qoffset_z,
                                          im->dx, im->dy, im->dz, im->qfac);
  }
  const Eigen::Vector3d centre(w.nx / 2.0 * w.dx, w.ny / 2.0 * w.dy, w.nz / 2.0 * w.dz);
  for (std::int64_t t = 0; t < w.nt; ++t)
    for (std::int64_t k = 0; k < w.nz; ++k)
      for (std::int64_t j = 0; j < w.ny; ++j)
        for (std::int64_t i = 0; i < w.nx; ++i) {
          const bool in = (Eigen::Vector3d(i * w.dx, j * w.dy, k * w.dz) - centre).norm() < 8;
          const std::int64_t at = i + w.nx * (j + w.ny * (k + w.nz * t));
          if (w.datatype == DT_INT16) static_cast<std::int16_t*>(im->data)[at] = in ? 3 : 0;
          if (w.datatype == DT_FLOAT32) static_cast<float*>(im->data)[at] = in ? 3.5f : 0.f;
        }
  nifti_set_filenames(im, path.string().c_str(), 0, 1);
  nifti_image_write(im);
  nifti_image_free(im);
  return path.string();
}

std::string refusal(const std::string& path) {
  try {
    io::read_nifti_labels(path);
  } catch (const io::InputError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(LabelImage, GridTransformAndLabelsReadBack) {
  const fs::path dir = test::make_temp_dir("nifti");
  for (const char* name : {"ball.nii", "ball.nii.gz"}) {
    SCOPED_TRACE(name);
    const Written w;
    const io::LabelImage im = io::read_nifti_labels(write_nifti(dir / name, w));
    EXPECT_EQ(im.size, (std::array<std::int64_t, 3>{40, 30, 20}));
    EXPECT_EQ(im.spacing, Eigen::Vector3d(1, 1, 2.5));
    EXPECT_EQ(im.transform, "qform");
    EXPECT_EQ(im.frame, "RAS");
    // the voxel (i, j, k) lands at R·diag(spacing)·(i, j, k) + offset (a quaternion's round trip: 1e-6)
    const Eigen::Matrix3d R = w.rotation.toRotationMatrix();
    for (const Eigen::Vector3d& ijk : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(39, 0, 0), Eigen::Vector3d(5, 29, 19)}) {
      const Eigen::Vector3d expected = R * ijk.cwiseProduct(im.spacing) + w.offset;
      EXPECT_LT((im.world(ijk.x(), ijk.y(), ijk.z()) - expected).norm(), 1e-5) << ijk.transpose();
    }
    // the labels in their place: the centre is in the ball, a corner is not
    EXPECT_EQ(im.at(20, 15, 8), 3);
    EXPECT_EQ(im.at(0, 0, 0), 0);
    const auto counts = io::label_counts(im);
    ASSERT_EQ(counts.size(), 2u);
    EXPECT_EQ(counts.at(0) + counts.at(3), 40 * 30 * 20);
    // the ball's volume from its voxels: 4/3 π 8³ = 2144.7 mm³, to its voxel staircase (a few %)
    EXPECT_NEAR(double(counts.at(3)) * im.voxel_volume_mm3(), 4.0 / 3 * M_PI * 512, 0.06 * 4.0 / 3 * M_PI * 512);
  }
}

TEST(LabelImage, WithoutAFrameTheSpacingScalesTheVoxelAxes) {
  const fs::path dir = test::make_temp_dir("nifti-noframe");
  Written w;
  w.qform = false;
  const io::LabelImage im = io::read_nifti_labels(write_nifti(dir / "plain.nii.gz", w));
  EXPECT_EQ(im.transform, "pixdim");
  EXPECT_EQ(im.world(2, 3, 4), Eigen::Vector3d(2, 3, 10));
  ASSERT_EQ(im.notes.size(), 1u);
}

TEST(LabelImage, MalformedImagesAreRefusedNamingTheFile) {
  const fs::path dir = test::make_temp_dir("nifti-bad");
  const std::string good = write_nifti(dir / "good.nii.gz", Written{});
  // truncated: half of the compressed bytes
  const std::string bytes = test::read_file(good);
  test::write_file((dir / "truncated.nii.gz").string(), bytes.substr(0, bytes.size() / 2));
  EXPECT_NE(refusal((dir / "truncated.nii.gz").string()).find("truncated.nii.gz: its voxel data cannot be read"), std::string::npos)
      << refusal((dir / "truncated.nii.gz").string());
  // a header whose dimensions promise more data than the file holds
  const std::string plain = write_nifti(dir / "plain.nii", Written{});
  std::string raw = test::read_file(plain);
  test::write_file((dir / "short.nii").string(), raw.substr(0, raw.size() - 1000));
  EXPECT_NE(refusal((dir / "short.nii").string()).find("short.nii: truncated: its header's 40 x 30 x 20 voxels of 2 bytes need 48352 "
                                                       "bytes, the file has 47352"),
            std::string::npos)
      << refusal((dir / "short.nii").string());
  // a header claiming 2000³ voxels (16 GB of data) in a file of 48 kB: refused by the voxel limit
  // (io/input_limits.hpp) before nifticlib allocates it
  std::string huge = raw;
  for (int d = 1; d <= 3; ++d) {
    const std::int16_t n = 2000;
    std::memcpy(huge.data() + 40 + 2 * d, &n, 2);
  }
  test::write_file((dir / "huge.nii").string(), huge);
  EXPECT_NE(refusal((dir / "huge.nii").string()).find("huge.nii: voxels: 8000000000 is over the limit of 1000000000"), std::string::npos)
      << refusal((dir / "huge.nii").string());
  // not a NIfTI file at all
  test::write_file((dir / "text.nii").string(), "hello\n");
  EXPECT_NE(refusal((dir / "text.nii").string()).find("text.nii: not a readable NIfTI image"), std::string::npos);
  // 4-D with two volumes
  Written four;
  four.nt = 2;
  EXPECT_NE(refusal(write_nifti(dir / "four.nii.gz", four)).find("4-D image with 2 volumes"), std::string::npos);
  // a NaN spacing
  Written nan;
  nan.dy = std::nan("");
  nan.qform = false;
  const std::string nan_refusal = refusal(write_nifti(dir / "nan.nii.gz", nan));
  EXPECT_NE(nan_refusal.find("spacing along y is nan"), std::string::npos) << nan_refusal;
  // values that are not whole numbers, and scaled values
  Written floats;
  floats.datatype = DT_FLOAT32;
  EXPECT_NE(refusal(write_nifti(dir / "floats.nii.gz", floats)).find("not whole numbers"), std::string::npos);
  Written scaled;
  scaled.slope = 2;
  EXPECT_NE(refusal(write_nifti(dir / "scaled.nii.gz", scaled)).find("scaled"), std::string::npos);
}

TEST(LabelImage, CheckReportsTheLabelsAndRefusesAnAbsentOne) {
  const fs::path dir = test::make_temp_dir("nifti-cli");
  const std::string path = write_nifti(dir / "ball.nii.gz", Written{});
  const test::CliRun ok = test::run_cli("check " + path + " --json --label 3", dir);
  ASSERT_EQ(ok.status, 0) << ok.err;
  const nlohmann::json j = nlohmann::json::parse(ok.out);
  EXPECT_EQ(j["frame"], "RAS");
  EXPECT_TRUE(j["labels"].contains("3"));
  EXPECT_FALSE(j["labels"].contains("0"));
  const test::CliRun absent = test::run_cli("check " + path + " --label 7", dir);
  EXPECT_EQ(absent.status, 2);
  EXPECT_NE(absent.err.find("ball.nii.gz: label 7: absent from the image (labels present: 0, 3)"), std::string::npos) << absent.err;
  const test::CliRun truncated = test::run_cli("check " + (dir / "nowhere.nii.gz").string(), dir);
  EXPECT_EQ(truncated.status, 2);
  EXPECT_EQ(std::count(truncated.err.begin(), truncated.err.end(), '\n'), 1) << truncated.err;   // one error: line
}

TEST(LabelImage, TheRealLungMaskHasItsVolume) {
  // DIR-Lab COPDgene case 1, expiration: 3.85 l with the header's spacing (the shared data's notes)
  const io::LabelImage im = io::read_nifti_labels(PHRENIC_TEST_DATA "/lung-masks/case_01_exp_mask.nii.gz");
  EXPECT_EQ(im.size, (std::array<std::int64_t, 3>{192, 192, 208}));
  EXPECT_EQ(im.spacing, Eigen::Vector3d(1.75, 1.25, 1.75));
  const auto counts = io::label_counts(im);
  ASSERT_TRUE(counts.count(1));
  EXPECT_NEAR(double(counts.at(1)) * im.voxel_volume_mm3() / 1e6, 3.85, 0.005);
}

// ---- surfaces from labels -------------------------------------------------------------------------


TEST(LabelSurface, AnAnalyticBallAtIsotropicAndAnisotropicVoxels) {
  const double r = 20;
  test::Ellipsoid ball{Eigen::Vector3d::Constant(r)};
  ball.frame.topLeftCorner<3, 3>() = Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 1, 0).normalized()).toRotationMatrix();
  ball.frame.topRightCorner<3, 1>() = Eigen::Vector3d(-30, 12, 100);
  for (const Eigen::Vector3d& h : {Eigen::Vector3d(1, 1, 1), Eigen::Vector3d(2.5, 1, 1)}) {
    SCOPED_TRACE(h.transpose());
    const io::LabelImage im = test::rasterise(ball, h);
    const auto t0 = std::chrono::steady_clock::now();
    const io::Surface s = io::label_surface(im);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ASSERT_GT(s.triangles.size(), 100u);
    double sum2 = 0, worst = 0;
    for (const auto& v : s.vertices) {
      const double d = ball.distance(v);
      sum2 += d * d;
      worst = std::max(worst, d);
    }
    const double rms = std::sqrt(sum2 / double(s.vertices.size()));
    const double volume = phrenic::mesh::signed_volume(s.vertices, s.triangles), exact = 4.0 / 3 * M_PI * r * r * r;
    std::cout << "ball r 20 mm at " << h.transpose() << " mm: " << s.vertices.size() << " vertices, rms " << rms << " mm, max " << worst
              << " mm, volume " << (volume / exact - 1) * 100 << " %, " << seconds << " s\n";
    const double voxel = h.maxCoeff();   // the "voxel": the coarsest spacing
    EXPECT_LT(rms, 0.3 * voxel);
    EXPECT_LT(worst, 1.0 * voxel);
    EXPECT_NEAR(volume / exact, 1, 0.01);
    EXPECT_TRUE(phrenic::mesh::boundary_edges(s.triangles).empty());   // closed
  }
}

// Held out: the defaults (smoothing, facet size and distance) were set while looking at the ball
// above only; an ellipsoid of other curvatures (radii of curvature 6.5 to 40 mm) is judged here
// against the same bounds.
TEST(LabelSurface, AHeldOutEllipsoid) {
  test::Ellipsoid e{Eigen::Vector3d(22, 16, 11)};
  e.frame.topLeftCorner<3, 3>() = Eigen::AngleAxisd(-0.7, Eigen::Vector3d(0, 1, 2).normalized()).toRotationMatrix();
  e.frame.topRightCorner<3, 1>() = Eigen::Vector3d(5, -60, 40);
  for (const Eigen::Vector3d& h : {Eigen::Vector3d(1, 1, 1), Eigen::Vector3d(1, 1, 2.5)}) {
    SCOPED_TRACE(h.transpose());
    const io::LabelImage im = test::rasterise(e, h);
    const io::Surface s = io::label_surface(im);
    double sum2 = 0, worst = 0;
    for (const auto& v : s.vertices) {
      const double d = e.distance(v);
      sum2 += d * d;
      worst = std::max(worst, d);
    }
    const double rms = std::sqrt(sum2 / double(s.vertices.size()));
    const double volume = phrenic::mesh::signed_volume(s.vertices, s.triangles), exact = 4.0 / 3 * M_PI * e.semi.prod();
    std::cout << "ellipsoid 22 x 16 x 11 mm at " << h.transpose() << " mm: " << s.vertices.size() << " vertices, rms " << rms
              << " mm, max " << worst << " mm, volume " << (volume / exact - 1) * 100 << " %\n";
    const double voxel = h.maxCoeff();
    EXPECT_LT(rms, 0.3 * voxel);
    EXPECT_LT(worst, 1.0 * voxel);
    EXPECT_NEAR(volume / exact, 1, 0.01);
    EXPECT_TRUE(phrenic::mesh::boundary_edges(s.triangles).empty());
  }
}
