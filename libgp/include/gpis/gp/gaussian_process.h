#pragma once
// GP regression on signed-distance observations (paper Sec. III, eqs. 2-7),
// with predictions of the value, its gradient and their joint covariance.
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <map>
#include <cmath>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "gpis/gp/kernel.h"
#include "gpis/gp/training_data.h"
#include "gpis/solvers/solver.h"

namespace gpis::gp {

class PointIndex;  // compact_gram.h

// Prior mean m(x). A zero mean reverts to f = 0 far from the data, which is
// "surface everywhere"; the default is therefore a constant equal to the largest
// observed value (the truncation distance of a TSDF), so unobserved space
// reverts to "outside".
//
// Ellipsoid: a shape prior (as in Martens et al., "Geometric priors for Gaussian process
// implicit surfaces", 2017) for views that see no interior: m(x) = (|u| - 1) / |grad |u||, u =
// diag(1/r) R^T (x - c) (Taubin's first-order distance to the ellipsoid with centre c, principal
// axes R (columns) and radii r), floored at -min(r): zero on the ellipsoid, negative inside,
// growing like the distance outside along every axis (exact for a sphere). Far from the data
// the posterior returns to this closed shape instead of to "outside everywhere".
struct PriorMean {
  enum class Kind { Zero, Constant, MaxObserved, Ellipsoid };
  Kind kind = Kind::MaxObserved;
  double value = 0.0;  // used for Constant; resolved for MaxObserved by the GP
  Eigen::VectorXd center, radii;  // Ellipsoid (dim each, radii > 0)
  Eigen::MatrixXd axes;           // Ellipsoid: dim x dim, orthonormal columns
  // "zero", "max", or a number; throws Usage "<who>: expected ..." (who: the flag or argument).
  static PriorMean Parse(const std::string& text, const std::string& who = "prior mean");
  // The ellipsoid of a set of surface points (columns): the principal axes of their covariance,
  // the centre and half-widths of their extent along each axis. RaiseUnseen: every radius at
  // least half the largest (a one-sided view's depth is not seen). AsSeen: the half-widths as
  // they are (the points surround the object; at least 1e-3 of the largest), for an object seen
  // from around, whose thin axes are as thin as seen (the dumbbell's raised radii were 1.6 times
  // its balls'). Throws Usage for fewer than dim + 1 points or a degenerate extent.
  enum class Extent { RaiseUnseen, AsSeen };
  static PriorMean FitEllipsoid(const Eigen::MatrixXd& surface_points, Extent extent = Extent::RaiseUnseen);
  // The same fit, placed by points observed outside (f > 0: a depth camera's free space). A
  // raised radius is centred on the seen extent, so half of the unseen depth it adds lies on the
  // camera's side, in space the camera saw through (one view of the box: 53 % of the free-space
  // samples inside, a 6 cm slab above the seen top face). Along each raised axis the centre moves,
  // keeping the seen extent inside, to the one of kShiftPositions evenly spaced positions that
  // minimises mean(m(s)^2) over the surface points plus kOutsideWeight^2 mean(min(0, m(o))^2) over
  // the outside points (at most kFitPoints evenly spaced of each). The radii and axes are kept.
  // Without outside points or a raised radius: the extent fit.
  struct EllipsoidPlacement {
    Eigen::VectorXd shift;  // per axis: how far the centre moved along it (0 where not raised)
    int raised = 0;         // how many radii were raised (the axes the centre may move along)
    double outside_inside_before = 0.0, outside_inside_after = 0.0;  // share of outside points with m < 0
  };
  static constexpr double kOutsideWeight = 3.0;
  static constexpr int kShiftPositions = 81;
  static constexpr Eigen::Index kFitPoints = 4096;
  static PriorMean FitEllipsoid(const Eigen::MatrixXd& surface_points, const Eigen::MatrixXd& outside_points,
                                EllipsoidPlacement* placement = nullptr, Extent extent = Extent::RaiseUnseen);
  std::string to_string() const;
  // Ellipsoid: m(x) and, when gradient is not null, grad m(x) (dim entries). Checks nothing.
  double ellipsoid_at(const double* x, double* gradient) const;
  void validate(int dim) const;  // Ellipsoid's sizes and radii; throws Usage
};

struct GpOptions {
  PriorMean mean;
  bool learn_noise = false;     // true: one extra hyperparameter log s scales all noise by s^2
  double noise_scale_lower = std::log(1e-3), noise_scale_upper = std::log(1e3);
  solvers::SolverOptions solver;
};

// Value and gradient predictions at q query points.
struct Prediction {
  Eigen::VectorXd mean;        // q
  Eigen::VectorXd variance;    // q   (clamped at 0; see clamped_variances)
  Eigen::MatrixXd gradient;    // dim x q (only when requested)
  Eigen::MatrixXd gradient_cov;  // dim x (dim*q): block t is cov(grad f(q_t)) (only when requested)
  int clamped_variances = 0;   // how many variances came out < 0 by round-off and were set to 0
};

// The joint Gaussian of (f, grad f) over a set of T query points (what the
// grasp modules need along a line of action, eq. 9). Ordering of the
// T*(dim+1) entries: f(q_0..q_{T-1}) first, then grad f(q_t) for t = 0..T-1,
// i.e. index(f(q_t)) = t and index(d_i f(q_t)) = T + t*dim + i. With gradients_from = g > 0
// (predict_joint(Q, g)) only q_g..q_{T-1} carry gradients: index(d_i f(q_t)) = T + (t - g)*dim + i.
struct JointPrediction {
  int dim = 2;
  Eigen::Index T = 0;
  Eigen::VectorXd mean;
  Eigen::MatrixXd cov;
  bool with_gradient = true;
  Eigen::Index gradients_from = 0;
};

// Posterior shapes drawn jointly at many query points (GaussianProcess::sample_joint): column s
// is one shape's f at every query and grad f at the queries gradients_from.. (JointPrediction's
// order). Shapes shared by many grasps (issue 17, item 4).
struct JointSamples {
  Eigen::MatrixXd values;        // entries x samples
  Eigen::Index gradients_from = 0;
  // Added to the prior's diagonal over the queries' entries, relative to each entry's prior
  // variance (the draws carry it as independent noise of that variance): points 1 mm apart
  // with their gradients are nearly linearly dependent. 0 when none was needed.
  double jitter = 0.0;
  int jitter_attempts = 0;       // factorisations that failed before it
  Eigen::Index prior_size = 0;   // observations + query entries
  double prior_entries = 0.0, factor_entries = 0.0;  // stored in the prior's lower triangle / its factor
  double assemble_seconds = 0.0, factor_seconds = 0.0, draw_seconds = 0.0;
};
struct JointSampleOptions {
  int threads = 1;  // column blocks of the draws in parallel; the draws do not depend on it
  // Relative jitters tried in turn on the queries' prior (JointSamples::jitter); Numerical error
  // when the last one fails.
  std::vector<double> jitters{1e-9, 1e-8, 1e-7, 1e-6};
  std::function<bool()> cancelled{};  // polled between column blocks: true throws gpis::Cancelled
  // The most entries of the prior's factor to compute (0: no limit). Over it, sample_joint stops
  // after the symbolic analysis and returns no shapes (values empty, factor_entries the count).
  double max_factor_entries = 0.0;
  bool analyse_only = false;  // stop after the symbolic analysis in any case (its count only)
};

// Whitened cross-covariance columns kept by query point and component (f, or d_i f), from the
// back end's Solver::whiten: predictions repeated at the same points (a refined line's passes,
// then its joint, then its normals) solve each column once, and the posterior covariance of two
// kept entries is k(a, b) - v_a^T v_b (eq. 4). The predictions that take one use it with a
// compact kernel on a back end that whitens (sparse) and ignore it elsewhere. One per thread.
class ColumnMemo {
 public:
  std::size_t columns() const { return index_.size(); }
  std::size_t bytes() const { return bytes_; }
  // Takes other's columns (the points both hold keep this one's).
  void merge(ColumnMemo&& other) {
    for (auto& [key, i] : other.index_)
      if (index_.emplace(key, v_.size()).second) v_.push_back(std::move(other.v_[i]));
    bytes_ = 0;
    for (const auto& v : v_) bytes_ += static_cast<std::size_t>(v.size()) * sizeof(double);
    other = ColumnMemo{};
  }

 private:
  friend class GaussianProcess;
  using Key = std::pair<std::array<double, 3>, int>;  // the point (zero-padded), 0 for f, 1 + i for d_i f
  std::map<Key, std::size_t> index_;
  std::vector<Eigen::VectorXd> v_;  // empty: a zero column (no observation in the support)
  std::size_t bytes_ = 0;
};

class GaussianProcess {
 public:
  GaussianProcess(std::unique_ptr<Kernel> kernel, TrainingData data, GpOptions options = {});
  GaussianProcess(const GaussianProcess& other);
  GaussianProcess& operator=(const GaussianProcess&) = delete;
  ~GaussianProcess();

  const Kernel& kernel() const { return *kernel_; }
  Kernel& kernel() { return *kernel_; }
  const TrainingData& data() const { return data_; }
  const GpOptions& options() const { return options_; }
  // The constant prior mean (0 for an ellipsoid; see prior_mean_at).
  double prior_mean() const { return mean_value_; }
  // The prior mean of (f, grad f) at the columns of Q, JointPrediction ordering (f's first).
  Eigen::VectorXd prior_mean_at(const Points& Q, bool with_gradient) const;
  // m(x) and, when gradient is not null, grad m(x).
  double prior_mean_at(const double* x, double* gradient) const;

  // All hyperparameters in log space: kernel's, then log noise scale if learned.
  int num_params() const;
  Eigen::VectorXd log_params() const;
  void set_log_params(const Eigen::VectorXd& theta);
  Eigen::VectorXd lower_bounds() const;
  Eigen::VectorXd upper_bounds() const;
  std::vector<std::string> param_names() const;
  double noise_scale() const { return noise_scale_; }  // s (1 unless learned)
  // Bounds of the learned log noise scale log s (GpOptions::noise_scale_lower/upper) after
  // construction, as Kernel::set_bounds is for the kernel's. Throws Usage unless both are finite
  // and lower < upper; the current s is left as it is (the optimiser clamps its start).
  void set_noise_bounds(double lower, double upper);

  // Factorise at the current hyperparameters. Throws gpis::Error (Numerical)
  // when the back end reports FAILURE or FATAL_ERROR; NO_CONVERGENCE is returned.
  // `cancelled`, when given, is polled by the back end between its stages
  // (Solver::set_cancelled); when it returns true, fit throws gpis::Cancelled and the
  // model is left unfitted, with its data and hyperparameters as they were.
  const solvers::Summary& fit(const std::function<bool()>& cancelled = {});
  bool fitted() const { return fitted_; }
  // New value observations (columns of X, their values y and noise variances) as
  // they arrive, at the current hyperparameters: the back end's incremental update
  // (sparse: a bordered factor, see SparseCholmod) or a refit where it has none; then
  // the weights. Value observations stay ahead of gradient observations, so a model
  // with gradient observations refits. Throws like fit(); on failure the data and
  // the fit are as before the call.
  const solvers::Summary& add_observations(const Points& X, const Eigen::VectorXd& y, const Eigen::VectorXd& noise_var);
  const solvers::Summary& summary() const;
  const solvers::Solver& solver() const;

  // Log marginal likelihood log p(y | X, theta) and its gradient in log space.
  double log_marginal_likelihood() const;
  Eigen::VectorXd lml_gradient() const;
  // Both at once, with the back end's standard errors (non-zero for stochastic estimates).
  solvers::Solver::LmlEstimate lml_estimate(bool with_gradient) const;

  // Posterior at the columns of Q (eqs. 3-4); with_gradient adds mean gradient
  // and gradient covariance.
  Prediction predict(const Points& Q, bool with_gradient = false) const;
  // Full joint posterior of f (and grad f) over the columns of Q.
  JointPrediction predict_joint(const Points& Q, bool with_gradient = true) const;
  // f at every column of Q and grad f at the columns gradients_from.. only (JointPrediction's
  // ordering with gradients_from): a centre-of-mass grid's values with a line's gradients.
  JointPrediction predict_joint(const Points& Q, Eigen::Index gradients_from) const;
  // The joint of f and grad f over each consecutive group of `group` columns of Q (a
  // JointPrediction per group, its own order), without the covariances between groups: the
  // groups' solves batched (the sparse back end reads its factor once per chunk of 128-256
  // columns instead of once per group). Equal to predict_joint on each group.
  std::vector<JointPrediction> predict_joint_groups(const Points& Q, Eigen::Index group) const;
  // The same, and predict's values-only (mean, variance), taking the columns `memo` holds and
  // keeping the ones solved here (see ColumnMemo); equal to the calls without one.
  JointPrediction predict_joint(const Points& Q, Eigen::Index gradients_from, ColumnMemo& memo) const;
  Prediction predict(const Points& Q, ColumnMemo& memo) const;
  // Posterior mean only (cheap).
  Eigen::VectorXd predict_mean(const Points& Q) const;
  // The posterior mean and, with_gradient, its gradient (eq. 3 and its derivative), in
  // JointPrediction's order (the q values, then point t's gradient at q + t dim + i); no
  // covariances. A compact kernel's cross covariance is sparse (a radius search per query).
  Eigen::VectorXd predict_mean(const Points& Q, bool with_gradient) const;

  // `samples` posterior shapes at the columns of Q, jointly (JointSamples), by Matheron's rule
  // (Wilson et al., "Efficiently sampling functions from Gaussian process posteriors", 2020):
  // w = R z ~ N(0, M) over [the observations; Q's entries] with M = compact_joint_prior_lower
  // (R from CHOLMOD, SparseCovarianceRoot), and f_s(Q) = mean(Q) + w_Q - K_QX A^{-1} w_X.
  // w_X has A's covariance (K + noise, the back end's jitter included), so the shapes' covariance
  // is predict_joint's exactly, plus the reported jitter on the diagonal. Needs a compact kernel,
  // value observations and an exact back end (dense or sparse); Usage error otherwise. The same
  // seed gives the same shapes on any thread count.
  JointSamples sample_joint(const Points& Q, Eigen::Index gradients_from, Eigen::Index samples, std::uint64_t seed,
                            const JointSampleOptions& options = {}) const;
  // Whether sample_joint applies to this model (and why not, if `why` is given).
  bool samples_jointly(std::string* why = nullptr) const;

  // Prior covariance between the training observations and (f, grad f) at Q:
  // n_obs x (q*(dim+1)) in JointPrediction ordering (or n_obs x q without gradients).
  Eigen::MatrixXd cross_covariance(const Points& Q, bool with_gradient) const;
  // Prior covariance of (f, grad f) at Q, JointPrediction ordering.
  Eigen::MatrixXd prior_covariance(const Points& Q, bool with_gradient) const;

  const Eigen::VectorXd& alpha() const { return alpha_; }

 private:
  class Source;
  void require_fitted(const char* what) const;
  void keep_weighted_observations();
  void update_weights(const solvers::Summary& s);
  // Whether predictions can keep whitened columns (a compact kernel, value observations, every
  // weight used, a back end that whitens), and the columns of Q's entries (f at every point,
  // grad f from gradients_from on, JointPrediction's order) from the memo, solving the missing.
  bool memo_applies() const;
  // predict_joint's checks, its JointPrediction's sizes and the prior mean m of its entries.
  JointPrediction joint_frame(const Points& Q, Eigen::Index gradients_from, Eigen::VectorXd& m) const;
  std::vector<const Eigen::VectorXd*> memo_columns(const Points& Q, Eigen::Index gradients_from, ColumnMemo& memo) const;
  std::unique_ptr<Kernel> kernel_;
  TrainingData data_;
  GpOptions options_;
  double mean_value_ = 0.0;
  double noise_scale_ = 1.0;
  std::unique_ptr<solvers::Solver> solver_;
  Eigen::VectorXd residual_;  // y - m
  Eigen::VectorXd alpha_;     // A^{-1} (y - m), eq. 6
  // The observations with a non-zero weight, when they are a small part of the data
  // (subset back ends put weights on the m inducing points only): the posterior mean
  // needs the cross covariance of these alone. Empty when every observation is used.
  TrainingData weighted_data_;
  Eigen::VectorXd weighted_alpha_;
  bool fitted_ = false;
  // The value observations' k-d tree for a compact kernel's cross covariances: built on first
  // use (thread-safe), dropped when the observations change; copies share it (it owns its points).
  std::shared_ptr<const PointIndex> observation_index() const;
  mutable std::mutex index_mutex_;
  mutable std::shared_ptr<const PointIndex> index_;
};

}  // namespace gpis::gp
