#include "gpis/grasp/first_contact_normals.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "gpis/error.h"
#include "gpis/grasp/mvn_cdf.h"

namespace gpis::grasp {

namespace {
inline double draw_above(double alpha, double upper_mass, double w) {
  double y = alpha > 0.0 ? -normal_quantile(upper_mass * (1.0 - w))
                         : normal_quantile((1.0 - upper_mass) + w * upper_mass);
  if (!(y >= alpha)) y = alpha;
  if (!std::isfinite(y)) y = std::isfinite(alpha) ? alpha + 1.0 : 0.0;
  return y;
}
}  // namespace

FirstContactGradients first_contact_gradients(const gp::JointPrediction& joint,
                                              const ContactOptions& options) {
  if (!joint.with_gradient) throw usage_error("first-contact gradients: joint has no gradients");
  Eigen::VectorXd m;
  Eigen::MatrixXd S;
  split_values(joint, m, S);
  if (options.shifts < 2 || options.points_per_shift < 1)
    throw usage_error("first-contact gradients: need shifts >= 2 and points_per_shift >= 1");
  if (!joint.mean.allFinite() || !joint.cov.allFinite())
    throw usage_error("first-contact gradients: joint mean or covariance not finite");
  const Eigen::Index T = m.size();
  const int dim = joint.dim;
  const double jitter = options.jitter * S.diagonal().maxCoeff();
  Eigen::MatrixXd Sj = S;
  Sj.diagonal().array() += jitter;
  const SemidefiniteCholesky chol = semidefinite_cholesky(Sj, options.singular_tolerance);
  const Eigen::MatrixXd& L = chol.L;

  // C_k (dim x (k+1)): Cov(g_k, f_{0..k}) L_{0..k}^{-T}; deterministic columns 0.
  // Solve row-wise by forward substitution on the semidefinite factor.
  std::vector<Eigen::MatrixXd> C(static_cast<std::size_t>(T));
  std::vector<Eigen::MatrixXd> resid(static_cast<std::size_t>(T));
  for (Eigen::Index k = 0; k < T; ++k) {
    const Eigen::Index g0 = T + k * dim;
    Eigen::MatrixXd Ck = Eigen::MatrixXd::Zero(dim, k + 1);
    for (Eigen::Index j = 0; j <= k; ++j) {
      if (chol.deterministic[static_cast<std::size_t>(j)]) continue;
      for (int i = 0; i < dim; ++i) {
        const double r = joint.cov(g0 + i, j) - Ck.row(i).head(j).dot(L.row(j).head(j));
        Ck(i, j) = r / L(j, j);
      }
    }
    Eigen::MatrixXd R = joint.cov.block(g0, g0, dim, dim) - Ck * Ck.transpose();
    R = 0.5 * (R + R.transpose());
    resid[static_cast<std::size_t>(k)] = R;
    C[static_cast<std::size_t>(k)] = Ck;
  }

  const int M = options.shifts;
  const std::int64_t N = options.points_per_shift;
  const RichtmyerLattice lattice(static_cast<int>(T));
  const Eigen::VectorXd& z = lattice.generator();
  std::mt19937_64 rng(options.seed);
  Eigen::MatrixXd first_s = Eigen::MatrixXd::Zero(T, M), prefix_s = Eigen::MatrixXd::Zero(T, M);
  Eigen::VectorXd W = Eigen::VectorXd::Zero(T);
  Eigen::MatrixXd S1 = Eigen::MatrixXd::Zero(dim, T);
  std::vector<Eigen::MatrixXd> S2(static_cast<std::size_t>(T), Eigen::MatrixXd::Zero(dim, dim));
  Eigen::VectorXd y(T), shift(T), mg(dim);
  for (int s = 0; s < M; ++s) {
    for (Eigen::Index k = 0; k < T; ++k) shift(k) = uniform_from_bits(rng());
    for (std::int64_t p = 1; p <= N; ++p) {
      double prod = 1.0;
      for (Eigen::Index k = 0; k < T && prod > 0.0; ++k) {
        const double cond = L.row(k).head(k).dot(y.head(k));
        const Eigen::MatrixXd& Ck = C[static_cast<std::size_t>(k)];
        mg = joint.mean.segment(T + k * dim, dim) + Ck.leftCols(k) * y.head(k);
        double contact, ey = 0.0, vy = 0.0;
        if (chol.deterministic[static_cast<std::size_t>(k)]) {
          contact = (m(k) + cond > 0.0) ? 0.0 : 1.0;
          y(k) = 0.0;
        } else {
          const double alpha = -(m(k) + cond) / L(k, k);  // f_k > 0 <=> y_k > alpha
          const double upper = normal_cdf(-alpha);
          contact = 1.0 - upper;  // P(y_k < alpha)
          if (contact > 0.0) {    // truncated-normal moments of y_k < alpha
            const double lam = normal_pdf(alpha) / contact;
            ey = -lam;
            vy = std::max(0.0, 1.0 - alpha * lam - lam * lam);
          }
          double x = static_cast<double>(p) * z(k) + shift(k);
          x -= std::floor(x);
          y(k) = upper > 0.0 ? draw_above(alpha, upper, std::abs(2.0 * x - 1.0)) : 0.0;
          const double w = prod * contact;
          first_s(k, s) += w;
          if (w > 0.0) {
            const Eigen::VectorXd ck = Ck.col(k);
            const Eigen::VectorXd mk = mg + ck * ey;
            W(k) += w;
            S1.col(k) += w * mk;
            S2[static_cast<std::size_t>(k)] += w * (mk * mk.transpose() + vy * ck * ck.transpose());
          }
          prod *= upper;
          prefix_s(k, s) += prod;
          continue;
        }
        const double w = prod * contact;
        first_s(k, s) += w;
        if (w > 0.0) {
          W(k) += w;
          S1.col(k) += w * mg;
          S2[static_cast<std::size_t>(k)] += w * mg * mg.transpose();
        }
        prod *= 1.0 - contact;
        prefix_s(k, s) += prod;
      }
    }
  }
  FirstContactGradients out;
  ContactDistribution& c = out.contact;
  first_s /= static_cast<double>(N);
  prefix_s /= static_cast<double>(N);
  c.probability = first_s.rowwise().mean().cwiseMax(0.0);
  c.prefix = prefix_s.rowwise().mean();
  const Eigen::MatrixXd centred = first_s.colwise() - first_s.rowwise().mean();
  c.std_error = (centred.rowwise().squaredNorm() / (static_cast<double>(M) * (M - 1))).cwiseSqrt();
  c.p_miss = c.prefix(T - 1);
  const Eigen::RowVectorXd miss = prefix_s.row(T - 1);
  c.p_miss_std_error =
      std::sqrt((miss.array() - c.p_miss).square().sum() / (static_cast<double>(M) * (M - 1)));
  c.deterministic_steps = static_cast<int>(T) - chol.rank;
  c.degenerate = chol.rank == 0;
  c.jitter_added = jitter;
  c.points_per_shift = N;
  c.shifts = M;
  c.starts_inside_likely = c.probability(0) > 0.5;
  out.gradient.resize(static_cast<std::size_t>(T));
  out.defined.assign(static_cast<std::size_t>(T), false);
  for (Eigen::Index k = 0; k < T; ++k) {
    GaussianVector& g = out.gradient[static_cast<std::size_t>(k)];
    if (!(W(k) > 0.0)) {
      g.mean = joint.mean.segment(T + k * dim, dim);
      g.cov = joint.cov.block(T + k * dim, T + k * dim, dim, dim);
      continue;
    }
    g.mean = S1.col(k) / W(k);
    // Var g = E_path[Var(g | path)] + Var_path(E[g | path]); the residual part is path-independent.
    const Eigen::MatrixXd cov = resid[static_cast<std::size_t>(k)] +
                                S2[static_cast<std::size_t>(k)] / W(k) - g.mean * g.mean.transpose();
    g.cov = 0.5 * (cov + cov.transpose());
    out.defined[static_cast<std::size_t>(k)] = g.mean.allFinite() && g.cov.allFinite();
  }
  return out;
}

NormalDistribution first_contact_normal_distribution(const FirstContactGradients& gradients,
                                                     const DirectionBins& bins) {
  bins.validate();
  const Eigen::VectorXd& w = gradients.contact.probability;
  const double wsum = w.sum();
  if (!(wsum > 0.0)) throw usage_error("normal distribution: all contact weights are zero (no contact)");
  NormalDistribution out;
  out.bins = bins;
  out.probability = Eigen::VectorXd::Zero(bins.size());
  out.bin_mean = Eigen::MatrixXd::Zero(bins.dim, bins.size());
  double used = 0.0;
  for (Eigen::Index k = 0; k < w.size(); ++k) {
    const double wk = w(k) / wsum;
    if (wk <= 1e-12 || !gradients.defined[static_cast<std::size_t>(k)]) {
      if (w(k) > 0.0) ++out.zero_weight_points;
      continue;
    }
    const NormalDistribution d = inward_normal_distribution(gradients.gradient[static_cast<std::size_t>(k)], bins);
    out.probability += wk * d.probability;  // eq. 13
    out.bin_mean += wk * d.bin_mean;
    out.quadrature_total += wk * d.quadrature_total;
    out.point_masses += d.point_masses;
    used += wk;
  }
  if (!(used > 0.0)) throw numerical_error("normal distribution: no usable contact point");
  out.probability /= used;
  out.bin_mean /= used;
  out.quadrature_total /= used;
  return out;
}

}  // namespace gpis::grasp
