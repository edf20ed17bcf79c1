#pragma once
// Monte Carlo validation along a line of action (paper Sec. VII, Figs. 7-8,
// Table I): joint samples of (f, grad f) at the T line points, the first
// crossing (first index with f <= 0) per sample, and the inward normal
// n = -grad f / |grad f| sampled at that crossing.
//
// Factor: the Cholesky factor of the joint covariance (JointPrediction
// ordering), with controlled jitter: none first, then 1e-12, 1e-11, ... up to
// 1e-6 times the mean prior variance until Eigen's LLT succeeds; the jitter
// used is reported. A zero covariance gives the zero factor (deterministic).
// Throws gpis::Error (Numerical) when even the largest jitter fails.
//
// Speed: sample_joint multiplies the triangular factor by chunks of standard
// normals (OpenBLAS dtrmm; the normals come from the ziggurat in normal_sampler.h). monte_carlo_first_contact needs only f at
// all points and grad f at the crossing point, so it forms the f block the same
// way and evaluates the gradient rows of the same factor lazily for each
// sample, drawing only the standard normals those rows use. The samples are
// exact joint samples either way.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "gpis/gp/gaussian_process.h"

namespace gpis::grasp {

struct JointFactor {
  Eigen::VectorXd mean;
  Eigen::MatrixXd L;          // lower triangular, L L^T = cov + jitter I
  double jitter_added = 0.0;  // absolute
  bool deterministic = false; // zero covariance
};
JointFactor factor_joint(const gp::JointPrediction& joint);

// N joint samples as columns (n x N, n = T (dim + 1) or T). Seeded.
Eigen::MatrixXd sample_joint(const gp::JointPrediction& joint, Eigen::Index N, std::uint64_t seed,
                             double* jitter_added = nullptr);

struct MonteCarloOptions {
  Eigen::Index samples = 100000;
  std::uint64_t seed = 1;
  Eigen::Index chunk = 4096;   // samples per GEMM block
  bool normals = true;         // sample the normal at the crossing (needs gradients)
};

struct MonteCarloContact {
  Eigen::VectorXd contact_fraction;  // T: fraction of samples whose first f <= 0 is at k
  double p_miss = 0.0;               // fraction with f > 0 at every point
  Eigen::Index samples = 0;
  std::vector<int> contact_index;    // per contacting sample: k
  Eigen::MatrixXd normals;           // dim x contacts: inward unit normal at the crossing
                                     // (a zero column when grad f = 0 exactly: undefined)
  int zero_gradients = 0;            // such crossings (skip them when binning)
  double jitter_added = 0.0;
};

MonteCarloContact monte_carlo_first_contact(const gp::JointPrediction& joint,
                                            const MonteCarloOptions& options = {});

}  // namespace gpis::grasp
