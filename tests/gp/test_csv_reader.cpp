// The training-data and query-point CSV readers: the seed files load as they
// are (checked against an independent parse), and every malformed file is
// rejected with "file:line: what (expected)".
#include <unistd.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "gpis/error.h"
#include "cli/cli_runner.h"
#include "expect_error.h"
#include "gpis/gp/csv_reader.h"

namespace fs = std::filesystem;
using gpis::gp::CsvOptions;
using gpis::gp::read_points_csv;
using gpis::gp::read_training_csv;

using gpis::cli_test::scratch_root;
using gpis::test::error_of;

namespace {

// A fresh directory for this test process's fixtures.
fs::path fixture_dir() {
  static const fs::path dir = [] {
    fs::path d = scratch_root();
    fs::create_directories(d);
    return d;
  }();
  return dir;
}

std::string write_fixture(const std::string& name, const std::string& contents) {
  const fs::path p = fixture_dir() / name;
  std::ofstream(p, std::ios::binary) << contents;
  return p.string();
}

// The error a call throws, with its category; fails the test if none is thrown.

// Independent parse of a seed file: x,y,tsdf,noise,nx,ny with sscanf, one row per line.
struct SeedRows {
  std::vector<double> x, y, tsdf, noise, nx, ny;
};
SeedRows parse_seed(const std::string& path) {
  SeedRows rows;
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    double v[6];
    REQUIRE(std::sscanf(line.c_str(), "%lf,%lf,%lf,%lf,%lf,%lf", &v[0], &v[1], &v[2], &v[3], &v[4], &v[5]) == 6);
    rows.x.push_back(v[0]);
    rows.y.push_back(v[1]);
    rows.tsdf.push_back(v[2]);
    rows.noise.push_back(v[3]);
    rows.nx.push_back(v[4]);
    rows.ny.push_back(v[5]);
  }
  return rows;
}

}  // namespace

TEST_CASE("seed-object observations load as they are", "[csv]") {
  for (const char* name : {"marker", "tape", "loofa", "stapler"}) {
    const std::string path = std::string(GPIS_SHARED_DIR) + "/data/seed-objects/" + name + "_observed.csv";
    if (!fs::exists(path)) {
      WARN("seed file absent, skipped: " << path);
      continue;
    }
    INFO(path);
    std::ifstream header_in(path);
    std::string header;
    std::getline(header_in, header);
    REQUIRE(header == "x,y,tsdf,noise,nx,ny");
    const SeedRows rows = parse_seed(path);
    const auto n = static_cast<Eigen::Index>(rows.x.size());
    REQUIRE(n > 0);

    // Default: the noise column is a variance (what the authors' code adds to K's diagonal).
    const auto data = read_training_csv(path);
    CHECK(data.dim == 2);
    REQUIRE(data.num_values() == n);
    CHECK(data.num_gradients() == 0);  // normals ignored by default
    for (Eigen::Index j = 0; j < n; ++j) {
      const auto k = static_cast<std::size_t>(j);
      // strtod/from_chars and sscanf both round to nearest: the values agree exactly.
      CHECK(data.X(0, j) == rows.x[k]);
      CHECK(data.X(1, j) == rows.y[k]);
      CHECK(data.y(j) == rows.tsdf[k]);
      CHECK(data.noise_var(j) == rows.noise[k]);
    }

    // The column as a standard deviation, and the normals as gradient observations.
    CsvOptions options;
    options.noise_meaning = CsvOptions::NoiseMeaning::StandardDeviation;
    options.normals = CsvOptions::Normals::Gradients;
    options.gradient_noise_std = 0.2;
    const auto with_grad = read_training_csv(path, options);
    std::vector<std::size_t> nonzero;
    for (std::size_t k = 0; k < rows.nx.size(); ++k)
      if (rows.nx[k] != 0.0 || rows.ny[k] != 0.0) nonzero.push_back(k);
    REQUIRE(with_grad.num_gradients() == static_cast<Eigen::Index>(nonzero.size()));
    for (Eigen::Index j = 0; j < n; ++j) {
      const double s = rows.noise[static_cast<std::size_t>(j)];
      CHECK(with_grad.noise_var(j) == s * s);
    }
    for (std::size_t a = 0; a < nonzero.size(); ++a) {
      const auto col = static_cast<Eigen::Index>(a);
      const std::size_t k = nonzero[a];
      CHECK(with_grad.grad_X(0, col) == rows.x[k]);
      CHECK(with_grad.grad_X(1, col) == rows.y[k]);
      CHECK(with_grad.grad(0, col) == rows.nx[k]);
      CHECK(with_grad.grad(1, col) == rows.ny[k]);
      CHECK(with_grad.grad_noise_var(col) == Approx(0.04).epsilon(1e-15));
    }

    // The same file as query points: its x,y columns, other columns ignored.
    const auto Q = read_points_csv(path, 2);
    REQUIRE(Q.cols() == n);
    CHECK(Q.row(0).transpose() == data.X.row(0).transpose());
  }
}

TEST_CASE("free column order, 3-D, comments, CRLF, duplicates, fixed noise", "[csv]") {
  const std::string path = write_fixture("good3d.csv",
                                         "# a comment line\r\n"
                                         "NZ, sdf ,z,y,x,nx,ny,noise\r\n"
                                         "0,0.5,3,2,1,0,0,0.01\r\n"
                                         "\r\n"
                                         "1,-0.25,3,2,1,0,0,0.04\r\n"  // a duplicate point: allowed
                                         "0,+1e-1,-3.5,2,1,1,0,2.5e-3\r\n");
  const auto data = read_training_csv(path);
  REQUIRE(data.dim == 3);
  REQUIRE(data.num_values() == 3);
  CHECK(data.X(0, 0) == 1.0);
  CHECK(data.X(1, 0) == 2.0);
  CHECK(data.X(2, 0) == 3.0);
  CHECK(data.X(2, 2) == -3.5);
  CHECK(data.y(0) == 0.5);
  CHECK(data.y(1) == -0.25);
  CHECK(data.y(2) == 0.1);
  CHECK(data.noise_var(2) == 2.5e-3);

  CsvOptions grads;
  grads.normals = CsvOptions::Normals::Gradients;
  const auto g = read_training_csv(path, grads);
  REQUIRE(g.num_gradients() == 2);  // rows 2 and 3 have a nonzero normal
  CHECK(g.grad(2, 0) == 1.0);
  CHECK(g.grad(0, 1) == 1.0);

  CsvOptions fixed;
  fixed.fixed_noise_std = 0.3;
  const auto f = read_training_csv(path, fixed);
  CHECK((f.noise_var.array() == 0.3 * 0.3).all());

  // No noise column is fine with a fixed noise.
  const std::string bare = write_fixture("bare.csv", "x,y,value\n0,0,1\n1,1,-1\n");
  CHECK(read_training_csv(bare, fixed).num_values() == 2);
}

TEST_CASE("malformed training files are rejected with file:line messages", "[csv]") {
  struct Case {
    std::string name, contents, located, what;
  };
  // located: the expected "file:line: " prefix (line of the problem, 1-based; the header is
  // line 1); an empty file has no line, "file: ".
  static const char kNpy[] = "\x93NUMPY\x01\x00v\x00{'descr': '<f8'}\n";
  static const char kPng[] = "\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR";
  const auto bytes = [](const auto& literal) { return std::string(literal, sizeof(literal) - 1); };
  const std::vector<Case> cases = {
      {"empty.csv", "", "empty.csv: ", "empty file"},
      {"blank.csv", "\n  \n# only a comment\n", "blank.csv: ", "empty file"},
      {"header_only.csv", "x,y,f,noise\n", "header_only.csv:1: ", "no data rows"},
      {"no_x.csv", "y,f,noise\n1,2,0.1\n", "no_x.csv:1: ", "missing column 'x'"},
      {"no_value.csv", "x,y,noise\n1,2,0.1\n", "no_value.csv:1: ", "missing value column"},
      {"two_values.csv", "x,y,f,sdf,noise\n1,2,0,0,0.1\n", "two_values.csv:1: ", "two value columns"},
      {"no_noise.csv", "x,y,f\n1,2,0\n", "no_noise.csv:1: ", "missing column 'noise'"},
      {"unknown.csv", "x,y,f,noise,colour\n1,2,0,0.1,3\n", "unknown.csv:1: ", "unknown column 'colour'"},
      {"twice.csv", "x,y,x,f,noise\n1,2,1,0,0.1\n", "twice.csv:1: ", "appears twice"},
      {"half_normal.csv", "x,y,f,noise,nx\n1,2,0,0.1,1\n", "half_normal.csv:1: ", "missing column 'ny'"},
      {"non_numeric.csv", "x,y,f,noise\n1,2,0,0.1\n1,two,0,0.1\n", "non_numeric.csv:3: ", "'two' is not a number"},
      {"trailing.csv", "x,y,f,noise\n1,2,0.5x,0.1\n", "trailing.csv:2: ", "'0.5x' is not a number"},
      {"empty_field.csv", "x,y,f,noise\n1,,0,0.1\n", "empty_field.csv:2: ", "'' is not a number"},
      {"nan.csv", "x,y,f,noise\n1,2,NaN,0.1\n", "nan.csv:2: ", "is not finite"},
      {"inf.csv", "x,y,f,noise\n# c\n1,2,0,0.1\n-inf,2,0,0.1\n", "inf.csv:4: ", "is not finite"},
      {"huge.csv", "x,y,f,noise\n1,2,1e999,0.1\n", "huge.csv:2: ", "out of the range"},
      {"few_fields.csv", "x,y,f,noise\n1,2,0\n", "few_fields.csv:2: ", "3 fields (expected 4"},
      {"many_fields.csv", "x,y,f,noise\n1,2,0,0.1,7\n", "many_fields.csv:2: ", "5 fields (expected 4"},
      {"zero_noise.csv", "x,y,f,noise\n1,2,0,0.1\n3,4,0,0\n", "zero_noise.csv:3: ", "is not positive"},
      {"negative_noise.csv", "x,y,f,noise\n1,2,0,-0.1\n", "negative_noise.csv:2: ", "is not positive"},
      // binary files given as CSVs: the header line is not text (an .npy file, a PNG)
      {"array.csv", bytes(kNpy), "array.csv:1: ", "header line holds binary data"},
      {"picture.csv", bytes(kPng), "picture.csv:1: ", "header line holds binary data"},
  };
  for (const Case& c : cases) {
    INFO(c.name << ": " << c.contents);
    const std::string path = write_fixture(c.name, c.contents);
    const gpis::Error e = error_of([&] { read_training_csv(path); });
    const std::string message = e.what();
    INFO(message);
    CHECK(e.category() == gpis::ErrorCategory::Input);
    // "dir/name.csv:LINE: what (expected ...)": the full path, then the line.
    const std::string prefix = (fixture_dir() / c.located).string();
    CHECK(message.rfind(prefix, 0) == 0);
    CHECK(message.find(c.what) != std::string::npos);
    CHECK(message.find("(expected") != std::string::npos);
    CHECK(message.find('\n') == std::string::npos);  // one line
  }
}

TEST_CASE("an unreadable file is an Input error naming it", "[csv]") {
  const std::string missing = (fixture_dir() / "does_not_exist.csv").string();
  const gpis::Error e = error_of([&] { read_training_csv(missing); });
  CHECK(e.category() == gpis::ErrorCategory::Input);
  CHECK(std::string(e.what()).rfind(missing + ": cannot open", 0) == 0);
}

TEST_CASE("query points: x,y[,z] columns, other columns ignored", "[csv]") {
  const std::string p2 = write_fixture("q2.csv", "id,y,x\n7,2,1\n8,-4,3.5\n");
  const auto Q = read_points_csv(p2, 2);
  REQUIRE(Q.rows() == 2);
  REQUIRE(Q.cols() == 2);
  CHECK(Q(0, 0) == 1.0);
  CHECK(Q(1, 0) == 2.0);
  CHECK(Q(0, 1) == 3.5);
  CHECK(Q(1, 1) == -4.0);

  const gpis::Error no_z = error_of([&] { read_points_csv(p2, 3); });
  CHECK(no_z.category() == gpis::ErrorCategory::Input);
  CHECK(std::string(no_z.what()).find("q2.csv:1: missing column 'z'") != std::string::npos);

  const std::string p3 = write_fixture("q3.csv", "x,y,z\n1,2,3\n");
  const gpis::Error z_in_2d = error_of([&] { read_points_csv(p3, 2); });
  CHECK(std::string(z_in_2d.what()).find("q3.csv:1: column 'z'") != std::string::npos);

  const std::string bad = write_fixture("qbad.csv", "x,y\n1,2\n1,inf\n");
  const gpis::Error e = error_of([&] { read_points_csv(bad, 2); });
  CHECK(std::string(e.what()).find("qbad.csv:3: column 'y': 'inf' is not finite") != std::string::npos);
}
