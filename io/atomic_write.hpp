// Writing a file so that no reader ever sees it half written: the project's one copy, used by
// every surface writer (io/format_*.cpp), io/vtk.cpp and pipeline::write_file_atomically.
#pragma once
#include <string>

namespace phrenic::io {

// Writes `bytes` to "<path>.tmp-<pid>", then renames it onto `path`; on failure the temporary
// is removed and nothing is left behind. A temporary of path's that a killed writer left (its
// process gone) is removed first. std::runtime_error naming path, the temporary and why.
void write_atomically(const std::string& path, const std::string& bytes);

}  // namespace phrenic::io
