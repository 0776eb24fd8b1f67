// The scene writer (pipeline::scene_yaml) against the reader: every sample, written and read back,
// is the same scene (a fixed point of write ∘ read) and simulates to the same bits.
#include <gtest/gtest.h>

#include <filesystem>

#include "pipeline/scene.hpp"
#include "pipeline/simulate.hpp"
#include "sim/model.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace phrenic;

namespace {

// The sample written by the writer into `dir` (its PML by absolute path) and loaded again.
pipeline::LoadedScene written_and_read(const pipeline::LoadedScene& scene, const fs::path& dir, const std::string& name, int refine) {
  const std::string text = pipeline::scene_yaml(scene.spec, fs::absolute(scene.geometry_path).string(), refine,
                                                scene.per_particle_scale, "written by the test");
  const std::string path = (dir / name).string();
  test::write_file(path, text);
  return pipeline::load_scene(path);
}

// The run's end-inspiration measures and positions, bit for bit.
void expect_same_run(const pipeline::LoadedScene& a, const pipeline::LoadedScene& b) {
  pipeline::LoadedScene sa = a, sb = b;
  for (auto* s : {&sa, &sb}) s->spec.integrator.duration = s->spec.activation.end_inspiration() + 0.01;
  const pipeline::SimulateResult ra = pipeline::simulate(sa, sim::compile(sa.spec), {});
  const pipeline::SimulateResult rb = pipeline::simulate(sb, sim::compile(sb.spec), {});
  ASSERT_TRUE(ra.status.ok()) << ra.status.message;
  ASSERT_TRUE(rb.status.ok()) << rb.status.message;
  ASSERT_EQ(ra.final.volumes.size(), rb.final.volumes.size());
  for (size_t v = 0; v < ra.final.volumes.size(); ++v) EXPECT_EQ(test::bits(ra.final.volumes[v]), test::bits(rb.final.volumes[v]));
  EXPECT_EQ(test::bits(ra.final.measures.delta_H_mm), test::bits(rb.final.measures.delta_H_mm));
  EXPECT_EQ(ra.summary["parameters"], rb.summary["parameters"]);
}

}  // namespace

TEST(SceneWriter, EverySampleReadsBackAsTheSameScene) {
  const fs::path dir = test::make_temp_dir("scene-writer");
  for (const char* sample : {"trunk-healthy.yaml", "trunk-hemiparalysis.yaml", "trunk-paper.yaml"}) {
    SCOPED_TRACE(sample);
    const pipeline::LoadedScene scene = pipeline::load_scene(std::string(PHRENIC_SAMPLES) + "/" + sample);
    const pipeline::LoadedScene back = written_and_read(scene, dir, sample, scene.refine);
    // a fixed point: the scene read back writes the same text
    EXPECT_EQ(pipeline::scene_yaml(back.spec, fs::absolute(back.geometry_path).string(), back.refine, back.per_particle_scale),
              pipeline::scene_yaml(scene.spec, fs::absolute(scene.geometry_path).string(), scene.refine, scene.per_particle_scale));
    EXPECT_EQ(back.spec.geometry.positions.size(), scene.spec.geometry.positions.size());
    expect_same_run(scene, back);
  }
}

TEST(SceneWriter, ARefinedPerParticleSceneStatesTheFilesValues) {
  // the paper's per-particle trunk refined once: k and masses are scaled in the spec, not in the file
  const fs::path dir = test::make_temp_dir("scene-writer-pp");
  const pipeline::LoadedScene scene = pipeline::load_scene(PHRENIC_SAMPLES "/trunk-paper.yaml", 1);
  ASSERT_NE(scene.per_particle_scale, 1.0);
  const std::string text = pipeline::scene_yaml(scene.spec, fs::absolute(scene.geometry_path).string(), 1, scene.per_particle_scale);
  EXPECT_NE(text.find("diaphragme: {kind: muscular, k_elasticity: 2.8e+06}"), std::string::npos) << text.substr(0, 1500);
  const pipeline::LoadedScene back = written_and_read(scene, dir, "paper-r1.yaml", 1);
  EXPECT_EQ(back.per_particle_scale, scene.per_particle_scale);
  // (k × r) / r × r is k × r to an ulp, not always to the bit; this model folds when refined
  // (docs/model.md), so it is compared, not run
  for (size_t m = 0; m < scene.spec.materials.size(); ++m)
    EXPECT_NEAR(back.spec.materials[m].k_elasticity, scene.spec.materials[m].k_elasticity, 1e-15 * scene.spec.materials[m].k_elasticity)
        << scene.spec.materials[m].component;
}

TEST(SceneWriter, NumbersAreWrittenExactly) {
  const fs::path dir = test::make_temp_dir("scene-writer-exact");
  pipeline::LoadedScene scene = pipeline::load_scene(PHRENIC_SAMPLES "/trunk-healthy.yaml");
  scene.spec.fibres->active_tension = 0.1 + 0.2;   // 0.30000000000000004
  scene.spec.gravity = {0, -9810.000000000002, 0};
  const pipeline::LoadedScene back = written_and_read(scene, dir, "exact.yaml", scene.refine);
  EXPECT_EQ(test::bits(*back.spec.fibres->active_tension), test::bits(0.1 + 0.2));
  EXPECT_EQ(test::bits(back.spec.gravity.y()), test::bits(-9810.000000000002));
}
