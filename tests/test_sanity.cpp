// Physically sane, not only finite (sim/sanity.hpp, pipeline/sanity.hpp): triangles turned over,
// volumes out of range and faces through each other are each caught and named, and a sane run
// is not flagged.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "pipeline/sanity.hpp"
#include "pipeline/scene.hpp"
#include "pipeline/simulate.hpp"
#include "sim/sanity.hpp"
#include "test_util.hpp"

namespace phrenic {
namespace {

using sim::Vec3;

Vec3 rotated_about_z(const Vec3& p, double degrees) {
  const double a = degrees * M_PI / 180;
  return {std::cos(a) * p.x() - std::sin(a) * p.y(), std::sin(a) * p.x() + std::cos(a) * p.y(), p.z()};
}

TEST(Sanity, FlippedTrianglesAreThoseTurnedByNinetyDegreesOrMore) {
  const std::vector<Vec3> rest = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}};
  const sim::Triangles tris = {{0, 1, 2}, {1, 3, 2}};
  // a rigid turn about an in-plane axis: 80 degrees keeps the orientation, 100 turns it over
  auto tilted = [&](double degrees) {
    std::vector<Vec3> x;
    const double a = degrees * M_PI / 180;
    for (const Vec3& p : rest) x.push_back({p.x(), std::cos(a) * p.y(), std::sin(a) * p.y()});
    return x;
  };
  EXPECT_EQ(sim::flipped_triangles(tris, rest, tilted(80)), 0);
  EXPECT_EQ(sim::flipped_triangles(tris, rest, tilted(100)), 2);
  // a turn about the normal never flips
  std::vector<Vec3> spun;
  for (const Vec3& p : rest) spun.push_back(rotated_about_z(p, 170));
  EXPECT_EQ(sim::flipped_triangles(tris, rest, spun), 0);
  // one corner pushed across the opposite edge folds that triangle only
  std::vector<Vec3> folded = rest;
  folded[3] = {-0.2, -0.2, 0};
  std::vector<int> first;
  EXPECT_EQ(sim::flipped_triangles(tris, rest, folded, &first), 1);
  EXPECT_EQ(first, std::vector<int>{1});
}

sim::Model healthy_model() { return sim::compile(pipeline::load_scene(PHRENIC_SAMPLES "/trunk-paper.yaml").spec); }

TEST(Sanity, TheRestStateIsSane) {
  const sim::Model m = healthy_model();
  EXPECT_TRUE(sim::check_sane(m, sim::initial_state(m)).ok());
}

TEST(Sanity, AMirroredTrunkHasItsTrianglesTurnedOver) {
  const sim::Model m = healthy_model();
  sim::State s = sim::initial_state(m);
  for (auto& p : s.x) p.x() = -p.x();
  const sim::Status status = sim::check_sane(m, s);
  ASSERT_EQ(status.code, sim::Status::Code::Unphysical);
  EXPECT_NE(status.message.find("turned over"), std::string::npos) << status.message;
}

// The volumes shrunk about their centres (a uniform scale keeps every triangle's orientation):
// 0.75 per axis keeps 42 % of each volume, below half, and is named as a collapse; 0.9 (73 %) is sane.
TEST(Sanity, ACollapsedVolumeIsNamed) {
  const sim::Model m = healthy_model();
  auto scaled = [&](double f) {
    sim::State s = sim::initial_state(m);
    Vec3 c = Vec3::Zero();
    for (const auto& p : s.x) c += p;
    c /= double(s.x.size());
    for (auto& p : s.x) p = c + f * (p - c);
    return sim::check_sane(m, s);
  };
  EXPECT_TRUE(scaled(0.9).ok()) << scaled(0.9).message;
  const sim::Status status = scaled(0.75);
  ASSERT_EQ(status.code, sim::Status::Code::Unphysical);
  EXPECT_NE(status.message.find("collapsed"), std::string::npos) << status.message;
  EXPECT_NE(status.message.find("volume '"), std::string::npos) << status.message;
}

// A triangle in z = 0 and a blade whose lowest corner is 1 mm above it at rest; then that corner
// is pushed through. The pair crosses, but was closer at rest than its longest edge (2.04 mm):
// not apart. The same crossing from a blade 5 mm above at rest is apart.
TEST(Sanity, CrossingsCountFacesThatWereApart) {
  const std::vector<Vec3> rest = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0.2, 0.2, 3}, {0.2, 0.2, 1}, {0.3, 0.6, 1}};
  const sim::Triangles tris = {{0, 1, 2}, {3, 4, 5}};
  EXPECT_EQ(pipeline::crossings(tris, rest, rest).pairs.size(), 0u);
  std::vector<Vec3> now = rest;
  now[4] = {0.2, 0.2, -1};
  const pipeline::Crossings c = pipeline::crossings(tris, rest, now);
  ASSERT_EQ(c.pairs.size(), 1u);
  EXPECT_EQ(c.apart, 0);
  std::vector<Vec3> far = rest;
  for (int v : {3, 4, 5}) far[v].z() += 4;
  const pipeline::Crossings from_far = pipeline::crossings(tris, far, now);
  EXPECT_EQ(from_far.apart, 1);
  ASSERT_EQ(from_far.first_apart.size(), 1u);
  EXPECT_EQ(from_far.first_apart[0], (std::array<int, 2>{0, 1}));
}

// The healthy sample with ten times its muscle tension folds its diaphragm: simulate reports
// the run as not stable, says which triangles turned over, and leaves only summary.json. The
// explicit step sees the fold at a monitor row; the implicit one cannot converge through it and
// names the fold at its last iterate.
class SanityFold : public ::testing::TestWithParam<sim::IntegratorType> {};

TEST_P(SanityFold, SimulateReportsAFoldAsAFailure) {
  const std::string dir = test::make_temp_dir("sanity-fold");
  std::string yaml = test::read_file(PHRENIC_SAMPLES "/trunk-healthy.yaml");
  const std::string key = "active_tension: 0.2";
  ASSERT_NE(yaml.find(key), std::string::npos);
  yaml.replace(yaml.find(key), key.size(), "active_tension: 2");
  test::write_file(dir + "/fold.yaml", yaml);
  test::write_file(dir + "/human-trunk.pml", test::read_file(PHRENIC_SAMPLES "/human-trunk.pml"));
  auto scene = pipeline::load_scene(dir + "/fold.yaml");
  scene.spec.integrator.type = GetParam();
  const sim::Model m = sim::compile(scene.spec);
  pipeline::SimulateOptions options;
  options.out_dir = dir + "/out";
  options.frames = false;
  const pipeline::SimulateResult r = pipeline::simulate(scene, m, options);
  ASSERT_EQ(r.status.code, GetParam() == sim::IntegratorType::ImplicitEuler ? sim::Status::Code::SolverFailed
                                                                            : sim::Status::Code::Unphysical)
      << r.status.message;
  EXPECT_NE(r.status.message.find("turned over"), std::string::npos) << r.status.message;
  EXPECT_EQ(test::file_names(options.out_dir), std::vector<std::string>{"summary.json"});
  const auto j = nlohmann::json::parse(test::read_file(options.out_dir + "/summary.json"));
  EXPECT_FALSE(j["stable"].get<bool>());
  EXPECT_NE(j["error"].get<std::string>().find("turned over"), std::string::npos);
}

INSTANTIATE_TEST_SUITE_P(Integrators, SanityFold,
                         ::testing::Values(sim::IntegratorType::SemiImplicitEuler, sim::IntegratorType::ImplicitEuler));

}  // namespace
}  // namespace phrenic
