// PML (the authors' XML model): read or refused; what is read is written at full precision and
// read again, and the second writing equals the first (write(read(write(m))) == write(m)).
#include <string>

#include "fuzz/fuzz_common.hpp"
#include "io/errors.hpp"
#include "io/pml.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace phrenic;
  io::PmlModel model;
  try {
    model = io::parse_pml(std::string(reinterpret_cast<const char*>(data), size), "fuzz.pml");
  } catch (const io::InputError&) {
    return 0;
  }
  const std::string once = io::to_pml_string(model, 17);
  io::PmlModel again;
  try {
    again = io::parse_pml(once, "written.pml");
  } catch (const io::InputError& e) {
    fuzz::violated(std::string("the PML written from a read model is refused: ") + e.what());
  }
  if (io::to_pml_string(again, 17) != once) fuzz::violated("PML round trip changed the model");
  return 0;
}
