// The sparse cross covariances of a compactly supported kernel (compact_gram.h) against the
// dense ones GaussianProcess::cross_covariance builds pair by pair from Kernel::block.
#include <catch2/catch.hpp>
#include <omp.h>
#include <Eigen/Dense>
#include <cmath>
#include <memory>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "gpis/gp/compact_gram.h"
#include "gpis/gp/gaussian_process.h"
#include "gpis/solvers/blas_threads.h"

using namespace gpis::gp;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {

MatrixXd uniform_points(int dim, Index n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  MatrixXd X(dim, n);
  for (Index i = 0; i < X.size(); ++i) X.data()[i] = u(rng);
  return X;
}

// The signed distance of the sphere of radius 0.3 about (0.5, 0.5, 0.5) at n uniform points in
// the unit cube, noise variance 1e-4.
TrainingData sphere_distances(Index n, std::uint64_t seed) {
  TrainingData d;
  d.dim = 3;
  d.X = uniform_points(3, n, seed);
  d.y = (d.X.colwise() - Eigen::Vector3d::Constant(0.5)).colwise().norm().transpose().array() - 0.3;
  d.noise_var = VectorXd::Constant(n, 1e-4);
  return d;
}

// A kernel of `name` in 3-D with its length-scale parameter at `length` (the others as created).
std::unique_ptr<Kernel> kernel_with_length(const std::string& name, double length) {
  auto k = Kernel::Create(name, 3);
  VectorXd theta = k->log_params();
  theta[1] = std::log(length);
  k->set_log_params(theta);
  return k;
}

}  // namespace

TEST_CASE("compact joint cross covariance equals the dense pairwise one", "[gp][compact]") {
  for (const std::string name : {"wendland2", "wendland4"}) {
    for (int dim : {2, 3}) {
      INFO(name << " " << dim << "-D");
      TrainingData d;
      d.dim = dim;
      d.X = uniform_points(dim, 400, 1);
      d.y = d.X.row(0).transpose().array() - 0.5;
      d.noise_var = VectorXd::Constant(400, 1e-4);
      auto k = Kernel::Create(name, dim);
      VectorXd theta = k->log_params();
      theta[1] = std::log(0.25);  // about 10% of the points within the support in 2-D
      k->set_log_params(theta);
      GaussianProcess gp(k->clone(), d, GpOptions{});
      // Queries inside, on a training point, and beyond the support of every point.
      MatrixXd Q = uniform_points(dim, 37, 2);
      Q.col(0) = d.X.col(5);
      Q.col(1).setConstant(3.0);
      const MatrixXd dense = gp.cross_covariance(Q, true);
      const Eigen::SparseMatrix<double> sparse = compact_cross_gram_joint(*k, d.X, Q);
      REQUIRE(sparse.rows() == dense.rows());
      REQUIRE(sparse.cols() == dense.cols());
      CHECK((MatrixXd(sparse) - dense).cwiseAbs().maxCoeff() <= 1e-15 * dense.cwiseAbs().maxCoeff());
      CHECK(sparse.nonZeros() < dense.size() / 2);  // it is sparse
      CHECK(MatrixXd(sparse).col(1).isZero(0.0));   // beyond every support
      // The value columns are compact_cross_gram's.
      CHECK((MatrixXd(compact_cross_gram(*k, d.X, Q)) - dense.leftCols(Q.cols())).cwiseAbs().maxCoeff() == 0.0);
    }
  }
}

TEST_CASE("compact predict_joint equals the dense formula on several reach chunks", "[gp][compact]") {
  // 3-D, 160 query points with gradients: 640 columns, five of the sparse back end's chunks.
  const TrainingData d = sphere_distances(1500, 3);
  // The sparse back end on its reach path always (1), never (0) and by its rule (0.2).
  for (const auto& [solver, share] : std::vector<std::pair<std::string, double>>{
           {"sparse", 0.2}, {"sparse", 0.0}, {"sparse", 1.0}, {"dense", 0.2}}) {
    INFO(solver << ", reach_share_max " << share);
    GpOptions o;
    o.solver.type = solver;
    o.solver.reach_share_max = share;
    GaussianProcess gp(kernel_with_length("wendland2", 0.2), d, o);
    REQUIRE(gp.fit().ok());
    MatrixXd Q(3, 160);
    for (Index t = 0; t < 160; ++t) Q.col(t) << 0.05 + 0.9 * static_cast<double>(t) / 159.0, 0.5, 0.45;
    for (bool grad : {true, false}) {
      const JointPrediction j = gp.predict_joint(Q, grad);
      const MatrixXd C = gp.cross_covariance(Q, grad);
      MatrixXd A;
      gp.kernel().gram(d.X, d.X, A);
      A.diagonal() += d.noise_var;  // noise scale 1 (not learned)
      const Eigen::LLT<MatrixXd> llt(A);
      const VectorXd mean = C.transpose() * llt.solve(d.y - gp.prior_mean_at(d.X, false)) + gp.prior_mean_at(Q, grad);
      const MatrixXd cov = gp.prior_covariance(Q, grad) - C.transpose() * llt.solve(C);
      CHECK((j.mean - mean).cwiseAbs().maxCoeff() <= 1e-8 * mean.cwiseAbs().maxCoeff());
      CHECK((j.cov - cov).cwiseAbs().maxCoeff() <= 1e-8 * cov.cwiseAbs().maxCoeff());
    }
    // The same bits on one thread and on two (the reach chunks run in parallel; BLAS's dsyrk).
    const int saved = omp_get_max_threads();
    omp_set_num_threads(1);
    JointPrediction one;
    {
      const gpis::solvers::BlasThreads blas(1);
      one = gp.predict_joint(Q, true);
    }
    omp_set_num_threads(2);
    JointPrediction two;
    {
      const gpis::solvers::BlasThreads blas(2);
      two = gp.predict_joint(Q, true);
    }
    omp_set_num_threads(saved);
    CHECK(one.cov == two.cov);
    CHECK(one.mean == two.mean);
    // Beyond every observation's support: nothing to solve, the prior.
    const MatrixXd far = Q.array() + 5.0;
    const JointPrediction jf = gp.predict_joint(far, true);
    CHECK(jf.cov == gp.prior_covariance(far, true));
    CHECK(jf.mean == gp.prior_mean_at(far, true));
  }
}

TEST_CASE("predict_joint with gradients from a column on equals that selection of the full joint",
          "[gp][compact]") {
  const TrainingData d = sphere_distances(800, 5);
  for (const std::string kernel : {"wendland2", "se"}) {  // the sparse path and the dense one
    INFO(kernel);
    GpOptions o;
    o.solver.type = kernel == "se" ? "dense" : "sparse";
    GaussianProcess gp(kernel_with_length(kernel, kernel == "se" ? 0.1 : 0.25), d, o);
    REQUIRE(gp.fit().ok());
    const MatrixXd Q = uniform_points(3, 60, 6);
    const Index T = 60, g0 = 45;
    const JointPrediction full = gp.predict_joint(Q, true), part = gp.predict_joint(Q, g0);
    std::vector<Index> keep;
    for (Index t = 0; t < T; ++t) keep.push_back(t);
    for (Index t = g0; t < T; ++t)
      for (int i = 0; i < 3; ++i) keep.push_back(T + t * 3 + i);
    REQUIRE(part.mean.size() == static_cast<Index>(keep.size()));
    CHECK(part.gradients_from == g0);
    CHECK(part.with_gradient);
    const VectorXd mean = full.mean(keep);
    const MatrixXd cov = full.cov(keep, keep);
    CHECK((part.mean - mean).cwiseAbs().maxCoeff() <= 1e-12 * mean.cwiseAbs().maxCoeff());
    CHECK((part.cov - cov).cwiseAbs().maxCoeff() <= 1e-12 * cov.cwiseAbs().maxCoeff());
    CHECK(gp.predict_joint(Q, T).cov == gp.predict_joint(Q, false).cov);  // no gradients
    CHECK_THROWS(gp.predict_joint(Q, T + 1));
  }
}

TEST_CASE("predictions with a column memo equal those without and solve each column once", "[gp][compact]") {
  // A line's points (some beyond the data, where the columns are zero), then a joint over half of
  // them, new points and a repeated one, with gradients from a column on: the memo's products
  // give the same means and covariances, and it keeps one column per point and component. A back
  // end that does not whiten (sor) ignores the memo.
  const TrainingData d = sphere_distances(1200, 5);
  MatrixXd line(3, 60);
  for (Index t = 0; t < 60; ++t) line.col(t) << -0.4 + 1.8 * static_cast<double>(t) / 59.0, 0.5, 0.45;
  MatrixXd Q(3, 40);
  for (Index t = 0; t < 30; ++t) Q.col(t) = line.col(2 * t);
  for (Index t = 30; t < 39; ++t) Q.col(t) << 0.5, 0.1 + 0.1 * static_cast<double>(t - 30), 0.5;
  Q.col(39) = Q.col(34);  // a point twice
  const Index gradients_from = 20;
  for (const std::string solver : {"sparse", "dense", "sor"}) {
    INFO(solver);
    GpOptions o;
    o.solver.type = solver;
    o.solver.inducing = 200;
    GaussianProcess gp(kernel_with_length("wendland2", 0.2), d, o);
    REQUIRE(gp.fit().ok());
    ColumnMemo memo;
    const Prediction plain = gp.predict(line, false), kept = gp.predict(line, memo);
    CHECK((plain.mean - kept.mean).cwiseAbs().maxCoeff() <= 1e-12);
    CHECK((plain.variance - kept.variance).cwiseAbs().maxCoeff() <= 1e-10 * plain.variance.maxCoeff());
    if (solver != "sor") CHECK(plain.variance.maxCoeff() > 10.0 * plain.variance.minCoeff());  // beyond the data: the prior
    const std::size_t after_line = memo.columns();
    const JointPrediction a = gp.predict_joint(Q, gradients_from), b = gp.predict_joint(Q, gradients_from, memo);
    CHECK((a.mean - b.mean).cwiseAbs().maxCoeff() <= 1e-12);
    CHECK((a.cov - b.cov).cwiseAbs().maxCoeff() <= 1e-10 * a.cov.cwiseAbs().maxCoeff());
    CHECK(b.gradients_from == gradients_from);
    if (solver == "sor") {
      CHECK(memo.columns() == 0);
    } else {
      CHECK(after_line == 60);
      // 9 new points' f columns (the repeat once), and grad f at the 19 distinct points from 20 on.
      CHECK(memo.columns() == 60 + 9 + 3 * 19);
      CHECK(memo.bytes() > 0);
      const std::size_t before = memo.columns();
      (void)gp.predict_joint(Q, gradients_from, memo);
      CHECK(memo.columns() == before);  // nothing solved again
      ColumnMemo other;
      (void)gp.predict(Q.leftCols(5), other);
      memo.merge(std::move(other));
      CHECK(memo.columns() == before);  // those points were held already
      CHECK(other.columns() == 0);
    }
  }
}
