// The registered scene in memory (pipeline::registered_scene) against the one its files state:
// the same model, simulated to the same bits.
#include <gtest/gtest.h>

#include <filesystem>

#include "pipeline/register.hpp"
#include "pipeline/simulate.hpp"
#include "sim/model.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace phrenic;

namespace {

// The scene's run to the end of inspiration: its positions there.
std::vector<sim::Vec3> end_inspiration(pipeline::LoadedScene scene) {
  scene.spec.integrator.duration = scene.spec.activation.end_inspiration() + 0.01;
  const pipeline::SimulateResult r = pipeline::simulate(scene, sim::compile(scene.spec), {});
  EXPECT_TRUE(r.status.ok()) << r.status.message;
  return r.end_inspiration_x;
}

void expect_in_memory_is_files(const std::string& template_path, const std::string& target, const std::string& axes) {
  const fs::path dir = test::make_temp_dir("register-scene");
  pipeline::RegisterInputs inputs;
  inputs.templ = pipeline::load_template(template_path);
  inputs.target = pipeline::load_target(target, axes);
  pipeline::RegisterOptions options;
  options.self_intersections = false;
  pipeline::RegisterResult r = pipeline::register_template(inputs, options);
  ASSERT_TRUE(r.ok);
  pipeline::write_registration(dir.string(), inputs, options, r);
  ASSERT_TRUE(r.ok);
  const pipeline::LoadedScene files = pipeline::load_scene((dir / "registered.yaml").string());
  const pipeline::LoadedScene memory = pipeline::registered_scene(inputs, r, dir.string());
  EXPECT_EQ(memory.path, files.path);
  EXPECT_EQ(memory.geometry_path, files.geometry_path);
  // the same text: the writer of the one is the reader of the other
  EXPECT_EQ(pipeline::scene_yaml(memory.spec, "registered.pml", 0), pipeline::scene_yaml(files.spec, "registered.pml", 0));
  ASSERT_EQ(memory.spec.geometry.positions.size(), files.spec.geometry.positions.size());
  for (size_t p = 0; p < files.spec.geometry.positions.size(); ++p)
    for (int a = 0; a < 3; ++a)
      ASSERT_EQ(test::bits(memory.spec.geometry.positions[p][a]), test::bits(files.spec.geometry.positions[p][a])) << p;
  const std::vector<sim::Vec3> a = end_inspiration(memory), b = end_inspiration(files);
  ASSERT_EQ(a.size(), b.size());
  ASSERT_FALSE(a.empty());
  for (size_t p = 0; p < a.size(); ++p)
    for (int k = 0; k < 3; ++k) ASSERT_EQ(test::bits(a[p][k]), test::bits(b[p][k])) << "particle " << p;
}

}  // namespace

TEST(RegisterScene, InMemoryIsTheFilesScene) {
  // the refined physical trunk onto the twin's diaphragm (generated fibres become pairs)
  expect_in_memory_is_files(PHRENIC_SAMPLES "/trunk-healthy.yaml", PHRENIC_SAMPLES "/twin/patient.vtp", "LSA");
}

TEST(RegisterScene, InMemoryIsTheFilesSceneWithLoads) {
  // a scene with LML loads (left to registered.lml) and per-particle materials
  const fs::path dir = test::make_temp_dir("register-scene-lml");
  std::string yaml = test::read_file(PHRENIC_SAMPLES "/trunk-paper.yaml");
  yaml.replace(yaml.find("pml: human-trunk.pml"), 20, "pml: " PHRENIC_SAMPLES "/human-trunk.pml");
  test::write_file((dir / "loads.lml").string(),
                   "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<loads xmlns='http://www-timc.imag.fr/load' "
                   "xmlns:xsi='http://www.w3.org/2001/XMLSchema-instance'>\n"
                   "<load xsi:type=\"Force\"><appliedTo>239</appliedTo><direction x=\"0\" y=\"-1\" z=\"0\"/>"
                   "<valueEvent date=\"0\" value=\"0.5\"/><unit>N</unit></load>\n</loads>\n");
  yaml.replace(yaml.find("name:"), 5, "loads: loads.lml\nname:");
  test::write_file((dir / "paper.yaml").string(), yaml);
  expect_in_memory_is_files((dir / "paper.yaml").string(), PHRENIC_SAMPLES "/twin/patient.vtp", "LSA");
}
