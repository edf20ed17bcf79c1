#include "gpis/pipeline/object_fit.h"

#include <chrono>
#include <iomanip>
#include <limits>
#include <sstream>
#include <vector>
#include <algorithm>
#include <Eigen/SVD>
#include <cmath>

#include "gpis/error.h"
#include "gpis/gp/csv_reader.h"
#include "gpis/gp/hyperparameter_optimizer.h"
#include "gpis/gp/observation_bins.h"
#include "gpis/grasp/grasp.h"
#include "gpis/inputs/objects.h"
#include "gpis/inputs/depth_sensor.h"
#include "gpis/inputs/tsdf.h"
#include "gpis/gp/kernel.h"

namespace gpis::pipeline {

namespace {

bool compact_kernel(const std::string& kernel, int dim) {
  return std::isfinite(gp::Kernel::Create(kernel, dim)->scaled_support());
}

void check_kernel_name(const std::string& kernel) {
  if (kernel == "auto") return;
  const auto names = gp::Kernel::Names();
  if (std::find(names.begin(), names.end(), kernel) != names.end()) return;
  std::string list;
  for (const auto& n : names) list += (list.empty() ? "" : ", ") + n;
  throw usage_error("--kernel: unknown kernel '" + kernel + "' (expected auto or one of " + list + ")");
}

// Observations of the multi-start subsample above kDenseMaxObservations.
constexpr long kSubsampleSize = 1000;
// The refinement on all observations at scale stops at this relative LML change.
constexpr double kRefineTolerance = 1e-6;

}  // namespace

void check_fit_names(const std::string& solver, const std::string& kernel) {
  check_kernel_name(kernel);
  if (solver != "auto") (void)choose_fit(1, 2, solver, kernel);
}

// The rule, from `bench_scaling dense|sparse n` (docs/benchmarks.md, "auto's crossover"): the
// dense SE fit and the sparse Wendland C2 fit (about 40 neighbours per row) cost about the same
// at n = 1e3 (0.031 against 0.036 s quiet), sparse is 1.9x cheaper at 3e3 and 19x at 1e4, and
// dense is refused above ~2e4. Up to kDenseMaxObservations auto keeps dense with the SE kernel,
// the paper's model (within 2.3x of sparse there, fits <= 0.3 s); beyond, the compact Wendland C2
// kernel on sparse CHOLMOD, whose cost grows ~n^1.05 in 3-D as in 2-D (the support is fitted, so
// the neighbours per row do not grow with the dimension). The rule is the same in 2-D and 3-D.
FitChoice choose_fit(long n, int dim, const std::string& solver, const std::string& kernel) {
  check_kernel_name(kernel);
  FitChoice c;
  if (solver == "auto") {
    const bool small = n <= kDenseMaxObservations;
    c.solver = small ? "dense" : "sparse";
    c.reason = "auto: " + std::to_string(n) + " observations in " + std::to_string(dim) + "-D " +
               (small ? "<= " : "> ") + std::to_string(kDenseMaxObservations) +
               (small ? ": dense Cholesky (the fastest there)" : ": compact kernel with sparse CHOLMOD");
  } else {
    const auto names = solvers::SolverNames();
    if (std::find(names.begin(), names.end(), solver) == names.end()) {
      std::string list;
      for (const auto& name : names) list += (list.empty() ? "" : ", ") + name;
      throw usage_error("--solver: unknown solver '" + solver + "' (expected one of " + list + "), or auto to pick among them");
    }
    c.solver = solver;
    c.reason = "--solver " + solver + " as asked";
  }
  const bool sparse = c.solver == "sparse";
  if (kernel == "auto") {
    // 3-D: the C4 Wendland function. Seen by 4 cameras, its posterior normals spread half as wide
    // as C2's at the same support and cost (E|n - n̄| 0.32 -> 0.14 on the box), and the default jaw's
    // P(force closure) over shapes rose from 0.37-0.97 to 0.81-1.0 on the five bundled objects
    // (docs/benchmarks.md, session 13). 2-D keeps C2 (not measured there against C4).
    c.kernel = sparse ? (dim == 3 ? "wendland4" : "wendland2") : "se";
    c.reason += "; kernel " + c.kernel +
                (sparse ? (dim == 3 ? " (sparse needs compact support; C4 in 3-D: smoother normals)" : " (sparse needs compact support)")
                        : " (the paper's)");
  } else {
    if (sparse && !compact_kernel(kernel, dim == 3 ? 3 : 2))
      throw usage_error("--kernel " + kernel + " cannot be used with --solver sparse (it needs a compact kernel: "
                        "wendland2 or wendland4)");
    c.kernel = kernel;
    c.reason += "; --kernel " + kernel + " as asked";
  }
  return c;
}

namespace {
// The squared distances from each of up to 256 evenly spaced value observations (rows s n / samples,
// spread over all n) to every observation, one row at a time: visit(s, d2). Returns the sample count.
template <class Visit>
Eigen::Index for_sampled_rows(const gp::TrainingData& data, Visit visit) {
  const Eigen::Index n = data.num_values();
  const Eigen::Index samples = std::min<Eigen::Index>(256, n);
  for (Eigen::Index s = 0; s < samples; ++s)
    visit(Eigen::VectorXd((data.X.colwise() - data.X.col(s * n / samples)).colwise().squaredNorm().transpose()));
  return samples;
}
}  // namespace

Neighbourhoods sample_neighbourhoods(const gp::TrainingData& data, double radius) {
  Neighbourhoods out;
  if (data.num_values() == 0) return out;
  double within = 0;
  std::vector<double> nearest;
  const Eigen::Index samples = for_sampled_rows(data, [&](Eigen::VectorXd d2) {
    within += static_cast<double>((d2.array() < radius * radius).count());
    d2 = (d2.array() > 0.0).select(d2, std::numeric_limits<double>::infinity());  // itself and coincident points
    if (std::isfinite(d2.minCoeff())) nearest.push_back(std::sqrt(d2.minCoeff()));
  });
  out.per_row = within / static_cast<double>(samples);
  if (!nearest.empty()) {
    std::nth_element(nearest.begin(), nearest.begin() + static_cast<std::ptrdiff_t>(nearest.size() / 2), nearest.end());
    out.spacing = nearest[nearest.size() / 2];
  }
  return out;
}

double radius_holding(const gp::TrainingData& data, double per_row) {
  if (data.num_values() == 0) return 0.0;
  std::vector<double> d2;
  const Eigen::Index samples = for_sampled_rows(data, [&](const Eigen::VectorXd& row) {
    d2.insert(d2.end(), row.data(), row.data() + row.size());
  });
  // per_row on average over the samples: the (per_row x samples)-th smallest of all their distances.
  const double wanted = std::clamp(per_row * static_cast<double>(samples), 1.0, static_cast<double>(d2.size()));
  const auto at = d2.begin() + static_cast<std::ptrdiff_t>(wanted) - 1;
  std::nth_element(d2.begin(), at, d2.end());
  return std::sqrt(*at);
}

SupportCap support_cap(const gp::TrainingData& data, const grasp::Workspace& workspace) {
  SupportCap cap;
  const auto n = static_cast<double>(data.num_values());
  std::ostringstream why;
  why << std::setprecision(3);
  if (data.dim == 3) {
    const double per_row = std::min(kSupportPairs / n, kSupportMaxNeighbours);
    cap.radius = radius_holding(data, per_row);
    why << "support capped at " << cap.radius << ", the radius holding " << std::lround(per_row) << " observations per row = min("
        << kSupportPairs << " / " << data.num_values() << ", " << std::lround(kSupportMaxNeighbours) << ")";
  } else {
    const double volume = (workspace.upper - workspace.lower).prod();
    cap.radius = std::sqrt(kCompactNeighbours * volume / (n * M_PI));
    why << "support capped at " << cap.radius << ", the radius holding " << kCompactNeighbours
        << " observations at their mean density in the workspace";
  }
  cap.reason = why.str();
  return cap;
}

BudgetBins binning_to_budget(const gp::TrainingData& data, long budget) {
  BudgetBins out;
  const Eigen::Index n = data.num_values();
  if (budget <= 0 || n <= budget) return out;
  double spacing = sample_neighbourhoods(data, 0.0).spacing;
  if (!(spacing > 0.0)) {  // no two sampled values apart: start from the data's extent
    const double extent = (data.X.rowwise().maxCoeff() - data.X.rowwise().minCoeff()).norm();
    spacing = extent > 0.0 ? extent * 1e-4 : 1.0;
  }
  std::ostringstream why;
  why << std::setprecision(3);
  for (int k = 0; k <= 160; ++k) {  // up to 2^20 spacings: every value in one cell per sign
    const double side = spacing * std::exp2(k / 8.0);
    auto b = gp::bin_observations(data, side);
    if (b.data.num_values() > budget && k < 160) continue;
    why << "row budget: " << n << " values > " << budget << ", merged before the fit in cells of " << side << " ("
        << std::exp2(k / 8.0) << " x the median nearest-neighbour spacing " << spacing << "): " << n << " values -> "
        << b.data.num_values() << " (at most " << b.largest << " merged, inverse-variance weights)";
    out.data = std::move(b.data);
    out.reason = why.str();
    break;
  }
  return out;
}

std::string choose_ordering(const gp::TrainingData& data, const gp::Kernel& kernel, std::string& reason) {
  const double r = kernel.support_radius();
  const Eigen::Index n = data.num_values();
  if (!std::isfinite(r) || n == 0) {
    reason = "ordering amd";
    return "amd";
  }
  const double per_row = sample_neighbourhoods(data, r).per_row;
  const bool metis = per_row >= kMetisNeighbours;
  std::ostringstream text;
  text << "ordering " << (metis ? "metis" : "amd") << " (" << std::lround(per_row) << " observations per row in the support "
       << (metis ? ">= " : "< ") << kMetisNeighbours << ")";
  reason = text.str();
  return metis ? "metis" : "amd";
}

// 3-D: 12 nodes per axis. At the 2-D default's 25 the occluded sphere gives ~14,000
// observations, and the dense fit of `gpis grasp --object sphere` had not finished in 6 min.
int default_resolution(int dim) { return dim == 3 ? 12 : 25; }

int default_views(int dim, int resolution) { return dim == 3 && resolution == 0 ? kDefaultViews3d : 0; }

ObjectData load_object(const ObjectSource& source, const FitSettings& settings) {
  ObjectData fo;
  gp::TrainingData& data = fo.data;
  if (!source.csv.empty()) {
    if (!source.bundled.empty()) throw usage_error("give --object or --data, not both");
    if (settings.resolution != 0) throw usage_error("--resolution applies to bundled objects, not to --data");
    if (settings.views > 0) throw usage_error("--views applies to bundled objects, not to --data");
    data = gp::read_training_csv(source.csv);
    fo.name = source.csv;
    const Eigen::MatrixXd& X = data.X;
    fo.workspace.lower = X.rowwise().minCoeff();
    fo.workspace.upper = X.rowwise().maxCoeff();
    try {
      fo.workspace.validate();
    } catch (const Error&) {
      throw input_error(source.csv + ": the observations do not span a box (no volume to fit; the workspace is "
                        "their bounding box)");
    }
    // Points on one plane or line (tilted, so their box has a volume): the centred points' smallest
    // singular value against the largest.
    {
      const Eigen::MatrixXd centred = X.colwise() - X.rowwise().mean();
      const Eigen::VectorXd sv = Eigen::JacobiSVD<Eigen::MatrixXd>(centred * centred.transpose()).singularValues();
      if (sv[sv.size() - 1] <= 1e-12 * sv[0])
        throw input_error(source.csv + ": the observations lie on a " + (X.rows() == 3 ? "plane or a line" : "line") +
                          " (no volume to fit)");
    }
    const double margin = kDataMargin * (fo.workspace.upper - fo.workspace.lower).maxCoeff();
    const Eigen::VectorXd box_lower = fo.workspace.lower, box_upper = fo.workspace.upper;
    fo.workspace.lower.array() -= margin;
    fo.workspace.upper.array() += margin;
    // Centre: the bounding box of the observed points inside (f < 0), else the workspace's centre.
    Eigen::VectorXd lo = fo.workspace.upper, hi = fo.workspace.lower;
    bool any = false;
    for (Eigen::Index k = 0; k < X.cols(); ++k)
      if (data.y[k] < 0) {
        lo = lo.cwiseMin(X.col(k));
        hi = hi.cwiseMax(X.col(k));
        any = true;
      }
    fo.center = any ? Eigen::VectorXd(0.5 * (lo + hi)) : Eigen::VectorXd(0.5 * (box_lower + box_upper));
    fo.spacing = (box_upper - box_lower).maxCoeff() / 24.0;
    fo.observed_as = "csv";
  } else {
    const std::string name = source.bundled.empty() ? "marker" : source.bundled;
    const auto& info = inputs::find_object(name);
    inputs::TsdfOptions tsdf;
    tsdf.seed = settings.seed;
    tsdf.occlude = true;
    tsdf.resolution = default_resolution(info.dim);
    if (settings.resolution < 0 || settings.resolution == 1)
      throw usage_error("--resolution: expected 0 (the default) or at least 2 nodes per axis, got " +
                        std::to_string(settings.resolution));
    if (settings.resolution > 0) tsdf.resolution = settings.resolution;
    if ((settings.views < 0 && settings.views != kDefaultViews) || settings.views > 64)
      throw usage_error("--views: expected 0 (the TSDF grid) or 1..64 depth cameras, got " +
                        std::to_string(settings.views));
    const int views = settings.views == kDefaultViews ? default_views(info.dim, settings.resolution) : settings.views;
    fo.name = name;
    fo.workspace.lower = info.workspace_lower;
    fo.workspace.upper = info.workspace_upper;
    fo.center = info.center;
    if (views > 0) {
      const inputs::DepthSensorOptions o = inputs::fused_depth_views(views, settings.seed);
      data = inputs::simulate_depth_view(name, o).data;
      fo.spacing = (info.workspace_upper - info.workspace_lower).maxCoeff() / (tsdf.resolution - 1);
      fo.observed_as = std::to_string(views) + " depth view" + (views > 1 ? "s" : "") +
                       " (" + (info.dim == 2 ? std::to_string(o.num_rays) + " rays"
                                              : std::to_string(o.image_width) + "x" + std::to_string(o.image_height) +
                                                    " pixels") +
                       " each, an interior band behind every hit)";
    } else {
      const auto rendering = inputs::render_tsdf_full(name, tsdf);
      data = rendering.data;
      fo.spacing = rendering.spacing;
      fo.observed_as = "tsdf grid, " + std::to_string(tsdf.resolution) + " nodes per axis, occluded";
    }
  }
  return fo;
}

OneSidedView complete_one_sided_view(const gp::TrainingData& data) {
  OneSidedView out;
  const Eigen::Index n = data.num_values();
  std::vector<Eigen::Index> surface, interior;
  for (Eigen::Index k = 0; k < n; ++k) {
    if (data.y[k] == 0.0) surface.push_back(k);
    else if (data.y[k] < 0.0) interior.push_back(k);
  }
  const auto ns = static_cast<Eigen::Index>(surface.size());
  out.points.resize(data.dim, ns);
  for (Eigen::Index j = 0; j < ns; ++j) out.points.col(j) = data.X.col(surface[static_cast<std::size_t>(j)]);
  if (ns == 0 || interior.empty()) return out;
  // Up to 256 interior samples, evenly spaced in the data's order; the nearest surface point by
  // brute force; the unit direction away from it (into the object).
  const auto ni = static_cast<Eigen::Index>(interior.size());
  const Eigen::Index samples = std::min<Eigen::Index>(256, ni);
  Eigen::VectorXd sum = Eigen::VectorXd::Zero(data.dim);
  int used = 0;
  for (Eigen::Index s = 0; s < samples; ++s) {
    const Eigen::VectorXd x = data.X.col(interior[static_cast<std::size_t>(s * ni / samples)]);
    Eigen::Index nearest = 0;
    (out.points.colwise() - x).colwise().squaredNorm().minCoeff(&nearest);
    const Eigen::VectorXd d = x - out.points.col(nearest);
    const double len = d.norm();
    if (!(len > 0.0)) continue;
    sum += d / len;
    ++used;
  }
  if (used == 0) return out;
  const Eigen::VectorXd mean = sum / used;
  out.agreement = mean.norm();
  if (!(out.agreement > 0.0)) return out;
  out.direction = mean / out.agreement;
  out.one_sided = out.agreement >= kOneSidedAgreement;
  if (!out.one_sided) return out;
  std::vector<double> along(static_cast<std::size_t>(ns));
  for (Eigen::Index j = 0; j < ns; ++j) along[static_cast<std::size_t>(j)] = out.points.col(j).dot(out.direction);
  const auto at = static_cast<std::ptrdiff_t>(std::floor(0.99 * static_cast<double>(ns - 1)));
  std::nth_element(along.begin(), along.begin() + at, along.end());
  out.plane = along[static_cast<std::size_t>(at)];
  Eigen::MatrixXd both(data.dim, 2 * ns);
  both.leftCols(ns) = out.points;
  for (Eigen::Index j = 0; j < ns; ++j)
    both.col(ns + j) = out.points.col(j) + 2.0 * (out.plane - out.points.col(j).dot(out.direction)) * out.direction;
  out.points = std::move(both);
  return out;
}

gp::PriorMean choose_prior_mean(const gp::TrainingData& data, const std::string& prior_mean, std::string& reason) {
  const Eigen::Index n = data.num_values();
  Eigen::Index surface = 0;
  for (Eigen::Index k = 0; k < n; ++k)
    if (data.y[k] == 0.0) ++surface;
  const double fraction = n > 0 ? static_cast<double>(surface) / static_cast<double>(n) : 0.0;
  std::string kind = prior_mean;
  if (kind == "auto") {
    kind = fraction >= kSurfaceSampleFraction && surface > data.dim ? "ellipsoid" : "max";
    reason = "auto: " + std::to_string(surface) + " of " + std::to_string(n) + " values are 0 (" +
             (kind == "ellipsoid" ? "surface samples, no interior seen: a closed shape where nothing was observed"
                                  : "a TSDF: unobserved space is outside") +
             ")";
  } else {
    reason = "--prior-mean " + kind + " as asked";
  }
  FitSettings::check_prior_mean(kind, "--prior-mean");
  if (kind != "ellipsoid") return gp::PriorMean::Parse(kind, "--prior-mean");
  if (surface <= data.dim)
    throw usage_error("--prior-mean ellipsoid: needs at least " + std::to_string(data.dim + 1) +
                      " surface points (f = 0) to fit, the data have " + std::to_string(surface));
  const OneSidedView view = complete_one_sided_view(data);
  Eigen::Index outside = 0;
  for (Eigen::Index k = 0; k < n; ++k) outside += data.y[k] > 0.0;
  Eigen::MatrixXd outside_points(data.dim, outside);
  for (Eigen::Index k = 0, j = 0; k < n; ++k)
    if (data.y[k] > 0.0) outside_points.col(j++) = data.X.col(k);
  gp::PriorMean::EllipsoidPlacement placed;
  // Seen from around (the rays into the object disagree), the extent is the object's: no radius raised.
  const bool around = !view.one_sided && view.direction.size() > 0;
  gp::PriorMean m = gp::PriorMean::FitEllipsoid(view.points, outside_points, &placed,
                                                around ? gp::PriorMean::Extent::AsSeen : gp::PriorMean::Extent::RaiseUnseen);
  std::ostringstream text;
  text.precision(4);
  text << "; ellipsoid of the " << surface << " surface points";
  if (view.one_sided)
    text << " and their mirror images (seen from one side: the rays into the object agree to " << view.agreement
         << " >= " << kOneSidedAgreement << "; mirrored about x . (" << view.direction.transpose() << ") = " << view.plane
         << ", the silhouette)";
  else if (view.direction.size() > 0)
    text << " (the rays into the object agree to " << view.agreement << " < " << kOneSidedAgreement
         << ": seen from around, nothing mirrored, no radius raised)";
  if (outside > 0) {
    text << ", placed by the " << outside << " observations outside (f > 0): ";
    if (placed.raised == 0)
      text << "no radius raised, not moved";
    else
      text << "centre moved (" << placed.shift.transpose() << ") along its " << placed.raised << " raised "
           << (placed.raised == 1 ? "axis" : "axes");
    text << ", their share inside " << placed.outside_inside_before << " -> " << placed.outside_inside_after;
  }
  text << ": centre (" << m.center.transpose() << "), radii (" << m.radii.transpose() << ")";
  reason += text.str();
  return m;
}

FittedObject fit_object(const ObjectSource& source, const FitSettings& settings) {
  const auto t0 = std::chrono::steady_clock::now();
  FittedObject fo = fit_object(load_object(source, settings), settings);
  fo.fit_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return fo;
}

FittedObject fit_object(ObjectData object, const FitSettings& settings) {
  const auto t0 = std::chrono::steady_clock::now();
  if (settings.refine_evaluations < 0)
    throw usage_error("refine_evaluations must be >= 0, got " + std::to_string(settings.refine_evaluations));
  FittedObject fo;
  fo.name = std::move(object.name);
  fo.workspace = std::move(object.workspace);
  fo.center = std::move(object.center);
  fo.spacing = object.spacing;
  fo.observed_as = std::move(object.observed_as);
  fo.observations_given = static_cast<long>(object.data.num_observations());
  // Above the row budget, the observations are merged before anything is fitted (the rule's part,
  // binning_to_budget); the prior mean is that of the observations as given.
  BudgetBins budgeted;
  if (settings.bin < 0.0) budgeted = binning_to_budget(object.data, settings.row_budget);
  const bool within_budget = budgeted.reason.empty();
  const gp::TrainingData& data = within_budget ? object.data : budgeted.data;
  const long n = static_cast<long>(data.num_observations());
  fo.choice = choose_fit(n, data.dim, settings.solver.type, settings.kernel);
  gp::GpOptions options;
  options.mean = choose_prior_mean(object.data, settings.prior_mean, fo.prior_mean);
  // Merged observations keep the model: "max" stays the largest value given, not the largest merged.
  auto keep_given_max = [&] {
    if (options.mean.kind != gp::PriorMean::Kind::MaxObserved) return;
    options.mean.kind = gp::PriorMean::Kind::Constant;
    options.mean.value = object.data.y.maxCoeff();
  };
  if (!within_budget) keep_given_max();
  options.solver = settings.solver;
  options.solver.type = fo.choice.solver;
  const bool order_by_rule = options.solver.ordering.empty();
  if (order_by_rule) options.solver.ordering = "amd";  // until the support is known (order_by)
  else if (fo.choice.solver == "sparse") fo.choice.reason += "; --ordering " + options.solver.ordering + " as asked";
  // The ordering of the factor at the kernel's support (choose_ordering), when it is fit_object's to pick.
  auto order_by = [&](const gp::Kernel& k, const gp::TrainingData& fit_data) {
    if (!order_by_rule || fo.choice.solver != "sparse") return;
    std::string why;
    options.solver.ordering = choose_ordering(fit_data, k, why);
    fo.choice.reason += "; " + why;
  };
  // The observations the final GP is fitted to, at the fitted kernel k (FitSettings::bin).
  gp::TrainingData binned;
  auto bin_for = [&](const gp::Kernel& k) -> const gp::TrainingData& {
    if (settings.bin == 0.0) {
      fo.binning = "none (--bin 0)";
      return data;
    }
    if (!within_budget) {  // merged already, before the fit
      fo.binning = budgeted.reason;
      return data;
    }
    double side = settings.bin;
    std::ostringstream why;
    why << std::setprecision(3);
    if (side < 0.0) {
      const double r = k.support_radius();
      if (!std::isfinite(r)) {
        fo.binning = "none (the kernel has no compact support)";
        return data;
      }
      const Neighbourhoods nb = sample_neighbourhoods(data, r);
      if (nb.per_row < kBinNeighbours) {
        why << "none (" << std::lround(nb.per_row) << " observations per row in the support < " << kBinNeighbours << ")";
        fo.binning = why.str();
        return data;
      }
      side = std::min(r / kBinCellsPerSupport, kBinSpacings * nb.spacing);
      if (!(side > 0.0)) {
        fo.binning = "none (no two sampled observations apart: no spacing)";
        return data;
      }
      why << "auto: " << std::lround(nb.per_row) << " observations per row in the support >= " << kBinNeighbours
          << ", cells of " << side << " = min(support / " << kBinCellsPerSupport << ", " << kBinSpacings
          << " x the median spacing " << nb.spacing << ")";
    } else {
      why << "--bin " << side;
    }
    auto b = gp::bin_observations(data, side);
    why << ": " << b.before << " values -> " << b.data.num_values() << " (at most " << b.largest
        << " merged, inverse-variance weights)";
    fo.binning = why.str();
    binned = std::move(b.data);
    keep_given_max();
    return binned;
  };
  // The estimate-first memory check of the back ends, before any work (the dense factor: 8 n^2
  // bytes; the others estimate what they need in compute()).
  solvers::Summary refused;
  if (fo.choice.solver == "dense" &&
      solvers::refuse_memory(8.0 * static_cast<double>(n) * static_cast<double>(n),
                             "the dense fit of " + fo.name + " (" + std::to_string(n) + " observations)", refused))
    throw numerical_error(refused.message);
  auto kernel = gp::Kernel::Create(fo.choice.kernel, data.dim);
  const bool compact = std::isfinite(kernel->scaled_support());
  Eigen::VectorXd theta = kernel->log_params();
  // Length scales (a compact kernel's: its support) at 2 cells, 4 for compact support.
  for (int p = 1; p < theta.size(); ++p) theta[p] = std::log((compact ? 4.0 : 2.0) * fo.spacing);
  if (compact) {
    // The support's cap (support_cap), so the factor stays sparse.
    const SupportCap cap = support_cap(data, fo.workspace);
    if (!(cap.radius > 0.0)) throw numerical_error("the support cap of " + fo.name + " is 0: all observations coincide");
    fo.support_cap = cap.reason;
    Eigen::VectorXd lower = kernel->lower_bounds(), upper = kernel->upper_bounds();
    for (int p = 1; p < upper.size(); ++p) {
      upper[p] = std::min(upper[p], std::log(cap.radius));
      lower[p] = std::min(lower[p], upper[p] - std::log(100.0));
      theta[p] = std::min(theta[p], upper[p] - std::log(2.0));
    }
    kernel->set_bounds(lower, upper);
  }
  if (settings.initial_log_params.size() > 0) {
    if (settings.initial_log_params.size() != theta.size())
      throw usage_error("initial hyperparameters: " + std::to_string(settings.initial_log_params.size()) +
                        " values for the " + std::to_string(theta.size()) + " of kernel " + fo.choice.kernel);
    theta = settings.initial_log_params;
  }
  kernel->set_log_params(theta);
  if (!settings.optimize) {
    const gp::TrainingData& fit_data = bin_for(*kernel);
    order_by(*kernel, fit_data);
    fo.gp = std::make_unique<gp::GaussianProcess>(std::move(kernel), fit_data, options);
    fo.gp->fit();
    fo.hyperparameter_method = std::string("fixed (not fitted): ") +
                               (settings.initial_log_params.size() > 0 ? "as given" : "the defaults");
    fo.fit_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return fo;
  }
  gp::OptimizerOptions opt;
  opt.restarts = settings.restarts;
  opt.seed = settings.seed;
  opt.threads = settings.threads;
  opt.cancelled = settings.cancelled;
  if (n <= kDenseMaxObservations || data.num_gradients() > 0) {
    order_by(*kernel, data);
    fo.gp = std::make_unique<gp::GaussianProcess>(std::move(kernel), data, options);
    (void)gp::optimize_hyperparameters(*fo.gp, opt);
    const gp::TrainingData& fit_data = bin_for(fo.gp->kernel());
    if (&fit_data != &data) {  // the same model on the merged observations
      const Eigen::VectorXd theta_fitted = fo.gp->log_params();
      auto k = fo.gp->kernel().clone();
      order_by(*k, fit_data);
      fo.gp = std::make_unique<gp::GaussianProcess>(std::move(k), fit_data, options);
      fo.gp->set_log_params(theta_fitted);
    }
    fo.hyperparameter_method = "multi-start LML (" + std::to_string(settings.restarts) +
                               " random starts besides the initial guess) on all " + std::to_string(n) + " observations";
  } else {
    // At scale: the multi-start on every ceil(n / 1000)-th observation (file order), then one
    // local refinement on all of them from the best start, with the back end's LML gradient.
    const Eigen::Index stride = (n + kSubsampleSize - 1) / kSubsampleSize;
    gp::TrainingData sub;
    sub.dim = data.dim;
    const Eigen::Index m = (data.num_values() + stride - 1) / stride;
    sub.X.resize(data.dim, m);
    sub.y.resize(m);
    sub.noise_var.resize(m);
    sub.grad_X.resize(data.dim, 0);
    sub.grad.resize(data.dim, 0);
    sub.grad_noise_var.resize(0);
    for (Eigen::Index k = 0; k < m; ++k) {
      sub.X.col(k) = data.X.col(k * stride);
      sub.y[k] = data.y[k * stride];
      sub.noise_var[k] = data.noise_var[k * stride];
    }
    gp::GaussianProcess coarse(kernel->clone(), sub, options);
    (void)gp::optimize_hyperparameters(coarse, opt);
    kernel->set_log_params(coarse.log_params().head(kernel->num_params()));
    const gp::TrainingData& fit_data = bin_for(*kernel);
    order_by(*kernel, fit_data);
    fo.gp = std::make_unique<gp::GaussianProcess>(std::move(kernel), fit_data, options);
    fo.gp->set_log_params(coarse.log_params());
    gp::OptimizerOptions refine = opt;
    refine.restarts = 0;
    refine.max_evaluations = settings.refine_evaluations;
    refine.ftol_rel = kRefineTolerance;
    gp::OptimizationReport report;
    if (settings.refine_evaluations > 0) report = gp::optimize_hyperparameters(*fo.gp, refine);
    int used = 0;
    for (const auto& st : report.starts) used += st.evaluations;
    const std::string fitted_on = std::to_string(n) + (&fit_data != &data ? " (" + std::to_string(fit_data.num_observations()) + " after the bins)" : "");
    fo.hyperparameter_method = "multi-start LML (" + std::to_string(settings.restarts) +
                               " random starts besides the initial guess) on every " + std::to_string(stride) +
                               "th observation (" + std::to_string(m) + " of " + std::to_string(n) + "), then " +
                               (settings.refine_evaluations > 0
                                    ? "a local LML refinement on all " + fitted_on + " (" + std::to_string(used) +
                                          " evaluations, at most " + std::to_string(settings.refine_evaluations) + ")"
                                    : "those hyperparameters on all " + fitted_on + " (no refinement)");
  }
  if (!fo.gp->fitted()) fo.gp->fit();
  fo.fit_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return fo;
}

double FitSettings::parse_bin(const std::string& text, const std::string& who) {
  if (text == "auto") return -1.0;
  if (text == "off") return 0.0;
  try {
    std::size_t used = 0;
    const double side = std::stod(text, &used);
    if (used == text.size() && std::isfinite(side) && side > 0.0) return side;
  } catch (const std::exception&) {
  }
  throw usage_error(who + ": '" + text + "' is not auto, off or a cell side > 0");
}

void FitSettings::check_prior_mean(const std::string& text, const std::string& who) {
  if (text == "auto" || text == "ellipsoid") return;
  try {
    gp::PriorMean::Parse(text);
  } catch (const Error&) {
    throw usage_error(who + ": expected auto, max, ellipsoid, zero or a finite number (got '" + text + "')");
  }
}

double default_patch_radius(const grasp::Workspace& workspace) {
  return 0.01 * (workspace.upper - workspace.lower).maxCoeff();
}

grasp::GraspSpec default_grasp(const FittedObject& object, double friction, double patch_radius) {
  const int d = object.workspace.dim();
  if (d == 3) {
    // One parallel jaw along x through the centre, opened across the workspace, soft fingers.
    if (patch_radius < 0.0) patch_radius = default_patch_radius(object.workspace);
    grasp::ParallelJaw jaw;
    jaw.center = object.center;
    jaw.axis = Eigen::Vector3d::UnitX();
    jaw.width = object.workspace.upper[0] - object.workspace.lower[0];
    return grasp::parallel_jaw_grasp(object.workspace, jaw, friction, grasp::soft_finger_torsion(friction, patch_radius),
                                     "default grasp");
  }
  // 2-D: one antipodal pair along x.
  grasp::GraspSpec spec;
  spec.friction = friction;
  spec.workspace = object.workspace;
  Eigen::VectorXd a = object.center, b = object.center, dir = Eigen::VectorXd::Zero(d);
  a[0] = object.workspace.lower[0];
  b[0] = object.workspace.upper[0];
  dir[0] = 1.0;
  spec.lines.push_back({a, dir});
  spec.lines.push_back({b, -dir});
  spec.validate("default grasp");
  return spec;
}

}  // namespace gpis::pipeline
