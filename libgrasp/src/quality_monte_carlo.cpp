// Monte Carlo grasp quality over joint posterior shapes (see quality_monte_carlo.h).
#include "gpis/grasp/quality_monte_carlo.h"

#include "gpis/grasp/grasp_evaluation.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <random>

#include "gpis/cancelled.h"
#include "gpis/error.h"

namespace gpis::grasp {

Eigen::MatrixXd jittered_cholesky(const Eigen::MatrixXd& cov, double* jitter_added) {
  const Eigen::Index n = cov.rows();
  if (cov.cols() != n) throw usage_error("jittered_cholesky: the covariance is not square");
  if (!cov.allFinite()) throw numerical_error("jittered_cholesky: the covariance is not finite");
  const double scale = n > 0 ? std::max(cov.diagonal().cwiseAbs().mean(), 1e-300) : 1.0;
  if (cov.diagonal().maxCoeff() <= 0.0) {  // zero covariance: deterministic
    if (jitter_added) *jitter_added = 0.0;
    return Eigen::MatrixXd::Zero(n, n);
  }
  for (int e = -13; e <= -4; ++e) {
    const double jitter = e == -13 ? 0.0 : scale * std::pow(10.0, e);
    Eigen::MatrixXd a = cov;
    a.diagonal().array() += jitter;
    Eigen::LLT<Eigen::MatrixXd> llt(a);
    if (llt.info() == Eigen::Success) {
      if (jitter_added) *jitter_added = jitter;
      return llt.matrixL();
    }
  }
  throw numerical_error("jittered_cholesky: the joint covariance is not positive definite even with jitter 1e-4 x " +
                        std::to_string(scale));
}

QualityMonteCarlo monte_carlo_quality(const gp::GaussianProcess& gp, const std::vector<DiscretisedLine>& lines,
                                      const Eigen::MatrixXd& grid, double friction,
                                      const QualityMonteCarloOptions& options) {
  if (lines.size() < 2) throw usage_error("Monte Carlo quality: at least 2 lines of action are needed");
  if (options.samples < 1) throw usage_error("Monte Carlo quality: --samples must be >= 1");
  if (options.histogram_bins < 1) throw usage_error("Monte Carlo quality: histogram bins must be >= 1");
  const int d = gp.data().dim;
  const bool fixed_com = options.center_of_mass.size() > 0;
  if (fixed_com && (options.center_of_mass.size() != d || !options.center_of_mass.allFinite()))
    throw usage_error("Monte Carlo quality: the fixed centre of mass must have " + std::to_string(d) + " finite coordinates");
  const Eigen::Index G = fixed_com ? 0 : grid.cols();
  if (!fixed_com && (grid.rows() != d || G < 1)) throw usage_error("Monte Carlo quality: the grid has the wrong dimension");
  const int m = static_cast<int>(lines.size());
  std::vector<Eigen::Index> offset(lines.size() + 1, G);
  for (int i = 0; i < m; ++i) offset[static_cast<std::size_t>(i + 1)] = offset[static_cast<std::size_t>(i)] + lines[static_cast<std::size_t>(i)].size();
  const Eigen::Index P = offset.back(), Tl = P - G;
  Eigen::MatrixXd points(d, P);
  if (G > 0) points.leftCols(G) = grid;
  for (int i = 0; i < m; ++i) points.middleCols(offset[static_cast<std::size_t>(i)], lines[static_cast<std::size_t>(i)].size()) = lines[static_cast<std::size_t>(i)].points;
  if (P * (d + 1) > 12000)
    throw usage_error("Monte Carlo quality: the joint prediction would have " + std::to_string(P * (d + 1)) +
                      " entries (> 12000); use a coarser centre-of-mass grid or fewer line points");
  // Joint over f at every point and grad f at the line points only (the grid's first G points).
  const auto joint = gp.predict_joint(points, G);
  const Eigen::VectorXd& mean = joint.mean;
  const Eigen::MatrixXd& cov = joint.cov;
  const Eigen::Index n = mean.size();
  QualityMonteCarlo mc;
  mc.joint_size = n;
  const Eigen::MatrixXd L = jittered_cholesky(cov, &mc.jitter_added);
  const Eigen::Index N = options.samples;
  mc.samples = N;
  mc.quality = Eigen::VectorXd::Constant(N, options.miss_quality);
  mc.outcome.assign(static_cast<std::size_t>(N), SampleOutcome::Contact);
  mc.contacts.assign(static_cast<std::size_t>(N), Eigen::MatrixXd::Zero(d, m));
  mc.normals.assign(static_cast<std::size_t>(N), Eigen::MatrixXd::Zero(d, m));
  mc.com = Eigen::MatrixXd::Zero(d, N);
  std::mt19937_64 rng(options.seed);
  std::normal_distribution<double> normal;
  long closures = 0, misses = 0, empty = 0, invalid = 0;
  for (Eigen::Index s0 = 0; s0 < N; s0 += options.chunk) {
    if (options.cancelled && options.cancelled()) throw Cancelled("monte carlo quality: cancelled");
    const Eigen::Index c = std::min(options.chunk, N - s0);
    Eigen::MatrixXd Z(n, c);
    for (Eigen::Index j = 0; j < c; ++j)
      for (Eigen::Index i = 0; i < n; ++i) Z(i, j) = normal(rng);
    Eigen::MatrixXd X = L.triangularView<Eigen::Lower>() * Z;
    X.colwise() += mean;
    for (Eigen::Index j = 0; j < c; ++j) {
      const Eigen::Index s = s0 + j;
      const auto ss = static_cast<std::size_t>(s);
      Grasp g;
      g.dim = d;
      g.friction = friction;
      g.torsion = options.torsion;
      SampleOutcome outcome = SampleOutcome::Contact;
      for (int i = 0; i < m && outcome == SampleOutcome::Contact; ++i) {
        const auto& line = lines[static_cast<std::size_t>(i)];
        Eigen::Index hit = -1;
        for (Eigen::Index k = 0; k < line.size(); ++k)
          if (X(offset[static_cast<std::size_t>(i)] + k, j) <= 0.0) {
            hit = k;
            break;
          }
        if (hit < 0) {
          outcome = SampleOutcome::Miss;
          break;
        }
        const Eigen::Index row = P + (offset[static_cast<std::size_t>(i)] + hit - G) * d;
        const Eigen::VectorXd grad = X.block(row, j, d, 1);
        if (!(grad.norm() > 0.0)) {
          outcome = SampleOutcome::Invalid;
          break;
        }
        g.contacts.push_back(line.points.col(hit));
        g.normals.push_back(-grad / grad.norm());
      }
      if (outcome == SampleOutcome::Contact && fixed_com) {
        g.center_of_mass = options.center_of_mass;
        mc.com.col(s) = g.center_of_mass;
      } else if (outcome == SampleOutcome::Contact) {
        Eigen::VectorXd z = Eigen::VectorXd::Zero(d);
        int inside = 0;
        for (Eigen::Index k = 0; k < G; ++k)
          if (X(k, j) < 0.0) {
            z += grid.col(k);
            ++inside;
          }
        if (inside == 0) {
          outcome = SampleOutcome::NoObject;
        } else {
          g.center_of_mass = z / inside;
          mc.com.col(s) = g.center_of_mass;
        }
      }
      if (outcome == SampleOutcome::Contact) {
        try {
          const auto q = ferrari_canny(g, options.quality);
          mc.quality[s] = q.quality;
          if (q.force_closure) ++closures;
          for (int i = 0; i < m; ++i) {
            mc.contacts[ss].col(i) = g.contacts[static_cast<std::size_t>(i)];
            mc.normals[ss].col(i) = g.normals[static_cast<std::size_t>(i)];
          }
        } catch (const Error&) {
          outcome = SampleOutcome::Invalid;  // e.g. two lines touching at the same point
        }
      }
      mc.outcome[ss] = outcome;
      if (outcome == SampleOutcome::Miss) ++misses;
      if (outcome == SampleOutcome::NoObject) ++empty;
      if (outcome == SampleOutcome::Invalid) ++invalid;
    }
  }
  (void)Tl;
  const double Nd = static_cast<double>(N);
  mc.mean = mc.quality.mean();
  mc.variance = N > 1 ? (mc.quality.array() - mc.mean).square().sum() / (Nd - 1) : 0.0;
  double sum = 0.0, sum2 = 0.0;
  long contacts = 0;
  for (Eigen::Index s = 0; s < N; ++s)
    if (mc.outcome[static_cast<std::size_t>(s)] == SampleOutcome::Contact) {
      sum += mc.quality[s];
      ++contacts;
    }
  if (contacts > 0) {
    mc.contact_mean = sum / static_cast<double>(contacts);
    for (Eigen::Index s = 0; s < N; ++s)
      if (mc.outcome[static_cast<std::size_t>(s)] == SampleOutcome::Contact) sum2 += std::pow(mc.quality[s] - mc.contact_mean, 2);
    mc.contact_variance = contacts > 1 ? sum2 / static_cast<double>(contacts - 1) : 0.0;
  }
  mc.p_force_closure = static_cast<double>(closures) / Nd;
  mc.p_miss = static_cast<double>(misses) / Nd;
  mc.p_no_object = static_cast<double>(empty) / Nd;
  mc.p_invalid = static_cast<double>(invalid) / Nd;
  // Histogram over all draws on [min, max] (a single value gets a unit-wide bin around it).
  double lo = mc.quality.minCoeff(), hi = mc.quality.maxCoeff();
  if (!(hi > lo)) {
    lo -= 0.5;
    hi += 0.5;
  }
  const int bins = options.histogram_bins;
  mc.histogram_edges.resize(static_cast<std::size_t>(bins + 1));
  for (int b = 0; b <= bins; ++b) mc.histogram_edges[static_cast<std::size_t>(b)] = lo + (hi - lo) * b / bins;
  mc.histogram_counts.assign(static_cast<std::size_t>(bins), 0);
  for (Eigen::Index s = 0; s < N; ++s) {
    const int b = std::clamp(static_cast<int>((mc.quality[s] - lo) / (hi - lo) * bins), 0, bins - 1);
    ++mc.histogram_counts[static_cast<std::size_t>(b)];
  }
  return mc;
}

double bound_violation_fraction(const QualityMonteCarlo& mc, double reference, double bound) {
  long contacts = 0, violations = 0;
  for (Eigen::Index s = 0; s < mc.samples; ++s)
    if (mc.outcome[static_cast<std::size_t>(s)] == SampleOutcome::Contact) {
      ++contacts;
      if (std::abs(mc.quality[s] - reference) > bound) ++violations;
    }
  return contacts > 0 ? static_cast<double>(violations) / static_cast<double>(contacts) : 0.0;
}

QualityMonteCarlo monte_carlo_quality(const gp::GaussianProcess& gp, const GraspEvaluation& evaluation,
                                      double friction, const QualityMonteCarloOptions& options) {
  std::vector<DiscretisedLine> lines;
  for (const auto& l : evaluation.lines) lines.push_back(l.line);
  QualityMonteCarloOptions o = options;
  o.torsion = evaluation.spec.torsion;
  return monte_carlo_quality(gp, lines, evaluation.com.grid, friction, o);
}

}  // namespace gpis::grasp
