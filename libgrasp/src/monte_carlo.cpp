#include "gpis/grasp/monte_carlo.h"

#include <cblas.h>
#if defined(__linux__)
#endif

#include <algorithm>
#include <cstdint>
#include <string>
#include <thread>

#include "gpis/error.h"
#include "gpis/grasp/contact_distribution.h"
#include "gpis/grasp/normal_sampler.h"
#include "gpis/solvers/inducing_selection.h"
#include "parallel_blocks.h"

namespace gpis::grasp {

std::uint64_t block_seed(std::uint64_t seed, std::uint64_t block) {
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ull * (block + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

namespace {
Eigen::Index joint_size(const gp::JointPrediction& joint) {
  Eigen::VectorXd m;
  Eigen::MatrixXd S;
  split_values(joint, m, S);  // size checks
  if (!joint.mean.allFinite() || !joint.cov.allFinite())
    throw usage_error("joint prediction: mean or covariance is not finite");
  return joint.mean.size();
}

// Y = rows [row0, row0 + m) of F.L times Z (rank x B), plus the mean (one BLAS-3 call).
void factor_times(const JointFactor& F, Eigen::Index row0, Eigen::Index m, const Eigen::MatrixXd& Z,
                  Eigen::MatrixXd& Y) {
  const Eigen::Index B = Z.cols(), r = F.L.cols();
  Y.resize(m, B);
  if (r == 0 || m == 0 || B == 0) {
    Y.setZero();
  } else {
    cblas_dgemm(CblasColMajor, CblasNoTrans, CblasNoTrans, static_cast<blasint>(m), static_cast<blasint>(B),
                static_cast<blasint>(r), 1.0, F.L.data() + row0, static_cast<blasint>(F.L.rows()), Z.data(),
                static_cast<blasint>(r), 0.0, Y.data(), static_cast<blasint>(m));
  }
  Y.colwise() += F.mean.segment(row0, m);
}

}  // namespace

JointFactor factor_joint(const gp::JointPrediction& joint, double relative_floor) {
  const Eigen::Index n = joint_size(joint);
  if (!(relative_floor >= 0.0) || !(relative_floor < 1.0))
    throw usage_error("monte carlo: relative_floor must lie in [0, 1)");
  JointFactor out;
  out.mean = joint.mean;
  const Eigen::VectorXd diag = joint.cov.diagonal();
  if (!(diag.maxCoeff() > 0.0)) {
    if (joint.cov.cwiseAbs().maxCoeff() > 0.0)
      throw numerical_error("monte carlo: covariance has zero diagonal but non-zero entries");
    out.L = Eigen::MatrixXd::Zero(n, 0);
    out.deterministic = true;
    return out;
  }
  if ((diag.array() < 0.0).any()) throw numerical_error("monte carlo: joint covariance has a negative variance");
  const Eigen::MatrixXd& S = joint.cov;
  const solvers::PivotedCholesky pc = solvers::pivoted_cholesky(
      diag, [&S](Eigen::Index j) -> Eigen::VectorXd { return S.col(j); }, static_cast<int>(n), relative_floor,
      false);
  out.L = pc.L;
  out.rank = static_cast<int>(pc.L.cols());
  out.residual_variance = pc.residual_diagonal.size() ? pc.residual_diagonal.maxCoeff() : 0.0;
  // A pivot that leaves a clearly negative Schur complement means cov is not PSD.
  const Eigen::VectorXd exact_residual = diag - pc.L.rowwise().squaredNorm();
  if (exact_residual.minCoeff() < -1e-8 * diag.maxCoeff())
    throw numerical_error("monte carlo: joint covariance is not positive semidefinite");
  return out;
}

Eigen::MatrixXd sample_joint(const gp::JointPrediction& joint, Eigen::Index N, std::uint64_t seed,
                             double* covariance_error, int threads) {
  if (N < 1) throw usage_error("sample_joint: N must be >= 1");
  const int nthreads = detail::resolve_threads(threads, "monte carlo");
  const JointFactor F = factor_joint(joint);
  if (covariance_error) *covariance_error = F.residual_variance;
  const Eigen::Index n = F.mean.size(), r = F.L.cols();
  Eigen::MatrixXd out(n, N);
  solvers::advise_huge_pages(out.data(), sizeof(double) * static_cast<std::size_t>(out.size()));
  constexpr Eigen::Index kChunk = 2048;
  detail::for_blocks(N, kChunk, nthreads, [&](Eigen::Index b, Eigen::Index start, Eigen::Index B) {
    NormalSampler normal(block_seed(seed, static_cast<std::uint64_t>(b)));
    Eigen::MatrixXd Z(r, B), Y;
    normal.fill(Z.data(), r * B);  // column j: the standard normals of sample start + j
    factor_times(F, 0, n, Z, Y);
    out.middleCols(start, B) = Y;
  });
  return out;
}

MonteCarloContact monte_carlo_first_contact(const gp::JointPrediction& joint,
                                            const MonteCarloOptions& options) {
  if (options.samples < 1) throw usage_error("monte carlo: samples must be >= 1");
  if (options.chunk < 1) throw usage_error("monte carlo: chunk must be >= 1");
  const int nthreads = detail::resolve_threads(options.threads, "monte carlo");
  const bool normals = options.normals && joint.with_gradient;
  // Without normals only f is needed: factor its block alone (lower rank than the f rows
  // of the joint factor, hence fewer normals and multiply-adds per sample).
  gp::JointPrediction values;
  if (!normals && joint.with_gradient) {
    (void)joint_size(joint);  // size checks on the full prediction
    values.dim = joint.dim;
    values.T = joint.T;
    values.with_gradient = false;
    values.mean = joint.mean.head(joint.T);
    values.cov = joint.cov.topLeftCorner(joint.T, joint.T);
  }
  const JointFactor F = factor_joint(!normals && joint.with_gradient ? values : joint);
  const Eigen::Index T = joint.T, r = F.L.cols();
  const int dim = joint.dim;
  const Eigen::Index blocks = (options.samples + options.chunk - 1) / options.chunk;
  // Per block: first-crossing index per sample (T = miss) and the normals of its crossings.
  std::vector<std::vector<int>> first(static_cast<std::size_t>(blocks));
  std::vector<Eigen::MatrixXd> block_normals(static_cast<std::size_t>(blocks));
  std::vector<int> block_zero(static_cast<std::size_t>(blocks), 0);
  detail::for_blocks(options.samples, options.chunk, nthreads, [&](Eigen::Index b, Eigen::Index, Eigen::Index B) {
    NormalSampler normal(block_seed(options.seed, static_cast<std::uint64_t>(b)));
    Eigen::MatrixXd Z(r, B), Fv;
    normal.fill(Z.data(), r * B);
    factor_times(F, 0, T, Z, Fv);  // f at the T line points, one column per sample
    auto& k_of = first[static_cast<std::size_t>(b)];
    k_of.resize(static_cast<std::size_t>(B));
    Eigen::Index contacts = 0;
    for (Eigen::Index j = 0; j < B; ++j) {
      const double* f = Fv.col(j).data();
      Eigen::Index k = 0;
      while (k < T && f[k] > 0.0) ++k;
      k_of[static_cast<std::size_t>(j)] = static_cast<int>(k);
      if (k < T) ++contacts;
    }
    if (!normals) return;
    // grad f at the crossing: the gradient rows of the same factor times the same z
    // (an exact joint sample of (f, grad f)).
    Eigen::MatrixXd& Nb = block_normals[static_cast<std::size_t>(b)];
    Nb.resize(dim, contacts);
    Eigen::Index c = 0;
    Eigen::VectorXd g(dim);
    for (Eigen::Index j = 0; j < B; ++j) {
      const Eigen::Index k = k_of[static_cast<std::size_t>(j)];
      if (k == T) continue;
      for (int i = 0; i < dim; ++i) {
        const Eigen::Index row = T + k * dim + i;
        g(i) = F.mean(row) + (r > 0 ? F.L.row(row).dot(Z.col(j)) : 0.0);
      }
      const double norm = g.norm();
      if (norm > 0.0) {
        Nb.col(c) = -g / norm;  // inward normal
      } else {
        Nb.col(c).setZero();
        ++block_zero[static_cast<std::size_t>(b)];
      }
      ++c;
    }
  });
  MonteCarloContact out;
  out.jitter_added = 0.0;
  out.covariance_error = F.residual_variance;
  out.rank = F.rank;
  out.samples = options.samples;
  out.contact_fraction = Eigen::VectorXd::Zero(T);
  Eigen::Index misses = 0, contacts = 0;
  for (const auto& ks : first)
    for (int k : ks) {
      if (k == T) {
        ++misses;
      } else {
        out.contact_fraction(k) += 1.0;
        out.contact_index.push_back(k);
        ++contacts;
      }
    }
  out.contact_fraction /= static_cast<double>(options.samples);
  out.p_miss = static_cast<double>(misses) / static_cast<double>(options.samples);
  out.normals.resize(dim, normals ? contacts : 0);
  Eigen::Index c = 0;
  for (std::size_t b = 0; normals && b < block_normals.size(); ++b) {
    out.normals.middleCols(c, block_normals[b].cols()) = block_normals[b];
    c += block_normals[b].cols();
    out.zero_gradients += block_zero[b];
  }
  return out;
}

}  // namespace gpis::grasp
