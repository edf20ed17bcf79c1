#include "gpis/gp/gaussian_process.h"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <vector>

#include "gpis/error.h"
#include "gpis/gp/compact_gram.h"
#include "gpis/solvers/gram.h"
#include "parallel_work.h"

namespace gpis::gp {

using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {
constexpr Index kQueryChunk = 1024;
// Queries per block of the dense cross covariance: at most kQueryChunk, and at most
// about 2^26 entries (512 MB) however many observations there are.
Index query_chunk(Index observations, int width) {
  const Index cap = (Index{1} << 26) / std::max<Index>(1, observations * width);
  return std::clamp<Index>(cap, 1, kQueryChunk);
}
}  // namespace

// ---------------------------------------------------------------- prior mean
PriorMean PriorMean::Parse(const std::string& text, const std::string& who) {
  PriorMean m;
  if (text == "zero") {
    m.kind = Kind::Zero;
  } else if (text == "max") {
    m.kind = Kind::MaxObserved;
  } else {
    char* end = nullptr;
    const double v = std::strtod(text.c_str(), &end);
    if (text.empty() || end == nullptr || *end != '\0' || !std::isfinite(v))
      throw usage_error(who + ": expected 'zero', 'max' or a finite number (got '" + text + "')");
    m.kind = Kind::Constant;
    m.value = v;
  }
  return m;
}

std::string PriorMean::to_string() const {
  switch (kind) {
    case Kind::Zero: return "zero";
    case Kind::MaxObserved: return "max";
    case Kind::Constant: return std::to_string(value);
    case Kind::Ellipsoid: return "ellipsoid";
  }
  return "max";
}

PriorMean PriorMean::FitEllipsoid(const Eigen::MatrixXd& P, Extent extent) {
  const Index dim = P.rows();
  if (dim < 1 || P.cols() < dim + 1)
    throw usage_error("ellipsoid prior: needs at least " + std::to_string(dim + 1) + " surface points, got " +
                      std::to_string(P.cols()));
  if (!P.allFinite()) throw usage_error("ellipsoid prior: a surface point is not finite");
  const VectorXd mean = P.rowwise().mean();
  const MatrixXd centred = P.colwise() - mean;
  const Eigen::SelfAdjointEigenSolver<MatrixXd> eig(centred * centred.transpose());
  PriorMean m;
  m.kind = Kind::Ellipsoid;
  m.axes = eig.eigenvectors();
  const MatrixXd local = m.axes.transpose() * centred;  // dim x n
  const VectorXd lo = local.rowwise().minCoeff(), hi = local.rowwise().maxCoeff();
  m.center = mean + m.axes * (0.5 * (lo + hi));
  m.radii = 0.5 * (hi - lo);
  const double largest = m.radii.maxCoeff();
  if (!(largest > 0.0)) throw usage_error("ellipsoid prior: the surface points do not span an extent");
  m.radii = m.radii.cwiseMax((extent == Extent::RaiseUnseen ? 0.5 : 1e-3) * largest);
  return m;
}

namespace {
// At most `most` columns of P, evenly spaced in its order.
MatrixXd evenly_spaced_columns(const MatrixXd& P, Index most) {
  if (P.cols() <= most) return P;
  MatrixXd out(P.rows(), most);
  for (Index j = 0; j < most; ++j) out.col(j) = P.col(j * P.cols() / most);
  return out;
}

double share_inside(const PriorMean& m, const MatrixXd& points) {
  Index inside = 0;
  for (Index j = 0; j < points.cols(); ++j) inside += m.ellipsoid_at(points.col(j).data(), nullptr) < 0.0;
  return points.cols() > 0 ? static_cast<double>(inside) / static_cast<double>(points.cols()) : 0.0;
}
}  // namespace

PriorMean PriorMean::FitEllipsoid(const MatrixXd& P, const MatrixXd& outside, EllipsoidPlacement* placement, Extent extent) {
  PriorMean m = FitEllipsoid(P, extent);
  const Index dim = P.rows();
  EllipsoidPlacement report;
  report.shift = VectorXd::Zero(dim);
  if (outside.cols() > 0) {
    if (outside.rows() != dim)
      throw usage_error("ellipsoid prior: the outside points must be " + std::to_string(dim) + "-D");
    if (!outside.allFinite()) throw usage_error("ellipsoid prior: an outside point is not finite");
    report.outside_inside_before = share_inside(m, outside);
    const MatrixXd surface = evenly_spaced_columns(P, kFitPoints), free = evenly_spaced_columns(outside, kFitPoints);
    const auto objective = [&](const PriorMean& shape) {
      double s = 0.0, o = 0.0;
      for (Index j = 0; j < surface.cols(); ++j) s += std::pow(shape.ellipsoid_at(surface.col(j).data(), nullptr), 2);
      for (Index j = 0; j < free.cols(); ++j)
        o += std::pow(std::min(0.0, shape.ellipsoid_at(free.col(j).data(), nullptr)), 2);
      return s / static_cast<double>(surface.cols()) +
             kOutsideWeight * kOutsideWeight * o / static_cast<double>(free.cols());
    };
    // The seen extent along each axis (as in the extent fit); a raised radius exceeds its half.
    const MatrixXd local = m.axes.transpose() * (P.colwise() - m.center);
    const VectorXd lo = local.rowwise().minCoeff(), hi = local.rowwise().maxCoeff();
    for (Index i = 0; i < dim; ++i) {
      const double slack = m.radii[i] - 0.5 * (hi[i] - lo[i]);  // how far the centre may move either way
      if (!(slack > 1e-12 * m.radii[i])) continue;
      ++report.raised;
      const VectorXd start = m.center;
      double best = std::numeric_limits<double>::infinity(), best_shift = 0.0;
      PriorMean trial = m;
      for (int k = 0; k < kShiftPositions; ++k) {
        const double shift = slack * (2.0 * k / (kShiftPositions - 1) - 1.0);
        trial.center = start + shift * m.axes.col(i);
        const double value = objective(trial);
        if (value < best) {
          best = value;
          best_shift = shift;
        }
      }
      m.center = start + best_shift * m.axes.col(i);
      report.shift[i] = best_shift;
    }
    report.outside_inside_after = share_inside(m, outside);
  }
  if (placement) *placement = report;
  return m;
}

void PriorMean::validate(int dim) const {
  if (kind != Kind::Ellipsoid) return;
  if (center.size() != dim || radii.size() != dim || axes.rows() != dim || axes.cols() != dim)
    throw usage_error("ellipsoid prior: centre, radii and axes must be " + std::to_string(dim) + "-D");
  if (!center.allFinite() || !axes.allFinite() || !(radii.array() > 0.0).all() || !radii.allFinite())
    throw usage_error("ellipsoid prior: the centre and axes must be finite and the radii finite and > 0");
  if (!(axes.transpose() * axes).isIdentity(1e-8)) throw usage_error("ellipsoid prior: the axes are not orthonormal");
}

double PriorMean::ellipsoid_at(const double* x, double* gradient) const {
  // q = |u|, u = M (x - c), M = diag(1/r) R^T; m = (q - 1) / |grad q| = (q^2 - q) / |a|, a = M^T u
  // (Taubin's first-order distance: grows like the distance along every axis), floored at -r_min
  // (a flat core: the ratio has no limit at the centre).
  const Index dim = center.size();
  const double r_min = radii.minCoeff();
  const Eigen::Map<const VectorXd> p(x, dim);
  const VectorXd u = (axes.transpose() * (p - center)).cwiseQuotient(radii);
  const VectorXd a = axes * u.cwiseQuotient(radii);
  const double q = u.norm(), norm_a = a.norm();
  const double m = norm_a > 0.0 ? (q * q - q) / norm_a : -r_min;
  if (!(m > -r_min)) {
    if (gradient)
      for (Index i = 0; i < dim; ++i) gradient[i] = 0.0;
    return -r_min;
  }
  if (gradient) {
    // grad (q^2 - q) = 2a - a/q; grad |a| = S a / |a|, S = M^T M = R diag(1/r^2) R^T.
    const VectorXd Sa = axes * (axes.transpose() * a).cwiseQuotient(radii.cwiseProduct(radii));
    const VectorXd g = ((2.0 - 1.0 / q) * a * norm_a - (q * q - q) * Sa / norm_a) / (norm_a * norm_a);
    for (Index i = 0; i < dim; ++i) gradient[i] = g[i];
  }
  return m;
}

// ------------------------------------------------- the covariance of the data
// Observation order: values 0..n-1, then gradient point a, component i at n + a*dim + i.
class GaussianProcess::Source final : public solvers::CovarianceSource {
 public:
  explicit Source(const GaussianProcess& gp)
      : gp_(gp), k_(*gp.kernel_), d_(gp.data_), n_(d_.num_values()), m_(d_.num_gradients()), dim_(d_.dim) {}

  Index size() const override { return n_ + dim_ * m_; }
  int num_params() const override { return gp_.num_params(); }

  VectorXd noise_diagonal() const override {
    VectorXd s(size());
    const double scale = gp_.noise_scale_ * gp_.noise_scale_;
    s.head(n_) = scale * d_.noise_var;
    for (Index a = 0; a < m_; ++a) s.segment(n_ + a * dim_, dim_).setConstant(scale * d_.grad_noise_var[a]);
    return s;
  }

  void assemble_lower(MatrixXd& A) const override {
    const Index N = size();
    if (m_ == 0) {
      k_.gram_symmetric(d_.X, A, false);
    } else {
      A.resize(N, N);
      MatrixXd K;
      k_.gram_symmetric(d_.X, K, false);
      A.topLeftCorner(n_, n_).triangularView<Eigen::Lower>() = K;
      MatrixXd B(dim_ + 1, dim_ + 1);
      for (Index a = 0; a < m_; ++a) {
        const double* ga = d_.grad_X.col(a).data();
        for (Index j = 0; j < n_; ++j) {
          k_.block(ga, d_.X.col(j).data(), B);
          for (int i = 0; i < dim_; ++i) A(n_ + a * dim_ + i, j) = B(i + 1, 0);
        }
        for (Index b = 0; b <= a; ++b) {
          k_.block(ga, d_.grad_X.col(b).data(), B);
          for (int i = 0; i < dim_; ++i)
            for (int j = 0; j < dim_; ++j) {
              const Index r = n_ + a * dim_ + i, c = n_ + b * dim_ + j;
              if (r >= c) A(r, c) = B(i + 1, j + 1);
            }
        }
      }
    }
    A.diagonal() += noise_diagonal();
  }

  void multiply(const MatrixXd& X, MatrixXd& Y) const override {
    if (m_ == 0) {  // matrix-free: row blocks of K by the threaded gram, ~128 MB at a time
      const Index N = size(), rows = std::max<Index>(64, (Index{1} << 24) / std::max<Index>(N, 1));
      Y.resize(N, X.cols());
      MatrixXd Kb;
      for (Index r0 = 0; r0 < N; r0 += rows) {
        const Index len = std::min(rows, N - r0);
        k_.gram(d_.X.middleCols(r0, len), d_.X, Kb);
        Y.middleRows(r0, len).noalias() = Kb * X;
      }
      Y.noalias() += noise_diagonal().asDiagonal() * X;
      return;
    }
    MatrixXd A;
    assemble_lower(A);
    Y.noalias() = A.selfadjointView<Eigen::Lower>() * X;
  }

  MatrixXd block(const std::vector<Index>& rows, const std::vector<Index>& cols) const override {
    MatrixXd out(static_cast<Index>(rows.size()), static_cast<Index>(cols.size()));
    if (m_ == 0) {  // value observations: one vectorised gram
      Points R(dim_, out.rows()), Cc(dim_, out.cols());
      for (Index r = 0; r < out.rows(); ++r) R.col(r) = d_.X.col(rows[static_cast<size_t>(r)]);
      for (Index c = 0; c < out.cols(); ++c) Cc.col(c) = d_.X.col(cols[static_cast<size_t>(c)]);
      k_.gram(R, Cc, out);
      return out;
    }
    MatrixXd B(dim_ + 1, dim_ + 1);
    for (size_t c = 0; c < cols.size(); ++c) {
      const auto [pc, tc] = locate(cols[c]);
      for (size_t r = 0; r < rows.size(); ++r) {
        const auto [pr, tr] = locate(rows[r]);
        k_.block(pr, pc, B);
        out(static_cast<Index>(r), static_cast<Index>(c)) = B(tr, tc);
      }
    }
    return out;
  }

  VectorXd contract_param_gradient(const MatrixXd& W) const override {
    VectorXd g = VectorXd::Zero(num_params());
    const int pk = k_.num_params();
    if (m_ == 0) {
      g.head(pk) = k_.contract_param_gradient(d_.X, W);
    } else {
      g.head(pk) = k_.contract_param_gradient(d_.X, W.topLeftCorner(n_, n_));
      MatrixXd dB(dim_ + 1, dim_ + 1);
      for (int p = 0; p < pk; ++p) {
        double acc = 0;
        for (Index a = 0; a < m_; ++a) {
          const double* ga = d_.grad_X.col(a).data();
          for (Index j = 0; j < n_; ++j) {  // gradient-value block, below the diagonal: counts twice
            k_.block_param_gradient(ga, d_.X.col(j).data(), p, dB);
            for (int i = 0; i < dim_; ++i) acc += 2 * W(n_ + a * dim_ + i, j) * dB(i + 1, 0);
          }
          for (Index b = 0; b <= a; ++b) {
            k_.block_param_gradient(ga, d_.grad_X.col(b).data(), p, dB);
            for (int i = 0; i < dim_; ++i)
              for (int j = 0; j < dim_; ++j) {
                const Index r = n_ + a * dim_ + i, c = n_ + b * dim_ + j;
                if (r > c) acc += 2 * W(r, c) * dB(i + 1, j + 1);
                else if (r == c) acc += W(r, c) * dB(i + 1, j + 1);
              }
          }
        }
        g[p] += acc;
      }
    }
    if (gp_.options_.learn_noise) {  // d Sigma / d log s = 2 Sigma
      g[pk] = 2 * W.diagonal().dot(noise_diagonal());
    }
    return g;
  }

  // ---- compact kernels: sparse assembly for the sparse back end (issue 3). Value
  // observations only; with gradient observations the dense defaults are used.
  bool has_compact_support() const override { return m_ == 0 && std::isfinite(k_.support_radius()); }
  void assemble_sparse_lower(Eigen::SparseMatrix<double>& A) const override {
    if (!has_compact_support()) return CovarianceSource::assemble_sparse_lower(A);
    A = compact_gram_lower(k_, d_.X, noise_diagonal());
  }
  void assemble_sparse_columns(Index first, Eigen::SparseMatrix<double>& C) const override {
    if (!has_compact_support()) return CovarianceSource::assemble_sparse_columns(first, C);
    C = compact_gram_columns(k_, d_.X, noise_diagonal(), first);
  }
  VectorXd contract_param_gradient_sparse(const Eigen::SparseMatrix<double>& W) const override {
    if (!has_compact_support()) return CovarianceSource::contract_param_gradient_sparse(W);
    VectorXd g = VectorXd::Zero(num_params());
    const int pk = k_.num_params();
    g.head(pk) = compact_contract_param_gradient(k_, d_.X, W);
    if (gp_.options_.learn_noise) {  // d Sigma / d log s = 2 Sigma
      const VectorXd noise = noise_diagonal();
      for (Index j = 0; j < W.outerSize(); ++j)
        for (Eigen::SparseMatrix<double>::InnerIterator it(W, j); it; ++it)
          if (it.row() == j) g[pk] += 2 * it.value() * noise[j];
    }
    return g;
  }

  // ---- subset and iterative back ends (issue 3)
  VectorXd contract_noise_gradient(const VectorXd& w) const override {
    VectorXd g = VectorXd::Zero(num_params());
    if (gp_.options_.learn_noise) g[k_.num_params()] = 2 * w.dot(noise_diagonal());  // d Sigma / d log s
    return g;
  }
  VectorXd contract_kernel_gradient_cross(const std::vector<Index>& cols, const MatrixXd& M) const override {
    if (m_ != 0) return CovarianceSource::contract_kernel_gradient_cross(cols, M);
    const int pk = k_.num_params();
    VectorXd g = VectorXd::Zero(num_params());
    const Index nc = static_cast<Index>(cols.size());
    // Per-column partial sums, added in column order: the result does not depend on the
    // thread count or the schedule (a critical-section sum in arrival order did, and the
    // optimiser then followed different paths from run to run).
    MatrixXd partial = MatrixXd::Zero(pk, nc);
    const bool threads = worth_threads(static_cast<double>(n_) * static_cast<double>(nc));
#pragma omp parallel if (threads)
    {
      VectorXd dk(pk);
#pragma omp for schedule(dynamic, 8)
      for (Index a = 0; a < nc; ++a) {
        const double* xc = d_.X.col(cols[static_cast<size_t>(a)]).data();
        for (Index i = 0; i < n_; ++i) {
          if (M(i, a) == 0) continue;
          k_.value_param_gradient(d_.X.col(i).data(), xc, dk.data());
          partial.col(a) += M(i, a) * dk;
        }
      }
    }
    for (Index a = 0; a < nc; ++a) g.head(pk) += partial.col(a);
    return g;
  }
  VectorXd contract_kernel_gradient_diagonal(const VectorXd& w) const override {
    if (m_ != 0) return CovarianceSource::contract_kernel_gradient_diagonal(w);
    const int pk = k_.num_params();
    VectorXd g = VectorXd::Zero(num_params()), dk(pk);
    for (Index i = 0; i < n_; ++i) {
      k_.value_param_gradient(d_.X.col(i).data(), d_.X.col(i).data(), dk.data());
      g.head(pk) += w[i] * dk;
    }
    return g;
  }
  // Reads the GP's kernel and data by reference: valid while the GP is unchanged.
  std::shared_ptr<const solvers::CovarianceSource> persistent_copy() const override {
    return std::make_shared<Source>(*this);
  }

 private:
  // The input point and the block index (0 = value, 1 + i = d/dx_i) of observation o.
  std::pair<const double*, int> locate(Index o) const {
    if (o < n_) return {d_.X.col(o).data(), 0};
    const Index a = (o - n_) / dim_;
    return {d_.grad_X.col(a).data(), 1 + static_cast<int>((o - n_) % dim_)};
  }
  const GaussianProcess& gp_;
  const Kernel& k_;
  const TrainingData& d_;
  Index n_, m_;
  int dim_;
};

namespace {
// A back end's failed status as the error contract's category: FATAL_ERROR is a bad request (the
// back end's settings do not fit the data, e.g. more inducing points than observations), Usage;
// FAILURE is numerical (not positive definite after the allowed jitter, memory refused).
void throw_on_failure(const solvers::Summary& s) {
  if (s.termination == solvers::TerminationType::FATAL_ERROR) throw usage_error(s.message);
  if (s.termination == solvers::TerminationType::FAILURE) throw numerical_error(s.message);
}
}  // namespace

// ---------------------------------------------------------------- the model
GaussianProcess::GaussianProcess(std::unique_ptr<Kernel> kernel, TrainingData data, GpOptions options)
    : kernel_(std::move(kernel)), data_(std::move(data)), options_(std::move(options)) {
  if (!kernel_) throw usage_error("GaussianProcess: no kernel");
  data_.validate();
  if (kernel_->dim() != data_.dim)
    throw usage_error("kernel is " + std::to_string(kernel_->dim()) + "-D but the data are " +
                      std::to_string(data_.dim) + "-D");
  if (!(options_.noise_scale_lower < options_.noise_scale_upper))
    throw usage_error("noise scale bounds: lower must be below upper");
  switch (options_.mean.kind) {
    case PriorMean::Kind::Zero: mean_value_ = 0; break;
    case PriorMean::Kind::Constant: mean_value_ = options_.mean.value; break;
    case PriorMean::Kind::MaxObserved: mean_value_ = data_.y.maxCoeff(); break;
    case PriorMean::Kind::Ellipsoid: mean_value_ = 0; break;
  }
  options_.mean.validate(data_.dim);
  if (kernel_->name() == "thinplate") {
    // The thin-plate covariance is positive semi-definite only while R covers the
    // data (Williams & Fitzgibbon): keep the optimiser's lower bound of log R at
    // the diagonal of the data's bounding box.
    const double extent = (data_.X.rowwise().maxCoeff() - data_.X.rowwise().minCoeff()).norm();
    VectorXd lower = kernel_->lower_bounds(), upper = kernel_->upper_bounds();
    for (int p = 1; p < lower.size(); ++p) {
      lower[p] = std::max(lower[p], std::log(std::max(extent, 1e-12)));
      upper[p] = std::max(upper[p], lower[p] + std::log(10.0));
    }
    kernel_->set_bounds(lower, upper);
  }
  solver_ = solvers::Solver::Create(options_.solver);
}

GaussianProcess::GaussianProcess(const GaussianProcess& other)
    : kernel_(other.kernel_->clone()),
      data_(other.data_),
      options_(other.options_),
      mean_value_(other.mean_value_),
      noise_scale_(other.noise_scale_),
      solver_(solvers::Solver::Create(other.options_.solver)) {
  {
    const std::lock_guard<std::mutex> lock(other.index_mutex_);
    index_ = other.index_;
  }
  if (other.fitted_) fit();
}

std::shared_ptr<const PointIndex> GaussianProcess::observation_index() const {
  const std::lock_guard<std::mutex> lock(index_mutex_);
  if (!index_ || index_->points().cols() != data_.X.cols()) index_ = std::make_shared<const PointIndex>(data_.X);
  return index_;
}

GaussianProcess::~GaussianProcess() = default;

int GaussianProcess::num_params() const { return kernel_->num_params() + (options_.learn_noise ? 1 : 0); }

VectorXd GaussianProcess::log_params() const {
  VectorXd t(num_params());
  t.head(kernel_->num_params()) = kernel_->log_params();
  if (options_.learn_noise) t[kernel_->num_params()] = std::log(noise_scale_);
  return t;
}

void GaussianProcess::set_log_params(const VectorXd& theta) {
  if (theta.size() != num_params())
    throw usage_error("expected " + std::to_string(num_params()) + " hyperparameters, got " +
                      std::to_string(theta.size()));
  kernel_->set_log_params(theta.head(kernel_->num_params()));
  if (options_.learn_noise) {
    if (!std::isfinite(theta[kernel_->num_params()])) throw usage_error("noise scale must be finite");
    noise_scale_ = std::exp(theta[kernel_->num_params()]);
  }
  fitted_ = false;
}

VectorXd GaussianProcess::lower_bounds() const {
  VectorXd b(num_params());
  b.head(kernel_->num_params()) = kernel_->lower_bounds();
  if (options_.learn_noise) b[kernel_->num_params()] = options_.noise_scale_lower;
  return b;
}

VectorXd GaussianProcess::upper_bounds() const {
  VectorXd b(num_params());
  b.head(kernel_->num_params()) = kernel_->upper_bounds();
  if (options_.learn_noise) b[kernel_->num_params()] = options_.noise_scale_upper;
  return b;
}

void GaussianProcess::set_noise_bounds(double lower, double upper) {
  if (!std::isfinite(lower) || !std::isfinite(upper) || !(lower < upper))
    throw usage_error("noise scale bounds: expected finite log bounds with lower < upper (got " + std::to_string(lower) +
                      ", " + std::to_string(upper) + ")");
  options_.noise_scale_lower = lower;
  options_.noise_scale_upper = upper;
}

std::vector<std::string> GaussianProcess::param_names() const {
  auto names = kernel_->param_names();
  if (options_.learn_noise) names.push_back("log_noise_scale");
  return names;
}

const solvers::Summary& GaussianProcess::fit(const std::function<bool()>& cancelled) {
  fitted_ = false;
  struct HookGuard {  // the hook lives for this call only
    solvers::Solver& solver;
    ~HookGuard() { solver.set_cancelled({}); }
  } guard{*solver_};
  solver_->set_cancelled(cancelled);
  Source source(*this);
  const solvers::Summary& s = solver_->compute(source);
  throw_on_failure(s);
  update_weights(s);
  return solver_->summary();
}

void GaussianProcess::update_weights(const solvers::Summary& s) {
  if (options_.mean.kind == PriorMean::Kind::MaxObserved) mean_value_ = data_.y.maxCoeff();
  residual_ = data_.observation_vector();
  if (options_.mean.kind == PriorMean::Kind::Ellipsoid) {
    const Index n = data_.num_values();
    for (Index i = 0; i < n; ++i) residual_[i] -= options_.mean.ellipsoid_at(data_.X.col(i).data(), nullptr);
    VectorXd g(data_.dim);
    for (Index a = 0; a < data_.num_gradients(); ++a) {
      options_.mean.ellipsoid_at(data_.grad_X.col(a).data(), g.data());
      residual_.segment(n + a * data_.dim, data_.dim) -= g;
    }
  } else {
    residual_.head(data_.num_values()).array() -= mean_value_;
  }
  alpha_ = solver_->predictive_weights(residual_);
  if (!alpha_.allFinite()) throw numerical_error("solve produced non-finite weights (" + s.message + ")");
  keep_weighted_observations();
  fitted_ = true;
}

const solvers::Summary& GaussianProcess::add_observations(const Points& X, const VectorXd& y, const VectorXd& noise_var) {
  if (X.rows() != data_.dim || X.cols() != y.size() || y.size() != noise_var.size())
    throw usage_error("add_observations: expected " + std::to_string(data_.dim) + " x k points with k values and k noise "
                      "variances, got " + std::to_string(X.rows()) + " x " + std::to_string(X.cols()) + ", " +
                      std::to_string(y.size()) + " and " + std::to_string(noise_var.size()));
  const TrainingData before = data_;
  const bool was_fitted = fitted_;
  {
    const std::lock_guard<std::mutex> lock(index_mutex_);
    index_.reset();  // the observations change
  }
  const Index n = data_.num_values(), k = X.cols();
  data_.X.conservativeResize(Eigen::NoChange, n + k);
  data_.X.rightCols(k) = X;
  data_.y.conservativeResize(n + k);
  data_.y.tail(k) = y;
  data_.noise_var.conservativeResize(n + k);
  data_.noise_var.tail(k) = noise_var;
  try {
    data_.validate("added observations");
    if (!fitted_ || data_.num_gradients() > 0) {
      fit();
      return solver_->summary();
    }
    fitted_ = false;
    Source source(*this);
    const solvers::Summary s = solver_->add_observations(source, k);
    throw_on_failure(s);
    update_weights(s);
  } catch (...) {
    // Back to the model before the call (a failed bordered update keeps the old factor;
    // a failed refit has none, so refit the old data).
    data_ = before;
    {
      const std::lock_guard<std::mutex> lock(index_mutex_);
      index_.reset();
    }
    if (was_fitted) {
      if (solver_->size() != data_.num_observations() || !solver_->summary().ok()) fit();
      else update_weights(solver_->summary());
    }
    throw;
  }
  return solver_->summary();
}

void GaussianProcess::keep_weighted_observations() {
  weighted_data_ = TrainingData{};
  weighted_alpha_.resize(0);
  const Index n = data_.num_values(), m = data_.num_gradients();
  const int dim = data_.dim;
  std::vector<Index> values, gradients;
  for (Index i = 0; i < n; ++i)
    if (alpha_[i] != 0.0) values.push_back(i);
  for (Index a = 0; a < m; ++a)
    if (!alpha_.segment(n + a * dim, dim).isZero(0.0)) gradients.push_back(a);
  const Index kept = static_cast<Index>(values.size() + gradients.size());
  if (2 * kept > n + m) return;  // dense weights: the full data is as cheap
  weighted_data_.dim = dim;
  weighted_data_.X.resize(dim, static_cast<Index>(values.size()));
  weighted_data_.grad_X.resize(dim, static_cast<Index>(gradients.size()));
  weighted_alpha_.resize(weighted_data_.num_observations());
  for (size_t c = 0; c < values.size(); ++c) {
    weighted_data_.X.col(static_cast<Index>(c)) = data_.X.col(values[c]);
    weighted_alpha_[static_cast<Index>(c)] = alpha_[values[c]];
  }
  const Index offset = static_cast<Index>(values.size());
  for (size_t c = 0; c < gradients.size(); ++c) {
    weighted_data_.grad_X.col(static_cast<Index>(c)) = data_.grad_X.col(gradients[c]);
    weighted_alpha_.segment(offset + static_cast<Index>(c) * dim, dim) = alpha_.segment(n + gradients[c] * dim, dim);
  }
}

const solvers::Summary& GaussianProcess::summary() const { return solver_->summary(); }
const solvers::Solver& GaussianProcess::solver() const { return *solver_; }

void GaussianProcess::require_fitted(const char* what) const {
  if (!fitted_) throw usage_error(std::string(what) + ": the GP is not fitted (call fit() first)");
}

double GaussianProcess::log_marginal_likelihood() const {
  require_fitted("log_marginal_likelihood");
  Source source(*this);
  return solver_->log_marginal_likelihood(source, residual_, false).value;
}

VectorXd GaussianProcess::lml_gradient() const {
  require_fitted("lml_gradient");
  Source source(*this);
  return solver_->log_marginal_likelihood(source, residual_, true).gradient;
}

solvers::Solver::LmlEstimate GaussianProcess::lml_estimate(bool with_gradient) const {
  require_fitted("lml_estimate");
  Source source(*this);
  return solver_->log_marginal_likelihood(source, residual_, with_gradient);
}

// Point-major cross covariance: column t*(dim+1) + b is D_b f(q_t), b = 0 the value.
namespace {
MatrixXd cross_point_major(const Kernel& k, const TrainingData& d, const Points& Q, bool grad) {
  const Index n = d.num_values(), m = d.num_gradients(), q = Q.cols();
  const int dim = d.dim, w = grad ? dim + 1 : 1;
  MatrixXd C(n + dim * m, q * w);
  if (!grad) {
    MatrixXd K;
    k.gram(d.X, Q, K);
    C.topRows(n) = K;
  }
  MatrixXd B(dim + 1, dim + 1);
  for (Index t = 0; t < q; ++t) {
    const double* qt = Q.col(t).data();
    if (grad) {
      for (Index r = 0; r < n; ++r) {
        k.block(d.X.col(r).data(), qt, B);
        C.row(r).segment(t * w, w) = B.row(0);
      }
    }
    for (Index a = 0; a < m; ++a) {
      k.block(d.grad_X.col(a).data(), qt, B);
      for (int i = 0; i < dim; ++i) C.row(n + a * dim + i).segment(t * w, w) = B.row(i + 1).head(w);
    }
  }
  return C;
}

// Prior covariance of f at every column of Q and grad f at the columns g0.. (JointPrediction's
// ordering with gradients_from = g0): B = block(q_s, q_t) holds cov(D_a f(q_s), D_b f(q_t)).
MatrixXd prior_joint(const Kernel& k, const Points& Q, Index g0) {
  const int dim = k.dim();
  const Index T = Q.cols(), N = T + (T - g0) * dim;
  auto g = [&](Index t, int i) { return T + (t - g0) * dim + i; };
  MatrixXd P(N, N);
  MatrixXd B(dim + 1, dim + 1);
  for (Index t = 0; t < T; ++t)
    for (Index s = 0; s <= t; ++s) {
      k.block(Q.col(s).data(), Q.col(t).data(), B);
      P(s, t) = P(t, s) = B(0, 0);
      for (int i = 0; i < dim; ++i) {
        if (t >= g0) P(s, g(t, i)) = P(g(t, i), s) = B(0, 1 + i);
        if (s >= g0) P(g(s, i), t) = P(t, g(s, i)) = B(1 + i, 0);
        if (s >= g0 && t >= g0)
          for (int j = 0; j < dim; ++j) P(g(s, i), g(t, j)) = P(g(t, j), g(s, i)) = B(1 + i, 1 + j);
      }
    }
  return P;
}

// Column permutation from point-major to JointPrediction order.
std::vector<Index> joint_order(Index q, int dim, bool grad) {
  const int w = grad ? dim + 1 : 1;
  std::vector<Index> perm(static_cast<size_t>(q * w));  // perm[joint index] = point-major index
  for (Index t = 0; t < q; ++t) {
    perm[static_cast<size_t>(t)] = t * w;
    for (int i = 0; grad && i < dim; ++i) perm[static_cast<size_t>(q + t * dim + i)] = t * w + 1 + i;
  }
  return perm;
}

// A compact kernel's sparse cross covariance of the observations X with f at every column of Q
// and grad f at the columns gradients_from.. (JointPrediction's order).
Eigen::SparseMatrix<double> joint_cross_gram(const Kernel& kernel, const PointIndex& X, const Points& Q, Index gradients_from) {
  const Index T = Q.cols(), Tg = T - gradients_from;
  Eigen::SparseMatrix<double> C = compact_cross_gram(kernel, X, Q);
  if (Tg == 0) return C;
  const int dim = static_cast<int>(Q.rows());
  const Eigen::SparseMatrix<double> G = compact_cross_gram_joint(kernel, X, Q.rightCols(Tg));
  Eigen::SparseMatrix<double> both(C.rows(), T + Tg * dim);
  both.leftCols(T) = C;
  both.rightCols(Tg * dim) = G.rightCols(Tg * dim);
  return both;
}

void check_queries(const Points& Q, int dim) {
  if (Q.rows() != dim)
    throw usage_error("query points have " + std::to_string(Q.rows()) + " coordinates, the model is " +
                      std::to_string(dim) + "-D");
  if (!Q.allFinite()) throw input_error("a query point is not finite");
}
}  // namespace

MatrixXd GaussianProcess::cross_covariance(const Points& Q, bool with_gradient) const {
  check_queries(Q, data_.dim);
  const MatrixXd C = cross_point_major(*kernel_, data_, Q, with_gradient);
  const auto perm = joint_order(Q.cols(), data_.dim, with_gradient);
  MatrixXd out(C.rows(), C.cols());
  for (size_t j = 0; j < perm.size(); ++j) out.col(static_cast<Index>(j)) = C.col(perm[j]);
  return out;
}

MatrixXd GaussianProcess::prior_covariance(const Points& Q, bool with_gradient) const {
  check_queries(Q, data_.dim);
  return prior_joint(*kernel_, Q, with_gradient ? 0 : Q.cols());
}

VectorXd GaussianProcess::predict_mean(const Points& Q) const {
  require_fitted("predict");
  check_queries(Q, data_.dim);
  const bool subset = weighted_alpha_.size() > 0;
  if (!subset && data_.num_gradients() == 0 && std::isfinite(kernel_->support_radius())) {
    // Compact kernel: the cross covariance is sparse (a radius search per query).
    const Eigen::SparseMatrix<double> C = compact_cross_gram(*kernel_, *observation_index(), Q);
    VectorXd mean = C.transpose() * alpha_;
    for (Index t = 0; t < Q.cols(); ++t) mean[t] += prior_mean_at(Q.col(t).data(), nullptr);
    return mean;
  }
  const TrainingData& data = subset ? weighted_data_ : data_;
  const VectorXd& weights = subset ? weighted_alpha_ : alpha_;
  VectorXd mean(Q.cols());
  const Index chunk = query_chunk(data.num_observations(), 1);
  for (Index c0 = 0; c0 < Q.cols(); c0 += chunk) {
    const Index len = std::min(chunk, Q.cols() - c0);
    const MatrixXd C = cross_point_major(*kernel_, data, Q.middleCols(c0, len), false);
    mean.segment(c0, len) = C.transpose() * weights;
    for (Index t = 0; t < len; ++t) mean[c0 + t] += prior_mean_at(Q.col(c0 + t).data(), nullptr);
  }
  return mean;
}

std::vector<JointPrediction> GaussianProcess::predict_joint_groups(const Points& Q, Index group) const {
  require_fitted("predict_joint");
  check_queries(Q, data_.dim);
  if (group < 1 || Q.cols() % group != 0)
    throw usage_error("predict_joint_groups: " + std::to_string(Q.cols()) + " points are not whole groups of " + std::to_string(group));
  const int dim = data_.dim;
  const Index groups = Q.cols() / group, block = group * (dim + 1);
  const bool compact = weighted_alpha_.size() == 0 && data_.num_gradients() == 0 && std::isfinite(kernel_->support_radius());
  std::vector<JointPrediction> out(static_cast<std::size_t>(groups));
  const Index per = std::max<Index>(1, 1024 / block);  // groups per batch
  for (Index g0 = 0; g0 < groups; g0 += per) {
    const Index len = std::min(per, groups - g0), q = len * group;
    const Points Qc = Q.middleCols(g0 * group, q);
    // Group-major columns: group g's JointPrediction order within the batch's (values, then gradients).
    std::vector<Index> order;
    order.reserve(static_cast<std::size_t>(len * block));
    for (Index g = 0; g < len; ++g) {
      for (Index l = 0; l < group; ++l) order.push_back(g * group + l);
      for (Index l = 0; l < group; ++l)
        for (int i = 0; i < dim; ++i) order.push_back(q + (g * group + l) * dim + i);
    }
    MatrixXd prior(block, len * block);
    VectorXd m(len * block);
    for (Index g = 0; g < len; ++g) {
      const Points Qg = Qc.middleCols(g * group, group);
      prior.middleCols(g * block, block) = prior_joint(*kernel_, Qg, 0);
      m.segment(g * block, block) = prior_mean_at(Qg, true);
    }
    VectorXd mean;
    MatrixXd post;
    if (compact) {
      const Eigen::SparseMatrix<double> C = solvers::select_columns(joint_cross_gram(*kernel_, *observation_index(), Qc, 0), order);
      mean = C.transpose() * alpha_;
      post = solver_->predictive_covariance_blocks_sparse(C, prior, static_cast<int>(block));
    } else {
      const MatrixXd C = cross_covariance(Qc, true)(Eigen::all, order);
      mean = C.transpose() * alpha_;
      post = solver_->predictive_covariance_blocks(C, prior, static_cast<int>(block));
    }
    for (Index g = 0; g < len; ++g) {
      JointPrediction& j = out[static_cast<std::size_t>(g0 + g)];
      j.dim = dim;
      j.T = group;
      j.with_gradient = true;
      j.gradients_from = 0;
      j.mean = mean.segment(g * block, block) + m.segment(g * block, block);
      const MatrixXd c = post.middleCols(g * block, block);
      j.cov = 0.5 * (c + c.transpose());
    }
  }
  return out;
}

VectorXd GaussianProcess::predict_mean(const Points& Q, bool with_gradient) const {
  if (!with_gradient) return predict_mean(Q);
  require_fitted("predict");
  check_queries(Q, data_.dim);
  const bool subset = weighted_alpha_.size() > 0;
  VectorXd mean;
  if (!subset && data_.num_gradients() == 0 && std::isfinite(kernel_->support_radius())) {
    mean = joint_cross_gram(*kernel_, *observation_index(), Q, 0).transpose() * alpha_;
  } else {
    const TrainingData& data = subset ? weighted_data_ : data_;
    const VectorXd& weights = subset ? weighted_alpha_ : alpha_;
    const int dim = data_.dim;
    const Index q = Q.cols();
    mean.resize(q * (dim + 1));
    const Index chunk = query_chunk(data.num_observations(), dim + 1);
    for (Index c0 = 0; c0 < q; c0 += chunk) {
      const Index len = std::min(chunk, q - c0);
      const VectorXd v = cross_point_major(*kernel_, data, Q.middleCols(c0, len), true).transpose() * weights;
      for (Index t = 0; t < len; ++t) {  // point-major (f, grad f) per point to JointPrediction's order
        mean[c0 + t] = v[t * (dim + 1)];
        for (int i = 0; i < dim; ++i) mean[q + (c0 + t) * dim + i] = v[t * (dim + 1) + 1 + i];
      }
    }
  }
  return mean + prior_mean_at(Q, true);
}

Prediction GaussianProcess::predict(const Points& Q, bool with_gradient) const {
  require_fitted("predict");
  check_queries(Q, data_.dim);
  const int dim = data_.dim, w = with_gradient ? dim + 1 : 1;
  const Index q = Q.cols();
  Prediction out;
  out.mean.resize(q);
  out.variance.resize(q);
  if (with_gradient) {
    out.gradient.resize(dim, q);
    out.gradient_cov.resize(dim, dim * q);
  }
  MatrixXd B(dim + 1, dim + 1);
  if (!with_gradient && data_.num_gradients() == 0 && std::isfinite(kernel_->support_radius())) {
    // Compact kernel: a sparse cross covariance (radius search), and the back end's
    // sparse path for the variances (the sparse back end solves on their reach).
    constexpr Index kChunk = 1024;
    for (Index c0 = 0; c0 < q; c0 += kChunk) {
      const Index len = std::min(kChunk, q - c0);
      const Eigen::SparseMatrix<double> C = compact_cross_gram(*kernel_, *observation_index(), Q.middleCols(c0, len));
      MatrixXd prior(1, len);
      for (Index t = 0; t < len; ++t) {
        const double* qt = Q.col(c0 + t).data();
        kernel_->block(qt, qt, B);
        prior(0, t) = B(0, 0);
      }
      out.mean.segment(c0, len) = C.transpose() * alpha_;
      for (Index t = 0; t < len; ++t) out.mean[c0 + t] += prior_mean_at(Q.col(c0 + t).data(), nullptr);
      const MatrixXd post = solver_->predictive_covariance_blocks_sparse(C, prior, 1);
      for (Index t = 0; t < len; ++t) {
        double v = post(0, t);
        if (!(v >= 0)) {
          ++out.clamped_variances;
          v = 0;
        }
        out.variance[c0 + t] = v;
      }
    }
    return out;
  }
  const Index chunk = query_chunk(data_.num_observations(), w);
  for (Index c0 = 0; c0 < q; c0 += chunk) {
    const Index len = std::min(chunk, q - c0);
    const MatrixXd C = cross_point_major(*kernel_, data_, Q.middleCols(c0, len), with_gradient);
    const VectorXd mu = C.transpose() * alpha_;
    MatrixXd prior(w, len * w);
    for (Index t = 0; t < len; ++t) {
      const double* qt = Q.col(c0 + t).data();
      kernel_->block(qt, qt, B);
      prior.middleCols(t * w, w) = B.topLeftCorner(w, w);
    }
    const MatrixXd post = solver_->predictive_covariance_blocks(C, prior, w);
    VectorXd prior_gradient(dim);
    for (Index t = 0; t < len; ++t) {
      const Index g = c0 + t;
      out.mean[g] = mu[t * w] + prior_mean_at(Q.col(g).data(), with_gradient ? prior_gradient.data() : nullptr);
      double v = post(0, t * w);
      if (!(v >= 0)) {
        ++out.clamped_variances;
        v = 0;
      }
      out.variance[g] = v;
      if (with_gradient) {
        out.gradient.col(g) = mu.segment(t * w + 1, dim) + prior_gradient;
        const MatrixXd cov = post.block(1, t * w + 1, dim, dim);
        out.gradient_cov.middleCols(g * dim, dim) = 0.5 * (cov + cov.transpose());
      }
    }
  }
  return out;
}

double GaussianProcess::prior_mean_at(const double* x, double* gradient) const {
  if (options_.mean.kind == PriorMean::Kind::Ellipsoid) return options_.mean.ellipsoid_at(x, gradient);
  if (gradient)
    for (int i = 0; i < data_.dim; ++i) gradient[i] = 0.0;
  return mean_value_;
}

VectorXd GaussianProcess::prior_mean_at(const Points& Q, bool with_gradient) const {
  const Index T = Q.cols();
  const int dim = data_.dim;
  VectorXd m = VectorXd::Zero(with_gradient ? T * (dim + 1) : T);
  for (Index t = 0; t < T; ++t) m[t] = prior_mean_at(Q.col(t).data(), with_gradient ? m.data() + T + t * dim : nullptr);
  return m;
}

JointPrediction GaussianProcess::predict_joint(const Points& Q, bool with_gradient) const {
  JointPrediction out = predict_joint(Q, with_gradient ? Index{0} : Q.cols());
  out.with_gradient = with_gradient;
  return out;
}

JointPrediction GaussianProcess::joint_frame(const Points& Q, Index gradients_from, VectorXd& m) const {
  require_fitted("predict_joint");
  check_queries(Q, data_.dim);
  const int dim = data_.dim;
  const Index T = Q.cols();
  if (gradients_from < 0 || gradients_from > T)
    throw usage_error("predict_joint: gradients_from " + std::to_string(gradients_from) + " outside [0, " +
                      std::to_string(T) + "]");
  const Index Tg = T - gradients_from, N = T + Tg * dim;
  JointPrediction out;
  out.dim = dim;
  out.T = T;
  out.with_gradient = Tg > 0;
  out.gradients_from = gradients_from;
  // The prior mean, the same selection: f at every point, grad f from gradients_from on.
  const VectorXd m_all = prior_mean_at(Q, Tg > 0);
  m.resize(N);
  m.head(T) = m_all.head(T);
  if (Tg > 0) m.tail(Tg * dim) = m_all.tail(Tg * dim);
  return out;
}

JointPrediction GaussianProcess::predict_joint(const Points& Q, Index gradients_from) const {
  VectorXd m;
  JointPrediction out = joint_frame(Q, gradients_from, m);
  const int dim = data_.dim;
  const Index T = Q.cols(), Tg = T - gradients_from, N = T + Tg * dim;
  const MatrixXd prior = prior_joint(*kernel_, Q, gradients_from);
  if (weighted_alpha_.size() == 0 && data_.num_gradients() == 0 && std::isfinite(kernel_->support_radius())) {
    // Compact kernel: the cross covariance is sparse (a radius search per query), and the back
    // end solves on the reach of its nonzeros.
    const Eigen::SparseMatrix<double> C = joint_cross_gram(*kernel_, *observation_index(), Q, gradients_from);
    out.mean = C.transpose() * alpha_;
    out.mean += m;
    out.cov = solver_->predictive_covariance_sparse(C, prior);
  } else {
    MatrixXd C(data_.num_observations(), N);
    C.leftCols(T) = cross_covariance(Q, false);
    if (Tg > 0) C.rightCols(Tg * dim) = cross_covariance(Q.rightCols(Tg), true).rightCols(Tg * dim);
    out.mean = C.transpose() * alpha_ + m;
    out.cov = solver_->predictive_covariance(C, prior);
  }
  out.cov = 0.5 * (out.cov + out.cov.transpose());
  return out;
}

bool GaussianProcess::memo_applies() const {
  Eigen::MatrixXd none;
  return weighted_alpha_.size() == 0 && data_.num_gradients() == 0 && std::isfinite(kernel_->support_radius()) &&
         solver_->whiten(Eigen::SparseMatrix<double>(data_.num_observations(), 0), none);
}

std::vector<const VectorXd*> GaussianProcess::memo_columns(const Points& Q, Index gradients_from, ColumnMemo& memo) const {
  const int dim = data_.dim;
  const Index T = Q.cols();
  auto key = [&](Index t, int component) {
    ColumnMemo::Key k{{0.0, 0.0, 0.0}, component};
    for (int i = 0; i < dim; ++i) k.first[static_cast<std::size_t>(i)] = Q(i, t);
    return k;
  };
  // The points whose f (or grad f) columns are missing, once each.
  std::vector<Index> need_f, need_g;
  std::map<ColumnMemo::Key, char> seen;
  for (Index t = 0; t < T; ++t) {
    const auto k = key(t, 0);
    if (!memo.index_.count(k) && seen.emplace(k, 0).second) need_f.push_back(t);
  }
  for (Index t = gradients_from; t < T; ++t) {
    const auto k = key(t, 1);
    if (!memo.index_.count(k) && seen.emplace(k, 0).second) need_g.push_back(t);
  }
  const auto nf = static_cast<Index>(need_f.size()), ng = static_cast<Index>(need_g.size());
  if (nf + ng > 0) {
    const Points Qf = Q(Eigen::all, need_f), Qg = Q(Eigen::all, need_g);
    Eigen::SparseMatrix<double> C(data_.num_observations(), nf + ng * dim);
    if (nf > 0) C.leftCols(nf) = compact_cross_gram(*kernel_, *observation_index(), Qf);
    if (ng > 0) C.rightCols(ng * dim) = joint_cross_gram(*kernel_, *observation_index(), Qg, 0).rightCols(ng * dim);
    MatrixXd V;
    if (!solver_->whiten(C, V)) throw numerical_error("prediction: the back end no longer whitens (internal error)");
    auto keep = [&](const ColumnMemo::Key& k, Index column) {
      memo.index_[k] = memo.v_.size();
      if (Eigen::SparseMatrix<double>::InnerIterator(C, column)) {
        memo.v_.emplace_back(V.col(column));
        memo.bytes_ += static_cast<std::size_t>(V.rows()) * sizeof(double);
      } else {
        memo.v_.emplace_back();  // no observation in the support: a zero column
      }
    };
    for (Index j = 0; j < nf; ++j) keep(key(need_f[static_cast<std::size_t>(j)], 0), j);
    for (Index j = 0; j < ng; ++j)
      for (int i = 0; i < dim; ++i) keep(key(need_g[static_cast<std::size_t>(j)], 1 + i), nf + j * dim + i);
  }
  std::vector<const VectorXd*> out;
  out.reserve(static_cast<std::size_t>(T + (T - gradients_from) * dim));
  for (Index t = 0; t < T; ++t) out.push_back(&memo.v_[memo.index_.at(key(t, 0))]);
  for (Index t = gradients_from; t < T; ++t)
    for (int i = 0; i < dim; ++i) out.push_back(&memo.v_[memo.index_.at(key(t, 1 + i))]);
  return out;
}

JointPrediction GaussianProcess::predict_joint(const Points& Q, Index gradients_from, ColumnMemo& memo) const {
  require_fitted("predict_joint");
  if (!memo_applies()) return predict_joint(Q, gradients_from);
  VectorXd m;
  JointPrediction out = joint_frame(Q, gradients_from, m);
  const Index N = m.size();
  out.mean = joint_cross_gram(*kernel_, *observation_index(), Q, gradients_from).transpose() * alpha_ + m;
  // eq. 4 from the kept columns: k(a, b) - v_a^T v_b over the entries with a nonzero column.
  const auto cols = memo_columns(Q, gradients_from, memo);
  std::vector<Index> nz;
  for (Index j = 0; j < N; ++j)
    if (cols[static_cast<std::size_t>(j)]->size() > 0) nz.push_back(j);
  out.cov = prior_joint(*kernel_, Q, gradients_from);
  if (!nz.empty()) {
    MatrixXd V(cols[static_cast<std::size_t>(nz.front())]->size(), static_cast<Index>(nz.size()));
    for (std::size_t q = 0; q < nz.size(); ++q) V.col(static_cast<Index>(q)) = *cols[static_cast<std::size_t>(nz[q])];
    out.cov(nz, nz) -= solvers::gram_of_columns(V);
  }
  out.cov = 0.5 * (out.cov + out.cov.transpose());
  return out;
}

Prediction GaussianProcess::predict(const Points& Q, ColumnMemo& memo) const {
  require_fitted("predict");
  if (!memo_applies()) return predict(Q, false);
  check_queries(Q, data_.dim);
  const Index q = Q.cols();
  Prediction out;
  out.mean = compact_cross_gram(*kernel_, *observation_index(), Q).transpose() * alpha_;
  out.variance.resize(q);
  const auto cols = memo_columns(Q, q, memo);
  MatrixXd B(data_.dim + 1, data_.dim + 1);
  for (Index t = 0; t < q; ++t) {
    const double* qt = Q.col(t).data();
    out.mean[t] += prior_mean_at(qt, nullptr);
    kernel_->block(qt, qt, B);
    const VectorXd& v = *cols[static_cast<std::size_t>(t)];
    double var = B(0, 0) - (v.size() > 0 ? v.squaredNorm() : 0.0);
    if (!(var >= 0)) {
      ++out.clamped_variances;
      var = 0;
    }
    out.variance[t] = var;
  }
  return out;
}

}  // namespace gpis::gp
