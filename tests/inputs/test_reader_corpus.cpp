// The bad-input corpus (tests/cli/corpus/manifest.tsv), 'read:' rows: library
// readers that no committed command reaches yet (text grids, .npy, point
// clouds, meshes). Each must throw gpis::Error whose category maps to the
// expected exit code and whose message contains the expected text and starts
// with the file's path ("file:line: ..." / "file: byte N: ..."). Readers write
// nothing, so "no output left behind" is checked as an unchanged corpus folder.
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "gpis/error.h"
#include "gpis/inputs/grid_io.h"
#include "gpis/inputs/mesh.h"
#include "gpis/inputs/point_cloud.h"

namespace fs = std::filesystem;

namespace {

void read_with(const std::string& reader, const std::string& path) {
  if (reader == "text_grid") {
    gpis::inputs::read_text_grid(path).validate(path);
  } else if (reader == "npy") {
    gpis::inputs::read_npy_grid(path).validate(path);
  } else if (reader == "cloud") {
    gpis::inputs::read_point_cloud(path).validate(path);
  } else if (reader == "mesh") {
    gpis::inputs::read_mesh(path).validate(path);
  } else {
    FAIL("unknown reader '" << reader << "' in the manifest");
  }
}

std::set<std::string> listing(const fs::path& dir) {
  std::set<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.insert(e.path().filename().string());
  return names;
}

}  // namespace

TEST_CASE("bad-input corpus: every reader case is a located gpis::Error", "[inputs][corpus]") {
  const fs::path corpus = fs::path(GPIS_SOURCE_DIR) / "tests" / "cli" / "corpus";
  std::ifstream in(corpus / "manifest.tsv");
  REQUIRE(in);
  const auto before = listing(corpus);
  int cases = 0;
  std::set<std::string> readers;
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> f;
    std::stringstream s(line);
    for (std::string field; std::getline(s, field, '\t');) f.push_back(field);
    REQUIRE(f.size() == 5);
    if (f[1].rfind("read:", 0) != 0) continue;
    ++cases;
    const std::string reader = f[1].substr(5);
    readers.insert(reader);
    std::string path = f[2];
    path.replace(path.find("{C}"), 3, corpus.string());
    INFO("case: " << f[0] << " (" << path << ")");
    bool threw = false;
    try {
      read_with(reader, path);
    } catch (const gpis::Error& e) {
      threw = true;
      const std::string what = e.what();
      INFO("message: " << what);
      CHECK(gpis::exit_code(e.category()) == std::stoi(f[3]));
      CHECK(what.find(f[4]) != std::string::npos);
      CHECK(what.rfind(path, 0) == 0);
    }
    CHECK(threw);
  }
  CHECK(cases >= 20);
  CHECK(readers == std::set<std::string>{"text_grid", "npy", "cloud", "mesh"});
  CHECK(listing(corpus) == before);
}
