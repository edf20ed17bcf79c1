// One LML + gradient evaluation (fit at theta, LML, analytic gradient), and the
// 8-start optimisation at n = 1000, 2-D, SE-ARD. Prints JSON.
// Usage: bench_lml [csv_out]   (writes the n = 1000 data set for the scikit-learn reference)
#include <nlohmann/json.hpp>
#include <iostream>

#include "bench_common.h"
#include "gpis/gp/hyperparameter_optimizer.h"

using namespace gpis;

int main(int argc, char** argv) {
  nlohmann::json out;
  out["benchmark"] = "lml_and_multistart";
  const auto data = bench::sphere_sdf(1000, 2, 11);
  if (argc > 1) bench::write_csv(data, argv[1]);
  gp::GpOptions options;
  options.mean = gp::PriorMean::Parse("zero");  // as scikit-learn's default (normalize_y=False)
  for (int n : {500, 1000, 2000}) {
    const auto d = bench::sphere_sdf(n, 2, 11);
    gp::GaussianProcess gp(gp::Kernel::Create("se", 2), d, options);
    double lml = 0;
    const double s = bench::best_seconds(3, [&] {
      gp.fit();
      lml = gp.log_marginal_likelihood();
      volatile double g = gp.lml_gradient()[0];
      (void)g;
    });
    out["lml_plus_gradient"].push_back({{"n", n}, {"seconds", s}, {"lml", lml}});
  }
  gp::GaussianProcess gp(gp::Kernel::Create("se", 2), data, options);
  gp::OptimizerOptions opt;
  opt.restarts = 7;
  opt.seed = 1;
  gp::OptimizationReport report;
  const double s = bench::best_seconds(1, [&] { report = gp::optimize_hyperparameters(gp, opt); });
  nlohmann::json starts;
  int evaluations = 0;
  for (const auto& st : report.starts) {
    starts.push_back({{"lml", st.lml}, {"evaluations", st.evaluations}, {"status", st.status}});
    evaluations += st.evaluations;
  }
  const Eigen::VectorXd theta = gp.log_params();
  out["multistart"] = {{"n", 1000}, {"starts", 8}, {"seconds", s}, {"best_lml", report.best_lml()},
                       {"evaluations", evaluations}, {"per_start", starts},
                       {"theta", std::vector<double>(theta.data(), theta.data() + theta.size())}};
  std::cout << out.dump(2) << "\n";
}
