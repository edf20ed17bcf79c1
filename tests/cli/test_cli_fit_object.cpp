// The fit_object flags end to end (issue 16): --kernel and --solver auto, --resolution, and bad
// input refused in one line before any work (exit 2 for flags, 3 for data with no volume).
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
using json = nlohmann::json;

namespace {

struct Scratch {
  fs::path dir = fs::temp_directory_path() / ("gpis_test_cli_fit_object_" + std::to_string(::getpid()));
  Scratch() { fs::create_directories(dir); }
  ~Scratch() {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
};

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

struct Result {
  int code = -1;
  std::string out, err;
};

Result gpis(const Scratch& s, const std::string& args) {
  const fs::path out = s.dir / "stdout.txt", err = s.dir / "stderr.txt";
  const std::string cmd = std::string("'") + GPIS_EXE + "' " + args + " >'" + out.string() + "' 2>'" + err.string() + "'";
  const int status = std::system(cmd.c_str());
  Result r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}

void check_one_line(const Result& r, int code, const std::string& needle) {
  INFO("stderr: " << r.err);
  CHECK(r.code == code);
  CHECK(r.out.empty());
  CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
  CHECK(r.err.find(needle) != std::string::npos);
}

}  // namespace

TEST_CASE("cli fit_object: a kernel the solver cannot use is refused naming both, exit 2", "[cli][fit_object]") {
  Scratch s;
  for (const char* command : {"grasp", "rank"}) {
    INFO(command);
    const Result r = gpis(s, std::string(command) + " --object circle --solver sparse --kernel se");
    check_one_line(r, 2, "--kernel se cannot be used with --solver sparse");
  }
  check_one_line(gpis(s, "grasp --object circle --kernel nonesuch"), 2, "--kernel: unknown kernel 'nonesuch'");
  check_one_line(gpis(s, "grasp --object circle --resolution 1"), 2, "--resolution");
}

TEST_CASE("cli fit_object: points on a plane or a line have no volume to fit, exit 3", "[cli][fit_object]") {
  Scratch s;
  {
    std::ofstream f(s.dir / "plane.csv");  // the tilted plane z = x + y: its bounding box has a volume
    f << "x,y,z,f,noise\n";
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) f << i << ',' << j << ',' << i + j << ',' << (i + j) % 2 << ",0.01\n";
  }
  {
    std::ofstream f(s.dir / "line.csv");  // the tilted line y = 2x in 2-D
    f << "x,y,f,noise\n";
    for (int i = 0; i < 6; ++i) f << i << ',' << 2 * i << ',' << i % 2 << ",0.01\n";
  }
  const fs::path plane = s.dir / "plane.csv", line = s.dir / "line.csv";
  check_one_line(gpis(s, "grasp --data '" + plane.string() + "' --samples 0"), 3, "plane.csv: the observations lie on a plane or a line (no volume to fit)");
  check_one_line(gpis(s, "grasp --data '" + line.string() + "' --samples 0"), 3, "line.csv: the observations lie on a line (no volume to fit)");
  check_one_line(gpis(s, "grasp --data '" + line.string() + "' --resolution 20"), 2, "--resolution applies to bundled objects");
}

TEST_CASE("cli fit_object: --resolution renders the bundled object finer, the report says what auto picked",
          "[cli][fit_object]") {
  Scratch s;
  const Result coarse = gpis(s, "grasp --object circle --samples 0 --restarts 0 --resolution 15 --json");
  const Result fine = gpis(s, "grasp --object circle --samples 0 --restarts 0 --json");
  INFO(coarse.err << fine.err);
  REQUIRE(coarse.code == 0);
  REQUIRE(fine.code == 0);
  const json c = json::parse(coarse.out), f = json::parse(fine.out);
  CHECK(c["fit"]["observations"].get<long>() < f["fit"]["observations"].get<long>());
  CHECK(f["fit"]["solver"] == "dense");
  CHECK(f["fit"]["kernel"] == "se");
  CHECK(f["fit"]["reason"].get<std::string>().find("auto: ") == 0);
}
