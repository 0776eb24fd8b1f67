// The HTML report: one self-contained page that opens offline and fetches nothing. Its tables and
// charts are drawn from the embedded data by Chart.js, its 3D view by three.js: Debian's
// libjs-chart.js and libjs-three, read from their installed files and inlined.
//
// The page checks itself once drawn and writes the result into <pre id="selfcheck"> (JSON:
// errors, and per chart, picture and 3D view whether it is present and not blank), which the
// browser test reads.
#pragma once
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "io/surface.hpp"

namespace phrenic::report {

struct Mesh3d {
  std::string name;
  std::string colour;       // CSS hex, "#c0392b"
  io::Surface surface;      // its triangles are drawn
};

struct Page {
  std::string title;
  // What the scripts draw: `report` (report.json), `figures` (curves, histogram, error against
  // run time), `table` (rows of measures). Any JSON; "</" is escaped when embedded.
  nlohmann::json data;
  std::vector<std::pair<std::string, std::string>> pictures;   // caption, base64 PNG
  std::vector<Mesh3d> meshes;
};

// Where the libraries are read from (Debian's paths by default).
struct Libraries {
  std::string chart = "/usr/share/javascript/chart.js/chart.min.js";
  std::string three = "/usr/share/javascript/three/three.min.js";
  std::string orbit = "/usr/share/javascript/three/examples/js/controls/OrbitControls.js";
};

// The page's HTML. std::runtime_error naming the file and its Debian package when a library is
// not installed.
std::string page_html(const Page& page, const Libraries& libraries = {});

}  // namespace phrenic::report
