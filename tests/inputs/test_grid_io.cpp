// Grid readers and writers: round trips, the numpy axis convention, the
// grid -> training conversion, and a malformed-fixture set (generated here).
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <utility>
#include <string>
#include <unistd.h>

#include "gpis/error.h"
#include "cli/cli_runner.h"
#include "gpis/inputs/grid_io.h"
#include "gpis/inputs/objects.h"

using namespace gpis::inputs;
namespace fs = std::filesystem;

using gpis::cli_test::TempDir;

namespace {

void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out << bytes;
}

std::string read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// An .npy file written independently of the library: version 1.0 header with the
// given dict text, then the raw data bytes.
std::string npy_bytes(const std::string& dict, const std::string& data, int major = 1) {
  std::string header = dict;
  const std::size_t prefix = major == 1 ? 10 : 12;
  while ((prefix + header.size() + 1) % 64 != 0) header += ' ';
  header += '\n';
  std::string out = "\x93NUMPY";
  out += static_cast<char>(major);
  out += '\0';
  if (major == 1) {
    const auto n = static_cast<std::uint16_t>(header.size());
    out.append(reinterpret_cast<const char*>(&n), 2);
  } else {
    const auto n = static_cast<std::uint32_t>(header.size());
    out.append(reinterpret_cast<const char*>(&n), 4);
  }
  return out + header + data;
}

template <typename T>
std::string raw(std::initializer_list<T> values) {
  std::string s;
  for (T v : values) s.append(reinterpret_cast<const char*>(&v), sizeof(T));
  return s;
}

// A grid with unequal sizes, a non-trivial origin and spacing, SDF values.
Grid sample_grid(int dim) {
  Grid g;
  g.dim = dim;
  if (dim == 2) {
    g.size = Eigen::Vector2i(7, 5);
    g.origin = Eigen::Vector2d(1.0, 1.0);
    g.spacing = Eigen::Vector2d(4.0, 6.0);
  } else {
    g.size = Eigen::Vector3i(6, 4, 3);
    g.origin = Eigen::Vector3d(0.1, -0.2, 0.3);
    g.spacing = Eigen::Vector3d(0.17, 0.25, 0.3);
  }
  g.values = signed_distance(dim == 2 ? "loofa" : "mug", g.points()) * (1.0 / 3.0);
  return g;
}

void check_same(const Grid& a, const Grid& b) {
  REQUIRE(a.dim == b.dim);
  CHECK(a.size == b.size);
  CHECK(a.origin == b.origin);
  CHECK(a.spacing == b.spacing);
  CHECK(a.values == b.values);
}

// The read must fail with an Input error whose message contains each fragment.
void expect_rejected(const std::string& path, bool npy, std::initializer_list<std::string> fragments) {
  try {
    if (npy) {
      read_npy_grid(path);
    } else {
      read_text_grid(path);
    }
    FAIL("expected " << path << " to be rejected");
  } catch (const gpis::Error& e) {
    INFO(e.what());
    CHECK(e.category() == gpis::ErrorCategory::Input);
    CHECK_THAT(e.what(), Catch::Contains(path));
    for (const auto& f : fragments) CHECK_THAT(e.what(), Catch::Contains(f));
    CHECK(std::string(e.what()).find('\n') == std::string::npos);  // one line
  }
}

}  // namespace

TEST_CASE("text grid round-trips", "[grid_io]") {
  TempDir tmp;
  for (int dim : {2, 3}) {
    const Grid g = sample_grid(dim);
    const std::string path = tmp.file("g" + std::to_string(dim) + ".grid");
    write_text_grid(path, g);
    check_same(g, read_text_grid(path));  // 17 significant digits: exact
  }
  // Comments, blank lines, keys in another order, values across lines, defaults.
  const std::string path = tmp.file("hand.grid");
  write_bytes(path,
              "# hand-written\n\ngpis-grid 1\ndim 2\nspacing 0.5 2 # comment\nsize 3 2\nvalues\n1 2\n3\n 4 5 6\n\n");
  const Grid h = read_text_grid(path);
  CHECK(h.size == Eigen::Vector2i(3, 2));
  CHECK(h.origin == Eigen::Vector2d(1.0, 1.0));
  CHECK(h.point(5) == Eigen::Vector2d(1.0 + 2 * 0.5, 1.0 + 1 * 2.0));  // index 5 = (i 2, j 1)
  CHECK(h.values(5) == 6.0);
}

TEST_CASE("npy round-trips in every supported layout", "[grid_io]") {
  TempDir tmp;
  for (int dim : {2, 3}) {
    const Grid g = sample_grid(dim);
    NpyReadOptions ro;
    ro.origin = g.origin;
    ro.spacing = g.spacing;
    for (bool fortran : {false, true}) {
      for (int version : {1, 2, 3}) {
        NpyWriteOptions wo;
        wo.fortran_order = fortran;
        wo.version = version;
        const std::string path = tmp.file("a.npy");
        write_npy_grid(path, g, wo);
        const std::string bytes = read_bytes(path);
        const std::size_t header_end = bytes.find('\n') + 1;
        CHECK(header_end % 64 == 0);  // data aligned as numpy does
        check_same(g, read_npy_grid(path, ro));
      }
    }
    NpyWriteOptions f4;
    f4.float32 = true;
    const std::string path = tmp.file("f4.npy");
    write_npy_grid(path, g, f4);
    const Grid r = read_npy_grid(path, ro);
    for (Eigen::Index i = 0; i < g.num_cells(); ++i) {
      REQUIRE(r.values(i) == static_cast<double>(static_cast<float>(g.values(i))));
    }
  }
}

TEST_CASE("npy axis convention: rows are y, columns are x", "[grid_io]") {
  // numpy a = arange(6.).reshape(2, 3): a[y][x] = 3 y + x. C order stores
  // 0 1 2 3 4 5; Fortran order stores the same array as 0 3 1 4 2 5.
  TempDir tmp;
  const std::string c_path = tmp.file("c.npy"), f_path = tmp.file("f.npy");
  write_bytes(c_path, npy_bytes("{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }",
                                raw<double>({0, 1, 2, 3, 4, 5})));
  write_bytes(f_path, npy_bytes("{'descr': '<f8', 'fortran_order': True, 'shape': (2, 3), }",
                                raw<double>({0, 3, 1, 4, 2, 5}), 2));
  for (const auto& path : {c_path, f_path}) {
    const Grid g = read_npy_grid(path);
    REQUIRE(g.size == Eigen::Vector2i(3, 2));  // nx = 3 columns, ny = 2 rows
    for (int y = 0; y < 2; ++y) {
      for (int x = 0; x < 3; ++x) CHECK(g.values(x + 3 * y) == 3.0 * y + x);
    }
    CHECK(g.point(4) == Eigen::Vector2d(2.0, 2.0));  // 1-based seed frame: x = 1 + 1, y = 1 + 1
  }
  // 3-D: shape (nz, ny, nx) = (2, 1, 2), a[z][y][x] = 10 z + x, float32.
  const std::string p3 = tmp.file("three.npy");
  write_bytes(p3, npy_bytes("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 1, 2), }",
                            raw<float>({0, 1, 10, 11})));
  const Grid g3 = read_npy_grid(p3);
  REQUIRE(g3.size == Eigen::Vector3i(2, 1, 2));
  CHECK(g3.values(1 + 2 * (0 + 1 * 1)) == 11.0);  // x 1, y 0, z 1
}

TEST_CASE("grid to training set: truncation, keep and thinning", "[grid_io]") {
  Grid g;
  g.dim = 2;
  g.size = Eigen::Vector2i(4, 3);
  g.origin = Eigen::Vector2d(1.0, 1.0);
  g.spacing = Eigen::Vector2d(1.0, 1.0);
  g.values.resize(12);
  g.values << 1.0, 1.0, 1.5, 1.0,   // j = 0
      0.5, -0.2, -1.0, 1.0,         // j = 1
      1.0, 0.1, 1.0, -3.0;          // j = 2
  GridTrainingOptions o;
  o.truncation = 1.0;
  o.noise_std = 0.1;
  GridSelection s;
  const auto all = grid_to_training(g, o, &s);
  CHECK(s.truncated == 9);  // |v| >= 1
  CHECK(s.kept == 12);
  CHECK(all.y(2) == 1.0);   // clamped to the truncation
  CHECK(all.y(11) == -1.0);
  CHECK(all.noise_var.isApproxToConstant(0.01));
  CHECK(all.X.col(6) == Eigen::Vector2d(3.0, 2.0));
  o.keep_truncated = false;
  const auto dropped = grid_to_training(g, o, &s);
  CHECK(s.kept == 3);
  CHECK(dropped.y == Eigen::Vector3d(0.5, -0.2, 0.1));
  o.keep_truncated = true;
  o.thin_truncated_stride = 2;  // truncated cells kept at (0,0), (2,0), (0,2), (2,2) -> 4
  grid_to_training(g, o, &s);
  CHECK(s.kept_truncated == 4);
  CHECK(s.kept == 7);
  o.truncation = std::numeric_limits<double>::infinity();
  grid_to_training(g, o, &s);
  CHECK(s.truncated == 0);
}

TEST_CASE("malformed text grids are rejected with file and line", "[grid_io]") {
  TempDir tmp;
  const std::string head = "gpis-grid 1\ndim 2\nsize 3 2\nvalues\n";
  struct Case {
    const char* name;
    std::string text;
    std::initializer_list<std::string> fragments;
  };
  const Case cases[] = {
      {"empty", "", {"empty file"}},
      {"magic", "grid 1\n", {":1:", "gpis-grid"}},
      {"version", "gpis-grid 2\n", {":1:", "version"}},
      {"no_values", "gpis-grid 1\ndim 2\nsize 3 2\n", {"values"}},
      {"truncated", head + "1 2 3\n4\n", {":6:", "4 of 6 values", "truncated"}},
      {"too_many", head + "1 2 3\n4 5 6 7\n", {":6:", "more values", "do not match"}},
      {"nan", head + "1 2 3\n4 nan 6\n", {":6:", "not finite"}},
      {"inf", head + "1 2 inf\n4 5 6\n", {":5:", "not finite"}},
      {"word", head + "1 2 x3\n4 5 6\n", {":5:", "not a number"}},
      {"size_count", "gpis-grid 1\ndim 3\nsize 3 2\n", {":3:", "expected 3"}},
      {"size_zero", "gpis-grid 1\ndim 2\nsize 3 0\n", {":3:", ">= 1"}},
      {"spacing", "gpis-grid 1\ndim 2\nsize 3 2\nspacing 1 -1\nvalues\n", {":4:", "> 0"}},
      {"unknown_key", "gpis-grid 1\ndim 2\ncolour red\n", {":3:", "unknown header key"}},
      {"dim", "gpis-grid 1\ndim 4\n", {":2:", "dim"}},
      {"twice", "gpis-grid 1\ndim 2\nsize 3 2\nsize 3 2\n", {":4:", "twice"}},
      {"no_size", "gpis-grid 1\ndim 2\nvalues\n1\n", {":3:", "size"}},
  };
  for (const Case& c : cases) {
    const std::string path = tmp.file(std::string(c.name) + ".grid");
    write_bytes(path, c.text);
    INFO(c.name);
    expect_rejected(path, false, c.fragments);
  }
  expect_rejected(tmp.file("missing.grid"), false, {"cannot open"});
}

TEST_CASE("malformed npy files are rejected with file and byte offset", "[grid_io]") {
  TempDir tmp;
  const std::string ok_dict = "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }";
  const std::string six = raw<double>({0, 1, 2, 3, 4, 5});
  const std::string good = npy_bytes(ok_dict, six);  // header to byte 128, then 48 data bytes
  struct Case {
    const char* name;
    std::string bytes;
    std::initializer_list<std::string> fragments;
  };
  const Case cases[] = {
      {"short", "\x93NUM", {"byte 0", "not a .npy"}},
      {"magic", "PK\x03\x04 not numpy at all", {"byte 0", "not a .npy"}},
      {"version", std::string("\x93NUMPY\x04\x00", 8) + std::string(60, ' '), {"byte 6", "version 4.0"}},
      {"header_past_end", good.substr(0, 40), {"byte 8", "runs past the end"}},
      {"truncated_data", good.substr(0, good.size() - 5), {"byte 171", "truncated", "needs 48"}},
      {"shape_lies_big",
       npy_bytes("{'descr': '<f8', 'fortran_order': False, 'shape': (3, 3), }", six), {"truncated", "needs 72"}},
      {"shape_lies_small",
       npy_bytes("{'descr': '<f8', 'fortran_order': False, 'shape': (2, 2), }", six), {"byte 160", "16 bytes after"}},
      {"dtype_int", npy_bytes("{'descr': '<i4', 'fortran_order': False, 'shape': (2, 3), }", six),
       {"byte 10", "'<i4'", "not supported"}},
      {"big_endian", npy_bytes("{'descr': '>f8', 'fortran_order': False, 'shape': (2, 3), }", six),
       {"'>f8'", "not supported"}},
      {"one_d", npy_bytes("{'descr': '<f8', 'fortran_order': False, 'shape': (6,), }", six), {"(6,)", "2-D"}},
      {"zero_dim", npy_bytes("{'descr': '<f8', 'fortran_order': False, 'shape': (0, 3), }", ""), {">= 1"}},
      {"nan", npy_bytes(ok_dict, raw<double>({0, 1, 2, 3, std::nan(""), 5})), {"byte 160", "(1, 1)", "not finite"}},
      {"no_shape", npy_bytes("{'descr': '<f8', 'fortran_order': False, }", six), {"'shape'"}},
      {"bad_fortran", npy_bytes("{'descr': '<f8', 'fortran_order': 0, 'shape': (2, 3), }", six),
       {"fortran_order"}},
  };
  for (const Case& c : cases) {
    const std::string path = tmp.file(std::string(c.name) + ".npy");
    write_bytes(path, c.bytes);
    INFO(c.name);
    expect_rejected(path, true, c.fragments);
  }
  // The well-formed one reads.
  write_bytes(tmp.file("good.npy"), good);
  CHECK(read_npy_grid(tmp.file("good.npy")).values(5) == 5.0);
}

TEST_CASE("writers refuse inconsistent grids and leave no file", "[grid_io]") {
  TempDir tmp;
  Grid g = sample_grid(2);
  g.values.conservativeResize(g.values.size() - 1);
  CHECK_THROWS_AS(write_text_grid(tmp.file("bad.grid"), g), gpis::Error);
  CHECK_THROWS_AS(write_npy_grid(tmp.file("bad.npy"), g), gpis::Error);
  CHECK(!fs::exists(tmp.file("bad.grid")));
  CHECK(!fs::exists(tmp.file("bad.npy")));
  g = sample_grid(2);
  g.values(3) = std::numeric_limits<double>::infinity();
  CHECK_THROWS_AS(write_text_grid(tmp.file("inf.grid"), g), gpis::Error);
}

TEST_CASE("grid readers survive mutated files", "[grid_io]") {
  // 1500 mutants of a valid file each (random byte overwrites, insertions and
  // truncations, fixed seed): every read either succeeds with a valid grid or
  // throws gpis::Error; nothing else (run under the sanitizers for memory errors).
  TempDir tmp;
  const Grid g = sample_grid(2);
  const std::string text_path = tmp.file("base.grid"), npy_path = tmp.file("base.npy");
  write_text_grid(text_path, g);
  write_npy_grid(npy_path, g);
  std::mt19937_64 rng(2024);
  for (const auto& [base_path, npy] : {std::pair{text_path, false}, std::pair{npy_path, true}}) {
    const std::string base = read_bytes(base_path);
    static const char npy_chars[] = "\x00\xff\x93()',:01239.-eE TrueFals\n";
    const std::string alphabet =
        npy ? std::string(npy_chars, sizeof(npy_chars) - 1) : std::string("0123456789.-+eEnaif #\n xyz");
    int accepted = 0;
    for (int k = 0; k < 1500; ++k) {
      std::string m = base;
      const int edits = 1 + static_cast<int>(rng() % 4);
      for (int e = 0; e < edits; ++e) {
        const std::size_t at = rng() % (npy && rng() % 2 ? std::min<std::size_t>(m.size(), 140) : m.size());
        switch (rng() % 4) {
          case 0: m[at] = static_cast<char>(rng() % 256); break;
          case 1: m[at] = alphabet[rng() % alphabet.size()]; break;
          case 2: m.insert(at, 1, alphabet[rng() % alphabet.size()]); break;
          default: m.resize(at); break;
        }
        if (m.empty()) break;
      }
      const std::string path = tmp.file(npy ? "mutant.npy" : "mutant.grid");
      write_bytes(path, m);
      try {
        const Grid r = npy ? read_npy_grid(path) : read_text_grid(path);
        REQUIRE_NOTHROW(r.validate());
        ++accepted;
      } catch (const gpis::Error& e) {
        REQUIRE(e.category() == gpis::ErrorCategory::Input);
      }
    }
    CHECK(accepted < 1500);  // the mutations do break files
  }
}
