// LML reading, canonical writing, load values and target lists.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <sstream>

#include "io/errors.hpp"
#include "io/lml.hpp"
#include "test_util.hpp"

namespace phrenic::io {
namespace {

using test::camitk;
using test::input_error;
using test::read_file;

using State = LmlAxis::State;

void expect_axis(const LmlAxis& axis, State state, double value = 0) {
  EXPECT_EQ(axis.state, state);
  if (state == State::Value) {
    EXPECT_EQ(axis.value, value);
  }
}

// --- round trips ----------------------------------------------------------------------------

TEST(Lml, CanonicalFileRoundTripsByteForByte) {
  const std::string path = camitk("test.lml");
  const std::string original = read_file(path);
  ASSERT_FALSE(original.empty());
  EXPECT_EQ(to_lml_string(read_lml(path)), original);
  std::ostringstream out;
  write_lml(out, read_lml(path));
  EXPECT_EQ(out.str(), original);
}

// cube.lml holds the loads of test.lml in a hand-written layout.
TEST(Lml, CubeIsWrittenAsTestLml) {
  EXPECT_EQ(to_lml_string(read_lml(camitk("cube.lml"))), read_file(camitk("test.lml")));
}

class LmlNonCanonical : public testing::TestWithParam<const char*> {};

TEST_P(LmlNonCanonical, WriteReadWriteIsAFixedPoint) {
  const std::string first = to_lml_string(read_lml(camitk(GetParam())));
  EXPECT_EQ(to_lml_string(parse_lml(first, GetParam())), first);
}

INSTANTIATE_TEST_SUITE_P(CamiTK, LmlNonCanonical,
                         testing::Values("cube.lml", "load-sample1.lml", "load-sample2.lml",
                                         "direction-toward.lml", "null-direction.lml",
                                         "named-target.lml", "compression-12.lml"));

// --- values of the sample files -------------------------------------------------------------

TEST(Lml, CubeValues) {
  const LmlLoads loads = read_lml(camitk("cube.lml"));
  ASSERT_EQ(loads.loads.size(), 3u);
  const LmlLoad& translation = loads.loads[0];
  EXPECT_EQ(translation.type, "Translation");
  EXPECT_EQ(translation.applied_to, "0-3");
  expect_axis(translation.direction.x, State::Value, 0);
  expect_axis(translation.direction.y, State::Value, 1);
  expect_axis(translation.direction.z, State::Value, 0);
  ASSERT_EQ(translation.events.size(), 1u);
  EXPECT_EQ(translation.events[0].date, 0);
  EXPECT_EQ(translation.events[0].value, 14);
  EXPECT_EQ(translation.unit, "nm");
  EXPECT_EQ(loads.loads[1].type, "Force");
  EXPECT_EQ(loads.loads[1].events.size(), 2u);
  EXPECT_EQ(loads.loads[2].applied_to, "6");
}

TEST(Lml, AllFiveLoadTypes) {
  const LmlLoads loads = read_lml(camitk("load-sample2.lml"));
  std::vector<std::string> types;
  for (const LmlLoad& load : loads.loads) types.push_back(load.type);
  EXPECT_EQ(types, (std::vector<std::string>{"Translation", "Force", "Pressure", "Rotation",
                                             "Acceleration"}));
  expect_axis(loads.loads[0].direction.z, State::Value, 7453.545826);
  EXPECT_EQ(loads.loads[1].events.size(), 4u);
  EXPECT_EQ(loads.loads[1].events[3].date, 40);
  EXPECT_EQ(loads.loads[3].unit, "radian");
  expect_axis(loads.loads[4].direction.y, State::Value, -9.81);
  EXPECT_EQ(loads.loads[4].unit, "m/s^2");
}

TEST(Lml, LoadSample1) {
  const LmlLoads loads = read_lml(camitk("load-sample1.lml"));
  ASSERT_EQ(loads.loads.size(), 2u);
  EXPECT_EQ(loads.loads[0].applied_to, "1-10,19,24");
  EXPECT_EQ(loads.loads[1].events.size(), 3u);
  EXPECT_EQ(loads.loads[1].value_at(2.5), 7.5);
}

TEST(Lml, DirectionToward) {
  const LmlLoads loads = read_lml(camitk("direction-toward.lml"));
  ASSERT_EQ(loads.loads.size(), 1u);
  const LmlDirection& direction = loads.loads[0].direction;
  EXPECT_EQ(direction.toward, 50);
  expect_axis(direction.x, State::Absent);
  expect_axis(direction.y, State::Absent);
  expect_axis(direction.z, State::Absent);
  EXPECT_EQ(loads.loads[0].applied_to, "15");
}

TEST(Lml, NullAndAbsentAxes) {
  const LmlLoads loads = read_lml(camitk("null-direction.lml"));
  ASSERT_EQ(loads.loads.size(), 2u);
  const LmlDirection& free_xy = loads.loads[0].direction;
  expect_axis(free_xy.x, State::Absent);
  expect_axis(free_xy.y, State::Absent);
  expect_axis(free_xy.z, State::Value, -0.5);
  EXPECT_FALSE(free_xy.toward);
  const LmlDirection& held_x = loads.loads[1].direction;
  expect_axis(held_x.x, State::Null);
  expect_axis(held_x.y, State::Value, 2.5);
  expect_axis(held_x.z, State::Absent);
  EXPECT_EQ(loads.loads[0].applied_to, "topPlane");

  // and they survive writing
  const LmlLoads back = parse_lml(to_lml_string(loads), "null-direction.lml");
  expect_axis(back.loads[0].direction.x, State::Absent);
  expect_axis(back.loads[1].direction.x, State::Null);
  expect_axis(back.loads[1].direction.z, State::Absent);
}

TEST(Lml, NamedTargets) {
  const LmlLoads loads = read_lml(camitk("named-target.lml"));
  ASSERT_EQ(loads.loads.size(), 2u);
  EXPECT_EQ(loads.loads[0].applied_to, "component1,component 2,anotherComponent");
  const std::vector<LmlTarget> targets = parse_applied_to(loads.loads[0].applied_to);
  ASSERT_EQ(targets.size(), 3u);
  EXPECT_EQ(targets[1].name, "component 2");
}

TEST(Lml, CommentedOutLoadsAreIgnored) {
  const LmlLoads loads = read_lml(camitk("compression-12.lml"));
  ASSERT_EQ(loads.loads.size(), 2u);
  expect_axis(loads.loads[0].direction.x, State::Null);
  expect_axis(loads.loads[0].direction.y, State::Null);
  expect_axis(loads.loads[0].direction.z, State::Null);
  EXPECT_EQ(loads.loads[0].applied_to, "648-728");
  EXPECT_EQ(loads.loads[1].applied_to, "0-80");
  EXPECT_EQ(loads.loads[1].value_at(5), 5);
}

// --- value_at -------------------------------------------------------------------------------

TEST(LmlValueAt, ZeroBeforeLinearBetweenHeldAfter) {
  LmlLoad load;
  load.events = {{1, 0}, {2, 15}, {3, 0}};
  EXPECT_EQ(load.value_at(0.5), 0);
  EXPECT_EQ(load.value_at(1), 0);
  EXPECT_EQ(load.value_at(1.5), 7.5);
  EXPECT_EQ(load.value_at(2), 15);
  EXPECT_EQ(load.value_at(2.5), 7.5);
  EXPECT_EQ(load.value_at(3), 0);
  EXPECT_EQ(load.value_at(100), 0);
}

TEST(LmlValueAt, SingleEventStepsUpAndHolds) {
  LmlLoad load;
  load.events = {{0.5, 50}};
  EXPECT_EQ(load.value_at(0), 0);
  EXPECT_EQ(load.value_at(0.4999), 0);
  EXPECT_EQ(load.value_at(0.5), 50);
  EXPECT_EQ(load.value_at(10), 50);
}

TEST(LmlValueAt, NoEventsIsZeroAndEqualDatesStep) {
  LmlLoad load;
  EXPECT_EQ(load.value_at(1), 0);
  load.events = {{0, 1}, {1, 1}, {1, 4}, {2, 4}};
  EXPECT_EQ(load.value_at(0.999), 1);
  EXPECT_EQ(load.value_at(1), 4);
  EXPECT_EQ(load.value_at(1.5), 4);
}

// --- parse_applied_to -----------------------------------------------------------------------

void expect_range(const LmlTarget& target, int first, int last) {
  EXPECT_TRUE(target.name.empty()) << target.name;
  EXPECT_EQ(target.first, first);
  EXPECT_EQ(target.last, last);
}

TEST(LmlAppliedTo, RangesAndIndices) {
  const std::vector<LmlTarget> targets = parse_applied_to("1-10,19");
  ASSERT_EQ(targets.size(), 2u);
  expect_range(targets[0], 1, 10);
  expect_range(targets[1], 19, 19);
  const std::vector<LmlTarget> cube = parse_applied_to("0-3");
  ASSERT_EQ(cube.size(), 1u);
  expect_range(cube[0], 0, 3);
}

TEST(LmlAppliedTo, NamesWithSpaces) {
  const std::vector<LmlTarget> targets = parse_applied_to("component1,component 2");
  ASSERT_EQ(targets.size(), 2u);
  EXPECT_EQ(targets[0].name, "component1");
  EXPECT_EQ(targets[1].name, "component 2");
}

TEST(LmlAppliedTo, AnEntryThatIsNotFullyANumberIsAName) {
  const std::vector<LmlTarget> targets =
      parse_applied_to("another_One_Here 4,and the last very very long one");
  ASSERT_EQ(targets.size(), 2u);
  EXPECT_EQ(targets[0].name, "another_One_Here 4");
  EXPECT_EQ(targets[1].name, "and the last very very long one");
  // mixed with ranges, surrounding spaces trimmed, empty entries skipped
  const std::vector<LmlTarget> mixed = parse_applied_to(" 3 , 5-7,,top plane, 4x, 1-2-3,-1");
  ASSERT_EQ(mixed.size(), 6u);
  expect_range(mixed[0], 3, 3);
  expect_range(mixed[1], 5, 7);
  EXPECT_EQ(mixed[2].name, "top plane");
  EXPECT_EQ(mixed[3].name, "4x");
  EXPECT_EQ(mixed[4].name, "1-2-3");
  EXPECT_EQ(mixed[5].name, "-1");
  EXPECT_TRUE(parse_applied_to("").empty());
}

// --- writing a model made in code -----------------------------------------------------------

TEST(Lml, WritesAxesTowardAndLeavesOutWhatIsUnset) {
  LmlLoads loads;
  LmlLoad load;
  load.type = "Force";
  load.applied_to = "a & b";
  load.events = {{0, 1.5}, {0.25, 1e-07}};
  load.direction.x = {State::Null, 0};
  load.direction.z = {State::Value, 2.0 / 3.0};
  load.direction.toward = 7;
  load.unit = "N";
  loads.loads.push_back(load);
  LmlLoad bare;
  bare.type = "Pressure";
  bare.applied_to = "skin";
  loads.loads.push_back(bare);

  const std::string text = to_lml_string(loads);
  EXPECT_NE(text.find("<load xsi:type=\"Force\">\n"
                      "\t<appliedTo>a &amp; b</appliedTo>\n"
                      "\t<valueEvent date=\"0\" value=\"1.5\"/>\n"
                      "\t<valueEvent date=\"0.25\" value=\"1e-07\"/>\n"
                      "\t<direction x=\"NULL\" z=\"0.666667\" toward=\"7\"/>\n"
                      "\t<unit>N</unit>\n"
                      "</load>\n\n"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("<load xsi:type=\"Pressure\">\n\t<appliedTo>skin</appliedTo>\n</load>\n\n"
                      "</loads>\n"),
            std::string::npos)
      << text;
  const LmlLoads back = parse_lml(text, "made.lml");
  ASSERT_EQ(back.loads.size(), 2u);
  EXPECT_EQ(back.loads[0].applied_to, "a & b");
  EXPECT_EQ(back.loads[0].direction.toward, 7);
  expect_axis(back.loads[0].direction.y, State::Absent);
  EXPECT_EQ(back.loads[1].unit, "");
  EXPECT_EQ(to_lml_string(back), text);
}

// --- bad input ------------------------------------------------------------------------------

std::string one_load(const std::string& body) {
  return "<loads xmlns:xsi='http://www.w3.org/2001/XMLSchema-instance'>\n"
         "<load xsi:type=\"Force\">\n" +
         body + "\n</load>\n</loads>\n";
}

TEST(LmlErrors, MissingFile) {
  const std::string message = input_error([] { read_lml(camitk("no-such-loads.lml")); });
  EXPECT_NE(message.find("no-such-loads.lml"), std::string::npos) << message;
}

TEST(LmlErrors, EmptyFile) {
  const std::string path = testing::TempDir() + "empty-loads.lml";
  std::ofstream(path).close();
  const std::string message = input_error([&] { read_lml(path); });
  std::remove(path.c_str());
  EXPECT_NE(message.find("empty-loads.lml"), std::string::npos) << message;
}

TEST(LmlErrors, MalformedXml) {
  const std::string message =
      input_error([] { parse_lml(one_load("<appliedTo>1</unit>"), "broken.lml"); });
  EXPECT_EQ(message.rfind("broken.lml:3: malformed XML", 0), 0u) << message;
}

TEST(LmlErrors, BadValues) {
  EXPECT_EQ(input_error([] {
              parse_lml(one_load("<appliedTo>1</appliedTo><valueEvent value=\"1\"/>"), "e.lml");
            }),
            "e.lml:3: <valueEvent> has no 'date' attribute (expected a number)");
  EXPECT_EQ(input_error([] {
              parse_lml(one_load("<appliedTo>1</appliedTo>\n<direction x=\"left\"/>"), "d.lml");
            }),
            "d.lml:4: <direction> has x=\"left\" (expected a number or NULL)");
  EXPECT_EQ(input_error([] {
              parse_lml("<loads>\n<load xsi:type=\"Push\"><appliedTo>1</appliedTo></load></loads>",
                        "t.lml");
            }),
            "t.lml:2: <load> has xsi:type=\"Push\" (expected Translation, Rotation, Force, "
            "Pressure or Acceleration)");
  const std::vector<std::pair<const char*, std::string>> cases = {
      {"not <loads>", "<physicalModel/>"},
      {"no <appliedTo>", one_load("")},
      {"empty <appliedTo>", one_load("<appliedTo> </appliedTo>")},
      {"two <appliedTo>", one_load("<appliedTo>1</appliedTo><appliedTo>2</appliedTo>")},
      {"toward a name", one_load("<appliedTo>1</appliedTo><direction toward=\"atom\"/>")},
      {"unknown attribute", one_load("<appliedTo>1</appliedTo><direction w=\"1\"/>")},
      {"unknown element", one_load("<appliedTo>1</appliedTo><speed/>")},
      {"no type", "<loads><load><appliedTo>1</appliedTo></load></loads>"},
  };
  for (const auto& [what, text] : cases) {
    const std::string message = input_error([&, &body = text] { parse_lml(body, "mistake.lml"); });
    EXPECT_EQ(message.rfind("mistake.lml:", 0), 0u) << what << ": " << message;
  }
}

}  // namespace
}  // namespace phrenic::io
