#include "gpis/grasp/contact_distribution.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "gpis/error.h"
#include "gpis/grasp/monte_carlo.h"
#include "gpis/solvers/blas_threads.h"
#include "conditional_line_pass.h"
#include "parallel_blocks.h"

namespace gpis::grasp {

namespace {

void check_values(const Eigen::VectorXd& mean_f, const Eigen::MatrixXd& cov_f) {
  const Eigen::Index T = mean_f.size();
  if (T < 1) throw usage_error("contact distribution: empty line (T = 0)");
  if (cov_f.rows() != T || cov_f.cols() != T)
    throw usage_error("contact distribution: covariance is " + std::to_string(cov_f.rows()) + "x" +
                      std::to_string(cov_f.cols()) + ", mean has " + std::to_string(T));
  if (!mean_f.allFinite() || !cov_f.allFinite())
    throw usage_error("contact distribution: mean or covariance is not finite");
  if ((cov_f.diagonal().array() < 0.0).any())
    throw usage_error("contact distribution: negative variance");
}

// P(f_1 > 0, f_2 <= 0) for jointly normal (f_1, f_2) with means m, variances v and covariance c12
// (bivariate_normal_upper; a zero variance makes that variable's event certain or impossible).
double crossing_pair_probability(double m1, double v1, double m2, double v2, double c12) {
  const double s1 = std::sqrt(std::max(v1, 0.0)), s2 = std::sqrt(std::max(v2, 0.0));
  if (!(s1 > 0.0)) return m1 > 0.0 ? (s2 > 0.0 ? normal_cdf(-m2 / s2) : (m2 <= 0.0 ? 1.0 : 0.0)) : 0.0;
  if (!(s2 > 0.0)) return m2 <= 0.0 ? normal_cdf(m1 / s1) : 0.0;
  const double rho = std::clamp(c12 / (s1 * s2), -1.0, 1.0);
  return std::max(0.0, normal_cdf(m1 / s1) - bivariate_normal_upper(-m1 / s1, -m2 / s2, rho));
}

// Upper-tail truncated draw: z ~ N(0,1) restricted to z > alpha, by inversion at w.
inline double draw_above(double alpha, double upper_mass, double w) {
  double y;
  if (alpha > 0.0) {
    y = -normal_quantile(upper_mass * (1.0 - w));
  } else {
    const double pa = 1.0 - upper_mass;  // Phi(alpha), accurate here (alpha <= 0)
    y = normal_quantile(pa + w * upper_mass);
  }
  if (!(y >= alpha)) y = alpha;
  if (!std::isfinite(y)) y = std::isfinite(alpha) ? alpha + 1.0 : 0.0;
  return y;
}
}  // namespace

Eigen::VectorXd ContactDistribution::conditional_on_contact() const {
  const double contact = 1.0 - p_miss;
  if (!(contact > 0.0)) return Eigen::VectorXd::Zero(probability.size());
  return probability / contact;
}

Eigen::VectorXd first_contact_marginal_bounds(const Eigen::VectorXd& mean_f, const Eigen::VectorXd& var_f) {
  const Eigen::Index T = mean_f.size();
  if (var_f.size() != T) throw usage_error("first-contact bounds: mean and variance sizes differ");
  Eigen::VectorXd u(T + 1);
  double survive = 1.0;  // min_{j<k} P(f_j > 0)
  for (Eigen::Index k = 0; k < T; ++k) {
    const double v = var_f(k), m = mean_f(k);
    // Both tails from Phi directly (1 - Phi would lose a far-tail P(f_k > 0) of the inside).
    const double inside = v > 0.0 ? normal_cdf(-m / std::sqrt(v)) : (m <= 0.0 ? 1.0 : 0.0);
    const double outside = v > 0.0 ? normal_cdf(m / std::sqrt(v)) : (m > 0.0 ? 1.0 : 0.0);
    u(k) = std::min(inside, survive);
    survive = std::min(survive, outside);
  }
  u(T) = survive;
  return u;
}

Eigen::VectorXd ContactDistribution::resolved_probability() const {
  Eigen::VectorXd out = probability;
  for (Eigen::Index k = 0; k < out.size() && static_cast<std::size_t>(k) < unreached.size(); ++k)
    if (unreached[static_cast<std::size_t>(k)]) out(k) = 0.0;
  return out;
}

void split_values(const gp::JointPrediction& joint, Eigen::VectorXd& mean_f,
                  Eigen::MatrixXd& cov_f) {
  const Eigen::Index T = joint.T;
  const Eigen::Index n = joint.with_gradient ? T * (joint.dim + 1) : T;
  if (T < 1) throw usage_error("joint prediction: T must be >= 1");
  if (joint.with_gradient && (joint.dim < 1 || joint.dim > 3))
    throw usage_error("joint prediction: dim must be 1, 2 or 3");
  if (joint.mean.size() != n || joint.cov.rows() != n || joint.cov.cols() != n)
    throw usage_error("joint prediction: mean/cov sizes do not match T = " + std::to_string(T) +
                      (joint.with_gradient ? " with gradients" : ""));
  mean_f = joint.mean.head(T);
  cov_f = joint.cov.topLeftCorner(T, T);
}

ContactDistribution first_contact_distribution(const gp::JointPrediction& joint,
                                               const ContactOptions& options) {
  Eigen::VectorXd m;
  Eigen::MatrixXd S;
  split_values(joint, m, S);
  return first_contact_distribution(m, S, options);
}

namespace detail {
void summarise_shifts(const Eigen::MatrixXd& first_s, const Eigen::RowVectorXd& miss, ContactDistribution& out) {
  const Eigen::Index T = first_s.rows(), M = first_s.cols();
  out.probability = first_s.rowwise().mean();
  const Eigen::MatrixXd centred = first_s.colwise() - out.probability;
  out.std_error = (centred.rowwise().squaredNorm() / (static_cast<double>(M) * (M - 1))).cwiseSqrt();
  out.p_miss = miss.mean();
  out.p_miss_std_error =
      std::sqrt((miss.array() - out.p_miss).square().sum() / (static_cast<double>(M) * (M - 1)));
  out.prefix.resize(T);
  double mass = 1.0;
  for (Eigen::Index k = 0; k < T; ++k) out.prefix(k) = (mass -= out.probability(k));
}
}  // namespace detail

namespace {
using detail::summarise_shifts;

// Rounds of lattice points per shift, doubling until the standard errors meet
// options.tv_tolerance and options.abs_tolerance (ContactOptions) or the cap (one round
// if asked): run(first, last) adds the points first..last of every shift,
// summarise(done) fills out from `done` points and returns the implied TV to test (< 0: the
// one of out's standard errors).
template <class Run, class Summarise>
void refine(const ContactOptions& options, bool one_round, std::int64_t first_target, ContactDistribution& out,
            Run run, Summarise summarise) {
  out.points_per_shift = detail::doubling_rounds(first_target, options.max_points_per_shift, run, [&](std::int64_t done) {
    // summarise returns the TV the rule should count beyond the standard errors' (>= 0), or
    // a negative value when the reported standard errors already say it all.
    const double beyond = summarise(done);
    const double worst = std::max(out.std_error.maxCoeff(), out.p_miss_std_error);
    const double implied_tv = beyond >= 0.0 ? beyond : 0.5 * std::sqrt(2.0 / M_PI) * (out.std_error.sum() + out.p_miss_std_error);
    out.tolerance_met = one_round || ((options.abs_tolerance <= 0.0 || 3.0 * worst <= options.abs_tolerance) &&
                                      (options.tv_tolerance <= 0.0 || implied_tv <= options.tv_tolerance));
    return out.tolerance_met;
  });
  // A bin whose control-adjusted estimate came out below 0 (by less than its standard error)
  // reports 0; the rest is renormalised so that the bins and P(miss) still sum to 1.
  if ((out.probability.array() < 0.0).any() || out.p_miss < 0.0) {
    out.probability = out.probability.cwiseMax(0.0);
    out.p_miss = std::max(out.p_miss, 0.0);
    const double total = out.probability.sum() + out.p_miss;
    out.probability /= total;
    out.p_miss /= total;
    double mass = 1.0;
    for (Eigen::Index k = 0; k < out.probability.size(); ++k) out.prefix(k) = (mass -= out.probability(k));
  }
  out.starts_inside_likely = out.probability(0) > 0.5;
}

// The per-evaluation variance of bin k without and with its control (regression coefficient
// beta = Cov(h, d) / Var(d) from the sums over n evaluations; conditional_first_contact).
struct ControlFit {
  double beta = 0.0, plain = 0.0, residual = 0.0;
};
// The plain per-evaluation variance of bin k from its sums h, hh over n evaluations.
double plain_variance(const Eigen::MatrixXd& h, const Eigen::MatrixXd& hh, Eigen::Index k, double n) {
  const double mh = h.row(k).sum() / n;
  return std::max(0.0, hh.row(k).sum() / n - mh * mh);
}
ControlFit fit_control(const Eigen::MatrixXd& h, const Eigen::MatrixXd& hh, const Eigen::MatrixXd& d,
                       const Eigen::MatrixXd& dd, const Eigen::MatrixXd& hd, Eigen::Index k, double n) {
  ControlFit out;
  const double mh = h.row(k).sum() / n, md = d.row(k).sum() / n;
  const double vd = dd.row(k).sum() / n - md * md, chd = hd.row(k).sum() / n - mh * md;
  out.plain = plain_variance(h, hh, k, n);
  out.beta = vd > 1e-300 ? chd / vd : 0.0;
  out.residual = std::max(0.0, out.plain - out.beta * chd);
  return out;
}

// The control rows that pay: gain in standard deviation, sqrt(plain) - sqrt(residual), at least
// 1/500 of the total with controls (so all dropped rows together add at most ~20 % to it on a
// 100-point line). The others are estimated plainly, and after the first round no longer run.
// fit receives every control row's fit.
std::vector<char> paying_controls(const Eigen::MatrixXd& h, const Eigen::MatrixXd& hh, const Eigen::MatrixXd& d,
                                  const Eigen::MatrixXd& dd, const Eigen::MatrixXd& hd, const Eigen::RowVectorXd& miss,
                                  const Eigen::RowVectorXd& miss2, double n, const std::vector<char>& control,
                                  std::vector<ControlFit>& fit) {
  const Eigen::Index T = h.rows();
  fit.assign(static_cast<std::size_t>(T), ControlFit{});
  const double mm = miss.sum() / n;
  double total = std::sqrt(std::max(0.0, miss2.sum() / n - mm * mm));
  for (Eigen::Index k = 0; k < T; ++k) {
    if (control[static_cast<std::size_t>(k)]) {
      fit[static_cast<std::size_t>(k)] = fit_control(h, hh, d, dd, hd, k, n);
      total += std::sqrt(fit[static_cast<std::size_t>(k)].residual);
    }
  }
  std::vector<char> keep = control;
  for (Eigen::Index k = 0; k < T; ++k) {
    const ControlFit& f = fit[static_cast<std::size_t>(k)];
    if (keep[static_cast<std::size_t>(k)] && std::sqrt(f.plain) - std::sqrt(f.residual) < 2e-3 * total)
      keep[static_cast<std::size_t>(k)] = 0;
  }
  return keep;
}

// 1 + the last row with a control (0: none): the pass skips the control logic past it.
Eigen::Index control_rows_of(const std::vector<char>& control) {
  for (std::size_t k = control.size(); k > 0; --k)
    if (control[k - 1]) return static_cast<Eigen::Index>(k);
  return 0;
}

// ContactMethod::Conditional (see the header and conditional_line_pass.h).
ContactDistribution conditional_first_contact(const Eigen::VectorXd& mean_f, const Eigen::MatrixXd& cov_f,
                                              const ContactOptions& options) {
  const Eigen::Index T = mean_f.size();
  gp::JointPrediction values;
  values.T = T;
  values.with_gradient = false;
  values.mean = mean_f;
  values.cov = cov_f;
  // Single-threaded BLAS for the small factor: OpenBLAS workers left spinning after a
  // threaded call compete with the pass below for the cores.
  const solvers::BlasThreads serial_blas(1);
  const JointFactor F = factor_joint(values, options.factor_floor);
  const detail::RotatedLineFactor R = detail::rotate_line_factor(F, T);
  ContactDistribution out;
  out.covariance_error = F.residual_variance;
  out.factor_rank = F.rank;
  const int M = options.shifts;
  out.shifts = M;
  const int threads = detail::resolve_threads(options.threads, "contact distribution");
  const detail::ConditionalLinePass pass(R, M, options.seed);
  Eigen::MatrixXd first_sum = Eigen::MatrixXd::Zero(T, M);
  Eigen::RowVectorXd miss_sum = Eigen::RowVectorXd::Zero(M);
  const int dw = R.lattice_dim();
  // Control variates: d_k(w) = P(f_{k-1} > 0, f_k <= 0 | w) on the bins that can hold mass (both
  // upper bounds on P(first = k), the marginal one and E d_k, above kControlFloor); E d_k from the
  // factor's covariance, the one the pass integrates.
  constexpr double kControlFloor = 1e-10;
  const Eigen::VectorXd var_l = F.L.rowwise().squaredNorm();
  const Eigen::VectorXd marginal = first_contact_marginal_bounds(F.mean.head(T), var_l.head(T));
  Eigen::VectorXd expected_d = Eigen::VectorXd::Zero(T);
  std::vector<char> control(static_cast<std::size_t>(T), 0);
  for (Eigen::Index k = 0; k < T && dw > 0 && options.control_variates; ++k) {
    const double sd = std::sqrt(var_l(k));
    expected_d(k) = k == 0 ? (sd > 0.0 ? normal_cdf(-F.mean(0) / sd) : (F.mean(0) <= 0.0 ? 1.0 : 0.0))
                           : crossing_pair_probability(F.mean(k - 1), var_l(k - 1), F.mean(k), var_l(k),
                                                       F.L.row(k - 1).dot(F.L.row(k)));
    if (std::min(expected_d(k), marginal(k)) > kControlFloor) control[static_cast<std::size_t>(k)] = 1;
  }
  Eigen::Index control_rows = control_rows_of(control);
  Eigen::MatrixXd d_sum = Eigen::MatrixXd::Zero(T, M), dd_sum = d_sum, hd_sum = d_sum, hh_sum = d_sum;
  Eigen::RowVectorXd miss2_sum = Eigen::RowVectorXd::Zero(M);
  Eigen::VectorXd beta = Eigen::VectorXd::Zero(T);
  constexpr double kTableError = 2e-11;
  std::vector<detail::ControlSums> sums(static_cast<std::size_t>(M));
  for (int s = 0; s < M; ++s)
    sums[static_cast<std::size_t>(s)] = {&control,          control_rows,         d_sum.col(s).data(), dd_sum.col(s).data(),
                                         hd_sum.col(s).data(), hh_sum.col(s).data(), &miss2_sum(s)};
  // rank <= 1: exact in one point
  refine(
      options, dw == 0, dw > 0 ? options.points_per_shift : 1, out,
      [&](std::int64_t first, std::int64_t last) {
        if (first > 1 && control_rows > 0) {
          // After the first round keep the controls that pay: a control row costs the pass that
          // row for every evaluation, past the point where all of them have made contact.
          std::vector<ControlFit> fits;
          control = paying_controls(first_sum, hh_sum, d_sum, dd_sum, hd_sum, miss_sum, miss2_sum,
                                    2.0 * static_cast<double>(first - 1) * M, control, fits);
          control_rows = control_rows_of(control);
          for (auto& c : sums) c.rows = control_rows;
        }
        detail::for_blocks(M, 1, threads, [&](Eigen::Index s, Eigen::Index, Eigen::Index) {
          pass.run(static_cast<int>(s), first, last, first_sum.col(s).data(), miss_sum(s),
                   [](Eigen::Index, const double*, Eigen::Index, double, double, double) {},
                   control_rows > 0 ? &sums[static_cast<std::size_t>(s)] : nullptr);
        });
      },
      [&](std::int64_t done) {
        const double points = static_cast<double>(done);
        Eigen::MatrixXd first_s = first_sum / points;
        Eigen::RowVectorXd miss_s = miss_sum / points;
        if (control_rows > 0) {
          // Per bin the regression coefficient beta_k = Cov(h_k, d_k) / Var(d_k) over all evaluations
          // (every shift), and p_k = mean h_k - beta_k (mean d_k - E d_k) per shift: unbiased for any
          // fixed beta, of variance Var(h_k) (1 - corr^2).
          const double n = 2.0 * points * M;  // evaluations, each weighted 1/2 in the sums
          Eigen::VectorXd residual = Eigen::VectorXd::Zero(T + 1);  // per-evaluation variance after the control
          // (Also on the last round: a control that does not pay only adds its noise, e.g. to the
          // far bins of a line inside the object, which would otherwise come out exactly 0.)
          std::vector<ControlFit> fits;
          const std::vector<char> used =
              paying_controls(first_sum, hh_sum, d_sum, dd_sum, hd_sum, miss_sum, miss2_sum, n, control, fits);
          beta.setZero();
          for (Eigen::Index k = 0; k < T; ++k) {
            if (!used[static_cast<std::size_t>(k)]) {
              residual(k) = plain_variance(first_sum, hh_sum, k, n);
              continue;
            }
            const ControlFit& f = fits[static_cast<std::size_t>(k)];
            const Eigen::RowVectorXd adjusted =
                first_s.row(k) - f.beta * (d_sum.row(k) / points - Eigen::RowVectorXd::Constant(M, expected_d(k)));
            if (adjusted.mean() < 0.0) {  // a bin of almost no mass: its plain estimate, >= 0, instead
              residual(k) = f.plain;
              beta(k) = 0.0;
              continue;
            }
            first_s.row(k) = adjusted;
            // Where h_k = d_k the residual is round-off, which must not weigh in the correction below.
            residual(k) = f.residual > 1e-10 * f.plain ? f.residual : 0.0;
            beta(k) = f.beta;
          }
          const double mm = miss_sum.sum() / n;
          residual(T) = std::max(0.0, miss2_sum.sum() / n - mm * mm);
          // Each shift's bins and P(miss) sum to 1 again: the controls' discrepancy is spread in
          // proportion to the residual variances (the least-squares correction under the constraint).
          const double total = residual.sum();
          if (total > 0.0)
            for (int s = 0; s < M; ++s) {
              const double excess = first_s.col(s).sum() + miss_s(s) - 1.0;
              first_s.col(s) -= excess * residual.head(T) / total;
              miss_s(s) -= excess * residual(T) / total;
            }
        }
        summarise_shifts(first_s, miss_s, out);
        if (control_rows > 0) {
          // Floors on a control bin's standard error, which the shifts' spread does not show:
          //  * the tabulated tail's error (<= 1e-11 per Q, NormalTailTable) in h and in beta d, which
          //    does not average out (where h_k = d_k the shifts agree to round-off);
          //  * the rare w where an earlier point is also <= 0 (h_k < d_k there): the few evaluations
          //    that fall there make the bin's error skewed, which the spread over the shifts does
          //    not show. A region of w measure < 5.8 / n holds none of the n evaluations with
          //    probability > 0.3 %, each unit of it moves the bin by at most 1 + |beta|, and it
          //    never holds more than the mass of contact before k - 1: 3 se covers
          //    min(that mass, 5.8 (1 + |beta|) / n). Seen on independent points (a 4e-4-probable
          //    contact at k = 0): bin 2 came out 2e-5 high with standard errors of 1e-6, in most
          //    seeds, also when some 30 evaluations had h_2 < d_2.
          //  The rule that doubles the points counts that region once, not once per bin: it has
          //  measure < 5.8 / n in all bins together, and moves at most 1 + max |beta| of
          //  probability per unit of it (h sums to <= 1, and beta d over the bins of one crossing).
          const double n_evaluations = 2.0 * points * M;
          double earlier = 0.0, noise_sum = 0.0, max_beta = 0.0;  // earlier: P(first <= k - 2), plain means
          bool floored = false;
          for (Eigen::Index k = 0; k < T; ++k) {
            if (k >= 2) earlier += std::max(0.0, first_sum.row(k - 2).sum() / (points * M));
            out.std_error(k) = std::hypot(out.std_error(k), kTableError * (1.0 + std::abs(beta(k))));
            noise_sum += out.std_error(k);
            // Every bin has that blind spot (a region no evaluation reached), bounded by the bin's own
            // upper bounds, marginal and E d_k; with its control, by the earlier contact mass too.
            double bound = std::min(marginal(k), expected_d(k));
            if (control[static_cast<std::size_t>(k)] && beta(k) != 0.0) bound = std::min(bound, earlier);
            if (bound > 0.0) {
              const double rare = std::min(bound, 5.8 * (1.0 + std::abs(beta(k))) / n_evaluations) / 3.0;
              out.std_error(k) = std::hypot(out.std_error(k), rare);
              max_beta = std::max(max_beta, std::abs(beta(k)));
              floored = true;
            }
          }
          out.p_miss_std_error = std::hypot(out.p_miss_std_error, kTableError);
          if (marginal(T) > 0.0)
            out.p_miss_std_error = std::hypot(out.p_miss_std_error, std::min(marginal(T), 5.8 / n_evaluations) / 3.0);
          return 0.5 * std::sqrt(2.0 / M_PI) * (noise_sum + out.p_miss_std_error) +
                 (floored ? 0.5 * std::min(1.0, 5.8 * (1.0 + max_beta) / n_evaluations) : 0.0);
        }
        return -1.0;
      });
  out.control_bins = static_cast<int>((beta.array() != 0.0).count());
  return out;
}

// ContactMethod::LineOrder (the header comment).
ContactDistribution line_order_first_contact(const Eigen::VectorXd& mean_f, const Eigen::MatrixXd& cov_f,
                                             const ContactOptions& options) {
  const Eigen::Index T = mean_f.size();
  const double jitter = options.jitter * cov_f.diagonal().maxCoeff();
  Eigen::MatrixXd cov_j = cov_f;
  cov_j.diagonal().array() += jitter;
  const SemidefiniteCholesky chol = semidefinite_cholesky(cov_j, options.singular_tolerance);
  const Eigen::MatrixXd& L = chol.L;

  ContactDistribution out;
  out.deterministic_steps = static_cast<int>(T) - chol.rank;
  out.degenerate = chol.rank == 0;
  out.jitter_added = jitter;
  const int M = out.degenerate ? 2 : options.shifts;
  out.shifts = M;

  const RichtmyerLattice lattice(static_cast<int>(T));
  const Eigen::VectorXd& z = lattice.generator();
  std::mt19937_64 rng(options.seed);
  Eigen::MatrixXd shift(T, M);
  for (int s = 0; s < M; ++s)
    for (Eigen::Index k = 0; k < T; ++k) shift(k, s) = uniform_from_bits(rng());

  // prefix_sum(k, s) = sum over lattice points of prod_{j<=k} P(f_j > 0 | f_<j).
  Eigen::MatrixXd prefix_sum = Eigen::MatrixXd::Zero(T, M);
  constexpr Eigen::Index kChunk = 512;
  Eigen::MatrixXd Y(kChunk, T);  // standardised draws, row = lattice point
  Eigen::VectorXd prod(kChunk), cond(kChunk);

  // One pass over lattice points first..last (inclusive) for shift s.
  auto pass = [&](int s, std::int64_t first, std::int64_t last) {
    for (std::int64_t start = first; start <= last; start += kChunk) {
      const Eigen::Index B = static_cast<Eigen::Index>(std::min<std::int64_t>(kChunk, last - start + 1));
      prod.head(B).setOnes();
      Eigen::Index active = B;
      for (Eigen::Index k = 0; k < T && active > 0; ++k) {
        if (k > 0) cond.head(B).noalias() = Y.topLeftCorner(B, k) * L.row(k).head(k).transpose();
        else cond.head(B).setZero();
        const bool det = chol.deterministic[static_cast<std::size_t>(k)];
        const double lkk = L(k, k), mk = mean_f(k), zk = z(k), dk = shift(k, s);
        double acc = 0.0;
        active = 0;
        for (Eigen::Index b = 0; b < B; ++b) {
          if (prod(b) <= 0.0) {
            Y(b, k) = 0.0;
            continue;
          }
          if (det) {  // f_k = mk + cond exactly: probability 1 or 0
            if (!(mk + cond(b) > 0.0)) prod(b) = 0.0;
            Y(b, k) = 0.0;
          } else {
            const double alpha = -(mk + cond(b)) / lkk;  // f_k > 0  <=>  z_k > alpha
            const double upper_mass = normal_cdf(-alpha);
            prod(b) *= upper_mass;
            if (prod(b) > 0.0 && k + 1 < T) {
              double x = static_cast<double>(start + b) * zk + dk;
              x -= std::floor(x);
              Y(b, k) = draw_above(alpha, upper_mass, std::abs(2.0 * x - 1.0));
            } else {
              Y(b, k) = 0.0;
            }
          }
          if (prod(b) > 0.0) ++active;
          acc += prod(b);
        }
        prefix_sum(k, s) += acc;
      }
    }
  };

  refine(
      options, out.degenerate, out.degenerate ? 1 : options.points_per_shift, out,
      [&](std::int64_t first, std::int64_t last) {
        for (int s = 0; s < M; ++s) pass(s, first, last);
      },
      [&](std::int64_t done) {
        const Eigen::MatrixXd prefix_s = prefix_sum / static_cast<double>(done);
        // P(first = k) per shift: prefix(k-1) - prefix(k).
        Eigen::MatrixXd first_s(T, M);
        first_s.row(0) = Eigen::RowVectorXd::Ones(M) - prefix_s.row(0);
        for (Eigen::Index k = 1; k < T; ++k) first_s.row(k) = prefix_s.row(k - 1) - prefix_s.row(k);
        summarise_shifts(first_s, prefix_s.row(T - 1), out);
        out.prefix = prefix_s.rowwise().mean();
        return -1.0;
      });
  return out;
}

// Item 2 of issue 20: the bins no lattice point reached (estimate exactly 0) get an
// estimate from an upper bound on their probability, unless the bound is 0 (the bin
// provably has no mass):
//   P(first = k) <= min( min_{j<k} P(f_j > 0), P(f_{k-1} > 0, f_k <= 0) + 1e-14 ),
//   P(miss)      <= min_j P(f_j > 0).
// Such a bin reports kUnreachedShare * u with standard error u/2: the truth lies in [0, u],
// within 2 standard errors of it. Not u/2: these bounds are loose where a line runs deep inside
// the object (a product of many small probabilities bounded by its smallest factor), and the
// lattice never reaching a bin is evidence that its mass is far below u; at u/2, 50-80 such
// bins of a line added 2e-3 of total variation (bench_contact_lines). The added mass is taken
// from the rest in proportion, so the bins still sum to 1 with P(miss).
constexpr double kUnreachedShare = 1e-3;
void fill_unreached_bins(const Eigen::VectorXd& mean_f, const Eigen::MatrixXd& cov_f, ContactDistribution& out) {
  const Eigen::Index T = mean_f.size();
  const Eigen::VectorXd marginal = first_contact_marginal_bounds(mean_f, cov_f.diagonal());
  double added = 0.0;
  out.unreached.assign(static_cast<std::size_t>(T + 1), false);
  for (Eigen::Index k = 0; k <= T; ++k) {
    double& p = k < T ? out.probability(k) : out.p_miss;
    double& se = k < T ? out.std_error(k) : out.p_miss_std_error;
    if (p == 0.0) {
      double bound = marginal(k);
      // The step from k - 1 to k crosses zero (closed form; 1e-14 its absolute error's bound).
      if (k > 0 && k < T)
        bound = std::min(bound, crossing_pair_probability(mean_f(k - 1), cov_f(k - 1, k - 1), mean_f(k), cov_f(k, k),
                                                          cov_f(k - 1, k)) + 1e-14);
      if (bound > 0.0) {
        p = kUnreachedShare * bound;
        se = 0.5 * bound;
        added += p;
        ++out.unreached_bins;
        out.unreached[static_cast<std::size_t>(k)] = true;
      }
    }
  }
  if (added > 0.0) {
    out.probability /= 1.0 + added;
    out.p_miss /= 1.0 + added;
    out.unreached_mass = added / (1.0 + added);
    double mass = 1.0;
    for (Eigen::Index k = 0; k < T; ++k) out.prefix(k) = (mass -= out.probability(k));
  }
}
}  // namespace

ContactDistribution first_contact_distribution(const Eigen::VectorXd& mean_f,
                                               const Eigen::MatrixXd& cov_f,
                                               const ContactOptions& options) {
  check_values(mean_f, cov_f);
  if (options.shifts < 2) throw usage_error("contact distribution: shifts must be >= 2");
  if (options.points_per_shift < 1)
    throw usage_error("contact distribution: points_per_shift must be >= 1");
  if (!(options.tv_tolerance >= 0.0) || !(options.abs_tolerance >= 0.0))
    throw usage_error("contact distribution: tv_tolerance and abs_tolerance must be >= 0");
  if (options.max_points_per_shift < options.points_per_shift)
    throw usage_error("contact distribution: max_points_per_shift must be >= points_per_shift");
  if (!(options.jitter >= 0.0)) throw usage_error("contact distribution: jitter must be >= 0");
  // Zero variance along the line takes the line-order path's deterministic answer.
  ContactDistribution out = options.method == ContactMethod::Conditional && cov_f.diagonal().maxCoeff() > 0.0
                                ? conditional_first_contact(mean_f, cov_f, options)
                                : line_order_first_contact(mean_f, cov_f, options);
  // The shifts' standard error widened to Student t with shifts - 1 degrees of freedom, so that
  // 3 std_error is a 99.73 % interval (the adaptive rule above used the plain one).
  const double widen = student_t_quantile(normal_cdf(3.0), out.shifts - 1) / 3.0;
  out.std_error *= widen;
  out.p_miss_std_error *= widen;
  fill_unreached_bins(mean_f, cov_f, out);
  return out;
}

PaperContactDistribution paper_contact_distribution(const gp::JointPrediction& joint,
                                                    const MvnOptions& mvn,
                                                    const ContactOptions& miss_options) {
  Eigen::VectorXd m;
  Eigen::MatrixXd S;
  split_values(joint, m, S);
  return paper_contact_distribution(m, S, mvn, miss_options);
}

PaperContactDistribution paper_contact_distribution(const Eigen::VectorXd& mean_f,
                                                    const Eigen::MatrixXd& cov_f,
                                                    const MvnOptions& mvn,
                                                    const ContactOptions& miss_options) {
  check_values(mean_f, cov_f);
  const Eigen::Index T = mean_f.size();
  PaperContactDistribution out;
  out.density_at_zero = Eigen::VectorXd::Zero(T);
  out.prefix_given_zero = Eigen::VectorXd::Zero(T);
  out.prefix_error = Eigen::VectorXd::Zero(T);
  out.weight = Eigen::VectorXd::Zero(T);
  const double max_var = cov_f.diagonal().maxCoeff();
  for (Eigen::Index k = 0; k < T; ++k) {
    const double var = cov_f(k, k);
    if (!(var > miss_options.singular_tolerance * max_var) || var <= 0.0) {
      ++out.deterministic_points;  // p(f_k = 0) is a point mass or zero: weight left at 0
      continue;
    }
    const double sd = std::sqrt(var);
    out.density_at_zero(k) = normal_pdf(mean_f(k) / sd) / sd;
    if (k == 0) {
      out.prefix_given_zero(k) = 1.0;
    } else {
      // Condition f_0..f_{k-1} on f_k = 0 (Sec. V.A, the conditional p_c).
      const Eigen::VectorXd c = cov_f.col(k).head(k);
      const Eigen::VectorXd cm = mean_f.head(k) - c * (mean_f(k) / var);
      Eigen::MatrixXd cc = cov_f.topLeftCorner(k, k) - c * c.transpose() / var;
      cc = 0.5 * (cc + cc.transpose());
      MvnOptions o = mvn;
      o.seed = mvn.seed + static_cast<std::uint64_t>(k);
      // One budget for all T CDFs: each gets the rest shared by the CDFs left.
      o.max_work = std::max(mvn.max_work - out.work, 0.0) / static_cast<double>(T - k);
      if (!(o.max_work > 0.0)) o.max_work = 1.0;  // spent: one round each
      // Round-off makes the conditional covariance slightly indefinite on fine
      // lines: the same controlled jitter as the exact pass (relative to Var f).
      o.jitter = std::max(mvn.jitter, miss_options.jitter * max_var / std::max(cc.diagonal().maxCoeff(), 1e-300));
      const MvnResult r = mvn_orthant_positive(cm, cc, o);
      out.prefix_given_zero(k) = r.probability;
      out.prefix_error(k) = r.error;
      out.evaluations += r.evaluations;
      out.work += r.work;
      if (r.status == MvnStatus::MaxEvaluations) out.all_converged = false;
    }
    out.weight(k) = out.density_at_zero(k) * out.prefix_given_zero(k);
  }
  const ContactDistribution exact = first_contact_distribution(mean_f, cov_f, miss_options);
  out.p_miss = exact.p_miss;
  out.p_miss_std_error = exact.p_miss_std_error;
  out.normaliser = out.weight.sum();
  if (out.normaliser > 0.0 && std::isfinite(out.normaliser)) {
    out.probability = out.weight / out.normaliser;
  } else {
    // Degenerate (zero variance or no weight anywhere): the deterministic first crossing.
    out.degenerate = true;
    out.probability = Eigen::VectorXd::Zero(T);
    for (Eigen::Index k = 0; k < T; ++k)
      if (mean_f(k) <= 0.0) {
        out.probability(k) = 1.0;
        break;
      }
  }
  out.probability_with_miss = out.probability * (1.0 - out.p_miss);
  return out;
}

}  // namespace gpis::grasp
