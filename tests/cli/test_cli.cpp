// The `gpis` executable end to end: fit + predict round trip on a generated
// CSV, and every kind of bad input from the list giving a one-line
// error, the category's exit code, and no output file.
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>  // header-only; parses the tool's JSON output
#include <sstream>
#include <string>
#include <vector>

#include "gpis/gp/csv_reader.h"
#include "gpis/gp/model_io.h"

#include "cli_runner.h"

namespace fs = std::filesystem;
using json = nlohmann::json;
using namespace gpis::cli_test;

namespace {

// strtod, not stod: a subnormal reads back instead of throwing.
double num(const std::string& s) { return std::strtod(s.c_str(), nullptr); }

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> fields;
  std::stringstream in(line);
  std::string f;
  while (std::getline(in, f, ',')) fields.push_back(f);
  return fields;
}

// Signed distance to the circle of radius 1 on a 7 x 7 grid over [-2, 2]^2, with
// a per-point noise variance and the exact normal (the SDF's gradient) off the centre.
std::string circle_csv() {
  std::ostringstream s;
  s.precision(17);
  s << "x,y,sdf,noise,nx,ny\n";
  for (int i = 0; i < 7; ++i) {
    for (int j = 0; j < 7; ++j) {
      const double x = -2.0 + 4.0 * i / 6, y = -2.0 + 4.0 * j / 6, r = std::hypot(x, y);
      const double noise = 0.001 * (1 + (i + j) % 3);
      s << x << "," << y << "," << r - 1.0 << "," << noise << "," << (r > 0 ? x / r : 0.0) << ","
        << (r > 0 ? y / r : 0.0) << "\n";
    }
  }
  return s.str();
}

// Files in dir other than the listed inputs (outputs, temporaries).
std::vector<std::string> extra_files(const fs::path& dir, const std::vector<std::string>& inputs) {
  std::vector<std::string> extra;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    if (std::find(inputs.begin(), inputs.end(), name) == inputs.end()) extra.push_back(name);
  }
  return extra;
}

}  // namespace

TEST_CASE("gpis fit + predict round trip", "[cli]") {
  const fs::path dir = fresh_dir("roundtrip");
  write_file(dir / "obs.csv", circle_csv());
  std::ostringstream query;
  query << "x,y\n";
  Eigen::MatrixXd Q(2, 20);
  for (int t = 0; t < 20; ++t) {
    Q(0, t) = -1.9 + 0.2 * t;
    Q(1, t) = 0.5 - 0.05 * t;
    query << Q(0, t) << "," << Q(1, t) << "\n";  // short decimals: read back exactly as the CLI reads them
  }
  write_file(dir / "query.csv", query.str());

  // Fit with the normals as gradients, optimised over 3 starts, JSON summary.
  const Result fit = run_gpis("fit --data " + quoted(dir / "obs.csv") + " --kernel se --normals gradients --optimize"
                                " --restarts 2 --seed 5 --json --out " + quoted(dir / "model.json"));
  INFO(fit.err);
  REQUIRE(fit.code == 0);
  CHECK(fit.err.empty());  // no progress line: stderr is not a terminal
  const json summary = json::parse(fit.out);
  CHECK(summary["n"] == 49);
  CHECK(summary["m"] == 48);  // every grid point but the centre has a normal
  CHECK(summary["kernel"] == "se");
  CHECK(summary["solver"] == "dense");
  CHECK(std::isfinite(summary["lml"].get<double>()));
  REQUIRE(summary["optimizer"]["starts"].size() == 3);
  REQUIRE(fs::exists(dir / "model.json"));

  // The model reloads in the library with the LML the tool reported.
  const gpis::gp::LoadedModel model = gpis::gp::load_model_file((dir / "model.json").string());
  CHECK(model.lml == Approx(summary["lml"].get<double>()).epsilon(1e-9));
  const Eigen::MatrixXd Qread = gpis::gp::read_points_csv((dir / "query.csv").string(), 2);
  const gpis::gp::Prediction expected = model.gp->predict(Qread, true);

  // CSV with gradients: header, one row per query, values equal to the library's
  // (written with 17 significant digits, so they read back to within 1 ulp).
  const Result predict = run_gpis("predict --model " + quoted(dir / "model.json") + " --query " + quoted(dir / "query.csv") +
                                    " --gradient --out " + quoted(dir / "pred.csv"));
  INFO(predict.err);
  REQUIRE(predict.code == 0);
  std::ifstream in(dir / "pred.csv");
  std::string line;
  std::getline(in, line);
  CHECK(line == "x,y,mean,variance,gx,gy,cov_xx,cov_xy,cov_yy");
  int rows = 0;
  while (std::getline(in, line)) {
    const auto f = split(line);
    REQUIRE(f.size() == 9);
    const Eigen::Index t = rows++;
    REQUIRE(t < 20);
    CHECK(num(f[0]) == Qread(0, t));
    CHECK(num(f[1]) == Qread(1, t));
    CHECK(num(f[2]) == Approx(expected.mean(t)).epsilon(1e-14).margin(1e-300));
    CHECK(num(f[3]) == Approx(expected.variance(t)).epsilon(1e-14).margin(1e-300));
    CHECK(num(f[3]) >= 0.0);
    CHECK(num(f[4]) == Approx(expected.gradient(0, t)).epsilon(1e-14).margin(1e-300));
    CHECK(num(f[5]) == Approx(expected.gradient(1, t)).epsilon(1e-14).margin(1e-300));
    CHECK(num(f[6]) == Approx(expected.gradient_cov(0, 2 * t)).epsilon(1e-14).margin(1e-300));
    CHECK(num(f[7]) == Approx(expected.gradient_cov(0, 2 * t + 1)).epsilon(1e-14).margin(1e-300));
    CHECK(num(f[8]) == Approx(expected.gradient_cov(1, 2 * t + 1)).epsilon(1e-14).margin(1e-300));
  }
  CHECK(rows == 20);
  // Inside the circle the mean is negative, outside positive (the fit is close to the SDF).
  CHECK(expected.mean(9) < 0.0);   // (-0.1, 0.05)
  CHECK(expected.mean(0) > 0.0);   // (-1.9, 0.5)

  // JSON without gradients.
  const Result pj = run_gpis("predict --model " + quoted(dir / "model.json") + " --query " + quoted(dir / "query.csv") +
                               " --out " + quoted(dir / "pred.json"));
  REQUIRE(pj.code == 0);
  const json p = json::parse(slurp(dir / "pred.json"));
  CHECK(p["format"] == "gpis-prediction");
  CHECK(p["count"] == 20);
  REQUIRE(p["mean"].size() == 20);
  REQUIRE(p["variance"].size() == 20);
  REQUIRE(p["points"].size() == 20);
  CHECK_FALSE(p.contains("gradient"));
  for (std::size_t t = 0; t < 20; ++t) {
    CHECK(p["mean"][t].get<double>() == Approx(expected.mean(static_cast<Eigen::Index>(t))).epsilon(1e-12));
  }
  // The human summary names the essentials.
  const Result text = run_gpis("fit --data " + quoted(dir / "obs.csv") + " --out " + quoted(dir / "model2.json"));
  REQUIRE(text.code == 0);
  CHECK(text.out.find("49 values") != std::string::npos);
  CHECK(text.out.find("log marginal likelihood") != std::string::npos);
  CHECK(extra_files(dir, {"obs.csv", "query.csv", "model.json", "pred.csv", "pred.json", "model2.json"}).empty());
}

TEST_CASE("duplicate points with noise still fit", "[cli]") {
  const fs::path dir = fresh_dir("duplicates");
  write_file(dir / "dup.csv", "x,y,f,noise\n0,0,1,0.01\n0,0,1.1,0.01\n0,0,0.9,0.01\n1,0,0,0.01\n1,0,0,0.01\n0,1,-1,0.01\n");
  const Result fit = run_gpis("fit --data " + quoted(dir / "dup.csv") + " --optimize --restarts 1 --out " + quoted(dir / "m.json"));
  INFO(fit.err);
  CHECK(fit.code == 0);
  CHECK(fs::exists(dir / "m.json"));
}

TEST_CASE("--help on every command", "[cli]") {
  const fs::path dir = fresh_dir("help");
  for (const char* command : {"fit", "predict"}) {
    const Result r = run_gpis(std::string(command) + " --help");
    CHECK(r.code == 0);
    CHECK(r.out.find("--out") != std::string::npos);
    CHECK(r.out.find(command == std::string("fit") ? "--data" : "--query") != std::string::npos);
  }
}

TEST_CASE("bad input: one-line error, exit code, no output file", "[cli]") {
  struct Case {
    std::string name;
    std::string file, contents;  // the input written before the run
    std::string args;            // after `gpis`; FILE and OUT are replaced by paths
    int code;
    std::vector<std::string> message;  // substrings of the one-line error
  };
  const std::string good = "x,y,f,noise\n0,0,1,0.01\n1,0,0,0.01\n0,1,-1,0.02\n";
  const std::string dup = "x,y,f\n0,0,1\n0,0,1\n0,0,-1\n1,1,0\n";
  const std::vector<Case> cases = {
      {"missing column", "missing.csv", "x,f,noise\n1,2,0.1\n", "fit --data FILE --out OUT", 3,
       {"missing.csv:1: ", "missing column 'y'"}},
      {"non-numeric", "nonnum.csv", "x,y,f,noise\n1,2,0,0.1\n1,2,zero,0.1\n", "fit --data FILE --out OUT", 3,
       {"nonnum.csv:3: ", "'zero' is not a number"}},
      {"NaN", "nan.csv", "x,y,f,noise\n1,2,nan,0.1\n", "fit --data FILE --out OUT", 3,
       {"nan.csv:2: ", "'nan' is not finite"}},
      {"inf", "inf.csv", "x,y,f,noise\n1,2,0,0.1\n1,inf,0,0.1\n", "fit --data FILE --out OUT", 3,
       {"inf.csv:3: ", "'inf' is not finite"}},
      {"empty file", "empty.csv", "", "fit --data FILE --out OUT", 3, {"empty.csv: empty file"}},
      {"header only", "header.csv", "x,y,f,noise\n", "fit --data FILE --out OUT", 3, {"header.csv:1: no data rows"}},
      {"zero noise in the file", "zero.csv", "x,y,f,noise\n1,2,0,0\n", "fit --data FILE --out OUT", 3,
       {"zero.csv:2: ", "column 'noise'", "not positive"}},
      {"negative noise in the file", "neg.csv", "x,y,f,noise\n1,2,0,0.1\n1,3,0,-1e-3\n", "fit --data FILE --out OUT", 3,
       {"neg.csv:3: ", "not positive"}},
      {"zero fixed noise", "good.csv", good, "fit --data FILE --noise fixed:0 --out OUT", 2,
       {"--noise", "not positive"}},
      {"inverted bounds", "good.csv", good, "fit --data FILE --lower=-1,-1,2 --upper=1,1,1 --optimize --out OUT", 2,
       {"--lower/--upper", "log_length_1", "inverted"}},
      {"unknown kernel", "good.csv", good, "fit --data FILE --kernel gaussian --out OUT", 2,
       {"--kernel", "unknown kernel 'gaussian'", "(expected one of se"}},
      {"unknown solver", "good.csv", good, "fit --data FILE --solver magic --out OUT", 2,
       {"--solver", "unknown solver 'magic'"}},
      {"unknown noise choice", "good.csv", good, "fit --data FILE --noise loud --out OUT", 2, {"--noise", "'loud'"}},
      // Exactly duplicated points with (almost) no noise: singular. Zero noise is
      // rejected earlier (noise must be > 0), so the noise is 1e-160 (variance
      // 1e-320, not representable next to 1 on the diagonal) and no jitter is allowed.
      {"not positive definite", "dup.csv", dup, "fit --data FILE --noise fixed:1e-160 --jitter-max 0 --out OUT", 4,
       {"dup.csv: ", "not positive definite"}},
      {"missing data", "good.csv", good, "fit --out OUT", 2, {"--data is required"}},
      {"model not JSON", "model.json", "{\"format\": ", "predict --model FILE --query FILE --out OUT", 3,
       {"model.json: not valid JSON"}},
      // Output targets are checked before the work starts (issue 19): no fit, no rendering.
      {"unwritable output", "good.csv", good, "fit --data FILE --out /nonexistent-gpis-dir/m.json", 5,
       {"/nonexistent-gpis-dir/m.json: folder /nonexistent-gpis-dir does not exist", "--out"}},
      {"output is a directory", "good.csv", good, "grasp --object marker --out /tmp", 5,
       {"/tmp: is a directory (expected a file name for --out)"}},
      {"plot into a missing folder", "good.csv", good, "grasp --object marker --out OUT --plot /nonexistent-gpis-dir/p.png", 5,
       {"/nonexistent-gpis-dir/p.png: folder", "--plot"}},
      // More inducing points than observations: the back end's settings, a Usage error (not Numerical).
      {"inducing points beyond n", "good.csv", good, "fit --data FILE --solver sor --inducing 50 --optimize --out OUT", 2,
       {"--inducing", "must lie in [1, n = 3]"}},
      {"inducing points beyond n, no optimiser", "good.csv", good, "fit --data FILE --solver sor --inducing 50 --out OUT", 2,
       {"--inducing", "must lie in [1, n = 3]"}},
      // A binary file given as a CSV: the message names the header line, not field counts.
      {"binary file as a CSV", "array.npy", std::string("\x93NUMPY\x01\x00v\x00{'descr': '<f8'}\n", 27),
       "fit --data FILE --out OUT", 3, {"array.npy:1: the header line holds binary data"}},
  };
  for (const Case& c : cases) {
    INFO(c.name);
    const fs::path dir = fresh_dir("bad");
    write_file(dir / c.file, c.contents);
    std::string args = c.args;
    for (std::size_t at; (at = args.find("FILE")) != std::string::npos;) args.replace(at, 4, quoted(dir / c.file));
    for (std::size_t at; (at = args.find("OUT")) != std::string::npos;) args.replace(at, 3, quoted(dir / "out.json"));
    const Result r = run_gpis(args);
    INFO("stderr: " << r.err);
    CHECK(r.code == c.code);
    // One line: "gpis: error: <message>\n".
    CHECK(r.err.rfind("gpis: error: ", 0) == 0);
    CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
    for (const auto& part : c.message) CHECK(r.err.find(part) != std::string::npos);
    CHECK(r.out.empty());
    CHECK(extra_files(dir, {c.file}).empty());  // no output, no temporary
  }

  // A malformed query file leaves no prediction behind either.
  const fs::path dir = fresh_dir("bad_query");
  write_file(dir / "obs.csv", circle_csv());
  REQUIRE(run_gpis("fit --data " + quoted(dir / "obs.csv") + " --out " + quoted(dir / "m.json")).code == 0);
  write_file(dir / "query.csv", "x,y\n0,0\n1,NaN\n");
  const Result r = run_gpis("predict --model " + quoted(dir / "m.json") + " --query " + quoted(dir / "query.csv") + " --out " +
                              quoted(dir / "p.csv"));
  CHECK(r.code == 3);
  CHECK(r.err.find("query.csv:3: column 'y': 'NaN' is not finite") != std::string::npos);
  CHECK(extra_files(dir, {"obs.csv", "m.json", "query.csv"}).empty());
}
