// The text of a JSON document phrenic writes or prints.
#pragma once
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace phrenic::io {

// j as text (indented by `indent`, a final newline; indent < 0: one line, no newline). NaN and the
// infinities have no JSON form, and nlohmann writes null for them without a word: std::runtime_error
// naming `file` and the value's place (a JSON pointer) instead, so that no lost number reaches an
// output as null.
std::string json_text(const nlohmann::json& j, const std::string& file, int indent = 2);

// Replaces every NaN and infinity in j by null, and returns their places (JSON pointers): for a
// record that must be written although its run failed (a diverged simulation's summary), which
// then lists what it nulled.
std::vector<std::string> null_non_finite(nlohmann::json& j);

}  // namespace phrenic::io
