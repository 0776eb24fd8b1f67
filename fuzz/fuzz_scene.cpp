// Scene files (YAML): loaded (geometry from the samples, linked into the work folder) or refused.
#include "fuzz/fuzz_common.hpp"
#include "io/errors.hpp"
#include "pipeline/scene.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace phrenic;
  try {
    pipeline::load_scene(fuzz::input_file(data, size, "scene.yaml"));
  } catch (const io::InputError&) {
  }
  return 0;
}
