// The sparse back end's two forward solves for a compact kernel's cross covariance (the whitened
// columns of a grasp line's joint): on the columns' reach, or CHOLMOD's dense supernodal solve, and
// the default rule between them (SolverOptions::reach_share_max). Each fit is the same GP with the
// share forced to 0 (dense), to 1 (reach) and left at its default; the query is what a parallel
// jaw's two lines ask for: `points` points along the data's longest axis through their centre, and
// the gradients at the middle third (eq. 13's normals), through a fresh gp::ColumnMemo each time.
// Prints JSON: the best of `reps` times per path, and the largest difference from the dense path.
//   bench_reach_path [--data CSV --support R] [--n N --neighbours K] [--points T] [--reps R]
// Default: a torus shell (bench_common.h) of n = 16000 with 600 observations per support.
#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <iostream>
#include <string>

#include "bench_common.h"
#include "gpis/gp/csv_reader.h"
#include "gpis/gp/gaussian_process.h"

using namespace gpis;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

int main(int argc, char** argv) {
  std::string csv;
  double support = 0.0, neighbours = 600.0;
  Index n = 16000, points = 300;
  int reps = 3;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i], v = argv[i + 1];
    if (a == "--data") csv = v;
    else if (a == "--support") support = std::stod(v);
    else if (a == "--n") n = std::stol(v);
    else if (a == "--neighbours") neighbours = std::stod(v);
    else if (a == "--points") points = std::stol(v);
    else if (a == "--reps") reps = std::stoi(v);
    else {
      std::cerr << "bench_reach_path: unknown option " << a << "\n";
      return 2;
    }
  }
  gp::TrainingData data = csv.empty() ? bench::torus_shell(n, 0.02, 7) : gp::read_training_csv(csv);
  if (csv.empty()) support = bench::torus_support_for(data.num_observations(), neighbours);
  if (!(support > 0.0)) {
    std::cerr << "bench_reach_path: --data needs --support R > 0\n";
    return 2;
  }
  const VectorXd lo = data.X.rowwise().minCoeff(), hi = data.X.rowwise().maxCoeff();
  Index axis = 0;
  (hi - lo).maxCoeff(&axis);
  MatrixXd Q(3, points);
  for (Index t = 0; t < points; ++t) {
    Q.col(t) = 0.5 * (lo + hi);
    Q(axis, t) = lo[axis] + (hi[axis] - lo[axis]) * static_cast<double>(t) / static_cast<double>(points - 1);
  }
  const Index gradients_from = points / 3;
  const MatrixXd Qj = Q.leftCols(2 * points / 3);  // f at the first two thirds, grad f from a third on

  nlohmann::json out;
  out["observations"] = data.num_observations();
  out["support"] = support;
  out["source"] = csv.empty() ? "torus shell" : csv;
  out["columns"] = Qj.cols() + (Qj.cols() - gradients_from) * 3;
  MatrixXd dense_cov;
  for (const double share : {0.0, 1.0, gpis::solvers::SolverOptions{}.reach_share_max}) {
    auto kernel = gp::Kernel::Create("wendland4", 3);
    VectorXd theta(2);
    theta << std::log(0.3), std::log(support);
    kernel->set_log_params(theta);
    gp::GpOptions o;
    o.solver.type = "sparse";
    o.solver.reach_share_max = share;
    gp::GaussianProcess gp(std::move(kernel), data, o);
    const auto s = gp.fit();
    if (!s.ok()) {
      std::cerr << "bench_reach_path: fit failed: " << s.message << "\n";
      return 1;
    }
    gp::JointPrediction j;
    const double seconds = bench::best_seconds(reps, [&] {
      gp::ColumnMemo memo;
      j = gp.predict_joint(Qj, gradients_from, memo);
    });
    nlohmann::json row;
    row["reach_share_max"] = share;
    row["seconds"] = seconds;
    if (share == 0.0) {
      dense_cov = j.cov;
      out["factor"] = s.message;
    } else {
      row["max_abs_difference_from_dense"] = (j.cov - dense_cov).cwiseAbs().maxCoeff();
    }
    out["paths"].push_back(row);
  }
  std::cout << out.dump(2) << "\n";
  return 0;
}
