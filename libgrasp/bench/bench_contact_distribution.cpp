// Benchmark of the contact distribution along a T = 100 line (issue 5 targets):
//  * exact discrete first-contact distribution (3b): time and TV error against
//    a large Monte Carlo reference (default 10^7 samples; argv[1] overrides);
//  * the paper's formula (3a) with one Genz-Bretz MVN CDF per t, timed in the
//    same run at the same per-CDF error target;
//  * 10^5 joint Monte Carlo samples of (f, grad f) at T = 100 (joint size 300);
//  * 3b by the conditional Monte Carlo estimator (ContactMethod::Conditional), against
//    the same reference.
// Synthetic joint Gaussian: squared-exponential GP (s2 = 0.01, l = 0.3) around
// the signed distance of a disc (centre (1, 0.1), radius 0.4), line from (0,0)
// along +x over length 2. Prints JSON.
#include <chrono>
#include <ctime>
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <nlohmann/json.hpp>
#include <random>
#include <vector>

#include "gpis/gp/allocator.h"
#include "gpis/grasp/contact_distribution.h"
#include "gpis/grasp/divergence.h"
#include "gpis/grasp/monte_carlo.h"
#include "gpis/grasp/mvn_cdf.h"
#include "gpis/grasp/normal_distribution.h"

using namespace gpis::grasp;
using Clock = std::chrono::steady_clock;

namespace {
double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}
// Process CPU time (all threads): on a shared, oversubscribed machine the wall
// clock overstates the cost, so both are reported.
double cpu_seconds() { return static_cast<double>(std::clock()) / CLOCKS_PER_SEC; }

gpis::gp::JointPrediction se_disc_joint(Eigen::Index T, double s2, double ell) {
  const Eigen::Vector2d c(1.0, 0.1);
  const double r = 0.4, l2 = ell * ell;
  Eigen::MatrixXd Q(2, T);
  // Scalar stores (a fixed-size Vector2d temporary assigned to a dynamic column
  // tripped g++ 12's -Wstringop-overread false positive under -Werror).
  for (Eigen::Index k = 0; k < T; ++k) {
    Q(0, k) = 2.0 * static_cast<double>(k) / (static_cast<double>(T) - 1.0);
    Q(1, k) = 0.0;
  }
  gpis::gp::JointPrediction J;
  J.dim = 2;
  J.T = T;
  const Eigen::Index n = 3 * T;
  J.mean.resize(n);
  J.cov.resize(n, n);
  for (Eigen::Index t = 0; t < T; ++t) {
    const Eigen::Vector2d d = Q.col(t) - c;
    J.mean(t) = d.norm() - r;
    J.mean(T + 2 * t) = d(0) / d.norm();
    J.mean(T + 2 * t + 1) = d(1) / d.norm();
  }
  for (Eigen::Index p = 0; p < T; ++p)
    for (Eigen::Index q = 0; q < T; ++q) {
      const Eigen::Vector2d d = Q.col(p) - Q.col(q);
      const double k = s2 * std::exp(-d.squaredNorm() / (2 * l2));
      J.cov(p, q) = k;
      for (int j = 0; j < 2; ++j) {
        J.cov(p, T + 2 * q + j) = J.cov(T + 2 * q + j, p) = k * d(j) / l2;
        for (int i = 0; i < 2; ++i)
          J.cov(T + 2 * p + i, T + 2 * q + j) = k * ((i == j) / l2 - d(i) * d(j) / (l2 * l2));
      }
    }
  return J;
}

Eigen::VectorXd with_miss(const Eigen::VectorXd& p, double miss) {
  Eigen::VectorXd out(p.size() + 1);
  out.head(p.size()) = p;
  out(p.size()) = miss;
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  gpis::gp::keep_freed_memory_for_reuse();  // what the gpis binary does first (gpis/gp/allocator.h)
  const Eigen::Index reference_samples = argc > 1 ? std::atol(argv[1]) : 10000000;
  const Eigen::Index T = 100;
  const auto J = se_disc_joint(T, 0.01, 0.3);
  nlohmann::json out;
  out["T"] = T;
  out["reference_samples"] = reference_samples;

  // Monte Carlo reference (f only, plus normals for a 10^6 subset).
  auto t0 = Clock::now();
  MonteCarloOptions ref_opt;
  ref_opt.samples = reference_samples;
  ref_opt.seed = 2024;
  ref_opt.normals = false;
  const MonteCarloContact ref = monte_carlo_first_contact(J, ref_opt);
  out["reference_seconds"] = seconds_since(t0);
  out["reference_p_miss"] = ref.p_miss;
  const Eigen::VectorXd ref_hist = with_miss(ref.contact_fraction, ref.p_miss);
  // The reference's own noise: TV between two independent references of the same size
  // (expected ~ 0.5 sum_k sqrt(2 p_k (1 - p_k) / (pi N)) * sqrt(2)).
  {
    MonteCarloOptions o2 = ref_opt;
    o2.seed = 4048;
    const MonteCarloContact ref2 = monte_carlo_first_contact(J, o2);
    out["reference_vs_second_reference_tv"] = total_variation(with_miss(ref2.contact_fraction, ref2.p_miss), ref_hist);
    double expected = 0.0;
    for (Eigen::Index k = 0; k < ref_hist.size(); ++k)
      expected += 0.5 * std::sqrt(2.0 * ref_hist(k) * (1.0 - ref_hist(k)) / (M_PI * reference_samples));
    out["reference_expected_tv_noise"] = expected;
  }

  // 3b at increasing lattice sizes.
  nlohmann::json exact = nlohmann::json::array();
  for (std::int64_t points : {32, 64, 128, 256, 512, 1024, 4096, 16384, 65536}) {
    ContactOptions o;
    o.points_per_shift = points;
    o.shifts = 8;
    const int reps = points <= 512 ? 20 : (points <= 4096 ? 3 : 1);
    ContactDistribution d;
    t0 = Clock::now();
    for (int r = 0; r < reps; ++r) d = first_contact_distribution(J, o);
    const double sec = seconds_since(t0) / reps;
    const Eigen::VectorXd h = with_miss(d.probability, d.p_miss);
    // TV expected from the estimator's own noise alone: E|e| = sqrt(2/pi) se per bin.
    const double noise_tv =
        0.5 * std::sqrt(2.0 / M_PI) * (d.std_error.sum() + d.p_miss_std_error);
    exact.push_back({{"points_per_shift", points},
                     {"expected_tv_from_std_error", noise_tv},
                     {"shifts", o.shifts},
                     {"ms", 1e3 * sec},
                     {"tv_vs_reference", total_variation(h, ref_hist)},
                     {"kl_ref_to_exact_finite", std::isfinite(kl_divergence(ref_hist, h))},
                     {"paper_kl_vs_reference", paper_kl_divergence(h, ref_hist)},
                     {"max_std_error", d.std_error.maxCoeff()},
                     {"p_miss", d.p_miss}});
  }
  out["exact_3b"] = exact;

  // 3b by ContactMethod::Conditional (contact_distribution.h), same reference.
  nlohmann::json conditional = nlohmann::json::array();
  // Each row: the fastest of `reps` calls (the shifts run on `threads` threads; same result).
  nlohmann::json target;  // the fastest row with TV <= 1e-3 (the speed target)
  for (int threads : {1, 2})
  for (std::int64_t points : {64, 128, 256, 512, 1024, 1536, 2048, 4096}) {
    const int reps = points <= 2048 ? 7 : 3;
    ContactOptions o;
    o.method = ContactMethod::Conditional;
    o.points_per_shift = points;
    o.shifts = 8;
    o.threads = threads;
    ContactDistribution c;
    double sec = 1e300;
    for (int r = 0; r < reps; ++r) {
      t0 = Clock::now();
      c = first_contact_distribution(J, o);
      sec = std::min(sec, seconds_since(t0));
    }
    const Eigen::VectorXd h = with_miss(c.probability, c.p_miss);
    const double tv = total_variation(h, ref_hist);
    if (tv <= 1e-3 && (target.is_null() || 1e3 * sec < target["ms"].get<double>()))
      target = {{"points_per_shift", points}, {"shifts", 8}, {"threads", threads}, {"ms", 1e3 * sec}, {"tv_vs_reference", tv}};
    conditional.push_back({{"points_per_shift", points},
                           {"shifts", 8},
                           {"threads", threads},
                           {"rank", c.factor_rank},
                           {"ms", 1e3 * sec},
                           {"tv_vs_reference", tv},
                           {"expected_tv_from_std_error",
                            0.5 * std::sqrt(2.0 / M_PI) * (c.std_error.sum() + c.p_miss_std_error)}});
  }
  out["conditional_3b"] = conditional;
  out["fastest_3b_with_tv_at_most_1e-3"] = target;  // null: no row reached TV <= 1e-3

  // 3a: one MVN orthant CDF per t (paper's formula) at per-CDF error 1e-3 and 1e-4.
  nlohmann::json paper = nlohmann::json::array();
  for (double tol : {1e-3}) {  // 1e-4 measured once: 200 s, TV unchanged (3a's bias dominates)
    MvnOptions mo;
    mo.abs_tolerance = tol;
    mo.shifts = 8;
    mo.initial_points = 64;
    ContactOptions miss;
    miss.points_per_shift = 256;
    t0 = Clock::now();
    const PaperContactDistribution pd = paper_contact_distribution(J, mo, miss);
    const double sec = seconds_since(t0);
    const Eigen::VectorXd h = with_miss(pd.probability_with_miss, pd.p_miss);
    paper.push_back({{"mvn_abs_tolerance", tol},
                     {"ms", 1e3 * sec},
                     {"evaluations", pd.evaluations},
                     {"all_converged", pd.all_converged},
                     {"normaliser", pd.normaliser},
                     {"tv_vs_reference", total_variation(h, ref_hist)},
                     {"paper_kl_vs_reference", paper_kl_divergence(h, ref_hist)}});
  }
  out["paper_3a"] = paper;
  // The speed target: 3b against 3a at the same accuracy. 3a's TV against the reference is its
  // bias (a finer per-CDF tolerance leaves it unchanged), so "the same accuracy" is the fastest
  // 3b row, either method, whose TV is no larger than 3a's; speedup = 3a ms / that row's ms.
  nlohmann::json speedups = nlohmann::json::array();
  for (const auto& row : paper) {
    const double paper_tv = row["tv_vs_reference"].get<double>();
    const double paper_ms = row["ms"].get<double>();
    nlohmann::json best;
    for (const auto& [name, rows] : {std::pair{"line_order", &exact}, std::pair{"conditional", &conditional}})
      for (const auto& r : *rows)
        if (r["tv_vs_reference"].get<double>() <= paper_tv &&
            (best.is_null() || r["ms"].get<double>() < best["ms"].get<double>()))
          best = {{"method", name}, {"points_per_shift", r["points_per_shift"]}, {"ms", r["ms"]},
                  {"tv_vs_reference", r["tv_vs_reference"]}};
    nlohmann::json entry{{"paper_tv", paper_tv}, {"paper_ms", paper_ms}, {"fastest_3b_at_least_as_accurate", best}};
    if (!best.is_null()) entry["speedup"] = paper_ms / best["ms"].get<double>();
    entry["target_speedup"] = 50.0;
    speedups.push_back(entry);
  }
  out["speedup_3b_over_3a_at_equal_accuracy"] = speedups;

  // Joint Monte Carlo: 10^5 full joint samples (n = 300 rows), twice: the first call
  // faults in its 240 MB result, the second reuses freed memory (the allocator setting).
  for (const char* key : {"joint_samples_1e5_first_call", "joint_samples_1e5_second_call"}) {
    t0 = Clock::now();
    double cpu0 = cpu_seconds();
    double covariance_error = 0.0;
    const Eigen::MatrixXd X = sample_joint(J, 100000, 7, &covariance_error);
    out[key] = {{"seconds", seconds_since(t0)},
                {"cpu_seconds", cpu_seconds() - cpu0},
                {"covariance_error", covariance_error},
                {"checksum", X.col(0).sum()}};
  }
  out["joint_factor_rank"] = factor_joint(J).rank;
  double cpu0 = 0.0;
  MonteCarloOptions mc;
  mc.samples = 100000;
  t0 = Clock::now();
  cpu0 = cpu_seconds();
  const MonteCarloContact m = monte_carlo_first_contact(J, mc);
  out["first_contact_mc_1e5_with_normals_seconds"] = seconds_since(t0);
  out["first_contact_mc_1e5_with_normals_cpu_seconds"] = cpu_seconds() - cpu0;

  // Normals: eq. 13 marginal over 3b, f_k = 0 conditioning vs unconditioned, against MC.
  ContactOptions o;
  o.points_per_shift = 1024;
  const ContactDistribution d = first_contact_distribution(J, o);
  DirectionBins bins;
  bins.dim = 2;
  bins.n_angle = 72;
  MonteCarloOptions mcn;
  mcn.samples = 1000000;
  mcn.seed = 99;
  const Eigen::VectorXd hn = histogram_directions(monte_carlo_first_contact(J, mcn).normals, bins);
  for (auto cond : {GradientConditioning::OnZeroValue, GradientConditioning::Unconditioned}) {
    t0 = Clock::now();
    const auto nd = marginal_normal_distribution(J, d.probability, bins, cond);
    const double sec = seconds_since(t0);
    const Divergence dv = compare_distributions(hn, nd.probability);
    out[cond == GradientConditioning::OnZeroValue ? "normal_conditioned_f0" : "normal_unconditioned"] = {
        {"ms", 1e3 * sec},
        {"tv_vs_mc_1e6", dv.total_variation},
        {"kl_mc_to_analytic", dv.kl_pq},
        {"paper_kl", dv.paper_kl}};
  }
  std::cout << out.dump(2) << std::endl;
  return 0;
}
