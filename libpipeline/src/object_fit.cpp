#include "gpis/pipeline/object_fit.h"

#include <chrono>
#include <cmath>

#include "gpis/error.h"
#include "gpis/gp/csv_reader.h"
#include "gpis/gp/hyperparameter_optimizer.h"
#include "gpis/grasp/grasp.h"
#include "gpis/inputs/objects.h"
#include "gpis/inputs/tsdf.h"

namespace gpis::pipeline {

FittedObject fit_object(const ObjectSource& source, const FitSettings& settings) {
  const auto t0 = std::chrono::steady_clock::now();
  FittedObject fo;
  gp::TrainingData data;
  if (!source.csv.empty()) {
    if (!source.bundled.empty()) throw usage_error("give --object or --data, not both");
    data = gp::read_training_csv(source.csv);
    fo.name = source.csv;
    const Eigen::MatrixXd& X = data.X;
    fo.workspace.lower = X.rowwise().minCoeff();
    fo.workspace.upper = X.rowwise().maxCoeff();
    try {
      fo.workspace.validate();
    } catch (const Error&) {
      throw input_error(source.csv + ": the observations do not span a box (the workspace is their bounding box)");
    }
    // Centre: the bounding box of the observed points inside (f < 0), else the workspace's centre.
    Eigen::VectorXd lo = fo.workspace.upper, hi = fo.workspace.lower;
    bool any = false;
    for (Eigen::Index k = 0; k < X.cols(); ++k)
      if (data.y[k] < 0) {
        lo = lo.cwiseMin(X.col(k));
        hi = hi.cwiseMax(X.col(k));
        any = true;
      }
    fo.center = any ? Eigen::VectorXd(0.5 * (lo + hi)) : Eigen::VectorXd(0.5 * (fo.workspace.lower + fo.workspace.upper));
    fo.spacing = (fo.workspace.upper - fo.workspace.lower).maxCoeff() / 24.0;
  } else {
    const std::string name = source.bundled.empty() ? "marker" : source.bundled;
    const auto& info = inputs::find_object(name);
    inputs::TsdfOptions tsdf;
    tsdf.seed = settings.seed;
    tsdf.occlude = true;
    // 3-D: 12 nodes per axis. At the 2-D default's 25 the occluded sphere gives ~14,000
    // observations, and the dense fit of `gpis grasp --object sphere` had not finished in 6 min.
    if (info.dim == 3) tsdf.resolution = 12;
    const auto rendering = inputs::render_tsdf_full(name, tsdf);
    data = rendering.data;
    fo.name = name;
    fo.workspace.lower = info.workspace_lower;
    fo.workspace.upper = info.workspace_upper;
    fo.center = info.center;
    fo.spacing = rendering.spacing;
  }
  gp::GpOptions options;
  options.solver = settings.solver;
  fo.gp = std::make_unique<gp::GaussianProcess>(gp::Kernel::Create("se", data.dim), data, options);
  Eigen::VectorXd theta = fo.gp->log_params();
  for (int p = 1; p < theta.size(); ++p) theta[p] = std::log(2.0 * fo.spacing);
  fo.gp->set_log_params(theta);
  gp::OptimizerOptions opt;
  opt.restarts = settings.restarts;
  opt.seed = settings.seed;
  opt.threads = settings.threads;
  (void)gp::optimize_hyperparameters(*fo.gp, opt);
  if (!fo.gp->fitted()) fo.gp->fit();
  fo.fit_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return fo;
}

double default_patch_radius(const grasp::Workspace& workspace) {
  return 0.01 * (workspace.upper - workspace.lower).maxCoeff();
}

grasp::GraspSpec default_grasp(const FittedObject& object, double friction, double patch_radius) {
  const int d = object.workspace.dim();
  if (d == 3) {
    // One parallel jaw along x through the centre, opened across the workspace, soft fingers.
    if (patch_radius < 0.0) patch_radius = default_patch_radius(object.workspace);
    grasp::ParallelJaw jaw;
    jaw.center = object.center;
    jaw.axis = Eigen::Vector3d::UnitX();
    jaw.width = object.workspace.upper[0] - object.workspace.lower[0];
    return grasp::parallel_jaw_grasp(object.workspace, jaw, friction, grasp::soft_finger_torsion(friction, patch_radius),
                                     "default grasp");
  }
  // 2-D: one antipodal pair along x.
  grasp::GraspSpec spec;
  spec.friction = friction;
  spec.workspace = object.workspace;
  Eigen::VectorXd a = object.center, b = object.center, dir = Eigen::VectorXd::Zero(d);
  a[0] = object.workspace.lower[0];
  b[0] = object.workspace.upper[0];
  dir[0] = 1.0;
  spec.lines.push_back({a, dir});
  spec.lines.push_back({b, -dir});
  spec.validate("default grasp");
  return spec;
}

}  // namespace gpis::pipeline
