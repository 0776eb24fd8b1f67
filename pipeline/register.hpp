// The registration stage (phrenic register): a template model — a scene, a PML model or a plain
// surface — aligned to one patient's diaphragm surface and elastically matched to it, with the
// displacement carried smoothly from the diaphragm to every other particle of the template.
//
//   extract the template's diaphragm → align_rigid (rigid or similarity ICP) → match_nonrigid
//   (optimal-step non-rigid ICP) → carry_displacement (thin-plate spline) → quality checks
//   (flipped triangles, self-intersections, volumes, triangle quality; a scene is compiled)
//
// register_template() reads no files and writes none; load_template()/load_target() read the
// inputs, write_registration() writes the outputs. Definitions, decisions and measured results
// are in docs/registration.md.
#pragma once
#include <Eigen/Core>
#include <array>
#include <nlohmann/json.hpp>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "io/pml.hpp"
#include "io/surface.hpp"
#include "io/validate.hpp"
#include "pipeline/compare.hpp"
#include "pipeline/labels.hpp"
#include "pipeline/scene.hpp"
#include "registration/carry.hpp"
#include "registration/nonrigid.hpp"
#include "registration/rigid.hpp"
#include "registration/slices.hpp"
#include "registration/transform.hpp"

namespace phrenic::pipeline {

enum class TemplateForm { Scene, Pml, Surface };

// A template: every particle (or vertex) in the template's own order, its triangles and
// segments, which of them are the diaphragm, and what is needed to write it back in its form.
struct RegisterTemplate {
  TemplateForm form = TemplateForm::Surface;
  std::string path;
  // Every particle of the template (a PML's atoms in file order; a surface's vertices) with all
  // of its triangles (repeats dropped) and segments. For a scene, the PML before `refine`.
  io::Surface surface;
  std::vector<int> ids;                        // per vertex: the PML atom index, or the vertex index
  std::string diaphragm_name;                  // the component ("" for a whole surface)
  std::vector<int> diaphragm;                  // its vertices (indices into surface.vertices), increasing
  std::vector<std::array<int, 3>> diaphragm_triangles;   // indices into surface.vertices
  std::optional<registration::AnatomicalAxes> axes;
  std::string axes_source;                     // where the axes came from ("" when unknown)
  // Components whose triangles close (every edge used twice): their volumes are checked.
  struct Part {
    std::string name;
    std::vector<std::array<int, 3>> triangles;
  };
  std::vector<Part> closed_parts;
  std::vector<std::string> triangle_component;   // per triangle of surface: the component it belongs to
  std::optional<io::PmlModel> pml;             // Scene and Pml forms
  std::optional<LoadedScene> scene;            // Scene form (geometry refined as the scene says)
  std::string lml_path;                        // the loads to rewrite: the scene's, or the .lml beside a PML
  std::string extension;                       // Surface form: the file's extension (".obj", ...)
  std::vector<std::string> notes;
};

struct RegisterTarget {
  std::string path;
  io::Surface surface;
  std::optional<registration::AnatomicalAxes> axes;
  std::string axes_code;
  std::vector<std::string> notes;              // what reading and the repairs did
  // A label image's contours, for the part `surface` holds: matched instead of a detected stack.
  std::optional<registration::SliceStack> contours;
};

struct RegisterInputs {
  RegisterTemplate templ;
  RegisterTarget target;
  // Landmarks (--landmarks): points of the template's diaphragm (its frame) and where they lie on
  // the target (its frame). Three or more not on a line give the rigid stage its start.
  std::vector<registration::Landmark> landmarks;
  std::string landmarks_path;
};

// A landmark file: six numbers a line, the template's point x, y, z then the target's (a header
// line, blank lines and '#' comments allowed). io::InputError naming the file and the line for a
// line that is not six finite numbers, no landmark, or two landmarks at one template point.
std::vector<registration::Landmark> read_landmarks(const std::string& path);

// Reads a template: a scene (.yaml/.yml: its PML; the diaphragm is measures.diaphragm and the
// axes measures.superior/left), a PML model (the diaphragm is the component whose name contains
// "diaphragm", any case) or any surface io::read_surface reads (all of it is the diaphragm, or the
// region named `diaphragm`). `diaphragm` and `axes_code` ("" = as above) override. A component
// without triangles of its own (CamiTK's node lists) takes the triangles among its particles.
// io::InputError for a template without a diaphragm, an ambiguous one, or an unknown axes code.
// `extra_refine`: a scene refined that many times more than it says (the registered model then
// holds the particles at that resolution).
RegisterTemplate load_template(const std::string& path, const std::string& axes_code = "",
                               const std::string& diaphragm = "", int extra_refine = 0);
// A plain surface as a template: all of it the diaphragm, or the triangles of `region` (one of
// its region_names). `name` stands for the file (its extension is the form written back).
RegisterTemplate template_from_surface(const io::Surface& surface, const std::string& name,
                                       const std::string& axes_code = "", const std::string& region = "");

// Reads a target surface (any format, PML too), welds bit-identical vertices, drops degenerate
// and repeated faces (repeats would hide the target's boundary), then applies `repairs` (the
// `phrenic convert --repair` list; thoracic-face uses the target's superior axis).
// io::InputError for an unusable file, no triangle of positive area, or all points on a line.
// A label image (NIfTI, or a slice stack's .json) is taken as `labels` says: its surface (or face)
// is the target, its contours the stack it is matched through; its frame is RAS, so axes_code
// must be RAS or empty, and repairs empty.
RegisterTarget load_target(const std::string& path, const std::string& axes_code = "",
                           const std::vector<std::string>& repairs = {}, const LabelInput& labels = {});
RegisterTarget target_from_surface(const io::Surface& surface, const std::string& name,
                                   const std::string& axes_code = "");

struct RegisterOptions {
  bool similarity = false;                     // estimate a uniform scale too
  registration::RigidOptions rigid;            // axes and similarity are filled in from the inputs
  registration::NonrigidOptions nonrigid;
  // A target rebuilt from thick slices is matched through its contours (registration/slices.hpp).
  bool detect_slices = true;
  registration::SliceOptions slices;
  registration::CarryOptions carry;
  // A diaphragm with fewer vertices is matched refined by midpoint subdivision (the same surface,
  // more samples for the ICPs; at most 4 levels). Its own vertices take their refined match.
  int match_vertices = 500;
  // Statistics of the residual distances; 0.25 samples per mm² (25 000 on a diaphragm) is plenty
  // for the statistics and keeps them from dominating the run time.
  CompareOptions residuals;
  bool self_intersections = true;              // count them before and after (the costliest check)
  // The registered model is rejected when the target lies farther than this from it on average
  // (area-weighted, target → registered): a sanity bound on a match that missed, not an accuracy
  // target (the authors' MRI diaphragm lies 4.2 mm from the 252-particle trunk's, 1.7 mm from the
  // 643-particle one's; the BodyParts3D thoracic face 12.2 mm, a lung base 10.2 mm).
  double max_target_mean_mm = 8;
  // ... or when its 95th percentile lies farther than this (the MRI diaphragm: 6.2 / 12.5 mm from
  // the 643- / 252-particle trunk; a lung base, once its contours' normals were right: 21.1 mm,
  // with a mean of 7.2 mm under the bound above).
  double max_target_p95_mm = 15;
  int threads = 0;                             // 0: every core

  RegisterOptions() {
    residuals.density_per_mm2 = 0.25;
    // ICP onto a deformed diaphragm: trimming the worst 30 % (not 10 %) keeps the pose from
    // sliding toward the deformation (docs/registration.md: vertex error 9.6 → 3.7 mm at 20 mm).
    rigid.trim_fraction = 0.3;
    // Rim pairs and the affine stage recover the stretch and shear of a smooth deformation that
    // closest points cannot see; a stiffness schedule starting at 2 (not 5) slides less
    // (docs/registration.md: vertex error 3.8 → 1.5 mm at 20 mm on the ground truth).
    nonrigid.rim_distance_mm = 20;
    nonrigid.global_steps = 20;
    nonrigid.stiffness = {2, 1, 0.5, 0.2, 0.1};
  }
};

// What the quality checks measure on one configuration of the template.
struct MeshQuality {
  int self_intersections = -1;                 // intersecting pairs of triangles; -1: not checked
  // of those, the pairs whose triangles are apart in the template: farther from each other than
  // their longest edge (closer than that, the mesh cannot tell touching surfaces from separate)
  int intersections_apart = -1;
  std::map<std::string, int> intersections_between;   // per pair of components, "a|b" (sorted names)
  double min_triangle_quality = 0;             // 4√3·area / Σ edge² (1: equilateral), over triangles of positive area
  int poor_triangles = 0;                      // quality below 0.1
  std::vector<std::pair<std::string, double>> volumes_mm3;   // per closed part
};

struct RegisterTimings {
  double read_s = 0;                           // loading the inputs (set by the caller)
  double target_query_s = 0;                   // building the target's distance query (once)
  double rigid_s = 0, nonrigid_s = 0, carry_s = 0, residuals_s = 0, quality_s = 0;
  double total_s = 0;                          // register_template() as a whole
};

struct RegisterResult {
  bool ok = false;                             // every quality check passed
  std::vector<std::string> failures;           // why not ok, one line each
  std::vector<std::string> warnings;
  registration::RigidResult rigid;
  registration::SliceStack slices;             // the target's, when detected (else found = false)
  registration::NonrigidResult nonrigid;
  std::vector<Eigen::Vector3d> rigid_positions;   // the template moved by the similarity, T's order
  std::vector<double> landmarks_after_rigid_mm;   // per landmark: its template point, moved by the similarity, to its target
  std::vector<Eigen::Vector3d> positions;         // registered, T's order
  std::vector<double> residual;                // per vertex: distance to the target (mm), −1 off the diaphragm
  int match_levels = 0;                        // subdivisions of the diaphragm for matching
  int match_vertices = 0;                      // its vertices as matched
  int carry_centres = 0;
  CompareResult residuals;                     // registered diaphragm → target, both ways
  DirectedStats residuals_rigid;               // registered → target after the similarity alone
  MeshQuality before, after;                   // the template (rigidly moved) and the registered model
  int flipped_triangles = 0;                   // normal reversed against the rigidly moved template
  RegisterTimings timings;
};

// The quality checks on one configuration x of the template (its vertex order): triangle quality
// over the template's triangles of positive area, volumes of its closed parts, and (when asked)
// the pairs of intersecting triangles (io::validate).
MeshQuality measure_quality(const RegisterTemplate& t, const std::vector<Eigen::Vector3d>& x, bool self_intersections);

// How many of the template's triangles turned over (normal reversed, or collapsed) from `before`
// to `after`; `first` (when given) receives up to ten of their indices.
int flipped_triangles(const RegisterTemplate& t, const std::vector<Eigen::Vector3d>& before,
                      const std::vector<Eigen::Vector3d>& after, std::vector<int>* first = nullptr);

// Runs the stage. io::InputError when the target does not overlap the template's diaphragm (the
// rigid alignment finds no correspondences); std::runtime_error when matching fails. A result
// with ok == false (a quality check failed) is returned, not thrown: write_registration() then
// writes only registration.json.
RegisterResult register_template(const RegisterInputs& inputs, const RegisterOptions& options = {});

// registration.json: inputs, rigid transform, iterations, rms histories, residuals, quality
// before and after, timings (keys in docs/registration.md).
nlohmann::json registration_json(const RegisterInputs& inputs, const RegisterOptions& options,
                                 const RegisterResult& result);

// The registered model in the template's form, as files in `folder` (which must exist):
// registered.vtp always; registered.pml (+ registered.yaml for a scene, registered.lml when the
// template has loads); registered.<ext> for a surface. Returns the names written.
// io::InputError when the scene cannot be carried over (a boundary held on some axes only, under
// a rotation that does not map coordinate axes onto coordinate axes).
std::vector<std::string> write_registered_model(const std::string& folder, const RegisterInputs& inputs,
                                                const RegisterResult& result);

// The registered scene in memory: the template's spec transformed for the registered geometry,
// what `folder`/registered.yaml and registered.pml state (its paths name them; the two compile to
// the same model, RegisterScene.InMemoryIsTheFilesScene). std::invalid_argument unless the
// template is a scene; io::InputError as write_registered_model.
LoadedScene registered_scene(const RegisterInputs& inputs, const RegisterResult& result, const std::string& folder);

// The whole output: the files written to a hidden folder in out_dir (a temporary folder when
// out_dir is empty: the scene is still written and compiled, then removed), a scene template's
// registered.yaml loaded and compiled (the result goes into the JSON, a failure makes the result
// not ok), and everything moved into out_dir only when the result is ok; otherwise only
// registration.json is written there. Returns registration.json's content; result.ok may turn false.
nlohmann::json write_registration(const std::string& out_dir, const RegisterInputs& inputs,
                                  const RegisterOptions& options, RegisterResult& result);

}  // namespace phrenic::pipeline
