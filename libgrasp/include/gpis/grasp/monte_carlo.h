#pragma once
// Monte Carlo validation along a line of action (paper Sec. VII, Figs. 7-8,
// Table I): joint samples of (f, grad f) at the T line points, the first
// crossing (first index with f <= 0) per sample, and the inward normal
// n = -grad f / |grad f| sampled at that crossing.
//
// Factor: a low-rank pivoted Cholesky factor of the joint covariance
// (solvers::pivoted_cholesky, greedy largest-diagonal pivots), in JointPrediction
// row order: L is n x rank with L L^T = cov - R, where R is the Schur complement
// left after the last pivot, positive semidefinite with every diagonal entry
// <= relative_floor (default 1e-12) * max variance; |R_ij| <= sqrt(R_ii R_jj), so
// every entry of the sampled covariance is within residual_variance of cov's
// (reported as covariance_error). Along a line the joint covariance is
// numerically low rank (T = 100 points, 300 rows: rank ~ 45 at 1e-12), so a
// sample costs n * rank multiply-adds and rank standard normals instead of the
// n^2 / 2 and n of a full triangular factor. No jitter is added (a full Cholesky
// of such a matrix needed jitter of the same 1e-12 order before). A zero
// covariance gives the rank-0 factor (deterministic). Throws gpis::Error
// (Numerical) when cov is clearly not positive semidefinite.
//
// Speed and determinism: samples are drawn in blocks (2048 for sample_joint,
// MonteCarloOptions::chunk for the first contacts); block b draws its rank x B
// standard normals from its own ziggurat stream (normal_sampler.h) seeded by
// splitmix64(seed, b), and multiplies them by the factor in one BLAS-3 call
// (dgemm). Blocks run on `threads` threads (0: one per core); the output depends
// on the seed and the block size only, never on the thread count.
// monte_carlo_first_contact forms the f rows of each block, finds each sample's
// first crossing in the same pass, and evaluates the gradient rows of the same
// factor at the crossing with the same normals (an exact joint sample).
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "gpis/gp/gaussian_process.h"

namespace gpis::grasp {

// splitmix64 of (seed, block): the seed of block b's stream, so that every block has its own
// stream and a result does not depend on how blocks map to threads.
std::uint64_t block_seed(std::uint64_t seed, std::uint64_t block);

struct JointFactor {
  Eigen::VectorXd mean;
  Eigen::MatrixXd L;               // n x rank, rows in joint order: L L^T = cov - R (see above)
  int rank = 0;
  double residual_variance = 0.0;  // max_i R_ii (absolute): bound on |L L^T - cov| entrywise
  bool deterministic = false;      // zero covariance
};
JointFactor factor_joint(const gp::JointPrediction& joint, double relative_floor = 1e-12);

// N joint samples as columns (n x N, n = T (dim + 1) or T). Seeded; covariance_error
// receives the factor's residual_variance.
Eigen::MatrixXd sample_joint(const gp::JointPrediction& joint, Eigen::Index N, std::uint64_t seed,
                             double* covariance_error = nullptr, int threads = 1);

struct MonteCarloOptions {
  Eigen::Index samples = 100000;
  std::uint64_t seed = 1;
  Eigen::Index chunk = 4096;   // samples per GEMM block (each block its own seeded stream)
  bool normals = true;         // sample the normal at the crossing (needs gradients)
  int threads = 1;             // 0: one per core; the result does not depend on it
};

struct MonteCarloContact {
  Eigen::VectorXd contact_fraction;  // T: fraction of samples whose first f <= 0 is at k
  double p_miss = 0.0;               // fraction with f > 0 at every point
  Eigen::Index samples = 0;
  std::vector<int> contact_index;    // per contacting sample: k
  Eigen::MatrixXd normals;           // dim x contacts: inward unit normal at the crossing
                                     // (a zero column when grad f = 0 exactly: undefined)
  int zero_gradients = 0;            // such crossings (skip them when binning)
  double jitter_added = 0.0;         // 0: the low-rank factor adds no jitter
  double covariance_error = 0.0;     // the factor's residual_variance
  int rank = 0;                      // rank of the factor
};

MonteCarloContact monte_carlo_first_contact(const gp::JointPrediction& joint,
                                            const MonteCarloOptions& options = {});

}  // namespace gpis::grasp
