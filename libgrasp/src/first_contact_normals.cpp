#include "gpis/grasp/first_contact_normals.h"

#include <Eigen/Eigenvalues>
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
// 2-D: the angle-bin masses of x / |x| for x ~ N(m, S), by one of three routes.
//  * Rank one (the smaller eigenvalue of S <= 1e-6 of the larger: the usual case, since f along
//    a densely sampled line fixes the derivative along it): x = m + t e, t ~ N(0, sigma^2), and
//    each bin's mass is the Phi-measure of the piece of t whose angle lies in it (sweep). The
//    neglected spread is <= 1e-3 of sigma and symmetric: bin masses move at second order in it.
//  * Regular S = L L^T: the whitened y = L^-1 x ~ N(nu, I), nu = L^-1 m, and L^-1 maps the
//    edge rays to rays in the same cyclic order, so a bin is the wedge between two whitened edge
//    angles, where the angle of y has the offset-normal density (r = |nu|, D = theta - angle(nu),
//    u = r cos D)  p(theta) = e^{-r^2/2} / (2 pi) + u Phi(u) phi(r sin D),  integrated by
//    composite 4-point Gauss-Legendre (whitened_mass).
//  * S = 0: the bivariate normal orthant of each wedge (degenerate: indicators), the bin between
//    the edge angles alpha < beta being {a.x > 0, b.x > 0}, a = (-sin alpha, cos alpha),
//    b = (sin beta, -cos beta).
constexpr double kGaussNode[4] = {0.0694318442029737, 0.3300094782075719, 0.6699905217924281,
                                  0.9305681557970263};  // 4-point Gauss-Legendre on [0, 1]
constexpr double kGaussWeight[4] = {0.1739274225687269, 0.3260725774312731, 0.3260725774312731,
                                    0.1739274225687269};

class WedgeBinner {
 public:
  // One line point's gradient covariance S = {Sxx, Sxy, Syy}, whitened once for every node.
  struct Whitened {
    double S[3] = {0.0, 0.0, 0.0};
    bool regular = false;         // S positive definite (else the orthant route)
    double l11 = 0.0, l21 = 0.0, l22 = 0.0;
    std::vector<double> psi;      // n + 1 whitened edge angles, increasing, spanning 2 pi
    std::vector<double> edge;     // their cos and sin at [2 e], [2 e + 1]: angles less theta by angle addition
    // Per bin b, cos and sin of its 4 Gauss-Legendre node angles (one piece), at [8 b + 2 j],
    // [8 b + 2 j + 1]: whitened_mass turns them by the mean's angle without libm.
    std::vector<double> node;
    // Rank one (the smaller eigenvalue <= 1e-6 of the larger, as along a densely sampled line,
    // whose own direction's derivative f determines): x = m + t e, t ~ N(0, sigma^2).
    bool rank_one = false;
    double e[2] = {0.0, 0.0}, sigma = 0.0;
  };

  explicit WedgeBinner(const DirectionBins& bins)
      : bins_(bins), n_(bins.n_angle), width_(2.0 * kPiNormals / n_), tail_(NormalTailTable::instance()) {
    for (int e = 0; e <= n_; ++e) {  // edges phi_e = -pi + e width (DirectionBins::bin_of)
      const double phi = -kPiNormals + width_ * e;
      cos_.push_back(std::cos(phi));
      sin_.push_back(std::sin(phi));
      if (e < n_) {
        centre_cos_.push_back(std::cos(phi + 0.5 * width_));
        centre_sin_.push_back(std::sin(phi + 0.5 * width_));
      }
    }
    mass_.assign(static_cast<std::size_t>(n_), 0.0);
  }

  Whitened whiten(double sxx, double sxy, double syy) const {
    Whitened w;
    w.S[0] = sxx;
    w.S[1] = sxy;
    w.S[2] = syy;
    const double tr = sxx + syy;
    if (!(tr > 0.0)) return w;
    const double half_gap = std::sqrt(0.25 * (sxx - syy) * (sxx - syy) + sxy * sxy);
    const double large = 0.5 * tr + half_gap, small = 0.5 * tr - half_gap;
    if (small <= 1e-6 * large) {
      w.rank_one = true;
      w.sigma = std::sqrt(large);
      // The eigenvector of the larger eigenvalue: (sxy, large - sxx) or (large - syy, sxy).
      double ex = sxy, ey = large - sxx;
      if (std::abs(large - syy) > std::abs(ey)) ex = large - syy, ey = sxy;
      const double len = std::hypot(ex, ey);
      if (len > 0.0) w.e[0] = ex / len, w.e[1] = ey / len;
      else w.e[0] = 1.0;  // isotropic to round-off cannot be rank one; kept for safety
      return w;
    }
    if (!(sxx > 1e-12 * tr)) return w;
    w.l11 = std::sqrt(sxx);
    w.l21 = sxy / w.l11;
    const double rest = syy - w.l21 * w.l21;
    if (!(rest > 1e-12 * tr)) return w;
    w.l22 = std::sqrt(rest);
    w.regular = true;
    for (int e = 0; e <= n_; ++e) {
      const double y1 = cos_[static_cast<std::size_t>(e)] / w.l11;
      const double y2 = (sin_[static_cast<std::size_t>(e)] - w.l21 * y1) / w.l22;
      double a = std::atan2(y2, y1);
      while (e > 0 && a < w.psi.back()) a += 2.0 * kPiNormals;  // unwrap: det L > 0 keeps the order
      w.psi.push_back(a);
      const double len = std::hypot(y1, y2);
      w.edge.push_back(y1 / len);
      w.edge.push_back(y2 / len);
    }
    w.node.resize(static_cast<std::size_t>(8 * n_));
    for (int b = 0; b < n_; ++b) {
      const double a = w.psi[static_cast<std::size_t>(b)], h = w.psi[static_cast<std::size_t>(b + 1)] - a;
      for (int j = 0; j < 4; ++j) {
        w.node[static_cast<std::size_t>(8 * b + 2 * j)] = std::cos(a + h * kGaussNode[j]);
        w.node[static_cast<std::size_t>(8 * b + 2 * j + 1)] = std::sin(a + h * kGaussNode[j]);
      }
    }
    return w;
  }

  // Adds weight x the bin masses of x ~ N(m, S) to hist, and to mean weight x mass x the unit
  // vector at the bin's mean angle (estimated: see below). Bins are visited outwards from m's
  // bin until all but 1e-10 of the mass is found. False when m = 0 and S = 0 (no direction).
  bool add(const double* m, const Whitened& wk, double weight, double* hist, double* mean) {
    const double* S = wk.S;
    const double mm = m[0] * m[0] + m[1] * m[1], scale = mm + S[0] + S[2];
    if (!(scale > 0.0) || !std::isfinite(scale)) return false;
    double r = 0.0, theta = 0.0;
    MeanAngle nu;
    if (wk.regular) {
      const double n1 = m[0] / wk.l11, n2 = (m[1] - wk.l21 * n1) / wk.l22;
      r = std::hypot(n1, n2);
      theta = std::atan2(n2, n1);
      nu = {r, theta, r > 0.0 ? n1 / r : 1.0, r > 0.0 ? n2 / r : 0.0};
    }
    auto bin_mass = [&](int b) { return wk.regular ? whitened_mass(b, nu, wk) : orthant_mass(b, m, S, scale); };
    int left = 0, right = 0;
    if (wk.rank_one && !sweep(m, wk, left, right)) return false;
    const int b0 = mm > 0.0 ? static_cast<int>(bins_.bin_of(m)) : 0;
    if (!wk.rank_one) left = b0 - 1, right = b0 + 1;
    int visited = 1;
    double total = wk.rank_one ? 1.0 : (mass_[static_cast<std::size_t>(b0)] = bin_mass(b0));
    double last_left = total, last_right = total;
    while (total < 1.0 - 1e-10 && visited < n_) {
      const bool go_right = last_right >= last_left;
      const int b = wrap(go_right ? right++ : left--);
      const double p = bin_mass(b);
      mass_[static_cast<std::size_t>(b)] = p;
      (go_right ? last_right : last_left) = p;
      total += p;
      ++visited;
    }
    // The mean direction within a bin: the mean of a density linear across the bin, its edge
    // values from the neighbours' masses (second order in the bin width); or, when the angular
    // spread sqrt(max eig S) / |m| is below 1/8 of a bin, m's own angle clamped to the bin.
    const double tr = S[0] + S[2], det = S[0] * S[2] - S[1] * S[1];
    const double eig_max = 0.5 * tr + std::sqrt(std::max(0.0, 0.25 * tr * tr - det));
    const bool concentrated = mm > 0.0 && eig_max < mm * (width_ / 8.0) * (width_ / 8.0);
    const double angle_m = std::atan2(m[1], m[0]);
    for (int i = left + 1; i < right; ++i) {
      const int b = wrap(i);
      const double p = mass_[static_cast<std::size_t>(b)];
      if (!(p > 0.0)) continue;
      const double centre = -kPiNormals + width_ * (b + 0.5);
      double delta;
      if (concentrated) {
        delta = angle_m - centre;  // in (-2 pi, 2 pi): one turn off at most, subtracted exactly
        if (delta > kPiNormals) delta -= 2.0 * kPiNormals;
        else if (delta < -kPiNormals) delta += 2.0 * kPiNormals;
        delta = std::min(std::max(delta, -0.5 * width_), 0.5 * width_);
      } else {
        const double before = i - 1 > left ? mass_[static_cast<std::size_t>(wrap(i - 1))] : 0.0;
        const double after = i + 1 < right ? mass_[static_cast<std::size_t>(wrap(i + 1))] : 0.0;
        const double pa = p + before, pb = p + after;  // twice the edge densities, in mass per bin
        delta = width_ * (pb - pa) / (6.0 * (pa + pb));
      }
      // The unit vector at centre + delta, turned from the centre's (|delta| <= half a bin).
      double cd, sd;
      if (width_ <= 0.2) {  // Taylor to delta^9 / 9!: below 3e-17 for |delta| <= 0.1
        const double d2 = delta * delta;
        cd = 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0)));
        sd = delta * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0 * (1.0 - d2 / 72.0))));
      } else {
        cd = std::cos(delta);
        sd = std::sin(delta);
      }
      const double cc = centre_cos_[static_cast<std::size_t>(b)], sc = centre_sin_[static_cast<std::size_t>(b)];
      const double wp = weight * p;
      hist[b] += wp;
      mean[2 * b] += wp * (cc * cd - sc * sd);
      mean[2 * b + 1] += wp * (sc * cd + cc * sd);
    }
    return true;
  }

 private:
  int wrap(int b) const { return ((b % n_) + n_) % n_; }

  // Rank one: as t runs over the line the angle of x = m + t e sweeps monotonically from -e to
  // e through m's side, crossing each edge ray r on the way once, at t = -(r x m) / (r x e); each
  // bin's mass is the Phi-measure of its piece of t. The bins visited are (left, right) unwrapped.
  bool sweep(const double* m, const Whitened& wk, int& left, int& right) {
    const double ex = wk.e[0], ey = wk.e[1], sigma = wk.sigma;
    const double m_perp = ex * m[1] - ey * m[0];  // e x m
    // d angle / dt = (x x e) / |x|^2 = (m x e) / |x|^2 = -m_perp / |x|^2.
    const int step = m_perp > 0.0 ? -1 : 1;
    // The sweep leaves -e and approaches e from the side it runs on: the bins just inside (an
    // edge exactly at +-e, as on an axis-parallel line, belongs to the bin beyond the sweep).
    const double tiny = 1e-9 * step;
    const double leave[2] = {-ex + tiny * ey, -ey - tiny * ex}, approach[2] = {ex + tiny * ey, ey - tiny * ex};
    const int first = static_cast<int>(bins_.bin_of(leave)), last = static_cast<int>(bins_.bin_of(approach));
    if (!(sigma > 0.0) || m_perp == 0.0) {
      // x stays on the line through 0 and e (or at m): at most the two bins of e and -e.
      const double along = ex * m[0] + ey * m[1];
      const double p_e = sigma > 0.0 ? tail_.upper(-along / sigma) : (along > 0.0 ? 1.0 : 0.0);
      if (!(sigma > 0.0) && along == 0.0) return false;
      std::fill(mass_.begin(), mass_.end(), 0.0);
      mass_[static_cast<std::size_t>(last)] += p_e;
      mass_[static_cast<std::size_t>(first)] += 1.0 - p_e;
      left = std::min(first, last) - 1;
      right = std::max(first, last) + 1;
      if (right - left > n_ + 1) right = left + n_ + 1;
      return true;
    }
    int b = first, count = 0;
    double q_prev = 1.0, t_prev = -INFINITY;
    while (b != last && count < n_) {
      const int edge = step > 0 ? b + 1 : b;  // the edge the sweep leaves bin b by
      const double rx = cos_[static_cast<std::size_t>(edge)], ry = sin_[static_cast<std::size_t>(edge)];
      const double denom = rx * ey - ry * ex;
      double t = denom != 0.0 ? -(rx * m[1] - ry * m[0]) / denom : t_prev;
      if (!(t >= t_prev)) t = t_prev;
      const double q = tail_.upper(t / sigma);
      mass_[static_cast<std::size_t>(b)] = std::max(0.0, q_prev - q);
      q_prev = q;
      t_prev = t;
      b = wrap(b + step);
      ++count;
    }
    mass_[static_cast<std::size_t>(last)] = q_prev;
    if (step > 0) {
      left = first - 1;
      right = first + count + 1;
    } else {
      left = first - count - 1;
      right = first + 1;
    }
    return true;
  }

  // The whitened mean nu = L^-1 m: |nu|, its angle, and that angle's cos and sin.
  struct MeanAngle {
    double r = 0.0, theta = 0.0, c = 1.0, s = 0.0;
  };

  double whitened_mass(int b, const MeanAngle& nu, const Whitened& wk) const {
    const double r = nu.r, theta = nu.theta;
    const double h = wk.psi[static_cast<std::size_t>(b + 1)] - wk.psi[static_cast<std::size_t>(b)];
    if (r <= 8.5) {  // p is smooth on the angular scale 1 / r: pieces of width <= 1 / (2 r)
      const int pieces = std::max(1, static_cast<int>(std::ceil(2.0 * r * h)));
      const double flat = std::exp(-0.5 * r * r) / (2.0 * kPiNormals);
      double sum = 0.0;
      if (pieces == 1) {  // the usual case: the nodes' angles less theta by angle addition
        const double* node = wk.node.data() + 8 * b;
        for (int j = 0; j < 4; ++j) {
          const double c = node[2 * j], sn = node[2 * j + 1];
          const double u = r * (c * nu.c + sn * nu.s), v = r * (sn * nu.c - c * nu.s);
          sum += kGaussWeight[j] * (flat + u * (1.0 - tail_.upper(u)) * normal_pdf(v));
        }
        return std::max(0.0, sum * h);
      }
      // The node at D1 + step (i + x_j), D1 = psi_b - theta: (cos, sin) of D1 from the edge's by
      // angle addition, of step x_j once, and turned by step from piece to piece.
      const double step = h / pieces;
      const double ce = wk.edge[static_cast<std::size_t>(2 * b)], se = wk.edge[static_cast<std::size_t>(2 * b + 1)];
      double c1 = ce * nu.c + se * nu.s, s1 = se * nu.c - ce * nu.s;  // D1 at the piece's start
      const double cs = std::cos(step), ss = std::sin(step);
      double cx[4], sx[4];
      for (int j = 0; j < 4; ++j) {
        cx[j] = std::cos(step * kGaussNode[j]);
        sx[j] = std::sin(step * kGaussNode[j]);
      }
      for (int i = 0; i < pieces; ++i) {
        for (int j = 0; j < 4; ++j) {
          const double u = r * (c1 * cx[j] - s1 * sx[j]), v = r * (s1 * cx[j] + c1 * sx[j]);
          sum += kGaussWeight[j] * (flat + u * (1.0 - tail_.upper(u)) * normal_pdf(v));
        }
        const double c_next = c1 * cs - s1 * ss;
        s1 = s1 * cs + c1 * ss;
        c1 = c_next;
      }
      return std::max(0.0, sum * step);
    }
    if (h < 0.5 * kPiNormals) {  // both edges well inside the front half: Phi(u) = 1 (see below)
      const double* e1 = wk.edge.data() + 2 * b;
      const double cos1 = e1[0] * nu.c + e1[1] * nu.s, sin1 = e1[1] * nu.c - e1[0] * nu.s;
      const double cos2 = e1[2] * nu.c + e1[3] * nu.s, sin2 = e1[3] * nu.c - e1[2] * nu.s;
      if (r * cos1 >= 8.0 && r * cos2 >= 8.0) {
        const double ta = std::max(-8.5, r * sin1), tc = std::min(8.5, r * sin2);
        return tc > ta ? tail_.upper(ta) - tail_.upper(tc) : 0.0;
      }
    }
    const double d1 = std::remainder(wk.psi[static_cast<std::size_t>(b)] - theta, 2.0 * kPiNormals), d2 = d1 + h;
    // r > 8.5: the mass with |D| > pi / 2 is below e^{-r^2/2} < 1e-15; on |D| < pi / 2 the
    // substitution t = r sin D turns p dD into phi(t) Phi(sqrt(r^2 - t^2)) dt (the flat term,
    // < 1e-16, dropped), smooth on |t| <= 8.5 < r where all but 2e-17 of phi's mass lies.
    double sum = 0.0;
    for (const double shift : {0.0, 2.0 * kPiNormals}) {  // the front, and its copy one turn on
      const double a = std::max(d1, shift - 0.5 * kPiNormals), c = std::min(d2, shift + 0.5 * kPiNormals);
      if (!(c > a)) continue;
      const double ta = std::max(-8.5, r * std::sin(a - shift)), tc = std::min(8.5, r * std::sin(c - shift));
      if (!(tc > ta)) continue;
      if (r * std::cos(a - shift) >= 8.0 && r * std::cos(c - shift) >= 8.0) {  // Phi(u) = 1 to 6e-16
        sum += tail_.upper(ta) - tail_.upper(tc);
        continue;
      }
      const int pieces = std::max(1, static_cast<int>(std::ceil(2.0 * (tc - ta))));
      const double step = (tc - ta) / pieces;
      double part = 0.0;
      for (int i = 0; i < pieces; ++i)
        for (int j = 0; j < 4; ++j) {
          const double t = ta + step * (i + kGaussNode[j]);
          part += kGaussWeight[j] * normal_pdf(t) * (1.0 - tail_.upper(std::sqrt(std::max(0.0, r * r - t * t))));
        }
      sum += part * step;
    }
    return std::max(0.0, sum);
  }

  double orthant_mass(int b, const double* m, const double* S, double scale) const {
    const double ax = -sin_[static_cast<std::size_t>(b)], ay = cos_[static_cast<std::size_t>(b)];
    const double bx = sin_[static_cast<std::size_t>(b + 1)], by = -cos_[static_cast<std::size_t>(b + 1)];
    const double mu = ax * m[0] + ay * m[1], mv = bx * m[0] + by * m[1];
    const double vu = ax * ax * S[0] + 2.0 * ax * ay * S[1] + ay * ay * S[2];
    const double vv = bx * bx * S[0] + 2.0 * bx * by * S[1] + by * by * S[2];
    const double tiny = 1e-24 * scale;  // below: that projection is deterministic
    if (vu <= tiny && vv <= tiny) return mu > 0.0 && mv > 0.0 ? 1.0 : 0.0;
    if (vu <= tiny) return mu > 0.0 ? normal_cdf(mv / std::sqrt(vv)) : 0.0;
    if (vv <= tiny) return mv > 0.0 ? normal_cdf(mu / std::sqrt(vu)) : 0.0;
    const double su = std::sqrt(vu), sv = std::sqrt(vv);
    const double cuv = ax * bx * S[0] + (ax * by + ay * bx) * S[1] + ay * by * S[2];
    const double rho = std::min(1.0, std::max(-1.0, cuv / (su * sv)));
    return bivariate_normal_upper(-mu / su, -mv / sv, rho);
  }

  const DirectionBins& bins_;
  int n_;
  double width_;
  const NormalTailTable& tail_;
  std::vector<double> cos_, sin_, centre_cos_, centre_sin_, mass_;
};

// 3-D: the bin masses of x / |x| for x ~ N(m, S), by stratified sampling of the noise. The polar
// bins' edges are cones, so a bin of a Gaussian in R^3 has no closed form; instead S = U diag(l) U^T
// (its r eigenvalues above 1e-6 of the largest kept; r = 2 along a densely sampled line, whose own
// direction's derivative f determines) and z ~ N(0, I_r) is drawn once in each of kStrata
// equiprobable strata: (z1, z2) in kRings rings of the radius (its chi_2 quantiles) times kSectors
// sectors of the angle (Box-Muller on a stratified square; r = 1 uses z1 alone); r = 3 also
// splits z3 at 0. Three uniforms per call place every stratum's point (uniform in its stratum, so
// the masses are unbiased), each with an equal share of the weight.
class StratifiedSphereBinner {
 public:
  static constexpr int kRings = 4, kSectors = 4, kStrata = kRings * kSectors;
  struct Spread {
    int rank = 0;
    double u[3][3] = {{0.0}};  // u[a] = sqrt(l_a) x its eigenvector for a < rank (largest first), else 0
  };

  explicit StratifiedSphereBinner(const DirectionBins& bins) : bins_(bins) {}

  static Spread spread(const Eigen::Matrix3d& S) {
    Spread sp;
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(0.5 * (S + S.transpose()));
    const Eigen::Vector3d l = eig.eigenvalues();  // ascending
    if (!(l(2) > 0.0) || !l.allFinite()) return sp;
    for (int a = 2; a >= 0; --a) {
      if (!(l(a) > 1e-6 * l(2))) break;
      const double root = std::sqrt(l(a));
      for (int i = 0; i < 3; ++i) sp.u[sp.rank][i] = root * eig.eigenvectors()(i, a);
      ++sp.rank;
    }
    return sp;
  }

  // Adds weight x the strata's points to hist (their bins) and to mean (x their unit vectors).
  // v[0..2]: uniforms in [0, 1) for this call. False when no point has a direction (m = 0, S = 0).
  bool add(const double* m, const Spread& sp, double weight, const double* v, double* hist, double* mean) const {
    double z[2 * kStrata][3] = {};
    int n = 0;
    if (sp.rank == 0) {
      n = 1;
    } else {
      // (z1, z2) in rings x sectors (rank 1: z1 alone, still N(0, 1)); rank 3: z3 in its two
      // halves, each with every (ring, sector).
      const int halves = sp.rank == 3 ? 2 : 1;
      for (int h = 0; h < halves; ++h) {
        const double z3 = sp.rank == 3 ? normal_quantile(std::max((h + v[2]) / 2.0, 1e-300)) : 0.0;
        for (int i = 0; i < kRings; ++i) {
          const double rho = std::sqrt(-2.0 * std::log(std::max((kRings - i - v[0]) / kRings, 1e-300)));
          for (int j = 0; j < kSectors; ++j, ++n) {
            const double phi = 2.0 * kPiNormals * (j + v[1]) / kSectors;
            z[n][0] = rho * std::cos(phi);
            z[n][1] = rho * std::sin(phi);
            z[n][2] = z3;
          }
        }
      }
    }
    const double share = weight / n;
    bool any = false;
    for (int p = 0; p < n; ++p) {
      double x[3];
      for (int i = 0; i < 3; ++i) {
        x[i] = m[i];
        for (int a = 0; a < sp.rank; ++a) x[i] += sp.u[a][i] * z[p][a];
      }
      const double norm2 = x[0] * x[0] + x[1] * x[1] + x[2] * x[2];
      if (!(norm2 > 0.0) || !std::isfinite(norm2)) continue;
      const Eigen::Index b = bins_.bin_of(x);
      const double inv = 1.0 / std::sqrt(norm2);
      hist[b] += share;
      for (int i = 0; i < 3; ++i) mean[3 * b + i] += share * x[i] * inv;
      any = true;
    }
    return any;
  }

 private:
  const DirectionBins& bins_;
};

// Per bin the standard error of the normals over the shifts (each shift's own ratio estimate).
Eigen::VectorXd shift_std_error(const Eigen::MatrixXd& hist, const Eigen::VectorXd& probability) {
  const Eigen::Index M = hist.cols();
  Eigen::MatrixXd per_shift(hist.rows(), M);
  for (Eigen::Index s = 0; s < M; ++s) {
    const double t = hist.col(s).sum();
    per_shift.col(s) = t > 0.0 ? Eigen::VectorXd(hist.col(s) / t) : probability;
  }
  const Eigen::MatrixXd centred = per_shift.colwise() - per_shift.rowwise().mean();
  return (centred.rowwise().squaredNorm() / (static_cast<double>(M) * (M - 1))).cwiseSqrt();
}

// The per-shift sums of both passes into their summary (contact 3b, normals and their errors).
FirstContactNormals summarise_normal_pass(const Eigen::MatrixXd& first_sum, const Eigen::RowVectorXd& miss_sum,
                                          const Eigen::MatrixXd& hist, const Eigen::MatrixXd& mean_sum,
                                          const std::vector<int>& zero, std::int64_t N, const DirectionBins& bins,
                                          const JointFactor& F, bool sampled) {
  const int dim = bins.dim, M = static_cast<int>(first_sum.cols());
  const Eigen::Index nb = bins.size();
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
  if (!(binned > 0.0)) {  // no evaluation reached a contact: every bin 0 (the caller decides)
    out.reached = false;
    nd.probability = Eigen::VectorXd::Zero(nb);
    nd.bin_mean = Eigen::MatrixXd::Zero(dim, nb);
    out.normal_std_error = Eigen::VectorXd::Zero(nb);
    return out;
  }
  nd.probability = hist.rowwise().sum() / binned;
  nd.bin_mean = Eigen::Map<const Eigen::MatrixXd>(Eigen::VectorXd(mean_sum.rowwise().sum() / binned).data(), dim, nb);
  nd.quadrature_total = 1.0;
  const Eigen::VectorXd plain = shift_std_error(hist, nd.probability);
  out.estimated_tv = 0.5 * std::sqrt(2.0 / kPiNormals) * plain.sum();
  // Widened to Student t with shifts - 1 degrees of freedom, as ContactDistribution::std_error.
  out.normal_std_error = plain * (student_t_quantile(normal_cdf(3.0), M - 1) / 3.0);
  // No false zeros: where w is sampled (sampled: the lattice has a dimension), a region of w of
  // measure < 5.8 / n (n evaluations; missed by all of them with probability 0.3 %) may hold
  // normals no evaluation reached. A third of that bound is shared over the bins estimated
  // exactly 0, each with a standard error equal to its share and its mass at the bin centre; the
  // rest is scaled to sum 1.
  std::vector<Eigen::Index> empty;
  for (Eigen::Index b = 0; b < nb && sampled; ++b)
    if (!(nd.probability(b) > 0.0)) empty.push_back(b);
  if (!empty.empty()) {
    const double fill = std::min(1.0, 5.8 / (2.0 * static_cast<double>(N) * M)) / 3.0;
    const double share = fill / static_cast<double>(empty.size());
    nd.probability *= 1.0 - fill;
    nd.bin_mean *= 1.0 - fill;
    out.normal_std_error *= 1.0 - fill;
    nd.filled.assign(static_cast<std::size_t>(nb), false);
    for (const Eigen::Index b : empty) {
      nd.filled[static_cast<std::size_t>(b)] = true;
      nd.probability(b) = share;
      nd.bin_mean.col(b) = share * bins.centre(b);
      out.normal_std_error(b) = share;
    }
    out.filled_bins = static_cast<int>(empty.size());
    out.filled_mass = fill;
  }
  return out;
}

// NormalIntegration::GradientNoise (2-D): the pass runs over the columns that move f; given them
// and s the gradient at k is Gaussian, g_k ~ N(c_k(w) + d_k s, S_k), S_k = A_g,k A_g,k^T from the
// columns that move only gradients (the same for every w), so its bin masses are exact
// (WedgeBinner). s within {first = k} is integrated by stratified nodes: per evaluation
// kNodes points of the contact set's conditional law (one uniform per evaluation, seeded by
// its point), each carrying 1/kNodes of the evaluation's contact mass.
FirstContactNormals gradient_noise_normals(const gp::JointPrediction& joint, const DirectionBins& bins,
                                           const ContactOptions& options, const JointFactor& F,
                                           const detail::RotatedLineFactor& R, int threads) {
  constexpr int kNodes = 2;
  const Eigen::Index T = joint.T, nb = bins.size(), rf = R.f_columns, rest = R.A.cols() - rf;
  const int M = options.shifts;
  detail::RotatedLineFactor Rf;  // R without the gradient-only columns
  Rf.T = R.T;
  Rf.mean = R.mean;
  Rf.b = R.b;
  Rf.A = R.A.leftCols(rf);
  Rf.f_columns = rf;
  const int dim = bins.dim;
  const WedgeBinner shared(bins);
  std::vector<WedgeBinner::Whitened> cov(static_cast<std::size_t>(dim == 2 ? T : 0));  // 2-D: S_k, whitened
  std::vector<StratifiedSphereBinner::Spread> spread(static_cast<std::size_t>(dim == 3 ? T : 0));  // 3-D: S_k's roots
  for (Eigen::Index k = 0; k < T; ++k) {
    const auto G = R.A.block(T + dim * k, rf, dim, rest);
    if (dim == 2)
      cov[static_cast<std::size_t>(k)] = shared.whiten(G.row(0).squaredNorm(), G.row(0).dot(G.row(1)), G.row(1).squaredNorm());
    else
      spread[static_cast<std::size_t>(k)] = StratifiedSphereBinner::spread(G * G.transpose());
  }
  const detail::ConditionalLinePass pass(Rf, M, options.seed);
  Eigen::MatrixXd first_sum = Eigen::MatrixXd::Zero(T, M), hist = Eigen::MatrixXd::Zero(nb, M),
                  mean_sum = Eigen::MatrixXd::Zero(dim * nb, M);
  Eigen::RowVectorXd miss_sum = Eigen::RowVectorXd::Zero(M);
  std::vector<int> zero(static_cast<std::size_t>(M), 0);
  struct Piece {
    Eigen::Index e, k;
    double lo, hi, mass;
  };
  const std::uint64_t node_seed = block_seed(options.seed, 0x6e6f726d616c73ULL);  // "normals"
  // Lattice points first..last of every shift (s needs nodes even where f is exact in one point).
  auto run_points = [&](std::int64_t first, std::int64_t last) {
    detail::for_blocks(M, 1, threads, [&](Eigen::Index s, Eigen::Index, Eigen::Index) {
      WedgeBinner binner(bins);
      const StratifiedSphereBinner sphere(bins);
      double* h = hist.col(s).data();
      double* mu = mean_sum.col(s).data();
      int& z = zero[static_cast<std::size_t>(s)];
      const std::uint64_t shift_seed = block_seed(node_seed, static_cast<std::uint64_t>(s));
      std::vector<Piece> pieces, sorted;
      std::vector<Eigen::Index> start;
      // Each evaluation's lattice normals w (kept from the pass: the gradient means c_k(w) are
      // formed only for the pieces that become nodes).
      Eigen::MatrixXd W(std::max<Eigen::Index>(rf, 1), 2 * detail::ConditionalLinePass::kChunk);
      std::vector<char> kept(static_cast<std::size_t>(2 * detail::ConditionalLinePass::kChunk));
      for (std::int64_t p0 = first; p0 <= last; p0 += detail::ConditionalLinePass::kChunk) {
        const std::int64_t p1 = std::min<std::int64_t>(last, p0 + detail::ConditionalLinePass::kChunk - 1);
        const Eigen::Index B = static_cast<Eigen::Index>(p1 - p0 + 1), E = 2 * B;
        pieces.clear();
        std::fill(kept.begin(), kept.end(), 0);
        pass.run(static_cast<int>(s), p0, p1, first_sum.col(s).data(), miss_sum(s),
                 [&](Eigen::Index e, const double* w, Eigen::Index k, double lo, double hi, double mass) {
                   if (!kept[static_cast<std::size_t>(e)]) {
                     kept[static_cast<std::size_t>(e)] = 1;
                     if (rf > 0) W.col(e) = Eigen::Map<const Eigen::VectorXd>(w, rf);
                   }
                   pieces.push_back({e, k, lo, hi, mass});
                 });
        // Group by evaluation (stable: each evaluation's pieces stay in row order).
        start.assign(static_cast<std::size_t>(E + 1), 0);
        for (const Piece& pc : pieces) ++start[static_cast<std::size_t>(pc.e + 1)];
        for (Eigen::Index e = 0; e < E; ++e) start[static_cast<std::size_t>(e + 1)] += start[static_cast<std::size_t>(e)];
        sorted.resize(pieces.size());
        {
          std::vector<Eigen::Index> fill(start.begin(), start.end() - 1);
          for (const Piece& pc : pieces) sorted[static_cast<std::size_t>(fill[static_cast<std::size_t>(pc.e)]++)] = pc;
        }
        for (Eigen::Index e = 0; e < E; ++e) {
          const std::size_t a = static_cast<std::size_t>(start[static_cast<std::size_t>(e)]),
                            b = static_cast<std::size_t>(start[static_cast<std::size_t>(e + 1)]);
          if (a == b) continue;
          double total = 0.0;
          for (std::size_t i = a; i < b; ++i) total += sorted[i].mass;
          const std::int64_t point = p0 + (e % B);
          const std::uint64_t eval_seed = block_seed(shift_seed, static_cast<std::uint64_t>(2 * point + (e >= B)));
          const double v = uniform_from_bits(eval_seed);
          std::size_t i = a;
          double before = 0.0;  // the mass of the pieces before i
          for (int j = 0; j < kNodes; ++j) {
            const double target = (j + v) / kNodes * total;
            while (i + 1 < b && before + sorted[i].mass <= target) before += sorted[i++].mass;
            const Piece& pc = sorted[i];
            const double frac = std::min(1.0, std::max(0.0, (target - before) / pc.mass));
            const double q_lo = pass.upper(pc.lo), q_hi = pass.upper(pc.hi);
            const double q = q_lo - frac * (q_lo - q_hi);  // P(Z > s) at the node
            double sn = q < 0.5 ? -normal_quantile(std::max(q, 1e-300)) : normal_quantile(std::max(1.0 - q, 1e-300));
            sn = std::min(std::max(sn, pc.lo), pc.hi);
            const Eigen::Index row = T + dim * pc.k;
            const double* w = W.col(pc.e).data();
            double x[3];  // the inward normal's vector: -(c_k(w) + d_k s)
            for (int i_dim = 0; i_dim < dim; ++i_dim) x[i_dim] = -(pass.row_value(row + i_dim, w) + R.b(row + i_dim) * sn);
            bool added;
            if (dim == 2) {
              added = binner.add(x, cov[static_cast<std::size_t>(pc.k)], total / kNodes, h, mu);
            } else {
              const std::uint64_t node_bits = block_seed(eval_seed, static_cast<std::uint64_t>(j + 1));
              const double u[3] = {uniform_from_bits(block_seed(node_bits, 0)), uniform_from_bits(block_seed(node_bits, 1)),
                                   uniform_from_bits(block_seed(node_bits, 2))};
              added = sphere.add(x, spread[static_cast<std::size_t>(pc.k)], total / kNodes, u, h, mu);
            }
            if (!added) ++z;
          }
        }
      }
    });
  };
  // The budget: doubling until the implied TV of the normals, 0.5 sqrt(2/pi) sum_b se_b, is
  // <= tv_tolerance (0: one round), as the contact pass's (no contact: the summary reports it).
  bool met = false;
  const std::int64_t done =
      detail::doubling_rounds(options.points_per_shift, options.max_points_per_shift, run_points, [&](std::int64_t) {
        if (options.tv_tolerance <= 0.0 || !(hist.sum() > 0.0)) return true;
        const Eigen::VectorXd p = hist.rowwise().sum() / hist.sum();
        met = 0.5 * std::sqrt(2.0 / kPiNormals) * shift_std_error(hist, p).sum() <= options.tv_tolerance;
        return met;
      });
  FirstContactNormals out = summarise_normal_pass(first_sum, miss_sum, hist, mean_sum, zero, done, bins, F,
                                                  Rf.lattice_dim() > 0);
  out.tolerance_met = met;
  return out;
}
}  // namespace

namespace {
FirstContactNormals first_contact_normals_pass(const gp::JointPrediction& joint, const DirectionBins& bins,
                                               const ContactOptions& options, NormalIntegration integration) {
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
  if (integration != NormalIntegration::Arcs) return gradient_noise_normals(joint, bins, options, F, R, threads);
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
             [&](Eigen::Index, const double* w, Eigen::Index k, double lo, double hi, double mass) {
               for (int i = 0; i < dim; ++i) {
                 const Eigen::Index row = T + k * dim + i;
                 c[i] = pass.row_value(row, w);
                 d[i] = R.b(row);
               }
               binner.add(c, d, lo, hi, mass, pass, h, mu, z);
             });
  });
  return summarise_normal_pass(first_sum, miss_sum, hist, mean_sum, zero, N, bins, F, R.lattice_dim() > 0);
}
}  // namespace

FirstContactNormals conditional_first_contact_normals(const gp::JointPrediction& joint, const DirectionBins& bins,
                                                      const ContactOptions& options, NormalIntegration integration,
                                                      NoContact no_contact) {
  FirstContactNormals out = first_contact_normals_pass(joint, bins, options, integration);
  if (!out.reached && no_contact == NoContact::Throw)
    throw usage_error("first-contact normals: no evaluation reached a contact (the line misses, or its contact is "
                      "too rare for " + std::to_string(out.contact.points_per_shift) + " lattice points per shift)");
  return out;
}

NormalPassReport normal_pass_report(const FirstContactNormals& pass, NormalIntegration integration) {
  NormalPassReport r;
  r.ran = true;
  r.integration = integration == NormalIntegration::Arcs ? "arcs" : "gradient noise";
  r.points_per_shift = pass.contact.points_per_shift;
  r.estimated_tv = pass.estimated_tv;
  r.tolerance_met = pass.tolerance_met;
  r.filled_bins = pass.filled_bins;
  r.filled_mass = pass.filled_mass;
  return r;
}

}  // namespace gpis::grasp
