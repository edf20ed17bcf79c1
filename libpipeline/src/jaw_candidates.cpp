// Parallel-jaw candidates on a fitted 3-D object (see jaw_candidates.h).
#include "gpis/pipeline/jaw_candidates.h"

#include <string>

#include "gpis/error.h"
#include "gpis/inputs/grid_io.h"
#include "gpis/inputs/marching.h"

namespace gpis::pipeline {

inputs::TriangleMesh mean_surface_mesh(const gp::GaussianProcess& gp, const grasp::Workspace& workspace,
                                       int resolution) {
  if (workspace.dim() != 3) throw usage_error("mean surface mesh: 3-D only");
  if (resolution < 4 || resolution > 120) throw usage_error("mean surface mesh: resolution must be in 4..120");
  inputs::Grid grid = inputs::make_grid(workspace.lower, workspace.upper, resolution);
  grid.values = gp.predict_mean(grid.points());
  return inputs::marching_tetrahedra(grid, 0.0);
}

JawCandidates jaw_candidates(const FittedObject& object, const JawCandidateOptions& options) {
  if (object.workspace.dim() != 3) throw usage_error("parallel-jaw candidates: 3-D objects only");
  if (options.surface_samples < 1) throw usage_error("parallel-jaw candidates: surface samples must be >= 1");
  JawCandidates out;
  out.mesh = mean_surface_mesh(*object.gp, object.workspace, options.mesh_resolution);
  if (out.mesh.num_faces() == 0) return out;  // mu has no zero crossing on the grid: no candidates
  const auto cloud = inputs::sample_mesh_surface(out.mesh, options.surface_samples, options.sampler.seed);
  grasp::AntipodalOptions so = options.sampler;
  if (so.max_width == 0.0)  // not given
    so.max_width = 0.5 * (object.workspace.upper - object.workspace.lower).maxCoeff();
  out.result = grasp::antipodal_jaw_candidates(*object.gp, object.workspace, cloud.points, so);
  return out;
}

}  // namespace gpis::pipeline
