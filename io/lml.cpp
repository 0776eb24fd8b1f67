// Reading and canonical writing of CamiTK's LML format (see lml.hpp).
#include "io/lml.hpp"

#include <initializer_list>
#include <optional>
#include <ostream>
#include <pugixml.hpp>
#include <string>
#include <string_view>
#include <utility>

#include "io/input_limits.hpp"
#include "io/xml_util.hpp"

namespace phrenic::io {
namespace {

using xml::escaped;
using xml::fail_unexpected;
using xml::fail_value;
using xml::is;
using xml::number;
using xml::Source;
using xml::tag;
using xml::trimmed;

// ---------------------------------------------------------------------------------------------
// Reading

// The whole of `text` as an atom index (digits only, no sign), or nothing.
std::optional<int> index_of(std::string_view text) {
  if (text.find_first_not_of("0123456789") != std::string_view::npos) return std::nullopt;
  return number<int>(text);
}

// An attribute LML does not define would be silently lost: refuse it.
void check_attributes(const Source& src, pugi::xml_node node,
                      std::initializer_list<std::string_view> known, const char* expected) {
  for (const pugi::xml_attribute attribute : node.attributes()) {
    if (!xml::is_one_of(attribute.name(), known)) {
      src.fail(node, tag(node) + " has an unknown attribute '" + attribute.name() + "' (expected " +
                         expected + ")");
    }
  }
}

// One axis of a direction: absent, "NULL" or a number.
LmlAxis read_axis(const Source& src, pugi::xml_node direction, const char* name) {
  LmlAxis axis;
  const pugi::xml_attribute attribute = direction.attribute(name);
  if (!attribute) return axis;
  const std::string_view text = trimmed(attribute.value());
  if (text == "NULL") {
    axis.state = LmlAxis::State::Null;
  } else if (const std::optional<double> value = number<double>(text)) {
    axis.state = LmlAxis::State::Value;
    axis.value = *value;
  } else {
    fail_value(src, direction, attribute, "a number or NULL");
  }
  return axis;
}

LmlDirection read_direction(const Source& src, pugi::xml_node node) {
  check_attributes(src, node, {"x", "y", "z", "toward"}, "x, y, z or toward");
  LmlDirection direction;
  direction.x = read_axis(src, node, "x");
  direction.y = read_axis(src, node, "y");
  direction.z = read_axis(src, node, "z");
  if (const pugi::xml_attribute toward = node.attribute("toward")) {
    direction.toward = number<int>(trimmed(toward.value()));
    if (!direction.toward) fail_value(src, node, toward, "an atom index");
  }
  return direction;
}

// The text of <appliedTo> or <unit>, without surrounding whitespace.
std::string element_text(pugi::xml_node node) { return std::string(trimmed(node.child_value())); }

bool is_load_type(std::string_view type) {
  return xml::is_one_of(type, {"Translation", "Rotation", "Force", "Pressure", "Acceleration"});
}

// A <load>: its children may come in any order; appliedTo is required, direction and unit
// may appear once each.
LmlLoad read_load(const Source& src, pugi::xml_node node) {
  check_attributes(src, node, {"xsi:type"}, "xsi:type");
  LmlLoad load;
  const pugi::xml_attribute type = node.attribute("xsi:type");
  if (!type) src.fail(node, "<load> has no 'xsi:type' attribute (expected the load type)");
  load.type = type.value();
  if (!is_load_type(load.type)) {
    fail_value(src, node, type, "Translation, Rotation, Force, Pressure or Acceleration");
  }
  bool has_target = false, has_direction = false, has_unit = false;
  // Refuses a second <appliedTo>, <direction> or <unit>.
  const auto once = [&](pugi::xml_node child, bool& seen) {
    if (seen) src.fail(child, "a second " + tag(child) + " in <load> (expected one)");
    seen = true;
  };
  for (const pugi::xml_node child : node.children()) {
    if (is(child, "appliedTo")) {
      once(child, has_target);
      load.applied_to = element_text(child);
      if (load.applied_to.empty()) {
        src.fail(child, "<appliedTo> is empty (expected atom indices or component names)");
      }
    } else if (is(child, "valueEvent")) {
      check_attributes(src, child, {"date", "value"}, "date and value");
      load.events.push_back({xml::required_number<double>(src, child, "date"),
                             xml::required_number<double>(src, child, "value")});
    } else if (is(child, "direction")) {
      once(child, has_direction);
      load.direction = read_direction(src, child);
    } else if (is(child, "unit")) {
      once(child, has_unit);
      load.unit = element_text(child);
    } else {
      fail_unexpected(src, child, node, "<appliedTo>, <valueEvent>, <direction> or <unit>");
    }
  }
  if (!has_target) src.fail(node, "<load> has no <appliedTo> (expected its target atoms)");
  return load;
}

// ---------------------------------------------------------------------------------------------
// Writing

// LML values are printed as a default std::ostream prints them: 6 significant digits.
constexpr int kPrecision = 6;

std::string real(double value) { return xml::real(value, kPrecision); }

void write_axis(std::string& out, const char* name, const LmlAxis& axis) {
  if (axis.state == LmlAxis::State::Absent) return;
  out += std::string(" ") + name + "=\"";
  out += axis.state == LmlAxis::State::Null ? std::string("NULL") : real(axis.value);
  out += "\"";
}

bool is_unset(const LmlDirection& d) {
  const auto absent = [](const LmlAxis& axis) { return axis.state == LmlAxis::State::Absent; };
  return absent(d.x) && absent(d.y) && absent(d.z) && !d.toward;
}

// CamiTK's order: appliedTo, valueEvents, direction, unit, one tab of indentation, a blank line
// after the load. A direction with nothing set and an empty unit are left out.
void write_load(std::string& out, const LmlLoad& load) {
  out += "<load xsi:type=\"" + escaped(load.type) + "\">\n";
  out += "\t<appliedTo>" + escaped(load.applied_to) + "</appliedTo>\n";
  for (const LmlValueEvent& event : load.events) {
    out +=
        "\t<valueEvent date=\"" + real(event.date) + "\" value=\"" + real(event.value) + "\"/>\n";
  }
  if (!is_unset(load.direction)) {
    out += "\t<direction";
    write_axis(out, "x", load.direction.x);
    write_axis(out, "y", load.direction.y);
    write_axis(out, "z", load.direction.z);
    if (load.direction.toward) out += " toward=\"" + std::to_string(*load.direction.toward) + "\"";
    out += "/>\n";
  }
  if (!load.unit.empty()) out += "\t<unit>" + escaped(load.unit) + "</unit>\n";
  out += "</load>\n\n";
}

}  // namespace

double LmlLoad::value_at(double t) const {
  if (events.empty() || t < events.front().date) return 0;
  for (std::size_t i = 0; i + 1 < events.size(); ++i) {
    const LmlValueEvent& a = events[i];
    const LmlValueEvent& b = events[i + 1];
    // a.date <= t < b.date here, so the dates differ.
    if (t < b.date) return a.value + (b.value - a.value) * (t - a.date) / (b.date - a.date);
  }
  return events.back().value;
}

// Entries are separated by commas; one made only of digits ("19") or of digits, a dash and
// digits ("1-10") is an index range, anything else ("component 2") a component name.
std::vector<LmlTarget> parse_applied_to(const std::string& applied_to) {
  std::vector<LmlTarget> targets;
  std::string_view rest(applied_to);
  while (!rest.empty()) {
    const std::size_t comma = rest.find(',');
    const std::string_view entry = trimmed(rest.substr(0, comma));
    rest = comma == std::string_view::npos ? std::string_view() : rest.substr(comma + 1);
    if (entry.empty()) continue;

    const std::size_t dash = entry.find('-');
    const std::optional<int> first = index_of(entry.substr(0, dash));
    const std::optional<int> last =
        dash == std::string_view::npos ? first : index_of(entry.substr(dash + 1));
    LmlTarget target;
    if (first && last) {
      target.first = *first;
      target.last = *last;
    } else {
      target.name = std::string(entry);
    }
    targets.push_back(std::move(target));
  }
  return targets;
}

LmlLoads read_lml(const std::string& path) {
  return parse_lml(xml::read_text_file(path, "LML"), path);
}

LmlLoads parse_lml(const std::string& text, const std::string& origin) {
  const Source src{text, origin};
  // The events are counted in the text, before the document's tree takes room for them.
  std::uint64_t events = 0;
  for (std::size_t at = text.find("<valueEvent"); at != std::string::npos; at = text.find("<valueEvent", at + 1)) ++events;
  check_limit(origin, "value events", events, &Limits::events);
  pugi::xml_document doc;
  const pugi::xml_node root = xml::load_document(src, doc, "loads");
  LmlLoads loads;
  for (const pugi::xml_node child : root.children()) {
    if (!is(child, "load")) fail_unexpected(src, child, root, "<load>");
    loads.loads.push_back(read_load(src, child));
  }
  return loads;
}

void write_lml(std::ostream& out, const LmlLoads& loads) { out << to_lml_string(loads); }

std::string to_lml_string(const LmlLoads& loads) {
  std::string out =
      "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      "<!-- physical model load file -->\n"
      "<loads xmlns='http://www-timc.imag.fr/load'\n"
      "       xmlns:xsi='http://www.w3.org/2001/XMLSchema-instance'>\n";
  for (const LmlLoad& load : loads.loads) write_load(out, load);
  out += "</loads>\n";
  return out;
}

}  // namespace phrenic::io
