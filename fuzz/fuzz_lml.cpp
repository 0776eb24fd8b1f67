// LML (the authors' loads): read or refused; what is read is written and read again, and the
// second writing equals the first.
#include <string>

#include "fuzz/fuzz_common.hpp"
#include "io/errors.hpp"
#include "io/lml.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace phrenic;
  io::LmlLoads loads;
  try {
    loads = io::parse_lml(std::string(reinterpret_cast<const char*>(data), size), "fuzz.lml");
  } catch (const io::InputError&) {
    return 0;
  }
  const std::string once = io::to_lml_string(loads);
  io::LmlLoads again;
  try {
    again = io::parse_lml(once, "written.lml");
  } catch (const io::InputError& e) {
    fuzz::violated(std::string("the LML written from read loads is refused: ") + e.what());
  }
  if (io::to_lml_string(again) != once) fuzz::violated("LML round trip changed the loads");
  return 0;
}
