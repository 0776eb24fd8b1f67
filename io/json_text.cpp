#include "io/json_text.hpp"

#include <cmath>
#include <optional>
#include <stdexcept>

namespace phrenic::io {

namespace {

using Pointer = nlohmann::json::json_pointer;

// The place of the first NaN or infinity in j, depth first, or nothing.
std::optional<Pointer> first_non_finite(const nlohmann::json& j, const Pointer& at) {
  if (j.is_number_float() && !std::isfinite(j.get<double>())) return at;
  if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it)
      if (auto found = first_non_finite(it.value(), at / it.key())) return found;
  } else if (j.is_array()) {
    for (std::size_t i = 0; i < j.size(); ++i)
      if (auto found = first_non_finite(j[i], at / i)) return found;
  }
  return std::nullopt;
}

}  // namespace

std::string json_text(const nlohmann::json& j, const std::string& file, int indent) {
  if (const auto at = first_non_finite(j, Pointer()))
    throw std::runtime_error(file + ": " + (at->empty() ? std::string("the document") : at->to_string()) +
                             " is not a finite number (NaN or infinite); nothing written");
  return indent < 0 ? j.dump() : j.dump(indent) + "\n";
}

std::vector<std::string> null_non_finite(nlohmann::json& j) {
  std::vector<std::string> places;
  while (const auto at = first_non_finite(j, Pointer())) {
    places.push_back(at->to_string());
    j[*at] = nullptr;
  }
  return places;
}

}  // namespace phrenic::io
