#pragma once
// Q = V^T V, the Gram matrix of V's columns, by OpenBLAS's dsyrk (the lower triangle, mirrored):
// every quadratic form B^T A^{-1} B = (L^{-1} B)^T (L^{-1} B) of eq. 4's predictive covariance.
// Eigen's own product runs without the CPU's vector extensions here (no -march): dsyrk took 1.1 s
// where it took 2.5 s in a 3-D ranking (docs/benchmarks.md, session 19). Its result does not
// depend on BLAS's thread count.
#include <Eigen/Dense>
#include <Eigen/SparseCore>
#include <vector>

namespace gpis::solvers {

Eigen::MatrixXd gram_of_columns(const Eigen::MatrixXd& V);

// The columns `cols` of a sparse C, in that order (a cross covariance's queries regrouped).
Eigen::SparseMatrix<double> select_columns(const Eigen::SparseMatrix<double>& C, const std::vector<Eigen::Index>& cols);

}  // namespace gpis::solvers
