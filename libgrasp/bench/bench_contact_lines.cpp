// The contact estimators on realistic lines against a large Monte Carlo reference (issue 20,
// item 4). Lines, T = 100, on the Table I objects (table1_objects.h):
//  * Table I's two lines per object (horizontal from the left edge, vertical from the top,
//    through the centre);
//  * from a scan of horizontal and vertical lines offset from the centre, per object the line
//    whose factor has the largest rank (>= 40: lines through thin parts and along edges), the
//    one with rank in [40, 80] nearest 60, and the most uncertain near-tangent line (P(miss)
//    nearest 1/2).
// Each line's reference: monte_carlo_first_contact with N samples (default 10^7). Each
// estimator: the fastest of 3 calls, TV and plain KL(reference || estimate), the bins it
// reports as exactly 0 where the reference has mass, and the coverage of its standard errors
// (|p - p_ref| <= 3 se, and <= 3 sqrt(se^2 + q (1 - q) / N), q = max(p, p_ref), counting the
// reference's own noise). Prints JSON (per line, then the distribution over lines per estimator).
// With --normals (issue 20, item 3): the first-contact normal distribution on the same lines, as
// line_distributions computes it with its defaults (72 angle bins), against the histogram of the
// normals of the N-sample Monte Carlo reference, with the time of the contact
// pass for comparison.
// Usage: bench_contact_lines [--normals] [N=10000000] [max lines = all] [estimators as JSON, e.g.
// '[{"name": "c", "method": "conditional", "shifts": 16, "points_per_shift": 512,
// "tv_tolerance": 0, "factor_floor": 1e-10, "threads": 1, "control_variates": false}]'; default: the library default,
// line order 8 x 256 and conditional 8 x 4096]; GPIS_BENCH_REFERENCE_CACHE=dir keeps the
// references between runs.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "gpis/grasp/contact_distribution.h"
#include "gpis/grasp/divergence.h"
#include "gpis/grasp/first_contact_normals.h"
#include "gpis/grasp/line_distributions.h"
#include "gpis/grasp/monte_carlo.h"
#include "table1_objects.h"

using namespace gpis;
using Clock = std::chrono::steady_clock;
constexpr double kInf = std::numeric_limits<double>::infinity();

namespace {

struct BenchLine {
  std::string object, source, kind;
  Eigen::Vector2d start, direction;
  gp::JointPrediction joint;  // f only
  gp::JointPrediction joint_with_gradient;  // (f, grad f), with --normals only
  int rank = 0;
  double p_miss = 0.0;  // quick estimate (selection only)
};

struct Estimator {
  std::string name;
  grasp::ContactOptions options;
};

BenchLine make_line(const gp::GaussianProcess& g, const bench::Table1Object& c, const std::string& kind,
                    const Eigen::Vector2d& start, const Eigen::Vector2d& direction, Eigen::Index T, bool normals) {
  BenchLine l{c.name, c.source, kind, start, direction, {}, {}, 0, 0.0};
  const grasp::DiscretisedLine d = grasp::discretise_by_count(bench::table1_workspace(), {start, direction}, T);
  l.joint = g.predict_joint(d.points, false);
  if (normals) l.joint_with_gradient = g.predict_joint(d.points, true);
  l.rank = grasp::factor_joint(l.joint).rank;
  grasp::ContactOptions quick;
  quick.method = grasp::ContactMethod::Conditional;
  quick.points_per_shift = 128;
  l.p_miss = grasp::first_contact_distribution(l.joint, quick).p_miss;
  return l;
}

// The line's Monte Carlo reference (T + 1 bins, the last P(miss)), seed 2026, on every core
// (the result does not depend on the thread count). With GPIS_BENCH_REFERENCE_CACHE set to
// a folder, kept there between runs.
// With normals: the histogram of the reference's normals on `bins` (conditioned on contact) instead.
Eigen::VectorXd reference(const BenchLine& l, Eigen::Index N, const grasp::DirectionBins* normal_bins = nullptr) {
  std::string file;
  // Normals: the bins, then the number of contacts they count.
  const Eigen::Index size = normal_bins ? normal_bins->size() + 1 : l.joint.T + 1;
  if (const char* dir = std::getenv("GPIS_BENCH_REFERENCE_CACHE")) {
    char key[256];
    std::snprintf(key, sizeof key, "/%s_%s_%.3f_%.3f_%.3f_%.3f_%ld%s.txt", l.object.c_str(), l.source.c_str(), l.start(0),
                  l.start(1), l.direction(0), l.direction(1), static_cast<long>(N), normal_bins ? "_normals" : "");
    file = std::string(dir) + key;
    std::ifstream in(file);
    std::vector<double> v;
    double x;
    while (in >> x) v.push_back(x);
    if (static_cast<Eigen::Index>(v.size()) == size) return Eigen::Map<Eigen::VectorXd>(v.data(), size);
  }
  grasp::MonteCarloOptions mo;
  mo.samples = N;
  mo.seed = 2026;
  mo.normals = normal_bins != nullptr;
  mo.threads = 0;
  const grasp::MonteCarloContact ref = grasp::monte_carlo_first_contact(normal_bins ? l.joint_with_gradient : l.joint, mo);
  const Eigen::VectorXd p =
      normal_bins ? grasp::with_miss_bin(grasp::histogram_directions(ref.normals, *normal_bins),
                                         static_cast<double>(ref.normals.cols() - ref.zero_gradients))
                  : grasp::with_miss_bin(ref.contact_fraction, ref.p_miss);
  if (!file.empty()) {
    std::ofstream out(file);
    out.precision(17);
    for (Eigen::Index k = 0; k < p.size(); ++k) out << p(k) << "\n";
  }
  return p;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n == 0 ? 0.0 : (n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]));
}

// --normals: normal passes against the reference's normals; the first is line_distributions'
// default, further ones from JSON ([{"name", "points_per_shift", "shifts", "tv_tolerance",
// "max_points_per_shift", "threads", "integration": "arcs" | "gradient noise"}]).
struct NormalEstimator {
  std::string name;
  grasp::ContactOptions options;
  grasp::NormalIntegration integration = grasp::NormalIntegration::Automatic;
};

int bench_normals(const std::vector<BenchLine>& lines, Eigen::Index N, const char* estimators_json) {
  const grasp::LineDistributionOptions defaults;
  grasp::DirectionBins bins;
  bins.n_angle = defaults.angle_bins;
  std::vector<NormalEstimator> estimators{{"default (line_distributions)", grasp::normal_pass_options(defaults)}};
  if (estimators_json)
    for (const auto& e : nlohmann::json::parse(estimators_json)) {
      NormalEstimator n{e.value("name", e.dump()), grasp::normal_pass_options(defaults)};
      n.options.points_per_shift = e.value("points_per_shift", n.options.points_per_shift);
      n.options.shifts = e.value("shifts", n.options.shifts);
      n.options.threads = e.value("threads", n.options.threads);
      n.options.tv_tolerance = e.value("tv_tolerance", n.options.tv_tolerance);
      n.options.max_points_per_shift = e.value("max_points_per_shift", n.options.max_points_per_shift);
      const std::string how = e.value("integration", "automatic");
      n.integration = how == "arcs"             ? grasp::NormalIntegration::Arcs
                      : how == "gradient noise" ? grasp::NormalIntegration::GradientNoise
                                                : grasp::NormalIntegration::Automatic;
      estimators.push_back(n);
    }
  const std::size_t ne = estimators.size();
  nlohmann::json per_line = nlohmann::json::array();
  std::vector<std::vector<double>> ms(ne), ratio(ne), tv(ne);
  std::vector<double> contact_ms;
  std::vector<int> tv_ok(ne, 0);
  std::vector<long> covered(ne, 0), bin_count(ne, 0);
  double reference_seconds = 0.0;
  for (const auto& l : lines) {
    auto t0 = Clock::now();
    const Eigen::VectorXd ref = reference(l, N, &bins);
    const double ref_sec = std::chrono::duration<double>(Clock::now() - t0).count();
    reference_seconds += ref_sec;
    const Eigen::VectorXd p_ref = ref.head(bins.size());
    const double contacts = ref(bins.size());
    double reference_noise = 0.0;
    for (Eigen::Index k = 0; k < p_ref.size(); ++k)
      reference_noise += 0.5 * std::sqrt(2.0 * p_ref(k) * (1.0 - p_ref(k)) / (M_PI * contacts));
    double contact_sec = 1e300;
    for (int rep = 0; rep < 3; ++rep) {
      t0 = Clock::now();
      const grasp::ContactDistribution c = grasp::first_contact_distribution(l.joint, defaults.contact);
      contact_sec = std::min(contact_sec, std::chrono::duration<double>(Clock::now() - t0).count());
    }
    contact_ms.push_back(1e3 * contact_sec);
    nlohmann::json row = {{"object", l.object}, {"source", l.source}, {"kind", l.kind},
                          {"start", {l.start(0), l.start(1)}}, {"direction", {l.direction(0), l.direction(1)}},
                          {"factor_rank", l.rank}, {"reference_contacts", contacts}, {"reference_seconds", ref_sec},
                          {"reference_expected_tv_noise", reference_noise}, {"contact_ms", 1e3 * contact_sec}};
    nlohmann::json est = nlohmann::json::array();
    for (std::size_t e = 0; e < ne; ++e) {
      grasp::FirstContactNormals r;
      double sec = 1e300;
      for (int rep = 0; rep < 3; ++rep) {
        t0 = Clock::now();
        r = grasp::conditional_first_contact_normals(l.joint_with_gradient, bins, estimators[e].options,
                                                     estimators[e].integration);
        sec = std::min(sec, std::chrono::duration<double>(Clock::now() - t0).count());
      }
      const Eigen::VectorXd& p = r.normals.probability;
      const Eigen::VectorXd& se = r.normal_std_error;
      double expected_tv = 0.0;
      int cov = 0;
      for (Eigen::Index k = 0; k < p.size(); ++k) {
        const double q = std::max(p(k), p_ref(k)), ref_se = std::sqrt(q * (1.0 - q) / contacts);
        expected_tv += 0.5 * std::sqrt(2.0 / M_PI) * std::hypot(se(k), ref_se);
        cov += std::abs(p(k) - p_ref(k)) <= 3.0 * std::hypot(se(k), ref_se);
      }
      const double t = grasp::total_variation(p, p_ref);
      ms[e].push_back(1e3 * sec);
      ratio[e].push_back(sec / contact_sec);
      tv[e].push_back(t);
      tv_ok[e] += t <= 5e-3;
      covered[e] += cov;
      bin_count[e] += p.size();
      est.push_back({{"estimator", estimators[e].name}, {"ms", 1e3 * sec}, {"tv", t},
                     {"joint_factor_rank", r.contact.factor_rank},
                     {"estimated_tv", r.estimated_tv}, {"tolerance_met", r.tolerance_met},
                     {"filled_bins", r.filled_bins}, {"filled_mass", r.filled_mass},
                     {"kl_reference_to_estimate", std::isfinite(grasp::kl_divergence(p_ref, p))
                                                      ? nlohmann::json(grasp::kl_divergence(p_ref, p))
                                                      : nlohmann::json("inf")},
                     {"expected_tv_with_reference_noise", expected_tv},
                     {"bins_within_3_se_with_reference_noise", cov}, {"points_per_shift", r.contact.points_per_shift},
                     {"shifts", r.contact.shifts}});
    }
    row["estimators"] = est;
    per_line.push_back(row);
    std::cerr << l.object << " (" << l.source << ") " << l.kind << ": reference " << ref_sec << " s (noise "
              << reference_noise << "), contact " << 1e3 * contact_sec << " ms";
    for (const auto& x : est) std::cerr << "; " << x["estimator"].get<std::string>() << " TV " << x["tv"] << " in " << x["ms"] << " ms";
    std::cerr << "\n";
  }
  nlohmann::json summary = nlohmann::json::array();
  for (std::size_t e = 0; e < ne; ++e)
    summary.push_back({{"estimator", estimators[e].name},
                       {"lines", lines.size()},
                       {"median_ms", median(ms[e])},
                       {"max_ms", *std::max_element(ms[e].begin(), ms[e].end())},
                       {"median_contact_ms", median(contact_ms)},
                       {"median_normals_to_contact_time", median(ratio[e])},
                       {"max_normals_to_contact_time", *std::max_element(ratio[e].begin(), ratio[e].end())},
                       {"median_tv", median(tv[e])},
                       {"max_tv", *std::max_element(tv[e].begin(), tv[e].end())},
                       {"lines_with_tv_at_most_5e-3", tv_ok[e]},
                       {"fraction_of_bins_within_3_se_with_reference_noise", double(covered[e]) / double(bin_count[e])}});
  const nlohmann::json out = {{"T", lines.empty() ? 0 : lines.front().joint.T}, {"angle_bins", bins.n_angle},
                              {"reference_samples", N}, {"reference_seconds_total", reference_seconds},
                              {"summary", summary}, {"lines", per_line}};
  std::cout << out.dump(2) << std::endl;
  return 0;
}

}  // namespace

int run(int argc_in, char** argv_in) {
  std::vector<char*> args;
  bool normals = false;
  for (int i = 0; i < argc_in; ++i) {
    if (std::string(argv_in[i]) == "--normals") normals = true;
    else args.push_back(argv_in[i]);
  }
  const int argc = static_cast<int>(args.size());
  char** argv = args.data();
  const Eigen::Index N = argc > 1 ? std::atol(argv[1]) : 10000000;
  const std::size_t max_lines = argc > 2 ? static_cast<std::size_t>(std::atol(argv[2])) : 1000;
  const Eigen::Index T = 100;
  std::vector<BenchLine> lines;
  for (const auto& c : bench::table1_objects()) {
    const gp::GaussianProcess g = bench::table1_fit(c.data);
    lines.push_back(make_line(g, c, "table1 horizontal", {1.0, c.centre(1)}, {1.0, 0.0}, T, normals));
    lines.push_back(make_line(g, c, "table1 vertical", {c.centre(0), 25.0}, {0.0, -1.0}, T, normals));
    std::vector<BenchLine> scan;
    for (double d = -9.0; d <= 9.0; d += 1.0) {
      const double y = c.centre(1) + d, x = c.centre(0) + d;
      if (d != 0.0 && y > 1.0 && y < 25.0) scan.push_back(make_line(g, c, "offset horizontal", {1.0, y}, {1.0, 0.0}, T, normals));
      if (d != 0.0 && x > 1.0 && x < 25.0) scan.push_back(make_line(g, c, "offset vertical", {x, 25.0}, {0.0, -1.0}, T, normals));
      // Diagonals through (centre + d (1, -1) / 2), from the workspace's edge: longer lines, higher rank.
      const Eigen::Vector2d through = c.centre + 0.5 * d * Eigen::Vector2d(1.0, -1.0);
      const double back = std::min(through(0) - 1.0, through(1) - 1.0);
      if (back > 0.5) scan.push_back(make_line(g, c, "diagonal", through - back * Eigen::Vector2d(1.0, 1.0), {1.0, 1.0}, T, normals));
    }
    std::vector<std::size_t> picked;
    auto best = [&](auto score) {  // the scan line with the largest score > -inf, not yet picked
      std::size_t arg = scan.size();
      double top = -kInf;
      for (std::size_t i = 0; i < scan.size(); ++i)
        if (std::find(picked.begin(), picked.end(), i) == picked.end() && score(scan[i]) > top) {
          top = score(scan[i]);
          arg = i;
        }
      if (arg < scan.size()) {
        picked.push_back(arg);
        lines.push_back(scan[arg]);
      }
      return arg;
    };
    if (best([](const BenchLine& l) { return l.rank >= 40 && l.p_miss < 0.98 ? double(l.rank) : -kInf; }) < scan.size())
      lines.back().kind += " (largest rank)";
    if (best([](const BenchLine& l) { return l.rank >= 40 && l.rank <= 80 && l.p_miss < 0.98 ? -std::abs(l.rank - 60.0) : -kInf; }) <
        scan.size())
      lines.back().kind += " (rank near 60)";
    if (best([](const BenchLine& l) { return l.p_miss > 0.02 && l.p_miss < 0.98 ? -std::abs(l.p_miss - 0.5) : -kInf; }) <
        scan.size())
      lines.back().kind += " (near tangent)";
  }
  if (lines.size() > max_lines) lines.resize(max_lines);
  if (normals) return bench_normals(lines, N, argc > 3 ? argv[3] : nullptr);

  std::vector<Estimator> estimators;
  estimators.push_back({"default (ContactOptions{})", {}});
  if (argc > 3) {  // estimators given as JSON: [{"name", "method", "shifts", "points_per_shift", ...}]
    for (const auto& e : nlohmann::json::parse(argv[3])) {
      grasp::ContactOptions o;
      o.method = e.value("method", "conditional") == "line" ? grasp::ContactMethod::LineOrder
                                                             : grasp::ContactMethod::Conditional;
      o.shifts = e.value("shifts", o.shifts);
      o.points_per_shift = e.value("points_per_shift", o.points_per_shift);
      o.max_points_per_shift = e.value("max_points_per_shift", o.max_points_per_shift);
      o.tv_tolerance = e.value("tv_tolerance", o.tv_tolerance);
      o.abs_tolerance = e.value("abs_tolerance", o.abs_tolerance);
      o.factor_floor = e.value("factor_floor", o.factor_floor);
      o.threads = e.value("threads", o.threads);
      o.control_variates = e.value("control_variates", o.control_variates);
      estimators.push_back({e.value("name", e.dump()), o});
    }
  } else {
    grasp::ContactOptions o;
    o.method = grasp::ContactMethod::LineOrder;
    o.shifts = 8;
    o.points_per_shift = 256;
    o.abs_tolerance = 0.0;
    o.tv_tolerance = 0.0;
    estimators.push_back({"line order, 8 x 256", o});
    o.method = grasp::ContactMethod::Conditional;
    o.points_per_shift = 4096;
    estimators.push_back({"conditional, 8 x 4096", o});
  }

  nlohmann::json per_line = nlohmann::json::array();
  std::vector<std::vector<double>> ms(estimators.size()), tv(estimators.size());
  std::vector<int> kl_finite(estimators.size(), 0), tv_ok(estimators.size(), 0);
  std::vector<long> covered(estimators.size(), 0), covered_with_ref(estimators.size(), 0), bins(estimators.size(), 0);
  double reference_seconds = 0.0;
  for (const auto& l : lines) {
    auto t0 = Clock::now();
    const Eigen::VectorXd p_ref = reference(l, N);
    const double ref_sec = std::chrono::duration<double>(Clock::now() - t0).count();
    reference_seconds += ref_sec;
    double reference_noise = 0.0;  // E TV(reference, exact) = 0.5 sum_k sqrt(2 p (1 - p) / (pi N))
    for (Eigen::Index k = 0; k < p_ref.size(); ++k)
      reference_noise += 0.5 * std::sqrt(2.0 * p_ref(k) * (1.0 - p_ref(k)) / (M_PI * static_cast<double>(N)));
    nlohmann::json row = {{"object", l.object}, {"source", l.source}, {"kind", l.kind},
                          {"reference_expected_tv_noise", reference_noise},
                          {"start", {l.start(0), l.start(1)}}, {"direction", {l.direction(0), l.direction(1)}},
                          {"factor_rank", l.rank}, {"reference_p_miss", p_ref(T)},
                          {"reference_seconds", ref_sec}};
    nlohmann::json est = nlohmann::json::array();
    for (std::size_t e = 0; e < estimators.size(); ++e) {
      grasp::ContactDistribution d;
      double sec = 1e300;
      for (int r = 0; r < 3; ++r) {
        t0 = Clock::now();
        d = grasp::first_contact_distribution(l.joint, estimators[e].options);
        sec = std::min(sec, std::chrono::duration<double>(Clock::now() - t0).count());
      }
      const Eigen::VectorXd p = grasp::with_miss_bin(d.probability, d.p_miss);
      Eigen::VectorXd se(p.size());
      se << d.std_error, d.p_miss_std_error;
      int false_zeros = 0, cov = 0, cov_ref = 0;
      // The reference's own standard error sqrt(p (1 - p) / N), at p = max(p_ref, p_estimate): a bin
      // the reference never sampled (p_ref = 0) is still uncertain up to ~3 / N. hypot: far-tail
      // standard errors (1e-178) would underflow when squared.
      auto reference_se = [&](Eigen::Index k) {
        const double q = std::max(p_ref(k), p(k));
        return std::sqrt(q * (1.0 - q) / static_cast<double>(N));
      };
      for (Eigen::Index k = 0; k < p.size(); ++k) {
        if (p(k) == 0.0 && p_ref(k) > 0.0) ++false_zeros;
        const double err = std::abs(p(k) - p_ref(k));
        cov += err <= 3.0 * se(k);
        cov_ref += err <= 3.0 * std::hypot(se(k), reference_se(k));
      }
      const double t = grasp::total_variation(p, p_ref), kl = grasp::kl_divergence(p_ref, p);
      // E TV(estimate, reference) if both errors are normal, independent and unbiased.
      double expected_tv = 0.0;
      for (Eigen::Index k = 0; k < p.size(); ++k)
        expected_tv += std::hypot(se(k), reference_se(k));
      expected_tv *= 0.5 * std::sqrt(2.0 / M_PI);
      ms[e].push_back(1e3 * sec);
      tv[e].push_back(t);
      kl_finite[e] += std::isfinite(kl);
      tv_ok[e] += t <= 2e-3;
      covered[e] += cov;
      covered_with_ref[e] += cov_ref;
      bins[e] += p.size();
      est.push_back({{"estimator", estimators[e].name},
                     {"ms", 1e3 * sec},
                     {"tv", t},
                     {"kl_reference_to_estimate", std::isfinite(kl) ? nlohmann::json(kl) : nlohmann::json("inf")},
                     {"false_zero_bins", false_zeros},
                     {"points_per_shift", d.points_per_shift},
                     {"shifts", d.shifts},
                     {"estimated_tv_from_std_error", 0.5 * std::sqrt(2.0 / M_PI) * se.sum()},
                     {"expected_tv_with_reference_noise", expected_tv},
                     {"tolerance_met", d.tolerance_met},
                     {"unreached_bins", d.unreached_bins},
                     {"bins_within_3_se", cov},
                     {"bins_within_3_se_with_reference_noise", cov_ref},
                     {"bins", p.size()}});
    }
    row["estimators"] = est;
    per_line.push_back(row);
    std::cerr << l.object << " (" << l.source << ") " << l.kind << ": rank " << l.rank << ", reference "
              << ref_sec << " s, default TV " << est[0]["tv"] << " in " << est[0]["ms"] << " ms\n";
  }
  nlohmann::json summary = nlohmann::json::array();
  for (std::size_t e = 0; e < estimators.size(); ++e)
    summary.push_back({{"estimator", estimators[e].name},
                       {"lines", lines.size()},
                       {"median_ms", median(ms[e])},
                       {"max_ms", *std::max_element(ms[e].begin(), ms[e].end())},
                       {"median_tv", median(tv[e])},
                       {"max_tv", *std::max_element(tv[e].begin(), tv[e].end())},
                       {"lines_with_tv_at_most_2e-3", tv_ok[e]},
                       {"lines_with_finite_kl", kl_finite[e]},
                       {"fraction_of_bins_within_3_se", double(covered[e]) / double(bins[e])},
                       {"fraction_of_bins_within_3_se_with_reference_noise", double(covered_with_ref[e]) / double(bins[e])}});
  nlohmann::json out = {{"T", T}, {"reference_samples", N}, {"reference_seconds_total", reference_seconds},
                        {"summary", summary}, {"lines", per_line}};
  std::cout << out.dump(2) << std::endl;
  return 0;
}

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {  // e.g. malformed estimators JSON
    std::cerr << "bench_contact_lines: " << e.what() << "\n";
    return 2;
  }
}
