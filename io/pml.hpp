// CamiTK's physical model format (PML): atoms, structural components, cells, multi-components.
//
// read_pml() keeps everything a PML file holds (names, modes, colours, custom properties in the
// order CamiTK writes them), so that write_pml() prints the canonical form CamiTK itself writes:
// reading then writing a canonical file reproduces it byte for byte. Coordinates are printed
// like C++ streams print a double by default (6 significant digits), as CamiTK does; pass a
// larger precision to keep full double precision in files phrenic makes.
#pragma once
#include <Eigen/Core>
#include <iosfwd>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace phrenic::io {

// Attributes other than the ones PML defines, kept as text, sorted by name (CamiTK's order).
using CustomProperties = std::map<std::string, std::string>;

struct PmlAtom {
  int index = 0;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  std::optional<std::string> name;
  CustomProperties properties;   // e.g. "mass"
};

struct PmlColor {
  double r = 0, g = 0, b = 0, a = 1;
};

struct PmlCell {
  int index = 0;
  std::string type;              // TRIANGLE, POLY_LINE, POLY_VERTEX, HEXAHEDRON, ...
  std::optional<std::string> name;
  CustomProperties properties;   // e.g. "phymulType"
  std::vector<int> atoms;        // atom indices (atomRef)
  std::optional<PmlColor> color; // a cell may carry its own colour (icosahedron.pml does)
};

// A structural component holds either cells or atom references (never both).
struct PmlStructuralComponent {
  std::string name;
  std::optional<std::string> mode;
  CustomProperties properties;
  std::optional<PmlColor> color;
  std::vector<PmlCell> cells;
  std::vector<int> atom_refs;
};

struct PmlMultiComponent {
  std::string name;
  CustomProperties properties;
  std::vector<PmlStructuralComponent> components;
  std::vector<PmlMultiComponent> children;   // nested multi-components, in file order
  // order of structural components and nested multi-components as they appear in the file:
  // true = next structural component, false = next nested multi-component
  std::vector<bool> order;
};

struct PmlModel {
  std::string name;
  CustomProperties properties;
  PmlStructuralComponent atoms;                       // the atom list's name, mode, properties
                                                      // and colour (no cells, no atom_refs)
  std::vector<PmlAtom> atom_list;                     // in file order
  std::optional<PmlMultiComponent> exclusive;
  std::optional<PmlMultiComponent> informative;

  // Position of the atom with this index in atom_list, or -1.
  int find_atom(int index) const;
  // Every structural component (exclusive first, then informative), depth first.
  std::vector<const PmlStructuralComponent*> structural_components() const;
};

// Throws InputError naming the file and the element/line when the file is not valid PML.
PmlModel read_pml(const std::string& path);
PmlModel parse_pml(const std::string& text, const std::string& origin);
// `precision` applies to atom coordinates (17 and above keep every double exactly); colours are
// always printed with 6 digits.
void write_pml(std::ostream& out, const PmlModel& model, int precision = 6);
std::string to_pml_string(const PmlModel& model, int precision = 6);

}  // namespace phrenic::io
