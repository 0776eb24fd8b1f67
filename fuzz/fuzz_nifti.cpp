// NIfTI label volumes: read or refused; what is read has as many labels as voxels and finite,
// positive spacing.
#include "fuzz/fuzz_common.hpp"
#include "io/errors.hpp"
#include "io/label_image.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace phrenic;
  try {
    const io::LabelImage image = io::read_nifti_labels(fuzz::input_file(data, size, "labels.nii"));
    const std::size_t voxels = std::size_t(image.size[0] * image.size[1] * image.size[2]);
    if (image.labels.size() != voxels) fuzz::violated("labels and voxels differ in number");
    if (!image.spacing.allFinite() || (image.spacing.array() <= 0).any()) fuzz::violated("a bad spacing was read");
  } catch (const io::InputError&) {
  }
  return 0;
}
