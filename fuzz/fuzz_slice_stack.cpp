// A slice stack's sidecar JSON (its slices are fuzz/corpus/slice_stack's PNGs, linked into the work
// folder): read or refused; what is read has as many labels as voxels.
#include <filesystem>

#include "fuzz/fuzz_common.hpp"
#include "io/errors.hpp"
#include "io/slice_stack.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace phrenic;
  static const bool linked = [] {
    for (const char* name : {"slice0.png", "slice1.png", "slice2.png"}) {
      std::error_code ignored;
      std::filesystem::create_symlink(std::string(PHRENIC_FUZZ_CORPUS) + "/slice_stack/" + name,
                                      fuzz::work_folder() + "/" + name, ignored);
    }
    return true;
  }();
  (void)linked;
  try {
    const io::LabelImage image = io::read_slice_stack(fuzz::input_file(data, size, "stack.json"));
    const std::size_t voxels = std::size_t(image.size[0] * image.size[1] * image.size[2]);
    if (image.labels.size() != voxels) fuzz::violated("labels and voxels differ in number");
  } catch (const io::InputError&) {
  }
  return 0;
}
