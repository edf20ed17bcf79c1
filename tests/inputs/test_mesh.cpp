// Triangle meshes: OBJ / STL / PLY round trips, malformed fixtures, topology,
// area-weighted sampling, exact signed distance (against closed forms), and
// marching tetrahedra (closed output, vertices on the level set).
#include <catch2/catch.hpp>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <random>
#include <string>
#include <unistd.h>

#include "gpis/error.h"
#include "cli/cli_runner.h"
#include "gpis/inputs/marching.h"
#include "gpis/inputs/mesh.h"
#include "gpis/inputs/objects.h"

using namespace gpis::inputs;
namespace fs = std::filesystem;

using gpis::cli_test::TempDir;

namespace {

// The axis-aligned box [lo, hi]^3 as 12 triangles, each wound so that its
// normal points away from the centre (outward: the box is convex).
TriangleMesh box_mesh(double lo, double hi) {
  TriangleMesh m;
  m.vertices.resize(3, 8);
  for (int c = 0; c < 8; ++c) m.vertices.col(c) << ((c & 1) ? hi : lo), ((c & 2) ? hi : lo), ((c & 4) ? hi : lo);
  // Each face: the corners with bit `axis` equal to `side`, in cyclic order.
  m.faces.resize(3, 12);
  Eigen::Index f = 0;
  const Eigen::Vector3d centre = Eigen::Vector3d::Constant(0.5 * (lo + hi));
  for (int axis = 0; axis < 3; ++axis) {
    const int u = 1 << ((axis + 1) % 3), v = 1 << ((axis + 2) % 3);
    for (int side = 0; side < 2; ++side) {
      const int base = side << axis;
      const int quad[4] = {base, base | u, base | u | v, base | v};
      for (int t = 0; t < 2; ++t) {
        int tri[3] = {quad[0], quad[1 + t], quad[2 + t]};
        const Eigen::Vector3d a = m.vertices.col(tri[0]), b = m.vertices.col(tri[1]), c = m.vertices.col(tri[2]);
        if ((b - a).cross(c - a).dot((a + b + c) / 3.0 - centre) < 0.0) std::swap(tri[1], tri[2]);
        for (int k = 0; k < 3; ++k) m.faces(k, f) = tri[k];
        ++f;
      }
    }
  }
  return m;
}

// Same triangles (corner coordinates face by face), whatever the vertex numbering.
bool same_triangles(const TriangleMesh& a, const TriangleMesh& b) {
  if (a.num_faces() != b.num_faces()) return false;
  for (Eigen::Index f = 0; f < a.num_faces(); ++f) {
    for (int k = 0; k < 3; ++k) {
      if (a.vertices.col(a.faces(k, f)) != b.vertices.col(b.faces(k, f))) return false;
    }
  }
  return true;
}

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const gpis::Error& e) {
    return e.what();
  }
  return "(no error)";
}

}  // namespace

TEST_CASE("box mesh: closed, outward, area and volume", "[inputs][mesh]") {
  const TriangleMesh box = box_mesh(0.0, 2.0);
  const MeshTopology t = mesh_topology(box);
  CHECK(t.closed());
  CHECK(t.edges == 18);
  CHECK(t.misoriented_edges == 0);
  CHECK(mesh_area(box) == Approx(24.0));
  CHECK(mesh_volume(box) == Approx(8.0));  // positive: faces wind outward
}

TEST_CASE("every mesh writer's file reads back to the same mesh", "[inputs][mesh]") {
  TempDir dir;
  const TriangleMesh box = box_mesh(-0.5, 1.25);  // float-exact coordinates
  for (const char* name : {"m.obj", "m.stl", "m.ply"}) {
    INFO(name);
    write_mesh(dir.file(name), box);
    const TriangleMesh back = read_mesh(dir.file(name));
    CHECK(same_triangles(back, box));  // STL numbers the welded corners in first-seen order
    CHECK(back.num_vertices() == 8);
  }
  const std::string ascii_stl = stl_mesh_bytes(box, false);
  const TriangleMesh a = parse_stl_mesh(ascii_stl, "a.stl");
  CHECK(same_triangles(a, box));
  for (const auto enc : {BinaryEncoding::Ascii, BinaryEncoding::BigEndian}) {
    const TriangleMesh p = parse_ply_mesh(ply_mesh_bytes(box, enc), "p.ply");
    CHECK(p.vertices == box.vertices);
    CHECK(p.faces == box.faces);
  }
  // OBJ quads, negative indices and v/t/n forms.
  const TriangleMesh q = parse_obj_mesh("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nf 1/1/1 2//1 -2 -1\n", "q.obj");
  REQUIRE(q.num_faces() == 2);
  CHECK(q.faces.col(1) == Eigen::Vector3i(0, 2, 3));
}

TEST_CASE("a per-vertex quality goes to PLY as the property 'quality', readers skip it, bad sizes are refused",
          "[inputs][mesh]") {
  TriangleMesh box = box_mesh(-0.5, 1.25);
  box.quality = Eigen::VectorXd::LinSpaced(box.num_vertices(), 0.25, 2.0);  // float-exact values
  for (const auto enc : {BinaryEncoding::Ascii, BinaryEncoding::LittleEndian, BinaryEncoding::BigEndian}) {
    const std::string bytes = ply_mesh_bytes(box, enc);
    const auto header = bytes.substr(0, bytes.find("end_header"));
    CHECK(header.find("property float z\nproperty float quality\nelement face") != std::string::npos);
    const TriangleMesh back = parse_ply_mesh(bytes, "q.ply");
    CHECK(back.vertices == box.vertices);
    CHECK(back.faces == box.faces);
    CHECK(back.quality.size() == 0);
  }
  // Ascii: each vertex line ends with its quality.
  const std::string ascii = ply_mesh_bytes(box, BinaryEncoding::Ascii);
  const auto body = ascii.substr(ascii.find("end_header\n") + 11);
  CHECK(body.substr(0, body.find('\n')) == "-0.5 -0.5 -0.5 0.25");
  // OBJ and STL drop it; a mesh without quality writes no such property.
  CHECK(obj_mesh_bytes(box).find("quality") == std::string::npos);
  CHECK(ply_mesh_bytes(box_mesh(0.0, 1.0)).find("quality") == std::string::npos);
  TriangleMesh bad = box;
  bad.quality.resize(3);
  CHECK_THROWS_WITH(bad.validate("m"), Catch::Contains("quality has 3 values for 8 vertices"));
  bad.quality = box.quality;
  bad.quality[2] = std::nan("");
  CHECK_THROWS_WITH(ply_mesh_bytes(bad), Catch::Contains("vertex 2: non-finite quality"));
}

TEST_CASE("malformed mesh files are rejected with the file and line or byte", "[inputs][mesh]") {
  const TriangleMesh box = box_mesh(0.0, 1.0);
  const std::string stl = stl_mesh_bytes(box, true);
  const std::string ply = ply_mesh_bytes(box, BinaryEncoding::LittleEndian);
  struct Fixture {
    const char* what;
    std::function<void()> parse;
    std::vector<std::string> expect;
  };
  const std::vector<Fixture> fixtures = {
      {"OBJ index out of range", [] { parse_obj_mesh("v 0 0 0\nv 1 0 0\nf 1 2 3\n", "m.obj"); }, {"m.obj:3:", "refers to no vertex"}},
      {"OBJ non-finite", [] { parse_obj_mesh("v 0 nan 0\n", "m.obj"); }, {"m.obj:1:", "non-finite"}},
      {"OBJ short face", [] { parse_obj_mesh("v 0 0 0\nv 1 0 0\nf 1 2\n", "m.obj"); }, {"m.obj:3:", "at least 3"}},
      {"OBJ no faces", [] { parse_obj_mesh("v 0 0 0\n", "m.obj"); }, {"m.obj", "no faces"}},
      {"STL truncated", [&] { parse_stl_mesh(stl.substr(0, stl.size() - 10), "m.stl"); }, {"m.stl: byte 80", "declares 12 triangles"}},
      {"STL too short", [] { parse_stl_mesh(std::string(40, 'x'), "m.stl"); }, {"m.stl: byte 40", "truncated binary STL"}},
      {"STL ascii facet of 2", [] { parse_stl_mesh("solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nendloop\nendfacet\nendsolid\n", "a.stl"); },
       {"a.stl:7:", "facet with 2 vertices"}},
      {"STL ascii truncated", [] { parse_stl_mesh("solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n", "a.stl"); }, {"a.stl:4:", "inside a facet"}},
      {"PLY face index out of range", [&] {
         std::string b = ply_mesh_bytes(box, BinaryEncoding::Ascii);
         b.replace(b.rfind("3 0 "), 4, "3 9 ");
         parse_ply_mesh(b, "m.ply");
       }, {"m.ply", "vertex index 9 out of range"}},
      {"PLY truncated faces", [&] { parse_ply_mesh(ply.substr(0, ply.size() - 3), "m.ply"); }, {"m.ply: byte", "truncated binary PLY", "face 11"}},
      {"PLY without faces", [] { parse_ply_mesh("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n", "m.ply"); },
       {"m.ply", "no 'face' element"}},
  };
  for (const auto& f : fixtures) {
    INFO(f.what);
    const std::string message = message_of(f.parse);
    INFO(message);
    for (const auto& e : f.expect) CHECK(message.find(e) != std::string::npos);
  }
  // An open mesh (one face removed): signed distance says why it cannot.
  TriangleMesh open = box;
  open.faces.conservativeResize(3, 11);
  const std::string message = message_of([&] { mesh_signed_distance(open, Eigen::MatrixXd::Zero(3, 1)); });
  CHECK(message.find("mesh is not closed: signed distance needs a closed mesh (3 boundary edges)") != std::string::npos);
  TriangleMesh flipped = box;
  std::swap(flipped.faces(1, 0), flipped.faces(2, 0));
  CHECK(message_of([&] { mesh_signed_distance(flipped, Eigen::MatrixXd::Zero(3, 1)); }).find("not consistently oriented") != std::string::npos);
}

TEST_CASE("mesh signed distance of a box matches the closed form", "[inputs][mesh]") {
  const TriangleMesh box = box_mesh(0.0, 1.0);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-0.5, 1.5);
  Eigen::MatrixXd P(3, 500);
  for (Eigen::Index j = 0; j < P.cols(); ++j) P.col(j) << u(rng), u(rng), u(rng);
  const Eigen::VectorXd d = mesh_signed_distance(box, P);
  for (Eigen::Index j = 0; j < P.cols(); ++j) {
    // Box SDF: |max(q, 0)| + min(max q_i, 0), q = |p - c| - h.
    const Eigen::Vector3d q = (P.col(j).array() - 0.5).abs() - 0.5;
    const double exact = q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
    CHECK(d(j) == Approx(exact).margin(1e-12));
  }
  // Reversing every face flips the winding number's sign but not the SDF.
  TriangleMesh inverted = box;
  inverted.faces.row(1).swap(inverted.faces.row(2));
  CHECK((mesh_signed_distance(inverted, P) - d).cwiseAbs().maxCoeff() < 1e-12);
}

TEST_CASE("area-weighted sampling is uniform over the surface and seeded", "[inputs][mesh]") {
  // Box [0,1] x [0,1] x [0,1] scaled so one face pair is 4x the others' area:
  // use a 1 x 1 x 4 box; the two 1x1 caps hold 2/18 of the area.
  TriangleMesh box = box_mesh(0.0, 1.0);
  box.vertices.row(2) *= 4.0;
  const Eigen::Index n = 18000;
  const PointCloud s = sample_mesh_surface(box, n, 9);
  const PointCloud again = sample_mesh_surface(box, n, 9);
  CHECK(s.points == again.points);
  Eigen::Index on_caps = 0;
  for (Eigen::Index j = 0; j < n; ++j) {
    const Eigen::Vector3d p = s.points.col(j);
    const bool cap = p.z() < 1e-12 || p.z() > 4.0 - 1e-12;
    on_caps += cap;
    // Normals are the outward face normals.
    if (cap) CHECK(std::abs(s.normals(2, j)) == Approx(1.0));
  }
  // Binomial(n, 1/9): mean 2000, sd sqrt(n p (1-p)) = 42.2; 5 sd band.
  CHECK(std::abs(static_cast<double>(on_caps) - 2000.0) <= 5 * 42.2);
}

TEST_CASE("marching tetrahedra on a sphere's SDF: closed, outward, vertices on the sphere", "[inputs][mesh][marching]") {
  const int res = 24;
  Grid g = make_grid(Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones(), res);
  const Eigen::Vector3d c(0.5, 0.5, 0.5);
  const double r = 0.3;
  const Eigen::MatrixXd P = g.points();
  for (Eigen::Index j = 0; j < P.cols(); ++j) g.values(j) = (P.col(j) - c).norm() - r;
  const TriangleMesh m = marching_tetrahedra(g);
  const MeshTopology t = mesh_topology(m);
  CHECK(t.closed());
  CHECK(t.misoriented_edges == 0);
  CHECK(mesh_volume(m) > 0.0);  // outward
  // Linear interpolation along an edge of length <= h sqrt 3 of the exact SDF
  // (curvature 1/r) misplaces a vertex by at most ~ (h sqrt 3)^2 / (8 r).
  const double h = 1.0 / (res - 1);
  const double bound = 3.0 * h * h / (8.0 * r);
  double worst = 0.0;
  for (Eigen::Index v = 0; v < m.num_vertices(); ++v) worst = std::max(worst, std::abs((m.vertices.col(v) - c).norm() - r));
  INFO("worst " << worst << " bound " << bound);
  CHECK(worst <= bound);
  // Volume close to the sphere's (inscribed polyhedron, error O(h^2)).
  CHECK(mesh_volume(m) == Approx(4.0 / 3.0 * M_PI * r * r * r).epsilon(0.03));
  // And its exact SDF is close to the sphere's.
  const Eigen::MatrixXd probes = (Eigen::MatrixXd(3, 3) << 0.5, 0.1, 0.9, 0.5, 0.5, 0.2, 0.5, 0.5, 0.95).finished();
  const Eigen::VectorXd d = mesh_signed_distance(m, probes);
  for (Eigen::Index j = 0; j < 3; ++j) CHECK(d(j) == Approx((probes.col(j) - c).norm() - r).margin(bound));
}
