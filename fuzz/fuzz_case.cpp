// Case files (`phrenic run`'s YAML): loaded (what they name from the samples and test data, linked
// into the work folder) or refused.
#include "fuzz/fuzz_common.hpp"
#include "io/errors.hpp"
#include "pipeline/case.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace phrenic;
  try {
    pipeline::load_case(fuzz::input_file(data, size, "case.yaml"));
  } catch (const io::InputError&) {
  }
  return 0;
}
