#pragma once
// Triangle meshes (OBJ, STL ascii/binary, PLY with faces): readers, writers,
// area-weighted surface sampling with normals, and exact signed distance as
// ground truth.
//
// Readers (pure functions over the file's bytes, like the cloud parsers):
//  OBJ  "v x y z" and "f a b c ..." (indices from 1, negative = relative,
//       "a/t/n" forms); polygons are split into fans; other lines skipped.
//  STL  binary (80-byte header, count, 50 bytes per triangle) or ascii
//       ("solid ... facet normal ... outer loop vertex x y z ... endsolid");
//       identical corner coordinates are merged into one vertex so that
//       closedness can be checked.
//  PLY  element vertex (x, y, z) and element face (list vertex_indices).
// Errors are gpis::Error (Input) "file:line: ..." or "file: byte N: ...".
//
// Signed distance (negative inside, as the bundled objects' f): the distance
// to the nearest triangle (closest point on a triangle, Ericson's Voronoi-region
// method), its sign from the generalised winding number (Jacobson et al. 2013:
// w(p) = sum of the triangles' solid angles / 4 pi, Van Oosterom-Strackee
// formula; |w| > 1/2 is inside). It needs a closed mesh: every edge shared by
// exactly two faces; otherwise "mesh is not closed: signed distance needs a
// closed mesh (N boundary edges)". Cost O(faces) per query point.
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <string_view>

#include "gpis/inputs/grid_io.h"
#include "gpis/inputs/point_cloud.h"

namespace gpis::inputs {

struct TriangleMesh {
  Eigen::MatrixXd vertices;  // 3 x nv
  Eigen::MatrixXi faces;     // 3 x nf, vertex indices from 0, counter-clockwise seen from outside
  // Optional per-vertex scalar (empty, or one per vertex), e.g. the posterior sigma of
  // zero_level_mesh(). PLY writes it as the vertex property 'quality' (MeshLab's vertex quality:
  // Render > Color > Per Vertex after Filters > Quality Measure and Computations > Colorize by
  // vertex quality); OBJ and STL have no place for it and drop it. Readers leave it empty.
  Eigen::VectorXd quality;
  Eigen::Index num_vertices() const { return vertices.cols(); }
  Eigen::Index num_faces() const { return faces.cols(); }
  // Indices in range, coordinates and quality finite, quality empty or one per vertex; throws
  // Input naming `source`.
  void validate(const std::string& source = "mesh") const;
};

enum class MeshFormat { Obj, Stl, Ply };
MeshFormat mesh_format_from_path(const std::string& path);  // .obj .stl .ply; Usage otherwise

TriangleMesh parse_obj_mesh(std::string_view bytes, const std::string& source);
TriangleMesh parse_stl_mesh(std::string_view bytes, const std::string& source);
TriangleMesh parse_ply_mesh(std::string_view bytes, const std::string& source);
TriangleMesh read_mesh(const std::string& path);

std::string obj_mesh_bytes(const TriangleMesh& mesh);
std::string stl_mesh_bytes(const TriangleMesh& mesh, bool binary = true);  // float32, as STL stores
std::string ply_mesh_bytes(const TriangleMesh& mesh, BinaryEncoding encoding = BinaryEncoding::LittleEndian);
void write_mesh(const std::string& path, const TriangleMesh& mesh);  // format by extension, atomically

// Edges used by one face only, edges used by more than two, and edges whose two
// faces traverse them in the same direction (inconsistent orientation).
struct MeshTopology {
  Eigen::Index edges = 0, boundary_edges = 0, non_manifold_edges = 0, misoriented_edges = 0;
  bool closed() const { return boundary_edges == 0 && non_manifold_edges == 0; }
};
MeshTopology mesh_topology(const TriangleMesh& mesh);
// Throws gpis::Error (Input) "mesh is not closed: ..." when !closed(), and
// "... not consistently oriented ..." when misoriented_edges > 0.
void require_closed(const TriangleMesh& mesh, const std::string& source = "mesh");

double mesh_area(const TriangleMesh& mesh);
double mesh_volume(const TriangleMesh& mesh);  // signed: > 0 when the faces wind outward

// Area-weighted uniform samples of the surface with the faces' unit normals
// (turned outward when the mesh's signed volume is negative). Deterministic for a seed.
PointCloud sample_mesh_surface(const TriangleMesh& mesh, Eigen::Index count, std::uint64_t seed = 1);

// Exact signed distance at each column of points (3 x q); requires a closed mesh.
Eigen::VectorXd mesh_signed_distance(const TriangleMesh& mesh, const Eigen::MatrixXd& points);
// Generalised winding number at each point (1 inside, 0 outside a closed, outward mesh).
Eigen::VectorXd winding_number(const TriangleMesh& mesh, const Eigen::MatrixXd& points);
// Signed distance at the nodes of a grid spanning [lower, upper] (resolution nodes per axis).
Grid mesh_sdf_grid(const TriangleMesh& mesh, const Eigen::Vector3d& lower, const Eigen::Vector3d& upper,
                   int resolution);

}  // namespace gpis::inputs
