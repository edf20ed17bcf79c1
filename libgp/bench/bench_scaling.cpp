// Scaling of one training back end at one size (issue 3, item 6): fit time, predict
// times, peak memory, iterations and residual, and optionally the error against the
// dense back end on the same data. One (back end, n) per process, so the peak memory
// (VmHWM) belongs to that run alone; scripts/bench_scaling.sh sweeps n and fits the
// cost-growth exponents. Prints one JSON object.
//
//   bench_scaling BACKEND N [key=value ...]
//     queries=10000      predict_mean queries
//     variance_queries=0 predict-with-variance queries (0: queries / 10)
//     inducing=1000      sor / sod: m
//     selection=farthest sor / sod: random | farthest | greedy
//     preconditioner=pivchol rank=300 tol=1e-6 max_iter=1000   cg
//     neighbours=40      sparse: Wendland support for about this many neighbours per row
//     ordering=amd       sparse: amd | metis | auto
//     sweep=1 sweep_max_iter=1000   cg: also fit with none, jacobi and pivchol (that budget)
//     compare_dense=0    1: also fit dense on the same data (after the measurement) and
//                        report the largest mean and variance differences
//
// Data: bench::torus_shell (n/3 torus surface points and their +-eps offsets).
// SE kernel (sigma_f = 0.3, length 0.25, eps = 0.05) for dense, cg, sor, sod; the
// Wendland C2 kernel (eps = 0.3 support) for sparse, which needs compact support.
#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdlib>
#include <iostream>
#include <map>
#include <string>

#include "bench_common.h"
#include "gpis/error.h"
#include "gpis/gp/allocator.h"
#include "gpis/gp/gaussian_process.h"
#include "gpis/solvers/conjugate_gradient.h"
#include "gpis/solvers/solver.h"

using namespace gpis;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {

double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

std::unique_ptr<gp::Kernel> make_kernel(bool compact, double support) {
  auto k = gp::Kernel::Create(compact ? "wendland2" : "se", 3, false);
  VectorXd theta(2);
  theta << std::log(0.3), std::log(compact ? support : 0.25);
  k->set_log_params(theta);
  return k;
}

}  // namespace

int main(int argc, char** argv) try {
  gp::keep_freed_memory_for_reuse();  // what the gpis binary does
  if (argc < 3) {
    std::cerr << "usage: bench_scaling dense|cg|sor|sod|sparse N [key=value ...]\n";
    return 2;
  }
  const std::string backend = argv[1];
  const Index n = std::atol(argv[2]);
  std::map<std::string, std::string> kv{{"queries", "10000"},   {"inducing", "1000"}, {"selection", "farthest"},
                                        {"preconditioner", "pivchol"}, {"rank", "300"}, {"tol", "1e-6"},
                                        {"max_iter", "1000"},   {"neighbours", "40"}, {"compare_dense", "0"},
                                        {"ordering", "amd"}, {"sweep_max_iter", "1000"}, {"sweep", "1"},
                                        {"variance_queries", "0"}};
  for (int i = 3; i < argc; ++i) {
    const std::string a = argv[i];
    const auto eq = a.find('=');
    if (eq == std::string::npos || !kv.count(a.substr(0, eq))) {
      std::cerr << "bench_scaling: unknown argument '" << a << "'\n";
      return 2;
    }
    kv[a.substr(0, eq)] = a.substr(eq + 1);
  }
  const bool compact = backend == "sparse";
  const double support = bench::torus_support_for(n, std::stod(kv["neighbours"]));
  const gp::TrainingData d = bench::torus_shell(n, compact ? 0.3 * support : 0.05, 1);
  const Index queries = std::atol(kv["queries"].c_str());
  const MatrixXd Q = bench::near_data_queries(d, queries, 0.05, 2);
  const Index vq = std::atol(kv["variance_queries"].c_str());
  const MatrixXd Qv = Q.leftCols(std::min(queries, vq > 0 ? vq : std::max<Index>(1, queries / 10)));

  gp::GpOptions o;
  o.solver.type = backend;
  o.solver.inducing = std::stoi(kv["inducing"]);
  o.solver.selection = kv["selection"];
  o.solver.preconditioner = kv["preconditioner"];
  o.solver.preconditioner_rank = std::stoi(kv["rank"]);
  o.solver.tolerance = std::stod(kv["tol"]);
  o.solver.max_iterations = std::stoi(kv["max_iter"]);
  o.solver.ordering = kv["ordering"];

  nlohmann::json row;
  row["backend"] = backend;
  row["n"] = d.X.cols();
  row["kernel"] = compact ? "wendland2 sigma_f 0.3, support " + std::to_string(support) : "se sigma_f 0.3, length 0.25";
  gp::GaussianProcess model(make_kernel(compact, support), d, o);
  auto t0 = std::chrono::steady_clock::now();
  const solvers::Summary s = model.fit();  // compute() and the training solve (weights)
  row["fit_s"] = since(t0);
  row["status"] = solvers::to_string(s.termination);
  row["message"] = s.message;
  row["iterations"] = s.iterations;
  row["residual"] = s.residual;
  row["peak_memory_after_fit_gb"] = static_cast<double>(solvers::peak_memory_bytes()) / 1e9;

  t0 = std::chrono::steady_clock::now();
  const VectorXd mean = model.predict_mean(Q);
  row["predict_mean_queries"] = Q.cols();
  row["predict_mean_s"] = since(t0);
  t0 = std::chrono::steady_clock::now();
  const gp::Prediction p = model.predict(Qv, false);
  row["predict_variance_queries"] = Qv.cols();
  row["predict_variance_s"] = since(t0);
  row["peak_memory_gb"] = static_cast<double>(solvers::peak_memory_bytes()) / 1e9;
  if (!mean.allFinite() || !p.variance.allFinite()) row["status"] = "non-finite prediction";

  if (backend == "cg" && kv["sweep"] == "1") {  // iteration counts of the training solve per preconditioner
    nlohmann::json its;
    for (const char* pc : {"none", "jacobi", "pivchol"}) {
      gp::GpOptions oc = o;
      oc.solver.preconditioner = pc;
      oc.solver.max_iterations = std::stoi(kv["sweep_max_iter"]);
      gp::GaussianProcess other(make_kernel(false, support), d, oc);
      const auto t1 = std::chrono::steady_clock::now();
      const solvers::Summary sc = other.fit();
      its[pc] = {{"iterations", sc.iterations}, {"residual", sc.residual}, {"fit_s", since(t1)},
                 {"status", solvers::to_string(sc.termination)}};
    }
    row["preconditioners"] = its;
  }
  if (kv["compare_dense"] == "1") {
    gp::GpOptions od;
    od.solver.type = "dense";
    gp::GaussianProcess dense(make_kernel(compact, support), d, od);
    t0 = std::chrono::steady_clock::now();
    dense.fit();
    row["dense_fit_s"] = since(t0);
    const VectorXd dm = dense.predict_mean(Q);
    const gp::Prediction dp = dense.predict(Qv, false);
    row["max_abs_mean_error_vs_dense"] = (mean - dm).cwiseAbs().maxCoeff();
    row["max_abs_variance_error_vs_dense"] = (p.variance - dp.variance).cwiseAbs().maxCoeff();
    row["dense_mean_range"] = dm.cwiseAbs().maxCoeff();
    row["dense_variance_max"] = dp.variance.maxCoeff();
  }
  std::cout << row.dump() << std::endl;
  return 0;
} catch (const gpis::Error& e) {
  std::cout << nlohmann::json{{"backend", argc > 1 ? argv[1] : ""}, {"n", argc > 2 ? argv[2] : ""},
                              {"status", "error"}, {"message", e.what()}}
                   .dump()
            << std::endl;
  return 1;
}
