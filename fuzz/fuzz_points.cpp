// Point files (`phrenic distance`'s input): read or refused; every point read is finite.
#include "fuzz/fuzz_common.hpp"
#include "io/errors.hpp"
#include "pipeline/compare.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace phrenic;
  try {
    for (const auto& p : pipeline::read_points(fuzz::input_file(data, size, "points.csv")))
      if (!p.allFinite()) fuzz::violated("a non-finite point was read");
  } catch (const io::InputError&) {
  }
  return 0;
}
