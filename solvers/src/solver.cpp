#include "gpis/solvers/solver.h"

#include <sys/mman.h>

#include <cstdint>
#include <fstream>
#include <sstream>

#include "gpis/cancelled.h"
#include "gpis/error.h"
#include "solver_common.h"

namespace gpis::solvers {

const char* to_string(TerminationType t) {
  switch (t) {
    case TerminationType::SUCCESS: return "SUCCESS";
    case TerminationType::NO_CONVERGENCE: return "NO_CONVERGENCE";
    case TerminationType::FAILURE: return "FAILURE";
    case TerminationType::FATAL_ERROR: return "FATAL_ERROR";
  }
  return "UNKNOWN";
}

std::unique_ptr<Solver> Solver::Create(const SolverOptions& options) {
  for (const auto& reg : Registry()) {
    if (reg.name == options.type) return reg.create(options);
  }
  std::string names;
  for (const auto& n : SolverNames()) names += (names.empty() ? "" : ", ") + n;
  throw usage_error("--solver: unknown back end '" + options.type + "' (expected one of: " + names + ")");
}

void Solver::poll_cancelled(const char* stage) const {
  if (cancelled_ && cancelled_()) throw Cancelled(std::string(stage) + ": cancelled");
}

std::vector<std::string> SolverNames() {
  std::vector<std::string> names;
  for (const auto& reg : Registry()) names.push_back(reg.name);
  return names;
}

Eigen::MatrixXd Solver::inverse_quadratic_blocks(const Eigen::MatrixXd& B, int block) const {
  const Eigen::MatrixXd AiB = solve(B);
  Eigen::MatrixXd out(block, B.cols());
  for (Eigen::Index c = 0; c + block <= B.cols(); c += block)
    out.middleCols(c, block) = B.middleCols(c, block).transpose() * AiB.middleCols(c, block);
  return out;
}

Solver::LmlEstimate Solver::log_marginal_likelihood(const CovarianceSource& A, const Eigen::VectorXd& r,
                                                    bool with_gradient) const {
  const Eigen::VectorXd alpha = solve(r);
  LmlEstimate e;
  e.value = detail::gaussian_log_likelihood(r.dot(alpha), log_determinant(), r.size());
  if (with_gradient) {
    e.gradient = lml_gradient(A, alpha);
    e.gradient_standard_error = Eigen::VectorXd::Zero(e.gradient.size());
  }
  return e;
}

Eigen::VectorXd CovarianceSource::contract_noise_gradient(const Eigen::VectorXd& w) const {
  (void)w;
  return Eigen::VectorXd::Zero(num_params());
}

Eigen::VectorXd CovarianceSource::contract_kernel_gradient_cross(const std::vector<Eigen::Index>& cols,
                                                                 const Eigen::MatrixXd& M) const {
  // sum_{i,a} M(i,a) dA(i,c_a) = sum_ij W_ij dA_ij with W = (S + S^T)/2, S = M scattered onto columns c.
  const Eigen::Index n = size();
  Eigen::MatrixXd W = Eigen::MatrixXd::Zero(n, n);
  for (size_t a = 0; a < cols.size(); ++a) {
    const Eigen::Index c = cols[a];
    W.col(c) += 0.5 * M.col(static_cast<Eigen::Index>(a));
    W.row(c) += 0.5 * M.col(static_cast<Eigen::Index>(a)).transpose();
  }
  Eigen::VectorXd diagonal = W.diagonal();
  return contract_param_gradient(W) - contract_noise_gradient(diagonal);
}

Eigen::VectorXd CovarianceSource::contract_kernel_gradient_diagonal(const Eigen::VectorXd& w) const {
  const Eigen::MatrixXd W = w.asDiagonal();
  return contract_param_gradient(W) - contract_noise_gradient(w);
}

namespace {
// The "key: N kB" line of a /proc file, in bytes (0 if absent).
std::size_t proc_kb_field(const char* path, const std::string& key) {
  std::ifstream file(path);
  std::string line;
  while (std::getline(file, line)) {
    if (line.rfind(key, 0) == 0) {
      std::istringstream in(line.substr(key.size()));
      std::size_t kb = 0;
      in >> kb;
      return kb * 1024;
    }
  }
  return 0;
}
}  // namespace

std::size_t peak_memory_bytes() { return proc_kb_field("/proc/self/status", "VmHWM:"); }

std::size_t available_memory_bytes() { return proc_kb_field("/proc/meminfo", "MemAvailable:"); }

void advise_huge_pages(void* p, std::size_t bytes) {
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  constexpr std::uintptr_t kHuge = std::uintptr_t{1} << 21;
  const auto begin = reinterpret_cast<std::uintptr_t>(p);
  const std::uintptr_t first = (begin + kHuge - 1) & ~(kHuge - 1), last = (begin + bytes) & ~(kHuge - 1);
  if (last > first) (void)madvise(reinterpret_cast<void*>(first), last - first, MADV_HUGEPAGE);
#else
  (void)p;
  (void)bytes;
#endif
}

Summary Solver::add_observations(const CovarianceSource& updated, Eigen::Index new_count) {
  if (new_count < 0 || updated.size() != size_ + new_count)
    throw usage_error(name() + " back end: add_observations expects the source with " + std::to_string(size_) + " + " +
                      std::to_string(new_count) + " observations, got " + std::to_string(updated.size()));
  Summary s = compute(updated);
  s.message = "refitted (the " + name() + " back end has no incremental update): " + s.message;
  summary_.message = s.message;
  return s;
}

bool refuse_memory(double bytes, const std::string& what, Summary& s) {
  const double available = static_cast<double>(available_memory_bytes());
  if (available <= 0 || bytes <= available) return false;
  std::ostringstream msg;
  msg.precision(3);
  msg << what << " needs " << bytes / 1e9 << " GB and the machine has " << available / 1e9
      << " GB available: refused (use a back end that scales further, or fewer points)";
  s.termination = TerminationType::FAILURE;
  s.message = msg.str();
  return true;
}

}  // namespace gpis::solvers
