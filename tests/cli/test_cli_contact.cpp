// `gpis contact` end to end: 3-D observations (a noisy signed distance of a sphere, and the
// bundled sphere), --method line|conditional, and bad input (one line, non-zero exit, no output).
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "cli_runner.h"

namespace fs = std::filesystem;
using json = nlohmann::json;
using namespace gpis::cli_test;

namespace {

// Noisy signed distance |x| - 1 of the unit sphere: a 5 x 5 x 5 grid over [-2, 2]^3 and 30
// points on the surface (Fibonacci sphere), noise N(0, 0.1^2) (Box-Muller on mt19937_64, so the
// file is the same with every standard library), noise column 0.01.
fs::path sphere_csv() {
  const fs::path p = scratch_root() / "sphere.csv";
  if (fs::exists(p)) return p;
  std::mt19937_64 rng(7);
  auto gauss = [&rng] {
    const double u1 = (static_cast<double>(rng() >> 11) + 0.5) * 0x1.0p-53;
    const double u2 = static_cast<double>(rng() >> 11) * 0x1.0p-53;
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
  };
  std::ofstream f(p);
  f.precision(17);
  f << "x,y,z,f,noise\n";
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j)
      for (int k = 0; k < 5; ++k) {
        const double x = -2.0 + i, y = -2.0 + j, z = -2.0 + k;
        f << x << ',' << y << ',' << z << ',' << std::sqrt(x * x + y * y + z * z) - 1.0 + 0.1 * gauss() << ",0.01\n";
      }
  for (int s = 0; s < 30; ++s) {
    const double z = 1.0 - 2.0 * (s + 0.5) / 30.0, r = std::sqrt(1.0 - z * z), phi = s * M_PI * (3.0 - std::sqrt(5.0));
    f << r * std::cos(phi) << ',' << r * std::sin(phi) << ',' << z << ',' << 0.1 * gauss() << ",0.01\n";
  }
  return p;
}

// The line through the sphere CSV's workspace used below: from (-1.9, 0.2, -0.1) along +x.
const char* kSphereLine = "--start=-1.9,0.2,-0.1 --direction 1,0,0 --points 40 --samples 20000 --no-paper --length-scale 1";

json run_sphere(const std::string& extra, const std::string& name) {
  const fs::path out = scratch_root() / (name + ".json");
  const Result r = run_gpis("contact --data " + quoted(sphere_csv()) + " " + kSphereLine + " " + extra + " --out " + quoted(out));
  INFO("stderr: " << r.err);
  REQUIRE(r.code == 0);
  REQUIRE(fs::exists(out));
  return json::parse(slurp(out));
}

std::vector<double> vec(const json& j) { return j.get<std::vector<double>>(); }

double dist(const std::vector<double>& a, const std::vector<double>& b) {
  double s = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) s += (a[i] - b[i]) * (a[i] - b[i]);
  return std::sqrt(s);
}

// The contact bins plus P(miss) sum to 1. The estimator telescopes (P(first = k) = prefix(k-1) -
// prefix(k), P(miss) = prefix(T-1)), so the sum is 1 up to round-off, except that a bin whose
// mean over the shifts came out negative is clipped to 0; such a bin's true value is >= 0, so the
// clipped amount is within a few of its standard errors. Tolerance: round-off plus 4 standard
// errors of every bin reported as 0.
void check_sums_to_one(const json& contact) {
  const auto p = vec(contact["exact_3b"]), se = vec(contact["exact_3b_std_error"]);
  REQUIRE(p.size() == se.size());
  double sum = contact["p_miss"].get<double>(), clipped = 0.0;
  for (std::size_t k = 0; k < p.size(); ++k) {
    CHECK(p[k] >= 0.0);
    CHECK(p[k] <= 1.0);
    sum += p[k];
    if (p[k] == 0.0) clipped += 4.0 * se[k];
  }
  INFO("sum " << sum << ", clipping allowance " << clipped);
  CHECK(std::abs(sum - 1.0) <= 1e-12 + clipped);
}

}  // namespace

TEST_CASE("gpis contact: 3-D observations of a noisy sphere", "[cli_contact]") {
  const json j = run_sphere("", "default");
  CHECK(j["dimension"] == 3);
  CHECK(j["contact"]["method"] == "conditional");  // the default (issue 20)
  CHECK(j["contact"]["tolerance_met"] == true);
  CHECK(j["figure"]["available"] == false);
  CHECK(j["figure"]["reason"].get<std::string>().find("2-D only") != std::string::npos);
  CHECK(j["normals"]["bins"] == 18 * 36);
  CHECK(j["normals"]["bin_centre"].size() == 18 * 36);
  CHECK(j["line"]["T"] == 40);
  check_sums_to_one(j["contact"]);
  // The line hits the sphere: no miss.
  CHECK(j["contact"]["p_miss"].get<double>() < 1e-3);
  // The true crossing: |(x, 0.2, -0.1)| = 1 at x = -sqrt(0.95). The discrete estimator reports
  // the first line point with f <= 0, up to one step past the crossing; c_bar must lie within
  // that step plus twice the spread E||c - c_bar|| the tool itself reports.
  const std::vector<double> crossing = {-std::sqrt(0.95), 0.2, -0.1};
  const double step = j["line"]["step"].get<double>();
  const auto c_bar = vec(j["grasp_parameters"]["c_bar"]);
  const double spread = j["grasp_parameters"]["expected_contact_deviation"].get<double>();
  INFO("c_bar " << c_bar[0] << "," << c_bar[1] << "," << c_bar[2] << " spread " << spread << " step " << step);
  CHECK(dist(c_bar, crossing) <= step + 2.0 * spread);
  CHECK(c_bar[0] >= crossing[0] - 2.0 * spread);  // not before the crossing (beyond the spread)
  // The inward normal there is -x / |x|.
  const auto n_bar = vec(j["grasp_parameters"]["n_bar"]);
  CHECK(-(n_bar[0] * crossing[0] + n_bar[1] * crossing[1] + n_bar[2] * crossing[2]) > 0.95);
  double normal_total = 0.0;
  for (double p : vec(j["normals"]["analytic"])) normal_total += p;
  CHECK(normal_total == Approx(1.0).margin(1e-9));
  // The expected volume of the unit sphere is 4/3 pi (coarse grid, noisy fit: 15%).
  CHECK(j["center_of_mass"]["resolution"] == 20);
  CHECK(j["center_of_mass"]["expected_volume"].get<double>() == Approx(4.0 / 3.0 * M_PI).epsilon(0.15));
  // Monte Carlo agrees with the analytic contact distribution.
  CHECK(j["validation"]["contact_3b"]["total_variation"].get<double>() < 0.02);
}

TEST_CASE("gpis contact: --method conditional is recorded and agrees with line", "[cli_contact]") {
  const json line = run_sphere("--method line", "line_explicit");
  const json cond = run_sphere("--method conditional", "conditional");
  CHECK(line["contact"]["method"] == "line");
  CHECK(cond["contact"]["method"] == "conditional");
  CHECK(cond["contact"].contains("factor_rank"));
  check_sums_to_one(cond["contact"]);
  // Bin by bin within 5 combined standard errors. The line-order estimator gives exact zeros
  // (standard error 0) in far-tail bins where the conditional one finds ~1e-7: 1e-5 absolute.
  const auto pl = vec(line["contact"]["exact_3b"]), pc = vec(cond["contact"]["exact_3b"]);
  const auto sl = vec(line["contact"]["exact_3b_std_error"]), sc = vec(cond["contact"]["exact_3b_std_error"]);
  REQUIRE(pl.size() == pc.size());
  for (std::size_t k = 0; k < pl.size(); ++k) {
    INFO("bin " << k << ": line " << pl[k] << " +- " << sl[k] << ", conditional " << pc[k] << " +- " << sc[k]);
    CHECK(std::abs(pl[k] - pc[k]) <= 5.0 * std::hypot(sl[k], sc[k]) + 1e-5);
  }
  const double ml = line["contact"]["p_miss"], mc = cond["contact"]["p_miss"];
  CHECK(std::abs(ml - mc) <= 5.0 * std::hypot(line["contact"]["p_miss_std_error"].get<double>(),
                                              cond["contact"]["p_miss_std_error"].get<double>()) + 1e-5);
  // The grasp parameters follow: c_bar within a tenth of a step.
  CHECK(dist(vec(line["grasp_parameters"]["c_bar"]), vec(cond["grasp_parameters"]["c_bar"])) <=
        0.1 * line["line"]["step"].get<double>());
}

TEST_CASE("gpis contact: --threads changes nothing but the thread count", "[cli_contact]") {
  const json one = run_sphere("--method conditional", "threads_1");
  const json two = run_sphere("--method conditional --threads 2", "threads_2");
  CHECK(two["contact"]["threads"] == 2);
  CHECK(one["contact"]["exact_3b"] == two["contact"]["exact_3b"]);
  CHECK(one["contact"]["p_miss"] == two["contact"]["p_miss"]);
  CHECK(one["normals"]["analytic"] == two["normals"]["analytic"]);
  CHECK(one["normals"]["model"].get<std::string>().find("conditional pass") != std::string::npos);
}

TEST_CASE("gpis contact: one fit path with gpis grasp (rendering, resolution, workspace, fit report)", "[cli_contact]") {
  const fs::path c = scratch_root() / "one_path_contact.json", g = scratch_root() / "one_path_grasp.json";
  const Result rc = run_gpis("contact --object sphere --start 0.05,0.5,0.5 --direction 1,0,0 --points 30 --samples 2000 "
                             "--no-paper --out " + quoted(c));
  INFO("contact: " << rc.err);
  REQUIRE(rc.code == 0);
  const Result rg = run_gpis("grasp --object sphere --views 0 --samples 0 --restarts 0 --out " + quoted(g));  // contact's grid
  INFO("grasp: " << rg.err);
  REQUIRE(rg.code == 0);
  const json jc = json::parse(slurp(c)), jg = json::parse(slurp(g));
  // The same rendering (gpis grasp's default 12 nodes in 3-D) and observations, the same workspace.
  CHECK(jc["input"]["resolution"] == 12);
  CHECK(jc["fit"]["observations"] == jg["fit"]["observations"]);
  CHECK(jc["workspace"]["lower"] == jg["grasp"]["workspace"]["lower"]);
  CHECK(jc["workspace"]["upper"] == jg["grasp"]["workspace"]["upper"]);
  CHECK(jc["hyperparameters"]["grid_cell"].get<double>() == Approx(1.0 / 11.0));
  // The SE kernel on dense, with contact's fixed hyperparameters (2 cells, 1 cell), as reported.
  CHECK(jc["fit"]["solver"] == "dense");
  CHECK(jc["fit"]["kernel"] == "se");
  CHECK(jc["hyperparameters"]["method"] == "fixed (not fitted): as given");
  CHECK(jc["hyperparameters"]["log_values"][0].get<double>() == Approx(std::log(1.0 / 11.0)));
  CHECK(jc["hyperparameters"]["log_values"][1].get<double>() == Approx(std::log(2.0 / 11.0)));
}

TEST_CASE("gpis contact: the bundled 3-D sphere", "[cli_contact]") {
  const fs::path out = scratch_root() / "bundled.json";
  // 9^3 TSDF nodes (occluded view): a small fit. Sphere of radius 0.2 m at (0.5, 0.5, 0.5).
  const Result r = run_gpis("contact --object sphere --resolution 9 --start 0.05,0.52,0.48 --direction 1,0,0 --points 40 "
                        "--samples 20000 --no-paper --method conditional --out " + quoted(out));
  INFO("stderr: " << r.err);
  REQUIRE(r.code == 0);
  const json j = json::parse(slurp(out));
  CHECK(j["dimension"] == 3);
  CHECK(j["input"]["object"] == "sphere");
  CHECK(j["input"]["resolution"] == 9);
  CHECK(j["contact"]["method"] == "conditional");
  CHECK(j["hyperparameters"]["grid_cell"].get<double>() == Approx(0.125));
  check_sums_to_one(j["contact"]);
  const std::vector<double> crossing = {0.5 - std::sqrt(0.04 - 0.0004 - 0.0004), 0.52, 0.48};
  const double step = j["line"]["step"].get<double>();
  const double spread = j["grasp_parameters"]["expected_contact_deviation"].get<double>();
  CHECK(dist(vec(j["grasp_parameters"]["c_bar"]), crossing) <= step + 2.0 * spread);
}

TEST_CASE("gpis contact: 2-D keeps its figure and defaults to the conditional method", "[cli_contact]") {
  const fs::path out = scratch_root() / "marker.json";
  const Result r = run_gpis("contact --object marker --start 1,12.7 --direction 1,0 --points 40 --samples 20000 --no-paper "
                        "--com-resolution 20 --out " + quoted(out));
  INFO("stderr: " << r.err);
  REQUIRE(r.code == 0);
  const json j = json::parse(slurp(out));
  CHECK(j["dimension"] == 2);
  CHECK(j["contact"]["method"] == "conditional");
  CHECK(j["contact"]["tv_tolerance"] == 1e-3);
  CHECK(j["figure"]["available"] == true);
  CHECK(j["normals"]["bin_centre_angle"].size() == 72);
  CHECK(j["center_of_mass"].contains("expected_area"));
  check_sums_to_one(j["contact"]);
}

TEST_CASE("gpis contact: bad input is one line, non-zero, and leaves no report", "[cli_contact]") {
  struct Case {
    std::string args;
    std::vector<std::string> message;
  };
  const std::string csv = quoted(sphere_csv());
  const std::vector<Case> cases = {
      {"--object marker --start 1,12.7 --direction 1,0 --method fast", {"--method", "'fast'", "line or conditional"}},
      {"--data " + csv + " " + kSphereLine + " --method LINE", {"--method", "'LINE'"}},
      {"--data " + csv + " " + kSphereLine + " --method ''", {"--method", "unknown method ''"}},
      {"--data " + csv + " " + kSphereLine + " --plot " + quoted(scratch_root() / "p.png"), {"--plot", "2-D only"}},
      {"--data " + csv + " --start=-1.9,0.2 --direction 1,0", {"--start", "3-D"}},
      {"--data " + csv + " --start=-1.9,0.2,-0.1 --direction 1,0", {"--direction", "3-D"}},
      {"--data " + csv + " " + kSphereLine + " --resolution 9", {"--resolution", "--object only"}},
      {"--object sphere --resolution 99 --start 0.05,0.5,0.5 --direction 1,0,0", {"--resolution", "4..40"}},
      {"--data " + csv + " " + kSphereLine + " --threads -1", {"--threads", ">= 0"}},
  };
  for (const Case& c : cases) {
    const fs::path out = scratch_root() / "bad.json";
    const Result r = run_gpis("contact " + c.args + " --out " + quoted(out));
    INFO("gpis contact " << c.args);
    INFO("stderr: " << r.err);
    CHECK(r.code != 0);
    CHECK(r.code == 2);  // usage
    CHECK(r.err.rfind("gpis: error: ", 0) == 0);
    CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
    for (const auto& part : c.message) CHECK(r.err.find(part) != std::string::npos);
    CHECK_FALSE(fs::exists(out));
  }
  // --help documents the flag and the 3-D limits.
  const Result help = run_gpis("contact --help");
  CHECK(help.code == 0);
  CHECK(help.out.find("--method") != std::string::npos);
  CHECK(help.out.find("conditional|line") != std::string::npos);
  CHECK(help.out.find("no figure in 3-D") != std::string::npos);
}
