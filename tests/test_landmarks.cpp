// Landmarks (register --landmarks, registration/landmarks.hpp): the similarity they give the rigid
// stage, a slide that closest points cannot see and landmarks can, and the file's checks.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "io/errors.hpp"
#include "io/surface_io.hpp"
#include "pipeline/register.hpp"
#include "registration/landmarks.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace phrenic;
using Eigen::Vector3d;

namespace {

// A dome over an ellipse of 130 × 100 mm, 60 mm high, off centre: no symmetry, so the rim holds the pose.
double dome(double x, double y) { return 60 * std::exp(-((x - 10) * (x - 10) / 9000 + y * y / 6000)); }
io::Surface dome_mesh(int rings, double phase) { return test::ring_mesh(rings, 130, 100, phase, {0, 0}, dome); }

// A slide of the dome along itself: a turn about the vertical by 0.23 rad at the centre, fading
// to none 135 mm out (at most 12 mm, 78 mm out), each point kept on the dome; then a rigid motion.
struct Slide {
  Eigen::Matrix3d rotation = Eigen::AngleAxisd(20 * M_PI / 180, Vector3d(1, -2, 1).normalized()).toRotationMatrix();
  Vector3d translation{30, 40, -50};
  Vector3d apply(const Vector3d& p) const {
    const double r = std::hypot(p.x(), p.y()), turn = 0.23 * std::max(0.0, 1 - (r / 135) * (r / 135));
    const double x = std::cos(turn) * p.x() - std::sin(turn) * p.y(), y = std::sin(turn) * p.x() + std::cos(turn) * p.y();
    return rotation * Vector3d(x, y, dome(x, y)) + translation;
  }
};

// The mean error of the template's vertices registered onto the slid dome (a remesh of it), with
// the given landmarks; the result in `out`.
double slide_error(const std::vector<registration::Landmark>& landmarks, pipeline::RegisterResult& out) {
  const io::Surface templ = dome_mesh(13, 0);
  const Slide slide;
  io::Surface target = dome_mesh(18, 0.13);
  for (Vector3d& x : target.vertices) x = slide.apply(x);   // the same dome inside: only the rim shows the slide
  pipeline::RegisterInputs in;
  in.templ = pipeline::template_from_surface(templ, "template.vtp");
  in.target = pipeline::target_from_surface(target, "target.vtp");
  in.landmarks = landmarks;
  in.landmarks_path = "landmarks.csv";
  pipeline::RegisterOptions options;
  options.self_intersections = false;
  out = pipeline::register_template(in, options);
  double sum = 0;
  for (std::size_t i = 0; i < templ.vertices.size(); ++i) sum += (out.positions[i] - slide.apply(templ.vertices[i])).norm();
  return sum / double(templ.vertices.size());
}

}  // namespace

TEST(Landmarks, AlignmentRecoversAKnownSimilarity) {
  const Eigen::Matrix3d turn = Eigen::AngleAxisd(1.1, Vector3d(0.3, -1, 0.5).normalized()).toRotationMatrix();
  const Vector3d shift(10, -200, 35);
  std::vector<registration::Landmark> landmarks;
  for (const Vector3d& p : {Vector3d(0, 0, 0), Vector3d(100, 0, 5), Vector3d(0, 80, -10), Vector3d(40, 40, 60)})
    landmarks.push_back({p, 1.2 * (turn * p) + shift});
  const auto rigid = registration::landmark_alignment(landmarks, false), similar = registration::landmark_alignment(landmarks, true);
  ASSERT_TRUE(rigid && similar);
  EXPECT_LT((similar->rotation - turn).norm(), 1e-12);
  EXPECT_NEAR(similar->scale, 1.2, 1e-12);
  EXPECT_LT((similar->translation - shift).norm(), 1e-9);
  EXPECT_EQ(rigid->scale, 1.0);
  EXPECT_LT((rigid->rotation - turn).norm(), 1e-12);   // a rotation, whatever the scale
  // on a line, the turn about it is free: no start
  const std::vector<registration::Landmark> line = {{Vector3d(0, 0, 0), Vector3d(1, 1, 1)}, {Vector3d(1, 0, 0), Vector3d(2, 1, 1)},
                                                    {Vector3d(2, 0, 0), Vector3d(3, 1, 1)}};
  EXPECT_FALSE(registration::landmark_alignment(line, false));
  EXPECT_FALSE(registration::landmark_alignment({landmarks[0], landmarks[1]}, false));
}

// The field interpolates: each moving point goes onto its target (to the solve's rounding), and it
// fades to nothing far from the landmarks (a few noisy ones cannot tilt what lies far away).
TEST(Landmarks, TheFieldTakesEachLandmarkOntoItsTargetAndFadesAway) {
  const std::vector<registration::Landmark> landmarks = {{Vector3d(0, 0, 0), Vector3d(3, 0, 0)},
                                                         {Vector3d(40, 0, 0), Vector3d(40, 2, 1)},
                                                         {Vector3d(0, 50, 10), Vector3d(-1, 50, 14)},
                                                         {Vector3d(30, 30, -5), Vector3d(30, 30, -5)}};
  std::vector<Vector3d> at;
  for (const auto& l : landmarks) at.push_back(l.moving);
  at.push_back(Vector3d(2000, 0, 0));
  const std::vector<Vector3d> d = registration::landmark_field(landmarks, at);
  for (std::size_t k = 0; k < landmarks.size(); ++k)
    EXPECT_LT((landmarks[k].moving + d[k] - landmarks[k].target).norm(), 1e-6) << k;
  EXPECT_LT(d.back().norm(), 1e-12);
  EXPECT_TRUE(registration::landmark_field({}, at)[0].isZero());
}

// The dome slid along itself by up to 12 mm: inside, every closest point is on the target whatever
// the slide, so without landmarks the slide stays; sixteen exact landmarks on three rings, the
// last the rim, recover it to the registration's own bar (2 mm mean, RegisterStage's).
// (Measured: 10.2 mm without, 1.2 mm with.)
TEST(Landmarks, HoldASlideThatClosestPointsCannotSee) {
  pipeline::RegisterResult without, with;
  const double unseen = slide_error({}, without);
  const Slide slide;
  std::vector<registration::Landmark> landmarks;
  for (int k = 0; k < 16; ++k) {   // on three rings, the last the rim (as a crus's end or the xiphoid would be)
    const int ring = k / 8 == 0 ? 0 : k < 12 ? 1 : 2;
    const double angle = k * M_PI / (ring == 0 ? 4 : 2) + (ring == 2 ? M_PI / 4 : 0), scale = ring == 0 ? 0.3 : ring == 1 ? 0.65 : 1.0;
    const double x = scale * 130 * std::cos(angle), y = scale * 100 * std::sin(angle);
    const Vector3d p(x, y, dome(x, y));
    landmarks.push_back({p, slide.apply(p)});
  }
  const double held = slide_error(landmarks, with);
  std::cout << "[ slide of up to 12 mm ] mean vertex error without landmarks " << unseen << " mm, with sixteen " << held << " mm\n";
  EXPECT_GT(unseen, 5.0);   // the control: the slide is not seen without them
  EXPECT_LT(held, 2.0);
  EXPECT_TRUE(with.ok);
  EXPECT_EQ(with.flipped_triangles, 0);
  ASSERT_EQ(with.nonrigid.landmark_after_mm.size(), 16u);
  for (double d : with.nonrigid.landmark_after_mm) EXPECT_LT(d, 0.5);
  EXPECT_EQ(with.rigid.initialisation, "landmarks");
}

TEST(Landmarks, TheFileIsCheckedAtTheEdge) {
  const fs::path dir = test::make_temp_dir("landmarks");
  const auto error_of = [&](const std::string& text) {
    const std::string path = (dir / "l.csv").string();
    test::write_file(path, text);
    return test::input_error([&] { pipeline::read_landmarks(path); });
  };
  EXPECT_EQ(pipeline::read_landmarks([&] {
              test::write_file((dir / "ok.csv").string(), "tx,ty,tz,px,py,pz\n1,2,3,4,5,6\n# apex\n7 8 9 10 11 12\n");
              return (dir / "ok.csv").string();
            }()).size(), 2u);
  EXPECT_NE(error_of("1,2,3,4,5,6\n1,2,3,4,5\n").find("l.csv:2: expected six numbers"), std::string::npos);
  EXPECT_NE(error_of("1,2,3,4,5,nan\n").find("l.csv:1: expected finite numbers"), std::string::npos);
  EXPECT_NE(error_of("tx,ty,tz,px,py,pz\n").find("l.csv: no landmarks"), std::string::npos);
  EXPECT_NE(error_of("1,2,3,4,5,6\n1,2,3,7,8,9\n").find("landmarks 1 and 2 are at the same template point"), std::string::npos);
  // a point off its surface: the file is in another frame
  const io::Surface templ = dome_mesh(13, 0);
  pipeline::RegisterInputs in;
  in.templ = pipeline::template_from_surface(templ, "template.vtp");
  in.target = pipeline::target_from_surface(templ, "target.vtp");
  in.landmarks_path = "marks.csv";
  for (const bool template_side : {true, false}) {
    in.landmarks = {{Vector3d(10, 0, 60), Vector3d(10, 0, 60)}};
    (template_side ? in.landmarks[0].moving : in.landmarks[0].target) += Vector3d(0, 0, 25);
    const std::string e = test::input_error([&] { pipeline::register_template(in, {}); });
    EXPECT_NE(e.find(std::string("marks.csv: landmark 1: its ") + (template_side ? "template" : "target") + " point"), std::string::npos) << e;
    EXPECT_NE(e.find("lies 25 mm"), std::string::npos) << e;
  }
  fs::remove_all(dir);
}

// `phrenic register --landmarks`: registration.json gives each landmark's distance to its target,
// and a bad file exits 2 with one line naming it.
TEST(Landmarks, TheCommandTakesThemAndReportsThem) {
  const fs::path dir = test::make_temp_dir("landmarks-cli");
  const Slide slide;
  io::Surface templ = dome_mesh(13, 0), target = dome_mesh(18, 0.13);
  for (Vector3d& x : target.vertices) x = slide.apply(x);
  io::write_surface((dir / "template.vtp").string(), templ);
  io::write_surface((dir / "target.vtp").string(), target);
  std::string csv = "# template x,y,z then target x,y,z\n";
  for (const Vector3d& p : {Vector3d(0, 0, dome(0, 0)), Vector3d(60, 0, dome(60, 0)), Vector3d(0, 50, dome(0, 50)), Vector3d(-60, -30, dome(-60, -30))}) {
    const Vector3d q = slide.apply(p);
    csv += std::to_string(p.x()) + "," + std::to_string(p.y()) + "," + std::to_string(p.z()) + "," + std::to_string(q.x()) + "," +
           std::to_string(q.y()) + "," + std::to_string(q.z()) + "\n";
  }
  test::write_file((dir / "marks.csv").string(), csv);
  const std::string base = "register --template " + (dir / "template.vtp").string() + " --target " + (dir / "target.vtp").string() +
                           " --no-self-intersections --quiet --landmarks ";
  const test::CliRun ok = test::run_cli(base + (dir / "marks.csv").string() + " --out " + (dir / "out").string(), dir);
  ASSERT_EQ(ok.status, 0) << ok.err;
  const nlohmann::json j = nlohmann::json::parse(test::read_file((dir / "out" / "registration.json").string()));
  EXPECT_EQ(j["landmarks"]["count"], 4);
  EXPECT_EQ(j["rigid"]["initialisation"], "landmarks");
  ASSERT_EQ(j["landmarks"]["registered_mm"].size(), 4u);
  for (const auto& d : j["landmarks"]["registered_mm"]) EXPECT_LT(d.get<double>(), 1.0);
  // after the rigid stage the slide (up to 12 mm) is still there: a landmark lies more than 3 mm off
  double largest_after_rigid = 0;
  for (const auto& d : j["landmarks"]["after_rigid_mm"]) largest_after_rigid = std::max(largest_after_rigid, d.get<double>());
  EXPECT_GT(largest_after_rigid, 3.0);
  test::write_file((dir / "bad.csv").string(), "1,2,3,4,5\n");
  const test::CliRun bad = test::run_cli(base + (dir / "bad.csv").string() + " --out " + (dir / "out2").string(), dir);
  EXPECT_EQ(bad.status, 2);
  EXPECT_NE(bad.err.find("bad.csv:1: expected six numbers"), std::string::npos) << bad.err;
  EXPECT_FALSE(fs::exists(dir / "out2"));
  fs::remove_all(dir);
}
