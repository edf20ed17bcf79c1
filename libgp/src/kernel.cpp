// Stationary radial kernels: one template over the radial profile (hot loops
// inlined and vectorised), behind the run-time Kernel interface.
#include "gpis/gp/kernel.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "gpis/error.h"
#include "kernel_profiles.h"
#include "parallel_work.h"

namespace gpis::gp {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

Kernel::Kernel(int dim, int num_length_scales) : dim_(dim) {
  const int p = 1 + num_length_scales;
  log_params_ = VectorXd::Zero(p);  // sigma_f = 1, l = 1
  lower_ = VectorXd::Constant(p, std::log(1e-3));
  upper_ = VectorXd::Constant(p, std::log(1e3));
}

void Kernel::set_log_params(const VectorXd& theta) {
  if (theta.size() != log_params_.size())
    throw usage_error("kernel " + name() + ": expected " + std::to_string(log_params_.size()) +
                      " hyperparameters, got " + std::to_string(theta.size()));
  if (!theta.allFinite()) throw usage_error("kernel " + name() + ": hyperparameters must be finite");
  log_params_ = theta;
}

void Kernel::set_bounds(const VectorXd& lower, const VectorXd& upper) {
  if (lower.size() != log_params_.size() || upper.size() != log_params_.size())
    throw usage_error("kernel " + name() + ": bounds need " + std::to_string(log_params_.size()) + " entries");
  const auto names = param_names();
  for (Index i = 0; i < lower.size(); ++i) {
    if (!std::isfinite(lower[i]) || !std::isfinite(upper[i]) || !(lower[i] < upper[i]))
      throw usage_error("bounds of " + names[static_cast<size_t>(i)] + ": lower (" +
                        std::to_string(std::exp(lower[i])) + ") must be below upper (" +
                        std::to_string(std::exp(upper[i])) + ")");
  }
  lower_ = lower;
  upper_ = upper;
}

std::vector<std::string> Kernel::param_names() const {
  std::vector<std::string> names{"log_sigma_f"};
  if (num_params() == 2) {
    names.push_back(scaled_support() < std::numeric_limits<double>::infinity() ? "log_support" : "log_length");
  } else {
    for (int i = 1; i < num_params(); ++i) names.push_back("log_length_" + std::to_string(i - 1));
  }
  return names;
}

double Kernel::signal_variance() const { return std::exp(2 * log_params_[0]); }

double Kernel::length_scale(int i) const {
  return std::exp(log_params_[num_params() == 2 ? 1 : 1 + i]);
}

double Kernel::support_radius() const {
  if (!std::isfinite(scaled_support())) return std::numeric_limits<double>::infinity();
  double l = 0;
  for (int i = 0; i < dim_; ++i) l = std::max(l, length_scale(i));
  return l * scaled_support();
}

namespace {

template <class Profile>
class StationaryKernel final : public Kernel {
 public:
  StationaryKernel(int dim, bool ard) : Kernel(dim, ard ? dim : 1) {}

  std::unique_ptr<Kernel> clone() const override { return std::make_unique<StationaryKernel>(*this); }
  std::string name() const override { return Profile::name; }
  double scaled_support() const override { return Profile::support; }

  double value(const double* x, const double* y) const override {
    return signal_variance() * Profile::at(scaled_sq_dist(x, y)).g;
  }

  void block(const double* x, const double* y, Eigen::Ref<MatrixXd> B) const override {
    double d[3], w[3];
    const double s = differences(x, y, d, w);
    const auto g = Profile::at(s);
    const double sf2 = signal_variance();
    B(0, 0) = sf2 * g.g;
    for (int i = 0; i < dim_; ++i) {
      B(i + 1, 0) = sf2 * g.g1 * 2 * w[i] * d[i];
      B(0, i + 1) = -B(i + 1, 0);
      for (int j = 0; j < dim_; ++j) {
        B(i + 1, j + 1) = -sf2 * (4 * g.g2 * w[i] * w[j] * d[i] * d[j] + (i == j ? 2 * g.g1 * w[i] : 0.0));
      }
    }
  }

  void value_param_gradient(const double* x, const double* y, double* dk) const override {
    double d[3], w[3];
    const double s = differences(x, y, d, w);
    const auto g = Profile::at(s);
    const double sf2 = signal_variance();
    dk[0] = 2 * sf2 * g.g;
    if (num_params() == 2) {
      dk[1] = sf2 * g.g1 * (-2 * s);
    } else {
      for (int m = 0; m < dim_; ++m) dk[1 + m] = sf2 * g.g1 * (-2 * w[m] * d[m] * d[m]);
    }
  }

  void block_param_gradient(const double* x, const double* y, int p, Eigen::Ref<MatrixXd> dB) const override {
    if (p == 0) {
      block(x, y, dB);
      dB *= 2;
      return;
    }
    double d[3], w[3], a[3];
    const double s = differences(x, y, d, w);
    const auto g = Profile::at(s);
    const double sf2 = signal_variance();
    // a_i = d w_i / d log l_m;  S = ds / d log l_m = sum_i a_i d_i^2.
    double S = 0;
    for (int i = 0; i < dim_; ++i) {
      a[i] = (num_params() == 2 || i == p - 1) ? -2 * w[i] : 0.0;
      S += a[i] * d[i] * d[i];
    }
    dB(0, 0) = sf2 * g.g1 * S;
    for (int i = 0; i < dim_; ++i) {
      dB(i + 1, 0) = sf2 * (g.g2 * S * 2 * w[i] * d[i] + g.g1 * 2 * a[i] * d[i]);
      dB(0, i + 1) = -dB(i + 1, 0);
      for (int j = 0; j < dim_; ++j) {
        double v = 4 * g.g3 * S * w[i] * w[j] * d[i] * d[j] + 4 * g.g2 * (a[i] * w[j] + w[i] * a[j]) * d[i] * d[j];
        if (i == j) v += 2 * g.g2 * S * w[i] + 2 * g.g1 * a[i];
        dB(i + 1, j + 1) = -sf2 * v;
      }
    }
  }

  void gram(const Points& X, const Points& Y, MatrixXd& K) const override {
    check_points(X);
    check_points(Y);
    const Index n = X.cols(), m = Y.cols();
    K.resize(n, m);
    const MatrixXd Xs = scaled_rows(X), Ys = scaled_rows(Y);
    const double sf2 = signal_variance();
    // Threads over blocks of rows for every column, so that one or a few columns
    // (a subset method's selection asks one at a time) are parallel too.
    constexpr Index kRows = 4096;
    const Index row_blocks = (n + kRows - 1) / kRows;
    const bool threads = worth_threads(static_cast<double>(n) * static_cast<double>(m));
#pragma omp parallel for collapse(2) schedule(static) if (threads)
    for (Index j = 0; j < m; ++j) {
      for (Index b = 0; b < row_blocks; ++b) {
        const Index r0 = b * kRows, len = std::min(kRows, n - r0);
        Eigen::ArrayXd s = (Xs.col(0).segment(r0, len).array() - Ys(j, 0)).square();
        for (int k = 1; k < dim_; ++k) s += (Xs.col(k).segment(r0, len).array() - Ys(j, k)).square();
        K.col(j).segment(r0, len) = sf2 * Profile::value(s);
      }
    }
  }

  void gram_symmetric(const Points& X, MatrixXd& K, bool full) const override {
    check_points(X);
    const Index n = X.cols();
    K.resize(n, n);
    const MatrixXd Xs = scaled_rows(X);
    const double sf2 = signal_variance();
    const bool threads = worth_threads(0.5 * static_cast<double>(n) * static_cast<double>(n));
#pragma omp parallel for schedule(dynamic, 32) if (threads)
    for (Index j = 0; j < n; ++j) {
      const Index len = n - j;
      Eigen::ArrayXd s = (Xs.col(0).segment(j, len).array() - Xs(j, 0)).square();
      for (int k = 1; k < dim_; ++k) s += (Xs.col(k).segment(j, len).array() - Xs(j, k)).square();
      K.col(j).segment(j, len) = sf2 * Profile::value(s);
    }
    if (full) K.triangularView<Eigen::StrictlyUpper>() = K.transpose();
  }

  VectorXd contract_param_gradient(const Points& X, const MatrixXd& W) const override {
    check_points(X);
    const Index n = X.cols();
    if (W.rows() != n || W.cols() != n) throw usage_error("contract_param_gradient: W has the wrong size");
    const MatrixXd Xs = scaled_rows(X);
    const double sf2 = signal_variance();
    const int P = num_params();
    MatrixXd partial(P, n);  // per-column partial sums, added in order: deterministic
    const bool threads = worth_threads(0.5 * static_cast<double>(n) * static_cast<double>(n));
#pragma omp parallel for schedule(dynamic, 32) if (threads)
    for (Index j = 0; j < n; ++j) {
      const Index len = n - j;
      Eigen::ArrayXd weight = 2 * W.col(j).segment(j, len).array();
      weight[0] *= 0.5;  // the diagonal counts once
      Eigen::ArrayXXd D(len, dim_);
      for (int k = 0; k < dim_; ++k) D.col(k) = (Xs.col(k).segment(j, len).array() - Xs(j, k)).square();
      const Eigen::ArrayXd s = D.rowwise().sum();
      partial(0, j) = 2 * sf2 * (weight * Profile::value(s)).sum();
      const Eigen::ArrayXd ws = weight * Profile::slope(s);
      if (P == 2) {
        partial(1, j) = sf2 * (ws * (-2 * s)).sum();
      } else {
        for (int k = 0; k < dim_; ++k) partial(1 + k, j) = sf2 * (ws * (-2 * D.col(k))).sum();
      }
    }
    VectorXd out = VectorXd::Zero(P);
    for (Index j = 0; j < n; ++j) out += partial.col(j);
    return out;
  }

 private:
  double scaled_sq_dist(const double* x, const double* y) const {
    double s = 0;
    for (int i = 0; i < dim_; ++i) {
      const double t = (x[i] - y[i]) / length_scale(i);
      s += t * t;
    }
    return s;
  }
  // d = x - y, w_i = 1 / l_i^2; returns s.
  double differences(const double* x, const double* y, double* d, double* w) const {
    double s = 0;
    for (int i = 0; i < dim_; ++i) {
      d[i] = x[i] - y[i];
      const double l = length_scale(i);
      w[i] = 1.0 / (l * l);
      s += w[i] * d[i] * d[i];
    }
    return s;
  }
  // n x dim matrix of coordinates divided by their length scales (contiguous per dimension).
  MatrixXd scaled_rows(const Points& X) const {
    MatrixXd Xs = X.transpose();
    for (int k = 0; k < dim_; ++k) Xs.col(k) /= length_scale(k);
    return Xs;
  }
  void check_points(const Points& X) const {
    if (X.rows() != dim_)
      throw usage_error("kernel " + name() + " is " + std::to_string(dim_) + "-D but points have " +
                        std::to_string(X.rows()) + " coordinates");
  }
};

template <class Profile>
std::unique_ptr<Kernel> make(int dim, bool ard) {
  return std::make_unique<StationaryKernel<Profile>>(dim, ard);
}

}  // namespace

std::vector<std::string> Kernel::Names() {
  return {"se", "matern32", "matern52", "thinplate", "wendland2", "wendland4"};
}

std::unique_ptr<Kernel> Kernel::Create(const std::string& name, int dim, bool ard) {
  if (dim < 1 || dim > 3) throw usage_error("kernel dimension must be 1, 2 or 3 (got " + std::to_string(dim) + ")");
  if (name == "se") return make<profiles::SquaredExponential>(dim, ard);
  if (name == "matern32") return make<profiles::Matern32>(dim, ard);
  if (name == "matern52") return make<profiles::Matern52>(dim, ard);
  if (name == "thinplate") return make<profiles::ThinPlate>(dim, ard);
  if (name == "wendland2" || name == "wendland") return make<profiles::Wendland2>(dim, ard);
  if (name == "wendland4") return make<profiles::Wendland4>(dim, ard);
  throw usage_error("--kernel: unknown kernel '" + name +
                    "' (expected se, matern32, matern52, thinplate, wendland2 or wendland4)");
}

std::unique_ptr<Kernel> Kernel::Create(const std::string& name, int dim) {
  // ARD for the global kernels; one support radius for the compact ones.
  const bool compact = name == "thinplate" || name.rfind("wendland", 0) == 0;
  return Create(name, dim, !compact);
}

}  // namespace gpis::gp
