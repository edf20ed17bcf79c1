#pragma once
// Stage 1 of the job: a GPIS fitted to one object, a bundled one (an occluded TSDF view, as
// `gpis demo` renders it) or a training CSV, with the workspace and the default grasp.
#include <cstdint>
#include <memory>
#include <string>

#include "gpis/gp/gaussian_process.h"
#include "gpis/grasp/grasp_file.h"

namespace gpis::pipeline {

// Exactly one of the two is set.
struct ObjectSource {
  std::string bundled;  // a name from `gpis objects`
  std::string csv;      // a training CSV (workspace: the observations' bounding box)
  const std::string& label() const { return csv.empty() ? bundled : csv; }
};

struct FitSettings {
  std::uint64_t seed = 1;  // the rendering and the optimiser's random starts
  int restarts = 1;        // random starts besides the initial guess
  int threads = 0;         // optimiser threads (0: all cores); results do not depend on it
  solvers::SolverOptions solver;  // the training back end (default dense)
};

struct FittedObject {
  std::string name;  // object name or CSV path
  std::unique_ptr<gp::GaussianProcess> gp;
  grasp::Workspace workspace;
  Eigen::VectorXd center;  // a point inside the object's bounding box
  double spacing = 1.0;
  double fit_seconds = 0.0;
};

// SE kernel, length scales started at 2 grid cells, multi-start LML. Throws gpis::Error
// (Input for a bad file or unknown name, Numerical for a fit that fails).
FittedObject fit_object(const ObjectSource& source, const FitSettings& settings);

// 2-D: antipodal lines through the object's centre from outside, along x. 3-D: one parallel jaw
// along x through the centre, opened across the workspace, with soft fingers of patch radius
// `patch_radius` (< 0: default_patch_radius), gamma = (2/3) tau a (grasp.h). Two point contacts
// cannot resist a torque about the axis through them; the four-contact form (two antipodal
// pairs) stays available through a grasp file.
grasp::GraspSpec default_grasp(const FittedObject& object, double friction, double patch_radius = -1.0);

// 1% of the workspace's largest extent (1 cm for the bundled 1 m workspaces).
double default_patch_radius(const grasp::Workspace& workspace);

}  // namespace gpis::pipeline
