// Point clouds: PLY / PCD / XYZ round trips through the writers, malformed
// fixtures (generated here) with located messages, voxel downsampling, PCA
// normals with both orientations, and the Carr et al. training set.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <unistd.h>

#include "gpis/error.h"
#include "cli/cli_runner.h"
#include "gpis/inputs/point_cloud.h"

using namespace gpis::inputs;
namespace fs = std::filesystem;

using gpis::cli_test::TempDir;

namespace {

// n points uniform on the sphere |x - c| = r (normalised Gaussian vectors), true outward normals.
PointCloud sphere_cloud(Eigen::Index n, double r, std::uint64_t seed, const Eigen::Vector3d& c = Eigen::Vector3d::Zero()) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  PointCloud cloud;
  cloud.dim = 3;
  cloud.points.resize(3, n);
  cloud.normals.resize(3, n);
  for (Eigen::Index j = 0; j < n; ++j) {
    Eigen::Vector3d v(g(rng), g(rng), g(rng));
    v.normalize();
    cloud.normals.col(j) = v;
    cloud.points.col(j) = c + r * v;
  }
  return cloud;
}

// What a float32 file stores.
Eigen::MatrixXd as_float(const Eigen::MatrixXd& m) { return m.cast<float>().cast<double>(); }

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const gpis::Error& e) {
    CHECK(e.category() == gpis::ErrorCategory::Input);
    return e.what();
  }
  return "(no error)";
}

}  // namespace

TEST_CASE("every cloud writer's file reads back to the same cloud", "[inputs][cloud]") {
  TempDir dir;
  const PointCloud cloud = sphere_cloud(57, 0.3, 7, Eigen::Vector3d(0.5, -0.2, 1.0));
  struct Case {
    const char* name;
    CloudWriteOptions options;
  };
  const Case cases[] = {{"a.ply", {BinaryEncoding::Ascii, true}},        {"b.ply", {BinaryEncoding::Ascii, false}},
                        {"c.ply", {BinaryEncoding::LittleEndian, true}}, {"d.ply", {BinaryEncoding::LittleEndian, false}},
                        {"e.ply", {BinaryEncoding::BigEndian, true}},    {"f.ply", {BinaryEncoding::BigEndian, false}},
                        {"g.pcd", {BinaryEncoding::Ascii, true}},        {"h.pcd", {BinaryEncoding::LittleEndian, false}},
                        {"i.pcd", {BinaryEncoding::LittleEndian, true}}, {"j.xyz", {}}};
  for (const bool with_normals : {true, false}) {
    PointCloud c = cloud;
    if (!with_normals) c.normals.resize(3, 0);
    for (const auto& k : cases) {
      INFO(k.name << (with_normals ? " with normals" : " without normals"));
      const std::string path = dir.file(k.name);
      write_point_cloud(path, c, k.options);
      const PointCloud back = read_point_cloud(path);
      const bool f32 = k.options.float32 && std::string(k.name) != "j.xyz";
      REQUIRE(back.dim == 3);
      REQUIRE(back.size() == c.size());
      CHECK(back.points == (f32 ? as_float(c.points) : c.points));  // exact: same bits
      REQUIRE(back.has_normals() == with_normals);
      if (with_normals) {
        // float32 normals are renormalised on reading: within a few float ulps.
        CHECK((back.normals - c.normals).cwiseAbs().maxCoeff() <= (f32 ? 4e-7 : 1e-15));
      }
    }
  }
  // A 2-D cloud through XYZ (with its header).
  PointCloud flat;
  flat.dim = 2;
  flat.points = Eigen::MatrixXd::Random(2, 9);
  const Eigen::MatrixXd raw = Eigen::MatrixXd::Random(2, 9);
  flat.normals = raw.colwise().normalized();
  write_point_cloud(dir.file("flat.csv"), flat);
  const PointCloud back = read_point_cloud(dir.file("flat.csv"));
  CHECK(back.dim == 2);
  CHECK(back.points == flat.points);
  CHECK((back.normals - flat.normals).cwiseAbs().maxCoeff() <= 1e-15);
}

TEST_CASE("PLY: extra properties and elements are skipped", "[inputs][cloud]") {
  const std::string ply =
      "ply\r\nformat ascii 1.0\r\ncomment a scanner's file\r\nelement camera 1\r\nproperty float view_x\r\n"
      "element vertex 2\r\nproperty uchar red\r\nproperty double x\r\nproperty double y\r\nproperty double z\r\n"
      "property float nx\r\nproperty float ny\r\nproperty float nz\r\nproperty list uchar int extra\r\n"
      "element face 1\r\nproperty list uchar int vertex_indices\r\nend_header\r\n"
      "0.5\r\n255 1 2 3 0 0 2 2 7 8\r\n0 -1 -2 -3 3 0 0 0\r\n3 0 1 0\r\n";
  const PointCloud c = parse_ply_cloud(ply, "fixture.ply");
  REQUIRE(c.size() == 2);
  CHECK(c.points.col(0) == Eigen::Vector3d(1, 2, 3));
  CHECK(c.points.col(1) == Eigen::Vector3d(-1, -2, -3));
  CHECK(c.normals.col(0) == Eigen::Vector3d(0, 0, 1));  // (0, 0, 2) normalised
  CHECK(c.normals.col(1) == Eigen::Vector3d(1, 0, 0));
}

TEST_CASE("PCD: extra fields (rgb, curvature, COUNT > 1) are skipped", "[inputs][cloud]") {
  const std::string pcd =
      "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z rgb normal_x normal_y normal_z curvature hist\nSIZE 4 4 4 4 4 4 4 4 4\n"
      "TYPE F F F U F F F F F\nCOUNT 1 1 1 1 1 1 1 1 3\nWIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\nDATA ascii\n"
      "1 2 3 4278190080 0 1 0 0.1 1 2 3\n4 5 6 0 0 0 -3 0.2 4 5 6\n";
  const PointCloud c = parse_pcd_cloud(pcd, "fixture.pcd");
  REQUIRE(c.size() == 2);
  CHECK(c.points.col(1) == Eigen::Vector3d(4, 5, 6));
  CHECK(c.normals.col(1) == Eigen::Vector3d(0, 0, -1));
}

TEST_CASE("malformed cloud files are rejected with the file and line or byte", "[inputs][cloud]") {
  const PointCloud cloud = sphere_cloud(10, 1.0, 3);
  const std::string ply_le = ply_cloud_bytes(cloud, {BinaryEncoding::LittleEndian, true});
  const std::string ply_ascii = ply_cloud_bytes(cloud, {BinaryEncoding::Ascii, false});
  const std::string pcd_bin = pcd_cloud_bytes(cloud, {BinaryEncoding::LittleEndian, true});
  const std::string pcd_ascii = pcd_cloud_bytes(cloud, {BinaryEncoding::Ascii, false});
  // Header lines of the ascii PLY: ply, format, comment, element, 6 properties, end_header (11).
  auto replace = [](std::string s, const std::string& from, const std::string& to) {
    const auto at = s.find(from);
    REQUIRE(at != std::string::npos);
    return s.replace(at, from.size(), to);
  };
  const std::size_t ply_body = ply_le.find("end_header\n") + 11;
  struct Fixture {
    const char* what;
    std::function<PointCloud()> parse;
    std::vector<std::string> expect;  // substrings of the message
  };
  const std::vector<Fixture> fixtures = {
      {"PLY cut inside the body", [&] { return parse_ply_cloud(ply_le.substr(0, ply_le.size() - 7), "t.ply"); },
       {"t.ply: byte " + std::to_string(ply_body + 9 * 24), "truncated binary PLY", "vertex 9 of 10"}},
      {"PLY header declares more vertices", [&] { return parse_ply_cloud(replace(ply_le, "vertex 10", "vertex 11"), "t.ply"); },
       {"t.ply: byte", "truncated binary PLY", "of 11"}},
      {"PLY header declares fewer vertices", [&] { return parse_ply_cloud(replace(ply_le, "vertex 10", "vertex 9"), "t.ply"); },
       // the header is one byte shorter ("vertex 9"), so the body starts one byte earlier
       {"t.ply: byte " + std::to_string(ply_body - 1 + 9 * 24), "24 bytes after the last element"}},
      {"PLY ascii ends early", [&] { return parse_ply_cloud(replace(ply_ascii, "vertex 10", "vertex 12"), "a.ply"); },
       {"a.ply:", "file ends at vertex 10 of 12"}},
      {"PLY ascii has more lines", [&] { return parse_ply_cloud(replace(ply_ascii, "vertex 10", "vertex 8"), "a.ply"); },
       {"a.ply:20:", "more data than the header declares"}},
      {"PLY non-finite coordinate", [&] { return parse_ply_cloud(replace(ply_ascii, "end_header\n", "end_header\nnan 0 0 1 0 0\n").replace(ply_ascii.find("vertex 10"), 9, "vertex 11"), "a.ply"); },
       {"a.ply:12:", "non-finite coordinate"}},
      {"PLY zero normal", [&] { return parse_ply_cloud(replace(replace(ply_ascii, "vertex 10", "vertex 11"), "end_header\n", "end_header\n1 2 3 0 0 0\n"), "a.ply"); },
       {"a.ply:12:", "normal of zero length"}},
      {"PLY bad format", [&] { return parse_ply_cloud(replace(ply_le, "binary_little_endian", "binary_middle_endian"), "t.ply"); },
       {"t.ply:2:", "unknown PLY format"}},
      {"not a PLY", [&] { return parse_ply_cloud("solid x\n", "t.ply"); }, {"t.ply:1:", "not a PLY file"}},
      {"PLY without end_header", [&] { return parse_ply_cloud("ply\nformat ascii 1.0\nelement vertex 1\n", "t.ply"); }, {"t.ply:", "end_header"}},
      {"PLY without z", [&] { return parse_ply_cloud("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n1 2\n", "t.ply"); },
       {"t.ply:3:", "without x, y and z"}},
      {"PCD cut inside the body", [&] { return parse_pcd_cloud(pcd_bin.substr(0, pcd_bin.size() - 5), "t.pcd"); },
       {"t.pcd: byte", "truncated binary PCD", "point 9 of 10"}},
      {"PCD POINTS more than the body", [&] { return parse_pcd_cloud(replace(replace(pcd_bin, "POINTS 10", "POINTS 12"), "WIDTH 10", "WIDTH 12"), "t.pcd"); },
       {"t.pcd: byte", "truncated binary PCD", "of 12"}},
      {"PCD POINTS fewer than the body", [&] { return parse_pcd_cloud(replace(replace(pcd_bin, "POINTS 10", "POINTS 9"), "WIDTH 10", "WIDTH 9"), "t.pcd"); },
       {"t.pcd: byte", "bytes after the last point"}},
      {"PCD WIDTH x HEIGHT disagrees with POINTS", [&] { return parse_pcd_cloud(replace(pcd_bin, "POINTS 10", "POINTS 9"), "t.pcd"); },
       {"t.pcd:11:", "POINTS 9 but WIDTH x HEIGHT = 10"}},
      // The fuzzer's find (session 18): WIDTH x HEIGHT overflowed (signed overflow, a UBSan abort).
      {"PCD WIDTH x HEIGHT too large", [&] { return parse_pcd_cloud(replace(pcd_bin, "HEIGHT 1", "HEIGHT 3555555555555555554"), "t.pcd"); },
       {"t.pcd:11:", "WIDTH 10 x HEIGHT 3555555555555555554 is too large"}},
      {"PCD ascii ends early", [&] { return parse_pcd_cloud(replace(replace(pcd_ascii, "POINTS 10", "POINTS 11"), "WIDTH 10", "WIDTH 11"), "a.pcd"); },
       {"a.pcd:", "file ends after 10 points"}},
      {"PCD ascii NaN", [&] { return parse_pcd_cloud(replace(pcd_ascii, "DATA ascii\n", "DATA ascii\n1 nan 2 1 0 0\n").replace(pcd_ascii.find("POINTS 10"), 9, "POINTS 11").replace(pcd_ascii.find("WIDTH 10"), 8, "WIDTH 11"), "a.pcd"); },
       {"a.pcd:12:", "non-finite coordinate"}},
      {"PCD zero normal", [&] { return parse_pcd_cloud(replace(replace(replace(pcd_ascii, "DATA ascii\n", "DATA ascii\n1 1 2 0 0 0\n"), "POINTS 10", "POINTS 11"), "WIDTH 10", "WIDTH 11"), "a.pcd"); },
       {"a.pcd:12:", "normal of zero length"}},
      {"PCD compressed", [&] { return parse_pcd_cloud(replace(pcd_bin, "DATA binary", "DATA binary_compressed"), "t.pcd"); },
       {"t.pcd:11:", "binary_compressed", "not supported"}},
      {"PCD without x", [&] { return parse_pcd_cloud(replace(pcd_ascii, "FIELDS x y z", "FIELDS u y z"), "a.pcd"); }, {"a.pcd:3:", "without x, y and z"}},
      {"PCD SIZE count mismatch", [&] { return parse_pcd_cloud(replace(pcd_ascii, "SIZE 8 8 8", "SIZE 8 8"), "a.pcd"); }, {"a.pcd:3:", "SIZE"}},
      {"XYZ wrong column count", [&] { return parse_xyz_cloud("1 2 3\n4 5\n", "p.xyz"); }, {"p.xyz:2:", "2 columns (expected 3)"}},
      {"XYZ 4 columns without a header", [&] { return parse_xyz_cloud("1 2 3 4\n", "p.xyz"); }, {"p.xyz:1:", "4 columns"}},
      {"XYZ not a number", [&] { return parse_xyz_cloud("1 2 3\n4 five 6\n", "p.xyz"); }, {"p.xyz:2:", "'five' is not a number"}},
      {"XYZ infinite", [&] { return parse_xyz_cloud("# c\n1 2 3\n4 inf 6\n", "p.xyz"); }, {"p.xyz:3:", "non-finite coordinate"}},
      {"XYZ zero normal", [&] { return parse_xyz_cloud("x,y,z,nx,ny,nz\n1,2,3,0,0,1\n1,2,3,0,0,0\n", "p.csv"); }, {"p.csv:3:", "normal of zero length"}},
      {"XYZ partial normals", [&] { return parse_xyz_cloud("x,y,z,nx,ny\n1,2,3,0,0\n", "p.csv"); }, {"p.csv:1:", "only some normal columns"}},
      {"XYZ empty", [&] { return parse_xyz_cloud("# nothing\n\n", "p.xyz"); }, {"p.xyz", "no points"}},
  };
  for (const auto& f : fixtures) {
    INFO(f.what);
    const std::string message = error_of([&] { f.parse(); });
    INFO(message);
    CHECK(message.find('\n') == std::string::npos);
    for (const auto& e : f.expect) CHECK(message.find(e) != std::string::npos);
  }
}

TEST_CASE("cloud parsers survive random corruption (no crash, a gpis::Error or a valid cloud)", "[inputs][cloud][fuzz]") {
  const PointCloud cloud = sphere_cloud(20, 1.0, 5);
  const std::vector<std::pair<std::string, std::function<PointCloud(std::string_view)>>> seeds = {
      {ply_cloud_bytes(cloud, {BinaryEncoding::LittleEndian, true}), [](std::string_view b) { return parse_ply_cloud(b, "f"); }},
      {ply_cloud_bytes(cloud, {BinaryEncoding::Ascii, true}), [](std::string_view b) { return parse_ply_cloud(b, "f"); }},
      {pcd_cloud_bytes(cloud, {BinaryEncoding::LittleEndian, true}), [](std::string_view b) { return parse_pcd_cloud(b, "f"); }},
      {pcd_cloud_bytes(cloud, {BinaryEncoding::Ascii, true}), [](std::string_view b) { return parse_pcd_cloud(b, "f"); }},
      {xyz_cloud_bytes(cloud), [](std::string_view b) { return parse_xyz_cloud(b, "f"); }}};
  std::mt19937_64 rng(11);
  const std::string alphabet = "0123456789 .-+eE\n\rnaifxyz#,\x00\xff";
  int accepted = 0, rejected = 0;
  for (const auto& [bytes, parse] : seeds) {
    for (int trial = 0; trial < 300; ++trial) {
      std::string b = bytes;
      const int edits = 1 + static_cast<int>(rng() % 4);
      for (int e = 0; e < edits; ++e) {
        const std::size_t at = rng() % b.size();
        switch (rng() % 3) {
          case 0: b[at] = alphabet[rng() % alphabet.size()]; break;
          case 1: b.erase(at, 1 + rng() % 8); break;
          default: b.resize(at); break;
        }
        if (b.empty()) b = "x";
      }
      try {
        const PointCloud c = parse(b);
        c.validate();  // whatever is accepted is a valid cloud
        ++accepted;
      } catch (const gpis::Error&) {
        ++rejected;
      }
    }
  }
  CHECK(accepted + rejected == 1500);
  CHECK(rejected > 0);
}

TEST_CASE("voxel downsampling keeps one mean point per occupied voxel", "[inputs][cloud]") {
  PointCloud c;
  c.dim = 3;
  // Voxel size 1: two points in voxel (0,0,0), one in (1,0,0), two in (-1,2,0).
  c.points.resize(3, 5);
  c.points << 0.1, 0.3, 1.5, -0.5, -0.7,  //
      0.2, 0.4, 0.5, 2.1, 2.9,            //
      0.0, 0.6, 0.5, 0.1, 0.3;
  c.normals = Eigen::MatrixXd::Zero(3, 5);
  c.normals.row(2).setOnes();
  c.normals(0, 3) = 1.0;
  c.normals(2, 3) = 0.0;  // voxel (-1,2,0): (1,0,0) and (0,0,1) -> (1,0,1)/sqrt 2
  const PointCloud d = voxel_downsample(c, 1.0);
  REQUIRE(d.size() == 3);
  // Sorted by voxel index: (-1,2,0), (0,0,0), (1,0,0).
  CHECK((d.points.col(0) - Eigen::Vector3d(-0.6, 2.5, 0.2)).norm() < 1e-15);
  CHECK((d.points.col(1) - Eigen::Vector3d(0.2, 0.3, 0.3)).norm() < 1e-15);
  CHECK((d.points.col(2) - Eigen::Vector3d(1.5, 0.5, 0.5)).norm() < 1e-15);
  CHECK((d.normals.col(0) - Eigen::Vector3d(1, 0, 1) / std::sqrt(2.0)).norm() < 1e-15);
  CHECK_THROWS_AS(voxel_downsample(c, 0.0), gpis::Error);
}

TEST_CASE("PCA normals on a sampled sphere: close to the truth and consistently oriented", "[inputs][cloud][normals]") {
  const double R = 1.0;
  const PointCloud cloud = sphere_cloud(4000, R, 21);
  NormalEstimationOptions o;
  o.neighbours = 12;
  NormalEstimationReport report;
  const Eigen::MatrixXd n = estimate_normals(cloud.points, o, &report);
  // The k neighbours of a point lie in a cap of (chord) radius r_k; the true
  // normals inside that cap differ from the centre's by at most r_k / R radians,
  // so a plane fitted to the cap should be within that angle. r_k is measured.
  double r_max = 0.0, worst = 0.0, sum = 0.0;
  Eigen::Index outward = 0;
  for (Eigen::Index j = 0; j < cloud.size(); ++j) {
    std::vector<double> d(static_cast<std::size_t>(cloud.size()));
    for (Eigen::Index i = 0; i < cloud.size(); ++i) d[static_cast<std::size_t>(i)] = (cloud.points.col(i) - cloud.points.col(j)).norm();
    std::nth_element(d.begin(), d.begin() + 11, d.end());
    r_max = std::max(r_max, d[11]);
    const double c = n.col(j).dot(cloud.normals.col(j));
    outward += c > 0.0;
    const double angle = std::acos(std::min(1.0, std::abs(c)));
    worst = std::max(worst, angle);
    sum += angle;
  }
  INFO("worst " << worst * 180 / M_PI << " deg, mean " << sum / cloud.size() * 180 / M_PI << " deg, bound " << r_max / R * 180 / M_PI);
  CHECK(worst <= r_max / R);
  CHECK(outward == cloud.size());  // spanning-tree orientation: every normal outward
  CHECK(report.components == 1);
  // Towards a viewpoint at the centre: every normal inward.
  o.orientation = NormalEstimationOptions::Orientation::Viewpoint;
  o.viewpoint = Eigen::Vector3d::Zero();
  const Eigen::MatrixXd inward = estimate_normals(cloud.points, o);
  CHECK((inward.array() * cloud.normals.array()).colwise().sum().maxCoeff() < 0.0);
}

TEST_CASE("cloud_to_training: Carr et al. off-surface pairs, gradients, downsampling report", "[inputs][cloud]") {
  const double R = 0.1;
  const PointCloud cloud = sphere_cloud(500, R, 4);
  CloudTrainingOptions o;
  o.offset = 0.01;
  CloudTrainingReport report;
  const gpis::gp::TrainingData d = cloud_to_training(cloud, o, &report);
  // Nearest-point check: with 500 points on a sphere the nearest cloud point to
  // p + eps n is p itself (moving along the normal of a convex surface), so no pair shrinks.
  CHECK(report.offsets_shrunk == 0);
  REQUIRE(d.num_values() == 3 * 500);
  for (Eigen::Index j = 0; j < d.num_values(); ++j) {
    // f(q) = |q| - R is the sphere's SDF: exact for points along the radial normals.
    CHECK(d.y(j) == Approx(d.X.col(j).norm() - R).margin(1e-12));
  }
  CHECK(report.summary().find("every point kept") != std::string::npos);

  o.normal_use = CloudTrainingOptions::NormalUse::Gradients;
  o.voxel_size = 0.02;
  const gpis::gp::TrainingData g = cloud_to_training(cloud, o, &report);
  CHECK(report.voxel_size == 0.02);
  CHECK(report.used_points < 500);
  CHECK(g.num_gradients() == report.used_points);
  CHECK(g.y.cwiseAbs().maxCoeff() == 0.0);
  CHECK(report.summary().find("voxel-grid downsampling at 0.02") != std::string::npos);

  // Without normals: estimated, and they point outward (the sphere's f grows along them).
  PointCloud bare = cloud;
  bare.normals.resize(3, 0);
  o.voxel_size = 0.0;
  o.normal_use = CloudTrainingOptions::NormalUse::OffSurface;
  const gpis::gp::TrainingData e = cloud_to_training(bare, o, &report);
  CHECK(report.normals_estimated);
  for (Eigen::Index j = 500; j < e.num_values(); ++j) {
    CHECK((e.y(j) > 0) == (e.X.col(j).norm() > R));
  }
  o.estimate_missing_normals = false;
  CHECK_THROWS_AS(cloud_to_training(bare, o), gpis::Error);
}
