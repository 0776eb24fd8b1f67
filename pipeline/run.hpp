// phrenic run CASE: the whole pipeline for one patient (docs/case.md).
//
//   check → register → fit (when the case calibrates) → simulate → accuracy (error against run
//   time) → predict (with a trace) → compare (with a reference) → report.json, report.html
//
// Each stage writes its own folder in DIR (DIR/register, DIR/fit, ...) atomically, with a
// stage.json that holds its cache key: the SHA-256 of its inputs' bytes, of the case keys it
// reads and of the keys of the stages it depends on. A second run redoes only the stages whose
// key changed, and says which it took from the cache.
#pragma once
#include <string>

namespace phrenic::pipeline {

struct RunOptions {
  std::string out_dir;
  int threads = -1;       // -1: the case's
  bool quiet = false;
};

// Runs the case; the exit status (0, or 1 when a stage fails while running). io::InputError for a
// case that cannot run (it is checked whole before any stage runs).
int run_case(const std::string& case_path, const RunOptions& options);

}  // namespace phrenic::pipeline
