#pragma once
// The zero level set of a 3-D grid of values as a closed triangle mesh, by
// marching tetrahedra: each grid cube is split into the six tetrahedra of the
// Kuhn (Freudenthal) triangulation around its main diagonal, which match on
// shared faces, so the surface has no cracks; each tetrahedron with a sign
// change gives one triangle (one node on the other side) or two (two and
// two). Vertices sit on grid edges at the linear interpolation of the values
// and are shared between neighbouring cells, so a level set that stays inside
// the grid gives a closed mesh. "Inside" is value < level; faces wind so their
// normals point towards larger values (outward for a signed distance).
#include "gpis/inputs/grid_io.h"
#include "gpis/inputs/mesh.h"

namespace gpis::inputs {

TriangleMesh marching_tetrahedra(const Grid& grid, double level = 0.0);

}  // namespace gpis::inputs
