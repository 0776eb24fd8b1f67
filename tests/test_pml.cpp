// PML reading and canonical writing, on CamiTK's own sample files.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <random>
#include <sstream>

#include "io/errors.hpp"
#include "io/pml.hpp"
#include "test_util.hpp"

namespace phrenic::io {
namespace {

using test::camitk;
using test::input_error;
using test::read_file;

// "" when equal, else the first line that differs: keeps failures readable on 160 kB files.
std::string first_difference(const std::string& expected, const std::string& actual) {
  if (expected == actual) return "";
  std::istringstream a(expected), b(actual);
  std::string la, lb;
  for (int line = 1;; ++line) {
    const bool more_a = static_cast<bool>(std::getline(a, la));
    const bool more_b = static_cast<bool>(std::getline(b, lb));
    if (!more_a && !more_b) return "the files differ only in their final newline";
    if (la != lb || more_a != more_b) {
      return "line " + std::to_string(line) + ": expected [" + (more_a ? la : "<end>") + "] got [" +
             (more_b ? lb : "<end>") + "]";
    }
  }
}

const PmlStructuralComponent* component_named(const PmlModel& model, const std::string& name) {
  for (const PmlStructuralComponent* sc : model.structural_components()) {
    if (sc->name == name) return sc;
  }
  return nullptr;
}

// --- byte-for-byte round trip of the canonical files ----------------------------------------

class PmlCanonical : public testing::TestWithParam<const char*> {};

TEST_P(PmlCanonical, ReadThenWriteReproducesTheFile) {
  const std::string path = camitk(GetParam());
  const std::string original = read_file(path);
  ASSERT_FALSE(original.empty()) << path;
  EXPECT_EQ(first_difference(original, to_pml_string(read_pml(path))), "");
}

// diaphragm.pml is not among CamiTK's round-trip files, but it is canonical too.
INSTANTIATE_TEST_SUITE_P(CamiTK, PmlCanonical,
                         testing::Values("diaph.pml", "human-trunk.pml", "icosahedron.pml",
                                         "cube1.pml", "customProperty-example.pml",
                                         "diaphragm.pml"));

TEST(Pml, WritePmlWritesTheSameTextAsToPmlString) {
  const PmlModel model = read_pml(camitk("cube1.pml"));
  std::ostringstream out;
  write_pml(out, model);
  EXPECT_EQ(out.str(), to_pml_string(model));
}

// --- physical content -----------------------------------------------------------------------

TEST(Pml, HumanTrunkContent) {
  const PmlModel model = read_pml(camitk("human-trunk.pml"));
  EXPECT_EQ(model.name, "F_02-sept.pdo");
  EXPECT_EQ(model.atom_list.size(), 252u);
  EXPECT_EQ(model.atoms.name, "element list");
  ASSERT_TRUE(model.exclusive);
  EXPECT_EQ(model.exclusive->components.size(), 29u);
  EXPECT_TRUE(model.exclusive->children.empty());
  ASSERT_TRUE(model.informative);
  EXPECT_EQ(model.informative->components.size(), 30u);

  const PmlAtom& first = model.atom_list.front();
  EXPECT_EQ(first.index, 139);
  EXPECT_EQ(first.position, Eigen::Vector3d(-0.889569, 732.568, 91.1403));
  EXPECT_EQ(first.properties.at("mass"), "6");

  const PmlStructuralComponent* diaphragm = component_named(model, "Region #1 diaphragme");
  ASSERT_NE(diaphragm, nullptr);
  ASSERT_EQ(diaphragm->cells.size(), 1u);
  EXPECT_EQ(diaphragm->cells[0].type, "POLY_VERTEX");
  EXPECT_EQ(diaphragm->cells[0].properties.at("phymulType"), "muscular");
  EXPECT_EQ(diaphragm->cells[0].atoms.size(), 42u);
  ASSERT_TRUE(diaphragm->color);
  EXPECT_EQ(diaphragm->color->r, 0.8);
  EXPECT_EQ(diaphragm->color->g, 0.2);
}

TEST(Pml, IcosahedronContent) {
  const PmlModel model = read_pml(camitk("icosahedron.pml"));
  EXPECT_EQ(model.atom_list.size(), 12u);
  EXPECT_EQ(model.atoms.properties.at("myCustomProperty2"), "another value");
  EXPECT_EQ(model.atom_list[3].properties.at("myCustomProperty2"), "2 customs at the same time");
  // the cells of "Facet of Chapeau(5)" carry their own colour
  const PmlStructuralComponent* hat = component_named(model, "Facet of Chapeau(5)");
  ASSERT_NE(hat, nullptr);
  ASSERT_EQ(hat->cells.size(), 5u);
  ASSERT_TRUE(hat->cells[0].color);
  EXPECT_EQ(hat->cells[0].color->g, 0.74902);
}

TEST(Pml, DiaphragmHas283Nodes) {
  const PmlModel model = read_pml(camitk("diaphragm.pml"));
  EXPECT_EQ(model.atom_list.size(), 283u);
  EXPECT_EQ(model.atoms.name, "Nodes");
  EXPECT_EQ(model.atom_list.front().position, Eigen::Vector3d(-52.5, 141.491, -88));
  EXPECT_EQ(model.atom_list.front().properties.at("additionalProperties"), "OK");
  EXPECT_EQ(model.atom_list.back().index, 282);
  EXPECT_EQ(model.properties.at("globalProperty"),
            "This is an example of a property set on the physical model top level");
  ASSERT_TRUE(model.exclusive);
  EXPECT_EQ(model.exclusive->properties.at("topProperty"), "true");
  EXPECT_EQ(model.structural_components().size(), 3u);
}

TEST(Pml, CustomPropertiesAtEveryLevel) {
  const PmlModel model = read_pml(camitk("customProperty-example.pml"));
  EXPECT_FALSE(model.informative);
  EXPECT_EQ(model.atom_list[0].name, "a0");
  EXPECT_EQ(model.atom_list[0].properties.at("atomIntProp"), "-103");
  EXPECT_FALSE(model.atom_list[1].name);
  EXPECT_EQ(model.atom_list[1].properties.at("atomStringProp"), "a string property!");
  ASSERT_TRUE(model.exclusive);
  EXPECT_EQ(model.exclusive->properties.at("evenHere"), "it works!");
  const PmlStructuralComponent& sc = model.exclusive->components.at(0);
  EXPECT_EQ(sc.mode, "WIREFRAME_AND_SURFACE");
  EXPECT_EQ(sc.properties.at("scCharProp"), "$");
  EXPECT_EQ(sc.cells.at(0).name, "cell property test");
  EXPECT_EQ(sc.cells.at(0).properties.at("cellFloatProp"), "100.256");
  EXPECT_EQ(sc.cells.at(0).properties.at("scCharProp"), "@");
}

TEST(Pml, FindAtomAndStructuralComponents) {
  const PmlModel model = read_pml(camitk("human-trunk.pml"));
  EXPECT_EQ(model.find_atom(139), 0);
  EXPECT_EQ(model.find_atom(142), 1);
  EXPECT_EQ(model.find_atom(999999), -1);
  const auto components = model.structural_components();
  ASSERT_EQ(components.size(), 59u);  // 29 exclusive, then 30 informative
  EXPECT_EQ(components.front()->name, "Region #0 cage_tho");
  EXPECT_EQ(components[29]->name, "Element Neighborhoods");
}

// --- precision ------------------------------------------------------------------------------

TEST(Pml, Precision17KeepsEveryBit) {
  PmlModel model = read_pml(camitk("human-trunk.pml"));
  std::mt19937_64 random(7);
  std::uniform_real_distribution<double> noise(-1, 1);
  for (PmlAtom& atom : model.atom_list) {
    atom.position += Eigen::Vector3d(noise(random), noise(random), noise(random)) / 3;
  }
  const PmlModel exact = parse_pml(to_pml_string(model, 17), "exact.pml");
  const PmlModel rounded = parse_pml(to_pml_string(model), "rounded.pml");
  ASSERT_EQ(exact.atom_list.size(), model.atom_list.size());
  int rounded_differs = 0;
  for (std::size_t i = 0; i < model.atom_list.size(); ++i) {
    EXPECT_EQ(exact.atom_list[i].position, model.atom_list[i].position) << "atom #" << i;
    rounded_differs += rounded.atom_list[i].position != model.atom_list[i].position;
  }
  EXPECT_GT(rounded_differs, 0);  // so the test does test something
}

// Coordinates are printed exactly as a default std::ostream with that precision prints them.
TEST(Pml, CoordinatesArePrintedLikeAStream) {
  std::mt19937_64 random(11);
  std::uniform_real_distribution<double> mantissa(-10, 10);
  std::uniform_int_distribution<int> exponent(-12, 12);
  PmlModel model;
  model.atom_list.resize(1);
  for (int trial = 0; trial < 2000; ++trial) {
    const double value = trial == 0 ? 0.0 : mantissa(random) * std::pow(10.0, exponent(random));
    const int precision = 1 + trial % 17;
    model.atom_list[0].position = Eigen::Vector3d(value, -value, 100000);
    std::ostringstream expected;
    expected << std::setprecision(precision) << " x=\"" << value << "\" y=\"" << -value << "\" z=\""
             << 100000.0 << "\"";
    EXPECT_NE(to_pml_string(model, precision).find(expected.str()), std::string::npos)
        << expected.str();
  }
}

// --- models made in code and unusual files --------------------------------------------------

TEST(Pml, NestedMultiComponentsKeepTheirOrder) {
  const std::string text = R"(<?xml version="1.0" encoding="UTF-8"?>
<physicalModel name="nested">
<atoms><structuralComponent name="atoms">
<atom><atomProperties index="1" x="0" y="0" z="0"/></atom>
<atom><atomProperties index="2" x="1" y="0" z="0"/></atom>
</structuralComponent></atoms>
<exclusiveComponents><multiComponent name="top">
<structuralComponent name="a"><atomRef index="1"/></structuralComponent>
<multiComponent name="inner" level="2">
  <structuralComponent name="b"><atomRef index="2"/></structuralComponent>
  <multiComponent name="innermost"><structuralComponent name="c"/></multiComponent>
</multiComponent>
<structuralComponent name="d"><cell><cellProperties index="0" type="LINE"/>
<atomRef index="1"/><atomRef index="2"/></cell></structuralComponent>
</multiComponent></exclusiveComponents>
</physicalModel>
)";
  const PmlModel model = parse_pml(text, "nested.pml");
  ASSERT_TRUE(model.exclusive);
  EXPECT_EQ(model.exclusive->order, (std::vector<bool>{true, false, true}));
  ASSERT_EQ(model.exclusive->children.size(), 1u);
  EXPECT_EQ(model.exclusive->children[0].properties.at("level"), "2");
  std::vector<std::string> names;
  for (const PmlStructuralComponent* sc : model.structural_components()) names.push_back(sc->name);
  EXPECT_EQ(names, (std::vector<std::string>{"a", "b", "c", "d"}));

  const std::string written = to_pml_string(model);
  EXPECT_NE(written.find(" nrOfExclusiveComponents=\"3\"\n nrOfCells=\"1\"\n>\n"),
            std::string::npos);
  EXPECT_EQ(to_pml_string(parse_pml(written, "nested.pml")), written);
}

TEST(Pml, TextIsEscapedAndSurvives) {
  PmlModel model;
  model.name = "a \"quoted\" <name> & more";
  model.properties["note"] = "tab\there\nnewline";
  model.atom_list.push_back({3, Eigen::Vector3d(1, 2, 3), std::string("<&>"), {}});
  const PmlModel back = parse_pml(to_pml_string(model), "escaped.pml");
  EXPECT_EQ(back.name, model.name);
  EXPECT_EQ(back.properties, model.properties);
  EXPECT_EQ(back.atom_list.at(0).name, "<&>");
  EXPECT_FALSE(back.exclusive);
}

TEST(Pml, NonCanonicalLayoutIsAFixedPoint) {
  // the same cube with other whitespace, attribute order, comments and stale counts
  const std::string text = R"(<?xml version="1.0"?>
<!-- hand written -->
<physicalModel nrOfAtoms="99" name="cube">
  <atoms>
    <structuralComponent name="atoms">
      <nrOfStructures value="1"/>
      <atom><atomProperties z="3.000" y="2.50" x="1e2" index="0" mass="1.5"/></atom>
      <atom><atomProperties index="1" x="0" y="0" z="0"/></atom>
    </structuralComponent>
  </atoms>
  <exclusiveComponents>
    <multiComponent name="E">
      <structuralComponent mode="SURFACE" name="s">
        <cell><nrOfStructures value="7"/><cellProperties type="LINE" index="4"/>
          <atomRef index="1"/><atomRef index="0"/></cell>
        <color a="0.5" r="1" g="0" b="0.25"/>
      </structuralComponent>
    </multiComponent>
  </exclusiveComponents>
  <informativeComponents/>
</physicalModel>)";
  const PmlModel model = parse_pml(text, "hand.pml");
  ASSERT_EQ(model.atom_list.size(), 2u);
  EXPECT_EQ(model.atom_list[0].position, Eigen::Vector3d(100, 2.5, 3));
  EXPECT_EQ(model.atom_list[0].properties.at("mass"), "1.5");
  EXPECT_FALSE(model.informative);
  const std::string first = to_pml_string(model);
  EXPECT_NE(
      first.find("<color r=\"1\" g=\"0\" b=\"0.25\" a=\"0.5\"/>\n<nrOfStructures value=\"1\"/>"),
      std::string::npos);
  EXPECT_NE(
      first.find("<cellProperties index=\"4\" type=\"LINE\"/>\n<nrOfStructures value=\"2\"/>"),
      std::string::npos);
  EXPECT_EQ(to_pml_string(parse_pml(first, "hand.pml")), first);
}

// --- bad input ------------------------------------------------------------------------------

const char* const kAtomsHead = R"(<?xml version="1.0" encoding="UTF-8"?>
<physicalModel name="bad">
<atoms>
<structuralComponent name="atoms">
)";

TEST(PmlErrors, MissingFile) {
  const std::string message = input_error([] { read_pml(camitk("no-such-file.pml")); });
  EXPECT_NE(message.find("no-such-file.pml"), std::string::npos) << message;
}

TEST(PmlErrors, EmptyFile) {
  const std::string path = testing::TempDir() + "empty-model.pml";
  std::ofstream(path).close();
  const std::string message = input_error([&] { read_pml(path); });
  std::remove(path.c_str());
  EXPECT_NE(message.find("empty-model.pml"), std::string::npos) << message;
  EXPECT_NE(message.find("empty"), std::string::npos) << message;
}

TEST(PmlErrors, MalformedXml) {
  const std::string message = input_error(
      [] { parse_pml(std::string(kAtomsHead) + "<atom>\n</structuralComponent>", "broken.pml"); });
  EXPECT_EQ(message.rfind("broken.pml:6: malformed XML", 0), 0u) << message;
}

TEST(PmlErrors, NotAPhysicalModel) {
  const std::string message = input_error([] { parse_pml("<loads/>", "loads.pml"); });
  EXPECT_EQ(message, "loads.pml:1: the root element is <loads> (expected <physicalModel>)");
}

TEST(PmlErrors, AtomWithoutX) {
  const std::string message = input_error([] {
    parse_pml(std::string(kAtomsHead) +
                  "<atom>\n<atomProperties index=\"0\" y=\"1\" z=\"2\"/>\n</atom>\n"
                  "</structuralComponent>\n</atoms>\n</physicalModel>\n",
              "no-x.pml");
  });
  EXPECT_EQ(message, "no-x.pml:6: <atomProperties> has no 'x' attribute (expected a number)");
}

TEST(PmlErrors, NonNumericCoordinate) {
  const std::string message = input_error([] {
    parse_pml(std::string(kAtomsHead) +
                  "<atom><atomProperties index=\"0\" x=\"1\" y=\"one\" z=\"2\"/></atom>\n"
                  "</structuralComponent></atoms></physicalModel>",
              "word.pml");
  });
  EXPECT_EQ(message, "word.pml:5: <atomProperties> has y=\"one\" (expected a number)");
}

TEST(PmlErrors, CellNamesAMissingAtom) {
  const std::string message = input_error([] {
    parse_pml(std::string(kAtomsHead) +
                  "<atom><atomProperties index=\"0\" x=\"1\" y=\"1\" z=\"2\"/></atom>\n"
                  "</structuralComponent></atoms>\n"
                  "<exclusiveComponents><multiComponent name=\"E\">\n"
                  "<structuralComponent name=\"s\"><cell>\n"
                  "<cellProperties index=\"0\" type=\"LINE\"/>\n"
                  "<atomRef index=\"0\"/><atomRef index=\"7\"/>\n"
                  "</cell></structuralComponent></multiComponent></exclusiveComponents>\n"
                  "</physicalModel>",
              "dangling.pml");
  });
  EXPECT_EQ(message.rfind("dangling.pml:10: <atomRef> index=\"7\" names no atom", 0), 0u)
      << message;
}

TEST(PmlErrors, OtherMistakesNameTheFile) {
  const std::string head = kAtomsHead;
  const std::string tail = "</structuralComponent></atoms></physicalModel>";
  const std::string atom = "<atom><atomProperties index=\"0\" x=\"1\" y=\"1\" z=\"2\"/></atom>\n";
  const std::string mixed =
      "</structuralComponent></atoms>\n<exclusiveComponents><multiComponent name=\"E\">"
      "<structuralComponent name=\"mixed\"><atomRef index=\"0\"/>"
      "<cell><cellProperties index=\"0\" type=\"LINE\"/></cell></structuralComponent>"
      "</multiComponent></exclusiveComponents></physicalModel>";
  const std::vector<std::pair<const char*, std::string>> cases = {
      {"no <atoms>", "<physicalModel/>"},
      {"duplicate index", head + atom + atom + tail},
      {"no <atomProperties>", head + "<atom/>" + tail},
      {"bad index",
       head + "<atom><atomProperties index=\"x\" x=\"1\" y=\"1\" z=\"1\"/></atom>" + tail},
      {"infinite coordinate",
       head + "<atom><atomProperties index=\"0\" x=\"inf\" y=\"1\" z=\"1\"/></atom>" + tail},
      {"unsupported element", head + "<cellRef index=\"0\"/>" + tail},
      {"bad colour", head + atom + "<color r=\"red\"/>" + tail},
      {"stray text", head + atom + "x=\"nan\"" + tail},
      {"two roots", "<physicalModel/><physicalModel/>"},
      {"cells and atomRefs together", head + atom + mixed},
  };
  for (const auto& [what, text] : cases) {
    const std::string message = input_error([&, &body = text] { parse_pml(body, "mistake.pml"); });
    EXPECT_EQ(message.rfind("mistake.pml:", 0), 0u) << what << ": " << message;
  }
}

}  // namespace
}  // namespace phrenic::io
