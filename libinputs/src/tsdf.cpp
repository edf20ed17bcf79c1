// Noisy TSDF grids of the bundled objects (tsdf.h).
#include "gpis/inputs/tsdf.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "gpis/error.h"
#include "shapes.h"

namespace gpis::inputs {
namespace {

void check(const TsdfOptions& o) {
  if (o.resolution < 2 || o.resolution > 1024) {
    throw usage_error("TSDF resolution " + std::to_string(o.resolution) + " (expected 2 ... 1024)");
  }
  if (!(o.truncation > 0.0)) throw usage_error("TSDF truncation must be > 0 grid cells (or infinity)");
  if (!(o.noise_std > 0.0) || !std::isfinite(o.noise_std)) {
    throw usage_error("TSDF noise_std must be a finite number > 0 (grid cells)");
  }
  if (o.thin_truncated_stride < 1) throw usage_error("thin_truncated_stride must be >= 1");
}

}  // namespace

Eigen::VectorXd default_view_position(const std::string& object) {
  const ObjectInfo& info = find_object(object);
  // 2-D: (13, -23) in the seed frame; 3-D: (0.5, -0.8, 1.1) m.
  return info.dim == 2 ? detail::default_camera_position(info, 1.0, 0.0)
                       : detail::default_camera_position(info, 0.8, 0.6);
}

TsdfRendering render_tsdf_full(const std::string& object, const TsdfOptions& options) {
  check(options);
  const detail::Shape& shape = detail::shape(object);
  const ObjectInfo& info = shape.info;
  TsdfRendering out;
  out.truth = make_grid(info.workspace_lower, info.workspace_upper, options.resolution);
  const double h = out.truth.spacing.maxCoeff();
  out.spacing = h;
  const double tau = options.truncation * h;  // world units
  const double sigma = options.noise_std * h;
  const Eigen::Index n = out.truth.num_cells();

  // Exact SDF at every node; the truncated TSDF is the truth.
  Eigen::VectorXd sdf(n);
  Eigen::MatrixXd grad(info.dim, n);
  detail::Vec3 g;
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::VectorXd p = out.truth.point(i);
    detail::Vec3 p3 = detail::Vec3::Zero();
    p3.head(info.dim) = p;
    sdf(i) = shape.sdf(p3, &g);
    grad.col(i) = g.head(info.dim);
    out.truth.values(i) = std::isinf(tau) ? sdf(i) : std::clamp(sdf(i), -tau, tau);
  }

  // One normal draw per node, in grid order (eq. 1: y_i = f(x_i) + eps_i).
  std::mt19937_64 rng(options.seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  out.noisy = out.truth;
  for (Eigen::Index i = 0; i < n; ++i) out.noisy.values(i) += sigma * normal(rng);

  // Visibility from the view (projective rule, see tsdf.h).
  out.observed.assign(static_cast<std::size_t>(n), true);
  if (options.occlude) {
    Eigen::VectorXd cam = options.view_position.size() ? options.view_position : default_view_position(object);
    if (cam.size() != info.dim || !cam.allFinite()) {
      throw usage_error("view position must have " + std::to_string(info.dim) + " finite coordinates");
    }
    detail::Vec3 o = detail::Vec3::Zero();
    o.head(info.dim) = cam;
    if (shape.sdf(o, nullptr) <= 0.0) throw input_error("the view position is inside the object '" + object + "'");
    const double eps = 1e-9 * detail::workspace_extent(info);
    const double depth_margin = std::isinf(tau) ? 0.0 : tau;
    for (Eigen::Index i = 0; i < n; ++i) {
      detail::Vec3 p3 = detail::Vec3::Zero();
      p3.head(info.dim) = out.truth.point(i);
      const detail::Vec3 ray = p3 - o;
      const double L = ray.norm();
      const double reach = L - depth_margin;
      if (reach <= 0.0 || L == 0.0) continue;
      const double hit = detail::sphere_trace(shape, o, ray / L, reach, eps);
      out.observed[static_cast<std::size_t>(i)] = !(hit < reach);
    }
  }

  // Selection: observed, then truncated nodes kept / thinned.
  std::vector<Eigen::Index> kept;
  out.selection.cells = n;
  for (Eigen::Index i = 0; i < n; ++i) {
    const bool truncated = std::abs(sdf(i)) >= tau;
    if (truncated) ++out.selection.truncated;
    if (!out.observed[static_cast<std::size_t>(i)]) continue;
    if (truncated) {
      if (!options.keep_truncated || !survives_thinning(out.truth.cell_index(i), options.thin_truncated_stride)) {
        continue;
      }
      ++out.selection.kept_truncated;
    }
    kept.push_back(i);
  }
  out.selection.kept = static_cast<Eigen::Index>(kept.size());
  if (kept.empty()) {
    throw input_error("render_tsdf(" + object + "): no node is left after occlusion and truncation (keep some)");
  }
  gp::TrainingData& d = out.data;
  d.dim = info.dim;
  d.X.resize(info.dim, out.selection.kept);
  d.y.resize(out.selection.kept);
  out.normals = Eigen::MatrixXd::Zero(info.dim, out.selection.kept);
  for (Eigen::Index j = 0; j < out.selection.kept; ++j) {
    const Eigen::Index i = kept[static_cast<std::size_t>(j)];
    d.X.col(j) = out.truth.point(i);
    d.y(j) = out.noisy.values(i);
    if (std::abs(sdf(i)) < tau) out.normals.col(j) = grad.col(i);
  }
  d.noise_var = Eigen::VectorXd::Constant(out.selection.kept, sigma * sigma);
  return out;
}

gp::TrainingData render_tsdf(const std::string& object, const TsdfOptions& options) {
  return render_tsdf_full(object, options).data;
}

Grid ground_truth_tsdf(const std::string& object, const TsdfOptions& options) {
  TsdfOptions o = options;
  o.occlude = false;
  return render_tsdf_full(object, o).truth;
}

}  // namespace gpis::inputs
