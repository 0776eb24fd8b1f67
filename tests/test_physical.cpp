// The model in physical units against closed forms: plates (simply supported and clamped), a
// membrane sphere, a tensioned string of fibres, a damped oscillator; the coefficients' derivation;
// the membrane's forces and stiffness against finite differences. Each known answer is approached
// as the mesh (or the time step) is refined, at an order the test measures.
#include <gtest/gtest.h>

#include <Eigen/SparseLU>
#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <set>

#include "sim/coefficients.hpp"
#include "sim/geometry.hpp"
#include "sim/membrane.hpp"
#include "sim/model.hpp"
#include "sim/step.hpp"
#include "sim/volume.hpp"
#include "test_util.hpp"

namespace phrenic::sim {
namespace {

struct Mesh {
  std::vector<Vec3> x;
  std::vector<Tri> tris;
  std::vector<int> rim;   // boundary particles
};

std::vector<int> boundary_of(const std::vector<Tri>& tris) {
  std::set<int> rim;
  for (const auto& [e, count] : mesh::edge_counts(tris))
    if (count == 1) rim.insert({e.first, e.second});
  return {rim.begin(), rim.end()};
}

// A disc of radius r in the plane z = 0: the hexagonal patch of two rings (19 particles), midpoint
// subdivided `levels` times, stretched radially onto the disc, then every interior particle put at
// the centre of its neighbours (a Tutte embedding) so that no particle has a rest offset.
Mesh tutte_disc(int levels, double r) {
  Mesh m;
  std::map<std::pair<int, int>, int> id;
  for (int i = -2; i <= 2; ++i)
    for (int j = -2; j <= 2; ++j)
      if (std::max({std::abs(i), std::abs(j), std::abs(i + j)}) <= 2) {
        id[{i, j}] = int(m.x.size());
        m.x.push_back(Vec3(i + 0.5 * j, j * std::sqrt(3.0) / 2, 0));
      }
  for (const auto& entry : id) {
    const auto& ij = entry.first;   // (a lambda cannot use a structured binding in C++17)
    const int a = entry.second;
    auto at = [&](int di, int dj) {
      const auto it = id.find({ij.first + di, ij.second + dj});
      return it == id.end() ? -1 : it->second;
    };
    const int b = at(1, 0), c = at(0, 1), d = at(-1, 1);
    if (b >= 0 && c >= 0) m.tris.push_back({a, b, c});
    if (c >= 0 && d >= 0) m.tris.push_back({a, c, d});
  }
  for (int l = 0; l < levels; ++l) {
    std::vector<std::array<int, 2>> parents;
    subdivide(m.x, {&m.tris}, {}, parents);
  }
  m.rim = boundary_of(m.tris);
  for (auto& v : m.x) {
    if (v.norm() == 0) continue;
    const double a = std::fmod(std::atan2(v.y(), v.x()) + 2 * M_PI, M_PI / 3) - M_PI / 6;
    v *= r / (2 * std::cos(M_PI / 6) / std::cos(a));   // the hexagon's edge onto the circle
  }
  const int n = int(m.x.size());
  std::vector<std::set<int>> nb(n);
  for (const auto& t : m.tris)
    for (int k = 0; k < 3; ++k) nb[t[k]].insert({t[(k + 1) % 3], t[(k + 2) % 3]});
  const std::set<int> rim(m.rim.begin(), m.rim.end());
  std::vector<Eigen::Triplet<double>> a;
  Eigen::MatrixXd b = Eigen::MatrixXd::Zero(n, 2);
  for (int i = 0; i < n; ++i) {
    a.emplace_back(i, i, 1.0);
    if (rim.count(i)) {
      b.row(i) << m.x[i].x(), m.x[i].y();
      continue;
    }
    for (int j : nb[i]) a.emplace_back(i, j, -1.0 / double(nb[i].size()));
  }
  Eigen::SparseMatrix<double> A(n, n);
  A.setFromTriplets(a.begin(), a.end());
  const Eigen::SparseLU<Eigen::SparseMatrix<double>> lu(A);
  const Eigen::MatrixXd xy = lu.solve(b);
  for (int i = 0; i < n; ++i) m.x[i] = Vec3(xy(i, 0), xy(i, 1), 0);
  return m;
}

// The icosahedron subdivided `levels` times, on the sphere of radius r.
Mesh icosphere(int levels, double r) {
  Mesh m;
  m.x = test::icosahedron_vertices();
  m.tris = test::icosahedron_triangles();
  for (int l = 0; l < levels; ++l) {
    std::vector<std::array<int, 2>> parents;
    subdivide(m.x, {&m.tris}, {}, parents);
  }
  for (auto& v : m.x) v = r * v.normalized();
  return m;
}

// A scene of one physical surface "sheet", gradient reactions, implicit steps of dt.
SceneSpec sheet_scene(const Mesh& mesh, double rigidity, std::optional<double> membrane, double dt, double duration) {
  SceneSpec s;
  s.geometry.positions = mesh.x;
  for (size_t i = 0; i < mesh.x.size(); ++i) {
    s.geometry.ids.push_back(int(i));
    s.geometry.masses.push_back(std::nan(""));
  }
  GeometrySpec::Component c;
  c.name = "sheet";
  c.triangles = mesh.tris;
  for (size_t i = 0; i < mesh.x.size(); ++i) c.particles.push_back(int(i));
  s.geometry.components = {c};
  MaterialSpec mat;
  mat.component = "sheet";
  mat.bending_rigidity = rigidity;
  mat.surface_density = 1e-3;
  mat.membrane_modulus = membrane;
  mat.poisson_ratio = 0.3;
  s.materials = {mat};
  s.reactions = Reactions::Gradient;
  s.activation.table = Table{{{0, 1}, {1e6, 1}}};
  s.integrator.type = IntegratorType::ImplicitEuler;
  s.integrator.time_step = dt;
  s.integrator.duration = duration;
  s.integrator.damping = 30;
  return s;
}

// Steps the scene to its end (the large, damped implicit steps settle it) and returns the state.
State settle(const SceneSpec& spec) {
  const Model m = compile(spec);
  State s = initial_state(m);
  const long steps = std::lround(spec.integrator.duration / spec.integrator.time_step);
  for (long k = 0; k < steps; ++k) {
    const Status status = step(m, s);
    EXPECT_TRUE(status.ok()) << status.message;
    if (!status.ok()) break;
  }
  return s;
}

// A uniform pressure p under the disc: a plane-capped volume closed 10 mm above it (particle
// `apex`, appended to the geometry), whose gradient is the area-weighted normal.
void add_pressure_under(SceneSpec& s, double p) {
  s.geometry.positions.push_back(Vec3(0, 0, 10));
  s.geometry.ids.push_back(int(s.geometry.ids.size()));
  s.geometry.masses.push_back(std::nan(""));
  VolumeSpec v;
  v.name = "under";
  v.components = {"sheet"};
  v.cap_plane = s.geometry.ids.back();
  v.pressure = p;
  s.volumes = {v};
  s.measures.superior = Vec3::UnitZ();
}

// The sheet's boundary, held on every axis (a hinge: the held particles keep no shape memory).
BoundarySpec held_rim() {
  BoundarySpec rim;
  rim.name = "rim";
  rim.where.components = {"sheet"};
  rim.where.boundary_only = true;
  rim.value.points = {{0, 0}};
  return rim;
}

int centre_of(const Mesh& m) {
  for (size_t i = 0; i < m.x.size(); ++i)
    if (m.x[i].norm() < 1e-9) return int(i);
  return -1;
}

double observed_order(double e_coarse, double e_fine) { return std::log2(std::abs(e_coarse) / std::abs(e_fine)); }

// A disc (R = 100 mm, D = 1 N·mm) under p = 0.02 Pa, its rim held: simply supported with ν = 1
// (the model's limit), w0 = 3 p R⁴ / (64 D) = 0.09375 mm. Measured: error 1.0 % (level 2),
// −0.002 % (3), −0.12 % (4); the step from level 3 to 4 is a quarter of the step from 2 to 3.
TEST(PlateStatics, SimplySupportedDiscConvergesToTheClosedForm) {
  const double R = 100, D = 1, p = 0.02, exact = 3 * p * std::pow(R, 4) / (64 * D * kNewton);
  std::vector<double> w;
  for (int level = 2; level <= 4; ++level) {
    const Mesh disc = tutte_disc(level, R);
    SceneSpec s = sheet_scene(disc, D, std::nullopt, 0.05, 5);
    add_pressure_under(s, p);
    s.boundaries = {held_rim()};
    w.push_back(std::abs(settle(s).x[centre_of(disc)].z()));
  }
  EXPECT_NEAR(w[2] / exact, 1, 0.005) << "centre deflection " << w[2] << " mm, closed form " << exact;
  EXPECT_GE(observed_order(w[1] - w[0], w[2] - w[1]), 1.8) << w[0] << " " << w[1] << " " << w[2];
}

// Clamped: the rim and the ring inside it held, their memory kept (boundaries.clamped), so that the
// surface cannot turn at its edge: w0 = p R⁴ / (64 D). The held ring moves the clamp inward by
// about an edge, so this converges at first order: measured 0.876, 0.938, 0.970 of the closed
// form at levels 3, 4, 5 (extrapolated 1.002).
TEST(PlateStatics, ClampedDiscConvergesToTheClosedForm) {
  const double R = 100, D = 1, p = 0.02, exact = p * std::pow(R, 4) / (64 * D * kNewton);
  std::vector<double> w;
  for (int level = 3; level <= 5; ++level) {
    const Mesh disc = tutte_disc(level, R);
    SceneSpec s = sheet_scene(disc, D, std::nullopt, 0.05, 5);
    add_pressure_under(s, p);
    BoundarySpec rows;
    rows.name = "two_rows";
    std::set<int> held(disc.rim.begin(), disc.rim.end());
    for (const auto& t : disc.tris)
      if (std::any_of(t.begin(), t.end(), [&](int q) { return std::count(disc.rim.begin(), disc.rim.end(), q) > 0; }))
        held.insert(t.begin(), t.end());
    rows.where.ids.assign(held.begin(), held.end());
    rows.value.points = {{0, 0}};
    rows.clamped = true;
    s.boundaries = {rows};
    w.push_back(std::abs(settle(s).x[centre_of(disc)].z()));
  }
  const double step_before = w[1] - w[0], step_after = w[2] - w[1];
  const double extrapolated = w[2] + step_after * step_after / (step_before - step_after);   // geometric series
  EXPECT_NEAR(extrapolated / exact, 1, 0.01) << w[0] << " " << w[1] << " " << w[2] << " mm, closed form " << exact;
  EXPECT_GE(observed_order(step_before, step_after), 0.8);
  EXPECT_NEAR(w[2] / exact, 1, 0.05);
}

// A closed membrane sphere (no bending) under internal pressure stretches uniformly: Laplace's law
// gives the wall tension p R / 2, so the radius grows by w = p R² (1 − ν) / (2 E t).
TEST(MembraneStatics, PressurisedSphereFollowsLaplacesLaw) {
  const double R = 100, Y = 1, nu = 0.3, p = 10;
  const double exact = p * R * R * (1 - nu) / (2 * Y * kNewton);   // 0.035 mm
  std::vector<double> w;
  for (int level = 2; level <= 4; ++level) {
    const Mesh ball = icosphere(level, R);
    SceneSpec s = sheet_scene(ball, 0, Y, 0.01, 3);
    VolumeSpec v;
    v.name = "inside";
    v.components = {"sheet"};
    v.pressure = p;
    s.volumes = {v};
    const State st = settle(s);
    double mean = 0;
    for (const auto& q : st.x) mean += q.norm() - R;
    w.push_back(mean / double(st.x.size()));
  }
  EXPECT_NEAR(w[2] / exact, 1, 0.01) << w[0] << " " << w[1] << " " << w[2] << " mm, Laplace " << exact;
  EXPECT_LT(std::abs(w[2] - exact), std::abs(w[1] - exact));
}

// A strip of fibres along x: a square grid (edge h) cut into triangles by diagonals, so that each
// triangle has one edge along x, which is a fibre standing for the whole triangle. Each row is a
// string with tension T per unit width (k = T a / ℓ², a = h² its share of the strip), held at its
// ends and moving only across the strip, under a uniform pressure p: w0 = p L² / (8 T) at every
// resolution (the nodal loads of a uniform pressure make the discrete string exact).
TEST(FibreStatics, TensionedStripIsAStringAtEveryResolution) {
  const double L = 100, T = 0.5, p = 5;
  const double exact = p * L * L / (8 * T * kNewton);
  for (int cells : {4, 8, 16}) {
    const double h = L / cells;
    Mesh m;
    auto at = [&](int i, int j) { return j * (cells + 1) + i; };
    for (int j = 0; j <= cells / 2; ++j)
      for (int i = 0; i <= cells; ++i) m.x.push_back(Vec3(i * h, j * h, 0));
    for (int j = 0; j < cells / 2; ++j)
      for (int i = 0; i < cells; ++i) {
        m.tris.push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
        m.tris.push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
      }
    SceneSpec s = sheet_scene(m, 0, std::nullopt, 0.01, 4);
    s.materials[0].kind = Kind::Muscular;
    FibreSpec f;
    f.active_tension = T;
    FibreSpec::Generator g;
    g.component = "sheet";
    g.axis = Vec3::UnitX();
    g.max_angle_deg = 1;
    g.insertion.max = Vec3(1e-9, kInf, kInf);   // the x = 0 end
    f.generate = g;
    s.fibres = f;
    add_pressure_under(s, p);
    BoundarySpec plane;   // the rows move across the strip only
    plane.name = "plane";
    plane.where.components = {"sheet"};
    plane.imposed = {true, true, false};
    plane.value.points = {{0, 0}};
    s.boundaries = {plane, held_rim()};   // the strip's edge (its long sides too: the middle row is measured)
    const State st = settle(s);
    const int mid = at(cells / 2, cells / 4);
    EXPECT_NEAR(std::abs(st.x[mid].z()) / exact, 1, 1e-3) << cells << " cells: w0 " << st.x[mid].z() << " mm, string " << exact;
  }
}

// A particle on a fibre to a held one, damped: x'' + c x' + ω0² x = 0, ω0² = k/m. Its frequency
// ω_d = √(ω0² − c²/4) and decay c/2 against both integrators, and the order in dt measured from
// dt, dt/2, dt/4: both are first-order methods (semi-implicit Euler with implicit damping, backward
// Euler).
struct Oscillation {
  double frequency = 0, decay = 0;
};

Oscillation oscillate(IntegratorType type, double dt) {
  SceneSpec s;
  s.geometry.positions = {Vec3::Zero(), Vec3(10, 0, 0)};
  s.geometry.ids = {0, 1};
  s.geometry.masses = {1, 2};
  GeometrySpec::Component anchor, bob;
  anchor.name = "anchor";
  anchor.particles = {0};
  bob.name = "bob";
  bob.particles = {1};
  s.geometry.components = {anchor, bob};
  MaterialSpec rigid, mass;
  rigid.component = "anchor";
  rigid.kind = Kind::Rigid;
  mass.component = "bob";
  mass.kind = Kind::Muscular;
  s.materials = {rigid, mass};
  s.reactions = Reactions::Gradient;
  FibreSpec f;
  f.k_muscle = 800;   // ω0 = 20 1/s
  f.pairs = {{1, 0}};
  s.fibres = f;
  s.activation.table = Table{{{0, 1}, {100, 1}}};
  s.integrator.type = type;
  s.integrator.time_step = dt;
  s.integrator.duration = 3;
  s.integrator.damping = 4;
  const Model m = compile(s);
  State st = initial_state(m);
  // maxima of x, interpolated by the parabola through three samples
  std::vector<std::pair<double, double>> peaks;
  double a = st.x[1].x(), b = a;
  for (long k = 0; k < std::lround(3 / dt); ++k) {
    EXPECT_TRUE(step(m, st).ok());
    const double c = st.x[1].x();
    if (b > a && b >= c) {
      const double shift = 0.5 * (a - c) / (a - 2 * b + c);
      peaks.push_back({st.t - dt * (1 - shift), b - 0.25 * (a - c) * shift});
    }
    a = b;
    b = c;
  }
  Oscillation o;
  const size_t n = peaks.size() - 1;
  o.frequency = 2 * M_PI * n / (peaks.back().first - peaks.front().first);
  o.decay = std::log(peaks.front().second / peaks.back().second) / (peaks.back().first - peaks.front().first);
  return o;
}

// Measured: semi-implicit Euler's frequency error −0.073, −0.038, −0.019 1/s and decay error
// −0.016, −0.008, −0.004 1/s at dt = 4, 2, 1 ms; backward Euler's −0.20, −0.090, −0.042 and
// +0.77, +0.39, +0.195 (its numerical damping, ω0² dt / 2 to first order).
TEST(Dynamics, DampedModeFrequencyAndDecayConvergeInTheTimeStep) {
  const double omega0 = 20, c = 4;
  const double frequency = std::sqrt(omega0 * omega0 - c * c / 4), decay = c / 2;
  for (IntegratorType type : {IntegratorType::SemiImplicitEuler, IntegratorType::ImplicitEuler}) {
    const bool implicit = type == IntegratorType::ImplicitEuler;
    const char* name = implicit ? "implicit" : "semi-implicit";
    std::vector<double> ef, ed;
    for (double dt : {4e-3, 2e-3, 1e-3}) {
      const Oscillation o = oscillate(type, dt);
      ef.push_back(o.frequency - frequency);
      ed.push_back(o.decay - decay);
    }
    for (int i : {0, 1}) {
      EXPECT_NEAR(observed_order(ef[i], ef[i + 1]), 1, 0.25) << name << " frequency errors " << ef[0] << " " << ef[1] << " " << ef[2];
      EXPECT_NEAR(observed_order(ed[i], ed[i + 1]), 1, 0.25) << name << " decay errors " << ed[0] << " " << ed[1] << " " << ed[2];
    }
    EXPECT_LT(std::abs(ef[2]), 0.003 * frequency) << name << ": frequency error at 1 ms " << ef[2] << " 1/s";
    if (implicit) {
      EXPECT_NEAR(ed[2], omega0 * omega0 * 1e-3 / 2, 0.1 * omega0 * omega0 * 1e-3 / 2) << "backward Euler's numerical damping";
    } else {
      EXPECT_LT(std::abs(ed[2]), 0.003 * decay) << name << ": decay error at 1 ms " << ed[2] << " 1/s";
    }
  }
}

// k = D A / c² makes shape memory the plate energy ½ D (Δw)² A exactly where a neighbourhood is
// regular: on a lattice bent into w = ½ κ (x² + y²) (Δw = 2κ), every interior particle of the flat
// lattice stores ½ D (2κ)² A_i.
TEST(Coefficients, ShapeMemoryStoresThePlateEnergy) {
  Mesh m = tutte_disc(0, 1);
  // the unit hexagonal lattice itself (no Tutte needed: it is regular)
  m.x.clear();
  for (int i = -2; i <= 2; ++i)
    for (int j = -2; j <= 2; ++j)
      if (std::max({std::abs(i), std::abs(j), std::abs(i + j)}) <= 2) m.x.push_back(10.0 * Vec3(i + 0.5 * j, j * std::sqrt(3.0) / 2, 0));
  const double D = 3, kappa = 1e-3;
  SceneSpec s = sheet_scene(m, D, std::nullopt, 1e-3, 0);
  s.boundaries = {held_rim()};   // their memory is left out: only the 7 regular interior particles count
  const Model model = compile(s);
  std::vector<Vec3> x = model.rest;
  for (auto& q : x) q.z() = 0.5 * kappa * (q.x() * q.x() + q.y() * q.y());
  const std::vector<double> area = barycentric_areas(model.rest, m.tris);
  double expected = 0;
  for (int p : model.shape.particle) expected += 0.5 * D * kNewton * std::pow(2 * kappa, 2) * area[p];
  ASSERT_EQ(model.shape.size(), 7u);
  EXPECT_NEAR(internal_energy(model, x, 0), expected, 1e-6 * expected);
}

// Masses are surface density × barycentric area; fibres stand for all the muscle's area.
TEST(Coefficients, MassesAndFibreAreasAddUpToTheSurface) {
  const Mesh disc = tutte_disc(2, 50);
  double area = 0;
  for (double a : barycentric_areas(disc.x, disc.tris)) area += a;
  const std::vector<std::array<int, 2>> all_edges = [&] {
    std::vector<std::array<int, 2>> e;
    for (const auto& [edge, count] : mesh::edge_counts(disc.tris)) e.push_back({edge.first, edge.second});
    return e;
  }();
  double fibre = 0;
  for (double a : fibre_areas(disc.x, disc.tris, all_edges)) fibre += a;
  EXPECT_NEAR(fibre, area, 1e-9 * area);
  SceneSpec s = sheet_scene(disc, 1, std::nullopt, 1e-3, 0);
  const Model m = compile(s);
  double mass = 0;
  for (double q : m.mass) mass += q;
  EXPECT_NEAR(mass, 1e-3 * area, 1e-12 * area);
}

// The membrane's forces are minus its energy's gradient, its rest stiffness the forces' derivative,
// and a rigid motion costs nothing.
TEST(Membrane, ForcesAndStiffnessMatchFiniteDifferences) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  const std::vector<Vec3> rest = {{0, 0, 0}, {10, 1, 2}, {3, 9, -1}};
  const MembraneTriangle t = membrane_triangle(rest, {0, 1, 2}, 0.3, 0.45);
  std::vector<Vec3> x = rest;
  for (auto& v : x) v += Vec3(u(rng), u(rng), u(rng));
  std::vector<Vec3> f(3, Vec3::Zero());
  add_membrane_forces(t, x, f);
  const auto fd = test::central_differences([&](const std::vector<Vec3>& y) { return membrane_energy(t, y); }, x, 1e-5);
  double worst = 0, largest = 0;
  for (int p = 0; p < 3; ++p) {
    worst = std::max(worst, (f[p] + fd[p]).norm());
    largest = std::max(largest, f[p].norm());
  }
  EXPECT_LT(worst, 1e-7 * largest);
  const Eigen::Matrix<double, 9, 9> k = membrane_rest_stiffness(t, rest);
  double kworst = 0;
  for (int c = 0; c < 9; ++c) {
    std::vector<Vec3> a = rest, b = rest, fa(3, Vec3::Zero()), fb(3, Vec3::Zero());
    a[c / 3][c % 3] += 1e-6;
    b[c / 3][c % 3] -= 1e-6;
    add_membrane_forces(t, a, fa);
    add_membrane_forces(t, b, fb);
    for (int r = 0; r < 9; ++r) kworst = std::max(kworst, std::abs(-(fa[r / 3][r % 3] - fb[r / 3][r % 3]) / 2e-6 - k(r, c)));
  }
  EXPECT_LT(kworst, 1e-6 * k.cwiseAbs().maxCoeff());
  const Eigen::Matrix3d rot = Eigen::AngleAxisd(0.7, Vec3(1, 2, 3).normalized()).toRotationMatrix();
  std::vector<Vec3> moved;
  for (const auto& v : rest) moved.push_back(rot * v + Vec3(5, 6, 7));
  EXPECT_LT(membrane_energy(t, moved), 1e-20 * membrane_energy(t, x));
}

// A physical scene states every material one way, and says what is missing.
TEST(Coefficients, ParametrizationErrorsNameTheKey) {
  const Mesh disc = tutte_disc(1, 50);
  auto error = [](SceneSpec s) {
    try {
      compile(s);
    } catch (const CompileError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  SceneSpec s = sheet_scene(disc, 1, std::nullopt, 1e-3, 0);
  s.materials[0].surface_density.reset();
  EXPECT_NE(error(s).find("materials.sheet.surface_density"), std::string::npos) << error(s);
  // zero and negative masses are refused, naming the key and the value
  for (const auto& [density, text] : {std::pair{0.0, "0"}, std::pair{-1e-3, "-0.001"}}) {
    s = sheet_scene(disc, 1, std::nullopt, 1e-3, 0);
    s.materials[0].surface_density = density;
    EXPECT_NE(error(s).find(std::string("materials.sheet.surface_density: ") + text + " is not > 0"), std::string::npos)
        << error(s);
  }
  s = sheet_scene(disc, 1, std::nullopt, 1e-3, 0);
  s.materials[0].k_elasticity = 5;
  EXPECT_NE(error(s).find("not both"), std::string::npos) << error(s);
  s = sheet_scene(disc, 1, std::nullopt, 1e-3, 0);
  s.fibres = FibreSpec{};
  s.fibres->k_muscle = 10;
  s.fibres->pairs = {{0, 1}};
  EXPECT_NE(error(s).find("fibres.k_muscle"), std::string::npos) << error(s);
  s.fibres->k_muscle = 0;
  EXPECT_NE(error(s).find("fibres.active_tension"), std::string::npos) << error(s);
  s = sheet_scene(disc, 1, std::nullopt, 1e-3, 0);
  s.materials[0].poisson_ratio = 0.7;
  EXPECT_NE(error(s).find("poisson_ratio"), std::string::npos) << error(s);
}

}  // namespace
}  // namespace phrenic::sim
