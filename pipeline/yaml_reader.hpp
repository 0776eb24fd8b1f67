// Reading YAML input files (scenes, cases) so that every error names the file, the line, the key
// and what was expected. Lines are 1-based, as editors show them.
#pragma once
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "io/errors.hpp"
#include "sim/spec.hpp"

namespace phrenic::pipeline {

// A YAML file (a scene, a case) as a node tree. InputError naming the file for one that cannot be
// read or is over a limit of io/input_limits.hpp (its size, a line, or its nodes counted with
// aliases expanded: an anchor bomb), and with the line for one that is not YAML.
YAML::Node load_yaml_file(const std::string& path, const std::string& kind);

class YamlReader {
 public:
  explicit YamlReader(std::string file) : file_(std::move(file)) {}

  [[noreturn]] void fail(const YAML::Node& at, const std::string& key, const std::string& what) const {
    std::ostringstream out;
    out << file_;
    if (at.IsDefined() && at.Mark().line >= 0) out << ":" << at.Mark().line + 1;
    out << ": " << key << ": " << what;
    throw io::InputError(out.str());
  }

  // The node must be a map whose keys are all in `allowed`.
  void keys(const YAML::Node& map, const std::string& path, const std::set<std::string>& allowed) const {
    if (!map.IsMap()) fail(map, path, "expected a map of keys");
    std::set<std::string> seen;
    for (auto it = map.begin(); it != map.end(); ++it) {
      const std::string key = name_of(it->first, path);
      if (!seen.insert(key).second) fail(it->first, join(path, key), "given twice");
      if (allowed.count(key)) continue;
      std::string list;
      for (const auto& k : allowed) list += (list.empty() ? "" : ", ") + k;
      fail(it->first, join(path, key), "unknown key (expected one of: " + list + ")");
    }
  }

  // A map key as text (YAML allows others, which no scene key is).
  std::string name_of(const YAML::Node& key, const std::string& path) const {
    if (!key.IsScalar()) fail(key, path, "a key must be a name");
    return key.Scalar();
  }
  // Keys of a map whose keys are names chosen by the user (materials, volumes, ...): each once.
  void unique_names(const YAML::Node& map, const std::string& path) const {
    std::set<std::string> seen;
    for (auto it = map.begin(); it != map.end(); ++it)
      if (!seen.insert(name_of(it->first, path)).second) fail(it->first, join(path, it->first.Scalar()), "given twice");
  }
  // A particle id: a whole number.
  int id(const YAML::Node& node, const std::string& key) const {
    const double v = number(node, key, -1e9, 1e9);
    if (v != std::floor(v)) fail(node, key, "a particle id is a whole number, not " + node.Scalar());
    return int(v);
  }

  double number(const YAML::Node& node, const std::string& key, double lo, double hi) const {
    double v = 0;
    if (!node.IsScalar()) fail(node, key, "expected a number");
    try {
      v = node.as<double>();
    } catch (const YAML::Exception&) {
      fail(node, key, "'" + node.Scalar() + "' is not a number");
    }
    if (!(v >= lo && v <= hi)) {
      std::ostringstream out;
      out << node.Scalar() << " is out of range [" << lo << ", " << hi << "]";
      fail(node, key, out.str());
    }
    return v;
  }
  double number(const YAML::Node& map, const std::string& path, const char* key, double fallback,
                double lo, double hi) const {
    const YAML::Node n = map[key];
    return n ? number(n, join(path, key), lo, hi) : fallback;
  }
  int integer(const YAML::Node& map, const std::string& path, const char* key, int fallback, int lo, int hi) const {
    const YAML::Node n = map[key];
    if (!n) return fallback;
    const double v = number(n, join(path, key), lo, hi);
    if (v != std::floor(v)) fail(n, join(path, key), "expected a whole number");
    return int(v);
  }
  bool boolean(const YAML::Node& map, const std::string& path, const char* key, bool fallback) const {
    const YAML::Node n = map[key];
    if (!n) return fallback;
    try {
      return n.as<bool>();
    } catch (const YAML::Exception&) {
      fail(n, join(path, key), "expected true or false");
    }
  }
  std::string text(const YAML::Node& node, const std::string& key) const {
    if (!node.IsScalar()) fail(node, key, "expected a string");
    return node.Scalar();
  }
  std::vector<std::string> texts(const YAML::Node& node, const std::string& key) const {
    if (node.IsScalar()) return {node.Scalar()};
    if (!node.IsSequence()) fail(node, key, "expected a string or a list of strings");
    std::vector<std::string> out;
    for (size_t i = 0; i < node.size(); ++i) out.push_back(text(node[i], key + "[" + std::to_string(i) + "]"));
    return out;
  }
  // [x, y, z]; a null entry becomes `missing` when allowed.
  sim::Vec3 vector3(const YAML::Node& node, const std::string& key, double missing = std::nan("")) const {
    if (!node.IsSequence() || node.size() != 3) fail(node, key, "expected a list of three numbers [x, y, z]");
    sim::Vec3 v;
    for (int a = 0; a < 3; ++a) {
      if (node[a].IsNull() && !std::isnan(missing)) v[a] = missing;
      else v[a] = number(node[a], key, -1e12, 1e12);
    }
    return v;
  }
  sim::Table table(const YAML::Node& node, const std::string& key, double lo, double hi) const {
    sim::Table t;
    if (node.IsScalar()) {
      t.points.push_back({0.0, number(node, key, lo, hi)});
      return t;
    }
    if (!node.IsSequence() || node.size() == 0) fail(node, key, "expected a number or a list of [t, value] pairs");
    for (size_t i = 0; i < node.size(); ++i) {
      const YAML::Node p = node[i];
      const std::string at = key + "[" + std::to_string(i) + "]";
      if (!p.IsSequence() || p.size() != 2) fail(p, at, "expected a [t, value] pair");
      const double time = number(p[0], at, -1e9, 1e9);
      if (i && !(time > t.points.back()[0])) fail(p, at, "times must increase");
      t.points.push_back({time, number(p[1], at, lo, hi)});
    }
    return t;
  }
  static std::string join(const std::string& path, const std::string& key) {
    return path.empty() ? key : path + "." + key;
  }
  const std::string& file() const { return file_; }

 private:
  std::string file_;
};

}  // namespace phrenic::pipeline
