// Errors raised at the edge, when a file cannot be used.
#pragma once
#include <stdexcept>
#include <string>

namespace phrenic::io {

// A file that cannot be read or does not say what it must. The message names the file, the place
// in it (line, element) and what was expected; the command line prints it after "error: " and
// exits with status 2.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace phrenic::io
