#include "gpis/grasp/first_contact_normals.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "conditional_line_pass.h"
#include "gpis/error.h"
#include "gpis/grasp/mvn_cdf.h"
#include "gpis/solvers/blas_threads.h"
#include "normal_mixture.h"
#include "parallel_blocks.h"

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
  return detail::normal_mixture(
      gradients.contact.probability, bins,
      [&](Eigen::Index k) -> bool { return gradients.defined[static_cast<std::size_t>(k)]; },
      [&](Eigen::Index k) -> const GaussianVector& { return gradients.gradient[static_cast<std::size_t>(k)]; },
      true);
}

namespace {
constexpr double kPiNormals = 3.14159265358979323846;

// Splits an interval of s by the bin boundaries that n(s) = -(c + d s) / |c + d s| crosses.
class ArcBinner {
 public:
  explicit ArcBinner(const DirectionBins& bins) : bins_(bins) {
    const int nphi = bins.dim == 2 ? bins.n_angle : bins.n_azimuth;
    for (int e = 0; e < nphi; ++e) {  // edges phi_e = -pi + 2 pi e / nphi (DirectionBins::bin_of)
      const double phi = -kPiNormals + 2.0 * kPiNormals * e / nphi;
      edge_x_.push_back(std::cos(phi));
      edge_y_.push_back(std::sin(phi));
    }
    if (bins.dim == 3)
      for (int i = 1; i < bins.n_polar; ++i) polar_.push_back(-1.0 + 2.0 * i / bins.n_polar);
  }

  // Adds `mass` (the probability of s in (lo, hi)), split over the bins n(s) visits in
  // proportion to the Gaussian measure of each piece, to hist; mass * n(midpoint) to mean.
  void add(const double* c, const double* d, double lo, double hi, double mass,
           const detail::ConditionalLinePass& pass, double* hist, double* mean, int& zero_pieces) {
    const int dim = bins_.dim;
    cuts_.clear();
    auto keep = [&](double t) {
      if (t > lo && t < hi) cuts_.push_back(t);
    };
    for (std::size_t e = 0; e < edge_x_.size(); ++e) {  // the plane through the z axis and edge e
      const double ux = edge_x_[e], uy = edge_y_[e];
      const double cc = c[0] * uy - c[1] * ux, cd = d[0] * uy - d[1] * ux;
      if (cd != 0.0) keep(-cc / cd);
    }
    if (dim == 3) {
      const double cxy = c[0] * c[0] + c[1] * c[1], dxy = d[0] * d[0] + d[1] * d[1], cdxy = c[0] * d[0] + c[1] * d[1];
      for (const double z : polar_) {  // n_z = z:  (1 - z^2) g_z^2 - z^2 |g_xy|^2 = 0 (and the mirror root)
        const double w = 1.0 - z * z, z2 = z * z;
        const double A2 = w * d[2] * d[2] - z2 * dxy, A1 = 2.0 * (w * c[2] * d[2] - z2 * cdxy),
                     A0 = w * c[2] * c[2] - z2 * cxy;
        if (A2 == 0.0) {
          if (A1 != 0.0) keep(-A0 / A1);
          continue;
        }
        const double disc = A1 * A1 - 4.0 * A2 * A0;
        if (disc < 0.0) continue;
        const double q = -0.5 * (A1 + std::copysign(std::sqrt(disc), A1));
        keep(q / A2);
        if (q != 0.0) keep(A0 / q);
      }
    }
    double dd = 0.0, cdot = 0.0;
    for (int i = 0; i < dim; ++i) dd += d[i] * d[i], cdot += c[i] * d[i];
    if (dd > 0.0) keep(-cdot / dd);  // where |g| is smallest (the gradient may vanish there)
    std::sort(cuts_.begin(), cuts_.end());
    pieces_.clear();
    double total = 0.0, x = lo;
    for (std::size_t i = 0; i <= cuts_.size(); ++i) {
      const double y = i < cuts_.size() ? cuts_[i] : hi;
      const double p = pass.interval(x, y);
      const double rep = std::isfinite(x) ? (std::isfinite(y) ? 0.5 * (x + y) : x + 1.0)
                                          : (std::isfinite(y) ? y - 1.0 : 0.0);
      pieces_.push_back({rep, p});
      total += p;
      x = y;
    }
    // Round-off can leave a vanishing interval with a positive mass: one piece then.
    if (!(total > 0.0)) {
      pieces_.assign(1, {pieces_[pieces_.size() / 2].rep, 1.0});
      total = 1.0;
    }
    const double scale = mass / total;
    double n[3];
    for (const Piece& piece : pieces_) {
      if (!(piece.mass > 0.0)) continue;
      double norm2 = 0.0;
      for (int i = 0; i < dim; ++i) {
        n[i] = -(c[i] + d[i] * piece.rep);
        norm2 += n[i] * n[i];
      }
      if (!(norm2 > 0.0) || !std::isfinite(norm2)) {
        ++zero_pieces;
        continue;
      }
      const Eigen::Index b = bins_.bin_of(n);
      const double m = scale * piece.mass, inv = 1.0 / std::sqrt(norm2);
      hist[b] += m;
      for (int i = 0; i < dim; ++i) mean[b * dim + i] += m * n[i] * inv;
    }
  }

 private:
  struct Piece {
    double rep, mass;
  };
  const DirectionBins& bins_;
  std::vector<double> edge_x_, edge_y_, polar_, cuts_;
  std::vector<Piece> pieces_;
};
}  // namespace

FirstContactNormals conditional_first_contact_normals(const gp::JointPrediction& joint,
                                                      const DirectionBins& bins,
                                                      const ContactOptions& options) {
  if (!joint.with_gradient) throw usage_error("first-contact normals: joint has no gradients");
  bins.validate();
  if (bins.dim != joint.dim)
    throw usage_error("first-contact normals: bins are " + std::to_string(bins.dim) + "-D, the joint " +
                      std::to_string(joint.dim) + "-D");
  if (options.shifts < 2 || options.points_per_shift < 1)
    throw usage_error("first-contact normals: need shifts >= 2 and points_per_shift >= 1");
  Eigen::VectorXd m;
  Eigen::MatrixXd S;
  split_values(joint, m, S);  // size checks
  if (!joint.mean.allFinite() || !joint.cov.allFinite())
    throw usage_error("first-contact normals: joint mean or covariance not finite");
  const Eigen::Index T = joint.T, nb = bins.size();
  const int dim = joint.dim, M = options.shifts;
  const int threads = detail::resolve_threads(options.threads, "first-contact normals");
  const solvers::BlasThreads serial_blas(1);
  const JointFactor F = factor_joint(joint, options.factor_floor);
  const detail::RotatedLineFactor R = detail::rotate_line_factor(F, T);
  const detail::ConditionalLinePass pass(R, M, options.seed);
  const std::int64_t N = R.lattice_dim() > 0 ? options.points_per_shift : 1;  // rank <= 1: exact in one point
  Eigen::MatrixXd first_sum = Eigen::MatrixXd::Zero(T, M), hist = Eigen::MatrixXd::Zero(nb, M),
                  mean_sum = Eigen::MatrixXd::Zero(dim * nb, M);
  Eigen::RowVectorXd miss_sum = Eigen::RowVectorXd::Zero(M);
  std::vector<int> zero(static_cast<std::size_t>(M), 0);
  detail::for_blocks(M, 1, threads, [&](Eigen::Index s, Eigen::Index, Eigen::Index) {
    ArcBinner binner(bins);
    double c[3], d[3];
    double* h = hist.col(s).data();
    double* mu = mean_sum.col(s).data();
    int& z = zero[static_cast<std::size_t>(s)];
    pass.run(static_cast<int>(s), 1, N, first_sum.col(s).data(), miss_sum(s),
             [&](const double* w, Eigen::Index k, double lo, double hi, double mass) {
               for (int i = 0; i < dim; ++i) {
                 const Eigen::Index row = T + k * dim + i;
                 c[i] = pass.row_value(row, w);
                 d[i] = R.b(row);
               }
               binner.add(c, d, lo, hi, mass, pass, h, mu, z);
             });
  });
  FirstContactNormals out;
  ContactDistribution& contact = out.contact;
  detail::summarise_shifts(first_sum / static_cast<double>(N), miss_sum / static_cast<double>(N), contact);
  contact.probability = contact.probability.cwiseMax(0.0);
  contact.points_per_shift = N;
  contact.shifts = M;
  contact.factor_rank = F.rank;
  contact.covariance_error = F.residual_variance;
  contact.starts_inside_likely = contact.probability(0) > 0.5;
  for (const int z : zero) out.zero_gradient_pieces += z;
  NormalDistribution& nd = out.normals;
  nd.bins = bins;
  const double binned = hist.sum();
  if (!(binned > 0.0)) throw usage_error("normal distribution: all contact weights are zero (no contact)");
  nd.probability = hist.rowwise().sum() / binned;
  nd.bin_mean = Eigen::Map<const Eigen::MatrixXd>(Eigen::VectorXd(mean_sum.rowwise().sum() / binned).data(), dim, nb);
  nd.quadrature_total = 1.0;
  // Per-shift ratio estimates for the standard errors.
  Eigen::MatrixXd per_shift(nb, M);
  for (int s = 0; s < M; ++s) {
    const double t = hist.col(s).sum();
    per_shift.col(s) = t > 0.0 ? Eigen::VectorXd(hist.col(s) / t) : nd.probability;
  }
  const Eigen::MatrixXd centred = per_shift.colwise() - per_shift.rowwise().mean();
  out.normal_std_error = (centred.rowwise().squaredNorm() / (static_cast<double>(M) * (M - 1))).cwiseSqrt();
  return out;
}

}  // namespace gpis::grasp
