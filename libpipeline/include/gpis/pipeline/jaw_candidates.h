#pragma once
// Parallel-jaw candidates on a fitted 3-D object (issue 17, part 3): the posterior mean mu on a
// regular grid over the workspace, its zero level set meshed by marching tetrahedra
// (libinputs), area-weighted surface samples of that mesh (seeded), and libgrasp's antipodal
// sampler on them (mean normals from the GP, the opposite line cast on mu).
#include <cstdint>

#include "gpis/grasp/antipodal_sampler.h"
#include "gpis/inputs/mesh.h"
#include "gpis/pipeline/object_fit.h"

namespace gpis::pipeline {

struct JawCandidateOptions {
  grasp::AntipodalOptions sampler;  // count, max_width (0: half the workspace's largest extent), ...
  int mesh_resolution = 30;         // grid nodes per axis for the mean's level set (4..120)
  Eigen::Index surface_samples = 4000;
};

struct JawCandidates {
  inputs::TriangleMesh mesh;     // the mean's zero level set
  grasp::AntipodalResult result;
};

// The mesh of mu = 0 on a resolution^3 grid spanning the workspace.
inputs::TriangleMesh mean_surface_mesh(const gp::GaussianProcess& gp, const grasp::Workspace& workspace,
                                       int resolution);

// Throws Usage for a 2-D object or bad options; an empty result (no pairs) is not an error.
JawCandidates jaw_candidates(const FittedObject& object, const JawCandidateOptions& options);

}  // namespace gpis::pipeline
