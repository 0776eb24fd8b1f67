#include "pipeline/yaml_reader.hpp"

#include "io/input_limits.hpp"

namespace phrenic::pipeline {

YAML::Node load_yaml_file(const std::string& path, const std::string& kind) {
  const std::string text = io::read_input_file(path, kind);
  io::check_line_lengths(path, text);
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw io::InputError(path + ":" + std::to_string(e.mark.line + 1) + ": not valid YAML: " + e.msg);
  }
  // Count the nodes as a reader walking the tree meets them: an alias is met again wherever it is
  // used, so that "a: &a [x, x]  b: &b [*a, *a]  c: [*b, *b] ..." grows as 2^depth. No recursion:
  // the stack holds the nodes still to visit.
  const std::uint64_t limit = io::limits().yaml_nodes;
  std::uint64_t count = 0;
  std::vector<YAML::Node> pending{root};
  while (!pending.empty()) {
    const YAML::Node node = pending.back();
    pending.pop_back();
    if (++count > limit) io::check_limit(path, "YAML nodes (aliases expanded)", count, &io::Limits::yaml_nodes);
    if (node.IsSequence()) {
      for (const auto& child : node) pending.push_back(child);
    } else if (node.IsMap()) {
      for (const auto& entry : node) {
        pending.push_back(entry.first);
        pending.push_back(entry.second);
      }
    }
  }
  return root;
}

}  // namespace phrenic::pipeline
