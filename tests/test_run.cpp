// phrenic run: the case file's checks, the bundled cases end to end, the cache, the report's
// numbers against `phrenic compare`, thread-count independence, and report.html in a browser.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <chrono>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <regex>
#include <unistd.h>

#include "test_util.hpp"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace phrenic;

namespace {

json read_json(const fs::path& p) { return json::parse(test::read_file(p.string())); }

// A case file in `dir` from `text`, with SAMPLES standing for the samples folder.
std::string write_case(const fs::path& dir, const std::string& name, std::string text) {
  text = std::regex_replace(text, std::regex("SAMPLES"), PHRENIC_SAMPLES);
  const std::string path = (dir / name).string();
  test::write_file(path, text);
  return path;
}

const char* kMinimal =
    "name: t\n"
    "patient:\n"
    "  surface: SAMPLES/twin/patient.vtp\n"
    "  axes: LSA\n"
    "template: SAMPLES/trunk-healthy.yaml\n"
    "simulation: {error_estimate: none}\n";

// report.json without what depends on time: wall times, rates and the stages' cache flags.
json without_times(json j) {
  if (j.is_object()) {
    for (const char* k : {"wall_s", "run_wall_s", "total_wall_s", "steps_per_s", "real_time_factor", "timings_s", "cached"}) j.erase(k);
    for (auto& [k, v] : j.items()) v = without_times(v);
  } else if (j.is_array()) {
    for (auto& v : j) v = without_times(v);
  }
  return j;
}

std::vector<std::string> stages_that_ran(const json& report) {
  std::vector<std::string> ran;
  for (const auto& s : report["stages"])
    if (!s["cached"].get<bool>()) ran.push_back(s["name"]);
  return ran;
}

// report.html loaded from disk in headless Chromium with the network off (a proxy that does not
// exist, and the page's own Content-Security-Policy): no console error, every chart in `charts`,
// the three pictures and the 3D view drawn and not blank (the page's self-check).
void expect_report_draws(const std::string& html, const fs::path& dir, const std::vector<std::string>& charts) {
  const std::string dom = (dir / "dom.html").string();
  const std::string chromium =
      "chromium --headless --no-sandbox --disable-gpu --use-angle=swiftshader --enable-unsafe-swiftshader --disable-quic "
      "--no-first-run --disable-background-networking --disable-component-update --disable-sync --proxy-server=127.0.0.1:9 "
      "--user-data-dir=" + (dir / "chromium").string() + " --virtual-time-budget=20000 --dump-dom file://" + html + " > " + dom +
      " 2> " + (dir / "chromium.log").string();
  ASSERT_EQ(std::system(chromium.c_str()), 0) << "chromium (Debian's, tools/install-deps.sh) must be installed";
  const std::string page = test::read_file(dom);
  std::smatch m;
  ASSERT_TRUE(std::regex_search(page, m, std::regex("<pre id=\"selfcheck\">([^<]*)</pre>"))) << page.substr(0, 2000);
  const json checks = json::parse(m[1].str());
  EXPECT_TRUE(checks["done"].get<bool>());
  EXPECT_TRUE(checks["errors"].empty()) << checks["errors"];
  EXPECT_EQ(checks["charts"].size(), charts.size()) << checks["charts"];
  for (const auto& chart : charts) EXPECT_EQ(checks["charts"][chart], true) << chart;
  ASSERT_EQ(checks["pictures"].size(), 3u);
  for (const auto& [id, ok] : checks["pictures"].items()) EXPECT_TRUE(ok.get<bool>()) << id;
  EXPECT_EQ(checks["view3d"], true);
}

}  // namespace

// ---- the case file: refused before any stage runs, with file:line --------------------------------

struct Refused {
  int status;
  std::string err;
  bool stage_ran;
};

Refused run_refused(const std::string& text, const std::string& tag) {
  const fs::path dir = test::make_temp_dir("case-" + tag);
  const std::string path = write_case(dir, "case.yaml", text);
  const test::CliRun r = test::run_cli("run " + path + " --out " + (dir / "out").string() + " --quiet", dir);
  return {r.status, r.err, fs::exists(dir / "out" / "check")};
}

TEST(CaseFile, AnUnknownKeyIsRefusedWithItsLine) {
  const Refused r = run_refused(std::string(kMinimal) + "simulaton: {refine: 1}\n", "unknown");
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find("case.yaml:7: simulaton: unknown key"), std::string::npos) << r.err;
  EXPECT_FALSE(r.stage_ran);
  const Refused nested = run_refused(std::regex_replace(kMinimal, std::regex("  axes: LSA\n"), "  axes: LSA\n  unit: mm\n"), "nested");
  EXPECT_EQ(nested.status, 2);
  EXPECT_NE(nested.err.find("case.yaml:5: patient.unit: unknown key"), std::string::npos) << nested.err;
}

TEST(CaseFile, AMissingFileIsRefusedWithItsLine) {
  const Refused r = run_refused(std::regex_replace(kMinimal, std::regex("twin/patient.vtp"), "twin/nowhere.vtp"), "missing");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("case.yaml:3: patient.surface: no such file"), std::string::npos) << r.err;
  EXPECT_FALSE(r.stage_ran);
}

TEST(CaseFile, AxesThatDoNotMatchTheSurfaceAreRefused) {
  // the twin's dome rises along +y (LSA); LPS says +z, RIA says −y (both right-handed)
  for (const char* code : {"LPS", "RIA"}) {
    const Refused r = run_refused(std::regex_replace(kMinimal, std::regex("axes: LSA"), std::string("axes: ") + code), code);
    EXPECT_EQ(r.status, 2) << code;
    EXPECT_NE(r.err.find("the axes code does not match this surface"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("case.yaml:4: patient.axes: "), std::string::npos) << r.err;
    EXPECT_FALSE(r.stage_ran);
  }
}

TEST(CaseFile, OutOfRangeAndInconsistentValuesAreRefused) {
  const Refused refine = run_refused(std::regex_replace(kMinimal, std::regex("error_estimate: none"), "refine: 9"), "range");
  EXPECT_EQ(refine.status, 2);
  EXPECT_NE(refine.err.find("case.yaml:6: simulation.refine: 9 is out of range [0, 4]"), std::string::npos) << refine.err;
  const Refused calibration = run_refused(std::string(kMinimal) + "calibration: {type: delta_v}\n", "calibration");
  EXPECT_EQ(calibration.status, 2);
  EXPECT_NE(calibration.err.find("calibration.type: delta_v needs measured.delta_V_ml"), std::string::npos) << calibration.err;
  const Refused units = run_refused(std::regex_replace(kMinimal, std::regex("  axes: LSA\n"), "  axes: LSA\n  units: inch\n"), "units");
  EXPECT_EQ(units.status, 2);
  EXPECT_NE(units.err.find("patient.units: expected mm, cm or m"), std::string::npos) << units.err;
}

// A label image as the patient: its frame is RAS and its keys are its own; a surface takes none of them.
TEST(CaseFile, ALabelImagesKeysAreChecked) {
  const std::string mask = std::string(PHRENIC_TEST_DATA) + "/lung-masks/case_01_exp_mask.nii.gz";
  const std::string on_image = std::regex_replace(kMinimal, std::regex("  surface: [^\n]*\n  axes: LSA\n"), "  surface: " + mask + "\n  axes: LPS\n");
  ASSERT_NE(on_image, kMinimal);
  Refused r = run_refused(on_image, "image-axes");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("patient.axes: a label image's world frame is RAS, not LPS"), std::string::npos) << r.err;
  EXPECT_FALSE(r.stage_ran);
  r = run_refused(std::regex_replace(on_image, std::regex("axes: LPS"), "face: upper"), "image-face");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("patient.face: expected superior, inferior or all"), std::string::npos) << r.err;
  r = run_refused(std::regex_replace(kMinimal, std::regex("  axes: LSA\n"), "  axes: LSA\n  face: inferior\n"), "surface-face");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("patient.face: only for a label image"), std::string::npos) << r.err;
}

// ---- the twin: a known answer -------------------------------------------------------------------

// The twin's surfaces are what tests/make_twin_case.cpp writes, byte for byte.
TEST(RunCase, TheTwinSurfacesAreReproducible) {
  const fs::path dir = test::make_temp_dir("twin-make");
  ASSERT_EQ(std::system((std::string(PHRENIC_MAKE_TWIN) + " " + dir.string() + " > " + (dir / "log").string()).c_str()), 0);
  for (const char* f : {"patient.vtp", "reference.vtp"})
    EXPECT_TRUE(test::read_file((dir / f).string()) == test::read_file(std::string(PHRENIC_SAMPLES) + "/twin/" + f)) << f;
}

TEST(RunCase, TheTwinRecoversItsTensionAndItsReportIsCompareAndThreadFree) {
  const fs::path dir = test::make_temp_dir("twin-run");
  // the twin case without its (slow) finer runs
  std::string text = test::read_file(PHRENIC_SAMPLES "/case-twin.yaml");
  text = std::regex_replace(text, std::regex("twin/"), PHRENIC_SAMPLES "/twin/");
  text = std::regex_replace(text, std::regex("template: trunk-healthy.yaml"), "template: " PHRENIC_SAMPLES "/trunk-healthy.yaml");
  text = std::regex_replace(text, std::regex("error_estimate: time_step_and_refine"), "error_estimate: time_step");
  const std::string path = write_case(dir, "twin.yaml", text);
  json reports[2];
  for (int threads : {1, 2}) {
    const fs::path out = dir / ("out" + std::to_string(threads));
    const test::CliRun r = test::run_cli("run " + path + " --out " + out.string() + " --quiet --threads " + std::to_string(threads), dir);
    ASSERT_EQ(r.status, 0) << r.err;
    reports[threads - 1] = read_json(out / "report.json");
  }
  const json& report = reports[0];
  // the known tension, 0.26 N/mm, from 0.2 (the fit's aim: within 2 % at 0.3 mm noise)
  const double fitted = report["fit"]["parameters"]["active_tension"]["value"];
  EXPECT_NEAR(fitted, 0.26, 0.02 * 0.26);
  EXPECT_TRUE(report["case"]["synthetic"].get<bool>());
  // the predicted diaphragm lies on the reference, to its noise
  EXPECT_LT(report["comparison"]["predicted_to_reference"]["area_weighted"]["mean"].get<double>(), 0.5);
  // the same report on one thread and two, times (and the thread count itself) aside
  for (json& r : reports) {
    EXPECT_EQ(r["threads"], r["case"]["threads"]);
    r.erase("threads");
    r["case"].erase("threads");
  }
  EXPECT_EQ(without_times(reports[0]), without_times(reports[1]));

  // report.json's comparison is `phrenic compare`'s on the written surfaces, to the bit
  const fs::path cmp = dir / "out1" / "compare";
  const test::CliRun c = test::run_cli("compare " + (cmp / "predicted.vtp").string() + " " + (cmp / "reference.vtp").string() +
                                           " --seed 1 --sample-density 2 --tolerances 1,2,3,5 --quiet",
                                       dir);
  ASSERT_EQ(c.status, 0) << c.err;
  const json direct = json::parse(c.out);
  for (const char* k : {"predicted_to_reference", "reference_to_predicted", "hausdorff", "surface_dice", "sampling", "surfaces"})
    EXPECT_EQ(report["comparison"][k], direct[k]) << k;

  // its report draws, the distance histogram too; it says the case is synthetic
  expect_report_draws((dir / "out1" / "report.html").string(), dir, {"chart-inspiration", "chart-histogram", "chart-accuracy"});
  EXPECT_NE(test::read_file((dir / "out1" / "report.html").string()).find("Synthetic case."), std::string::npos);
}

// ---- the authors' case: the cache, and the report in a browser --------------------------------------

TEST(RunCase, TheCacheRedoesOnlyWhatAChangedTraceTouches) {
  const fs::path dir = test::make_temp_dir("run-cache");
  // the trace copied beside the case, so that it can change
  const std::string trace = (dir / "trace.csv").string();
  const std::string original = test::read_file(PHRENIC_SAMPLES "/breathing-UAC-1-N-138-6.csv");
  test::write_file(trace, original);
  std::string text = test::read_file(PHRENIC_SAMPLES "/case-authors-mri.yaml");
  text = std::regex_replace(text, std::regex("surface: mri-diaphragm.pml"), "surface: " PHRENIC_SAMPLES "/mri-diaphragm.pml");
  text = std::regex_replace(text, std::regex("template: trunk-healthy.yaml"), "template: " PHRENIC_SAMPLES "/trunk-healthy.yaml");
  text = std::regex_replace(text, std::regex("file: breathing-UAC-1-N-138-6.csv"), "file: " + trace);
  text = std::regex_replace(text, std::regex("max_duration_s: 60"), "max_duration_s: 20");
  const std::string path = write_case(dir, "case.yaml", text);
  const std::string out = (dir / "out").string();

  const test::CliRun first = test::run_cli("run " + path + " --out " + out, dir);
  ASSERT_EQ(first.status, 0) << first.err;
  const json a = read_json(dir / "out" / "report.json");
  EXPECT_EQ(stages_that_ran(a), (std::vector<std::string>{"check", "register", "fit", "simulate", "accuracy", "predict"}));
  const std::string html = test::read_file(out + "/report.html");

  // the same case again: everything from the cache, the same report; a killed run's hidden
  // folder (its process gone) is removed
  const fs::path killed = dir / "out" / ".predict.partial-4194302";
  fs::create_directories(killed);
  test::write_file((killed / "summary.json").string(), "{}");
  const test::CliRun again = test::run_cli("run " + path + " --out " + out, dir);
  ASSERT_EQ(again.status, 0) << again.err;
  const json b = read_json(dir / "out" / "report.json");
  EXPECT_TRUE(stages_that_ran(b).empty());
  EXPECT_EQ(without_times(a), without_times(b));
  EXPECT_NE(again.err.find("run: predict: cached (inputs unchanged)"), std::string::npos) << again.err;
  EXPECT_FALSE(fs::exists(killed));

  // the trace changes (its first 100 rows dropped): only the prediction runs again
  std::string shorter = original;
  size_t at = 0;
  for (int line = 0; line < 101; ++line) at = shorter.find('\n', at) + 1;
  const size_t header_end = shorter.find('\n') + 1;
  shorter.erase(header_end, at - header_end);
  test::write_file(trace, shorter);
  const test::CliRun changed = test::run_cli("run " + path + " --out " + out, dir);
  ASSERT_EQ(changed.status, 0) << changed.err;
  const json c = read_json(dir / "out" / "report.json");
  EXPECT_EQ(stages_that_ran(c), (std::vector<std::string>{"predict"}));
  EXPECT_NE(c["inputs"]["trace"]["sha256"], a["inputs"]["trace"]["sha256"]);
  EXPECT_EQ(c["fit"], a["fit"]);
  EXPECT_NE(c["prediction"], a["prediction"]);

  // the report: the paper's Table 1 beside the prediction
  const json& table = a["measures"]["table"];
  ASSERT_EQ(table.size(), 4u);
  EXPECT_EQ(table[0]["measure"], "delta_V_ml");
  EXPECT_EQ(table[0]["reference"], 466.0);
  EXPECT_EQ(table[0]["columns"]["paper, model"], 438.0);
  EXPECT_NEAR(table[0]["predicted"].get<double>(), 466, 3 * 4.66);   // calibrated to it
  EXPECT_NE(html.find("paper, model"), std::string::npos);

  // report.html in headless Chromium, offline: no console error; every chart, picture and the 3D view drawn
  expect_report_draws(out + "/report.html", dir, {"chart-inspiration", "chart-trace", "chart-apex", "chart-accuracy"});
  // the page forbids every fetch (its Content-Security-Policy)
  EXPECT_NE(html.find("default-src 'none'"), std::string::npos);
}

// SIGTERM and SIGINT end a run promptly with 143 / 130 and one error line; every stage folder under
// a final name is a finished one (its stage.json written), the rest stays hidden.
TEST(Outputs, SigtermAndSigintEndARunPromptlyWithTheirStatus) {
  const fs::path dir = test::make_temp_dir("run-signal");
  std::string text = test::read_file(PHRENIC_SAMPLES "/case-twin.yaml");
  text = std::regex_replace(text, std::regex("twin/"), PHRENIC_SAMPLES "/twin/");
  text = std::regex_replace(text, std::regex("template: trunk-healthy.yaml"), "template: " PHRENIC_SAMPLES "/trunk-healthy.yaml");
  const std::string path = write_case(dir, "twin.yaml", text);
  for (const auto& [signal, status] : {std::pair{"TERM", 143}, std::pair{"INT", 130}}) {
    SCOPED_TRACE(signal);
    const fs::path out = dir / (std::string("out-") + signal);
    const std::string err = (dir / "stderr.txt").string();
    // started, given 3 s (the twin's run takes about 18), then signalled; the shell reports its status
    const std::string script = std::string(PHRENIC_EXE) + " run " + path + " --out " + out.string() + " --quiet 2> " + err +
                               " & pid=$!; sleep 3; kill -" + signal + " $pid; wait $pid; exit $?";
    const auto t0 = std::chrono::steady_clock::now();
    const int raw = std::system(("sh -c '" + script + "'").c_str());
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ASSERT_TRUE(WIFEXITED(raw));
    EXPECT_EQ(WEXITSTATUS(raw), status);
    EXPECT_LT(seconds, 8);
    const std::string message = test::read_file(err);
    EXPECT_NE(message.find(std::string("error: ") + (status == 143 ? "terminated (SIGTERM)" : "interrupted (SIGINT)")), std::string::npos)
        << message;
    if (fs::exists(out))
      for (const auto& entry : fs::directory_iterator(out)) {
        const std::string name = entry.path().filename().string();
        if (name[0] == '.' || !entry.is_directory()) continue;
        EXPECT_TRUE(fs::exists(entry.path() / "stage.json")) << name << " is under its final name without its stage.json";
      }
  }
}

// Any command's hidden output folder that a killed run left (its process gone) is removed by the
// next run into the same folder; one whose process lives is left alone.
TEST(Outputs, AKilledRunsHiddenFolderIsRemovedByTheNext) {
  const fs::path dir = test::make_temp_dir("outputs-killed");
  const fs::path out = dir / "out";
  const fs::path dead = out / ".partial-4194301", alive = out / (".partial-" + std::to_string(::getppid()));
  for (const auto& p : {dead, alive}) {
    fs::create_directories(p);
    test::write_file((p / "summary.json").string(), "{}");
  }
  const test::CliRun r = test::run_cli("simulate " PHRENIC_SAMPLES "/trunk-paper.yaml --no-frames --quiet --out " + out.string(), dir);
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_FALSE(fs::exists(dead));
  EXPECT_TRUE(fs::exists(alive));
  EXPECT_TRUE(fs::exists(out / "summary.json"));
}
