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
#include "gpis/inputs/objects.h"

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
  // Sphere of radius 0.2 at (0.5, 0.5, 0.5), seen by the default 4 depth cameras; the 3-D default
  // grasp is one parallel jaw along x through the centre with soft fingers (patch radius 1% of the
  // 1 m workspace: gamma = (2/3) 0.5 0.01). Two point contacts could not reach force closure.
  const fs::path report = scratch_root() / "sphere.json";
  const auto r = run_gpis("grasp --object sphere --samples 100 --restarts 0 --out '" + report.string() + "'");
  INFO(r.err);
  REQUIRE(r.code == 0);
  const std::string text = slurp(report);
  CHECK(text.find("null") == std::string::npos);  // nothing NaN
  const auto j = nlohmann::json::parse(text);
  CHECK(j["contact_model"] == "soft_finger");
  CHECK_THAT(j["fit"]["observed_as"].get<std::string>(), Catch::StartsWith("4 depth views"));
  CHECK(j["torsion"].get<double>() == Approx(2.0 / 3.0 * 0.5 * 0.01).epsilon(1e-12));
  REQUIRE(j["grasp"].contains("jaw"));
  CHECK(j["grasp"]["jaw"]["width"].get<double>() == Approx(1.0));
  REQUIRE(j["lines"].size() == 2);
  for (int i = 0; i < 2; ++i) {
    INFO("line " << i);
    const auto& line = j["lines"][i];
    const int axis = 0;
    const bool from_below = i % 2 == 0;
    // The line is refined where the contact can be: a step of at most 1 mm (1e-3 of the 1 m
    // workspace) or below the contact's own spread.
    REQUIRE(line["refinement"]["refined"] == true);
    const double step = line["refinement"]["fine_step"].get<double>();
    CHECK(step <= std::max(1e-3 * (1.0 + 1e-9), line["contact_deviation"].get<double>()));
    // c̄ lies within 2 mm of the exact surface (issue 16's bound for objects seen in depth views).
    const double surface = from_below ? 0.3 : 0.7;
    const double contact = line["expected_contact"][axis].get<double>();
    CHECK(std::abs(contact - surface) <= 2e-3);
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
  SECTION("point contacts (--patch-radius 0): the same jaw is never in force closure") {
    const fs::path point = scratch_root() / "sphere_point.json";
    // (The Monte Carlo side, P(FC) = 0 for point contacts, is in tests/grasp: ranking in 3-D.)
    const auto p = run_gpis("grasp --object sphere --views 0 --samples 0 --restarts 0 --patch-radius 0 --out '" + point.string() + "'");
    REQUIRE(p.code == 0);
    const auto k = nlohmann::json::parse(slurp(point));
    CHECK(k["contact_model"] == "point");
    CHECK(k["torsion"] == 0.0);
    CHECK(k["force_closure"] == false);
  }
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
  // Parallel jaws: a bad width, axis or torsion is a usage error naming the field (read before the fit).
  const std::string ws3 = R"("workspace": {"lower": [0, 0, 0], "upper": [1, 1, 1]})";
  auto jaw_file = [&](const std::string& name, const std::string& body) {
    const fs::path p = scratch_root() / name;
    std::ofstream(p) << "{\"friction\": 0.5, " + ws3 + ", " + body + "}";
    return "grasp --object sphere --grasp '" + p.string() + "'";
  };
  check(jaw_file("w0.json", R"("jaw": {"center": [0.5, 0.5, 0.5], "axis": [1, 0, 0], "width": 0})"), 2, "jaw.width");
  check(jaw_file("a0.json", R"("jaw": {"center": [0.5, 0.5, 0.5], "axis": [0, 0, 0], "width": 0.5})"), 2, "jaw.axis");
  check(jaw_file("t0.json", R"("torsion": -0.01, "jaw": {"center": [0.5, 0.5, 0.5], "axis": [1, 0, 0], "width": 0.5})"), 2,
        "torsion");
  check(jaw_file("mix.json", R"("jaw": {"center": [0.5, 0.5, 0.5], "axis": [1, 0, 0], "width": 0.5},
      "contacts": [{"start": [0, 0.5, 0.5], "direction": [1, 0, 0]}, {"start": [1, 0.5, 0.5], "direction": [-1, 0, 0]}])"),
        3, "not both");
  check("grasp --object sphere --patch-radius -0.5", 2, "--patch-radius");
  check("grasp --object sphere --patch-radius -1", 2, "--patch-radius");
  check("rank --object sphere --patch-radius -1", 2, "--patch-radius");
  check("rank --object sphere --jaw-width -1", 2, "--jaw-width");
  check("rank --object sphere --jaw-width 0", 2, "--jaw-width");
  check("rank --object marker --normals exact", 2, "--normals");
  check("rank --object marker --by best", 2, "or auto");
  check("rank --object marker --max-miss 2", 2, "--max-miss must be in [0, 1]");
  check("rank --object marker --max-miss -0.5", 2, "--max-miss must be in [0, 1]");
  check("rank --object marker --by pfc --shared -1", 2, "--shared must be >= 0");
  check("rank --object marker --by pfc --shared-samples 0", 2, "--shared-samples must be >= 1");
}

TEST_CASE("gpis rank in 3-D: a jaw narrower than the object everywhere is no candidates, exit 0", "[cli_grasp]") {
  const fs::path out = scratch_root() / "rank3_none.json";
  // The sphere is 0.4 wide along every line through it: a 0.1 jaw holds it nowhere.
  const auto none = run_gpis("rank --object sphere --views 0 --restarts 0 --candidates 5 --jaw-width 0.1 --out '" + out.string() + "'");
  INFO(none.err);
  REQUIRE(none.code == 0);
  CHECK(lines_of(none.out) == 1);
  CHECK(none.out.find("no candidates") != std::string::npos);
  const auto j = nlohmann::json::parse(slurp(out));
  CHECK(j["status"] == "no candidates");
  CHECK(j["ranking"].empty());
  CHECK(j["criterion"] == "pfc");  // --by auto in 3-D
  // the fit block, as gpis grasp reports it (issue 16): the sphere's view is dense with SE
  CHECK(j["fit"]["solver"] == "dense");
  CHECK(j["fit"]["kernel"] == "se");
  CHECK(j["fit"]["observations"].get<long>() > 0);
  CHECK(j["fit"]["reason"].get<std::string>().find("auto: ") == 0);
}

TEST_CASE("gpis rank in 3-D: parallel-jaw candidates on the sphere with the best one's full report",
          "[cli_grasp][slow]") {
  const fs::path out = scratch_root() / "rank3.json";
  const auto r = run_gpis("rank --object sphere --views 0 --restarts 0 --candidates 3 --by pfc --samples 40 --reports 1 --out '" +
                      out.string() + "'");
  INFO(r.err);
  REQUIRE(r.code == 0);
  const auto j = nlohmann::json::parse(slurp(out));
  REQUIRE(j["ranking"].size() == 3);
  CHECK(j["generation"]["contact_model"] == "soft_finger");
  CHECK(j["fit"]["hyperparameters"] == j["reports"][0]["fit"]["hyperparameters"]);
  CHECK(j["failed"] == 0);
  // The TSDF grid's dense SE fit cannot share shapes: the report says why, each keeps its own draws.
  CHECK(j["shared_shapes"]["shared_by"] == 0);
  CHECK(j["shared_shapes"]["note"].get<std::string>().find("no compact support") != std::string::npos);
  for (const auto& c : j["ranking"]) {
    CHECK(c["shared_shapes"] == false);
    CHECK(c["grasp"].contains("jaw"));
    CHECK(c["failed"] == false);
    CHECK_FALSE(c.contains("error"));
  }
  REQUIRE(j["reports"].size() == 1);
  CHECK(j["reports"][0]["contact_model"] == "soft_finger");
  CHECK(j["reports"][0]["index"] == j["ranking"][0]["index"]);
  CHECK(j["reports"][0]["lines"].size() == 2);
}

TEST_CASE("gpis grasp and plot in 3-D: the grasp on the mean surface, and a PLY mesh with sigma per vertex",
          "[cli_grasp][plot]") {
  if (std::system("gnuplot --version > /dev/null 2>&1") != 0) {
    WARN("skipped: gnuplot is not installed");
    return;
  }
  const fs::path svg = scratch_root() / "sphere_grasp.svg", csv = scratch_root() / "sphere8.csv",
                 model = scratch_root() / "sphere8.json", ply = scratch_root() / "sphere8.ply",
                 png = scratch_root() / "sphere8.png";
  const auto r = run_gpis("grasp --object sphere --resolution 8 --samples 0 --restarts 0 --plot '" + svg.string() + "'");
  INFO(r.err);
  REQUIRE(r.code == 0);
  const std::string text = slurp(svg);
  // The first panel: the mean's zero level set with the lines, c̄ and n̄ (it was empty in 3-D).
  CHECK(text.find("mean zero level set, lines") != std::string::npos);
  CHECK(text.find("μ = 0") != std::string::npos);
  CHECK(text.find("lines of action") != std::string::npos);
  CHECK(text.find("c̄, n̄") != std::string::npos);

  REQUIRE(run_gpis("render --object sphere --resolution 8 --out '" + csv.string() + "'").code == 0);
  REQUIRE(run_gpis("fit --data '" + csv.string() + "' --optimize --out '" + model.string() + "'").code == 0);
  const auto p = run_gpis("plot --model '" + model.string() + "' --out '" + png.string() + "' --mesh '" +
                          ply.string() + "' --mesh-resolution 20");
  INFO(p.err);
  REQUIRE(p.code == 0);
  CHECK(p.out.find("posterior sigma per vertex as the property 'quality'") != std::string::npos);
  const std::string mesh = slurp(ply);
  const auto header = mesh.substr(0, mesh.find("end_header"));
  CHECK(header.find("property float quality") != std::string::npos);
}

TEST_CASE("gpis grasp: no bundled 3-D object misses on its default grasp, and c̄ is within 2 mm of the exact surface",
          "[cli_grasp][heavy]") {
  // The default: 4 depth cameras (the 12-node TSDF grid missed the mug on both lines), and the same
  // 4 views rendered to a CSV and given as --data (a robot's route: its workspace is the data's
  // box, and the support's cap must not depend on it; it did, 11 mm off on the dumbbell). The exact
  // first contact of each jaw line from the object's signed distance: a march at 0.1 mm, then bisection.
  for (const std::string object : {"sphere", "box", "cylinder", "mug", "dumbbell"})
    for (const bool csv : {false, true}) {
      INFO(object << (csv ? " through --data" : " through --object"));
      const fs::path report = scratch_root() / (object + (csv ? "_csv.json" : "_default.json"));
      const fs::path data = scratch_root() / (object + "_4views.csv");
      if (csv)
        REQUIRE(run_gpis("render --object " + object + " --source depth --views 4 --interior-samples 1 --out '" +
                         data.string() + "'").code == 0);
      const auto r = run_gpis("grasp " + (csv ? "--data '" + data.string() + "'" : "--object " + object) +
                              " --samples 0 --out '" + report.string() + "'");
      INFO(r.err);
      REQUIRE(r.code == 0);
      const auto j = nlohmann::json::parse(slurp(report));
      CHECK_THAT(j["fit"]["observed_as"].get<std::string>(), Catch::StartsWith(csv ? "csv" : "4 depth views"));
      const auto& jaw = j["grasp"]["jaw"];
      Eigen::Vector3d centre, axis;
      for (int a = 0; a < 3; ++a) {
        centre[a] = jaw["center"][a].get<double>();
        axis[a] = jaw["axis"][a].get<double>();
      }
      axis.normalize();
      const double width = jaw["width"].get<double>();
      REQUIRE(j["lines"].size() == 2);
      for (int i = 0; i < 2; ++i) {
        INFO("line " << i);
        const Eigen::Vector3d start = centre + (i == 0 ? -0.5 : 0.5) * width * axis, dir = (i == 0 ? 1.0 : -1.0) * axis;
        const auto sdf = [&](double t) {
          return gpis::inputs::signed_distance(object, Eigen::MatrixXd(start + t * dir))[0];
        };
        double lo = 0.0, hi = 0.0;
        for (double t = 1e-4; t < width; t += 1e-4)
          if (sdf(t) <= 0.0) {
            lo = t - 1e-4;
            hi = t;
            break;
          }
        REQUIRE(hi > 0.0);  // every default line crosses its object
        for (int k = 0; k < 40; ++k) (sdf(0.5 * (lo + hi)) > 0.0 ? lo : hi) = 0.5 * (lo + hi);
        const Eigen::Vector3d exact = start + 0.5 * (lo + hi) * dir;
        const auto& line = j["lines"][i];
        CHECK(line["p_miss"].get<double>() < 1e-6);
        Eigen::Vector3d c;
        for (int a = 0; a < 3; ++a) c[a] = line["expected_contact"][a].get<double>();
        CHECK((c - exact).norm() <= 2e-3);
      }
    }
}
