// `gpis grasp` end to end: a good run writes a finite JSON report; bad input gives a one-line
// error, the category's exit code and no output file.
#include <sys/wait.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

namespace fs = std::filesystem;

namespace {

struct Result {
  int code = -1;
  std::string out, err;
};

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

fs::path scratch() {
  static const fs::path d = [] {
    const fs::path p = fs::temp_directory_path() / ("gpis_test_cli_grasp_" + std::to_string(::getpid()));
    fs::create_directories(p);
    return p;
  }();
  return d;
}

struct Cleanup {
  Cleanup() { (void)scratch(); }  // the path is constructed first, so destroyed after this
  ~Cleanup() {
    std::error_code ec;
    fs::remove_all(scratch(), ec);
  }
} cleanup;

Result gpis(const std::string& args) {
  const fs::path out = scratch() / "stdout.txt", err = scratch() / "stderr.txt";
  const std::string cmd = std::string("'") + GPIS_EXE + "' " + args + " >'" + out.string() + "' 2>'" + err.string() + "'";
  const int status = std::system(cmd.c_str());
  Result r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}

int lines_of(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

const std::string kGood = R"({"friction": 0.5, "workspace": {"lower": [1, 1], "upper": [25, 25]},
  "contacts": [{"start": [1, 12.7], "direction": [1, 0]}, {"start": [25, 12.7], "direction": [-1, 0]}]})";

}  // namespace

TEST_CASE("gpis grasp: a good run writes a finite report", "[cli_grasp]") {
  const fs::path g = scratch() / "good.json", report = scratch() / "report.json";
  std::ofstream(g) << kGood;
  const auto r = gpis("grasp --object marker --grasp '" + g.string() + "' --samples 100 --out '" + report.string() + "'");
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

TEST_CASE("gpis grasp: bad input is one line, non-zero, and leaves no report", "[cli_grasp]") {
  const fs::path report = scratch() / "never.json";
  auto check = [&](const std::string& args, int code, const std::string& part) {
    const auto r = gpis(args + " --samples 10 --out '" + report.string() + "'");
    INFO(args << "\n" << r.err);
    CHECK(r.code == code);
    CHECK(lines_of(r.err) == 1);
    CHECK(r.err.find(part) != std::string::npos);
    CHECK_FALSE(fs::exists(report));
  };
  const fs::path tau = scratch() / "tau.json", one = scratch() / "one.json", outside = scratch() / "outside.json";
  std::ofstream(tau) << R"({"friction": 0, "workspace": {"lower": [1, 1], "upper": [25, 25]},
    "contacts": [{"start": [1, 12], "direction": [1, 0]}, {"start": [25, 12], "direction": [-1, 0]}]})";
  std::ofstream(one) << R"({"friction": 0.5, "workspace": {"lower": [1, 1], "upper": [25, 25]},
    "contacts": [{"start": [1, 12], "direction": [1, 0]}]})";
  std::ofstream(outside) << R"({"friction": 0.5, "workspace": {"lower": [1, 1], "upper": [25, 25]},
    "contacts": [{"start": [0, 12], "direction": [1, 0]}, {"start": [25, 12], "direction": [-1, 0]}]})";
  check("grasp --object marker --grasp '" + tau.string() + "'", 3, "friction");
  check("grasp --object marker --grasp '" + one.string() + "'", 3, "contacts");
  check("grasp --object marker --grasp '" + outside.string() + "'", 3, "outside the workspace");
  check("grasp --object marker --grasp '" + (scratch() / "missing.json").string() + "'", 3, "missing.json");
  check("grasp --object nosuchobject", 2, "nosuchobject");
  check("grasp --object marker --confidence 1.5", 2, "--confidence");
  check("grasp --object marker --plot x.jpg", 2, "--plot");
}
