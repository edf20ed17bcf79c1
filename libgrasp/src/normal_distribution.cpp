#include "gpis/grasp/normal_distribution.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "gpis/error.h"
#include "gpis/grasp/mvn_cdf.h"
#include "normal_mixture.h"

namespace gpis::grasp {

namespace {
const double kPi = std::acos(-1.0);
const double kSqrt2Pi = std::sqrt(2.0 * kPi);
// 4-point Gauss-Legendre on [-1, 1].
const double kGlX[4] = {-0.8611363115940526, -0.3399810435848563, 0.3399810435848563,
                        0.8611363115940526};
const double kGlW[4] = {0.3478548451374538, 0.6521451548625461, 0.6521451548625461,
                        0.3478548451374538};

// Precomputed projected-normal density for one Gaussian (2 or 3 dimensions), evaluated on
// raw unit vectors without allocation: the quadrature's inner loop.
struct PnDensity {
  int dim;
  double Sinv[3][3] = {};
  double Sinv_m[3] = {};
  double C, front, e1;  // m' S^-1 m, (2 pi)^(-d/2) |S|^(-1/2), exp(-C/2)
  PnDensity(const Eigen::VectorXd& m, const Eigen::MatrixXd& S) : dim(static_cast<int>(m.size())) {
    Eigen::LLT<Eigen::MatrixXd> llt(S);
    if (llt.info() != Eigen::Success)
      throw numerical_error("projected normal: covariance is not positive definite");
    const Eigen::MatrixXd inv = llt.solve(Eigen::MatrixXd::Identity(dim, dim));
    const Eigen::VectorXd im = inv * m;
    for (int i = 0; i < dim; ++i) {
      Sinv_m[i] = im(i);
      for (int j = 0; j < dim; ++j) Sinv[i][j] = inv(i, j);
    }
    C = m.dot(im);
    const double half_logdet = Eigen::MatrixXd(llt.matrixL()).diagonal().array().log().sum();
    front = std::exp(-0.5 * dim * std::log(2.0 * kPi) - half_logdet);
    e1 = std::exp(-0.5 * C);
  }
  // The density at the unit vector (x, y) in 2-D, (x, y, z) in 3-D (z ignored in 2-D).
  double operator()(double x, double y, double z) const {
    double A, B;
    if (dim == 2) {
      A = Sinv[0][0] * x * x + 2.0 * Sinv[0][1] * x * y + Sinv[1][1] * y * y;
      B = x * Sinv_m[0] + y * Sinv_m[1];
    } else {
      A = Sinv[0][0] * x * x + Sinv[1][1] * y * y + Sinv[2][2] * z * z +
          2.0 * (Sinv[0][1] * x * y + Sinv[0][2] * x * z + Sinv[1][2] * y * z);
      B = x * Sinv_m[0] + y * Sinv_m[1] + z * Sinv_m[2];
    }
    const double D = B / std::sqrt(A);
    const double e2 = std::exp(-0.5 * std::max(0.0, C - D * D));
    const double phi = normal_cdf(D);
    const double bracket = dim == 2 ? (e1 + D * kSqrt2Pi * phi * e2) / A
                                    : (D * e1 + (1.0 + D * D) * kSqrt2Pi * phi * e2) / (A * std::sqrt(A));
    return std::max(0.0, front * bracket);
  }
};

Eigen::VectorXd sphere_point(double z, double phi) {
  const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
  Eigen::VectorXd u(3);
  u << r * std::cos(phi), r * std::sin(phi), z;
  return u;
}
Eigen::VectorXd circle_point(double theta) {
  Eigen::VectorXd u(2);
  u << std::cos(theta), std::sin(theta);
  return u;
}
}  // namespace

GaussianVector gradient_at(const gp::JointPrediction& joint, Eigen::Index t,
                           GradientConditioning conditioning) {
  const Eigen::Index T = joint.T;
  const int dim = joint.dim;
  if (!joint.with_gradient) throw usage_error("normal distribution: joint prediction has no gradients");
  if (dim != 2 && dim != 3) throw usage_error("normal distribution: dim must be 2 or 3");
  const Eigen::Index n = T * (dim + 1);
  if (joint.mean.size() != n || joint.cov.rows() != n || joint.cov.cols() != n)
    throw usage_error("normal distribution: joint prediction sizes do not match T");
  if (t < 0 || t >= T) throw usage_error("normal distribution: point index out of range");
  const Eigen::Index g0 = T + t * dim;
  GaussianVector g;
  g.mean = joint.mean.segment(g0, dim);
  g.cov = joint.cov.block(g0, g0, dim, dim);
  if (conditioning == GradientConditioning::OnZeroValue) {
    const double sff = joint.cov(t, t);
    if (sff > 0.0) {
      const Eigen::VectorXd sgf = joint.cov.col(t).segment(g0, dim);
      g.mean -= sgf * (joint.mean(t) / sff);
      g.cov -= sgf * sgf.transpose() / sff;
    }
  }
  g.cov = 0.5 * (g.cov + g.cov.transpose());
  return g;
}

double projected_normal_density(const Eigen::VectorXd& mean, const Eigen::MatrixXd& cov,
                                const Eigen::VectorXd& u) {
  if (mean.size() != 2 && mean.size() != 3)
    throw usage_error("projected normal: dimension must be 2 or 3");
  if (cov.rows() != mean.size() || cov.cols() != mean.size() || u.size() != mean.size())
    throw usage_error("projected normal: sizes disagree");
  const double norm = u.norm();
  if (!(norm > 0.0)) throw usage_error("projected normal: u is zero");
  const Eigen::VectorXd unit = u / norm;
  return PnDensity(mean, cov)(unit(0), unit(1), unit.size() == 3 ? unit(2) : 0.0);
}

void DirectionBins::validate() const {
  if (dim == 2 && n_angle >= 1) return;
  if (dim == 3 && n_polar >= 1 && n_azimuth >= 1) return;
  throw usage_error("direction bins: dim must be 2 (n_angle >= 1) or 3 (n_polar, n_azimuth >= 1)");
}

Eigen::Index DirectionBins::size() const {
  return dim == 2 ? n_angle : static_cast<Eigen::Index>(n_polar) * n_azimuth;
}

Eigen::Index DirectionBins::bin_of(const Eigen::VectorXd& u) const {
  if (u.size() != dim) throw usage_error("direction bins: vector has the wrong dimension");
  return bin_of(u.data());
}

Eigen::Index DirectionBins::bin_of(const double* u) const {
  const double norm = dim == 2 ? std::hypot(u[0], u[1]) : std::sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
  if (!(norm > 0.0) || !std::isfinite(norm)) throw usage_error("direction bins: zero or non-finite direction");
  const double phi = std::atan2(u[1], u[0]);
  const int nphi = dim == 2 ? n_angle : n_azimuth;
  const int j = std::clamp(static_cast<int>(std::floor((phi + kPi) / (2.0 * kPi) * nphi)), 0, nphi - 1);
  if (dim == 2) return j;
  const double z = std::clamp(u[2] / norm, -1.0, 1.0);
  const int i = std::clamp(static_cast<int>(std::floor((z + 1.0) / 2.0 * n_polar)), 0, n_polar - 1);
  return static_cast<Eigen::Index>(i) * n_azimuth + j;
}

Eigen::VectorXd NormalDistribution::resolved_probability() const {
  Eigen::VectorXd out = probability;
  for (Eigen::Index b = 0; b < out.size() && static_cast<std::size_t>(b) < filled.size(); ++b)
    if (filled[static_cast<std::size_t>(b)]) out(b) = 0.0;
  const double total = out.sum();
  return total > 0.0 ? Eigen::VectorXd(out / total) : probability;
}

Eigen::VectorXd DirectionBins::centre(Eigen::Index b) const {
  if (dim == 2) return circle_point(-kPi + (static_cast<double>(b) + 0.5) * 2.0 * kPi / n_angle);
  const Eigen::Index i = b / n_azimuth, j = b % n_azimuth;
  return sphere_point(-1.0 + (static_cast<double>(i) + 0.5) * 2.0 / n_polar,
                      -kPi + (static_cast<double>(j) + 0.5) * 2.0 * kPi / n_azimuth);
}

double DirectionBins::angular_radius(Eigen::Index b) const {
  if (dim == 2) return kPi / n_angle;
  const Eigen::Index i = b / n_azimuth, j = b % n_azimuth;
  const double hz = 2.0 / n_polar, hp = 2.0 * kPi / n_azimuth;
  const double z0 = -1.0 + static_cast<double>(i) * hz, p0 = -kPi + static_cast<double>(j) * hp;
  const Eigen::VectorXd c = centre(b);
  double worst = 0.0;
  constexpr int kEdge = 16;
  for (int k = 0; k <= kEdge; ++k) {
    const double s = static_cast<double>(k) / kEdge;
    for (const Eigen::VectorXd& u : {sphere_point(z0, p0 + s * hp), sphere_point(z0 + hz, p0 + s * hp),
                                     sphere_point(z0 + s * hz, p0), sphere_point(z0 + s * hz, p0 + hp)})
      worst = std::max(worst, std::acos(std::clamp(c.dot(u), -1.0, 1.0)));
  }
  return 1.01 * worst;
}

double DirectionBins::measure(Eigen::Index /*b*/) const {
  return dim == 2 ? 2.0 * kPi / n_angle : 4.0 * kPi / (static_cast<double>(n_polar) * n_azimuth);
}

NormalDistribution inward_normal_distribution(const GaussianVector& gradient,
                                              const DirectionBins& bins) {
  bins.validate();
  const int dim = bins.dim;
  if (gradient.mean.size() != dim || gradient.cov.rows() != dim || gradient.cov.cols() != dim)
    throw usage_error("normal distribution: gradient dimension does not match the bins");
  if (!gradient.mean.allFinite() || !gradient.cov.allFinite())
    throw usage_error("normal distribution: gradient mean or covariance is not finite");
  const Eigen::VectorXd m = -gradient.mean;  // inward normal: n = -g / |g|
  const Eigen::MatrixXd S = gradient.cov;
  NormalDistribution out;
  out.bins = bins;
  const Eigen::Index nb = bins.size();
  out.probability = Eigen::VectorXd::Zero(nb);
  out.bin_mean = Eigen::MatrixXd::Zero(dim, nb);

  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(S, Eigen::EigenvaluesOnly);
  const double lmin = es.eigenvalues()(0), lmax = es.eigenvalues()(dim - 1);
  const double mnorm = m.norm();
  const double bin_size = dim == 2 ? 2.0 * kPi / bins.n_angle : std::sqrt(bins.measure(0));
  // Smallest angular spread of the projected distribution (radians).
  const double spread = mnorm > 0.0 ? std::sqrt(std::max(lmin, 0.0)) / mnorm : kPi;
  const bool singular = !(lmin > 1e-14 * (lmax + mnorm * mnorm)) || !(lmax > 0.0);
  const double point_mass_spread = (dim == 2 ? 1e-4 : 1e-2) * bin_size;
  if (singular || spread < point_mass_spread) {
    out.point_masses = 1;
    Eigen::VectorXd dir = m;
    if (!(mnorm > 0.0)) {  // zero mean and singular covariance: no direction at all
      if (lmax > 0.0) {
        Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> ev(S);
        dir = ev.eigenvectors().col(dim - 1);  // half the mass each way along the principal axis
        out.probability(bins.bin_of(dir)) += 0.5;
        out.probability(bins.bin_of(-dir)) += 0.5;
        out.quadrature_total = 1.0;
        return out;
      }
      throw numerical_error("normal distribution: gradient is exactly zero (mean and covariance)");
    }
    dir /= mnorm;
    const Eigen::Index b = bins.bin_of(dir);
    out.probability(b) = 1.0;
    out.bin_mean.col(b) = dir;
    out.quadrature_total = 1.0;
    return out;
  }
  const PnDensity density(m, S);
  const Eigen::VectorXd mdir = m / mnorm;
  const int fine = std::clamp(static_cast<int>(std::ceil(3.0 * bin_size / spread)), 2, 4096);
  // Bins within reach of the mode get the fine rule, the rest a coarse one.
  const double reach = 12.0 * spread + 2.0 * bin_size;
  const double cos_reach = reach < kPi ? std::cos(reach) : -2.0;  // angle <= reach <=> cos >= cos_reach
  // The nodes' offsets within a subinterval of width h / nsub, as (cos, sin) pairs: a node's
  // direction is its subinterval's start rotated by them (one sincos per subinterval).
  auto offsets = [](double width, double* c, double* s) {
    for (int q = 0; q < 4; ++q) {
      const double d = width * 0.5 * (kGlX[q] + 1.0);
      c[q] = std::cos(d);
      s[q] = std::sin(d);
    }
  };
  double total = 0.0;
  std::vector<double> azimuth_cos, azimuth_sin;  // 3-D: one bin's azimuth nodes
  for (Eigen::Index b = 0; b < nb; ++b) {
    const Eigen::VectorXd centre = bins.centre(b);
    const bool near = centre.dot(mdir) >= cos_reach || spread > 0.5;
    const int nsub = near ? fine : 2;
    double mass = 0.0;
    double first[3] = {0.0, 0.0, 0.0};
    if (dim == 2) {
      const double h = 2.0 * kPi / bins.n_angle, lo = -kPi + static_cast<double>(b) * h;
      const double hs = h / nsub;
      double oc[4], os[4];
      offsets(hs, oc, os);
      for (int s = 0; s < nsub; ++s) {
        const double start = lo + hs * s, cs = std::cos(start), sn = std::sin(start);
        for (int q = 0; q < 4; ++q) {
          const double u[2] = {cs * oc[q] - sn * os[q], sn * oc[q] + cs * os[q]};
          const double w = 0.5 * hs * kGlW[q] * density(u[0], u[1], 0.0);
          mass += w;
          first[0] += w * u[0];
          first[1] += w * u[1];
        }
      }
    } else {
      const Eigen::Index i = b / bins.n_azimuth, j = b % bins.n_azimuth;
      const double hz = 2.0 / bins.n_polar, hp = 2.0 * kPi / bins.n_azimuth;
      const double z0 = -1.0 + static_cast<double>(i) * hz, p0 = -kPi + static_cast<double>(j) * hp;
      const int nsub3 = std::min(nsub, 48);
      const double hzs = hz / nsub3, hps = hp / nsub3;
      double oc[4], os[4];
      offsets(hps, oc, os);
      azimuth_cos.resize(static_cast<std::size_t>(4 * nsub3));
      azimuth_sin.resize(static_cast<std::size_t>(4 * nsub3));
      for (int r = 0; r < nsub3; ++r) {
        const double start = p0 + hps * r, cs = std::cos(start), sn = std::sin(start);
        for (int p = 0; p < 4; ++p) {
          azimuth_cos[static_cast<std::size_t>(4 * r + p)] = cs * oc[p] - sn * os[p];
          azimuth_sin[static_cast<std::size_t>(4 * r + p)] = sn * oc[p] + cs * os[p];
        }
      }
      for (int s = 0; s < nsub3; ++s)
        for (int q = 0; q < 4; ++q) {
          const double z = z0 + hzs * (s + 0.5 * (kGlX[q] + 1.0));
          const double rho = std::sqrt(std::max(0.0, 1.0 - z * z));
          for (int r = 0; r < nsub3; ++r)
            for (int p = 0; p < 4; ++p) {
              const auto node = static_cast<std::size_t>(4 * r + p);
              const double u[3] = {rho * azimuth_cos[node], rho * azimuth_sin[node], z};
              const double w = 0.25 * hzs * hps * kGlW[q] * kGlW[p] * density(u[0], u[1], u[2]);  // dA = dz dphi
              mass += w;
              for (int c = 0; c < 3; ++c) first[c] += w * u[c];
            }
        }
    }
    out.probability(b) = mass;
    for (int c = 0; c < dim; ++c) out.bin_mean(c, b) = first[c];
    total += mass;
  }
  if (!(total > 0.0) || !std::isfinite(total))
    throw numerical_error("normal distribution: quadrature of the projected normal failed");
  out.quadrature_total = total;
  out.probability /= total;
  out.bin_mean /= total;
  return out;
}

NormalDistribution marginal_normal_distribution(const gp::JointPrediction& joint,
                                                const Eigen::VectorXd& weights,
                                                const DirectionBins& bins,
                                                GradientConditioning conditioning) {
  bins.validate();
  if (weights.size() != joint.T) throw usage_error("normal distribution: need one weight per line point");
  if (!weights.allFinite() || (weights.array() < 0.0).any())
    throw usage_error("normal distribution: weights must be finite and >= 0");
  if (joint.dim != bins.dim) throw usage_error("normal distribution: bins and joint dimension differ");
  return detail::normal_mixture(
      weights, bins, [](Eigen::Index) { return true; },
      [&](Eigen::Index k) { return gradient_at(joint, k, conditioning); }, false);
}

Eigen::VectorXd histogram_directions(const Eigen::MatrixXd& normals, const DirectionBins& bins) {
  bins.validate();
  if (normals.rows() != bins.dim) throw usage_error("histogram: normals have the wrong dimension");
  Eigen::VectorXd h = Eigen::VectorXd::Zero(bins.size());
  double count = 0.0;
  for (Eigen::Index j = 0; j < normals.cols(); ++j) {
    if (!(normals.col(j).norm() > 0.0)) continue;
    h(bins.bin_of(normals.col(j))) += 1.0;
    count += 1.0;
  }
  if (count > 0.0) h /= count;
  return h;
}

const char* to_string(NormalModel model) {
  switch (model) {
    case NormalModel::FirstCrossing: return "first crossing";
    case NormalModel::OnZeroValue: return "eq. 13 given f = 0";
    case NormalModel::Unconditioned: return "eq. 13 unconditioned";
  }
  return "unknown";
}

NormalModel parse_normal_model(const std::string& text, const std::string& what) {
  if (text == "first-crossing") return NormalModel::FirstCrossing;
  if (text == "eq13") return NormalModel::OnZeroValue;
  throw usage_error(what + ": '" + text + "' is not one of first-crossing (the normal at the first crossing), eq13 (eq. 13 given f = 0)");
}

}  // namespace gpis::grasp
