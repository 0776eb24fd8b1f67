// Scene files (YAML): loaded (geometry from the samples, linked into the work folder) or refused.
// A loaded scene is written by pipeline::scene_yaml and loaded again, and the second writing equals
// the first (the writer's fixed point, as tests/test_scene_writer.cpp holds on the samples).
#include <filesystem>
#include <fstream>

#include "fuzz/fuzz_common.hpp"
#include "io/errors.hpp"
#include "pipeline/scene.hpp"

namespace {

std::string written(const phrenic::pipeline::LoadedScene& scene) {
  return phrenic::pipeline::scene_yaml(scene.spec, std::filesystem::absolute(scene.geometry_path).string(), scene.refine,
                                       scene.per_particle_scale);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace phrenic;
  pipeline::LoadedScene scene;
  try {
    scene = pipeline::load_scene(fuzz::input_file(data, size, "scene.yaml"));
  } catch (const io::InputError&) {
    return 0;
  }
  std::string once;
  try {
    once = written(scene);
  } catch (const io::InputError& e) {
    fuzz::violated(std::string("the writer refuses a scene that was read: ") + e.what());
  }
  const std::string path = fuzz::work_folder() + "/written.yaml";
  std::ofstream(path, std::ios::binary) << once;
  pipeline::LoadedScene again;
  try {
    again = pipeline::load_scene(path);
  } catch (const io::InputError& e) {
    fuzz::violated(std::string("the scene written from a read scene is refused: ") + e.what());
  }
  if (written(again) != once) fuzz::violated("scene round trip changed the scene");
  return 0;
}
