// Reading and canonical writing of CamiTK's PML format (see pml.hpp).
#include "io/pml.hpp"

#include <initializer_list>
#include <optional>
#include <ostream>
#include <pugixml.hpp>
#include <string>
#include <string_view>
#include <unordered_set>

#include "io/xml_util.hpp"

namespace phrenic::io {
namespace {

using xml::escaped;
using xml::fail_unexpected;
using xml::is;
using xml::real;
using xml::required_attribute;
using xml::required_number;
using xml::Source;
using xml::tag;

// ---------------------------------------------------------------------------------------------
// Reading

std::optional<std::string> optional_text(pugi::xml_node node, const char* name) {
  const pugi::xml_attribute attribute = node.attribute(name);
  if (!attribute) return std::nullopt;
  return std::string(attribute.value());
}

// Every attribute PML does not define for this element, kept as text.
CustomProperties custom_properties(pugi::xml_node node,
                                   std::initializer_list<std::string_view> known) {
  CustomProperties properties;
  for (const pugi::xml_attribute attribute : node.attributes()) {
    if (!xml::is_one_of(attribute.name(), known)) properties[attribute.name()] = attribute.value();
  }
  return properties;
}

// Reads one PML document; remembers atom indices to check every atomRef against them.
class PmlReader {
 public:
  explicit PmlReader(const Source& src) : src_(src) {}

  // `root` is the <physicalModel> element.
  PmlModel read(pugi::xml_node root) {
    PmlModel model;
    model.name = root.attribute("name").value();
    model.properties = custom_properties(root, {"name", "nrOfAtoms", "nrOfExclusiveComponents",
                                                "nrOfInformativeComponents", "nrOfCells"});
    // The atoms come first whatever the element order, so that atomRefs can be checked.
    const pugi::xml_node atoms = single_child(root, "atoms");
    if (!atoms) src_.fail(root, "<physicalModel> has no <atoms> (expected the atom list)");
    read_atoms(atoms, model);
    single_child(root, "exclusiveComponents");
    single_child(root, "informativeComponents");
    for (const pugi::xml_node child : root.children()) {
      if (is(child, "atoms")) continue;
      if (is(child, "exclusiveComponents")) {
        model.exclusive = read_component_root(child);
      } else if (is(child, "informativeComponents")) {
        model.informative = read_component_root(child);
      } else {
        fail_unexpected(src_, child, root,
                        "<atoms>, <exclusiveComponents> or <informativeComponents>");
      }
    }
    return model;
  }

 private:
  // The child with this name, or null; more than one is an error.
  pugi::xml_node single_child(pugi::xml_node parent, const char* name) const {
    const pugi::xml_node first = parent.child(name);
    const pugi::xml_node second = first.next_sibling(name);
    if (second) {
      src_.fail(second, "a second " + tag(second) + " in " + tag(parent) + " (expected one)");
    }
    return first;
  }

  void read_atoms(pugi::xml_node atoms, PmlModel& model) {
    const pugi::xml_node list = single_child(atoms, "structuralComponent");
    if (!list) src_.fail(atoms, "<atoms> has no <structuralComponent> (expected the atom list)");
    for (const pugi::xml_node child : atoms.children()) {
      if (child != list) fail_unexpected(src_, child, atoms, "one <structuralComponent>");
    }
    model.atoms = read_structural(list, &model.atom_list);
  }

  PmlAtom read_atom(pugi::xml_node atom) {
    const pugi::xml_node properties = single_child(atom, "atomProperties");
    if (!properties) src_.fail(atom, "<atom> has no <atomProperties> (expected index and x, y, z)");
    for (const pugi::xml_node child : atom.children()) {
      if (child != properties) fail_unexpected(src_, child, atom, "one <atomProperties>");
    }
    PmlAtom result;
    result.index = required_number<int>(src_, properties, "index");
    result.position = {required_number<double>(src_, properties, "x"),
                       required_number<double>(src_, properties, "y"),
                       required_number<double>(src_, properties, "z")};
    result.name = optional_text(properties, "name");
    result.properties = custom_properties(properties, {"index", "x", "y", "z", "name"});
    if (!atom_indices_.insert(result.index).second) {
      src_.fail(properties, "<atomProperties> index=\"" + std::to_string(result.index) +
                                "\" is used twice (expected unique atom indices)");
    }
    return result;
  }

  int read_atom_ref(pugi::xml_node ref) const {
    const int index = required_number<int>(src_, ref, "index");
    if (atom_indices_.count(index) == 0) {
      src_.fail(ref, "<atomRef> index=\"" + std::to_string(index) +
                         "\" names no atom (expected an index listed in <atoms>)");
    }
    return index;
  }

  PmlColor read_color(pugi::xml_node node) const {
    PmlColor color;
    double* channels[] = {&color.r, &color.g, &color.b, &color.a};
    const char* names[] = {"r", "g", "b", "a"};
    for (int i = 0; i < 4; ++i) {
      if (node.attribute(names[i])) *channels[i] = required_number<double>(src_, node, names[i]);
    }
    return color;
  }

  PmlCell read_cell(pugi::xml_node cell) const {
    const pugi::xml_node properties = single_child(cell, "cellProperties");
    if (!properties) src_.fail(cell, "<cell> has no <cellProperties> (expected index and type)");
    PmlCell result;
    result.index = required_number<int>(src_, properties, "index");
    result.type = required_attribute(src_, properties, "type", "a cell type").value();
    result.name = optional_text(properties, "name");
    result.properties = custom_properties(properties, {"index", "type", "name"});
    if (const pugi::xml_node color = single_child(cell, "color")) result.color = read_color(color);
    for (const pugi::xml_node child : cell.children()) {
      if (is(child, "atomRef")) {
        result.atoms.push_back(read_atom_ref(child));
      } else if (child != properties && !is(child, "color") && !is(child, "nrOfStructures")) {
        fail_unexpected(src_, child, cell,
                        "<cellProperties>, <color>, <nrOfStructures> or <atomRef>");
      }
    }
    return result;
  }

  // A structural component; atoms != nullptr for the atom list, which holds <atom> elements
  // instead of cells or atomRefs. <nrOfStructures> is recomputed on writing, so it is skipped.
  PmlStructuralComponent read_structural(pugi::xml_node node, std::vector<PmlAtom>* atoms) {
    PmlStructuralComponent sc;
    sc.name = node.attribute("name").value();
    sc.mode = optional_text(node, "mode");
    sc.properties = custom_properties(node, {"name", "mode"});
    if (const pugi::xml_node color = single_child(node, "color")) sc.color = read_color(color);
    for (const pugi::xml_node child : node.children()) {
      if (is(child, "color") || is(child, "nrOfStructures")) continue;
      if (atoms && is(child, "atom")) {
        atoms->push_back(read_atom(child));
      } else if (!atoms && is(child, "cell")) {
        sc.cells.push_back(read_cell(child));
      } else if (!atoms && is(child, "atomRef")) {
        sc.atom_refs.push_back(read_atom_ref(child));
      } else {
        fail_unexpected(src_, child, node,
                        atoms ? "<color>, <nrOfStructures> or <atom>"
                              : "<color>, <nrOfStructures>, <cell> or <atomRef>");
      }
    }
    if (!sc.cells.empty() && !sc.atom_refs.empty()) {
      src_.fail(node, "<structuralComponent name=\"" + sc.name +
                          "\"> holds both cells and atomRefs (expected one kind)");
    }
    return sc;
  }

  PmlMultiComponent read_multi(pugi::xml_node node) {
    PmlMultiComponent mc;
    mc.name = node.attribute("name").value();
    mc.properties = custom_properties(node, {"name"});
    for (const pugi::xml_node child : node.children()) {
      if (is(child, "structuralComponent")) {
        mc.components.push_back(read_structural(child, nullptr));
        mc.order.push_back(true);
      } else if (is(child, "multiComponent")) {
        mc.children.push_back(read_multi(child));
        mc.order.push_back(false);
      } else {
        fail_unexpected(src_, child, node, "<structuralComponent> or <multiComponent>");
      }
    }
    return mc;
  }

  // <exclusiveComponents> or <informativeComponents>: at most one top multiComponent.
  std::optional<PmlMultiComponent> read_component_root(pugi::xml_node node) {
    const pugi::xml_node multi = single_child(node, "multiComponent");
    for (const pugi::xml_node child : node.children()) {
      if (child != multi) fail_unexpected(src_, child, node, "one <multiComponent>");
    }
    if (!multi) return std::nullopt;
    return read_multi(multi);
  }

  const Source& src_;
  std::unordered_set<int> atom_indices_;
};

// ---------------------------------------------------------------------------------------------
// Writing

// Colours are display values: always printed with CamiTK's default 6 digits.
constexpr int kColorPrecision = 6;

// Calls on_component / on_multi for the members of a multi-component in file order (`order`),
// then for any members `order` does not account for (a model built in code).
template <typename OnComponent, typename OnMulti>
void for_each_member(const PmlMultiComponent& mc, OnComponent on_component, OnMulti on_multi) {
  std::size_t next_component = 0, next_multi = 0;
  for (const bool is_component : mc.order) {
    if (is_component && next_component < mc.components.size()) {
      on_component(mc.components[next_component++]);
    } else if (!is_component && next_multi < mc.children.size()) {
      on_multi(mc.children[next_multi++]);
    }
  }
  while (next_component < mc.components.size()) on_component(mc.components[next_component++]);
  while (next_multi < mc.children.size()) on_multi(mc.children[next_multi++]);
}

std::size_t count_cells(const PmlMultiComponent& mc) {
  std::size_t count = 0;
  for (const auto& sc : mc.components) count += sc.cells.size();
  for (const auto& child : mc.children) count += count_cells(child);
  return count;
}

class PmlWriter {
 public:
  PmlWriter(std::string& out, int precision) : out_(out), precision_(precision) {}

  void model(const PmlModel& m) {
    out_ +=
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
        "<!-- physical model (PML) is a generic representation for 3D physical model.\n"
        "     PML supports not continuous indexes and multiple non-exclusive labelling.\n"
        "  --> \n";
    // CamiTK puts name and nrOfAtoms on the first line, then one attribute per line.
    out_ += "<physicalModel";
    if (!m.name.empty()) attribute("name", m.name);
    attribute("nrOfAtoms", std::to_string(m.atom_list.size()));
    out_ += "\n";
    if (m.exclusive) line_attribute("nrOfExclusiveComponents", member_count(*m.exclusive));
    if (m.informative) line_attribute("nrOfInformativeComponents", member_count(*m.informative));
    const std::size_t cells = (m.exclusive ? count_cells(*m.exclusive) : 0) +
                              (m.informative ? count_cells(*m.informative) : 0);
    line_attribute("nrOfCells", std::to_string(cells));
    for (const auto& [key, value] : m.properties) line_attribute(key, value);
    out_ += ">\n";

    out_ += "<!-- list of atoms: -->\n<atoms>\n";
    structural_open(m.atoms, m.atom_list.size());
    for (const PmlAtom& a : m.atom_list) atom(a);
    out_ += "</structuralComponent>\n</atoms>\n";
    if (m.exclusive) {
      out_ += "<!-- list of exclusive components : -->\n<exclusiveComponents>\n";
      multi(*m.exclusive);
      out_ += "</exclusiveComponents>\n";
    }
    if (m.informative) {
      out_ += "<!-- list of informative components : -->\n<informativeComponents>\n";
      multi(*m.informative);
      out_ += "</informativeComponents>\n";
    }
    out_ += "</physicalModel>\n";
  }

 private:
  static std::string member_count(const PmlMultiComponent& mc) {
    return std::to_string(mc.components.size() + mc.children.size());
  }

  void attribute(const std::string& key, const std::string& value) {
    out_ += " " + key + "=\"" + escaped(value) + "\"";
  }
  void line_attribute(const std::string& key, const std::string& value) {
    attribute(key, value);
    out_ += "\n";
  }
  void properties(const CustomProperties& props) {
    for (const auto& [key, value] : props) attribute(key, value);
  }
  void structure_count(std::size_t count) {
    out_ += "<nrOfStructures value=\"" + std::to_string(count) + "\"/>\n";
  }
  void color(const PmlColor& c) {
    out_ += "<color r=\"" + real(c.r, kColorPrecision) + "\" g=\"" + real(c.g, kColorPrecision) +
            "\" b=\"" + real(c.b, kColorPrecision) + "\" a=\"" + real(c.a, kColorPrecision) +
            "\"/>\n";
  }
  void atom_ref(int index) { out_ += "<atomRef index=\"" + std::to_string(index) + "\"/>\n"; }

  void atom(const PmlAtom& a) {
    out_ += "<atom>\n<atomProperties";
    attribute("index", std::to_string(a.index));
    attribute("x", real(a.position.x(), precision_));
    attribute("y", real(a.position.y(), precision_));
    attribute("z", real(a.position.z(), precision_));
    if (a.name) attribute("name", *a.name);
    properties(a.properties);
    out_ += "/>\n</atom>\n";
  }

  void cell(const PmlCell& c) {
    out_ += "<cell>\n<cellProperties";
    attribute("index", std::to_string(c.index));
    attribute("type", c.type);
    if (c.name) attribute("name", *c.name);
    properties(c.properties);
    out_ += "/>\n";
    if (c.color) color(*c.color);
    structure_count(c.atoms.size());
    for (const int index : c.atoms) atom_ref(index);
    out_ += "</cell>\n";
  }

  // The opening tag, colour and structure count every structural component starts with.
  void structural_open(const PmlStructuralComponent& sc, std::size_t count) {
    out_ += "<structuralComponent";
    attribute("name", sc.name);
    if (sc.mode) attribute("mode", *sc.mode);
    properties(sc.properties);
    out_ += ">\n";
    if (sc.color) color(*sc.color);
    structure_count(count);
  }

  void structural(const PmlStructuralComponent& sc) {
    structural_open(sc, sc.cells.size() + sc.atom_refs.size());
    for (const PmlCell& c : sc.cells) cell(c);
    for (const int index : sc.atom_refs) atom_ref(index);
    out_ += "</structuralComponent>\n";
  }

  void multi(const PmlMultiComponent& mc) {
    out_ += "<multiComponent";
    attribute("name", mc.name);
    properties(mc.properties);
    out_ += ">\n";
    for_each_member(
        mc, [this](const PmlStructuralComponent& sc) { structural(sc); },
        [this](const PmlMultiComponent& child) { multi(child); });
    out_ += "</multiComponent>\n";
  }

  std::string& out_;
  int precision_;
};

void collect_components(const PmlMultiComponent& mc,
                        std::vector<const PmlStructuralComponent*>& out) {
  for_each_member(
      mc, [&out](const PmlStructuralComponent& sc) { out.push_back(&sc); },
      [&out](const PmlMultiComponent& child) { collect_components(child, out); });
}

}  // namespace

int PmlModel::find_atom(int index) const {
  for (std::size_t i = 0; i < atom_list.size(); ++i) {
    if (atom_list[i].index == index) return static_cast<int>(i);
  }
  return -1;
}

std::vector<const PmlStructuralComponent*> PmlModel::structural_components() const {
  std::vector<const PmlStructuralComponent*> result;
  if (exclusive) collect_components(*exclusive, result);
  if (informative) collect_components(*informative, result);
  return result;
}

PmlModel read_pml(const std::string& path) {
  return parse_pml(xml::read_text_file(path, "PML"), path);
}

PmlModel parse_pml(const std::string& text, const std::string& origin) {
  const Source src{text, origin};
  pugi::xml_document doc;
  return PmlReader(src).read(xml::load_document(src, doc, "physicalModel"));
}

void write_pml(std::ostream& out, const PmlModel& model, int precision) {
  out << to_pml_string(model, precision);
}

std::string to_pml_string(const PmlModel& model, int precision) {
  std::string text;
  PmlWriter(text, precision).model(model);
  return text;
}

}  // namespace phrenic::io
