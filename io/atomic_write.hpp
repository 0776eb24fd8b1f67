// Writing a file so that no reader ever sees it half written: io's one copy, used by every
// surface writer (io/format_*.cpp) and by io/vtk.cpp. pipeline::write_file_atomically
// (pipeline/files.hpp) does the same for the pipeline's files; io does not depend on pipeline,
// hence this one.
#pragma once
#include <string>

namespace phrenic::io {

// Writes `bytes` to "<path>.tmp-<pid>", then renames it onto `path`; on failure the temporary
// is removed and nothing is left behind. std::runtime_error naming path, the temporary and why.
void write_atomically(const std::string& path, const std::string& bytes);

}  // namespace phrenic::io
