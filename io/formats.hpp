// Private to phrenic_io's surface formats (io/surface_io.cpp and io/format_*.cpp; nothing else
// includes it): each format's reader and writer, the text helpers they share (one copy each, in
// io/format_common.cpp), and kFormats, the table read_surface() and write_surface() dispatch
// through and whose extensions their "unknown extension" messages list. What each reader keeps
// and each writer stores is said at the top of its io/format_*.cpp.
#pragma once
#include <algorithm>
#include <cstddef>
#include <cstring>
#include <string>
#include <string_view>
#include <vector>

#include "io/surface.hpp"
#include "io/surface_io.hpp"

namespace phrenic::io::formats {

// ---------------------------------------------------------------------------------------------
// Shared helpers (io/format_common.cpp)

// throw InputError("path: what") and InputError("path:line: what").
[[noreturn]] void fail(const std::string& path, const std::string& what);
[[noreturn]] void fail_line(const std::string& path, std::size_t line, const std::string& what);

std::string lower(std::string text);
std::string upper(std::string_view text);
std::string extension_of(const std::string& path);  // lower case, with its dot; "" for none
std::string str(std::size_t n);

// A token as a message can show it: at most 32 characters, other bytes than printable ASCII as
// \xNN.
std::string shown(std::string_view token);
// The first control byte of a name (below 0x20, or 0x7F), as a message names it ("0x01"); ""
// when there is none. A name goes into XML and one-line formats, which cannot hold one.
std::string control_byte(std::string_view name);
// A double as %.17g prints it (every double distinct), whatever the locale.
std::string real17(double value);
// A double for messages (shortest form that reads back the same).
std::string real_text(double value);

bool is_blank(char c);
std::string_view trim(std::string_view text);
void split(std::string_view line, std::vector<std::string_view>& tokens);  // on blanks
std::string_view strip_comment(std::string_view line);                     // from '#' on

// The whole token as a double (std::from_chars: no locale; "nan" and "inf" are numbers here, so
// that a non-finite value is reported as such). A leading '+' is accepted.
bool parse_real(std::string_view token, double& value);
bool parse_integer(std::string_view token, long long& value);

// The lines of a text, numbered from 1, without their '\n' (nor a '\r' before it).
class Lines {
 public:
  explicit Lines(std::string_view text, std::size_t start = 0) : text_(text), pos_(start) {}
  bool next(std::string_view& line) {
    if (pos_ >= text_.size()) return false;
    std::size_t end = text_.find('\n', pos_);
    if (end == std::string_view::npos) end = text_.size();
    line = text_.substr(pos_, end - pos_);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    pos_ = end + 1;
    ++number_;
    return true;
  }
  std::size_t number() const { return number_; }  // of the line next() returned last
  std::size_t offset() const { return std::min(pos_, text_.size()); }  // where the next starts

 private:
  std::string_view text_;
  std::size_t pos_ = 0;
  std::size_t number_ = 0;
};

// Where the text starts: after a UTF-8 byte order mark, if there is one.
std::size_t text_start(const std::string& text);
// Text formats hold no NUL byte: one means a binary or garbage file.
void require_text(const std::string& path, const std::string& text, const char* format);

// A polygon split as a fan from its first vertex, and the note that counts such polygons.
void add_fan(Surface& s, const std::vector<int>& polygon);
std::string polygons_note(std::size_t polygons);

bool host_little_endian();

// Appends value's bytes, little endian.
template <class T>
void put_le(std::string& out, T value) {
  unsigned char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  if (!host_little_endian()) std::reverse(bytes, bytes + sizeof(T));
  out.append(reinterpret_cast<const char*>(bytes), sizeof(T));
}

// Refuses (std::invalid_argument, before anything is written) what the file could not hold.
void check_writable(const std::string& path, const Surface& s, bool point_data, bool float32);

// ---------------------------------------------------------------------------------------------
// The formats. A reader gets the file's bytes, already read by read_surface() (missing, empty
// and unreadable files refused there); read_surface() then checks its result (finish()). A
// writer checks what it must, then writes through io::write_atomically (io/atomic_write.hpp).

using Reader = ReadResult (*)(const std::string& path, const std::string& bytes);
using Writer = void (*)(const std::string& path, const Surface& surface);

ReadResult read_stl(const std::string& path, const std::string& bytes);    // format_stl.cpp
void write_stl(const std::string& path, const Surface& surface);
ReadResult read_obj(const std::string& path, const std::string& bytes);    // format_obj.cpp
void write_obj(const std::string& path, const Surface& surface);
ReadResult read_ply(const std::string& path, const std::string& bytes);    // format_ply.cpp
void write_ply(const std::string& path, const Surface& surface);
ReadResult read_off(const std::string& path, const std::string& bytes);    // format_off.cpp
ReadResult read_vtk(const std::string& path, const std::string& bytes);    // format_vtk_legacy.cpp
void write_vtk(const std::string& path, const Surface& surface);
ReadResult read_pml_surface(const std::string& path, const std::string& bytes);   // format_pml_surface.cpp
void write_pml_surface(const std::string& path, const Surface& surface);
// Readers and writers that live elsewhere, adapted in surface_io.cpp: assimp, io/vtk.hpp.
ReadResult read_gltf(const std::string& path, const std::string& bytes);
ReadResult read_vtp_surface(const std::string& path, const std::string& bytes);
void write_vtp_surface(const std::string& path, const Surface& surface);

struct Format {
  const char* extension;   // lower case, with its dot
  Reader read;
  Writer write;            // nullptr: read only
  const char* exactness;   // what a write then a read gives back
  // Where the extension comes in the list of writable ones (VTP, phrenic's own, first): the
  // "cannot write" message lists them in this order, as it did before this table. -1: read only.
  int write_rank;
};

// In the order the "unknown extension" message lists the readable extensions.
inline constexpr Format kFormats[] = {
    {".stl", read_stl, write_stl,
     "float32: coordinates rounded to the nearest float, exact from then on; lines, point data, "
     "regions and unused vertices are not stored",
     1},
    {".obj", read_obj, write_obj,
     "exact: doubles round-trip bit for bit (%.17g); regions as groups; point data not stored", 3},
    {".ply", read_ply, write_ply,
     "exact: binary doubles round-trip bit for bit; point data and regions not stored", 2},
    {".off", read_off, nullptr, "reads only", -1},
    {".gltf", read_gltf, nullptr, "reads only (assimp; float32 coordinates)", -1},
    {".glb", read_gltf, nullptr, "reads only (assimp; float32 coordinates)", -1},
    {".vtk", read_vtk, write_vtk,
     "exact: doubles round-trip bit for bit (%.17g); point data kept; regions not stored", 4},
    {".vtp", read_vtp_surface, write_vtp_surface,
     "exact: doubles round-trip bit for bit (17 digits); point data and regions kept (Region, "
     "RegionNames)",
     0},
    {".pml", read_pml_surface, write_pml_surface,
     "exact: doubles round-trip bit for bit (precision 17); regions as components; point data "
     "not stored",
     5},
};

}  // namespace phrenic::io::formats
