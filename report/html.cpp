#include "report/html.hpp"

#include "io/json_text.hpp"
#include "io/xml_util.hpp"

#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace phrenic::report {

namespace {

std::string read_library(const std::string& path, const std::string& package) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + path + " (Debian's " + package + "; tools/install-deps.sh installs it)");
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

// Text safe inside <script>: no "</" can close the element early.
std::string script_safe(std::string text) {
  for (size_t at = 0; (at = text.find("</", at)) != std::string::npos; at += 3) text.replace(at, 2, "<\\/");
  return text;
}

// HTML text and attribute values escape as XML's do (io's one copy).
std::string escape_html(const std::string& text) { return io::xml::escaped(text); }

// A mesh for three.js: flat arrays of coordinates (rounded to 1 µm) and of triangle corners.
nlohmann::json mesh_json(const Mesh3d& m) {
  nlohmann::json positions = nlohmann::json::array(), indices = nlohmann::json::array();
  for (const auto& v : m.surface.vertices)
    for (int a = 0; a < 3; ++a) positions.push_back(std::round(v[a] * 1000) / 1000);
  for (const auto& t : m.surface.triangles)
    for (int c : t) indices.push_back(c);
  return {{"name", m.name}, {"colour", m.colour}, {"positions", positions}, {"indices", indices}};
}

// Runs first: every error and console.error from here on is recorded for the self-check.
const char* kRecorder = R"JS(
window.phrenicChecks = {errors: [], charts: {}, pictures: {}, view3d: null, done: false};
window.addEventListener('error', function (e) { window.phrenicChecks.errors.push(String(e.message)); });
(function () {
  var original = console.error;
  console.error = function () {
    window.phrenicChecks.errors.push(Array.prototype.map.call(arguments, String).join(' '));
    original.apply(console, arguments);
  };
})();
)JS";

// The page's own script: tables, charts, the 3D view, then the self-check.
const char* kPage = R"JS(
(function () {
  'use strict';
  var data = JSON.parse(document.getElementById('phrenic-data').textContent);
  var checks = window.phrenicChecks;
  var report = data.report;
  function el(tag, attrs, text) {
    var e = document.createElement(tag);
    for (var k in (attrs || {})) e.setAttribute(k, attrs[k]);
    if (text !== undefined) e.textContent = text;
    return e;
  }
  function fmt(x, digits) {
    if (x === null || x === undefined) return '–';
    if (typeof x !== 'number') return String(x);
    var d = digits === undefined ? 3 : digits;
    return Math.abs(x) >= 1000 ? x.toFixed(0) : Number(x.toPrecision(d + 1)).toString();
  }
  function table(parent, head, rows) {
    var t = el('table');
    var tr = el('tr');
    head.forEach(function (h) { tr.appendChild(el('th', {}, h)); });
    t.appendChild(tr);
    rows.forEach(function (r) {
      var row = el('tr');
      r.forEach(function (c) { row.appendChild(el('td', {}, typeof c === 'number' ? fmt(c) : (c === null ? '–' : String(c)))); });
      t.appendChild(row);
    });
    parent.appendChild(t);
    return t;
  }
  function section(id) { return document.getElementById(id); }
  function chart(parent, id, config) {
    var box = el('div', {'class': 'chart'});
    var canvas = el('canvas', {id: id, width: 640, height: 320});
    box.appendChild(canvas);
    parent.appendChild(box);
    config.options = Object.assign({animation: false, responsive: false}, config.options || {});
    new Chart(canvas.getContext('2d'), config);
    var pixels = canvas.getContext('2d').getImageData(0, 0, canvas.width, canvas.height).data, drawn = 0;
    for (var i = 3; i < pixels.length; i += 4) if (pixels[i] > 0) ++drawn;
    // drawn, and with data: axes alone would pass the pixel count; every dataset has finite values
    var values = 0, finite = true;
    config.data.datasets.forEach(function (d) {
      d.data.forEach(function (p) {
        var v = typeof p === 'number' ? p : (p && p.y);
        ++values;
        finite = finite && typeof v === 'number' && isFinite(v);
      });
    });
    checks.charts[id] = drawn > 500 && values > 0 && finite;
  }
  function xy(xs, ys) { return xs.map(function (x, i) { return {x: x, y: ys[i]}; }); }
  function line(label, points, colour, axis) {
    return {label: label, data: points, borderColor: colour, backgroundColor: colour, pointRadius: 0, borderWidth: 1.5,
            showLine: true, fill: false, yAxisID: axis || 'y'};
  }
  function axes(xTitle, yTitle, y2Title) {
    var s = {x: {type: 'linear', title: {display: true, text: xTitle}}, y: {title: {display: true, text: yTitle}}};
    if (y2Title) s.y2 = {position: 'right', title: {display: true, text: y2Title}, grid: {drawOnChartArea: false}};
    return {scales: s};
  }

  // the case and its input checks
  section('case-json').textContent = JSON.stringify(report['case'], null, 2);
  var checkRows = [];
  Object.keys(report.checks || {}).forEach(function (k) {
    var c = report.checks[k];
    checkRows.push([k, c.file, c.vertices, c.faces, c.closed ? 'closed' : 'open', (c.warnings || []).concat(c.problems || []).join('; ') || 'none']);
  });
  table(section('checks'), ['surface', 'file', 'vertices', 'faces', '', 'warnings and problems'], checkRows);

  // the registration's residual
  var res = report.registration && report.registration.residuals;
  if (res) {
    var rows = [];
    [['registered → patient', res.predicted_to_reference], ['patient → registered', res.reference_to_predicted]].forEach(function (d) {
      var a = d[1].area_weighted;
      rows.push([d[0], a.mean, a.rms, a.median, a.p95, d[1].max]);
    });
    table(section('registration'), ['direction (area-weighted)', 'mean mm', 'RMS mm', 'median mm', 'p95 mm', 'max mm'], rows);
  }

  // the measures, Table 1 style
  var head = ['measure', 'reference', 'predicted', 'error'].concat(data.table.columns);
  table(section('measures'), head, data.table.rows.map(function (r) {
    return [r.label, r.reference, r.predicted, r.error].concat(r.columns);
  }));

  // the fit
  if (report.fit) {
    var f = report.fit;
    table(section('fit'), ['parameter', 'initial', 'fitted', 'std', 'unit', 'note'], f.names.map(function (n) {
      var p = f.parameters[n];
      return [n, p.initial, p.value, p.std, p.unit || '', p.undetermined || ''];
    }));
  } else {
    section('fit').appendChild(el('p', {}, 'No calibration: the template\'s parameters.'));
  }

  // curves
  var fig = data.figures;
  chart(section('curves'), 'chart-inspiration', {type: 'scatter', data: {datasets: [
    line('ΔV (ml)', xy(fig.inspiration.t_s, fig.inspiration.delta_V_ml), '#1f77b4'),
    line('activation A(t)', xy(fig.inspiration.t_s, fig.inspiration.activation), '#d62728', 'y2')]},
    options: axes('time (s)', 'ΔV (ml)', 'A')});
  if (fig.apex) {
    chart(section('curves'), 'chart-trace', {type: 'scatter', data: {datasets: [
      line('ΔV (ml)', xy(fig.apex.time_s, fig.apex.delta_V_ml), '#1f77b4'),
      line('activation A(t)', xy(fig.apex.time_s, fig.apex.activation), '#d62728', 'y2')]},
      options: axes('time over the trace (s)', 'ΔV (ml)', 'A')});
    chart(section('curves'), 'chart-apex', {type: 'scatter', data: {datasets: [
      line('left dome apex, superior (mm)', xy(fig.apex.time_s, fig.apex.left_si_mm), '#2ca02c'),
      Object.assign(line('right dome apex, superior (mm)', xy(fig.apex.time_s, fig.apex.right_si_mm), '#9467bd'), {borderDash: [6, 4]})]},
      options: axes('time over the trace (s)', 'apex height (mm)')});
  }

  // the distance distribution
  if (fig.histogram) {
    var h = fig.histogram;
    chart(section('distances'), 'chart-histogram', {type: 'bar', data: {labels: h.centres_mm.map(function (c) { return c.toFixed(1); }),
      datasets: [{label: 'share of the area (%)', data: h.share_percent, backgroundColor: '#1f77b4', yAxisID: 'y'},
                 {type: 'line', label: 'cumulative (%)', data: h.cumulative_percent, borderColor: '#d62728', pointRadius: 0, yAxisID: 'y2'}]},
      options: {scales: {x: {title: {display: true, text: 'distance predicted → reference (mm)'}}, y: {title: {display: true, text: '% of area'}},
                         y2: {position: 'right', min: 0, max: 100, title: {display: true, text: 'cumulative %'}, grid: {drawOnChartArea: false}}}}});
    table(section('distances'), ['within', '1 mm', '2 mm', '3 mm', '5 mm'], [['share of the predicted area'].concat(h.within_percent.map(function (x) { return fmt(x) + ' %'; }))]);
  }

  // error against run time
  if (fig.accuracy && fig.accuracy.runs.length) {
    var acc = fig.accuracy;
    table(section('accuracy'), ['run', 'particles', 'substep s', 'ΔV ml', 'run time s'], acc.runs.map(function (r) {
      return [r.name, r.particles, r.substep_s, r.delta_V_ml, r.wall_s];
    }));
    section('accuracy').appendChild(el('p', {}, 'Estimated error of this run: ΔV ' + fmt(acc.delta_V_ml) + ' ml, diaphragm ' + fmt(acc.diaphragm_max_mm) + ' mm at most (' + acc.method + ').'));
    chart(section('accuracy'), 'chart-accuracy', {type: 'scatter', data: {datasets: acc.runs.map(function (r, i) {
      return {label: r.name, data: [{x: r.wall_s, y: r.delta_V_ml}], pointRadius: 6, backgroundColor: ['#1f77b4', '#ff7f0e', '#2ca02c'][i % 3]};
    })}, options: axes('run time (s)', 'ΔV (ml)')});
  }

  // warnings and stages
  var w = section('warnings');
  (report.warnings.length ? report.warnings : ['none']).forEach(function (t) { w.appendChild(el('li', {}, t)); });
  table(section('stages'), ['stage', 'from the cache', 'time s'], report.stages.map(function (s) { return [s.name, s.cached ? 'yes' : 'no', s.wall_s]; }));

  // the 3D view
  (function () {
    var canvas = document.getElementById('view3d');
    var renderer;
    try {
      renderer = new THREE.WebGLRenderer({canvas: canvas, antialias: true, preserveDrawingBuffer: true});
    } catch (e) {
      checks.errors.push('3D view: no WebGL: ' + e.message);
      checks.view3d = false;
      return;
    }
    renderer.setClearColor(0xf4f4f4, 1);
    var scene = new THREE.Scene();
    var box = new THREE.Box3();
    data.meshes.forEach(function (m, i) {
      var g = new THREE.BufferGeometry();
      g.setAttribute('position', new THREE.Float32BufferAttribute(m.positions, 3));
      g.setIndex(m.indices);
      g.computeVertexNormals();
      var material = new THREE.MeshPhongMaterial({color: m.colour, side: THREE.DoubleSide, transparent: i > 0, opacity: i > 0 ? 0.55 : 1});
      var mesh = new THREE.Mesh(g, material);
      scene.add(mesh);
      g.computeBoundingBox();
      box.union(g.boundingBox);
    });
    var centre = box.getCenter(new THREE.Vector3()), size = box.getSize(new THREE.Vector3()).length();
    var camera = new THREE.PerspectiveCamera(35, canvas.width / canvas.height, size / 100, size * 10);
    var up = new THREE.Vector3().fromArray(data.superior), front = new THREE.Vector3().fromArray(data.anterior);
    camera.up.copy(up);
    camera.position.copy(centre).add(front.multiplyScalar(1.6 * size));
    camera.lookAt(centre);
    scene.add(new THREE.AmbientLight(0x606060));
    var light = new THREE.DirectionalLight(0xffffff, 0.8);
    camera.add(light);
    scene.add(camera);
    var controls = new THREE.OrbitControls(camera, canvas);
    controls.target.copy(centre);
    controls.update();
    function draw() { renderer.render(scene, camera); }
    controls.addEventListener('change', draw);
    draw();
    var gl = renderer.getContext(), pixels = new Uint8Array(canvas.width * canvas.height * 4), drawn = 0;
    gl.readPixels(0, 0, canvas.width, canvas.height, gl.RGBA, gl.UNSIGNED_BYTE, pixels);
    for (var i = 0; i < pixels.length; i += 4) if (Math.abs(pixels[i] - 0xf4) > 8 || Math.abs(pixels[i + 2] - 0xf4) > 8) ++drawn;
    checks.view3d = drawn > 1000;
  })();

  // the pictures: decoded, not blank
  var images = Array.prototype.slice.call(document.querySelectorAll('img.picture'));
  Promise.all(images.map(function (img) {
    return img.decode().then(function () {
      var c = document.createElement('canvas');
      c.width = img.naturalWidth;
      c.height = img.naturalHeight;
      var ctx = c.getContext('2d');
      ctx.drawImage(img, 0, 0);
      var p = ctx.getImageData(0, 0, c.width, c.height).data, colours = {};
      for (var i = 0; i < p.length; i += 16) colours[(p[i] << 16) | (p[i + 1] << 8) | p[i + 2]] = 1;
      checks.pictures[img.id] = img.naturalWidth > 0 && Object.keys(colours).length > 20;
    }, function () { checks.pictures[img.id] = false; checks.errors.push('picture ' + img.id + ' does not decode'); });
  })).then(function () {
    checks.done = true;
    document.getElementById('selfcheck').textContent = JSON.stringify(checks);
    document.title += ' [checked]';
  });
})();
)JS";

const char* kStyle = R"CSS(
body { font-family: sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; border-bottom: 1px solid #ccc; margin-top: 2em; }
table { border-collapse: collapse; margin: 0.8em 0; } th, td { border: 1px solid #ccc; padding: 3px 8px; text-align: right; }
th:first-child, td:first-child { text-align: left; }
pre { background: #f6f6f6; padding: 0.6em; overflow: auto; max-height: 24em; font-size: 0.85em; }
.synthetic { background: #fde9c8; border: 1px solid #e0a040; padding: 0.5em 1em; }
.pictures { display: flex; flex-wrap: wrap; gap: 8px; } .pictures figure { margin: 0; width: 360px; font-size: 0.85em; }
.chart { margin: 0.8em 0; } canvas#view3d { border: 1px solid #ccc; }
#selfcheck { display: none; }
)CSS";

}  // namespace

std::string page_html(const Page& page, const Libraries& libraries) {
  const std::string chart = read_library(libraries.chart, "libjs-chart.js");
  const std::string three = read_library(libraries.three, "libjs-three");
  const std::string orbit = read_library(libraries.orbit, "libjs-three");
  nlohmann::json data = page.data;
  data["meshes"] = nlohmann::json::array();
  for (const auto& m : page.meshes) data["meshes"].push_back(mesh_json(m));
  const nlohmann::json& report = page.data.at("report");
  const bool synthetic = report.at("case").value("synthetic", false);

  std::ostringstream h;
  h << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n"
    // nothing may be fetched: no network, no other file
    << "<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; script-src 'unsafe-inline'; "
       "style-src 'unsafe-inline'; img-src data:\">\n"
    << "<title>" << escape_html(page.title) << "</title>\n<style>" << kStyle << "</style>\n"
    << "<script>" << kRecorder << "</script>\n"
    << "<script>" << script_safe(chart) << "</script>\n"
    << "<script>" << script_safe(three) << "</script>\n"
    << "<script>" << script_safe(orbit) << "</script>\n"
    << "<script type=\"application/json\" id=\"phrenic-data\">" << script_safe(io::json_text(data, "report.html", -1)) << "</script>\n"
    << "</head><body>\n<h1>" << escape_html(page.title) << "</h1>\n";
  if (synthetic)
    h << "<p class=\"synthetic\"><b>Synthetic case.</b> The reference was made by phrenic itself (a twin with known "
         "parameters), not measured on a patient.</p>\n";
  const std::string description = report.at("case").value("description", "");
  if (!description.empty()) h << "<p>" << escape_html(description) << "</p>\n";
  h << "<p>phrenic " << escape_html(report.at("phrenic").value("version", "")) << " (" << escape_html(report.at("phrenic").value("git", ""))
    << "), threads " << report.value("threads", 0) << ", seed " << report.value("seed", 0) << ".</p>\n"
    << "<h2>Case</h2>\n<pre id=\"case-json\"></pre>\n<h3>Input checks</h3>\n<div id=\"checks\"></div>\n"
    << "<h2>Registration</h2>\n<p>The template's diaphragm registered onto the patient's end-expiration surface: the "
       "residual distance both ways.</p>\n<div id=\"registration\"></div>\n"
    << "<h2>Measures at end-inspiration</h2>\n<div id=\"measures\"></div>\n"
    << "<h2>Calibration</h2>\n<div id=\"fit\"></div>\n"
    << "<h2>Volume, activation and the domes' apices</h2>\n<div id=\"curves\"></div>\n"
    << "<h2>Predicted diaphragm</h2>\n<div class=\"pictures\">\n";
  for (size_t i = 0; i < page.pictures.size(); ++i)
    h << "<figure><img class=\"picture\" id=\"picture-" << i << "\" alt=\"" << escape_html(page.pictures[i].first)
      << "\" src=\"data:image/png;base64," << page.pictures[i].second << "\"><figcaption>" << escape_html(page.pictures[i].first)
      << "</figcaption></figure>\n";
  h << "</div>\n<div id=\"distances\"></div>\n"
    << "<h2>3D view</h2>\n<p>Drag to turn, scroll to zoom.";
  for (const auto& m : page.meshes) h << " <span style=\"color:" << escape_html(m.colour) << "\">■</span> " << escape_html(m.name);
  h << "</p>\n<canvas id=\"view3d\" width=\"900\" height=\"560\"></canvas>\n"
    << "<h2>Error against run time</h2>\n<div id=\"accuracy\"></div>\n"
    << "<h2>Warnings</h2>\n<ul id=\"warnings\"></ul>\n<h2>Stages</h2>\n<div id=\"stages\"></div>\n"
    << "<pre id=\"selfcheck\"></pre>\n"
    << "<script>" << kPage << "</script>\n</body></html>\n";
  return h.str();
}

}  // namespace phrenic::report
