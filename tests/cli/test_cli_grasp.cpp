// `gpis grasp` end to end: a good run writes a finite JSON report; bad input gives a one-line
// error, the category's exit code and no output file.
#include <sys/wait.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "cli_runner.h"

namespace fs = std::filesystem;
using namespace gpis::cli_test;

namespace {

int lines_of(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

const std::string kGood = R"({"friction": 0.5, "workspace": {"lower": [1, 1], "upper": [25, 25]},
  "contacts": [{"start": [1, 12.7], "direction": [1, 0]}, {"start": [25, 12.7], "direction": [-1, 0]}]})";

}  // namespace

TEST_CASE("gpis grasp: a good run writes a finite report", "[cli_grasp]") {
  const fs::path g = scratch_root() / "good.json", report = scratch_root() / "report.json";
  std::ofstream(g) << kGood;
  const auto r = run_gpis("grasp --object marker --grasp '" + g.string() + "' --samples 100 --out '" + report.string() + "'");
  INFO(r.err);
  REQUIRE(r.code == 0);
  const auto j = nlohmann::json::parse(slurp(report));
  CHECK(j["status"] == "ok");
  CHECK(j["lines"].size() == 2);
  CHECK(j["monte_carlo"]["samples"] == 100);
  // No NaN anywhere: nlohmann writes a NaN as null.
  CHECK(slurp(report).find("null") == std::string::npos);
  CHECK(j["expected_quality"].get<double>() > -1.0);
}

TEST_CASE("gpis grasp: the bundled 3-D sphere's default grasp reaches force closure", "[cli_grasp]") {
  // Sphere of radius 0.2 at (0.5, 0.5, 0.5); the 3-D default grasp is two antipodal pairs of
  // lines through the centre, along x and along y.
  const fs::path report = scratch_root() / "sphere.json";
  const auto r = run_gpis("grasp --object sphere --samples 200 --restarts 0 --out '" + report.string() + "'");
  INFO(r.err);
  REQUIRE(r.code == 0);
  const std::string text = slurp(report);
  CHECK(text.find("null") == std::string::npos);  // nothing NaN
  const auto j = nlohmann::json::parse(text);
  REQUIRE(j["lines"].size() == 4);
  for (int i = 0; i < 4; ++i) {
    INFO("line " << i);
    const auto& line = j["lines"][i];
    const int axis = i / 2;
    const bool from_below = i % 2 == 0;
    const auto& t = line["t"];
    const double step = t[1].get<double>() - t[0].get<double>();
    // The first line point inside lies within one step past the true crossing.
    const double surface = from_below ? 0.3 : 0.7;
    const double contact = line["expected_contact"][axis].get<double>();
    CHECK(std::abs(contact - surface) <= step);
    // The inward normal points along the line's direction of travel.
    double norm2 = 0.0;
    for (int c = 0; c < 3; ++c) norm2 += std::pow(line["mean_normal"][c].get<double>(), 2);
    CHECK(std::sqrt(norm2) == Approx(1.0).epsilon(1e-9));
    const double along = line["mean_normal"][axis].get<double>() * (from_below ? 1.0 : -1.0);
    CHECK(along > 0.9);
  }
  CHECK(j["force_closure"] == true);
  CHECK(j["expected_quality"].get<double>() > 0.0);
  CHECK(j["monte_carlo"]["p_force_closure"].get<double>() > 0.9);
}

TEST_CASE("gpis grasp: bad input is one line, non-zero, and leaves no report", "[cli_grasp]") {
  const fs::path report = scratch_root() / "never.json";
  auto check = [&](const std::string& args, int code, const std::string& part) {
    const auto r = run_gpis(args + " --samples 10 --out '" + report.string() + "'");
    INFO(args << "\n" << r.err);
    CHECK(r.code == code);
    CHECK(lines_of(r.err) == 1);
    CHECK(r.err.find(part) != std::string::npos);
    CHECK_FALSE(fs::exists(report));
  };
  const fs::path tau = scratch_root() / "tau.json", one = scratch_root() / "one.json", outside = scratch_root() / "outside.json";
  std::ofstream(tau) << R"({"friction": 0, "workspace": {"lower": [1, 1], "upper": [25, 25]},
    "contacts": [{"start": [1, 12], "direction": [1, 0]}, {"start": [25, 12], "direction": [-1, 0]}]})";
  std::ofstream(one) << R"({"friction": 0.5, "workspace": {"lower": [1, 1], "upper": [25, 25]},
    "contacts": [{"start": [1, 12], "direction": [1, 0]}]})";
  std::ofstream(outside) << R"({"friction": 0.5, "workspace": {"lower": [1, 1], "upper": [25, 25]},
    "contacts": [{"start": [0, 12], "direction": [1, 0]}, {"start": [25, 12], "direction": [-1, 0]}]})";
  check("grasp --object marker --grasp '" + tau.string() + "'", 3, "friction");
  check("grasp --object marker --grasp '" + one.string() + "'", 3, "contacts");
  check("grasp --object marker --grasp '" + outside.string() + "'", 3, "outside the workspace");
  check("grasp --object marker --grasp '" + (scratch_root() / "missing.json").string() + "'", 3, "missing.json");
  check("grasp --object nosuchobject", 2, "nosuchobject");
  check("grasp --object marker --confidence 1.5", 2, "--confidence");
  check("grasp --object marker --plot x.jpg", 2, "--plot");
}
