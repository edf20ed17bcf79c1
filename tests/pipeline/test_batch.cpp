// run_worker: every item delivered once, results independent of the thread count and of the
// order the objects are handed out in, and failed items marked without stopping the batch.
#include <unistd.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>

#include "gpis/pipeline/batch.h"
#include "cli/cli_runner.h"

namespace fs = std::filesystem;
using json = nlohmann::json;
using namespace gpis::pipeline;

using gpis::cli_test::TempDir;

namespace {

struct CollectingSink final : ResultSink {
  std::mutex mutex;
  std::map<std::size_t, std::string> lines;
  int deliveries = 0;
  void deliver(std::size_t item, const std::string& line) override {
    std::lock_guard<std::mutex> lock(mutex);
    lines[item] = line;
    ++deliveries;
  }
};

// The manifest's objects, last first.
struct ReversedSource final : WorkSource {
  std::vector<ObjectAssignment> queue;
  std::mutex mutex;
  explicit ReversedSource(const Manifest& m) {
    for (std::size_t o = m.objects.size(); o-- > 0;) queue.push_back({o, m.object_items[o]});
  }
  std::optional<ObjectAssignment> next() override {
    std::lock_guard<std::mutex> lock(mutex);
    if (queue.empty()) return std::nullopt;
    auto a = queue.front();
    queue.erase(queue.begin());
    return a;
  }
};

std::map<std::size_t, json> run(const Manifest& m, WorkSource& source, int threads, int* deliveries = nullptr) {
  CollectingSink sink;
  run_worker(m, source, sink, {threads});
  if (deliveries) *deliveries = sink.deliveries;
  std::map<std::size_t, json> out;
  for (const auto& [item, line] : sink.lines) out[item] = without_timings(json::parse(line));
  return out;
}

}  // namespace

TEST_CASE("batch: results do not depend on threads or on the order objects are handed out", "[batch]") {
  const auto m = parse_manifest(R"({"settings": {"samples": 10, "restarts": 0},
      "objects": ["circle", "marker"], "grasps": ["default", {"candidates": 2, "points": 15}]})", "m.json");
  REQUIRE(m.items.size() == 6);
  ManifestSource one(m, nullptr), two(m, nullptr);
  ReversedSource reversed(m);
  int deliveries = 0;
  const auto a = run(m, one, 1, &deliveries);
  CHECK(deliveries == 6);
  const auto b = run(m, two, 2);
  const auto c = run(m, reversed, 2);
  REQUIRE(a.size() == 6);
  for (std::size_t i = 0; i < 6; ++i) {
    INFO("item " << i);
    CHECK(a.at(i)["outcome"] == "done");
    CHECK(a.at(i)["key"] == m.items[i].key);
    CHECK(a.at(i)["item"] == i);
    CHECK(a.at(i)["monte_carlo"]["samples"] == 10);
    CHECK(a.at(i) == b.at(i));
    CHECK(a.at(i) == c.at(i));
  }
  CHECK(a.at(2)["candidate"] == 1);
  CHECK(a.at(2)["points_per_line"] == 15);
  CHECK(a.at(0).count("candidate") == 0);
  CHECK(a.at(0)["object_id"] == "circle");
  CHECK(a.at(3)["grasp_id"] == "default");
}

TEST_CASE("batch: a missing file, a bad grasp and a fit that fails mark their items failed", "[batch]") {
  TempDir f;
  // All observations on the line x = 1: no box to be the workspace, so the fit fails.
  std::ofstream(f.path / "flat.csv") << "x,y,f,noise\n1,0,1,0.01\n1,1,0,0.01\n1,2,-1,0.01\n";
  std::ofstream(f.path / "m.json") << R"({"settings": {"samples": 0},
      "objects": ["circle", {"data": "missing.csv"}, {"data": "flat.csv"}, "no-such-object"],
      "grasps": ["default", {"file": "absent.json"}, {"grasp": {"friction": 0.5, "contacts": []}, "id": "bad"},
                 {"candidates": 1}]})";
  const auto m = read_manifest((f.path / "m.json").string());
  REQUIRE(m.items.size() == 16);
  ManifestSource source(m, nullptr);
  const auto r = run(m, source, 2);
  REQUIRE(r.size() == 16);
  auto error = [&](const std::string& key) -> std::string {
    for (const auto& [i, j] : r)
      if (j["key"] == key) return j["outcome"] == "failed" ? j["error"].get<std::string>() : "done";
    return "absent";
  };
  CHECK(error("circle/default") == "done");
  CHECK(error("circle/candidates#0") == "done");
  CHECK(error("circle/absent").find((f.path / "absent.json").string()) == 0);
  CHECK(error("circle/bad").find(": circle/bad: workspace: missing") != std::string::npos);
  CHECK(error("missing/default").find((f.path / "missing.csv").string() + ": cannot open") == 0);
  CHECK(error("flat/default").find("flat.csv: the observations do not span a box") != std::string::npos);
  CHECK(error("no-such-object/default").find("unknown object 'no-such-object'") == 0);
  CHECK(is_failed_line(json{{"outcome", "failed"}}.dump()));
  CHECK(!is_failed_line(json{{"outcome", "done"}, {"error", "\"outcome\":\"failed\""}}.dump()));
}

TEST_CASE("batch: a 3-D object gets generated parallel-jaw candidates, a too-narrow jaw gives no_candidate items",
          "[batch]") {
  // The bundled sphere (radius 0.2, so 0.4 wide through its centre): a 0.1 jaw holds it nowhere.
  const auto m = parse_manifest(R"({"settings": {"samples": 20, "restarts": 0, "views": 0}, "objects": ["sphere"],
      "grasps": [{"candidates": 2, "points": 13}, {"candidates": 1, "jaw_width": 0.1, "id": "narrow"}]})", "m.json");
  REQUIRE(m.items.size() == 3);
  ManifestSource source(m, nullptr);
  const auto r = run(m, source, 1);
  REQUIRE(r.size() == 3);
  for (const auto& [i, j] : r) {
    INFO(j.dump().substr(0, 300));
    if (j["grasp_id"] == "narrow") {
      CHECK(j["outcome"] == "no_candidate");
      CHECK(j["status"].get<std::string>().find("no candidates") == 0);
    } else {
      REQUIRE(j["outcome"] == "done");
      CHECK(j["grasp"].contains("jaw"));
      CHECK(j["contact_model"] == "soft_finger");
      CHECK(j["lines"].size() == 2);
    }
  }
  CHECK_FALSE(is_failed_line(r.at(2).dump()));
}

TEST_CASE("batch: without_timings drops exactly the *_seconds fields, at any depth", "[batch]") {
  const json j = {{"fit_seconds", 1.0}, {"seconds", 2.0}, {"a", {{"x_seconds", 3}, {"y", 4}}}, {"l", {{{"z_seconds", 5}}}}};
  CHECK(without_timings(j) == json{{"seconds", 2.0}, {"a", {{"y", 4}}}, {"l", {json::object()}}});
}

TEST_CASE("batch: with several consumers the tail objects are split into guided pieces", "[batch]") {
  const auto m = parse_manifest(R"({"objects": ["a", "b", "c"], "grasps": [{"candidates": 4}]})", "m.json");
  ManifestSource source(m, nullptr, 2);
  std::vector<std::pair<std::size_t, std::size_t>> pieces;  // (object, items)
  std::vector<std::size_t> all;
  while (auto a = source.next()) {
    pieces.emplace_back(a->object, a->items.size());
    all.insert(all.end(), a->items.begin(), a->items.end());
  }
  // a and b whole (as many objects left as consumers), then c in ceil(k/2) pieces: 2, 1, 1.
  const std::vector<std::pair<std::size_t, std::size_t>> expected = {{0, 4}, {1, 4}, {2, 2}, {2, 1}, {2, 1}};
  CHECK(pieces == expected);
  std::vector<std::size_t> order(12);
  for (std::size_t i = 0; i < 12; ++i) order[i] = i;
  CHECK(all == order);  // every item once
}

TEST_CASE("batch: pieces of one object in one process share its fit and give the same results", "[batch]") {
  const auto m = parse_manifest(R"({"settings": {"samples": 5, "restarts": 0},
      "objects": ["circle"], "grasps": ["default", {"candidates": 3, "points": 12}]})", "m.json");
  ManifestSource whole(m, nullptr), pieces(m, nullptr, 4);  // pieces: 1 + 1 + 1 + 1
  const auto a = run(m, whole, 1);
  const auto b = run(m, pieces, 2);
  REQUIRE(a.size() == 4);
  REQUIRE(b.size() == 4);
  for (std::size_t i = 0; i < 4; ++i) CHECK(a.at(i) == b.at(i));
}

TEST_CASE("batch: the progress line counts items and failures and estimates the time left", "[batch]") {
  BatchProgress progress(4);
  CHECK(progress.line().find("0/4 items, 0 failed") == 0);
  CHECK(progress.line().find("left") == std::string::npos);  // no estimate before the first item
  progress.add(false);
  progress.add(true);
  CHECK(progress.done() == 2);
  CHECK(progress.failed() == 1);
  const std::string line = progress.line();
  CHECK(line.find("2/4 items, 1 failed, ") == 0);
  CHECK(line.find(" items/s, about ") != std::string::npos);
  CHECK(line.substr(line.size() - 7) == " s left");
  progress.add(false);
  progress.add(false);
  CHECK(progress.line().find("left") == std::string::npos);  // done
}

TEST_CASE("batch: the settings' resolution and prior mean and bins reach every object's fit", "[batch]") {
  const auto m = parse_manifest(R"({"settings": {"samples": 0, "restarts": 0, "resolution": 16, "prior_mean": "zero",
      "bin": "off"}, "objects": ["circle"]})", "m.json");
  ManifestSource source(m, nullptr);
  const auto r = run(m, source, 1);
  REQUIRE(r.size() == 1);
  const json& j = r.begin()->second;
  INFO(j.dump().substr(0, 600));
  REQUIRE(j["outcome"] == "done");
  CHECK(j["fit"]["observed_as"].get<std::string>().find("16 nodes per axis") != std::string::npos);
  CHECK(j["fit"]["prior_mean"].get<std::string>().find("--prior-mean zero as asked") == 0);
  CHECK(j["fit"]["binning"] == "none (--bin 0)");
}
