// The fit_object flags end to end (issue 16): --kernel and --solver auto, --resolution, and bad
// input refused in one line before any work (exit 2 for flags, 3 for data with no volume).
#include <catch2/catch.hpp>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "cli/cli_runner.h"

namespace fs = std::filesystem;
using json = nlohmann::json;

using gpis::cli_test::fresh_dir;
using gpis::cli_test::Result;
using gpis::cli_test::run_gpis;

namespace {

void check_one_line(const Result& r, int code, const std::string& needle) {
  INFO("stderr: " << r.err);
  CHECK(r.code == code);
  CHECK(r.out.empty());
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  CHECK(r.err.find(needle) != std::string::npos);
}

}  // namespace

TEST_CASE("cli fit_object: a kernel the solver cannot use is refused naming both, exit 2", "[cli][fit_object]") {
  for (const char* command : {"grasp", "rank"}) {
    INFO(command);
    const Result r = run_gpis(std::string(command) + " --object circle --solver sparse --kernel se");
    check_one_line(r, 2, "--kernel se cannot be used with --solver sparse");
  }
  check_one_line(run_gpis("grasp --object circle --kernel nonesuch"), 2, "--kernel: unknown kernel 'nonesuch'");
  check_one_line(run_gpis("grasp --object circle --resolution 1"), 2, "--resolution");
}

TEST_CASE("cli fit_object: points on a plane or a line have no volume to fit, exit 3", "[cli][fit_object]") {
  const fs::path dir = fresh_dir("fit_object");
  {
    std::ofstream f(dir / "plane.csv");  // the tilted plane z = x + y: its bounding box has a volume
    f << "x,y,z,f,noise\n";
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) f << i << ',' << j << ',' << i + j << ',' << (i + j) % 2 << ",0.01\n";
  }
  {
    std::ofstream f(dir / "line.csv");  // the tilted line y = 2x in 2-D
    f << "x,y,f,noise\n";
    for (int i = 0; i < 6; ++i) f << i << ',' << 2 * i << ',' << i % 2 << ",0.01\n";
  }
  const fs::path plane = dir / "plane.csv", line = dir / "line.csv";
  check_one_line(run_gpis("grasp --data '" + plane.string() + "' --samples 0"), 3, "plane.csv: the observations lie on a plane or a line (no volume to fit)");
  check_one_line(run_gpis("grasp --data '" + line.string() + "' --samples 0"), 3, "line.csv: the observations lie on a line (no volume to fit)");
  check_one_line(run_gpis("grasp --data '" + line.string() + "' --resolution 20"), 2, "--resolution applies to bundled objects");
}

TEST_CASE("cli fit_object: --resolution renders the bundled object finer, the report says what auto picked",
          "[cli][fit_object]") {
  const Result coarse = run_gpis("grasp --object circle --samples 0 --restarts 0 --resolution 15 --json");
  const Result fine = run_gpis("grasp --object circle --samples 0 --restarts 0 --json");
  INFO(coarse.err << fine.err);
  REQUIRE(coarse.code == 0);
  REQUIRE(fine.code == 0);
  const json c = json::parse(coarse.out), f = json::parse(fine.out);
  CHECK(c["fit"]["observations"].get<long>() < f["fit"]["observations"].get<long>());
  CHECK(f["fit"]["solver"] == "dense");
  CHECK(f["fit"]["kernel"] == "se");
  CHECK(f["fit"]["reason"].get<std::string>().find("auto: ") == 0);
}

TEST_CASE("cli fit_object: --views sees a bundled object with depth cameras, the report says so and names the prior",
          "[cli][fit_object]") {
  const Result r = run_gpis("grasp --object circle --views 2 --samples 0 --restarts 0 --json");
  INFO(r.err);
  REQUIRE(r.code == 0);
  const json j = json::parse(r.out);
  CHECK(j["fit"]["observed_as"].get<std::string>().find("2 depth views") == 0);
  CHECK(j["fit"]["prior_mean"].get<std::string>().find("ellipsoid of the") != std::string::npos);
  for (const auto& line : j["lines"]) CHECK(line["p_miss"].get<double>() < 1e-6);
  // The TSDF grid is the default, with the largest observed value as its prior mean.
  const Result grid = run_gpis("grasp --object circle --samples 0 --restarts 0 --json");
  REQUIRE(grid.code == 0);
  const json g = json::parse(grid.out);
  CHECK(g["fit"]["observed_as"].get<std::string>().find("tsdf grid, 25 nodes per axis") == 0);
  CHECK(g["fit"]["prior_mean"].get<std::string>().find("a TSDF") != std::string::npos);
  // Bad input: --views on a CSV, or out of range, in one line.
  const fs::path dir = fresh_dir("fit_object_views");
  const Result render = run_gpis("render --object box --source depth --views 2 --interior-samples 1 --rays 16 --out '" +
                                 (dir / "box.csv").string() + "'");
  REQUIRE(render.code == 0);
  CHECK(render.out.find("(2 views)") != std::string::npos);
  CHECK(render.out.find(" 0 interior points") == std::string::npos);
  check_one_line(run_gpis("grasp --data '" + (dir / "box.csv").string() + "' --views 2"), 2,
                 "--views applies to bundled objects");
  check_one_line(run_gpis("grasp --object circle --views 65"), 2, "--views: expected 0");
  check_one_line(run_gpis("grasp --object circle --prior-mean sphere"), 2, "--prior-mean: expected auto, max, ellipsoid, zero or a finite number (got 'sphere')");
}
