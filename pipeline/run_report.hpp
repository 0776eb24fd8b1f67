// What `phrenic run` reports: report.json (keys in docs/case.md) and report.html (one
// self-contained page: tables, charts, pictures and a 3D view, drawn by report/).
#pragma once
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "pipeline/case.hpp"
#include "pipeline/compare.hpp"

namespace phrenic::pipeline {

// One stage of a run: its cache key, whether it came from the cache, its time in this run and
// when it last ran.
struct StageRecord {
  std::string name, key;
  bool cached = false;
  double wall_s = 0;       // in this run (reading the cache, when cached)
  double run_wall_s = 0;   // running it, when it last ran
  nlohmann::json result;
};

// phrenic's version, and the git commit it was configured from ("unknown" outside a clone).
std::string phrenic_version();
std::string phrenic_git_hash();

// The comparison a case asks for: its seed and density, tolerances 1, 2, 3 and 5 mm.
CompareOptions case_compare_options(const CaseSpec& c);

// apex.csv's columns as arrays (time_s, activation, delta_V_ml, left_si_mm, right_si_mm), at
// most 2000 rows evenly picked.
nlohmann::json apex_curves(const std::string& apex_csv);

struct ReportInputs {
  const CaseSpec& c;
  nlohmann::json hashes, version;
  const std::vector<StageRecord>& stages;
  nlohmann::json check, registration, fit, simulated, accuracy, prediction, comparison;
  std::vector<std::string> warnings;
  double total_wall_s = 0;
};

// report.json.
nlohmann::json report_json(const ReportInputs& in);

// report.html from report.json and the stages' surfaces in `out` (compare/ or simulate/);
// the charting and 3D libraries are read from Debian's libjs-chart.js and libjs-three.
void write_report_html(const std::string& path, const nlohmann::json& report, const std::filesystem::path& out, const CaseSpec& c);

}  // namespace phrenic::pipeline
