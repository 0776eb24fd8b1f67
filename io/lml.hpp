// CamiTK's load format (LML): loads applied to atoms over time.
//
// Semantics (CamiTK): a load's value is 0 before its first valueEvent, linear between events and
// held after the last. On a direction, an axis given as "NULL" is held at zero, an absent axis is
// free, toward="i" points at atom i wherever it is. appliedTo takes index ranges ("1-10,19") or
// component names. write_lml() prints CamiTK's canonical form.
#pragma once
#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

namespace phrenic::io {

struct LmlValueEvent {
  double date = 0;
  double value = 0;
};

// One axis of a direction: absent (free), NULL (held at zero) or a number.
struct LmlAxis {
  enum class State { Absent, Null, Value } state = State::Absent;
  double value = 0;
};

struct LmlDirection {
  LmlAxis x, y, z;
  std::optional<int> toward;      // atom index the direction points at
};

struct LmlLoad {
  std::string type;               // Translation, Rotation, Force, Pressure, Acceleration
  std::string applied_to;         // as written: "0-3,7" or component names
  std::vector<LmlValueEvent> events;
  LmlDirection direction;
  std::string unit;

  // Value at time t with CamiTK's semantics (0 before the first event, linear, held after).
  double value_at(double t) const;
};

// A target list entry: an index range [first, last] or a component name.
struct LmlTarget {
  int first = 0, last = -1;
  std::string name;               // non-empty for a component name
};
std::vector<LmlTarget> parse_applied_to(const std::string& applied_to);

struct LmlLoads {
  std::vector<LmlLoad> loads;
};

LmlLoads read_lml(const std::string& path);
LmlLoads parse_lml(const std::string& text, const std::string& origin);
void write_lml(std::ostream& out, const LmlLoads& loads);
std::string to_lml_string(const LmlLoads& loads);

}  // namespace phrenic::io
