#include "pipeline/labels.hpp"

#include "io/errors.hpp"

namespace phrenic::pipeline {

void check_labels_present(const io::LabelImage& image, const std::vector<int>& labels) {
  const auto counts = io::label_counts(image);
  std::string present;
  for (const auto& [label, n] : counts) present += (present.empty() ? "" : ", ") + std::to_string(label);
  for (int label : labels)
    if (!counts.count(label))
      throw io::InputError(image.path + ": label " + std::to_string(label) + ": absent from the image (labels present: " + present + ")");
}

io::Surface label_image_surface(const io::LabelImage& image, const LabelInput& in) {
  check_labels_present(image, in.labels);
  io::LabelSurfaceOptions options = in.surface;
  options.labels = in.labels;
  if (in.face_pieces < 0) throw io::InputError("face pieces: expected a count >= 0 (0: all), got " + std::to_string(in.face_pieces));
  if (!(options.adaptivity >= 0 && options.adaptivity <= 1))
    throw io::InputError("adaptivity: expected a number in [0, 1], got " + std::to_string(options.adaptivity));
  return io::facing_part(io::label_surface(image, options), in.face, image.path, in.face_pieces);
}

io::SliceContours label_image_contours(const io::LabelImage& image, const LabelInput& in) {
  check_labels_present(image, in.labels);
  io::ContourOptions options = in.contours;
  options.labels = in.labels;
  return io::label_contours(image, options);
}

void refuse_label_options(const LabelInput& in, const std::string& path) {
  if (!in.is_default()) throw io::InputError(path + ": a label or a face is only for a label image (.nii, .nii.gz, or a slice stack's .json)");
}

}  // namespace phrenic::pipeline
