// Slice stacks through OpenCV's imgcodecs, described by a sidecar JSON (nlohmann).
#include "io/slice_stack.hpp"

#include <opencv2/core/utils/logger.hpp>
#include <opencv2/imgcodecs.hpp>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "io/errors.hpp"
#include "io/input_limits.hpp"

namespace phrenic::io {

namespace {

bool ends_with(const std::string& path, const std::string& e) {
  if (path.size() < e.size()) return false;
  for (size_t i = 0; i < e.size(); ++i)
    if (std::tolower(static_cast<unsigned char>(path[path.size() - e.size() + i])) != e[i]) return false;
  return true;
}

// The sidecar's numbers: a key's array of `n` finite numbers (any n when n = 0), or `fallback`
// when absent.
std::vector<double> numbers(const nlohmann::json& j, const std::string& key, size_t n, const std::string& where,
                            std::vector<double> fallback = {}) {
  if (!j.contains(key)) {
    if (fallback.empty()) throw InputError(where + ": key '" + key + "' is missing");
    return fallback;
  }
  const nlohmann::json& v = j[key];
  std::vector<double> out;
  if (v.is_array())
    for (const auto& x : v) {
      if (!x.is_number()) throw InputError(where + ": " + key + ": expected numbers, found " + x.dump());
      out.push_back(x.get<double>());
    }
  if (!v.is_array() || (n > 0 && out.size() != n))
    throw InputError(where + ": " + key + ": expected " + (n ? "an array of " + std::to_string(n) + " numbers" : "an array of numbers") +
                     ", found " + v.dump());
  for (double x : out)
    if (!std::isfinite(x)) throw InputError(where + ": " + key + ": a number is not finite");
  return out;
}

nlohmann::json read_sidecar(const std::string& path) {
  const std::string text = read_input_file(path, "slice stack sidecar (.json)");
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(path + ": not a JSON sidecar: " + e.what());
  }
}

std::string number(double x) {
  std::ostringstream s;
  s << x;
  return s.str();
}

}  // namespace

LabelImage read_slice_stack(const std::string& sidecar) {
  cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);   // our errors name the file
  const nlohmann::json j = read_sidecar(sidecar);
  if (!j.is_object()) throw InputError(sidecar + ": a slice stack's sidecar is a JSON object");
  static const std::vector<std::string> known = {"files", "file", "pixel_spacing_mm", "slice_spacing_mm", "slice_positions_mm",
                                                 "origin_mm", "row_direction", "column_direction", "frame"};
  for (const auto& [key, value] : j.items())
    if (std::find(known.begin(), known.end(), key) == known.end()) throw InputError(sidecar + ": unknown key '" + key + "'");
  const std::filesystem::path folder = std::filesystem::path(sidecar).parent_path();
  // the slices, in order, each with the file it came from
  std::vector<cv::Mat> slices;
  std::vector<std::string> names;
  if (j.contains("files") == j.contains("file")) throw InputError(sidecar + ": give either 'files' (one image per slice) or 'file' (a multi-page TIFF)");
  if (j.contains("files")) {
    if (!j["files"].is_array() || j["files"].empty()) throw InputError(sidecar + ": files: expected a non-empty array of paths");
    for (const auto& f : j["files"]) {
      if (!f.is_string()) throw InputError(sidecar + ": files: expected paths, found " + f.dump());
      const std::string path = (folder / f.get<std::string>()).string();
      if (!std::filesystem::is_regular_file(path)) throw InputError(path + ": no such file (slice " + std::to_string(slices.size()) + " of " + sidecar + ")");
      cv::Mat m = cv::imread(path, cv::IMREAD_UNCHANGED);
      if (m.empty()) throw InputError(path + ": not a readable image (slice " + std::to_string(slices.size()) + " of " + sidecar + ")");
      if (slices.empty())   // the stack's voxels, before the other slices take room
        check_limit(sidecar, "voxels (" + std::to_string(j["files"].size()) + " slices of " + std::to_string(m.cols) + " x " +
                                 std::to_string(m.rows) + " pixels)",
                    std::uint64_t(m.cols) * std::uint64_t(m.rows) * j["files"].size(), &Limits::voxels);
      slices.push_back(m);
      names.push_back(path);
    }
  } else {
    if (!j["file"].is_string()) throw InputError(sidecar + ": file: expected a path");
    const std::string path = (folder / j["file"].get<std::string>()).string();
    if (!std::filesystem::is_regular_file(path)) throw InputError(path + ": no such file (the stack of " + sidecar + ")");
    std::vector<cv::Mat> pages;
    if (!cv::imreadmulti(path, pages, cv::IMREAD_UNCHANGED) || pages.empty()) throw InputError(path + ": not a readable image");
    check_limit(path, "voxels", std::uint64_t(pages[0].cols) * std::uint64_t(pages[0].rows) * pages.size(), &Limits::voxels);
    for (auto& m : pages) {
      slices.push_back(m);
      names.push_back(path + " page " + std::to_string(names.size()));
    }
  }
  for (size_t k = 0; k < slices.size(); ++k) {
    const cv::Mat& m = slices[k];
    if (m.channels() != 1 || (m.depth() != CV_8U && m.depth() != CV_16U))
      throw InputError(names[k] + ": a label slice is a single-channel 8- or 16-bit image; this one has " + std::to_string(m.channels()) +
                       " channel(s) of OpenCV depth " + std::to_string(m.depth()));
    if (m.size() != slices[0].size())
      throw InputError(names[k] + ": slice " + std::to_string(k) + " is " + std::to_string(m.cols) + " x " + std::to_string(m.rows) +
                       " pixels, the first slice (" + names[0] + ") " + std::to_string(slices[0].cols) + " x " +
                       std::to_string(slices[0].rows));
  }
  // the geometry
  const std::vector<double> pixel = numbers(j, "pixel_spacing_mm", 2, sidecar);
  for (double s : pixel)
    if (!(s > 0)) throw InputError(sidecar + ": pixel_spacing_mm: " + number(s) + " (expected a finite spacing > 0)");
  std::vector<double> positions;
  if (j.contains("slice_positions_mm") == j.contains("slice_spacing_mm"))
    throw InputError(sidecar + ": give either slice_spacing_mm or slice_positions_mm");
  double dz = 0;
  if (j.contains("slice_spacing_mm")) {
    if (!j["slice_spacing_mm"].is_number()) throw InputError(sidecar + ": slice_spacing_mm: expected a number");
    dz = j["slice_spacing_mm"].get<double>();
    if (!(std::isfinite(dz) && dz > 0)) throw InputError(sidecar + ": slice_spacing_mm: " + number(dz) + " (expected a finite spacing > 0)");
  } else {
    positions = numbers(j, "slice_positions_mm", slices.size(), sidecar);
    if (positions.size() < 2) throw InputError(sidecar + ": slice_positions_mm: a single slice has no spacing; give slice_spacing_mm");
    dz = (positions.back() - positions.front()) / double(positions.size() - 1);
    if (!(dz > 0)) throw InputError(sidecar + ": slice_positions_mm: expected increasing positions");
    for (size_t k = 1; k < positions.size(); ++k)
      if (std::abs(positions[k] - positions[0] - dz * double(k)) > 0.01 * dz)
        throw InputError(sidecar + ": slice_positions_mm: slice " + std::to_string(k) + " at " + number(positions[k]) +
                         " mm is off the even spacing of " + number(dz) + " mm (a label grid is regular)");
  }
  const std::vector<double> origin = numbers(j, "origin_mm", 3, sidecar, {0, 0, 0});
  const std::vector<double> row = numbers(j, "row_direction", 3, sidecar, {1, 0, 0});
  const std::vector<double> column = numbers(j, "column_direction", 3, sidecar, {0, 1, 0});
  const Eigen::Vector3d r(row[0], row[1], row[2]), c(column[0], column[1], column[2]);
  if (std::abs(r.norm() - 1) > 1e-3 || std::abs(c.norm() - 1) > 1e-3 || std::abs(r.dot(c)) > 1e-3)
    throw InputError(sidecar + ": row_direction and column_direction must be unit and orthogonal");
  const std::string frame = j.value("frame", std::string("LPS"));
  if (frame != "LPS" && frame != "RAS") throw InputError(sidecar + ": frame: '" + frame + "' (expected LPS or RAS)");

  LabelImage out;
  out.path = sidecar;
  out.size = {slices[0].cols, slices[0].rows, std::int64_t(slices.size())};
  out.spacing = Eigen::Vector3d(pixel[0], pixel[1], dz);
  out.voxel_to_world = Eigen::Matrix4d::Identity();
  out.voxel_to_world.block<3, 1>(0, 0) = r * pixel[0];
  out.voxel_to_world.block<3, 1>(0, 1) = c * pixel[1];
  out.voxel_to_world.block<3, 1>(0, 2) = r.cross(c) * dz;
  out.voxel_to_world.block<3, 1>(0, 3) = Eigen::Vector3d(origin[0], origin[1], origin[2]) + r.cross(c) * (positions.empty() ? 0 : positions[0]);
  if (frame == "LPS") {
    out.voxel_to_world.row(0) *= -1;
    out.voxel_to_world.row(1) *= -1;
    out.notes.push_back("the stack's LPS frame turned into RAS (x and y negated)");
  }
  out.transform = "sidecar";
  out.labels.resize(std::size_t(out.size[0] * out.size[1] * out.size[2]));
  std::size_t v = 0;
  for (const cv::Mat& m : slices)
    for (int y = 0; y < m.rows; ++y)
      for (int x = 0; x < m.cols; ++x) out.labels[v++] = m.depth() == CV_8U ? m.at<std::uint8_t>(y, x) : m.at<std::uint16_t>(y, x);
  return out;
}

std::vector<std::string> label_image_files(const std::string& path) {
  if (is_nifti_path(path)) return {path};
  const nlohmann::json j = read_sidecar(path);
  std::vector<std::string> files = {path};
  const std::filesystem::path folder = std::filesystem::path(path).parent_path();
  if (j.is_object() && j.contains("file") && j["file"].is_string()) files.push_back((folder / j["file"].get<std::string>()).string());
  if (j.is_object() && j.contains("files") && j["files"].is_array())
    for (const auto& f : j["files"])
      if (f.is_string()) files.push_back((folder / f.get<std::string>()).string());
  return files;
}

LabelImage read_label_image(const std::string& path) {
  return is_nifti_path(path) ? read_nifti_labels(path) : read_slice_stack(path);
}

bool is_label_image_path(const std::string& path) { return is_nifti_path(path) || ends_with(path, ".json"); }

}  // namespace phrenic::io
