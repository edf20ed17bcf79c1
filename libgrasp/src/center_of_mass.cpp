#include "gpis/grasp/center_of_mass.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "gpis/error.h"
#include "gpis/grasp/mvn_cdf.h"

namespace gpis::grasp {

Eigen::Index com_chunk(Eigen::Index observations) {
  constexpr Eigen::Index kBudget = Eigen::Index{1} << 22;  // doubles per cross-covariance block (32 MB)
  return std::max<Eigen::Index>(256, kBudget / std::max<Eigen::Index>(observations, 1));
}

WorkspaceGrid workspace_grid(const Workspace& workspace, const Eigen::VectorXi& counts, GridPoints points) {
  workspace.validate();
  const int dim = workspace.dim();
  if (counts.size() != dim)
    throw usage_error("centre of mass: " + std::to_string(counts.size()) + " per-axis resolutions for a " +
                      std::to_string(dim) + "-D workspace");
  const int smallest = points == GridPoints::Nodes ? 2 : 1;
  double count = 1.0;
  for (int i = 0; i < dim; ++i) {
    if (counts(i) < smallest)
      throw usage_error("centre of mass: resolution must be >= " + std::to_string(smallest) + " on every axis (axis " +
                        std::to_string(i) + ": " + std::to_string(counts(i)) + ")");
    count *= counts(i);
  }
  if (count > 1e8) throw usage_error("centre of mass: the resolution gives more than 10^8 cells");
  const Eigen::Index n = static_cast<Eigen::Index>(count);
  const Eigen::ArrayXd divisions = counts.cast<double>().array() - (points == GridPoints::Nodes ? 1.0 : 0.0);
  const Eigen::ArrayXd h = (workspace.upper - workspace.lower).array() / divisions;
  const double offset = points == GridPoints::Nodes ? 0.0 : 0.5;
  WorkspaceGrid grid;
  grid.points.resize(dim, n);
  for (Eigen::Index c = 0; c < n; ++c) {
    Eigen::Index rest = c;
    for (int i = 0; i < dim; ++i) {
      const Eigen::Index idx = rest % counts(i);
      rest /= counts(i);
      grid.points(i, c) = workspace.lower(i) + (static_cast<double>(idx) + offset) * h(i);
    }
  }
  grid.cell_measure = h.prod();
  return grid;
}

Eigen::MatrixXd workspace_cells(const Workspace& workspace, int resolution) {
  if (resolution < 1) throw usage_error("centre of mass: resolution must be >= 1");
  return workspace_grid(workspace, Eigen::VectorXi::Constant(workspace.dim(), resolution)).points;
}

FieldCenterOfMass center_of_mass_from_field(const Eigen::MatrixXd& cells, const Eigen::VectorXd& mean,
                                       const Eigen::VectorXd& variance, double cell_measure) {
  const Eigen::Index n = cells.cols();
  if (n == 0 || mean.size() != n || variance.size() != n)
    throw usage_error("centre of mass: need one mean and one variance per cell");
  if (!cells.allFinite() || !mean.allFinite() || !variance.allFinite())
    throw usage_error("centre of mass: cells, mean or variance not finite");
  if ((variance.array() < 0.0).any()) throw usage_error("centre of mass: negative variance");
  if (!(cell_measure > 0.0) || !std::isfinite(cell_measure))
    throw usage_error("centre of mass: cell measure must be positive");
  FieldCenterOfMass out;
  out.cells = cells;
  out.inside_probability.resize(n);
  for (Eigen::Index c = 0; c < n; ++c) {
    const double s2 = variance(c);
    if (s2 > 0.0) {
      out.inside_probability(c) = normal_cdf(-mean(c) / std::sqrt(s2));  // eq. 14: P(f < 0)
    } else {
      out.inside_probability(c) = mean(c) < 0.0 ? 1.0 : 0.0;
      ++out.zero_variance_cells;
    }
  }
  const double total = out.inside_probability.sum();
  out.expected_size = total * cell_measure;
  if (!(total > 0.0)) {
    out.degenerate = true;
    out.mean = Eigen::VectorXd::Constant(cells.rows(), std::numeric_limits<double>::quiet_NaN());
    return out;
  }
  out.mean = cells * out.inside_probability / total;
  return out;
}

FieldCenterOfMass expected_center_of_mass(const gp::GaussianProcess& gp, const Workspace& workspace,
                                     const CenterOfMassOptions& options) {
  if (options.chunk < 0) throw usage_error("centre of mass: chunk must be >= 0 (0: automatic)");
  if (workspace.dim() != gp.data().dim)
    throw usage_error("centre of mass: workspace and GP dimensions differ");
  if (options.resolution_per_axis.size() == 0 && options.resolution < 1)
    throw usage_error("centre of mass: resolution must be >= 1");
  const Eigen::VectorXi counts = options.resolution_per_axis.size() > 0
                                     ? options.resolution_per_axis
                                     : Eigen::VectorXi::Constant(workspace.dim(), options.resolution);
  const WorkspaceGrid grid = workspace_grid(workspace, counts, options.points);
  const Eigen::MatrixXd& cells = grid.points;
  const Eigen::Index n = cells.cols();
  const Eigen::Index chunk = options.chunk > 0 ? options.chunk : com_chunk(gp.data().num_observations());
  Eigen::VectorXd mean(n), variance(n);
  for (Eigen::Index start = 0; start < n; start += chunk) {
    const Eigen::Index B = std::min(chunk, n - start);
    const Eigen::MatrixXd Q = cells.middleCols(start, B);
    if (gp.data().num_gradients() == 0) {
      // Fast path, values only: the kernel's vectorised Gram matrix is the exact
      // cross-covariance (eq. 3-4), and the back end gives the posterior variance.
      Eigen::MatrixXd C;
      gp.kernel().gram(gp.data().X, Q, C);
      mean.segment(start, B) = C.transpose() * gp.alpha() + gp.prior_mean_at(Q, false);
      const Eigen::MatrixXd prior =
          Eigen::RowVectorXd::Constant(B, gp.kernel().signal_variance());  // stationary: k(x, x)
      const Eigen::MatrixXd post = gp.solver().predictive_covariance_blocks(C, prior, 1);
      variance.segment(start, B) = post.row(0).transpose().cwiseMax(0.0);
    } else {
      const gp::Prediction p = gp.predict(Q, false);
      mean.segment(start, B) = p.mean;
      variance.segment(start, B) = p.variance;
    }
  }
  FieldCenterOfMass out = center_of_mass_from_field(cells, mean, variance, grid.cell_measure);
  out.resolution = counts(0);
  out.resolution_per_axis = counts;
  return out;
}

}  // namespace gpis::grasp
