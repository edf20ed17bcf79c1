// Table II of the paper over training CSVs (the seed objects' *_observed.csv, and bundled
// analogues rendered with `gpis render --source tsdf`): per object E[Q], var Q, Q(ḡ), b
// (derived and eq. 22), b_loc, Q_l, P(force closure), P(miss), and the measured fraction of
// Monte Carlo shapes beyond b and b_loc. Prints JSON.
//   bench_table2 [--samples N] [--seed S] FILE.csv...
// Setup (as `gpis grasp --data FILE`): SE kernel, length scales started at 2 cells, LML with
// one random restart; the default grasp: two antipodal lines along x through the centre of the
// bounding box of the observations with f < 0, tau = 0.5, workspace = the data's bounding box.
#include <chrono>
#include <cmath>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>

#include "gpis/gp/csv_reader.h"
#include "gpis/gp/hyperparameter_optimizer.h"
#include "gpis/grasp/grasp_evaluation.h"
#include "gpis/grasp/quality_monte_carlo.h"

using namespace gpis;

int main(int argc, char** argv) {
  long samples = 1000;
  std::uint64_t seed = 1;
  std::vector<std::string> files;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--samples" && i + 1 < argc) samples = std::stol(argv[++i]);
    else if (a == "--seed" && i + 1 < argc) seed = std::stoull(argv[++i]);
    else files.push_back(a);
  }
  nlohmann::json out = nlohmann::json::array();
  for (const auto& f : files) {
    nlohmann::json row;
    row["file"] = f;
    try {
      const auto data = gp::read_training_csv(f);
      grasp::Workspace ws;
      ws.lower = data.X.rowwise().minCoeff();
      ws.upper = data.X.rowwise().maxCoeff();
      Eigen::VectorXd lo = ws.upper, hi = ws.lower;
      for (Eigen::Index k = 0; k < data.X.cols(); ++k)
        if (data.y[k] < 0) {
          lo = lo.cwiseMin(data.X.col(k));
          hi = hi.cwiseMax(data.X.col(k));
        }
      const Eigen::VectorXd centre = 0.5 * (lo + hi);
      const double spacing = (ws.upper - ws.lower).maxCoeff() / 24.0;
      const auto t0 = std::chrono::steady_clock::now();
      gp::GaussianProcess g(gp::Kernel::Create("se", data.dim), data);
      Eigen::VectorXd theta = g.log_params();
      for (int p = 1; p < theta.size(); ++p) theta[p] = std::log(2.0 * spacing);
      g.set_log_params(theta);
      gp::OptimizerOptions opt;
      opt.restarts = 1;
      opt.seed = seed;
      (void)gp::optimize_hyperparameters(g, opt);
      if (!g.fitted()) g.fit();
      const auto t1 = std::chrono::steady_clock::now();
      grasp::GraspSpec spec;
      spec.friction = 0.5;
      spec.workspace = ws;
      Eigen::VectorXd a = centre, b = centre, dir = Eigen::VectorXd::Zero(data.dim);
      a[0] = ws.lower[0];
      b[0] = ws.upper[0];
      dir[0] = 1;
      spec.lines = {{a, dir}, {b, -dir}};
      grasp::EvaluationOptions eo;
      eo.seed = seed;
      const auto ev = grasp::evaluate_grasp(g, spec, eo);
      const auto t2 = std::chrono::steady_clock::now();
      grasp::QualityMonteCarloOptions mo;
      mo.samples = samples;
      mo.seed = seed;
      const auto mc = grasp::monte_carlo_quality(g, ev, spec.friction, mo);
      const auto t3 = std::chrono::steady_clock::now();
      row["status"] = ev.status;
      row["E_Q"] = mc.mean;
      row["var_Q"] = mc.variance;
      row["E_Q_contact"] = mc.contact_mean;
      row["p_force_closure"] = mc.p_force_closure;
      row["p_miss"] = mc.p_miss;
      row["Q_expected"] = ev.expected_quality;
      row["com"] = std::vector<double>(ev.com.mean.data(), ev.com.mean.data() + ev.com.mean.size());
      if (ev.expected_valid) {
        row["b"] = ev.lipschitz.bound;
        row["b_paper_eq22"] = ev.lipschitz_paper.bound;
        row["Q_l"] = ev.lower_quality;
        row["Q_l_normalised"] = ev.lipschitz.normalised_lower_quality;
        row["fraction_exceeding_b"] = grasp::bound_violation_fraction(mc, ev.expected_quality, ev.lipschitz.bound);
      }
      if (ev.local.available) {
        row["b_loc"] = ev.local.bound;
        row["b_loc_one_sided"] = ev.local.lower_bound;
        row["Q_minus_b_loc"] = ev.local_lower_quality;
        row["b_over_b_loc"] = ev.local.bound > 0 ? ev.lipschitz.bound / ev.local.bound : 0.0;
        row["fraction_exceeding_b_loc"] = grasp::bound_violation_fraction(mc, ev.expected_quality, ev.local.bound);
      }
      row["samples"] = samples;
      row["fit_seconds"] = std::chrono::duration<double>(t1 - t0).count();
      row["analytic_seconds"] = std::chrono::duration<double>(t2 - t1).count();
      row["monte_carlo_seconds"] = std::chrono::duration<double>(t3 - t2).count();
    } catch (const std::exception& e) {
      row["error"] = e.what();
    }
    out.push_back(row);
  }
  std::cout << out.dump(2) << "\n";
  return 0;
}
