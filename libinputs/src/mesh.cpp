// Triangle meshes: OBJ / STL / PLY readers and writers, topology, surface
// sampling and exact signed distance (mesh.h).
#include "gpis/inputs/mesh.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <random>
#include <thread>
#include <utility>
#include <vector>

#include "byte_io.h"
#include "gpis/error.h"
#include "gpis/gp/atomic_file.h"
#include "ply_format.h"
#include "gpis/gp/read_file.h"

namespace gpis::inputs {
namespace {

constexpr double kPi = 3.14159265358979323846;
using Vec3 = Eigen::Vector3d;

bool has_suffix(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && detail::lower(s.substr(s.size() - suffix.size())) == suffix;
}

TriangleMesh from_lists(std::vector<double>&& xyz, std::vector<std::array<int, 3>>&& tris) {
  TriangleMesh m;
  m.vertices = Eigen::Map<const Eigen::MatrixXd>(xyz.data(), 3, static_cast<Eigen::Index>(xyz.size() / 3));
  m.faces.resize(3, static_cast<Eigen::Index>(tris.size()));
  for (std::size_t f = 0; f < tris.size(); ++f) {
    for (int k = 0; k < 3; ++k) m.faces(k, static_cast<Eigen::Index>(f)) = tris[f][static_cast<std::size_t>(k)];
  }
  return m;
}

// Closest point to p on triangle abc (Ericson, Real-Time Collision Detection 5.1.5).
Vec3 closest_on_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0.0 && d2 <= 0.0) return a;
  const Vec3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0.0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) return a + (d1 / (d1 - d3)) * ab;
  const Vec3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0.0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) return a + (d2 / (d2 - d6)) * ac;
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) return b + ((d4 - d3) / ((d4 - d3) + (d5 - d6))) * (c - b);
  const double denom = 1.0 / (va + vb + vc);
  return a + ab * (vb * denom) + ac * (vc * denom);
}

// Solid angle of triangle abc seen from p (Van Oosterom & Strackee 1983).
double solid_angle(const Vec3& p, const Vec3& A, const Vec3& B, const Vec3& C) {
  const Vec3 a = A - p, b = B - p, c = C - p;
  const double la = a.norm(), lb = b.norm(), lc = c.norm();
  const double num = a.dot(b.cross(c));
  const double den = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
  return 2.0 * std::atan2(num, den);
}

// Runs body(begin, end) over [0, n) in a few threads.
template <class Body>
void parallel_for(Eigen::Index n, Body body) {
  const unsigned hw = std::max(1u, std::thread::hardware_concurrency());
  const Eigen::Index threads = std::min<Eigen::Index>(static_cast<Eigen::Index>(hw), std::max<Eigen::Index>(1, n / 64));
  if (threads <= 1) {
    body(Eigen::Index{0}, n);
    return;
  }
  std::vector<std::thread> pool;
  for (Eigen::Index t = 0; t < threads; ++t) {
    pool.emplace_back([&, t]() { body(n * t / threads, n * (t + 1) / threads); });
  }
  for (auto& th : pool) th.join();
}

}  // namespace

void TriangleMesh::validate(const std::string& source) const {
  if (vertices.rows() != 3 || faces.rows() != 3) throw input_error(source + ": vertices and faces must have 3 rows");
  for (Eigen::Index v = 0; v < vertices.cols(); ++v) {
    if (!vertices.col(v).allFinite()) throw input_error(source + ": vertex " + std::to_string(v) + ": non-finite coordinate");
  }
  if (quality.size() != 0 && quality.size() != vertices.cols())
    throw input_error(source + ": quality has " + std::to_string(quality.size()) + " values for " +
                      std::to_string(vertices.cols()) + " vertices (expected none or one per vertex)");
  for (Eigen::Index v = 0; v < quality.size(); ++v)
    if (!std::isfinite(quality[v])) throw input_error(source + ": vertex " + std::to_string(v) + ": non-finite quality");
  for (Eigen::Index f = 0; f < faces.cols(); ++f) {
    for (int k = 0; k < 3; ++k) {
      if (faces(k, f) < 0 || faces(k, f) >= vertices.cols()) {
        throw input_error(source + ": face " + std::to_string(f) + ": vertex index " + std::to_string(faces(k, f)) +
                          " out of range (expected 0.." + std::to_string(vertices.cols() - 1) + ")");
      }
    }
  }
}

MeshFormat mesh_format_from_path(const std::string& path) {
  if (has_suffix(path, ".obj")) return MeshFormat::Obj;
  if (has_suffix(path, ".stl")) return MeshFormat::Stl;
  if (has_suffix(path, ".ply")) return MeshFormat::Ply;
  throw usage_error(path + ": unknown mesh extension (expected .obj, .stl or .ply)");
}

// ---------------------------------------------------------------- OBJ
TriangleMesh parse_obj_mesh(std::string_view bytes, const std::string& source) {
  detail::LineCursor cursor(bytes);
  std::string_view line;
  std::vector<double> xyz;
  std::vector<std::array<int, 3>> tris;
  std::vector<long> face_line;
  std::vector<long long> poly;
  while (cursor.next(&line)) {
    const long ln = cursor.line_number();
    const auto hash = line.find('#');
    const auto tok = detail::split_tokens(hash == std::string_view::npos ? line : line.substr(0, hash));
    if (tok.empty()) continue;
    if (tok[0] == "v") {
      if (tok.size() != 4 && tok.size() != 5 && tok.size() != 7) {
        throw input_error(located(source, ln, "'v' with " + std::to_string(tok.size() - 1) + " numbers (expected x y z [w])"));
      }
      for (int k = 1; k <= 3; ++k) {
        double v = 0.0;
        if (!detail::parse_number(tok[static_cast<std::size_t>(k)], &v)) {
          throw input_error(located(source, ln, "'" + std::string(tok[static_cast<std::size_t>(k)]) + "' is not a number"));
        }
        if (!std::isfinite(v)) throw input_error(located(source, ln, "vertex " + std::to_string(xyz.size() / 3) + ": non-finite coordinate"));
        xyz.push_back(v);
      }
    } else if (tok[0] == "f") {
      if (tok.size() < 4) throw input_error(located(source, ln, "face with " + std::to_string(tok.size() - 1) + " vertices (expected at least 3)"));
      poly.clear();
      const auto nv = static_cast<long long>(xyz.size() / 3);
      for (std::size_t k = 1; k < tok.size(); ++k) {
        const auto slash = tok[k].find('/');
        long long idx = 0;
        if (!detail::parse_integer(tok[k].substr(0, slash), &idx) || idx == 0) {
          throw input_error(located(source, ln, "face index '" + std::string(tok[k]) + "' (expected a non-zero integer)"));
        }
        const long long zero_based = idx > 0 ? idx - 1 : nv + idx;
        if (zero_based < 0 || zero_based >= nv) {
          throw input_error(located(source, ln, "face index " + std::to_string(idx) + " refers to no vertex (" +
                                                    std::to_string(nv) + " defined so far)"));
        }
        poly.push_back(zero_based);
      }
      for (std::size_t k = 1; k + 1 < poly.size(); ++k) {
        tris.push_back({static_cast<int>(poly[0]), static_cast<int>(poly[k]), static_cast<int>(poly[k + 1])});
        face_line.push_back(ln);
      }
    }
    // vn, vt, o, g, s, usemtl, mtllib, l, ...: skipped
  }
  if (tris.empty()) throw input_error(located(source, 0, "no faces (expected 'f' lines)"));
  return from_lists(std::move(xyz), std::move(tris));
}

std::string obj_mesh_bytes(const TriangleMesh& mesh) {
  mesh.validate("obj_mesh_bytes");
  std::string out = "# written by gpis\n";
  for (Eigen::Index v = 0; v < mesh.num_vertices(); ++v) {
    out += "v " + detail::format_double(mesh.vertices(0, v)) + " " + detail::format_double(mesh.vertices(1, v)) + " " +
           detail::format_double(mesh.vertices(2, v)) + "\n";
  }
  for (Eigen::Index f = 0; f < mesh.num_faces(); ++f) {
    out += "f " + std::to_string(mesh.faces(0, f) + 1) + " " + std::to_string(mesh.faces(1, f) + 1) + " " +
           std::to_string(mesh.faces(2, f) + 1) + "\n";
  }
  return out;
}

// ---------------------------------------------------------------- STL
namespace {
struct Welder {
  std::map<std::array<double, 3>, int> index;
  std::vector<double> xyz;
  int add(const std::array<double, 3>& p) {
    const auto [it, inserted] = index.emplace(p, static_cast<int>(xyz.size() / 3));
    if (inserted) xyz.insert(xyz.end(), p.begin(), p.end());
    return it->second;
  }
};
}  // namespace

TriangleMesh parse_stl_mesh(std::string_view bytes, const std::string& source) {
  const std::size_t size = bytes.size();
  std::size_t first = 0;
  while (first < size && (bytes[first] == ' ' || bytes[first] == '\t' || bytes[first] == '\r' || bytes[first] == '\n')) ++first;
  const bool says_solid = bytes.substr(first, 5) == "solid";
  bool binary = false;
  unsigned long long count = 0;
  if (size >= 84) {
    count = static_cast<unsigned long long>(detail::read_scalar(bytes.data() + 80, detail::Scalar::UInt32, false));
    binary = 84 + 50 * count == size;
  }
  Welder welder;
  std::vector<std::array<int, 3>> tris;
  if (binary || !says_solid) {
    if (size < 84) throw input_error(source + ": byte " + std::to_string(size) + ": truncated binary STL (expected an 80-byte header and a triangle count)");
    if (!binary) {
      throw input_error(source + ": byte 80: binary STL declares " + std::to_string(count) + " triangles (" +
                        std::to_string(84 + 50 * count) + " bytes) but the file has " + std::to_string(size) + " bytes");
    }
    for (unsigned long long t = 0; t < count; ++t) {
      const std::size_t rec = 84 + 50 * t;
      std::array<int, 3> tri{};
      for (int k = 0; k < 3; ++k) {
        std::array<double, 3> p{};
        for (int d = 0; d < 3; ++d) {
          p[static_cast<std::size_t>(d)] = detail::read_scalar(bytes.data() + rec + 12 + 12 * k + 4 * d, detail::Scalar::Float32, false);
        }
        if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2])) {
          throw input_error(source + ": byte " + std::to_string(rec + 12 + 12 * k) + ": triangle " + std::to_string(t) + ": non-finite coordinate");
        }
        tri[static_cast<std::size_t>(k)] = welder.add(p);
      }
      tris.push_back(tri);
    }
  } else {
    detail::LineCursor cursor(bytes);
    std::string_view line;
    std::array<int, 3> tri{};
    int corners = -1;  // -1: outside a facet
    bool ended = false;
    while (cursor.next(&line)) {
      const long ln = cursor.line_number();
      const auto tok = detail::split_tokens(line);
      if (tok.empty()) continue;
      if (ended) throw input_error(located(source, ln, "text after 'endsolid'"));
      if (tok[0] == "solid") continue;
      if (tok[0] == "facet") {
        if (corners >= 0) throw input_error(located(source, ln, "'facet' inside a facet (expected 'endfacet')"));
        corners = 0;
      } else if (tok[0] == "outer" || tok[0] == "endloop") {
        continue;
      } else if (tok[0] == "vertex") {
        if (corners < 0 || corners >= 3 || tok.size() != 4) {
          throw input_error(located(source, ln, corners < 0 ? "'vertex' outside a facet" : corners >= 3 ? "a facet with more than 3 vertices" : "expected 'vertex x y z'"));
        }
        std::array<double, 3> p{};
        for (int d = 0; d < 3; ++d) {
          if (!detail::parse_number(tok[static_cast<std::size_t>(d + 1)], &p[static_cast<std::size_t>(d)])) {
            throw input_error(located(source, ln, "'" + std::string(tok[static_cast<std::size_t>(d + 1)]) + "' is not a number"));
          }
        }
        if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2])) throw input_error(located(source, ln, "non-finite coordinate"));
        tri[static_cast<std::size_t>(corners++)] = welder.add(p);
      } else if (tok[0] == "endfacet") {
        if (corners != 3) throw input_error(located(source, ln, "facet with " + std::to_string(std::max(corners, 0)) + " vertices (expected 3)"));
        tris.push_back(tri);
        corners = -1;
      } else if (tok[0] == "endsolid") {
        if (corners >= 0) throw input_error(located(source, ln, "'endsolid' inside a facet"));
        ended = true;
      } else {
        throw input_error(located(source, ln, "unknown keyword '" + std::string(tok[0]) + "' in an ascii STL"));
      }
    }
    if (corners >= 0) throw input_error(located(source, cursor.line_number(), "file ends inside a facet (expected 'endfacet')"));
    if (!ended) throw input_error(located(source, cursor.line_number(), "ascii STL without 'endsolid' (truncated?)"));
  }
  if (tris.empty()) throw input_error(located(source, 0, "no triangles"));
  return from_lists(std::move(welder.xyz), std::move(tris));
}

std::string stl_mesh_bytes(const TriangleMesh& mesh, bool binary) {
  mesh.validate("stl_mesh_bytes");
  std::string out;
  auto corner = [&](Eigen::Index f, int k) -> Vec3 { return mesh.vertices.col(mesh.faces(k, f)); };
  if (binary) {
    std::string header = "binary STL written by gpis";
    header.resize(80, ' ');
    out = header;
    detail::append_scalar(out, static_cast<double>(mesh.num_faces()), detail::Scalar::UInt32, false);
    for (Eigen::Index f = 0; f < mesh.num_faces(); ++f) {
      const Vec3 n = (corner(f, 1) - corner(f, 0)).cross(corner(f, 2) - corner(f, 0)).normalized();
      for (int d = 0; d < 3; ++d) detail::append_scalar(out, std::isfinite(n(d)) ? n(d) : 0.0, detail::Scalar::Float32, false);
      for (int k = 0; k < 3; ++k) {
        for (int d = 0; d < 3; ++d) detail::append_scalar(out, corner(f, k)(d), detail::Scalar::Float32, false);
      }
      out.append(2, '\0');
    }
    return out;
  }
  out = "solid gpis\n";
  auto f32 = [](double v) { return detail::format_double(static_cast<float>(v)); };
  for (Eigen::Index f = 0; f < mesh.num_faces(); ++f) {
    Vec3 n = (corner(f, 1) - corner(f, 0)).cross(corner(f, 2) - corner(f, 0)).normalized();
    if (!n.allFinite()) n.setZero();
    out += " facet normal " + f32(n(0)) + " " + f32(n(1)) + " " + f32(n(2)) + "\n  outer loop\n";
    for (int k = 0; k < 3; ++k) out += "   vertex " + f32(corner(f, k)(0)) + " " + f32(corner(f, k)(1)) + " " + f32(corner(f, k)(2)) + "\n";
    out += "  endloop\n endfacet\n";
  }
  out += "endsolid gpis\n";
  return out;
}

// ---------------------------------------------------------------- PLY
TriangleMesh parse_ply_mesh(std::string_view bytes, const std::string& source) {
  detail::PlyContents ply = detail::parse_ply(bytes, source, true);
  if (!ply.has_face_element) throw input_error(located(source, 0, "no 'face' element (a mesh needs faces)"));
  std::vector<std::array<int, 3>> tris;
  const auto nv = static_cast<long long>(ply.points.cols());
  for (std::size_t f = 0; f + 1 < ply.face_offsets.size(); ++f) {
    const long long b = ply.face_offsets[f], e = ply.face_offsets[f + 1];
    if (e - b < 3) throw input_error(located(source, 0, "face " + std::to_string(f) + " has " + std::to_string(e - b) + " vertices (expected at least 3)"));
    for (long long k = b; k < e; ++k) {
      const long long idx = ply.face_indices[static_cast<std::size_t>(k)];
      if (idx < 0 || idx >= nv) {
        throw input_error(located(source, 0, "face " + std::to_string(f) + ": vertex index " + std::to_string(idx) +
                                                 " out of range (expected 0.." + std::to_string(nv - 1) + ")"));
      }
    }
    for (long long k = b + 1; k + 1 < e; ++k) {
      tris.push_back({static_cast<int>(ply.face_indices[static_cast<std::size_t>(b)]),
                      static_cast<int>(ply.face_indices[static_cast<std::size_t>(k)]),
                      static_cast<int>(ply.face_indices[static_cast<std::size_t>(k + 1)])});
    }
  }
  if (tris.empty()) throw input_error(located(source, 0, "no faces"));
  TriangleMesh m;
  m.vertices = std::move(ply.points);
  m.faces.resize(3, static_cast<Eigen::Index>(tris.size()));
  for (std::size_t f = 0; f < tris.size(); ++f) {
    for (int k = 0; k < 3; ++k) m.faces(k, static_cast<Eigen::Index>(f)) = tris[f][static_cast<std::size_t>(k)];
  }
  return m;
}

std::string ply_mesh_bytes(const TriangleMesh& mesh, BinaryEncoding encoding) {
  mesh.validate("ply_mesh_bytes");
  const bool ascii = encoding == BinaryEncoding::Ascii;
  const bool big = encoding == BinaryEncoding::BigEndian;
  std::string out = std::string("ply\nformat ") + (ascii ? "ascii" : big ? "binary_big_endian" : "binary_little_endian") +
                    " 1.0\ncomment written by gpis\nelement vertex " + std::to_string(mesh.num_vertices()) +
                    "\nproperty float x\nproperty float y\nproperty float z\n" +
                    (mesh.quality.size() ? "property float quality\n" : "") + "element face " +
                    std::to_string(mesh.num_faces()) + "\nproperty list uchar int vertex_indices\nend_header\n";
  for (Eigen::Index v = 0; v < mesh.num_vertices(); ++v) {
    for (int d = 0; d < 3; ++d) {
      if (ascii) out += (d ? " " : "") + detail::format_double(static_cast<float>(mesh.vertices(d, v)));
      else detail::append_scalar(out, mesh.vertices(d, v), detail::Scalar::Float32, big);
    }
    if (mesh.quality.size()) {
      if (ascii) out += " " + detail::format_double(static_cast<float>(mesh.quality[v]));
      else detail::append_scalar(out, mesh.quality[v], detail::Scalar::Float32, big);
    }
    if (ascii) out += "\n";
  }
  for (Eigen::Index f = 0; f < mesh.num_faces(); ++f) {
    if (ascii) {
      out += "3 " + std::to_string(mesh.faces(0, f)) + " " + std::to_string(mesh.faces(1, f)) + " " + std::to_string(mesh.faces(2, f)) + "\n";
    } else {
      detail::append_scalar(out, 3.0, detail::Scalar::UInt8, big);
      for (int k = 0; k < 3; ++k) detail::append_scalar(out, mesh.faces(k, f), detail::Scalar::Int32, big);
    }
  }
  return out;
}

TriangleMesh read_mesh(const std::string& path) {
  const MeshFormat format = mesh_format_from_path(path);
  const std::string bytes = gp::read_file(path);
  TriangleMesh m = format == MeshFormat::Obj ? parse_obj_mesh(bytes, path)
                   : format == MeshFormat::Stl ? parse_stl_mesh(bytes, path)
                                               : parse_ply_mesh(bytes, path);
  m.validate(path);
  return m;
}

void write_mesh(const std::string& path, const TriangleMesh& mesh) {
  const MeshFormat format = mesh_format_from_path(path);
  gp::write_file_atomically(path, format == MeshFormat::Obj ? obj_mesh_bytes(mesh)
                                  : format == MeshFormat::Stl ? stl_mesh_bytes(mesh, true)
                                                              : ply_mesh_bytes(mesh));
}

// ---------------------------------------------------------------- topology
MeshTopology mesh_topology(const TriangleMesh& mesh) {
  // (min, max, direction) per face edge; direction +1 when the face goes min -> max.
  std::vector<std::array<int, 3>> edges;
  edges.reserve(static_cast<std::size_t>(3 * mesh.num_faces()));
  for (Eigen::Index f = 0; f < mesh.num_faces(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int a = mesh.faces(k, f), b = mesh.faces((k + 1) % 3, f);
      edges.push_back({std::min(a, b), std::max(a, b), a < b ? 1 : -1});
    }
  }
  std::sort(edges.begin(), edges.end());
  MeshTopology t;
  for (std::size_t i = 0; i < edges.size();) {
    std::size_t j = i;
    int direction_sum = 0;
    while (j < edges.size() && edges[j][0] == edges[i][0] && edges[j][1] == edges[i][1]) direction_sum += edges[j++][2];
    const std::size_t uses = j - i;
    ++t.edges;
    if (uses == 1) ++t.boundary_edges;
    else if (uses > 2) ++t.non_manifold_edges;
    else if (direction_sum != 0) ++t.misoriented_edges;
    i = j;
  }
  return t;
}

void require_closed(const TriangleMesh& mesh, const std::string& source) {
  const MeshTopology t = mesh_topology(mesh);
  if (!t.closed()) {
    std::string what = "mesh is not closed: signed distance needs a closed mesh (" + std::to_string(t.boundary_edges) + " boundary edges";
    if (t.non_manifold_edges > 0) what += ", " + std::to_string(t.non_manifold_edges) + " edges shared by more than two faces";
    throw input_error(source + ": " + what + ")");
  }
  if (t.misoriented_edges > 0) {
    throw input_error(source + ": mesh faces are not consistently oriented (" + std::to_string(t.misoriented_edges) +
                      " edges traversed the same way by both faces): signed distance needs a consistent winding");
  }
}

double mesh_area(const TriangleMesh& mesh) {
  double a = 0.0;
  for (Eigen::Index f = 0; f < mesh.num_faces(); ++f) {
    const Vec3 p0 = mesh.vertices.col(mesh.faces(0, f)), p1 = mesh.vertices.col(mesh.faces(1, f)), p2 = mesh.vertices.col(mesh.faces(2, f));
    a += 0.5 * (p1 - p0).cross(p2 - p0).norm();
  }
  return a;
}

double mesh_volume(const TriangleMesh& mesh) {
  double v = 0.0;  // divergence theorem: sum of signed tetrahedra with the origin
  for (Eigen::Index f = 0; f < mesh.num_faces(); ++f) {
    const Vec3 p0 = mesh.vertices.col(mesh.faces(0, f)), p1 = mesh.vertices.col(mesh.faces(1, f)), p2 = mesh.vertices.col(mesh.faces(2, f));
    v += p0.dot(p1.cross(p2)) / 6.0;
  }
  return v;
}

// ---------------------------------------------------------------- sampling
PointCloud sample_mesh_surface(const TriangleMesh& mesh, Eigen::Index count, std::uint64_t seed) {
  mesh.validate("mesh");
  if (count < 1) throw usage_error("surface samples: " + std::to_string(count) + " (expected >= 1)");
  const Eigen::Index nf = mesh.num_faces();
  std::vector<double> cumulative(static_cast<std::size_t>(nf));
  double total = 0.0;
  for (Eigen::Index f = 0; f < nf; ++f) {
    const Vec3 p0 = mesh.vertices.col(mesh.faces(0, f)), p1 = mesh.vertices.col(mesh.faces(1, f)), p2 = mesh.vertices.col(mesh.faces(2, f));
    total += 0.5 * (p1 - p0).cross(p2 - p0).norm();
    cumulative[static_cast<std::size_t>(f)] = total;
  }
  if (!(total > 0.0)) throw input_error("mesh: zero surface area (nothing to sample)");
  const double orientation = mesh_volume(mesh) < 0.0 ? -1.0 : 1.0;
  std::mt19937_64 rng(seed);
  auto uniform = [&rng]() { return static_cast<double>(rng() >> 11) * 0x1.0p-53; };  // [0, 1)
  PointCloud cloud;
  cloud.dim = 3;
  cloud.points.resize(3, count);
  cloud.normals.resize(3, count);
  for (Eigen::Index j = 0; j < count; ++j) {
    const double u = uniform() * total;
    auto it = std::upper_bound(cumulative.begin(), cumulative.end(), u);
    if (it == cumulative.end()) --it;
    const auto f = static_cast<Eigen::Index>(it - cumulative.begin());
    const Vec3 p0 = mesh.vertices.col(mesh.faces(0, f)), p1 = mesh.vertices.col(mesh.faces(1, f)), p2 = mesh.vertices.col(mesh.faces(2, f));
    // Uniform on the triangle: sqrt(r1) warps the density to be area-uniform.
    const double s = std::sqrt(uniform()), r2 = uniform();
    cloud.points.col(j) = (1.0 - s) * p0 + s * (1.0 - r2) * p1 + s * r2 * p2;
    cloud.normals.col(j) = orientation * (p1 - p0).cross(p2 - p0).normalized();
  }
  return cloud;
}

// ---------------------------------------------------------------- signed distance
Eigen::VectorXd winding_number(const TriangleMesh& mesh, const Eigen::MatrixXd& points) {
  mesh.validate("mesh");
  if (points.rows() != 3) throw usage_error("winding_number: points must be 3 x q");
  Eigen::VectorXd w(points.cols());
  parallel_for(points.cols(), [&](Eigen::Index b, Eigen::Index e) {
    for (Eigen::Index j = b; j < e; ++j) {
      const Vec3 p = points.col(j);
      double omega = 0.0;
      for (Eigen::Index f = 0; f < mesh.num_faces(); ++f) {
        omega += solid_angle(p, mesh.vertices.col(mesh.faces(0, f)), mesh.vertices.col(mesh.faces(1, f)), mesh.vertices.col(mesh.faces(2, f)));
      }
      w(j) = omega / (4.0 * kPi);
    }
  });
  return w;
}

Eigen::VectorXd mesh_signed_distance(const TriangleMesh& mesh, const Eigen::MatrixXd& points) {
  mesh.validate("mesh");
  require_closed(mesh);
  if (points.rows() != 3) throw usage_error("mesh_signed_distance: points must be 3 x q");
  const Eigen::Index nf = mesh.num_faces();
  // Bounding sphere of each face: skip faces that cannot beat the best distance so far.
  Eigen::MatrixXd centre(3, nf);
  Eigen::VectorXd radius(nf);
  for (Eigen::Index f = 0; f < nf; ++f) {
    const Vec3 c = (mesh.vertices.col(mesh.faces(0, f)) + mesh.vertices.col(mesh.faces(1, f)) + mesh.vertices.col(mesh.faces(2, f))) / 3.0;
    centre.col(f) = c;
    double r = 0.0;
    for (int k = 0; k < 3; ++k) r = std::max(r, (mesh.vertices.col(mesh.faces(k, f)) - c).norm());
    radius(f) = r;
  }
  const Eigen::VectorXd w = winding_number(mesh, points);
  Eigen::VectorXd d(points.cols());
  parallel_for(points.cols(), [&](Eigen::Index b, Eigen::Index e) {
    for (Eigen::Index j = b; j < e; ++j) {
      const Vec3 p = points.col(j);
      double best = std::numeric_limits<double>::infinity();
      for (Eigen::Index f = 0; f < nf; ++f) {
        const double lower = (p - centre.col(f)).norm() - radius(f);
        if (lower >= best) continue;
        const Vec3 q = closest_on_triangle(p, mesh.vertices.col(mesh.faces(0, f)), mesh.vertices.col(mesh.faces(1, f)),
                                           mesh.vertices.col(mesh.faces(2, f)));
        best = std::min(best, (p - q).norm());
      }
      d(j) = std::abs(w(j)) > 0.5 ? -best : best;
    }
  });
  return d;
}

Grid mesh_sdf_grid(const TriangleMesh& mesh, const Eigen::Vector3d& lower, const Eigen::Vector3d& upper, int resolution) {
  Grid g = make_grid(lower, upper, resolution);
  g.values = mesh_signed_distance(mesh, g.points());
  return g;
}

}  // namespace gpis::inputs
