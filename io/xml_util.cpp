// Small XML helpers shared by the PML and LML readers and writers (see xml_util.hpp).
#include "io/xml_util.hpp"

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <vector>

#include "io/errors.hpp"
#include "io/input_limits.hpp"

namespace phrenic::io::xml {
namespace {

// The document element; pugixml accepts more than one, XML does not.
pugi::xml_node single_root(const Source& src, const pugi::xml_document& doc) {
  const pugi::xml_node root = doc.document_element();
  for (const pugi::xml_node node : doc.children()) {
    if (node != root) {
      src.fail(node, "unexpected " + tag(node) + " outside " + tag(root) +
                         " (expected one root element)");
    }
  }
  return root;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Reading

int Source::line_at(std::ptrdiff_t offset) const {
  offset = std::clamp<std::ptrdiff_t>(offset, 0, static_cast<std::ptrdiff_t>(text.size()));
  return 1 + static_cast<int>(std::count(text.begin(), text.begin() + offset, '\n'));
}

void Source::fail(const std::string& what) const { throw InputError(origin + ": " + what); }

void Source::fail(pugi::xml_node where, const std::string& what) const {
  const std::ptrdiff_t offset = where.offset_debug();
  if (offset < 0) fail(what);
  throw InputError(origin + ":" + std::to_string(line_at(offset)) + ": " + what);
}

std::string tag(pugi::xml_node node) {
  if (node.type() != pugi::node_element) return "text";
  return "<" + std::string(node.name()) + ">";
}

bool is(pugi::xml_node node, const char* name) { return std::string_view(node.name()) == name; }

bool is_one_of(std::string_view name, std::initializer_list<std::string_view> names) {
  return std::find(names.begin(), names.end(), name) != names.end();
}

std::string_view trimmed(std::string_view text) {
  const auto first = text.find_first_not_of(" \t\r\n");
  if (first == std::string_view::npos) return {};
  return text.substr(first, text.find_last_not_of(" \t\r\n") - first + 1);
}

void fail_value(const Source& src, pugi::xml_node node, pugi::xml_attribute attribute,
                const char* expected) {
  src.fail(node, tag(node) + " has " + attribute.name() + "=\"" + attribute.value() +
                     "\" (expected " + expected + ")");
}

void fail_unexpected(const Source& src, pugi::xml_node child, pugi::xml_node parent,
                     const char* expected) {
  src.fail(child,
           "unexpected " + tag(child) + " in " + tag(parent) + " (expected " + expected + ")");
}

pugi::xml_attribute required_attribute(const Source& src, pugi::xml_node node, const char* name,
                                       const char* expected) {
  const pugi::xml_attribute attribute = node.attribute(name);
  if (!attribute) {
    src.fail(node, tag(node) + " has no '" + name + "' attribute (expected " + expected + ")");
  }
  return attribute;
}

std::string read_text_file(const std::string& path, const char* format) { return read_input_file(path, format); }

pugi::xml_node load_document(const Source& src, pugi::xml_document& doc, const char* root_name) {
  if (trimmed(src.text).empty()) {
    src.fail("the file is empty (expected a <" + std::string(root_name) + "> document)");
  }
  const pugi::xml_parse_result parsed = doc.load_buffer(src.text.data(), src.text.size());
  if (!parsed) {
    throw InputError(src.origin + ":" + std::to_string(src.line_at(parsed.offset)) +
                     ": malformed XML: " + parsed.description() + " (expected well-formed XML)");
  }
  refuse_forbidden_bytes(src, doc);
  const pugi::xml_node root = single_root(src, doc);
  if (!is(root, root_name)) {
    src.fail(root, "the root element is " + tag(root) + " (expected <" + root_name + ">)");
  }
  return root;
}

std::optional<unsigned char> forbidden_byte(std::string_view text) {
  for (const char c : text) {
    const auto byte = static_cast<unsigned char>(c);
    if (byte < 0x20 && byte != '\t' && byte != '\n' && byte != '\r') return byte;
  }
  return std::nullopt;
}

void refuse_forbidden_bytes(const Source& src, const pugi::xml_document& doc) {
  const auto refuse = [&](pugi::xml_node node, const std::string& what, unsigned char byte) {
    char code[8];
    std::snprintf(code, sizeof code, "0x%02X", byte);
    src.fail(node, what + " holds the control character " + code + ", which XML cannot hold");
  };
  std::vector<pugi::xml_node> pending{doc};
  while (!pending.empty()) {
    const pugi::xml_node node = pending.back();
    pending.pop_back();
    for (const pugi::xml_attribute a : node.attributes()) {
      if (const auto byte = forbidden_byte(a.value())) refuse(node, tag(node) + "'s " + a.name(), *byte);
    }
    if (node.type() == pugi::node_pcdata || node.type() == pugi::node_cdata) {
      if (const auto byte = forbidden_byte(node.value())) refuse(node, "the text in " + tag(node.parent()), *byte);
    }
    for (pugi::xml_node child = node.last_child(); child; child = child.previous_sibling()) pending.push_back(child);   // document order
  }
}

// ---------------------------------------------------------------------------------------------
// Writing

std::string real(double value, int precision) {
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, value,
                                    std::chars_format::general, std::clamp(precision, 1, 17));
  return std::string(buffer, result.ptr);
}

std::string escaped(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (const char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\t': out += "&#9;"; break;
      case '\n': out += "&#10;"; break;
      case '\r': out += "&#13;"; break;
      default: out += c;
    }
  }
  return out;
}

}  // namespace phrenic::io::xml
