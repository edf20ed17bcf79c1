// Monte Carlo grasp quality over joint posterior shapes (see quality_monte_carlo.h).
#include "gpis/grasp/quality_monte_carlo.h"

#include "gpis/grasp/grasp_evaluation.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <iomanip>
#include <sstream>
#include <map>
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
    if (llt.info() != Eigen::Success) continue;
    const Eigen::VectorXd d = llt.matrixLLT().diagonal();
    if (d.minCoeff() > 0.0 && std::pow(d.maxCoeff() / d.minCoeff(), 2) <= kMaxJointCondition) {
      if (jitter_added) *jitter_added = jitter;
      return llt.matrixL();
    }
    // Too ill-conditioned: skip to the first jitter that can bound it (max L_ii^2 / the cap); the
    // last rung (1e-4) is always tried.
    const double needed = d.maxCoeff() * d.maxCoeff() / kMaxJointCondition;
    while (e < -5 && scale * std::pow(10.0, e + 1) < needed) ++e;
  }
  throw numerical_error("jittered_cholesky: the joint covariance is not positive definite (or its condition stays above 1e10) even with jitter 1e-4 x " +
                        std::to_string(scale));
}

Eigen::MatrixXd conditional_root(const Eigen::MatrixXd& S, double reference, const std::string& who, int* clipped) {
  const Eigen::Index n = S.rows();
  if (S.cols() != n) throw usage_error(who + ": the conditional covariance is not square");
  if (!S.allFinite()) throw numerical_error(who + ": the conditional covariance is not finite");
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (S + S.transpose()));
  Eigen::VectorXd lambda = es.eigenvalues();
  const double floor = -kConditionalRoundOff * std::max(reference, 0.0);
  int zeroed = 0;
  for (Eigen::Index k = 0; k < n; ++k) {
    if (lambda[k] >= 0.0) continue;
    if (lambda[k] < floor) {
      std::ostringstream text;
      text << std::setprecision(3) << who << ": the conditional covariance has an eigenvalue " << lambda[k] << " below -"
           << kConditionalRoundOff << " x the variance " << reference << " (not round-off)";
      throw numerical_error(text.str());
    }
    lambda[k] = 0.0;
    ++zeroed;
  }
  if (clipped) *clipped = zeroed;
  return es.eigenvectors() * lambda.cwiseSqrt().asDiagonal();
}

LinesJointLayout lines_joint_layout(const std::vector<DiscretisedLine>& lines, const Eigen::MatrixXd& grid,
                                    const std::vector<std::vector<Eigen::Index>>& gradient_points) {
  if (!gradient_points.empty() && gradient_points.size() != lines.size())
    throw usage_error("Monte Carlo quality: gradient_points needs one list per line");
  const Eigen::Index G = grid.cols(), d = grid.rows();
  const std::size_t m = lines.size();
  LinesJointLayout out;
  out.column.resize(m);
  out.gradient_row.resize(m);
  std::vector<std::vector<char>> has_gradient(m);
  Eigen::Index P = G;
  for (std::size_t i = 0; i < m; ++i) {
    const auto T = static_cast<std::size_t>(lines[i].size());
    out.column[i].assign(T, -1);
    out.gradient_row[i].assign(T, -1);
    has_gradient[i].assign(T, gradient_points.empty() ? 1 : 0);
    if (!gradient_points.empty())
      for (const Eigen::Index k : gradient_points[i]) {
        if (k < 0 || k >= lines[i].size()) throw usage_error("Monte Carlo quality: a gradient point is off its line");
        has_gradient[i][static_cast<std::size_t>(k)] = 1;
      }
    P += lines[i].size();
  }
  Eigen::Index next = G;
  for (char pass = 0; pass < 2; ++pass)
    for (std::size_t i = 0; i < m; ++i)
      for (std::size_t k = 0; k < has_gradient[i].size(); ++k)
        if (has_gradient[i][k] == pass) out.column[i][k] = next++;
  out.gradients_from = G;
  for (const auto& h : has_gradient) out.gradients_from += static_cast<Eigen::Index>(std::count(h.begin(), h.end(), 0));
  out.points.resize(d, P);
  if (G > 0) out.points.leftCols(G) = grid;
  for (std::size_t i = 0; i < m; ++i)
    for (std::size_t k = 0; k < out.column[i].size(); ++k) {
      const Eigen::Index c = out.column[i][k];
      out.points.col(c) = lines[i].points.col(static_cast<Eigen::Index>(k));
      if (c >= out.gradients_from) out.gradient_row[i][k] = P + (c - out.gradients_from) * d;
    }
  return out;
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
  const LinesJointLayout layout = lines_joint_layout(lines, fixed_com ? Eigen::MatrixXd(d, 0) : grid, options.gradient_points);
  const Eigen::MatrixXd& points = layout.points;
  const Eigen::Index P = points.cols(), gradients_from = layout.gradients_from;
  const auto& column = layout.column;
  const auto& gradient_row = layout.gradient_row;
  if (layout.size() > 12000)
    throw usage_error("Monte Carlo quality: the joint prediction would have " + std::to_string(layout.size()) +
                      " entries (> 12000); use a coarser centre-of-mass grid or fewer line points");
  // Joint over f at every point and grad f at the gradient points (or the one given). With the
  // draws given (shared shapes) it is needed only for a gradient outside the joint: then predicted
  // and factorised on first use.
  const Eigen::Index n = layout.size();
  const bool given = static_cast<bool>(options.draws);
  if (given && options.draws->rows() != n)
    throw usage_error("Monte Carlo quality: the given draws have " + std::to_string(options.draws->rows()) +
                      " entries, the lines' joint " + std::to_string(n));
  if (given && options.draws->cols() < 1) throw usage_error("Monte Carlo quality: no draws given");
  const bool reuse = fixed_com && options.lines_joint && options.lines_joint->mean.size() == n;
  QualityMonteCarlo mc;
  mc.joint_size = n;
  mc.shared_draws = given;
  gp::JointPrediction predicted;
  const gp::JointPrediction* joint = nullptr;
  Eigen::MatrixXd L;
  double condition = 0.0;
  const auto factorised = [&]() -> const gp::JointPrediction& {
    if (joint) return *joint;
    if (!reuse) predicted = gp.predict_joint(points, gradients_from);
    joint = reuse ? options.lines_joint.get() : &predicted;
    L = jittered_cholesky(joint->cov, &mc.jitter_added);
    // cond(L L^T) estimated from the factor's diagonal (a lower bound), for the conditionals' messages.
    condition = n > 0 && L.diagonal().minCoeff() > 0.0 ? std::pow(L.diagonal().maxCoeff() / L.diagonal().minCoeff(), 2) : 0.0;
    return *joint;
  };
  if (!given) factorised();
  // grad f at a line point outside the joint, given a draw x = mean + L z: with C = Cov(grad f, x),
  // W = C L^{-T}, it is Gaussian with mean mu_g + W z and covariance C_gg - W W^T (cached per point).
  struct Conditional {
    Eigen::VectorXd mean;
    Eigen::MatrixXd W, root;
  };
  std::map<std::pair<int, Eigen::Index>, Conditional> conditionals;
  const auto conditional = [&](int i, Eigen::Index k) -> const Conditional& {
    const auto key = std::make_pair(i, k);
    if (const auto it = conditionals.find(key); it != conditionals.end()) return it->second;
    factorised();
    Eigen::MatrixXd extended(d, P + 1);
    extended.leftCols(P) = points;
    extended.col(P) = lines[static_cast<std::size_t>(i)].points.col(k);
    const auto ej = gp.predict_joint(extended, gradients_from);  // values 0..P, then gradients
    const Eigen::Index g_new = P + 1 + (P - gradients_from) * d;
    std::vector<Eigen::Index> x_rows(static_cast<std::size_t>(n));
    for (Eigen::Index r = 0; r < n; ++r) x_rows[static_cast<std::size_t>(r)] = r < P ? r : r + 1;
    std::vector<Eigen::Index> g_rows(static_cast<std::size_t>(d));
    for (int a = 0; a < d; ++a) g_rows[static_cast<std::size_t>(a)] = g_new + a;
    const Eigen::MatrixXd C = ej.cov(g_rows, x_rows);
    Conditional c;
    c.W = L.triangularView<Eigen::Lower>().solve(C.transpose()).transpose();
    c.mean = ej.mean(g_rows);
    const Eigen::MatrixXd prior = ej.cov(g_rows, g_rows);
    int clipped = 0;
    std::ostringstream who;
    who << std::setprecision(2) << "Monte Carlo quality: the gradient given a draw (the joint's condition number ~" << condition << ")";
    c.root = conditional_root(prior - c.W * c.W.transpose(), prior.diagonal().maxCoeff(), who.str(), &clipped);
    mc.conditionals_clipped += clipped;
    return conditionals.emplace(key, std::move(c)).first->second;
  };
  std::mt19937_64 conditional_rng(options.seed ^ 0xc2b2ae3d27d4eb4full);
  const Eigen::Index N = given ? options.draws->cols() : options.samples;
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
    Eigen::MatrixXd Z, X;
    if (given) {
      X = options.draws->middleCols(s0, c);
    } else {
      Z.resize(n, c);
      for (Eigen::Index j = 0; j < c; ++j)
        for (Eigen::Index i = 0; i < n; ++i) Z(i, j) = normal(rng);
      X = L.triangularView<Eigen::Lower>() * Z;
      X.colwise() += joint->mean;
    }
    // A given draw's z = L^{-1} (x - mean), for a gradient outside the joint.
    const auto standard_normals = [&](Eigen::Index j) -> Eigen::VectorXd {
      if (!given) return Z.col(j);
      const gp::JointPrediction& jp = factorised();
      return L.triangularView<Eigen::Lower>().solve(X.col(j) - jp.mean);
    };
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
          if (X(column[static_cast<std::size_t>(i)][static_cast<std::size_t>(k)], j) <= 0.0) {
            hit = k;
            break;
          }
        if (hit < 0) {
          outcome = SampleOutcome::Miss;
          break;
        }
        const Eigen::Index row = gradient_row[static_cast<std::size_t>(i)][static_cast<std::size_t>(hit)];
        Eigen::VectorXd grad;
        if (row >= 0) {
          grad = X.block(row, j, d, 1);
        } else {
          const Conditional& cg = conditional(i, hit);
          Eigen::VectorXd e(d);
          for (int a = 0; a < d; ++a) e[a] = normal(conditional_rng);
          grad = cg.mean + cg.W * standard_normals(j) + cg.root * e;
          ++mc.gradients_conditioned;
        }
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

std::vector<DiscretisedLine> evaluation_lines(const GraspEvaluation& evaluation) {
  std::vector<DiscretisedLine> lines;
  for (const auto& l : evaluation.lines) lines.push_back(l.line);
  return lines;
}

std::vector<std::vector<Eigen::Index>> evaluation_gradient_points(const GraspEvaluation& evaluation) {
  std::vector<std::vector<Eigen::Index>> out;
  for (const auto& l : evaluation.lines) {
    if (l.missed || l.normal_support.empty()) return {};  // no contact mass to go by: every point
    out.push_back(l.normal_support);
  }
  return out;
}

QualityMonteCarlo monte_carlo_quality(const gp::GaussianProcess& gp, const GraspEvaluation& evaluation,
                                      double friction, const QualityMonteCarloOptions& options) {
  QualityMonteCarloOptions o = options;
  o.torsion = evaluation.spec.torsion;
  if (o.gradient_points.empty()) {
    o.gradient_points = evaluation_gradient_points(evaluation);
    if (!o.lines_joint && !o.gradient_points.empty()) o.lines_joint = evaluation.lines_joint;  // same layout
  }
  return monte_carlo_quality(gp, evaluation_lines(evaluation), evaluation.com.grid, friction, o);
}

}  // namespace gpis::grasp
