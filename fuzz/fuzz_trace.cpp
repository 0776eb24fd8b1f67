// Breathing traces: read or refused; what is read has finite values at strictly increasing times.
#include <cmath>

#include "fuzz/fuzz_common.hpp"
#include "io/errors.hpp"
#include "io/trace.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace phrenic;
  try {
    const io::Trace trace = io::read_trace(fuzz::input_file(data, size, "trace.csv"));
    if (trace.t.size() != trace.value.size() || trace.t.size() < 2) fuzz::violated("a trace of fewer than 2 samples");
    for (std::size_t i = 0; i < trace.t.size(); ++i) {
      if (!std::isfinite(trace.t[i]) || !std::isfinite(trace.value[i])) fuzz::violated("a non-finite sample");
      if (i > 0 && !(trace.t[i] > trace.t[i - 1])) fuzz::violated("time does not increase");
    }
  } catch (const io::InputError&) {
  }
  return 0;
}
