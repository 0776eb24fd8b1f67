// Limits on hostile inputs (docs/robustness.md): what a file may hold or claim, checked before
// memory is allocated for it, and reading a file whole within them. The defaults are far above any
// anatomy phrenic is meant for; the environment variable PHRENIC_LIMITS="name=N,name=N" (names as
// below) overrides them for a run.
#pragma once
#include <cstdint>
#include <string>

namespace phrenic::io {

struct Limits {
  std::uint64_t file_bytes = 1ull << 30;      // file_bytes: a file read whole (1 GiB)
  std::uint64_t line_bytes = 16ull << 20;     // line_bytes: one line of a text file (16 MiB)
  std::uint64_t elements = 100'000'000;       // elements: vertices, faces, cells or points one file declares
  std::uint64_t voxels = 1'000'000'000;       // voxels: a label image's voxels
  std::uint64_t events = 1'000'000;           // events: an LML's value events
  std::uint64_t yaml_nodes = 1'000'000;       // yaml_nodes: a YAML file's nodes, aliases expanded
};

// The limits in force: the defaults, with PHRENIC_LIMITS read once (InputError naming the variable
// for an unknown name or a value that is not a positive whole number).
const Limits& limits();

// InputError "FILE: WHAT: N is over the limit of M (PHRENIC_LIMITS=NAME=... raises it)" when n
// exceeds the limit `member` of limits().
void check_limit(const std::string& file, const std::string& what, std::uint64_t n, std::uint64_t Limits::*member);

// The bytes of a regular file, refused before reading with InputError naming it: missing, not
// accessible, a directory or another non-regular file ("not a KIND file"), over limits().file_bytes,
// or failing to read. An empty file is returned empty: what it means is the format's to say.
std::string read_input_file(const std::string& path, const std::string& kind);

// InputError "FILE:LINE: a line of N bytes is over the limit ..." for the first line of text longer
// than limits().line_bytes.
void check_line_lengths(const std::string& file, const std::string& text);

}  // namespace phrenic::io
