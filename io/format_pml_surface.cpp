// PML as a surface (CamiTK's format, io/pml.hpp): the triangles of a physical model, and a
// surface written as one.
//
// Read: vertices are the atoms in file order, triangles the TRIANGLE cells of every structural
// component (exclusive, then informative), one region per component holding triangles;
// POLY_LINE cells become line segments; other cells are ignored (noted).
// Write: one atom per vertex (index = vertex index), one structural component per region holding
// its TRIANGLE cells (one component "surface" without regions), lines as POLY_LINE cells in a
// component "lines", written with io::to_pml_string at precision 17 (exact). Triangles come back
// grouped by region, so their order survives only when each region's triangles are contiguous.
// Point data is not stored.
#include <filesystem>
#include <map>
#include <string>
#include <unordered_map>
#include <vector>

#include "io/atomic_write.hpp"
#include "io/formats.hpp"
#include "io/pml.hpp"

namespace phrenic::io::formats {

namespace {

namespace fs = std::filesystem;

std::string pml_text(const std::string& path, const Surface& s) {
  PmlModel model;
  model.name = fs::path(path).stem().string();
  model.atoms.name = "element list";
  model.atom_list.reserve(s.vertices.size());
  for (std::size_t i = 0; i < s.vertices.size(); ++i) {
    PmlAtom atom;
    atom.index = static_cast<int>(i);
    atom.position = s.vertices[i];
    model.atom_list.push_back(atom);
  }
  PmlMultiComponent regions;
  regions.name = "Regions";
  const bool labelled = !s.triangle_region.empty();
  const std::size_t n_components = labelled ? s.region_names.size() : 1;
  std::vector<PmlStructuralComponent> components(n_components);
  for (std::size_t r = 0; r < n_components; ++r) {
    components[r].name = labelled ? s.region_names[r] : "surface";
  }
  int cell_index = 0;
  for (std::size_t t = 0; t < s.triangles.size(); ++t) {
    PmlCell cell;
    cell.type = "TRIANGLE";
    cell.atoms.assign(s.triangles[t].begin(), s.triangles[t].end());
    components[labelled ? s.triangle_region[t] : 0].cells.push_back(std::move(cell));
  }
  if (!s.lines.empty()) {
    PmlStructuralComponent lines;
    lines.name = "lines";
    for (const auto& l : s.lines) {
      PmlCell cell;
      cell.type = "POLY_LINE";
      cell.atoms = {l[0], l[1]};
      lines.cells.push_back(std::move(cell));
    }
    components.push_back(std::move(lines));
  }
  for (PmlStructuralComponent& sc : components) {
    if (sc.cells.empty()) continue;
    for (PmlCell& cell : sc.cells) cell.index = cell_index++;
    regions.components.push_back(std::move(sc));
    regions.order.push_back(true);
  }
  model.exclusive = std::move(regions);
  return to_pml_string(model, 17);
}

}  // namespace

// The bytes are not used: io::read_pml reads the file itself.
ReadResult read_pml_surface(const std::string& path, const std::string& /*bytes*/) {
  const PmlModel model = read_pml(path);
  ReadResult result;
  result.format = "pml";
  Surface& s = result.surface;
  std::unordered_map<int, int> position;
  position.reserve(model.atom_list.size());
  for (const PmlAtom& atom : model.atom_list) {
    position.emplace(atom.index, static_cast<int>(s.vertices.size()));
    s.vertices.push_back(atom.position);
  }
  for (std::size_t i = 0; i < s.vertices.size(); ++i) {
    if (!s.vertices[i].allFinite()) {
      fail(path,
           "atom " + std::to_string(model.atom_list[i].index) + " has a non-finite coordinate");
    }
  }
  std::map<std::string, std::size_t> ignored;
  std::size_t poly_lines = 0;
  for (const PmlStructuralComponent* sc : model.structural_components()) {
    int region = -1;
    for (const PmlCell& cell : sc->cells) {
      const bool triangle = cell.type == "TRIANGLE";
      const bool poly_line = cell.type == "POLY_LINE";
      if (!triangle && !poly_line) {
        ++ignored[cell.type];
        continue;
      }
      std::vector<int> at;
      for (int index : cell.atoms) {
        const auto it = position.find(index);
        if (it == position.end()) {
          fail(path, "component '" + sc->name + "' cell " + std::to_string(cell.index) +
                         " refers to atom " + std::to_string(index) +
                         ", which is not in the atom list");
        }
        at.push_back(it->second);
      }
      if (triangle) {
        if (at.size() != 3) {
          fail(path, "component '" + sc->name + "' cell " + std::to_string(cell.index) +
                         " is a TRIANGLE with " + str(at.size()) + " atoms (expected 3)");
        }
        if (region < 0) {
          region = static_cast<int>(s.region_names.size());
          s.region_names.push_back(sc->name);
        }
        s.triangles.push_back({at[0], at[1], at[2]});
        s.triangle_region.push_back(region);
      } else {
        if (at.size() < 2) {
          fail(path, "component '" + sc->name + "' cell " + std::to_string(cell.index) +
                         " is a POLY_LINE with " + str(at.size()) + " atoms (expected 2 or more)");
        }
        ++poly_lines;
        for (std::size_t j = 0; j + 1 < at.size(); ++j) s.lines.push_back({at[j], at[j + 1]});
      }
    }
  }
  if (poly_lines > 0) {
    result.notes.push_back(str(poly_lines) + " POLY_LINE cells read as " + str(s.lines.size()) +
                           " line segments");
  }
  if (!ignored.empty()) {
    std::string list;
    for (const auto& [type, n] : ignored) list += (list.empty() ? "" : ", ") + str(n) + " " + type;
    result.notes.push_back("cells other than TRIANGLE and POLY_LINE ignored: " + list);
  }
  return result;
}

void write_pml_surface(const std::string& path, const Surface& surface) {
  check_writable(path, surface, false, false);
  write_atomically(path, pml_text(path, surface));
}

}  // namespace phrenic::io::formats
