// One grasp on a fitted GPIS: distributions, eq. 14, Q(ḡ), b, b_loc (see grasp_evaluation.h).
#include "gpis/grasp/grasp_evaluation.h"

#include <algorithm>
#include <exception>
#include <cmath>
#include <numeric>
#include <random>

#include "gpis/cancelled.h"
#include "gpis/error.h"
#include "gpis/grasp/center_of_mass.h"
#include "gpis/solvers/blas_threads.h"
#include "parallel_blocks.h"
#include "gpis/grasp/mvn_cdf.h"
#include "gpis/grasp/quality_monte_carlo.h"

namespace gpis::grasp {
namespace {

constexpr double kPi = 3.14159265358979323846;

// P(f < 0) for f ~ N(mu, var); the indicator mu < 0 at zero variance.
double inside_probability(double mu, double var) {
  if (!(var > 0.0)) return mu < 0.0 ? 1.0 : 0.0;
  return normal_cdf(-mu / std::sqrt(var));
}

// Quantile of a discrete distribution of values (weights sum to 1) at probability p.
double discrete_quantile(std::vector<std::pair<double, double>> value_weight, double p) {
  std::sort(value_weight.begin(), value_weight.end());
  double acc = 0.0;
  for (const auto& [v, w] : value_weight) {
    acc += w;
    if (acc >= p - 1e-15) return v;
  }
  return value_weight.empty() ? 0.0 : value_weight.back().first;
}

Eigen::Vector2d rotate(const Eigen::Vector2d& v, double angle) {
  const double c = std::cos(angle), s = std::sin(angle);
  return {c * v.x() - s * v.y(), s * v.x() + c * v.y()};
}

}  // namespace

double CenterOfMass::radius(double probability) const {
  if (sampled_distance.empty()) return 0.0;
  const double p = std::clamp(probability, 0.0, 1.0);
  const auto n = sampled_distance.size();
  const auto idx = std::min(n - 1, static_cast<std::size_t>(std::ceil(p * static_cast<double>(n))) - (p > 0 ? 1 : 0));
  return sampled_distance[idx];
}

Eigen::Index points_per_line(const GraspSpec& spec, const EvaluationOptions& options) {
  if (spec.points_per_line > 0) return spec.points_per_line;
  if (options.points_per_line > 0) return options.points_per_line;
  double longest = 0.0, cell = 0.0;
  for (const auto& l : spec.lines) longest = std::max(longest, exit_distance(spec.workspace, l));
  for (int i = 0; i < spec.dim(); ++i)
    cell = std::max(cell, (spec.workspace.upper[i] - spec.workspace.lower[i]) / (options.com_resolution - 1));
  return std::clamp<Eigen::Index>(static_cast<Eigen::Index>(std::ceil(longest / (0.5 * cell))) + 1, 2, 400);
}

CenterOfMass expected_center_of_mass(const gp::GaussianProcess& gp, const Workspace& workspace,
                                     const EvaluationOptions& options) {
  workspace.validate();
  if (options.com_resolution < 2 || options.com_resolution > (workspace.dim() == 2 ? 400 : 60))
    throw usage_error("centre of mass: grid resolution " + std::to_string(options.com_resolution) + " is out of range");
  // Eq. 14 is center_of_mass.h's, on the nodes of the grid (both faces of the box included);
  // the joint prediction is made only when the spread is sampled.
  CenterOfMass com;
  const int d = workspace.dim();
  const Eigen::VectorXi counts = Eigen::VectorXi::Constant(d, options.com_resolution);
  const WorkspaceGrid grid = workspace_grid(workspace, counts, GridPoints::Nodes);
  const Eigen::Index G = grid.points.cols();
  const bool sample = options.com_samples > 0 && G <= options.max_com_sample_grid;
  gp::JointPrediction joint;
  FieldCenterOfMass field;
  if (sample) {
    joint = gp.predict_joint(grid.points, false);
    field = center_of_mass_from_field(grid.points, joint.mean, joint.cov.diagonal().cwiseMax(0.0), grid.cell_measure);
  } else {
    CenterOfMassOptions field_options;
    field_options.resolution_per_axis = counts;
    field_options.points = GridPoints::Nodes;
    field = expected_center_of_mass(gp, workspace, field_options);
  }
  com.grid = std::move(field.cells);
  com.occupancy = std::move(field.inside_probability);
  com.expected_area = com.occupancy.sum();
  if (field.degenerate || !(com.expected_area > 1e-12))
    throw numerical_error("centre of mass (eq. 14): no grid point is likely inside the object (sum of P(f < 0) = " +
                          std::to_string(com.expected_area) + "); is there an object in the workspace?");
  com.mean = std::move(field.mean);
  const Eigen::VectorXd& mu = joint.mean;
  const auto at = gp.predict(com.mean, false);
  com.inside_probability = inside_probability(at.mean[0], at.variance[0]);
  com.outside_likely = com.inside_probability < 0.5;
  if (sample) {
    const Eigen::MatrixXd L = jittered_cholesky(joint.cov, &com.jitter_added);
    std::mt19937_64 rng(options.seed ^ 0x9e3779b97f4a7c15ull);
    std::normal_distribution<double> normal;
    const Eigen::Index chunk = 250;
    double total = 0.0;
    int used = 0;
    for (Eigen::Index s0 = 0; s0 < options.com_samples; s0 += chunk) {
      const Eigen::Index n = std::min<Eigen::Index>(chunk, options.com_samples - s0);
      Eigen::MatrixXd Z(G, n);
      for (Eigen::Index j = 0; j < n; ++j)
        for (Eigen::Index i = 0; i < G; ++i) Z(i, j) = normal(rng);
      Eigen::MatrixXd F = L.triangularView<Eigen::Lower>() * Z;
      F.colwise() += mu;
      for (Eigen::Index j = 0; j < n; ++j) {
        Eigen::VectorXd z = Eigen::VectorXd::Zero(d);
        int inside = 0;
        for (Eigen::Index i = 0; i < G; ++i)
          if (F(i, j) < 0.0) {
            z += com.grid.col(i);
            ++inside;
          }
        if (inside == 0) {
          ++com.empty_samples;
          continue;
        }
        const double dist = (z / inside - com.mean).norm();
        com.sampled_distance.push_back(dist);
        total += dist;
        ++used;
      }
    }
    std::sort(com.sampled_distance.begin(), com.sampled_distance.end());
    com.expected_deviation = used > 0 ? total / used : 0.0;
  }
  return com;
}

bool refines_lines(const GraspSpec& spec, const EvaluationOptions& options) {
  switch (options.refinement.mode) {
    case LineRefinementOptions::Mode::On: return true;
    case LineRefinementOptions::Mode::Off: return false;
    case LineRefinementOptions::Mode::Auto: break;
  }
  return spec.dim() == 3 && spec.points_per_line == 0 && options.points_per_line == 0;
}

std::vector<Eigen::Index> normal_support(const Eigen::VectorXd& weights, double left_out, double* dropped) {
  if (!(left_out >= 0.0 && left_out < 1.0)) throw usage_error("normal support: left_out must be in [0, 1)");
  std::vector<Eigen::Index> order(static_cast<std::size_t>(weights.size()));
  std::iota(order.begin(), order.end(), Eigen::Index{0});
  std::stable_sort(order.begin(), order.end(), [&](Eigen::Index a, Eigen::Index b) { return weights[a] < weights[b]; });
  const double budget = left_out * weights.sum();
  double sum = 0.0;
  std::size_t first_kept = 0;
  while (first_kept < order.size() && sum + weights[order[first_kept]] <= budget) sum += weights[order[first_kept++]];
  std::vector<Eigen::Index> kept(order.begin() + static_cast<std::ptrdiff_t>(first_kept), order.end());
  std::sort(kept.begin(), kept.end());
  if (dropped) *dropped = sum;
  return kept;
}

namespace {

// A line up to its normals: the discretisation, eq. 9 from f's joint alone (the contact
// distribution needs no gradients), c̄, and the normal support.
LineEvaluation line_contact(const gp::GaussianProcess& gp, const Workspace& workspace, const LineOfAction& line,
                            Eigen::Index points, const EvaluationOptions& options, bool refine, gp::ColumnMemo& memo) {
  LineEvaluation e;
  e.line = refine ? refined_line(gp, workspace, line, points, options.refinement, &e.refinement, &memo)
                  : discretise_by_count(workspace, line, points);
  e.contact = first_contact_distribution(gp.predict_joint(e.line.points, e.line.size(), memo), options.contact);
  // A bin the estimator did not reach holds a share of an upper bound (contact_distribution.h): no
  // reason to call the line a contact, or to predict the gradient there for eq. 13.
  const Eigen::VectorXd resolved = e.contact.resolved_probability();
  e.missed = !(resolved.sum() > 1e-12);
  if (e.missed) return e;
  e.contact_parameters = contact_parameters(e.line.points, e.contact.probability, e.contact.p_miss);
  e.normal_model = workspace.dim() == 2 ? options.normal_model_2d : options.normal_model_3d;
  e.normal_support = normal_support(resolved, kNormalWeightLeftOut, &e.normal_weight_left_out);
  if (e.normal_model == NormalModel::FirstCrossing) {
    // The first crossing at k depends on every point before it: the prefix up to the last kept point.
    const Eigen::Index last = e.normal_support.back();
    e.normal_support.resize(static_cast<std::size_t>(last + 1));
    std::iota(e.normal_support.begin(), e.normal_support.end(), Eigen::Index{0});
    e.normal_weight_left_out = resolved.tail(resolved.size() - last - 1).sum();
  }
  e.normal_points = static_cast<Eigen::Index>(e.normal_support.size());
  return e;
}

// The line's normals (e.normal_model) from the (f, grad f) joint at the normal support's points
// (their order): the first-crossing pass over that prefix of the line, or eq. 13.
void line_normals(LineEvaluation& e, const gp::JointPrediction& joint, const EvaluationOptions& options, int dim) {
  DirectionBins bins = options.bins;
  bins.dim = dim;  // the bin counts come from the options, the sphere from the data
  if (e.normal_model == NormalModel::FirstCrossing) {
    const FirstContactNormals pass =
        conditional_first_contact_normals(joint, bins, options.normal_pass, NormalIntegration::Automatic, NoContact::Report);
    e.normal_pass = normal_pass_report(pass);
    if (pass.reached) {
      e.normals = pass.normals;
    } else {
      // A contact too rare for the pass's budget (it carries little of a grasp): eq. 13, reported.
      e.normal_model = NormalModel::OnZeroValue;
    }
  }
  if (e.normal_model != NormalModel::FirstCrossing)
    e.normals = marginal_normal_distribution(joint, e.contact.probability(e.normal_support), bins,
                                             e.normal_model == NormalModel::OnZeroValue
                                                 ? GradientConditioning::OnZeroValue
                                                 : GradientConditioning::Unconditioned);
  try {
    e.normal_parameters = normal_parameters(e.normals);
  } catch (const Error&) {
    e.normal_undefined = true;
  }
}

// The rows of line i's support points in a lines_joint_layout joint, as a joint of their own.
gp::JointPrediction support_joint(const gp::JointPrediction& joint, const LinesJointLayout& layout, std::size_t i,
                                  const std::vector<Eigen::Index>& support, int dim) {
  std::vector<Eigen::Index> rows;
  for (const Eigen::Index k : support) rows.push_back(layout.column[i][static_cast<std::size_t>(k)]);
  for (const Eigen::Index k : support)
    for (int a = 0; a < dim; ++a) rows.push_back(layout.gradient_row[i][static_cast<std::size_t>(k)] + a);
  gp::JointPrediction out;
  out.dim = dim;
  out.T = static_cast<Eigen::Index>(support.size());
  out.with_gradient = true;
  out.gradients_from = 0;
  out.mean = joint.mean(rows);
  out.cov = joint.cov(rows, rows);
  return out;
}

}  // namespace

LineEvaluation evaluate_line(const gp::GaussianProcess& gp, const Workspace& workspace, const LineOfAction& line,
                             Eigen::Index points, const EvaluationOptions& options, bool refine) {
  // The refinement passes, the joint of f and the normals' (f, grad f) share their whitened
  // columns (gp::ColumnMemo): each point's f column is solved once.
  gp::ColumnMemo memo;
  LineEvaluation e = line_contact(gp, workspace, line, points, options, refine, memo);
  if (e.missed) return e;
  // Eq. 13 needs (f, grad f) point by point, weighted by the contact mass: predicted jointly at
  // the points that carry it (a refined line's tail past the object carries ~0).
  line_normals(e, gp.predict_joint(e.line.points(Eigen::all, e.normal_support), 0, memo), options, workspace.dim());
  return e;
}

namespace {

// b_loc in 3-D (see grasp_evaluation.h): per contact the arc length t_i in its two-sided interval,
// the normal within the cone of half-angle psi_i about n̄_i (one-sided quantile of the bins'
// farthest directions, angle(n̄, centre_b) + angular_radius(b), over the pass's resolved bins:
// NormalDistribution::resolved_probability), parametrised by two tangent
// angles (alpha_i, beta_i) in the box [-psi_i, psi_i]^2 (which holds the cone), and z in the ball
// of radius rho; tail mass delta / (2m + 1) per block. Q as in 2-D: the larger of the
// linearisation and the region search (corners x 7 COM points, then random interior points).
LocalBound local_bound_3d(const Grasp& expected, const std::vector<LineEvaluation>& lines, const CenterOfMass& com,
                          const EvaluationOptions& options, double tail) {
  LocalBound lb;
  const int m = expected.num_contacts();
  lb.confidence = options.confidence;
  std::vector<Eigen::Vector3d> e1(static_cast<std::size_t>(m)), e2(static_cast<std::size_t>(m));
  for (int i = 0; i < m; ++i) {
    const auto si = static_cast<std::size_t>(i);
    const auto& e = lines[si];
    const Eigen::VectorXd pc = e.contact.conditional_on_contact();
    std::vector<std::pair<double, double>> tw;
    for (Eigen::Index k = 0; k < pc.size(); ++k) tw.emplace_back(e.line.t[k], pc[k]);
    lb.t_mean.push_back((expected.contacts[si] - e.line.a).dot(e.line.unit));
    lb.t_low.push_back(std::min(discrete_quantile(tw, 0.5 * tail), lb.t_mean.back()));
    lb.t_high.push_back(std::max(discrete_quantile(tw, 1.0 - 0.5 * tail), lb.t_mean.back()));
    const Eigen::Vector3d nbar = expected.normals[si];
    std::vector<std::pair<double, double>> aw;
    const Eigen::VectorXd pn = e.normals.resolved_probability();
    for (Eigen::Index b = 0; b < pn.size(); ++b) {
      if (pn[b] <= 0.0) continue;
      const double to_centre = std::acos(std::clamp(nbar.dot(e.normals.bins.centre(b)), -1.0, 1.0));
      aw.emplace_back(to_centre + e.normals.bins.angular_radius(b), pn[b]);
    }
    const double psi = std::min(kPi, discrete_quantile(aw, 1.0 - tail));
    lb.angle_low.push_back(-psi);
    lb.angle_high.push_back(psi);
    // A tangent frame at n̄.
    const Eigen::Vector3d helper = std::abs(nbar.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
    e1[si] = nbar.cross(helper).normalized();
    e2[si] = nbar.cross(e1[si]);
  }
  lb.com_radius = com.radius(1.0 - tail);

  // Q of θ = (t_1, alpha_1, beta_1, ..., t_m, alpha_m, beta_m) and z.
  auto quality = [&](const std::vector<double>& theta, const Eigen::Vector3d& z, bool* ok) {
    Grasp g = expected;
    for (int i = 0; i < m; ++i) {
      const auto si = static_cast<std::size_t>(i);
      const auto& e = lines[si];
      g.contacts[si] = e.line.a + theta[3 * si] * e.line.unit;
      const double a = theta[3 * si + 1], b = theta[3 * si + 2], psi = std::hypot(a, b);
      const Eigen::Vector3d nbar = expected.normals[si];
      g.normals[si] = psi > 0.0 ? Eigen::Vector3d(std::cos(psi) * nbar + std::sin(psi) * (a * e1[si] + b * e2[si]) / psi)
                                : nbar;
    }
    g.center_of_mass = z;
    try {
      *ok = true;
      return ferrari_canny(g, options.quality).quality;
    } catch (const Error&) {
      *ok = false;  // coincident contacts inside the region: skipped
      return 0.0;
    }
  };
  const int params = 3 * m;
  std::vector<double> theta0(static_cast<std::size_t>(params), 0.0);
  for (int i = 0; i < m; ++i) theta0[static_cast<std::size_t>(3 * i)] = lb.t_mean[static_cast<std::size_t>(i)];
  const Eigen::Vector3d z0 = expected.center_of_mass;
  bool ok = true;
  const double q0 = quality(theta0, z0, &ok);

  lb.gradient = Eigen::VectorXd::Zero(params + 3);
  const double h = 1e-6 * (1.0 + z0.norm());
  for (int j = 0; j < params + 3; ++j) {
    auto tp = theta0, tm = theta0;
    Eigen::Vector3d zp = z0, zm = z0;
    if (j < params) {
      tp[static_cast<std::size_t>(j)] += h;
      tm[static_cast<std::size_t>(j)] -= h;
    } else {
      zp[j - params] += h;
      zm[j - params] -= h;
    }
    bool a = true, b = true;
    const double qp = quality(tp, zp, &a), qm = quality(tm, zm, &b);
    if (a && b) lb.gradient[j] = (qp - qm) / (2 * h);
  }
  double linear = 0.0;
  for (int i = 0; i < m; ++i) {
    const auto si = static_cast<std::size_t>(i);
    linear += std::abs(lb.gradient[3 * i]) * std::max(lb.t_high[si] - lb.t_mean[si], lb.t_mean[si] - lb.t_low[si]);
    linear += (std::abs(lb.gradient[3 * i + 1]) + std::abs(lb.gradient[3 * i + 2])) * lb.angle_high[si];
  }
  linear += lb.gradient.tail(3).norm() * lb.com_radius;
  lb.linearised = linear;

  double worst = 0.0, worst_drop = 0.0;
  auto consider = [&](const std::vector<double>& theta, const Eigen::Vector3d& z) {
    bool good = true;
    const double q = quality(theta, z, &good);
    if (good) {
      worst = std::max(worst, std::abs(q - q0));
      worst_drop = std::max(worst_drop, q0 - q);
    }
  };
  auto corner_value = [&](int j, bool high) {
    const auto si = static_cast<std::size_t>(j / 3);
    if (j % 3 == 0) return high ? lb.t_high[si] : lb.t_low[si];
    return high ? lb.angle_high[si] : lb.angle_low[si];
  };
  std::vector<Eigen::Vector3d> ball{z0};
  if (lb.com_radius > 0.0)
    for (int k = 0; k < 3; ++k)
      for (double sign : {-1.0, 1.0}) ball.push_back(z0 + sign * lb.com_radius * Eigen::Vector3d::Unit(k));
  std::mt19937_64 rng(options.seed ^ 0x5bd1e995ull);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  const long corners = params <= 8 ? (1L << params) : 256;
  for (long c = 0; c < corners; ++c) {
    std::vector<double> theta(static_cast<std::size_t>(params));
    for (int j = 0; j < params; ++j)
      theta[static_cast<std::size_t>(j)] = corner_value(j, params <= 8 ? ((c >> j) & 1) != 0 : uniform(rng) < 0.5);
    for (const auto& z : ball) consider(theta, z);
  }
  std::normal_distribution<double> normal;
  for (int s = 0; s < options.local_samples; ++s) {
    std::vector<double> theta(static_cast<std::size_t>(params));
    for (int j = 0; j < params; ++j) {
      const double lo = corner_value(j, false), hi = corner_value(j, true);
      theta[static_cast<std::size_t>(j)] = lo + (hi - lo) * uniform(rng);
    }
    // A uniform point of the ball: a normal direction, radius rho u^(1/3).
    Eigen::Vector3d dir(normal(rng), normal(rng), normal(rng));
    const double r = lb.com_radius * std::cbrt(uniform(rng));
    consider(theta, dir.norm() > 0.0 ? Eigen::Vector3d(z0 + r * dir.normalized()) : z0);
  }
  lb.sampled = worst;
  lb.bound = std::max(lb.linearised, lb.sampled);
  lb.lower_bound = std::max(lb.linearised, worst_drop);
  lb.available = ok;
  if (!ok) lb.reason = "the expected grasp is invalid";
  return lb;
}

}  // namespace

LocalBound local_bound(const Grasp& expected, const std::vector<LineEvaluation>& lines, const CenterOfMass& com,
                       const EvaluationOptions& options) {
  LocalBound lb;
  const int m = expected.num_contacts();
  if (static_cast<int>(lines.size()) != m) throw usage_error("local bound: one line evaluation per contact is needed");
  const double delta = 1.0 - options.confidence;
  if (!(delta > 0.0 && delta < 1.0)) throw usage_error("local bound: confidence must be in (0, 1)");
  if (expected.dim == 3)
    return local_bound_3d(expected, lines, com, options, delta / (2 * m + (com.sampled_distance.empty() ? 0 : 1)));
  const int blocks = 2 * m + (com.sampled_distance.empty() ? 0 : 1);
  const double tail = delta / blocks;  // union bound over the parameter blocks
  lb.confidence = options.confidence;
  const double half_bin = kPi / options.bins.n_angle;
  for (int i = 0; i < m; ++i) {
    const auto& e = lines[static_cast<std::size_t>(i)];
    const Eigen::VectorXd pc = e.contact.conditional_on_contact();
    std::vector<std::pair<double, double>> tw;
    for (Eigen::Index k = 0; k < pc.size(); ++k) tw.emplace_back(e.line.t[k], pc[k]);
    lb.t_low.push_back(discrete_quantile(tw, 0.5 * tail));
    lb.t_high.push_back(discrete_quantile(tw, 1.0 - 0.5 * tail));
    lb.t_mean.push_back((expected.contacts[static_cast<std::size_t>(i)] - e.line.a).dot(e.line.unit));
    const Eigen::Vector2d nbar = expected.normals[static_cast<std::size_t>(i)];
    std::vector<std::pair<double, double>> aw;
    const Eigen::VectorXd pn = e.normals.resolved_probability();
    for (Eigen::Index b = 0; b < pn.size(); ++b) {
      if (pn[b] <= 0.0) continue;
      Eigen::Vector2d dir = e.normals.bin_mean.col(b);
      if (dir.norm() == 0.0) dir = e.normals.bins.centre(b);
      aw.emplace_back(std::atan2(nbar.x() * dir.y() - nbar.y() * dir.x(), nbar.dot(dir)), pn[b]);
    }
    lb.angle_low.push_back(std::min(0.0, discrete_quantile(aw, 0.5 * tail)) - half_bin);
    lb.angle_high.push_back(std::max(0.0, discrete_quantile(aw, 1.0 - 0.5 * tail)) + half_bin);
    lb.t_low.back() = std::min(lb.t_low.back(), lb.t_mean.back());
    lb.t_high.back() = std::max(lb.t_high.back(), lb.t_mean.back());
  }
  lb.com_radius = com.radius(1.0 - tail);

  // Q as a function of the parameters θ = (t_1, φ_1, ..., t_m, φ_m) and z.
  auto quality = [&](const std::vector<double>& theta, const Eigen::Vector2d& z, bool* ok) {
    Grasp g = expected;
    for (int i = 0; i < m; ++i) {
      const auto& e = lines[static_cast<std::size_t>(i)];
      g.contacts[static_cast<std::size_t>(i)] = e.line.a + theta[static_cast<std::size_t>(2 * i)] * e.line.unit;
      g.normals[static_cast<std::size_t>(i)] =
          rotate(expected.normals[static_cast<std::size_t>(i)], theta[static_cast<std::size_t>(2 * i + 1)]);
    }
    g.center_of_mass = z;
    try {
      *ok = true;
      return ferrari_canny(g, options.quality).quality;
    } catch (const Error&) {
      *ok = false;  // coincident contacts inside the region: skipped
      return 0.0;
    }
  };
  std::vector<double> theta0(static_cast<std::size_t>(2 * m));
  for (int i = 0; i < m; ++i) theta0[static_cast<std::size_t>(2 * i)] = lb.t_mean[static_cast<std::size_t>(i)];
  const Eigen::Vector2d z0 = expected.center_of_mass;
  bool ok = true;
  const double q0 = quality(theta0, z0, &ok);

  // Linearisation: central differences of the exact 2-D quality (the active facet's distance).
  lb.gradient = Eigen::VectorXd::Zero(2 * m + 2);
  const double h = 1e-6 * (1.0 + z0.norm());
  for (int j = 0; j < 2 * m + 2; ++j) {
    auto tp = theta0, tm = theta0;
    Eigen::Vector2d zp = z0, zm = z0;
    if (j < 2 * m) {
      tp[static_cast<std::size_t>(j)] += h;
      tm[static_cast<std::size_t>(j)] -= h;
    } else {
      zp[j - 2 * m] += h;
      zm[j - 2 * m] -= h;
    }
    bool a = true, b = true;
    const double qp = quality(tp, zp, &a), qm = quality(tm, zm, &b);
    if (a && b) lb.gradient[j] = (qp - qm) / (2 * h);
  }
  double linear = 0.0;
  for (int i = 0; i < m; ++i) {
    const auto si = static_cast<std::size_t>(i);
    linear += std::abs(lb.gradient[2 * i]) * std::max(lb.t_high[si] - lb.t_mean[si], lb.t_mean[si] - lb.t_low[si]);
    linear += std::abs(lb.gradient[2 * i + 1]) * std::max(lb.angle_high[si], -lb.angle_low[si]);
  }
  linear += lb.gradient.tail(2).norm() * lb.com_radius;
  lb.linearised = linear;

  // Region search: corners x COM circle, then random interior points.
  double worst = 0.0, worst_drop = 0.0;
  auto consider = [&](const std::vector<double>& theta, const Eigen::Vector2d& z) {
    bool good = true;
    const double q = quality(theta, z, &good);
    if (good) {
      worst = std::max(worst, std::abs(q - q0));
      worst_drop = std::max(worst_drop, q0 - q);
    }
  };
  const int params = 2 * m;
  const int circle = lb.com_radius > 0 ? 8 : 1;
  std::mt19937_64 rng(options.seed ^ 0x5bd1e995ull);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  auto corner_value = [&](int j, bool high) {
    const auto si = static_cast<std::size_t>(j / 2);
    if (j % 2 == 0) return high ? lb.t_high[si] : lb.t_low[si];
    return high ? lb.angle_high[si] : lb.angle_low[si];
  };
  const long corners = params <= 8 ? (1L << params) : 256;
  for (long c = 0; c < corners; ++c) {
    std::vector<double> theta(static_cast<std::size_t>(params));
    for (int j = 0; j < params; ++j) {
      const bool high = params <= 8 ? ((c >> j) & 1) != 0 : uniform(rng) < 0.5;
      theta[static_cast<std::size_t>(j)] = corner_value(j, high);
    }
    for (int k = 0; k < circle; ++k) {
      const double a = 2 * kPi * k / circle;
      consider(theta, z0 + lb.com_radius * Eigen::Vector2d(std::cos(a), std::sin(a)));
    }
  }
  for (int s = 0; s < options.local_samples; ++s) {
    std::vector<double> theta(static_cast<std::size_t>(params));
    for (int j = 0; j < params; ++j) {
      const double lo = corner_value(j, false), hi = corner_value(j, true);
      theta[static_cast<std::size_t>(j)] = lo + (hi - lo) * uniform(rng);
    }
    const double r = lb.com_radius * std::sqrt(uniform(rng)), a = 2 * kPi * uniform(rng);
    consider(theta, z0 + r * Eigen::Vector2d(std::cos(a), std::sin(a)));
  }
  lb.sampled = worst;
  lb.bound = std::max(lb.linearised, lb.sampled);
  lb.lower_bound = std::max(lb.linearised, worst_drop);
  lb.available = ok;
  if (!ok) lb.reason = "the expected grasp is invalid";
  return lb;
}

GraspEvaluation evaluate_grasp(const gp::GaussianProcess& gp, const GraspSpec& spec, const EvaluationOptions& options,
                               const CenterOfMass* com) {
  spec.validate();
  if (spec.dim() != gp.data().dim)
    throw usage_error("grasp: the grasp is " + std::to_string(spec.dim()) + "-D but the GPIS is " +
                      std::to_string(gp.data().dim) + "-D");
  const auto poll = [&] {
    if (options.cancelled && options.cancelled()) throw Cancelled("grasp evaluation: cancelled");
  };
  GraspEvaluation ev;
  ev.spec = spec;
  poll();
  ev.com = com ? *com : expected_center_of_mass(gp, spec.workspace, options);
  const Eigen::Index T = points_per_line(spec, options);
  const bool refine = refines_lines(spec, options);
  // The lines are independent (eqs. 9 and 13 per line): each on its own thread when there are
  // threads to spare, BLAS on one thread each so that they do not multiply; each owns its result.
  const auto n_lines = static_cast<Eigen::Index>(spec.lines.size());
  const int threads = static_cast<int>(
      std::min<Eigen::Index>(n_lines, detail::resolve_threads(options.threads, "grasp evaluation: threads")));
  ev.lines.resize(spec.lines.size());
  std::vector<std::exception_ptr> failed(spec.lines.size());
  std::vector<gp::ColumnMemo> memos(options.keep_lines_joint ? spec.lines.size() : 0);
  {
    const solvers::BlasThreads serial_blas(threads > 1 ? 1 : 0);
    detail::for_blocks(n_lines, 1, threads, [&](Eigen::Index, Eigen::Index i, Eigen::Index) {
      const auto u = static_cast<std::size_t>(i);
      const solvers::OpenMpThreads serial_openmp(threads > 1 ? 1 : 0);  // no OpenMP teams within the line threads
      try {
        poll();
        ev.lines[u] = options.keep_lines_joint ? line_contact(gp, spec.workspace, spec.lines[u], T, options, refine, memos[u])
                                               : evaluate_line(gp, spec.workspace, spec.lines[u], T, options, refine);
      } catch (...) {
        failed[u] = std::current_exception();
      }
    });
  }
  for (const auto& f : failed)
    if (f) std::rethrow_exception(f);
  if (options.keep_lines_joint &&
      std::none_of(ev.lines.begin(), ev.lines.end(), [](const LineEvaluation& e) { return e.missed; })) {
    poll();
    std::vector<DiscretisedLine> lines;
    std::vector<std::vector<Eigen::Index>> supports;
    for (const auto& e : ev.lines) {
      lines.push_back(e.line);
      supports.push_back(e.normal_support);
    }
    const int d = spec.dim();
    const LinesJointLayout layout = lines_joint_layout(lines, Eigen::MatrixXd(d, 0), supports);
    // The lines' f columns are the ones their contact distributions solved.
    for (std::size_t i = 1; i < memos.size(); ++i) memos[0].merge(std::move(memos[i]));
    auto joint = std::make_shared<gp::JointPrediction>(gp.predict_joint(layout.points, layout.gradients_from, memos[0]));
    for (std::size_t i = 0; i < ev.lines.size(); ++i)
      line_normals(ev.lines[i], support_joint(*joint, layout, i, ev.lines[i].normal_support, d), options, d);
    ev.lines_joint = std::move(joint);
  }
  for (const auto& e : ev.lines) {
    ev.p_miss_max = std::max(ev.p_miss_max, e.contact.p_miss);
    ev.p_miss_union += e.contact.p_miss;
  }
  ev.p_miss_union = std::min(1.0, ev.p_miss_union);
  ev.expected_quality = options.miss_quality;
  ev.lower_quality = ev.local_lower_quality = options.miss_quality;
  ev.status = "ok";
  for (std::size_t i = 0; i < ev.lines.size(); ++i) {
    if (ev.lines[i].missed) {
      ev.status = "line " + std::to_string(i) + " misses the object (P(miss) = 1): no expected grasp";
      return ev;
    }
    if (ev.lines[i].normal_undefined) {
      ev.status = "line " + std::to_string(i) + ": the mean normal is undefined (E[n] = 0)";
      return ev;
    }
  }
  ev.expected.dim = spec.dim();
  ev.expected.friction = spec.friction;
  ev.expected.torsion = spec.torsion;
  ev.expected.center_of_mass = ev.com.mean;
  for (const auto& e : ev.lines) {
    ev.expected.contacts.push_back(e.contact_parameters.mean);
    ev.expected.normals.push_back(e.normal_parameters.mean_direction);
    ev.deviations.push_back({e.contact_parameters.expected_deviation + ev.com.expected_deviation,
                             e.normal_parameters.expected_deviation});
  }
  try {
    ev.expected.validate();
  } catch (const Error& err) {
    ev.status = std::string("the expected grasp is invalid: ") + err.what();
    return ev;
  }
  poll();
  LipschitzBoundOptions lo;
  lo.quality = options.quality;
  ev.lipschitz = lipschitz_bound(ev.expected, ev.deviations, lo);
  lo.form = ContactBoundForm::PaperEq22;
  ev.lipschitz_paper = lipschitz_bound(ev.expected, ev.deviations, lo);
  ev.expected_valid = true;
  ev.expected_quality = ev.lipschitz.expected_quality.quality;
  ev.lower_quality = ev.lipschitz.lower_quality;
  ev.local = local_bound(ev.expected, ev.lines, ev.com, options);
  ev.local_lower_quality = ev.local.available ? ev.expected_quality - ev.local.bound : ev.lower_quality;
  return ev;
}

}  // namespace gpis::grasp
