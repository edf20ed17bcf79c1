#include "gpis/grasp/monte_carlo.h"

#include <cblas.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <string>

#include "gpis/error.h"
#include "gpis/grasp/contact_distribution.h"
#include "gpis/grasp/normal_sampler.h"

namespace gpis::grasp {

namespace {
Eigen::Index joint_size(const gp::JointPrediction& joint) {
  Eigen::VectorXd m;
  Eigen::MatrixXd S;
  split_values(joint, m, S);  // size checks
  if (!joint.mean.allFinite() || !joint.cov.allFinite())
    throw usage_error("joint prediction: mean or covariance is not finite");
  return joint.mean.size();
}

// Z (column-major, leading dimension Z.rows()) holds standard normals; on
// return it holds L_top * Z, L_top the top-left rows x rows block of the lower
// triangular L (OpenBLAS dtrmm, in place).
void lower_times(const Eigen::MatrixXd& L, Eigen::MatrixXd& Z) {
  const auto n = static_cast<blasint>(Z.rows()), B = static_cast<blasint>(Z.cols());
  if (n == 0 || B == 0) return;
  cblas_dtrmm(CblasColMajor, CblasLeft, CblasLower, CblasNoTrans, CblasNonUnit, n, B, 1.0,
              L.data(), static_cast<blasint>(L.rows()), Z.data(), n);
}
}  // namespace

JointFactor factor_joint(const gp::JointPrediction& joint) {
  const Eigen::Index n = joint_size(joint);
  JointFactor out;
  out.mean = joint.mean;
  const double mean_var = joint.cov.diagonal().mean();
  if (!(mean_var > 0.0)) {
    if (joint.cov.cwiseAbs().maxCoeff() > 0.0)
      throw numerical_error("monte carlo: covariance has zero diagonal but non-zero entries");
    out.L = Eigen::MatrixXd::Zero(n, n);
    out.deterministic = true;
    return out;
  }
  for (double rel = 0.0; rel <= 1e-6 * (1.0 + 1e-9); rel = (rel == 0.0 ? 1e-12 : rel * 10.0)) {
    Eigen::MatrixXd A = joint.cov;
    A.diagonal().array() += rel * mean_var;
    Eigen::LLT<Eigen::MatrixXd> llt(A);
    if (llt.info() == Eigen::Success) {
      out.L = llt.matrixL();
      out.jitter_added = rel * mean_var;
      return out;
    }
  }
  throw numerical_error(
      "monte carlo: joint covariance not positive definite even with jitter 1e-6 * mean variance");
}

Eigen::MatrixXd sample_joint(const gp::JointPrediction& joint, Eigen::Index N, std::uint64_t seed,
                             double* jitter_added) {
  if (N < 1) throw usage_error("sample_joint: N must be >= 1");
  const JointFactor F = factor_joint(joint);
  if (jitter_added) *jitter_added = F.jitter_added;
  const Eigen::Index n = F.mean.size();
  Eigen::MatrixXd out(n, N);
  NormalSampler normal(seed);
  constexpr Eigen::Index kChunk = 2048;  // Z stays in cache-friendly reused memory
  Eigen::MatrixXd Z;
  for (Eigen::Index start = 0; start < N; start += kChunk) {
    const Eigen::Index B = std::min(kChunk, N - start);
    Z.resize(n, B);
    normal.fill(Z.data(), n * B);  // column j: the standard normals of sample start + j
    lower_times(F.L, Z);
    out.middleCols(start, B) = Z.colwise() + F.mean;
  }
  return out;
}

MonteCarloContact monte_carlo_first_contact(const gp::JointPrediction& joint,
                                            const MonteCarloOptions& options) {
  if (options.samples < 1) throw usage_error("monte carlo: samples must be >= 1");
  if (options.chunk < 1) throw usage_error("monte carlo: chunk must be >= 1");
  const bool normals = options.normals && joint.with_gradient;
  const JointFactor F = factor_joint(joint);
  const Eigen::Index T = joint.T;
  const int dim = joint.dim;
  MonteCarloContact out;
  out.jitter_added = F.jitter_added;
  out.samples = options.samples;
  out.contact_fraction = Eigen::VectorXd::Zero(T);
  Eigen::Index misses = 0;
  NormalSampler normal(options.seed);
  Eigen::MatrixXd Z, Fv;
  Eigen::VectorXd zg;
  std::vector<Eigen::VectorXd> normal_list;
  for (Eigen::Index start = 0; start < options.samples; start += options.chunk) {
    const Eigen::Index B = std::min(options.chunk, options.samples - start);
    Z.resize(T, B);
    normal.fill(Z.data(), T * B);
    Fv = Z;
    lower_times(F.L, Fv);  // f block of the joint sample (top-left T x T of L)
    Fv.colwise() += F.mean.head(T);
    for (Eigen::Index j = 0; j < B; ++j) {
      Eigen::Index k = 0;
      while (k < T && Fv(k, j) > 0.0) ++k;
      if (k == T) {
        ++misses;
        continue;
      }
      out.contact_fraction(k) += 1.0;
      out.contact_index.push_back(static_cast<int>(k));
      if (!normals) continue;
      // Gradient rows of the joint factor at point k use z_f and the first (k+1) dim
      // gradient normals: draw just those.
      const Eigen::Index used = (k + 1) * dim;
      zg.resize(used);
      normal.fill(zg.data(), used);
      Eigen::VectorXd g(dim);
      for (int i = 0; i < dim; ++i) {
        const Eigen::Index row = T + k * dim + i;
        g(i) = F.mean(row) + F.L.row(row).head(T).dot(Z.col(j)) +
               F.L.row(row).segment(T, used).dot(zg);
      }
      const double norm = g.norm();
      if (norm > 0.0) {
        normal_list.push_back(-g / norm);  // inward normal
      } else {
        normal_list.push_back(Eigen::VectorXd::Zero(dim));
        ++out.zero_gradients;
      }
    }
  }
  out.contact_fraction /= static_cast<double>(options.samples);
  out.p_miss = static_cast<double>(misses) / static_cast<double>(options.samples);
  out.normals.resize(dim, static_cast<Eigen::Index>(normal_list.size()));
  for (std::size_t i = 0; i < normal_list.size(); ++i)
    out.normals.col(static_cast<Eigen::Index>(i)) = normal_list[i];
  return out;
}

}  // namespace gpis::grasp
