#pragma once
// Distribution of the contact normal along a line of action (paper Sec. V.B,
// eqs. 10-13), from the joint Gaussian of (f, grad f) at the line points.
//
// SIGN CONVENTION: the contact normal is INWARD, n = -grad f / |grad f|
// (f > 0 outside, f < 0 inside, so grad f points outwards).
//
//  * At line point t the gradient g = grad f(q_t) is Gaussian. Conditioning
//    OnZeroValue conditions it on f(q_t) = 0 (the contact event at t) from the
//    joint Gaussian: mean mu_g - S_gf (mu_f / S_ff), cov S_gg - S_gf S_fg / S_ff.
//    Unconditioned is the paper's variant h(x) = {mu_grad, Sigma_grad} (eq. 12).
//  * n = -g/|g| has the projected normal distribution PN(-mu, Sigma) on S^1 or
//    S^2 (not a Gaussian evaluated at unit vectors, and not the stereographic
//    step of the paper's code). With A = u'S^-1u, B = u'S^-1 m, C = m'S^-1 m,
//    D = B / sqrt(A), its density with respect to arc length / surface area is
//      S^1: p(u) = [e^{-C/2} + D sqrt(2 pi) Phi(D) e^{-(C - D^2)/2}] / (2 pi |S|^{1/2} A)
//      S^2: p(u) = [D e^{-C/2} + (1 + D^2) sqrt(2 pi) Phi(D) e^{-(C - D^2)/2}]
//                  / ((2 pi)^{3/2} |S|^{1/2} A^{3/2})
//    from p(u) = int_0^inf r^{d-1} N(r u; m, S) dr (general, non-isotropic case;
//    cf. Wang & Gelfand 2013 for S^1). Checked numerically in the tests.
//  * Marginalised over the contact distribution (eq. 13):
//      p(n) = sum_k w_k p(n | contact at k) / sum_k w_k
//    with w_k e.g. the exact first-contact probabilities (contact_distribution.h).
//    Note: Monte Carlo samples the gradient at the first index with f <= 0,
//    which is not exactly conditioning on f_k = 0 (it conditions on the whole
//    event f_<k > 0, f_k <= 0); OnZeroValue is the approximation asked for, its
//    gap to sampling is measured in the tests and the benchmark.
//  * Bins: on S^1, n_angle equal arcs of the angle atan2(u_y, u_x) in [-pi, pi);
//    on S^2, an equal-area (z = cos(theta), phi) grid: n_polar bands equal in z
//    in [-1, 1] times n_azimuth equal sectors of phi in [-pi, pi).
//    Bin masses come from composite Gauss-Legendre quadrature of the density,
//    refined to the concentration of each Gaussian; a Gaussian too
//    concentrated for the quadrature (angular spread below 1e-4 of a bin on S^1,
//    1e-2 of a bin on S^2, or a singular covariance) is treated as a point mass at its mean direction and
//    counted in point_masses.
#include <Eigen/Core>
#include <string>
#include <vector>

#include "gpis/gp/gaussian_process.h"

namespace gpis::grasp {

enum class GradientConditioning { OnZeroValue, Unconditioned };

// Which normal a line reports: FirstCrossing, the inward normal at the first crossing itself
// (first_contact_normals.h); OnZeroValue and Unconditioned, eq. 13's mixture over the contact
// distribution with grad f given f_k = 0 alone, or unconditioned (the paper's).
enum class NormalModel { FirstCrossing, OnZeroValue, Unconditioned };
// "first crossing", "eq. 13 given f = 0", "eq. 13 unconditioned" (reports).
const char* to_string(NormalModel model);
// A flag's or keyword's value: "first-crossing" or "eq13" (OnZeroValue); a Usage error naming `what`.
NormalModel parse_normal_model(const std::string& text, const std::string& what = "--normals");

struct GaussianVector {
  Eigen::VectorXd mean;
  Eigen::MatrixXd cov;
};

// The Gaussian of grad f(q_t) (t in 0..T-1); throws Usage without gradients.
GaussianVector gradient_at(const gp::JointPrediction& joint, Eigen::Index t,
                           GradientConditioning conditioning);

// Density on S^{d-1} (d = 2, 3) of x / |x| for x ~ N(mean, cov), at unit u.
double projected_normal_density(const Eigen::VectorXd& mean, const Eigen::MatrixXd& cov,
                                const Eigen::VectorXd& u);

struct DirectionBins {
  int dim = 2;
  int n_angle = 72;    // S^1
  int n_polar = 18;    // S^2: bands equal in z = cos(theta)
  int n_azimuth = 36;  // S^2: sectors in phi
  Eigen::Index size() const;
  Eigen::Index bin_of(const Eigen::VectorXd& u) const;  // u need not be unit; throws if zero
  Eigen::Index bin_of(const double* u) const;            // the same on dim values (no allocation)
  Eigen::VectorXd centre(Eigen::Index b) const;          // unit vector at the bin centre
  double measure(Eigen::Index b) const;                  // arc length / area of the bin
  // The largest angle from centre(b) to a direction in the bin (2-D: half the bin; 3-D: over
  // the bin's boundary, sampled at 17 points per edge, plus 1%).
  double angular_radius(Eigen::Index b) const;
  void validate() const;
};

struct NormalDistribution {
  DirectionBins bins;
  Eigen::VectorXd probability;   // per bin, sums to 1
  Eigen::MatrixXd bin_mean;      // dim x bins: E[n ; n in bin] (not normalised; sum = E[n])
  double quadrature_total = 0.0; // integral of the density before normalising (should be ~1)
  int point_masses = 0;          // Gaussians treated as point masses
  int zero_weight_points = 0;    // line points skipped for zero weight
  // Per bin, true where a sampling pass reached no normal and the bin holds a share of a bound on
  // the mass it may have missed (FirstContactNormals::filled_bins); empty: no such bin.
  std::vector<bool> filled;
  // probability without the filled bins' shares, renormalised: the pass's own estimate, for
  // quantiles (the local bound's normal cones), where a bound spread over far bins is no estimate.
  Eigen::VectorXd resolved_probability() const;
};

// Bin masses of PN(-g.mean, g.cov), i.e. of the inward normal for gradient g.
NormalDistribution inward_normal_distribution(const GaussianVector& gradient,
                                              const DirectionBins& bins);

// Eq. 13 marginal: weights w_k >= 0 over the T line points (e.g.
// ContactDistribution::probability); they are normalised internally. Throws
// Usage when all weights are 0 (no contact: no normal distribution).
NormalDistribution marginal_normal_distribution(const gp::JointPrediction& joint,
                                                const Eigen::VectorXd& weights,
                                                const DirectionBins& bins,
                                                GradientConditioning conditioning =
                                                    GradientConditioning::OnZeroValue);

// Histogram of sampled unit normals (columns; zero columns skipped), normalised to sum 1.
Eigen::VectorXd histogram_directions(const Eigen::MatrixXd& normals, const DirectionBins& bins);

}  // namespace gpis::grasp
