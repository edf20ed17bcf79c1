// The sparse CHOLMOD back end at the solver level, on an explicit compactly
// supported covariance written here (no kernel library involved):
//   A(theta) = exp(theta_0) W(rho_0) + exp(theta_1) W(rho_1) + sigma^2 I,
// W(rho)_ij = phi(|x_i - x_j| / rho), phi(t) = (1 - t)_+^4 (4 t + 1) (Wendland's
// phi_{3,1}, positive definite in up to 3-D), so dA/dtheta_p = exp(theta_p) W(rho_p).
// References are Eigen's dense factorisations of the same matrix.
#include <catch2/catch.hpp>
#include <Eigen/Dense>
#include <cmath>
#include <random>

#include "gpis/error.h"
#include "gpis/solvers/sparse_cholmod.h"

using namespace gpis::solvers;
using Eigen::Index;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using Sparse = Eigen::SparseMatrix<double>;

namespace {

double wendland(double t) { return t >= 1 ? 0.0 : std::pow(1 - t, 4) * (4 * t + 1); }

class CompactSource final : public CovarianceSource {
 public:
  // The first `count` columns of X are the observations.
  CompactSource(MatrixXd X, Index count, VectorXd theta, VectorXd radii, double noise, double off_scale = 1.0)
      : X_(std::move(X)), n_(count), theta_(std::move(theta)), rho_(std::move(radii)), noise_(noise), off_(off_scale) {}
  double part(int p, Index i, Index j) const {
    const double v = wendland((X_.col(i) - X_.col(j)).norm() / rho_[p]);
    return i == j ? v : off_ * v;
  }
  double entry(Index i, Index j) const {
    double a = i == j ? noise_ : 0.0;
    for (int p = 0; p < 2; ++p) a += std::exp(theta_[p]) * part(p, i, j);
    return a;
  }
  MatrixXd dense() const {
    MatrixXd A(n_, n_);
    for (Index j = 0; j < n_; ++j)
      for (Index i = 0; i < n_; ++i) A(i, j) = entry(i, j);
    return A;
  }
  MatrixXd dense_part(int p) const {
    MatrixXd M(n_, n_);
    for (Index j = 0; j < n_; ++j)
      for (Index i = 0; i < n_; ++i) M(i, j) = std::exp(theta_[p]) * part(p, i, j);
    return M;
  }
  Index size() const override { return n_; }
  int num_params() const override { return 2; }
  void assemble_lower(MatrixXd& A) const override { A = dense(); }
  void multiply(const MatrixXd& B, MatrixXd& Y) const override { Y = dense() * B; }
  MatrixXd block(const std::vector<Index>& rows, const std::vector<Index>& cols) const override {
    MatrixXd out(static_cast<Index>(rows.size()), static_cast<Index>(cols.size()));
    for (size_t i = 0; i < rows.size(); ++i)
      for (size_t j = 0; j < cols.size(); ++j)
        out(static_cast<Index>(i), static_cast<Index>(j)) = entry(rows[i], cols[j]) - (rows[i] == cols[j] ? noise_ : 0);
    return out;
  }
  VectorXd noise_diagonal() const override { return VectorXd::Constant(n_, noise_); }
  VectorXd contract_param_gradient(const MatrixXd& W) const override {
    const MatrixXd Wf = W.selfadjointView<Eigen::Lower>();
    VectorXd g(2);
    for (int p = 0; p < 2; ++p) g[p] = Wf.cwiseProduct(dense_part(p)).sum();
    return g;
  }
  bool has_compact_support() const override { return true; }
  void assemble_sparse_lower(Sparse& A) const override {
    std::vector<Eigen::Triplet<double>> t;
    for (Index j = 0; j < n_; ++j)
      for (Index i = j; i < n_; ++i)
        if (i == j || entry(i, j) != 0) t.emplace_back(i, j, entry(i, j));
    A.resize(n_, n_);
    A.setFromTriplets(t.begin(), t.end());
  }
  void assemble_sparse_columns(Index first, Sparse& C) const override {
    std::vector<Eigen::Triplet<double>> t;
    for (Index j = first; j < n_; ++j)
      for (Index i = 0; i < n_; ++i)
        if (i == j || entry(i, j) != 0) t.emplace_back(i, j - first, entry(i, j));
    C.resize(n_, n_ - first);
    C.setFromTriplets(t.begin(), t.end());
  }
  VectorXd contract_param_gradient_sparse(const Sparse& W) const override {
    VectorXd g = VectorXd::Zero(2);
    for (Index j = 0; j < W.outerSize(); ++j)
      for (Sparse::InnerIterator it(W, j); it; ++it) {
        if (it.row() < j) continue;
        const double w = (it.row() == j ? 1.0 : 2.0) * it.value();
        for (int p = 0; p < 2; ++p) g[p] += w * std::exp(theta_[p]) * part(p, it.row(), j);
      }
    return g;
  }

 private:
  MatrixXd X_;
  Index n_;
  VectorXd theta_, rho_;
  double noise_, off_;
};

MatrixXd random_points(Index n, int dim, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  MatrixXd X(dim, n);
  for (Index i = 0; i < X.size(); ++i) X.data()[i] = u(rng);
  return X;
}

VectorXd theta_default() { return (VectorXd(2) << 0.2, -0.7).finished(); }
VectorXd radii_default() { return (VectorXd(2) << 0.12, 0.2).finished(); }

double lml(const CompactSource& s, const VectorXd& r) {
  const Eigen::LLT<MatrixXd> llt(s.dense());
  const MatrixXd L = llt.matrixL();
  return -0.5 * r.dot(llt.solve(r)) - L.diagonal().array().log().sum();
}

}  // namespace

TEST_CASE("sparse: solve, log det and quadratic forms agree with dense Cholesky", "[solvers][sparse]") {
  const CompactSource source(random_points(400, 2, 3), 400, theta_default(), radii_default(), 0.05);
  const MatrixXd A = source.dense();
  const Eigen::LLT<MatrixXd> llt(A);
  // Every ordering, and the sparse columns below on both paths: their reach always (1), never
  // (0: CHOLMOD's dense supernodal solve) and by the default rule.
  const double share = GENERATE(0.0, 0.2, 1.0);
  INFO("reach_share_max " << share);
  for (auto ordering : {SparseCholmod::Ordering::AMD, SparseCholmod::Ordering::METIS, SparseCholmod::Ordering::Automatic}) {
    SolverOptions options;
    options.reach_share_max = share;
    SparseCholmod solver(options);
    solver.set_ordering(ordering);
    const Summary s = solver.compute(source);
    INFO(s.message);
    REQUIRE(s.ok());
    CHECK(solver.stats().nnz_L >= solver.stats().nnz_A);
    CHECK(s.message.find("warning") == std::string::npos);
    MatrixXd B(400, 4);
    for (Index i = 0; i < B.size(); ++i) B.data()[i] = std::cos(0.11 * static_cast<double>(i));
    const MatrixXd X = solver.solve(B), Xref = llt.solve(B);
    CHECK((X - Xref).norm() <= 1e-10 * Xref.norm());
    const MatrixXd Lref = llt.matrixL();
    CHECK(solver.log_determinant() == Approx(2 * Lref.diagonal().array().log().sum()).epsilon(1e-12));
    const MatrixXd Q = solver.inverse_quadratic(B), Qref = B.transpose() * Xref;
    CHECK((Q - Qref).norm() <= 1e-10 * Qref.norm());
    const MatrixXd blocks = solver.inverse_quadratic_blocks(B, 2);
    for (int g = 0; g < 2; ++g)
      CHECK((blocks.middleCols(2 * g, 2) - Qref.block(2 * g, 2 * g, 2, 2)).norm() <= 1e-10 * Qref.norm());
    // Columns with a few nonzeros (what a compact cross covariance is) go through the
    // forward solve on their reach: the same quadratic forms. 300 columns: three chunks.
    MatrixXd Bs = MatrixXd::Zero(400, 300);
    for (Index c = 0; c < 300; ++c)
      for (Index e = 0; e < 5; ++e) Bs((37 * c + 101 * e) % 400, c) = std::sin(0.3 * static_cast<double>(c + 7 * e)) + 1.5;
    const MatrixXd Qs = solver.inverse_quadratic(Bs), Qsref = Bs.transpose() * llt.solve(Bs);
    CHECK((Qs - Qsref).norm() <= 1e-10 * Qsref.norm());
    const MatrixXd bs = solver.inverse_quadratic_blocks(Bs, 3);
    double worst = 0;
    for (Index g = 0; g < 100; ++g)
      worst = std::max(worst, (bs.middleCols(3 * g, 3) - Qsref.block(3 * g, 3 * g, 3, 3)).norm());
    CHECK(worst <= 1e-10 * Qsref.norm());
  }
}

TEST_CASE("sparse: Takahashi selected inverse equals the dense inverse on the pattern", "[solvers][sparse]") {
  for (int dim : {2, 3}) {
    const Index n = dim == 2 ? 500 : 300;
    const CompactSource source(random_points(n, dim, 7 + static_cast<std::uint64_t>(dim)), n, theta_default(),
                               radii_default() * (dim == 2 ? 1.0 : 1.8), 0.02);
    SparseCholmod solver(SolverOptions{});
    REQUIRE(solver.compute(source).ok());
    const MatrixXd Ainv = source.dense().inverse();
    const Sparse Z = solver.selected_inverse();
    Sparse Apat;
    source.assemble_sparse_lower(Apat);
    double worst = 0;
    Index entries = 0;
    for (Index j = 0; j < Z.outerSize(); ++j)
      for (Sparse::InnerIterator it(Z, j); it; ++it) {
        worst = std::max(worst, std::abs(it.value() - Ainv(it.row(), j)));
        ++entries;
      }
    INFO("dim " << dim << ": " << entries << " entries of Z, nnz(L) " << solver.stats().nnz_L);
    // The whole pattern of L: CHOLMOD's exact count, plus the explicit zeros that
    // supernode amalgamation stores (at most the relaxed-amalgamation allowance).
    CHECK(static_cast<double>(entries) >= solver.stats().nnz_L);
    CHECK(static_cast<double>(entries) <= 1.5 * solver.stats().nnz_L);
    CHECK(worst <= 1e-10 * Ainv.cwiseAbs().maxCoeff());
    // The pattern of L contains the pattern of A (where the gradient needs Z).
    for (Index j = 0; j < Apat.outerSize(); ++j)
      for (Sparse::InnerIterator it(Apat, j); it; ++it) REQUIRE(Z.coeff(it.row(), j) != 0.0);
  }
}

TEST_CASE("sparse: LML gradient equals the dense trace and finite differences", "[solvers][sparse]") {
  const MatrixXd X = random_points(350, 2, 11);
  const VectorXd theta = theta_default(), radii = radii_default();
  const CompactSource source(X, 350, theta, radii, 0.03);
  VectorXd r(350);
  for (Index i = 0; i < r.size(); ++i) r[i] = std::sin(3.0 * X(0, i)) + X(1, i);
  SparseCholmod solver(SolverOptions{});
  REQUIRE(solver.compute(source).ok());
  const auto e = solver.log_marginal_likelihood(source, r, true);
  const MatrixXd A = source.dense();
  const Eigen::LLT<MatrixXd> llt(A);
  const VectorXd alpha = llt.solve(r);
  const MatrixXd W = alpha * alpha.transpose() - llt.solve(MatrixXd::Identity(350, 350));
  const VectorXd ref = 0.5 * source.contract_param_gradient(W);
  for (int p = 0; p < 2; ++p) CHECK(e.gradient[p] == Approx(ref[p]).epsilon(1e-9));
  CHECK(e.value == Approx(lml(source, r) - 175 * std::log(2 * M_PI)).epsilon(1e-12));
  // Central differences: truncation error ~ h^2 f''' / 6 ~ 1e-10 relative at h = 1e-5.
  const double h = 1e-5;
  for (int p = 0; p < 2; ++p) {
    VectorXd tp = theta, tm = theta;
    tp[p] += h;
    tm[p] -= h;
    const double fd = (lml(CompactSource(X, 350, tp, radii, 0.03), r) - lml(CompactSource(X, 350, tm, radii, 0.03), r)) / (2 * h);
    CHECK(e.gradient[p] == Approx(fd).epsilon(1e-6));
  }
}

TEST_CASE("sparse: a covariance that is not positive definite is a FAILURE with CHOLMOD's status", "[solvers][sparse]") {
  // Off-diagonal entries scaled by 5 make the Wendland matrix indefinite; no jitter within 1e-6 repairs it.
  const CompactSource source(random_points(200, 2, 5), 200, theta_default(), radii_default(), 0.01, 5.0);
  REQUIRE(Eigen::SelfAdjointEigenSolver<MatrixXd>(source.dense()).eigenvalues()[0] < -0.1);
  SparseCholmod solver(SolverOptions{});
  const Summary s = solver.compute(source);
  CHECK(s.termination == TerminationType::FAILURE);
  CHECK_THAT(s.message, Catch::Contains("not positive definite") && Catch::Contains("CHOLMOD_NOT_POSDEF"));
  CHECK(s.jitter_attempts > 0);
  CHECK_THROWS_AS(solver.solve(MatrixXd::Zero(200, 1)), gpis::Error);
}

TEST_CASE("sparse: reach_share_max outside [0, 1] is a usage error naming it", "[solvers][sparse]") {
  for (const double bad : {-0.1, 1.5, std::nan("")}) {
    SolverOptions options;
    options.reach_share_max = bad;
    CHECK_THROWS_WITH(SparseCholmod(options), Catch::Contains("reach_share_max must be in [0, 1]"));
  }
}

TEST_CASE("sparse: K diagonal or nearly dense is warned with its cost", "[solvers][sparse]") {
  const MatrixXd X = random_points(150, 2, 9);
  SparseCholmod solver(SolverOptions{});
  const Summary tiny = solver.compute(CompactSource(X, 150, theta_default(), (VectorXd(2) << 1e-4, 1e-4).finished(), 0.1));
  REQUIRE(tiny.ok());
  CHECK_THAT(tiny.message, Catch::Contains("warning") && Catch::Contains("diagonal"));
  const Summary wide = solver.compute(CompactSource(X, 150, theta_default(), (VectorXd(2) << 3.0, 3.0).finished(), 0.1));
  REQUIRE(wide.ok());
  CHECK_THAT(wide.message, Catch::Contains("nearly dense") && Catch::Contains("flops"));
}

TEST_CASE("sparse: bordered and row-add updates give the same solve, log det and gradient as a refit",
          "[solvers][sparse]") {
  const Index n = 400, m = 60;
  const MatrixXd X = random_points(n + m, 2, 21);
  const VectorXd theta = theta_default(), radii = radii_default();
  const CompactSource head(X, n, theta, radii, 0.04), mid(X, n + m / 2, theta, radii, 0.04),
      full(X, n + m, theta, radii, 0.04);
  const auto ordering = GENERATE(SparseCholmod::Ordering::AMD, SparseCholmod::Ordering::METIS);
  const auto method = GENERATE(SparseCholmod::UpdateMethod::Bordered, SparseCholmod::UpdateMethod::RowAdd);
  const bool bordered = method == SparseCholmod::UpdateMethod::Bordered;
  SolverOptions options;
  options.reach_share_max = GENERATE(0.0, 1.0);  // the sparse columns below on both paths
  INFO("reach_share_max " << options.reach_share_max);
  SparseCholmod updated(options);
  updated.set_ordering(ordering);
  updated.set_update_capacity(m, method);
  REQUIRE(updated.compute(head).ok());
  INFO(updated.stats().ordering);
  CHECK(updated.update_capacity_left() == m);
  // Two batches: the second extends an existing border, or row-adds onto an already
  // simplicial factor.
  REQUIRE(updated.add_observations(mid, m / 2).ok());
  const Summary s = updated.add_observations(full, m / 2);
  INFO(s.message);
  REQUIRE(s.ok());
  CHECK_THAT(s.message, Catch::Contains(bordered ? "bordered update of the supernodal factor" : "cholmod_rowadd"));
  CHECK(updated.size() == n + m);
  CHECK(updated.update_capacity_left() == 0);

  SparseCholmod refit(SolverOptions{});
  REQUIRE(refit.compute(full).ok());
  VectorXd r(n + m);
  for (Index i = 0; i < r.size(); ++i) r[i] = std::cos(2.0 * X(1, i)) - X(0, i);
  const VectorXd a = updated.solve(r), b = refit.solve(r);
  CHECK((a - b).norm() <= 1e-10 * b.norm());
  CHECK(updated.log_determinant() == Approx(refit.log_determinant()).epsilon(1e-12));
  // Columns that touch the old rows and the added ones.
  MatrixXd B = MatrixXd::Zero(n + m, 4);
  B(0, 0) = B(n + 1, 1) = B(n + m - 1, 2) = 1;
  B.col(3) = r;
  CHECK((updated.inverse_quadratic(B) - refit.inverse_quadratic(B)).norm() <= 1e-10 * refit.inverse_quadratic(B).norm());
  const MatrixXd Qb = updated.inverse_quadratic_blocks(B, 2), Qr = refit.inverse_quadratic_blocks(B, 2);
  CHECK((Qb - Qr).norm() <= 1e-10 * Qr.norm());
  // Sparse columns (the reach path, then through the border), old rows and added ones.
  MatrixXd Bs = MatrixXd::Zero(n + m, 40);
  for (Index c = 0; c < 40; ++c)
    for (Index e = 0; e < 4; ++e) Bs((53 * c + 97 * e) % (n + m), c) = 1.0 + 0.1 * static_cast<double>(e);
  const MatrixXd Qs = updated.inverse_quadratic(Bs), Qsr = refit.inverse_quadratic(Bs);
  CHECK((Qs - Qsr).norm() <= 1e-10 * Qsr.norm());
  const MatrixXd Qsb = updated.inverse_quadratic_blocks(Bs, 2), Qsbr = refit.inverse_quadratic_blocks(Bs, 2);
  CHECK((Qsb - Qsbr).norm() <= 1e-10 * Qsbr.norm());
  const VectorXd ga = updated.lml_gradient(full, a), gb = refit.lml_gradient(full, b);
  for (int p = 0; p < 2; ++p) CHECK(ga[p] == Approx(gb[p]).epsilon(1e-9));
  const Sparse Za = updated.selected_inverse();
  const MatrixXd Ainv = full.dense().inverse();
  double worst = 0;
  for (Index j = 0; j < Za.outerSize(); ++j)
    for (Sparse::InnerIterator it(Za, j); it; ++it) worst = std::max(worst, std::abs(it.value() - Ainv(it.row(), j)));
  CHECK(worst <= 1e-10 * Ainv.cwiseAbs().maxCoeff());

  // Beyond the reserved capacity the back end refits and says so.
  SparseCholmod small(SolverOptions{});
  small.set_update_capacity(5, method);
  REQUIRE(small.compute(head).ok());
  const Summary refitted = small.add_observations(full, m);
  REQUIRE(refitted.ok());
  CHECK_THAT(refitted.message, Catch::Contains("refitted"));
  CHECK((small.solve(r) - b).norm() <= 1e-10 * b.norm());
}

TEST_CASE("sparse: a bordered update that is not positive definite keeps the old factorisation", "[solvers][sparse]") {
  const Index n = 300;
  MatrixXd X = random_points(n + 1, 2, 5);
  X.col(n) = X.col(7);  // the added point duplicates an old one...
  const VectorXd theta = theta_default(), radii = radii_default();
  // ...and its covariances are scaled up 3x: its Schur complement is k(0)(1 - 9) + noise < 0.
  const CompactSource head(X, n, theta, radii, 1e-3), full(X, n + 1, theta, radii, 1e-3, 3.0);
  SparseCholmod solver(SolverOptions{});
  solver.set_update_capacity(10);
  REQUIRE(solver.compute(head).ok());
  VectorXd r(n);
  for (Index i = 0; i < n; ++i) r[i] = std::sin(3.0 * X(0, i));
  const VectorXd before = solver.solve(r);
  const double logdet = solver.log_determinant();
  const Summary s = solver.add_observations(full, 1);
  INFO(s.message);
  CHECK(s.termination == gpis::solvers::TerminationType::FAILURE);
  CHECK_THAT(s.message, Catch::Contains("not positive definite") && Catch::Contains("kept"));
  CHECK(solver.size() == n);
  CHECK(solver.update_capacity_left() == 10);
  CHECK(solver.solve(r) == before);
  CHECK(solver.log_determinant() == logdet);
}

TEST_CASE("sparse: predictive covariance with zero columns keeps their prior and solves the rest",
          "[solvers][sparse]") {
  // Queries outside every observation's support have zero columns in C: their rows and columns of
  // C^T A^{-1} C are zero. The sparse path leaves them out of the solve; the result equals the
  // dense reference, with zero columns first, between and last, dense enough for both the reach
  // path and CHOLMOD's dense solve, and all zero.
  const CompactSource source(random_points(400, 2, 5), 400, theta_default(), radii_default(), 0.05);
  const Eigen::LLT<MatrixXd> llt(source.dense());
  SolverOptions options;
  options.reach_share_max = GENERATE(0.0, 0.2, 1.0);
  INFO("reach_share_max " << options.reach_share_max);
  SparseCholmod solver(options);
  REQUIRE(solver.compute(source).ok());
  for (const Index per_column : {Index{5}, Index{300}}) {
    MatrixXd C = MatrixXd::Zero(400, 12);
    for (Index c = 0; c < 12; ++c) {
      if (c == 0 || c == 5 || c == 6 || c == 11) continue;  // zero columns
      for (Index e = 0; e < per_column; ++e) C((37 * c + 13 * e) % 400, c) = std::cos(0.2 * static_cast<double>(c + e)) + 1.2;
    }
    MatrixXd P = MatrixXd::Identity(12, 12) * 3.0;
    P(0, 5) = P(5, 0) = 0.5;  // a prior covariance between two zero columns stays
    P(1, 11) = P(11, 1) = -0.25;
    const MatrixXd ref = P - C.transpose() * llt.solve(C);
    const MatrixXd got = solver.predictive_covariance_sparse(C.sparseView(), P);
    CHECK((got - ref).cwiseAbs().maxCoeff() <= 1e-10 * ref.cwiseAbs().maxCoeff());
    CHECK(got(0, 5) == 0.5);
    CHECK(got(0, 0) == 3.0);
    CHECK(got(11, 11) == 3.0);
  }
  const MatrixXd P = MatrixXd::Identity(3, 3);
  CHECK(solver.predictive_covariance_sparse(Sparse(400, 3), P) == P);
}
