// Replays every input the fuzzers ever crashed on (tests/fuzz/regressions/<target>/)
// through the same calls the fuzz target makes, in the normal build: each must
// now either load or throw gpis::Error; any other exception fails the test (and
// a memory error is caught by the sanitized build, scripts/sanitize.sh).
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "gpis/error.h"
#include "gpis/gp/csv_reader.h"
#include "gpis/gp/model_io.h"
#include "gpis/inputs/grid_io.h"
#include "gpis/inputs/mesh.h"
#include "gpis/inputs/point_cloud.h"

namespace fs = std::filesystem;

namespace {

std::string read_all(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

template <class F>
void expect_clean(F&& load) {
  try {
    load();
  } catch (const gpis::Error&) {
    // the documented outcome for bad input
  }
}

// The calls of tests/fuzz/<target>.cpp, on a file instead of a buffer.
void replay(const std::string& target, const fs::path& file) {
  const std::string path = file.string();
  const std::string bytes = read_all(file);
  if (target == "fuzz_csv_training") {
    expect_clean([&] { gpis::gp::read_training_csv(path).validate(); });
    gpis::gp::CsvOptions options;
    options.noise_meaning = gpis::gp::CsvOptions::NoiseMeaning::StandardDeviation;
    options.fixed_noise_std = 0.1;
    options.normals = gpis::gp::CsvOptions::Normals::Gradients;
    expect_clean([&] { gpis::gp::read_training_csv(path, options).validate(); });
  } else if (target == "fuzz_csv_points") {
    for (int dim : {2, 3}) {
      expect_clean([&] {
        const auto points = gpis::gp::read_points_csv(path, dim);  // outside CHECK: Catch would swallow the throw
        CHECK(points.allFinite());
      });
    }
  } else if (target == "fuzz_model_json") {
    expect_clean([&] {
      const auto loaded = gpis::gp::model_from_json(bytes, path);  // outside CHECK: Catch would swallow the throw
      CHECK(loaded.gp);
    });
  } else if (target == "fuzz_text_grid") {
    expect_clean([&] {
      const auto grid = gpis::inputs::read_text_grid(path);
      grid.validate(path);
      gpis::inputs::GridTrainingOptions options;
      options.truncation = 1.0;
      options.thin_truncated_stride = 2;
      gpis::inputs::grid_to_training(grid, options).validate();
    });
  } else if (target == "fuzz_npy") {
    expect_clean([&] { gpis::inputs::read_npy_grid(path).validate(path); });
  } else if (target == "fuzz_point_cloud") {
    expect_clean([&] { gpis::inputs::parse_ply_cloud(bytes, path).validate(path); });
    expect_clean([&] { gpis::inputs::parse_pcd_cloud(bytes, path).validate(path); });
    expect_clean([&] { gpis::inputs::parse_xyz_cloud(bytes, path).validate(path); });
  } else if (target == "fuzz_mesh") {
    expect_clean([&] { gpis::inputs::parse_obj_mesh(bytes, path).validate(path); });
    expect_clean([&] { gpis::inputs::parse_stl_mesh(bytes, path).validate(path); });
    expect_clean([&] { gpis::inputs::parse_ply_mesh(bytes, path).validate(path); });
  } else if (target == "fuzz_wrench_set") {
    // Replayed by tests/grasp/test_expanding_polytope.cpp: these tests do not link libgrasp.
    SUCCEED("fuzz_wrench_set inputs are replayed by the grasp tests");
  } else {
    FAIL("regressions folder for an unknown fuzz target '" << target << "'");
  }
}

}  // namespace

TEST_CASE("fuzz regressions: every kept crash input now fails cleanly", "[inputs][fuzz]") {
  const fs::path root = fs::path(GPIS_SOURCE_DIR) / "tests" / "fuzz" / "regressions";
  REQUIRE(fs::is_directory(root));
  int replayed = 0;
  for (const auto& target : fs::directory_iterator(root)) {
    if (!target.is_directory()) continue;
    for (const auto& input : fs::directory_iterator(target.path())) {
      INFO(input.path().string());
      CHECK_NOTHROW(replay(target.path().filename().string(), input.path()));
      ++replayed;
    }
  }
  CHECK(replayed >= 1);  // at least the model loader's number-overflow input
}
