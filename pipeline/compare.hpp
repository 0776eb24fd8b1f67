// The compare stage: how far one surface lies from another (phrenic compare, phrenic distance),
// as numbers users can quote. Definitions in docs/compare.md.
//
// Both directed distances are measured over area-weighted samples of the surface they start from
// (the headline: a fixed, reported seed makes them reproducible) and over its vertices
// (unweighted; vertex statistics alone mislead, since a surface whose vertices all lie on the
// other can still leave millimetres of it uncovered). Open surfaces are normal input: a point
// farther than a cut-off from the other surface, or beyond its rim (the closest point on the rim
// and the point off to the side of it), has no counterpart; the area it stands for is reported as
// unmatched, and the statistics over the matched area are given beside those over all of it.
//
// compare_surfaces() reads and writes no files (the registration stage uses it for residuals);
// compare_json() is the JSON of `phrenic compare`.
#pragma once
#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "io/surface.hpp"
#include "pipeline/labels.hpp"
#include "registration/distance.hpp"
#include "registration/sampling.hpp"

namespace phrenic::pipeline {

// ---- statistics --------------------------------------------------------------------------------

// Summary of distances (mm), each with a weight: the area a sample stands for, or 1 for a vertex.
struct Stats {
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  std::size_t count = 0;   // values
  double weight = 0;       // their total weight (mm² for samples, the count for vertices)
  // Weighted mean, root mean square, median and 95th percentile (weighted_quantile), largest
  // value; NaN when count is 0.
  double mean = kNaN, rms = kNaN, median = kNaN, p95 = kNaN, max = kNaN;
};

// The smallest value v such that the values ≤ v weigh at least q × (their total weight), q in
// [0, 1]: with unit weights the order statistic of rank ⌈q·n⌉ (the lower median for even n).
// NaN when there are no values. `weights` empty means every weight is 1.
double weighted_quantile(const std::vector<double>& values, const std::vector<double>& weights, double q);

// The statistics of `values` with `weights` (empty: every weight 1). Sums are compensated
// (Neumaier), so n equal values give that value back to within a few ulps.
Stats summarize(const std::vector<double>& values, const std::vector<double>& weights = {});

// {"count", "mean", "rms", "median", "p95", "max"} (null where NaN), plus "area_mm2" when
// `area` (the weights are areas).
nlohmann::json stats_json(const Stats& s, bool area);

// ---- comparing two surfaces ------------------------------------------------------------------

struct CompareOptions {
  double density_per_mm2 = 2.0;        // samples per mm² (> 0): ~1e5 on a 5e4 mm² diaphragm
  // At most about this many samples per surface: a larger surface is sampled at the density that
  // gives this many (reported as capped). Every triangle of positive area still gets one.
  std::size_t max_samples_per_surface = 1'000'000;
  std::uint64_t seed = 1;              // both surfaces are sampled with it
  double cutoff_mm = 10.0;             // farther than this (≥ 0): no counterpart
  // A point whose closest point lies on the other surface's rim is beyond it when its offset has a
  // component in the plane of the closest triangle larger than this: a point on the rim, or
  // straight over it, has a counterpart.
  double rim_tolerance_mm = 1e-6;
  std::vector<double> tolerances_mm = {1, 2, 3};   // for within_mm and surface Dice
  int threads = 0;                     // 0: every core; results do not depend on it
};

// Distances from one surface (`from`) to another (`to`).
struct DirectedStats {
  Stats area_weighted;     // over the area-weighted samples of `from`: the headline
  Stats vertices;          // over the vertices of `from` that a triangle uses, unweighted
  Stats matched;           // area-weighted, over the samples that have a counterpart on `to`
  double max = 0;          // over samples and vertices: the directed Hausdorff distance
  double area_mm2 = 0;     // of `from` (the sum of the sample weights)
  std::vector<double> within_mm2;     // per tolerance: the area of `from` within it of `to`
  // Share of the area (samples) and of the vertices with no counterpart on `to`: farther than the
  // cut-off, or beyond `to`'s rim (Closest::on_boundary, and off to the side of the closest point
  // by more than the rim tolerance in the plane of the closest triangle).
  double unmatched_area_share = 0, unmatched_vertex_share = 0;
  double beyond_cutoff_area_share = 0;   // the part of the unmatched area farther than the cut-off
  double beyond_rim_area_share = 0;      // the rest: within the cut-off, beyond `to`'s rim
  bool signed_available = false;         // `to` is oriented: vertex_signed is filled
  std::vector<double> vertex_distance;   // per vertex of `from` (all of them), unsigned
  std::vector<double> vertex_signed;     // per vertex, > 0 on the side `to`'s normals point to
};

// The distances from `from` (its `samples` and its vertices) to the surface `to`, whose query
// object is `to_distance` (built from `to`; `to` gives the triangles' planes for the rim test).
DirectedStats directed(const io::Surface& to, const registration::SurfaceDistance& to_distance,
                       const io::Surface& from, const registration::SurfaceSamples& samples,
                       const CompareOptions& options);

struct SurfaceInfo {
  std::size_t vertices = 0, triangles = 0, samples = 0;
  double area_mm2 = 0;
  double density_per_mm2 = 0;   // the density sampled at: the requested one, or lower when capped
  bool capped = false;
  bool signed_available = false;   // distances *to* this surface are signed (it is oriented)
};

struct CompareTimings {
  double build_s = 0, sampling_s = 0, queries_s = 0, total_s = 0;
};

struct CompareResult {
  DirectedStats predicted_to_reference, reference_to_predicted;
  double hausdorff = 0;               // the larger directed maximum
  std::vector<double> surface_dice;   // per tolerance (Nikolov et al. 2018)
  SurfaceInfo predicted, reference;
  CompareTimings timings;
};

// Samples both surfaces and measures both directions. std::invalid_argument for options out of
// range, a surface without triangles of positive area, or non-finite vertices.
CompareResult compare_surfaces(const io::Surface& predicted, const io::Surface& reference,
                               const CompareOptions& options = {});
// The same with the reference's distance query already built (registration builds it once).
CompareResult compare_surfaces(const io::Surface& predicted, const io::Surface& reference,
                               const registration::SurfaceDistance& to_reference, const CompareOptions& options);

// The JSON of `phrenic compare` (keys in docs/compare.md); stable key order.
nlohmann::json compare_json(const CompareResult& result, const CompareOptions& options);

// The surface with its distances to the other one as per-vertex arrays Distance and Signed
// (replacing any of those names): what `phrenic compare --out` writes.
io::Surface with_distances(io::Surface surface, const DirectedStats& distances);

// A surface file (io::read_surface), or a label image's surface as `labels` says, with at least
// one triangle of positive area: the input of compare and of a fit's reference; io::InputError
// naming the file otherwise.
io::Surface read_measurable_surface(const std::string& path, const LabelInput& labels = {});

// ---- points: phrenic distance -----------------------------------------------------------------

// The points of a file: a text file of points (.csv, .xyz, .txt, .pts: three numbers x, y, z a
// line, separated by commas or by blanks, an optional header as the first line, blank lines and
// '#' comments skipped) or the vertices of any surface file io::read_surface reads. io::InputError
// ("FILE:LINE: what was expected") for a line that is not three finite numbers, or no points.
std::vector<Eigen::Vector3d> read_points(const std::string& path);

// The rows of a text file of `columns` numbers a line (separated by commas or blanks, an optional
// header as the first line, blank lines and '#' comments skipped), each finite. In messages, `row`
// says what a line holds ("x, y, z"), `things` what the rows are ("points") and `format` what the
// file is ("point"). io::InputError ("FILE:LINE: what was expected") otherwise, or for no row.
std::vector<std::vector<double>> read_number_rows(const std::string& path, std::size_t columns, const std::string& row,
                                                  const std::string& things, const char* format);

// The CSV of `phrenic distance`: header index,x,y,z,distance,signed_distance,closest_x,closest_y,
// closest_z, a row per point, every number exact (shortest round-trip form); signed_distance is
// empty where it is not defined.
std::string distance_csv(const std::vector<Eigen::Vector3d>& points,
                         const std::vector<registration::Closest>& closest);

}  // namespace phrenic::pipeline
