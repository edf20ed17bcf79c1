#pragma once
// Stage 1 of the job: a GPIS fitted to one object, a bundled one (an occluded TSDF view, as
// `gpis demo` renders it) or a training CSV, with the workspace and the default grasp.
#include <cstdint>
#include <memory>
#include <functional>
#include <string>

#include "gpis/gp/gaussian_process.h"
#include "gpis/grasp/grasp_file.h"

namespace gpis::pipeline {

// Exactly one of the two is set.
struct ObjectSource {
  std::string bundled;  // a name from `gpis objects`
  std::string csv;      // a training CSV (workspace: the observations' bounding box + kDataMargin)
  const std::string& label() const { return csv.empty() ? bundled : csv; }
};

// Value observations the bin rule fits at most (FitSettings::row_budget). Measured
// (docs/benchmarks.md, issue 16 session 17), the mug and the dumbbell seen by 4 cameras at 230 rays
// (~1e5 rows, no interior band): unbinned 76 and 61 s end to end, |c̄ - c| up to 15 and 48 mm (the
// support cap shrinks with n); budget 5e4: 25 and 24 s, up to 7 and 33 mm; 3e4: 12 and 11 s, up to
// 3.3 and 22 mm. The one-view benchmark sets (2.0-2.6e4 rows) are within it.
inline constexpr long kRowBudget = 30000;

// FitSettings::views unless given: default_views(dim, resolution).
inline constexpr int kDefaultViews = -1;
// 4 depth cameras for a 3-D object, unless a TSDF resolution is given (then the grid, 0); 0 in 2-D.
// Measured (docs/benchmarks.md, issue 16 session 17): the 12-node grid misses the mug on both jaw
// lines (P(miss) = 1) and puts c̄ 7-14 mm off on the sphere and the dumbbell; 4 views find all five
// objects' contacts within 1.4 mm, in 6-8 s end to end.
inline constexpr int kDefaultViews3d = 4;
int default_views(int dim, int resolution);

struct FitSettings {
  std::uint64_t seed = 1;  // the rendering and the optimiser's random starts
  int restarts = 1;        // random starts besides the initial guess
  int threads = 0;         // optimiser threads (0: all cores); results do not depend on it
  solvers::SolverOptions solver = auto_solver();  // the training back end; type "auto": choose_fit()
  std::string kernel = "auto";  // a Kernel::Names() entry, or auto (se on dense; on sparse wendland2 in 2-D, wendland4 in 3-D)
  int resolution = 0;  // TSDF nodes per axis of a bundled object (0: 25 in 2-D, 12 in 3-D)
  // A bundled object seen by this many simulated depth cameras around it (inputs::fused_depth_views:
  // the default camera turned about the vertical, an interior band behind every hit) instead of the
  // occluded TSDF grid; 0: the grid; kDefaultViews: default_views(). The grid spacing of
  // `resolution` stays the length-scale unit.
  int views = kDefaultViews;
  // The GP's prior mean: "auto" (choose_prior_mean), "max" (the largest observed value, a TSDF's
  // truncation: unobserved space is outside), "ellipsoid" (gp::PriorMean::FitEllipsoid of the surface
  // points, y = 0: a closed shape where nothing was seen), "zero" or a number.
  std::string prior_mean = "auto";
  // Above kDenseMaxObservations: LML evaluations of the local refinement on all observations after
  // the subsample's multi-start (0: none, the subsample's hyperparameters are used). Each costs a
  // sparse factorisation and a selected inverse: ~25 s at n = 2e4 in 3-D (a mug depth view: 291 s
  // for the unbounded refinement, 199 s for 8 evaluations, 7.5 s with none; docs/benchmarks.md).
  int refine_evaluations = 0;
  // Observation bins (gp/observation_bins.h) after the hyperparameters are fitted, the model kept:
  // < 0 the rule (kBinNeighbours), 0 none, > 0 cells of this side.
  double bin = -1.0;
  // The rule's row budget (bin < 0; 0: none): more value observations than this are merged
  // before the fit (binning_to_budget), so the support cap and the factor see at most this many.
  long row_budget = kRowBudget;
  // "auto", "off" or a cell side > 0 as `bin`; Usage error "<who>: '<text>' is not ..." otherwise.
  static double parse_bin(const std::string& text, const std::string& who);
  // `prior_mean` is auto, max, ellipsoid, zero or a finite number; Usage error "<who>: expected ..."
  // otherwise.
  static void check_prior_mean(const std::string& text, const std::string& who);
  // The hyperparameters to start from, as the kernel's log parameters (Kernel::log_params; the
  // size is checked); empty: the defaults (see fit_object). With optimize = false they are the
  // model's, unfitted (`gpis contact`'s default, the setting of the paper's Table I).
  Eigen::VectorXd initial_log_params{};
  bool optimize = true;
  // Polled by the hyperparameter optimiser before every LML evaluation: when it returns true,
  // fit_object throws gpis::Cancelled (gpis/cancelled.h). Empty: never cancelled.
  std::function<bool()> cancelled{};
  // type "auto" (choose_fit) and ordering "" (fit_object's rule, choose_ordering).
  static solvers::SolverOptions auto_solver() {
    solvers::SolverOptions o;
    o.type = "auto";
    o.ordering.clear();
    return o;
  }
};

// The back end and kernel a fit of n observations in `dim` dimensions uses, and why.
struct FitChoice {
  std::string solver, kernel, reason;
};
// A CSV's workspace: the observations' bounding box widened on every side by this fraction of
// its largest side, so that no default line starts on the surface.
inline constexpr double kDataMargin = 0.1;
// Observations up to which auto picks dense (see object_fit.cpp for the measurement).
inline constexpr long kDenseMaxObservations = 2000;
// The rule for solver/kernel "auto"; an explicit name is kept. Throws gpis::Error (Usage) naming both
// for a kernel the solver cannot use (sparse needs a compact kernel), or an unknown name.
FitChoice choose_fit(long n, int dim, const std::string& solver, const std::string& kernel);
// The sparse back end's fill-reducing ordering when FitSettings::solver.ordering is empty, and
// why: METIS when the kernel's support holds at least kMetisNeighbours observations per row on
// average (counted on an evenly spaced sample of at most 256 of them), AMD below. Measured
// (docs/benchmarks.md, session 12): the box seen by 4 cameras, ~2000 per row: METIS's factor has
// 3.5e7 nonzeros against AMD's 5.7e7, end to end 11.6 s against 16 s; one mug depth view, ~760 per
// row: METIS 4.1e7 against 3.7e7 and its analysis 2 s longer, 10.8 s against 9.5 s; 2-D at 1e6
// observations, ~40 per row: METIS 53 s against AMD's 31 s. A kernel without compact support: amd.
inline constexpr double kMetisNeighbours = 1000.0;
std::string choose_ordering(const gp::TrainingData& data, const gp::Kernel& kernel, std::string& reason);
// On an evenly spaced sample of at most 256 value observations: the mean number of observations
// within `radius` of one (choose_ordering's and the bin rule's count), and the median distance to
// its nearest observation elsewhere (coincident ones left out; 0 when there is none).
struct Neighbourhoods {
  double per_row = 0.0, spacing = 0.0;
};
Neighbourhoods sample_neighbourhoods(const gp::TrainingData& data, double radius);
// The radius within which the same sampled observations hold `per_row` observations on average
// (the inverse of sample_neighbourhoods' count; itself included). 0 for no data.
double radius_holding(const gp::TrainingData& data, double per_row);
// A compact kernel's support is capped (fit_object) so the factor stays sparse: uncapped, the LML
// of a smooth signed distance grows the support past the workspace and the sparse fit is dense.
// 3-D: the radius that holds min(kSupportPairs / n, kSupportMaxNeighbours) of the observations as
// given per row, measured (radius_holding), so about kSupportPairs pairs lie within the support
// whatever the workspace box is. Measured (docs/benchmarks.md, session 18): the same 4 depth views
// of the dumbbell gave c̄ 10.6 / 11.4 mm off through --data (the earlier rule, 100 observations at
// the mean density of the workspace box: a CSV's box is smaller than a bundled object's unit cube,
// support 0.068) and 0.6 mm through --object (0.127); with this rule both are within 1.4 mm on
// every 4-view set, and one depth view keeps its time (analytic <= 1.8 s). 2-D keeps the mean
// density in the workspace (kCompactNeighbours observations), not measured against this rule.
inline constexpr double kSupportPairs = 2e7;
inline constexpr double kSupportMaxNeighbours = 2000.0;
inline constexpr double kCompactNeighbours = 100.0;
struct SupportCap {
  double radius = 0.0;
  std::string reason;
};
SupportCap support_cap(const gp::TrainingData& data, const grasp::Workspace& workspace);
// The bin rule (FitSettings::bin < 0): with a compact kernel whose support holds at least
// kBinNeighbours observations per row, the observations are merged after the hyperparameters are
// fitted, in cells of side min(support / kBinCellsPerSupport, kBinSpacings x the median
// nearest-neighbour spacing); below, none. Cells of up to 1.5 spacings merge overlapping views,
// near-duplicates and neighbours along a ray, not the two sides of a thin part. The support (and
// its cap) is that of the observations as given, so the bins change the data, not the model.
// Measured (docs/benchmarks.md, sessions 13 and 15): cells of 1.5 spacings (8 mm seen by 4
// cameras, 4.9 mm in one view) moved c̄ by <= 0.14 mm; 1.8 spacings (1 cm) moved the dumbbell's
// c̄ 1.2 mm seen by 4 cameras.
// Above the row budget (FitSettings::row_budget, bin < 0) the rule merges before the fit instead:
// cells of the smallest side spacing x 2^(k/8), k = 0, 1, ..., that leaves at most the budget
// (spacing: the median nearest-neighbour spacing), and the support rule is not applied again.
// The hyperparameters, the support cap and the factor are then those of the merged data.
struct BudgetBins {
  gp::TrainingData data;  // empty (no values) when the data are within the budget
  std::string reason;     // what was done and why
};
BudgetBins binning_to_budget(const gp::TrainingData& data, long budget);
inline constexpr double kBinNeighbours = 400.0;
inline constexpr double kBinCellsPerSupport = 8.0;
inline constexpr double kBinSpacings = 1.5;
// The same check before any data are read (auto solver: nothing to check yet).
void check_fit_names(const std::string& solver, const std::string& kernel);

// Stage 1a: an object's observations with its workspace, a point inside and the grid spacing
// (the unit of the default length scales): a bundled object's occluded TSDF view, or a CSV.
struct ObjectData {
  std::string name;  // object name or CSV path
  gp::TrainingData data;
  grasp::Workspace workspace;
  Eigen::VectorXd center;
  double spacing = 1.0;  // the rendering's node spacing; a CSV's largest bounding-box side / 24
  std::string observed_as;  // how: "csv", "tsdf grid, N nodes per axis, occluded", "N depth views"
};

// TSDF nodes per axis of a bundled object's rendering when FitSettings::resolution is 0: 25 in
// 2-D, 12 in 3-D (at 25 the occluded 3-D sphere gives ~14,000 observations).
int default_resolution(int dim);

// The prior mean of settings.prior_mean for these observations, and why. auto: the ellipsoid when
// at least kSurfaceSampleFraction of the values are exactly 0 (surface samples: depth views and point
// clouds, which see no interior beyond a thin band), the largest observed value otherwise (a TSDF grid).
inline constexpr double kSurfaceSampleFraction = 0.1;
// The ellipsoid is fitted to the surface points, completed by symmetry when they were seen from
// one side (complete_one_sided_view), and placed by the observations outside (f > 0): a raised
// radius moves away from the free space (gp::PriorMean::FitEllipsoid with outside points).
gp::PriorMean choose_prior_mean(const gp::TrainingData& data, const std::string& prior_mean, std::string& reason);

// A view from one side sees the near half of the object, and an ellipsoid fitted to that half is
// a flat shell in front of the true centre (a line through the centre can miss it). One side is
// recognised from the data alone: the unit direction from each interior sample (f < 0) away from
// its nearest surface sample (f = 0) is the ray's, and their mean has length >= kOneSidedAgreement
// (one camera with an interior band: 0.91-0.95 on the bundled objects; 2 to 4 cameras around them
// at one elevation: 0.35-0.51, about the elevation's share). Then the surface points are mirrored
// about the plane normal to the mean direction through the farthest seen point along it (its 99th
// percentile: the silhouette), the symmetric completion of Bohg et al. ("Mind the gap", ICRA 2011).
// Without interior samples nothing is mirrored: free-space samples were tried as the signal, but
// their nearest surface point is off the ray near the silhouette (15 degrees off on the mug's
// view), and the completion made three of five such views worse (docs/benchmarks.md, session 14).
inline constexpr double kOneSidedAgreement = 0.7;
struct OneSidedView {
  bool one_sided = false;
  double agreement = 0.0;      // the mean unit direction's length (0 without interior samples)
  Eigen::VectorXd direction;   // into the object (unit; empty without interior samples)
  double plane = 0.0;          // the mirror plane: x . direction = plane
  Eigen::MatrixXd points;      // the surface points, and when one_sided their mirror images too
};
OneSidedView complete_one_sided_view(const gp::TrainingData& data);

// Reads or renders (settings.seed, resolution and views); the checks and errors of fit_object.
ObjectData load_object(const ObjectSource& source, const FitSettings& settings);

struct FittedObject {
  std::string name;  // object name or CSV path
  std::unique_ptr<gp::GaussianProcess> gp;
  grasp::Workspace workspace;
  Eigen::VectorXd center;  // a point inside the object's bounding box
  double spacing = 1.0;
  std::string observed_as;  // ObjectData::observed_as
  double fit_seconds = 0.0;
  FitChoice choice;                // what was picked and why
  std::string prior_mean;          // the prior mean used and why
  std::string hyperparameter_method;  // how the hyperparameters were fitted
  std::string binning;             // whether the observations were binned, how and why
  std::string support_cap;         // a compact kernel's support cap and why (support_cap); '' otherwise
  Eigen::Index observations_given = 0;  // before the bins
};

// load_object, then the kernel and back end of choose_fit(), length scales started at 2 grid cells
// (4 for a compact kernel's support) or at settings.initial_log_params, multi-start LML (on a
// subsample above kDenseMaxObservations, used on all, refined when refine_evaluations > 0), or
// none when optimize is false. Throws gpis::Error (Input for a bad file or unknown name, Usage
// for bad settings, Numerical for a fit that fails). `gpis grasp`, `rank`, `batch`, `contact`
// and the Python module all fit through it.
FittedObject fit_object(const ObjectSource& source, const FitSettings& settings);
// Stage 1b alone, on loaded data (fit_seconds: the fit only).
FittedObject fit_object(ObjectData object, const FitSettings& settings);

// 2-D: antipodal lines through the object's centre from outside, along x. 3-D: one parallel jaw
// along x through the centre, opened across the workspace, with soft fingers of patch radius
// `patch_radius` (< 0: default_patch_radius), gamma = (2/3) tau a (grasp.h). Two point contacts
// cannot resist a torque about the axis through them; the four-contact form (two antipodal
// pairs) stays available through a grasp file.
grasp::GraspSpec default_grasp(const FittedObject& object, double friction, double patch_radius = -1.0);

// 1% of the workspace's largest extent (1 cm for the bundled 1 m workspaces).
double default_patch_radius(const grasp::Workspace& workspace);

}  // namespace gpis::pipeline
