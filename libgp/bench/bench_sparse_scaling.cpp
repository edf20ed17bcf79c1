// Scaling of the sparse (CHOLMOD) back end on 3-D surface data (issue 3, item 4):
// points on a torus surface (f = 0) and at +-eps along the normal (f = +-eps), the
// Wendland kernel's support set for ~40 neighbours per point. For n = 1e3 .. max_n:
// fit time (assembly + analyse + factorise + weights), factor statistics, peak
// memory, predict time; at n = 1e5 an update with 100 new points against a refit,
// and AMD against METIS. Prints JSON.
//   bench_sparse_scaling [max_n=1000000] [neighbours=40] [all|update]
// Peak memory is the process high-water mark (VmHWM) after each size; sizes run in
// increasing order, so each entry is the peak up to and including that size.
#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <random>

#include "bench_common.h"
#include "gpis/gp/compact_gram.h"
#include "gpis/gp/gaussian_process.h"
#include "gpis/solvers/sparse_cholmod.h"

using namespace gpis;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {

gp::TrainingData torus_shell(Index n, double eps, std::uint64_t seed) { return bench::torus_shell(n, eps, seed); }
double support_for(Index n, double neighbours) { return bench::torus_support_for(n, neighbours); }

std::unique_ptr<gp::Kernel> wendland(double support) {
  auto k = gp::Kernel::Create("wendland2", 3);
  VectorXd theta(2);
  theta << std::log(0.3), std::log(support);
  k->set_log_params(theta);
  return k;
}

// The first `count` points of X as a covariance source (what the GP's source does,
// without the GP), so the update can be measured at the solver level.
class PointsSource final : public solvers::CovarianceSource {
 public:
  PointsSource(const gp::Kernel& k, const MatrixXd& X, Index count, double noise)
      : k_(k), X_(X.leftCols(count)), noise_(VectorXd::Constant(count, noise)) {}
  Index size() const override { return X_.cols(); }
  int num_params() const override { return k_.num_params(); }
  void assemble_lower(MatrixXd& A) const override {
    k_.gram_symmetric(X_, A, false);
    A.diagonal() += noise_;
  }
  void multiply(const MatrixXd& B, MatrixXd& Y) const override {
    MatrixXd A;
    assemble_lower(A);
    Y = A.selfadjointView<Eigen::Lower>() * B;
  }
  MatrixXd block(const std::vector<Index>&, const std::vector<Index>&) const override { return {}; }
  VectorXd noise_diagonal() const override { return noise_; }
  VectorXd contract_param_gradient(const MatrixXd& W) const override { return k_.contract_param_gradient(X_, W); }
  bool has_compact_support() const override { return true; }
  void assemble_sparse_lower(Eigen::SparseMatrix<double>& A) const override { A = gp::compact_gram_lower(k_, X_, noise_); }
  void assemble_sparse_columns(Index first, Eigen::SparseMatrix<double>& C) const override {
    C = gp::compact_gram_columns(k_, X_, noise_, first);
  }
  VectorXd contract_param_gradient_sparse(const Eigen::SparseMatrix<double>& W) const override {
    return gp::compact_contract_param_gradient(k_, X_, W);
  }

 private:
  const gp::Kernel& k_;
  MatrixXd X_;
  VectorXd noise_;
};

double since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

MatrixXd near_surface_queries(const gp::TrainingData& d, Index q, double jitter, std::uint64_t seed) {
  return bench::near_data_queries(d, q, jitter, seed);
}

}  // namespace

int main(int argc, char** argv) {
  const Index max_n = argc > 1 ? std::atol(argv[1]) : 1000000;
  const double neighbours = argc > 2 ? std::atof(argv[2]) : 40.0;
  const bool sizes = argc <= 3 || std::string(argv[3]) != "update";
  const std::string ordering = argc > 4 ? argv[4] : "amd";  // amd | metis | auto
  nlohmann::json out;
  out["benchmark"] = "sparse_scaling";
  out["object"] = "torus R=1 r=0.35, n/3 surface points + two layers at +-eps along the normal, eps = 0.3 support";
  out["kernel"] = "wendland2, sigma_f = 0.3, noise sigma = 0.01";
  out["target_neighbours"] = neighbours;
  out["caveat"] = "shared, loaded 2-core machine: times are single runs and indicative only";
  out["sizes"] = nlohmann::json::array();
  for (Index n : {Index(1000), Index(10000), Index(100000), Index(1000000)}) {
    if (n > max_n || !sizes) break;
    const double support = support_for(n, neighbours);
    const gp::TrainingData d = torus_shell(n, 0.3 * support, 1);
    gp::GpOptions o;
    o.solver.type = "sparse";
    o.solver.ordering = ordering;
    gp::GaussianProcess model(wendland(support), d, o);
    const auto t0 = std::chrono::steady_clock::now();
    const solvers::Summary s = model.fit();
    const double fit_seconds = since(t0);
    const auto& st = dynamic_cast<const solvers::SparseCholmod&>(model.solver()).stats();
    nlohmann::json row;
    row["n"] = d.X.cols();
    row["support_radius"] = support;
    row["neighbours_per_row"] = (2 * st.nnz_A - static_cast<double>(d.X.cols())) / static_cast<double>(d.X.cols());
    row["nnz_L"] = st.nnz_L;
    row["flops"] = st.flops;
    row["ordering"] = st.ordering;
    row["assemble_s"] = st.assemble_seconds;
    row["analyse_s"] = st.analyse_seconds;
    row["factorise_s"] = st.factorise_seconds;
    row["fit_s"] = fit_seconds;
    row["peak_memory_gb"] = static_cast<double>(solvers::peak_memory_bytes()) / 1e9;
    row["status"] = solvers::to_string(s.termination);
    // Queries: 1000, or 100 at n = 1e6 (the GP's cross-covariance is dense, n x q).
    const Index qv = n >= 1000000 ? 100 : 1000;
    const MatrixXd Q = near_surface_queries(d, qv, support, 2);
    auto t1 = std::chrono::steady_clock::now();
    const VectorXd mean = model.predict_mean(Q);
    row["predict_mean_queries"] = qv;
    row["predict_mean_s"] = since(t1);
    t1 = std::chrono::steady_clock::now();
    const gp::Prediction p = model.predict(Q, false);
    row["predict_variance_queries"] = qv;
    row["predict_variance_s"] = since(t1);
    if (n <= 1000) {  // error against dense where dense is cheap
      gp::GpOptions od;
      od.solver.type = "dense";
      gp::GaussianProcess dense(wendland(support), d, od);
      dense.fit();
      const gp::Prediction pd = dense.predict(Q, false);
      row["max_abs_mean_error_vs_dense"] = (p.mean - pd.mean).cwiseAbs().maxCoeff();
      row["max_abs_variance_error_vs_dense"] = (p.variance - pd.variance).cwiseAbs().maxCoeff();
    }
    out["sizes"].push_back(row);
    std::cerr << row.dump() << std::endl;
  }
  if (max_n >= 100000) {  // update vs refit, and the orderings, at n = 1e5
    const Index n = 99999, add = 100;
    const double support = support_for(n, neighbours);
    const gp::TrainingData d = torus_shell(n + add + 2, 0.3 * support, 3);  // +2: whole triples
    const auto k = wendland(support);
    const PointsSource head(*k, d.X, n, 1e-4), full(*k, d.X, n + add, 1e-4);
    nlohmann::json upd;
    solvers::SparseCholmod refit(solvers::SolverOptions{});
    auto t0 = std::chrono::steady_clock::now();
    if (!refit.compute(full).ok()) return 1;
    upd["refit_s"] = since(t0);
    const VectorXd r = d.y.head(n + add);
    t0 = std::chrono::steady_clock::now();
    const VectorXd b = refit.solve(r);
    upd["refit_solve_s"] = since(t0);
    for (auto [name, method] : {std::pair{"bordered", solvers::SparseCholmod::UpdateMethod::Bordered},
                                std::pair{"rowadd", solvers::SparseCholmod::UpdateMethod::RowAdd}}) {
      nlohmann::json u;
      solvers::SparseCholmod updated(solvers::SolverOptions{});
      updated.set_update_capacity(add, method);
      t0 = std::chrono::steady_clock::now();
      if (!updated.compute(head).ok()) return 1;
      u["fit_with_capacity_s"] = since(t0);
      t0 = std::chrono::steady_clock::now();
      const solvers::Summary su = updated.add_observations(full, add);
      u["update_100_s"] = since(t0);
      u["update_status"] = su.message;
      u["speedup"] = upd["refit_s"].get<double>() / u["update_100_s"].get<double>();
      t0 = std::chrono::steady_clock::now();
      const VectorXd a = updated.solve(r);
      u["solve_s"] = since(t0);
      u["relative_solve_difference"] = (a - b).norm() / b.norm();
      u["logdet_difference"] = updated.log_determinant() - refit.log_determinant();
      upd[name] = u;
      std::cerr << name << ": " << u.dump() << std::endl;
    }
    out["update_vs_refit_n1e5"] = upd;
    nlohmann::json ord;
    for (auto [name, o] : {std::pair{"AMD", solvers::SparseCholmod::Ordering::AMD},
                           std::pair{"METIS", solvers::SparseCholmod::Ordering::METIS}}) {
      solvers::SparseCholmod s(solvers::SolverOptions{});
      s.set_ordering(o);
      t0 = std::chrono::steady_clock::now();
      s.compute(full);
      ord[name] = {{"compute_s", since(t0)}, {"nnz_L", s.stats().nnz_L}, {"flops", s.stats().flops},
                   {"analyse_s", s.stats().analyse_seconds}, {"factorise_s", s.stats().factorise_seconds}};
    }
    out["orderings_n1e5"] = ord;
    // LML gradient (Takahashi) cost at n = 1e5.
    t0 = std::chrono::steady_clock::now();
    const VectorXd g = refit.lml_gradient(full, b);
    out["lml_gradient_n1e5_s"] = since(t0);
  }
  std::cout << out.dump(2) << std::endl;
  return 0;
}
