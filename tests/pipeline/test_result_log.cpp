// The JSON Lines results file: appends, recovery of finished items, a partial last line from a
// killed run, lines of another batch, the lock, and the final sort.
#include <unistd.h>

#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "gpis/error.h"
#include "cli/cli_runner.h"
#include "gpis/pipeline/result_log.h"

namespace fs = std::filesystem;
using gpis::pipeline::ResultLog;

using gpis::cli_test::TempDir;

namespace {

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

const auto kManifest = gpis::pipeline::parse_manifest(R"({"objects": ["a", "b"], "grasps": [{"candidates": 2}]})", "m.json");

std::string line(std::size_t item) {
  return R"({"item":)" + std::to_string(item) + R"(,"key":")" + kManifest.items[item].key + R"("})";
}

}  // namespace

TEST_CASE("result log: appends, recovers finished items and sorts on finalize", "[result_log]") {
  TempDir f;
  const fs::path out = f.path / "r.jsonl";
  REQUIRE(kManifest.items.size() == 4);
  {
    ResultLog log(out.string(), kManifest, false);
    CHECK(log.recovered() == 0);
    log.append(2, line(2));
    log.append(0, line(0));
    log.append(2, line(2) + " ");  // a second delivery of an item is dropped
    CHECK(log.finished(0));
    CHECK(!log.finished(1));
    CHECK(log.finished_count() == 2);
    CHECK(slurp(out) == line(2) + "\n" + line(0) + "\n");  // in finishing order until finalize
  }
  {
    ResultLog log(out.string(), kManifest, false);
    CHECK(log.recovered() == 2);
    CHECK(log.finished(2));
    CHECK(!log.finished(3));
    log.append(3, line(3));
    log.append(1, line(1));
    CHECK(log.finalize() == 4);
    log.append(1, line(1));  // still finished after the reopen in finalize
  }
  CHECK(slurp(out) == line(0) + "\n" + line(1) + "\n" + line(2) + "\n" + line(3) + "\n");
  CHECK(std::distance(fs::directory_iterator(f.path), fs::directory_iterator()) == 1);  // no temporary left
}

TEST_CASE("result log: a partial last line is dropped and its item runs again", "[result_log]") {
  TempDir f;
  const fs::path out = f.path / "r.jsonl";
  std::ofstream(out) << line(1) << "\n" << line(3).substr(0, 9);
  ResultLog log(out.string(), kManifest, false);
  CHECK(log.recovered() == 1);
  CHECK(log.truncated_bytes() == 9);
  CHECK(!log.finished(3));
  CHECK(slurp(out) == line(1) + "\n");
}

TEST_CASE("result log: a line that is not this manifest's is an error naming the line", "[result_log]") {
  TempDir f;
  const fs::path out = f.path / "r.jsonl";
  std::ofstream(out) << line(0) << "\n" << R"({"key":"other/default"})" << "\n";
  try {
    ResultLog log(out.string(), kManifest, false);
    FAIL("no error");
  } catch (const gpis::Error& e) {
    CHECK(e.category() == gpis::ErrorCategory::Input);
    CHECK(std::string(e.what()).find(out.string() + ":2: item 'other/default' is not in this manifest") == 0);
  }
  std::ofstream(out) << "not json\n";
  CHECK_THROWS_WITH(ResultLog(out.string(), kManifest, false), Catch::Contains(":1: not a JSON result line"));
  ResultLog fresh(out.string(), kManifest, true);  // --overwrite discards it
  CHECK(fresh.recovered() == 0);
  CHECK(slurp(out).empty());
}

TEST_CASE("result log: a second writer of the same file is refused", "[result_log]") {
  TempDir f;
  const fs::path out = f.path / "r.jsonl";
  ResultLog first(out.string(), kManifest, false);
  try {
    ResultLog second(out.string(), kManifest, false);
    FAIL("no error");
  } catch (const gpis::Error& e) {
    CHECK(e.category() == gpis::ErrorCategory::Io);
    CHECK(std::string(e.what()) == out.string() + ": in use by another gpis batch (locked)");
  }
}
