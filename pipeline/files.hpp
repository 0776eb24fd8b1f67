// Writing output files so that a failure leaves nothing behind.
#pragma once
#include <string>

namespace phrenic::pipeline {

// Writes text to path.tmp-PID, then renames it onto path; throws std::runtime_error naming the
// path when it cannot, leaving no temporary behind.
void write_file_atomically(const std::string& path, const std::string& text);

}  // namespace phrenic::pipeline
