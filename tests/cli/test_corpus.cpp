// The bad-input corpus (tests/cli/corpus/manifest.tsv), command-line rows: each
// case runs `gpis <arguments>` and must give the expected exit code, a one-line
// "gpis: error: ..." message containing the expected text, nothing on stdout,
// and leave no file behind: its scratch folder (where --out points) stays empty
// (no output, no temporary) and the corpus folder is unchanged.
// The 'read:' rows (library readers no command reaches yet) run in
// tests/inputs/test_reader_corpus.cpp.
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "cli_runner.h"

namespace fs = std::filesystem;
using namespace gpis::cli_test;

namespace {

struct CorpusCase {
  std::string name, kind, args, message;
  int code = 0;
};

std::vector<CorpusCase> read_manifest(const fs::path& path) {
  std::ifstream in(path);
  REQUIRE(in);
  std::vector<CorpusCase> cases;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> f;
    std::stringstream s(line);
    for (std::string field; std::getline(s, field, '\t');) f.push_back(field);
    INFO("manifest line: " << line);
    REQUIRE(f.size() == 5);
    cases.push_back({f[0], f[1], f[2], f[4], std::stoi(f[3])});
  }
  return cases;
}

void replace_all(std::string& s, const std::string& from, const std::string& to) {
  for (std::size_t at = 0; (at = s.find(from, at)) != std::string::npos; at += to.size()) s.replace(at, from.size(), to);
}

}  // namespace

TEST_CASE("bad-input corpus: every command-line case fails cleanly", "[cli][corpus]") {
  const fs::path corpus = fs::path(GPIS_SOURCE_DIR) / "tests" / "cli" / "corpus";
  const auto cases = read_manifest(corpus / "manifest.tsv");
  REQUIRE(cases.size() >= 40);
  const fs::path scratch = fresh_dir("corpus");
  const auto corpus_files = listing(corpus);

  // A valid model for the query cases, written by the tool itself.
  const fs::path model = scratch / "model.json";
  REQUIRE(run_gpis("fit --data '" + (corpus / "good.csv").string() + "' --out '" + model.string() + "'").code == 0);

  int cli_cases = 0;
  for (const CorpusCase& c : cases) {
    if (c.kind != "cli") continue;
    ++cli_cases;
    INFO("case: " << c.name);
    const fs::path work = scratch / ("case_" + std::to_string(cli_cases));
    fs::create_directories(work);
    std::string args = c.args;
    replace_all(args, "{C}", corpus.string());
    replace_all(args, "{T}", work.string());
    replace_all(args, "{MODEL}", model.string());
    const Result r = run_gpis(args);
    INFO("gpis " << args);
    INFO("stderr: " << r.err);
    CHECK(r.code == c.code);
    CHECK(r.err.rfind("gpis: error: ", 0) == 0);
    CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
    CHECK(r.err.find(c.message) != std::string::npos);
    CHECK(r.out.empty());
    CHECK(listing(work).empty());  // no output and no temporary file
  }
  CHECK(cli_cases >= 40);
  CHECK(listing(corpus) == corpus_files);
}
