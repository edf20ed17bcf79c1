// A line discretised finely where the first contact can be (see line_refinement.h).
#include "gpis/grasp/line_refinement.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "gpis/error.h"
#include "gpis/grasp/contact_distribution.h"
#include "gpis/grasp/mvn_cdf.h"

namespace gpis::grasp {
namespace {

// Scan points at most: the marginal scan is cheap (one predict per point), this only stops an
// absurd length-scale ratio from asking for millions.
constexpr Eigen::Index kMaxScanPoints = 4000;
// Refinement passes after the scan (each shrinks the windows by ~points_per_window / 3).
constexpr int kMaxPasses = 6;

using Windows = std::vector<std::pair<double, double>>;

double smallest_step(const Eigen::VectorXd& t) {
  double step = std::numeric_limits<double>::infinity();
  for (Eigen::Index k = 1; k < t.size(); ++k)
    if (t[k] > t[k - 1]) step = std::min(step, t[k] - t[k - 1]);
  return step;
}

// The shortest distance over which the posterior can change much: the kernel's shortest length
// scale, or a third of a compact kernel's support (a Wendland profile falls to ~0.3 there).
double kernel_scale(const gp::Kernel& kernel, int dim) {
  double scale = std::numeric_limits<double>::infinity();
  for (int i = 0; i < dim; ++i) scale = std::min(scale, kernel.length_scale(i));
  const double support = kernel.scaled_support();
  if (std::isfinite(support)) scale *= support / 3.0;
  return scale;
}

// The points k h of [t0, t1] (and the first beyond each end, up to `length`), h the largest
// grid / 2^j within max(min_step, (t1 - t0) / steps): on the grid of the even discretisation with
// step h from the line's start, so that a refined line is a subset of the uniformly fine one, and
// the grids of the scan (step `grid`), the passes and the windows are nested: their points
// coincide exactly, and a gp::ColumnMemo solves each once.
void append_window(std::vector<double>& t, double t0, double t1, double length, double min_step, int steps,
                   double grid) {
  const double wanted = std::max(min_step, (t1 - t0) / steps);
  double h = grid;
  while (h > wanted * (1.0 + 1e-9)) h *= 0.5;
  const auto k0 = static_cast<Eigen::Index>(std::floor(t0 / h + 1e-9));
  const auto last = static_cast<Eigen::Index>(std::floor(length / h + 1e-9));
  const auto k1 = std::min(last, static_cast<Eigen::Index>(std::ceil(t1 / h - 1e-9)));
  for (Eigen::Index k = k0; k <= std::max(k1, k0 + 1) && k <= last; ++k) t.push_back(static_cast<double>(k) * h);
}

// Every window's points, sorted, without repeats; the windows get fewer steps while the total
// exceeds max_points.
Eigen::VectorXd window_points(const Windows& windows, double length, double min_step, int steps, Eigen::Index max_points,
                              double grid) {
  std::vector<double> t;
  for (;;) {
    t.clear();
    for (const auto& [t0, t1] : windows) append_window(t, t0, t1, length, min_step, steps, grid);
    std::sort(t.begin(), t.end());
    t.erase(std::unique(t.begin(), t.end(), [&](double x, double y) { return y - x <= 1e-12 * length; }), t.end());
    if (static_cast<Eigen::Index>(t.size()) <= max_points || steps == 1) break;
    steps = std::max(1, steps / 2);
  }
  return Eigen::Map<const Eigen::VectorXd>(t.data(), static_cast<Eigen::Index>(t.size()));
}

// The points at arc lengths t on the line of `like`.
DiscretisedLine on_line(const DiscretisedLine& like, const Eigen::VectorXd& t) {
  DiscretisedLine out;
  out.a = like.a;
  out.b = like.b;
  out.unit = like.unit;
  out.length = like.length;
  out.t = t;
  out.points.resize(like.a.size(), t.size());
  for (Eigen::Index k = 0; k < t.size(); ++k) out.points.col(k) = out.a + t[k] * out.unit;
  out.step = smallest_step(t);
  return out;
}

double total_length(const Windows& windows) {
  double sum = 0.0;
  for (const auto& [t0, t1] : windows) sum += t1 - t0;
  return sum;
}

struct MassWindows {
  Windows windows;
  double excluded = 0.0;  // sum of u_k over the points left out
};

// From the marginals `pred` at the points of `line`: u_k (first_contact_marginal_bounds)
// bounds P(first contact at k); the points with u_k > tolerance and their neighbours, as maximal runs.
MassWindows mass_windows(const gp::Prediction& pred, const DiscretisedLine& line, double tolerance) {
  const Eigen::Index T = line.size();
  std::vector<char> keep(static_cast<std::size_t>(T), 0);
  const Eigen::VectorXd bound = first_contact_marginal_bounds(pred.mean, pred.variance);
  for (Eigen::Index k = 0; k < T; ++k)
    if (bound(k) > tolerance)
      for (Eigen::Index j = std::max<Eigen::Index>(0, k - 1); j <= std::min(T - 1, k + 1); ++j)
        keep[static_cast<std::size_t>(j)] = 1;
  MassWindows out;
  for (Eigen::Index k = 0; k < T; ++k)
    if (!keep[static_cast<std::size_t>(k)]) out.excluded += bound(k);
  // Maximal runs of kept points (each has at least two: a kept point's neighbours).
  for (Eigen::Index k = 0; k < T;) {
    if (!keep[static_cast<std::size_t>(k)]) {
      ++k;
      continue;
    }
    Eigen::Index e = k;
    while (e + 1 < T && keep[static_cast<std::size_t>(e + 1)]) ++e;
    out.windows.emplace_back(line.t[k], line.t[e]);
    k = e + 1;
  }
  return out;
}

}  // namespace

DiscretisedLine refined_line(const gp::GaussianProcess& gp, const Workspace& workspace, const LineOfAction& line,
                             Eigen::Index points, const LineRefinementOptions& options, LineRefinement* info,
                             gp::ColumnMemo* memo) {
  if (!(options.mass_tolerance >= 0.0 && options.mass_tolerance < 1.0))
    throw usage_error("line refinement: mass_tolerance must be in [0, 1), got " + std::to_string(options.mass_tolerance));
  if (!(options.fine_mass >= options.mass_tolerance && options.fine_mass < 1.0))
    throw usage_error("line refinement: fine_mass must be in [mass_tolerance, 1), got " +
                      std::to_string(options.fine_mass));
  if (options.points_per_window < 1) throw usage_error("line refinement: points_per_window must be >= 1");
  if (options.max_points < 2) throw usage_error("line refinement: max_points must be >= 2");
  if (!std::isfinite(options.min_step)) throw usage_error("line refinement: min_step must be finite");
  LineRefinement r;
  r.refined = true;
  DiscretisedLine scan = discretise_by_count(workspace, line, points);
  const int d = workspace.dim();
  const double scale = kernel_scale(gp.kernel(), d);
  if (std::isfinite(scale) && scale > 0.0 && scan.step > 0.25 * scale) {
    const auto T = std::min<Eigen::Index>(kMaxScanPoints, static_cast<Eigen::Index>(std::ceil(scan.length / (0.25 * scale))) + 1);
    if (T > scan.size()) scan = discretise_by_count(workspace, line, T);
  }
  // The scan's points k * step exactly: the grid every later point lies on (append_window).
  scan = on_line(scan, Eigen::VectorXd::NullaryExpr(scan.size(), [&](Eigen::Index k) { return static_cast<double>(k) * scan.step; }));
  const double grid = scan.step;
  r.scan_points = scan.size();
  r.scan_step = scan.step;
  // Kept at all (u_k > mass_tolerance), and refined (u_k > fine_mass): the fine windows lie in the kept ones.
  const gp::Prediction scan_marginals = memo ? gp.predict(scan.points, *memo) : gp.predict(scan.points, false);
  const auto kept = mass_windows(scan_marginals, scan, options.mass_tolerance);
  auto level = mass_windows(scan_marginals, scan, options.fine_mass);
  r.excluded_bound = kept.excluded;
  if (kept.windows.empty()) {
    // Nothing can touch the line at the scan's resolution: the scan itself is the line.
    r.excluded_bound = 0.0;
    r.fine_step = scan.step;
    if (info) *info = r;
    return scan;
  }
  const double min_step = options.min_step > 0.0 ? options.min_step
                                                  : 1e-3 * (workspace.upper - workspace.lower).maxCoeff();
  // Each pass scans the fine windows' points and keeps the runs that can hold more than fine_mass,
  // until the step reaches min_step or the windows stop shrinking. What a pass drops stays in the
  // kept windows, at the coarse step.
  Eigen::VectorXd fine(0);
  if (!level.windows.empty()) {
    DiscretisedLine current = on_line(scan, window_points(level.windows, scan.length, min_step,
                                                          options.points_per_window, options.max_points, grid));
    for (int pass = 0; pass < kMaxPasses && smallest_step(current.t) > min_step * (1.0 + 1e-9); ++pass) {
      auto next = mass_windows(memo ? gp.predict(current.points, *memo) : gp.predict(current.points, false), current,
                               options.fine_mass);
      if (next.windows.empty() || total_length(next.windows) > 0.9 * total_length(level.windows)) break;
      level = std::move(next);
      current = on_line(scan, window_points(level.windows, scan.length, min_step, options.points_per_window,
                                            options.max_points, grid));
    }
    fine = current.t;
    r.windows = level.windows;
  }
  // The kept windows at the coarse step: the fine step times the largest power of two within the
  // scan's step, so that every point stays on the grid of the finest step.
  const double h = fine.size() > 1 ? smallest_step(fine) : scan.step;
  double coarse_step = h;
  while (2.0 * coarse_step <= scan.step * (1.0 + 1e-9)) coarse_step *= 2.0;
  r.kept_windows = kept.windows;
  r.coarse_step = coarse_step;
  std::vector<double> t(fine.data(), fine.data() + fine.size());
  for (const auto& [t0, t1] : kept.windows) append_window(t, t0, t1, scan.length, coarse_step, 1 << 30, grid);
  // Windows of different steps can put points a round-off or a sliver apart: keep one of any two
  // closer than a quarter of the finest step.
  std::sort(t.begin(), t.end());
  const double merge = 0.25 * std::min(h, min_step);
  t.erase(std::unique(t.begin(), t.end(), [&](double x, double y) { return y - x <= merge; }), t.end());
  DiscretisedLine out = on_line(scan, Eigen::Map<const Eigen::VectorXd>(t.data(), static_cast<Eigen::Index>(t.size())));
  r.fine_step = out.step;
  if (info) *info = r;
  return out;
}

}  // namespace gpis::grasp
