// Every long command, end to end (docs/robustness.md):
// - the same output bits on repeated runs and on 1, 2 and 3 threads, times aside;
// - killed (SIGKILL, SIGTERM) at a moment drawn from a fixed seed: nothing partial where the final
//   output goes, inputs unchanged, and the next run succeeds and removes what the killed one left.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <regex>
#include <string>
#include <thread>

#include "pipeline/files.hpp"
#include "test_util.hpp"
#include "twin_util.hpp"

namespace fs = std::filesystem;
using namespace phrenic;
using nlohmann::json;

namespace {

// A command's inputs, copied into `inputs` (so that they can be hashed whole), and its arguments.
struct Command {
  std::string name;
  std::function<std::string(const fs::path& out, int threads)> args;   // threads 0: the default
  bool threaded = true;
};

const fs::path& inputs_dir() {
  static const fs::path dir = [] {
    const fs::path d = test::make_temp_dir("commands-inputs");
    fs::copy(PHRENIC_SAMPLES, d, fs::copy_options::recursive);
    fs::copy_file(test::camitk("diaphragm.pml"), d / "mri-target.pml");
    test::coarse_healthy(d);   // healthy-r0.yaml: the healthy sample unrefined
    return d;
  }();
  return dir;
}

std::string in(const std::string& name) { return (inputs_dir() / name).string(); }

std::string threads_arg(int threads) { return threads > 0 ? " --threads " + std::to_string(threads) : ""; }

const std::vector<Command>& commands() {
  static const std::vector<Command> all = {
      {"simulate", [](const fs::path& out, int) { return "simulate " + in("trunk-healthy.yaml") + " --quiet --out " + out.string(); }, false},
      {"register",
       [](const fs::path& out, int t) {
         return "register --template " + in("trunk-healthy.yaml") + " --target " + in("mri-target.pml") + " --target-axes LSA --quiet --out " +
                out.string() + threads_arg(t);
       }},
      {"compare",
       [](const fs::path& out, int t) {
         return "compare " + in("twin/patient.vtp") + " " + in("twin/reference.vtp") + " --quiet --out " + out.string() + threads_arg(t);
       }},
      {"fit",
       [](const fs::path& out, int t) {
         return "fit " + in("healthy-r0.yaml") + " --delta-v 350 --free active_tension --quiet --out " + out.string() + threads_arg(t);
       }},
      {"predict",
       [](const fs::path& out, int t) {
         return "predict " + in("healthy-r0.yaml") + " --trace " + in("breathing-UAC-1-N-138-6.csv") +
                " --max-duration 20 --time-step 0.01 --quiet --out " + out.string() + threads_arg(t);
       }},
      {"run", [](const fs::path& out, int t) { return "run " + in("case-twin.yaml") + " --quiet --out " + out.string() + threads_arg(t); }},
  };
  return all;
}

// A JSON document without what measures the run's time: wall_s, timings_s, rates per second, the
// real-time factor.
void drop_times(json& j) {
  static const std::regex timing("(^|_)(wall|timings?|elapsed|seconds|per_s)(_s)?$|real_time_factor");
  if (j.is_object()) {
    for (auto it = j.begin(); it != j.end();) {
      if (std::regex_search(it.key(), timing)) it = j.erase(it);
      else drop_times(*it++);
    }
  } else if (j.is_array()) {
    for (auto& v : j) drop_times(v);
  }
}

// Every file under `out` (hidden ones excepted), by relative path: its bytes, or for JSON its
// document without times. report.html embeds report.json and shows times: its data is compared
// through report.json, and the page is checked for being there.
std::map<std::string, std::string> outputs(const fs::path& out) {
  std::map<std::string, std::string> files;
  for (auto it = fs::recursive_directory_iterator(out); it != fs::recursive_directory_iterator(); ++it) {
    const std::string name = it->path().filename().string();
    if (name[0] == '.') {
      if (it->is_directory()) it.disable_recursion_pending();
      continue;
    }
    if (!it->is_regular_file()) continue;
    const std::string rel = fs::relative(it->path(), out).string();
    std::string bytes = test::read_file(it->path().string());
    if (it->path().extension() == ".json") {
      json j = json::parse(bytes);
      drop_times(j);
      // the thread count a run records is its setting, not a result; and a run resumed after a kill
      // says which stages it took from the cache
      if (j.is_object()) {
        j.erase("threads");
        if (j.contains("stages"))
          for (auto& stage : j["stages"]) stage.erase("cached");
        if (j.contains("case") && j["case"].is_object()) j["case"].erase("threads");
      }
      bytes = j.dump(1);
    } else if (it->path().extension() == ".html") {
      bytes = "(a page of " + std::string(bytes.size() > 1000 ? "more" : "less") + " than 1000 bytes)";
    }
    files[rel] = bytes;
  }
  return files;
}

// SHA-256 of every file under `dir`, by relative path.
std::map<std::string, std::string> hashes(const fs::path& dir) {
  std::map<std::string, std::string> h;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) h[fs::relative(e.path(), dir).string()] = pipeline::sha256_file(e.path().string());
  return h;
}

// The names of the outputs that differ between a and b (either side missing counts), or "".
std::string differing(const std::map<std::string, std::string>& a, const std::map<std::string, std::string>& b) {
  std::string names;
  for (const auto& [name, bytes] : a) {
    if (!b.count(name)) {
      names += " " + name + "(gone)";
    } else if (b.at(name) != bytes) {   // the name, and where it first differs
      const std::string& other = b.at(name);
      std::size_t at = 0;
      while (at < bytes.size() && at < other.size() && bytes[at] == other[at]) ++at;
      const std::size_t from = bytes.rfind('\n', at) == std::string::npos ? 0 : bytes.rfind('\n', at) + 1;
      names += " " + name + " [" + bytes.substr(from, 80) + " | " + other.substr(from, 80) + "]";
    }
  }
  for (const auto& entry : b)
    if (!a.count(entry.first)) names += " " + entry.first + "(new)";
  return names;
}

struct Timed {
  int status;
  double seconds;
};

// The command started in the background and sent `signal` `delay_s` after its SIGTERM handler is
// in place (SigCgt in /proc/PID/status; before that, while its libraries load, a signal can only
// kill it, and on a busy machine that takes longer than any fixed wait); no signal when null.
Timed run_signalled(const std::string& args, const fs::path& dir, const char* signal, double delay_s) {
  std::string script = std::string(PHRENIC_EXE) + " " + args + " > " + (dir / "stdout.txt").string() + " 2> " + (dir / "stderr.txt").string();
  if (signal)
    script += " & pid=$!; "
              "while kill -0 $pid 2>/dev/null; do "
              "caught=$(sed -n \"s/^SigCgt:[[:space:]]*//p\" /proc/$pid/status 2>/dev/null); "
              "[ -n \"$caught\" ] && [ $(( 0x$caught & 16384 )) -ne 0 ] && break; sleep 0.005; done; "
              "sleep " + std::to_string(delay_s) + "; kill -" + signal + " $pid 2>/dev/null; wait $pid; exit $?";
  const auto t0 = std::chrono::steady_clock::now();
  const int raw = std::system(("sh -c '" + script + "'").c_str());
  return {WIFEXITED(raw) ? WEXITSTATUS(raw) : -1, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()};
}

class Commands : public ::testing::TestWithParam<std::size_t> {
 protected:
  void SetUp() override { dir_ = test::make_temp_dir("commands"); }
  void TearDown() override { fs::remove_all(dir_); }
  const Command& command() const { return commands()[GetParam()]; }
  fs::path dir_;
};

std::string name_of(const ::testing::TestParamInfo<std::size_t>& info) { return commands()[info.param].name; }

}  // namespace

// Repeated, and on 1, 2 and 3 threads: the same files with the same bits, times aside.
TEST_P(Commands, TheSameBitsOnRepeatedRunsAndAnyThreadCount) {
  const Command& c = command();
  const fs::path first = dir_ / "first";
  const test::CliRun r = test::run_cli(c.args(first, c.threaded ? 1 : 0), dir_);
  ASSERT_EQ(r.status, 0) << r.err;
  const auto reference = outputs(first);
  ASSERT_FALSE(reference.empty());
  for (int threads : c.threaded ? std::vector<int>{1, 2, 3} : std::vector<int>{0, 0}) {
    SCOPED_TRACE("threads " + std::to_string(threads));
    const fs::path again = dir_ / ("threads-" + std::to_string(threads));
    const test::CliRun s = test::run_cli(c.args(again, threads), dir_);
    ASSERT_EQ(s.status, 0) << s.err;
    EXPECT_EQ(differing(reference, outputs(again)), "");
    fs::remove_all(again);
  }
}

// SIGKILL and SIGTERM at a moment within the command's own run time (drawn from seed 17 + the
// command's index, after start-up; printed): what is under a final name is a finished output, the inputs are
// unchanged, SIGTERM exits 143, and the next run into the same folder succeeds and leaves no hidden
// folder behind.
TEST_P(Commands, KilledAtARandomMomentLeavesNothingPartial) {
  const Command& c = command();
  const auto before = hashes(inputs_dir());
  const fs::path clean = dir_ / "clean";
  const Timed full = run_signalled(c.args(clean, 0), dir_, nullptr, 0);
  ASSERT_EQ(full.status, 0) << test::read_file((dir_ / "stderr.txt").string());
  const auto finished = outputs(clean);
  std::mt19937 random(17 + unsigned(GetParam()));
  for (const char* signal : {"KILL", "TERM"}) {
    // after the program's handlers are in place (run_signalled waits for them), within 80 % of
    // what is left of its run (its libraries load in about 0.2 s)
    const double delay = std::uniform_real_distribution<double>(0, 1)(random) * std::max(0.0, 0.8 * full.seconds - 0.2);
    SCOPED_TRACE(std::string(signal) + " after " + std::to_string(delay) + " s of " + std::to_string(full.seconds));
    const fs::path out = dir_ / (std::string("killed-") + signal);
    const Timed killed = run_signalled(c.args(out, 0), dir_, signal, delay);
    const std::string err = test::read_file((dir_ / "stderr.txt").string());
    if (killed.status == 0) {
      std::cout << c.name << ": the " << signal << " came after the end (" << delay << " s)\n";
    } else {
      EXPECT_EQ(killed.status, std::string(signal) == "TERM" ? 143 : 137) << err;   // sh: 128 + the signal
    }
    if (std::string(signal) == "TERM" && killed.status == 143) {
      EXPECT_NE(err.find("error: terminated (SIGTERM)"), std::string::npos) << err;
    }
    // under final names: nothing, or finished outputs only (run: whole stage folders)
    if (fs::exists(out)) {
      for (const auto& [name, bytes] : outputs(out)) {
        ASSERT_TRUE(finished.count(name)) << name << " is not an output of a finished run";
        if (name.size() > 5 && name.substr(name.size() - 5) == ".json") {
          EXPECT_EQ(bytes, finished.at(name)) << name;
        }
      }
      if (c.name != "run") {   // a stage's outputs are published together
        const auto now = outputs(out);
        EXPECT_TRUE(now.empty() || now.size() == finished.size()) << now.size() << " of " << finished.size() << " outputs";
      }
    }
    EXPECT_EQ(hashes(inputs_dir()), before) << "an input changed";
    // the next run: succeeds, gives the finished outputs, and removes the killed run's hidden folder
    const Timed next = run_signalled(c.args(out, 0), dir_, nullptr, 0);
    ASSERT_EQ(next.status, 0) << test::read_file((dir_ / "stderr.txt").string());
    EXPECT_EQ(differing(finished, outputs(out)), "");
    for (const auto& e : fs::recursive_directory_iterator(out))
      EXPECT_NE(e.path().filename().string()[0], '.') << e.path() << " was left";
  }
}

INSTANTIATE_TEST_SUITE_P(Each, Commands, ::testing::Range<std::size_t>(0, 6), name_of);
