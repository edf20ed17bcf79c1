// Marching tetrahedra over a 3-D grid (marching.h).
#include "gpis/inputs/marching.h"

#include <Eigen/Geometry>

#include <array>
#include <cmath>
#include <unordered_map>
#include <vector>

#include "gpis/error.h"

namespace gpis::inputs {

TriangleMesh marching_tetrahedra(const Grid& grid, double level) {
  grid.validate("marching_tetrahedra");
  if (grid.dim != 3) throw usage_error("marching_tetrahedra: a 3-D grid is needed (this one is " + std::to_string(grid.dim) + "-D)");
  if (!std::isfinite(level)) throw usage_error("marching_tetrahedra: level must be finite");
  const Eigen::Index nx = grid.size(0), ny = grid.size(1), nz = grid.size(2);
  auto node = [&](Eigen::Index i, Eigen::Index j, Eigen::Index k) { return i + nx * (j + ny * k); };
  // The six Kuhn tetrahedra of a cube: corners 0 -> e_a -> e_a + e_b -> 7 for
  // each ordering (a, b, c) of the axes; corner bits are (x, y, z) = (1, 2, 4).
  static const int axis_orders[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  std::vector<double> xyz;
  std::vector<int> tris;
  std::unordered_map<std::uint64_t, int> edge_vertex;
  const auto total = static_cast<std::uint64_t>(grid.values.size());
  auto vertex_on = [&](Eigen::Index a, Eigen::Index b) {
    const Eigen::Index lo = std::min(a, b), hi = std::max(a, b);
    const std::uint64_t key = static_cast<std::uint64_t>(lo) * total + static_cast<std::uint64_t>(hi);
    const auto it = edge_vertex.find(key);
    if (it != edge_vertex.end()) return it->second;
    const double va = grid.values(lo), vb = grid.values(hi);
    const double t = (level - va) / (vb - va);  // va and vb are on opposite sides, so vb != va
    const Eigen::VectorXd p = grid.point(lo) + t * (grid.point(hi) - grid.point(lo));
    const int id = static_cast<int>(xyz.size() / 3);
    xyz.insert(xyz.end(), p.data(), p.data() + 3);
    edge_vertex.emplace(key, id);
    return id;
  };
  // Orientation: within a tetrahedron the linear interpolant's level set is a
  // plane with normal along its gradient, which points from the inside nodes to
  // the outside ones (`outward`). The triangle's own normal decides, unless it is
  // degenerate (a value equal to the level); then the edge midpoints decide,
  // whose triangle is never degenerate and separates the same nodes.
  auto emit = [&](Eigen::Index a0, Eigen::Index b0, Eigen::Index a1, Eigen::Index b1, Eigen::Index a2, Eigen::Index b2,
                  const Eigen::Vector3d& outward) {
    const int v0 = vertex_on(a0, b0), v1 = vertex_on(a1, b1), v2 = vertex_on(a2, b2);
    auto at = [&](int v) { return Eigen::Vector3d(xyz[3 * static_cast<std::size_t>(v)], xyz[3 * static_cast<std::size_t>(v) + 1], xyz[3 * static_cast<std::size_t>(v) + 2]); };
    Eigen::Vector3d n = (at(v1) - at(v0)).cross(at(v2) - at(v0));
    if (n.norm() <= 1e-12 * outward.squaredNorm()) {
      const Eigen::Vector3d m0 = 0.5 * (grid.point(a0) + grid.point(b0)), m1 = 0.5 * (grid.point(a1) + grid.point(b1)),
                            m2 = 0.5 * (grid.point(a2) + grid.point(b2));
      n = (m1 - m0).cross(m2 - m0);
    }
    if (n.dot(outward) >= 0.0) tris.insert(tris.end(), {v0, v1, v2});
    else tris.insert(tris.end(), {v0, v2, v1});
  };
  for (Eigen::Index k = 0; k + 1 < nz; ++k) {
    for (Eigen::Index j = 0; j + 1 < ny; ++j) {
      for (Eigen::Index i = 0; i + 1 < nx; ++i) {
        std::array<Eigen::Index, 8> corner{};
        bool any_in = false, any_out = false;
        for (int c = 0; c < 8; ++c) {
          corner[static_cast<std::size_t>(c)] = node(i + (c & 1), j + ((c >> 1) & 1), k + ((c >> 2) & 1));
          const bool in = grid.values(corner[static_cast<std::size_t>(c)]) < level;
          any_in = any_in || in;
          any_out = any_out || !in;
        }
        if (!any_in || !any_out) continue;
        for (const auto& order : axis_orders) {
          const int c1 = 1 << order[0], c2 = c1 | (1 << order[1]);
          const std::array<Eigen::Index, 4> t = {corner[0], corner[static_cast<std::size_t>(c1)], corner[static_cast<std::size_t>(c2)], corner[7]};
          std::array<Eigen::Index, 4> in{}, out{};
          int ni = 0, no = 0;
          for (const Eigen::Index n : t) {
            if (grid.values(n) < level) in[static_cast<std::size_t>(ni++)] = n;
            else out[static_cast<std::size_t>(no++)] = n;
          }
          if (ni == 0 || no == 0) continue;
          Eigen::Vector3d c_in = Eigen::Vector3d::Zero(), c_out = Eigen::Vector3d::Zero();
          for (int q = 0; q < ni; ++q) c_in += grid.point(in[static_cast<std::size_t>(q)]);
          for (int q = 0; q < no; ++q) c_out += grid.point(out[static_cast<std::size_t>(q)]);
          const Eigen::Vector3d outward = c_out / no - c_in / ni;
          if (ni == 1) {
            emit(in[0], out[0], in[0], out[1], in[0], out[2], outward);
          } else if (no == 1) {
            emit(out[0], in[0], out[0], in[1], out[0], in[2], outward);
          } else {  // two and two: the quad (a c, a d, b d, b c) as two triangles
            emit(in[0], out[0], in[0], out[1], in[1], out[1], outward);
            emit(in[0], out[0], in[1], out[1], in[1], out[0], outward);
          }
        }
      }
    }
  }
  TriangleMesh mesh;
  mesh.vertices = Eigen::Map<const Eigen::MatrixXd>(xyz.data(), 3, static_cast<Eigen::Index>(xyz.size() / 3));
  mesh.faces = Eigen::Map<const Eigen::MatrixXi>(tris.data(), 3, static_cast<Eigen::Index>(tris.size() / 3));
  return mesh;
}

}  // namespace gpis::inputs
