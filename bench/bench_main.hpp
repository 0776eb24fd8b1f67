// Every bench program's main: its run(argc, argv), with every failure ending in one `error:` line
// (exit 2 for an input error, 1 otherwise), never an uncaught exception.
#pragma once
#include <cstdio>
#include <exception>

#include "io/errors.hpp"

namespace phrenic::bench {

template <class Run>
int guarded_main(Run run, int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const io::InputError& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
}

}  // namespace phrenic::bench
