// Small XML helpers shared by the PML and LML readers and writers (pml.cpp, lml.cpp).
// Internal to phrenic_io: it exposes pugixml, which the library links privately.
#pragma once
#include <charconv>
#include <cmath>
#include <cstddef>
#include <initializer_list>
#include <optional>
#include <pugixml.hpp>
#include <string>
#include <string_view>
#include <system_error>
#include <type_traits>

namespace phrenic::io::xml {

// ---------------------------------------------------------------------------------------------
// Reading

// The text being parsed and its name, to build "origin:line: what" messages.
struct Source {
  const std::string& text;
  const std::string& origin;

  // The 1-based line of `offset` in `text` (clamped to the text).
  int line_at(std::ptrdiff_t offset) const;
  // Throws InputError "origin: what".
  [[noreturn]] void fail(const std::string& what) const;
  // Throws InputError "origin:line: what" with the line of `where` (or "origin: what" when
  // pugixml does not know where the node is).
  [[noreturn]] void fail(pugi::xml_node where, const std::string& what) const;
};

// "<name>" for an element, "text" for character data.
std::string tag(pugi::xml_node node);

// Whether the node's name is `name`.
bool is(pugi::xml_node node, const char* name);

// Whether `name` is one of `names`.
bool is_one_of(std::string_view name, std::initializer_list<std::string_view> names);

// `text` with surrounding whitespace removed, as std::from_chars wants it.
std::string_view trimmed(std::string_view text);

// The whole of `text` as a number of type T (finite, for a floating-point T), or nothing.
template <typename T>
std::optional<T> number(std::string_view text) {
  T value{};
  const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (text.empty() || error != std::errc() || end != text.data() + text.size()) return std::nullopt;
  if constexpr (std::is_floating_point_v<T>) {
    if (!std::isfinite(value)) return std::nullopt;
  }
  return value;
}

// Throws: "<node> has name="value" (expected `expected`)".
[[noreturn]] void fail_value(const Source& src, pugi::xml_node node, pugi::xml_attribute attribute,
                             const char* expected);

// Throws: "unexpected <child> in <parent> (expected `expected`)".
[[noreturn]] void fail_unexpected(const Source& src, pugi::xml_node child, pugi::xml_node parent,
                                  const char* expected);

// The attribute `name` of `node`; throws when it is missing, saying what was `expected`.
pugi::xml_attribute required_attribute(const Source& src, pugi::xml_node node, const char* name,
                                       const char* expected);

// A required attribute holding a number of type T ("a number" or "an integer").
template <typename T>
T required_number(const Source& src, pugi::xml_node node, const char* name) {
  const char* expected = std::is_floating_point_v<T> ? "a number" : "an integer";
  const pugi::xml_attribute attribute = required_attribute(src, node, name, expected);
  const std::optional<T> value = number<T>(trimmed(attribute.value()));
  if (!value) fail_value(src, node, attribute, expected);
  return *value;
}

// The bytes of the file at `path`; throws InputError when it cannot be opened, naming the
// expected `format` ("PML", "LML").
std::string read_text_file(const std::string& path, const char* format);

// Parses src.text into `doc` and returns its single root element, which must be named
// `root_name`. Throws InputError for an empty text, malformed XML, a second top-level node or
// another root element.
pugi::xml_node load_document(const Source& src, pugi::xml_document& doc, const char* root_name);

// The first byte of `text` that XML 1.0 cannot hold, not even as a character reference such as
// &#1;: a control character other than tab, line feed and carriage return. Nothing when none is.
std::optional<unsigned char> forbidden_byte(std::string_view text);

// Throws InputError "origin:line: <tag> ... holds the control character 0xNN" for the first
// attribute value or text of `doc` that holds one (pugixml reads them; other XML readers refuse
// the file, and phrenic's writers would write them back). load_document() calls it.
void refuse_forbidden_bytes(const Source& src, const pugi::xml_document& doc);

// ---------------------------------------------------------------------------------------------
// Writing

// A double as a default std::ostream prints it (printf "%.*g"), independent of any locale.
// 17 significant digits already identify every double, so larger precisions print 17; a
// precision below 1 prints 1.
std::string real(double value, int precision);

// Attribute or element text with the characters XML gives a meaning escaped; whitespace other
// than spaces is escaped too, because a parser turns a raw tab or newline in an attribute into
// a space.
std::string escaped(const std::string& text);

}  // namespace phrenic::io::xml
