#include "gpis/gp/observation_bins.h"

#include <array>
#include <cmath>
#include <unordered_map>
#include <vector>

#include "gpis/error.h"

namespace gpis::gp {
namespace {

struct CellKey {
  std::array<std::int64_t, 3> cell{};
  bool surface = false;
  bool operator==(const CellKey& o) const { return cell == o.cell && surface == o.surface; }
};

struct CellHash {
  std::size_t operator()(const CellKey& k) const {
    std::uint64_t h = k.surface ? 0x9e3779b97f4a7c15ULL : 0;
    for (std::int64_t c : k.cell) h = (h ^ static_cast<std::uint64_t>(c)) * 0x100000001b3ULL + 0x7f4a7c15ULL;
    return static_cast<std::size_t>(h ^ (h >> 29));
  }
};

}  // namespace

ObservationBins bin_observations(const TrainingData& data, double side) {
  if (!(std::isfinite(side) && side > 0.0)) throw usage_error("observation bins: the side must be finite and > 0");
  const Eigen::Index n = data.num_values();
  const int d = data.dim;
  std::unordered_map<CellKey, Eigen::Index, CellHash> index;
  index.reserve(static_cast<std::size_t>(n));
  std::vector<Eigen::Index> cell_of(static_cast<std::size_t>(n));
  Eigen::Index cells = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    CellKey key;
    for (int a = 0; a < d; ++a) key.cell[static_cast<std::size_t>(a)] = static_cast<std::int64_t>(std::floor(data.X(a, i) / side));
    key.surface = data.y[i] == 0.0;
    const auto [it, inserted] = index.try_emplace(key, cells);
    if (inserted) ++cells;
    cell_of[static_cast<std::size_t>(i)] = it->second;
  }
  ObservationBins out;
  out.before = n;
  TrainingData& b = out.data;
  b.dim = d;
  b.X = Eigen::MatrixXd::Zero(d, cells);
  b.y = Eigen::VectorXd::Zero(cells);
  Eigen::VectorXd weight = Eigen::VectorXd::Zero(cells);
  Eigen::VectorXi count = Eigen::VectorXi::Zero(cells);
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Index c = cell_of[static_cast<std::size_t>(i)];
    const double w = 1.0 / data.noise_var[i];
    b.X.col(c) += w * data.X.col(i);
    b.y[c] += w * data.y[i];
    weight[c] += w;
    ++count[c];
  }
  for (Eigen::Index c = 0; c < cells; ++c) {
    b.X.col(c) /= weight[c];
    b.y[c] /= weight[c];
  }
  b.noise_var = weight.cwiseInverse();
  b.grad_X = data.grad_X;
  b.grad = data.grad;
  b.grad_noise_var = data.grad_noise_var;
  out.largest = cells > 0 ? count.maxCoeff() : 0;
  return out;
}

}  // namespace gpis::gp
