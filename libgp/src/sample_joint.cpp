// Posterior shapes drawn jointly at many points by Matheron's rule (GaussianProcess::sample_joint).
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <mutex>
#include <random>
#include <sstream>
#include <thread>

#include "gpis/cancelled.h"
#include "gpis/error.h"
#include "gpis/gp/compact_gram.h"
#include "gpis/gp/gaussian_process.h"
#include "gpis/solvers/blas_threads.h"
#include "gpis/solvers/sparse_covariance_root.h"

namespace gpis::gp {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using Sparse = Eigen::SparseMatrix<double>;

namespace {
double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
// Column blocks of the draws: fixed, so that every block's products are the same calls on any
// thread count; each block's normals from its own stream of the seed.
constexpr Index kSampleBlock = 64;
}  // namespace

bool GaussianProcess::samples_jointly(std::string* why) const {
  const auto no = [&](const std::string& reason) {
    if (why) *why = reason;
    return false;
  };
  if (!fitted_) return no("the model is not fitted");
  if (!std::isfinite(kernel_->support_radius())) return no("kernel " + kernel_->name() + " has no compact support");
  if (data_.num_gradients() > 0) return no("the model has gradient observations");
  if (weighted_alpha_.size() > 0) return no("the back end weights a subset of the observations");
  const std::string back_end = solver_->name();
  if (back_end != "sparse" && back_end != "dense") return no("back end " + back_end + " does not solve A exactly");
  return true;
}

JointSamples GaussianProcess::sample_joint(const Points& Q, Index gradients_from, Index samples, std::uint64_t seed,
                                           const JointSampleOptions& options) const {
  std::string why;
  if (!samples_jointly(&why)) throw usage_error("shared posterior shapes: " + why);
  if (Q.rows() != data_.dim || Q.cols() < 1) throw usage_error("shared posterior shapes: the points must be " + std::to_string(data_.dim) + " x q, q >= 1");
  if (!Q.allFinite()) throw usage_error("shared posterior shapes: a point is not finite");
  if (gradients_from < 0 || gradients_from > Q.cols()) throw usage_error("shared posterior shapes: gradients_from out of range");
  if (samples < 1) throw usage_error("shared posterior shapes: samples must be >= 1");
  if (options.jitters.empty()) throw usage_error("shared posterior shapes: no jitter to try");
  const int dim = data_.dim;
  const Index n = data_.num_values(), q = Q.cols(), m = q + (q - gradients_from) * dim;
  JointSamples out;
  out.gradients_from = gradients_from;
  out.prior_size = n + m;

  // The prior over [observations; Q's entries]; its observations' block is the back end's A.
  auto t0 = std::chrono::steady_clock::now();
  const VectorXd noise = noise_scale_ * noise_scale_ * data_.noise_var + VectorXd::Constant(n, solver_->summary().jitter);
  const Sparse M0 = compact_joint_prior_lower(*kernel_, *observation_index(), noise, Q, gradients_from);
  const Sparse KQX = M0.bottomLeftCorner(m, n);
  out.prior_entries = static_cast<double>(M0.nonZeros());
  out.assemble_seconds = seconds_since(t0);

  t0 = std::chrono::steady_clock::now();
  solvers::SparseCovarianceRoot root;
  if (root.analyzePattern(M0) != Eigen::Success) throw numerical_error("shared posterior shapes: " + root.message());
  out.factor_entries = root.factor_entries();
  if (options.analyse_only || (options.max_factor_entries > 0 && out.factor_entries > options.max_factor_entries)) {
    out.factor_seconds = seconds_since(t0);
    return out;  // over the budget: no shapes (JointSamples::values empty)
  }
  Sparse M = M0;
  for (std::size_t a = 0; a < options.jitters.size(); ++a) {
    if (options.cancelled && options.cancelled()) throw Cancelled("shared posterior shapes: cancelled");
    const double eps = options.jitters[a];
    for (Index j = n; j < n + m; ++j) {  // the diagonal is each column's first stored entry
      const int p = M0.outerIndexPtr()[j];
      M.valuePtr()[p] = M0.valuePtr()[p] * (1.0 + eps);
    }
    if (root.factorize(M) == Eigen::Success) {
      out.jitter = eps;
      out.jitter_attempts = static_cast<int>(a);
      break;
    }
    if (a + 1 == options.jitters.size()) {
      std::ostringstream text;
      text << "shared posterior shapes: the joint prior of the observations and " << q
           << " points is not positive definite even with jitter " << eps << " x each point's prior variance (" << root.message() << ")";
      throw numerical_error(text.str());
    }
  }
  out.factor_seconds = seconds_since(t0);

  // f_s(Q) = mean(Q) + w_Q - K_QX A^{-1} w_X, block by block.
  t0 = std::chrono::steady_clock::now();
  VectorXd mean(m);
  {
    const VectorXd all = predict_mean(Q, true);  // q values, then every point's gradient
    mean.head(q) = all.head(q);
    mean.tail(m - q) = all.segment(q + gradients_from * dim, m - q);
  }
  out.values.resize(m, samples);
  const Index blocks = (samples + kSampleBlock - 1) / kSampleBlock;
  std::atomic<Index> next{0};
  std::exception_ptr failure;
  std::mutex failure_mutex;
  const auto work = [&] {
    const solvers::OpenMpThreads serial(1);
    for (Index b = next++; b < blocks; b = next++) {
      try {
        if (options.cancelled && options.cancelled()) throw Cancelled("shared posterior shapes: cancelled");
        const Index first = b * kSampleBlock, len = std::min(kSampleBlock, samples - first);
        std::mt19937_64 rng(seed ^ (0x9e3779b97f4a7c15ull * static_cast<std::uint64_t>(b + 1)));
        std::normal_distribution<double> normal;
        MatrixXd Z(n + m, len);
        for (Index j = 0; j < len; ++j)
          for (Index i = 0; i < n + m; ++i) Z(i, j) = normal(rng);
        const MatrixXd W = root.multiply(Z);
        const MatrixXd V = solver_->solve(W.topRows(n));
        MatrixXd F = W.bottomRows(m);
        F -= KQX * V;
        F.colwise() += mean;
        out.values.middleCols(first, len) = F;
      } catch (...) {
        const std::lock_guard<std::mutex> lock(failure_mutex);
        if (!failure) failure = std::current_exception();
        next = blocks;
      }
    }
  };
  {
    const solvers::BlasThreads blas(1);  // parallel over blocks; each block's products the same calls
    const int threads = static_cast<int>(std::clamp<Index>(options.threads < 1 ? 1 : options.threads, 1, blocks));
    std::vector<std::thread> pool;
    for (int t = 1; t < threads; ++t) pool.emplace_back(work);
    work();
    for (auto& t : pool) t.join();
  }
  if (failure) std::rethrow_exception(failure);
  out.draw_seconds = seconds_since(t0);
  return out;
}

}  // namespace gpis::gp
