// The batch manifest: items and keys in order, settings, relative paths, and errors that name
// the manifest and the place in it.
#include <catch2/catch.hpp>

#include "gpis/error.h"
#include "gpis/pipeline/manifest.h"

using gpis::pipeline::GraspEntry;
using gpis::pipeline::parse_manifest;

TEST_CASE("manifest: objects x grasps give items in object order with unique keys", "[manifest]") {
  const auto m = parse_manifest(R"({
      "settings": {"samples": 7, "seed": 3, "restarts": 2, "friction": 0.4, "miss_quality": -2, "confidence": 0.9},
      "objects": ["marker", {"name": "tape", "id": "tape-a"},
                  {"data": "scans/mug.csv", "grasps": [{"file": "g/pinch.json"}]}],
      "grasps": ["default", {"grasp": {"friction": 0.5}, "id": "wide"}, {"candidates": 3, "seed": 9, "points": 11}]})",
                                "/data/batches/m.json");
  CHECK(m.settings.job.samples == 7);
  CHECK(m.settings.job.seed == 3);
  CHECK(m.settings.fit.restarts == 2);
  CHECK(m.settings.friction == 0.4);
  CHECK(m.settings.job.miss_quality == -2);
  CHECK(m.settings.job.confidence == 0.9);
  REQUIRE(m.objects.size() == 3);
  CHECK(m.objects[1].id == "tape-a");
  CHECK(m.objects[2].id == "mug");
  CHECK(m.objects[2].source.csv == "/data/batches/scans/mug.csv");
  CHECK(m.objects[2].grasps[0].path == "/data/batches/g/pinch.json");
  CHECK(m.objects[0].grasps[2].kind == GraspEntry::Kind::Candidates);
  CHECK(m.objects[0].grasps[2].seed == 9);
  CHECK(m.objects[0].grasps[2].points == 11);
  // 5 items (default, wide, 3 candidates) for each of two objects, then the mug's one.
  REQUIRE(m.items.size() == 11);
  const std::vector<std::string> first = {"marker/default", "marker/wide", "marker/candidates#0", "marker/candidates#1",
                                          "marker/candidates#2", "tape-a/default"};
  for (std::size_t i = 0; i < first.size(); ++i) CHECK(m.items[i].key == first[i]);
  CHECK(m.items[10].key == "mug/pinch");
  CHECK(m.items[4].candidate == 2);
  CHECK(m.items[1].candidate == -1);
  REQUIRE(m.object_items.size() == 3);
  CHECK(m.object_items[1].front() == 5);
  CHECK(m.object_items[2] == std::vector<std::size_t>{10});
}

TEST_CASE("manifest: defaults are one default grasp and the gpis grasp settings", "[manifest]") {
  const auto m = parse_manifest(R"({"objects": ["circle"]})", "m.json");
  REQUIRE(m.items.size() == 1);
  CHECK(m.items[0].key == "circle/default");
  const gpis::pipeline::GraspJobOptions defaults;
  CHECK(m.settings.job.samples == defaults.samples);
  CHECK(m.settings.job.seed == defaults.seed);
  CHECK(m.settings.job.confidence == defaults.confidence);
  // A candidate generator's seed defaults to the settings' seed.
  const auto s = parse_manifest(R"({"settings": {"seed": 5}, "objects": ["circle"], "grasps": [{"candidates": 1}]})", "m.json");
  CHECK(s.objects[0].grasps[0].seed == 5);
}

TEST_CASE("manifest: structural errors name the manifest and the place", "[manifest]") {
  auto message = [](const std::string& text) -> std::string {
    try {
      (void)parse_manifest(text, "b.json");
    } catch (const gpis::Error& e) {
      CHECK(e.category() == gpis::ErrorCategory::Input);
      return e.what();
    }
    return "no error";
  };
  CHECK(message("[1, 2]") == "b.json: top level: expected an object with \"objects\"");
  CHECK(message(R"({"objects": ["a/b"]})").find("b.json: objects[0]: object id 'a/b' contains '/'") == 0);
  CHECK(message(R"({"objects": [{"data": "x/m.csv"}, {"data": "y/m.csv"}]})") ==
        "b.json: objects[1]: object id 'm' repeats (give \"id\")");
  CHECK(message(R"({"objects": [{"name": "marker", "grasps": []}]})") ==
        "b.json: objects[0]: grasps: expected a non-empty array of grasps");
  CHECK(message(R"({"objects": ["marker"], "grasps": [{"file": "g.json", "seed": 2}]})") ==
        "b.json: grasps[0]: seed, points, jaw_width and patch_radius belong to candidates");
  CHECK(message(R"({"objects": ["marker"], "grasps": [{"candidates": 2.5}]})").find("grasps[0]: candidates: expected an integer") !=
        std::string::npos);
  CHECK(message(R"({"objects": ["marker"], "settings": {"confidence": 1}})") ==
        "b.json: settings: confidence: expected a value in (0, 1)");
  CHECK(message(R"({"objects": ["marker"], "grasps": [{"grasp": [1]}]})") ==
        "b.json: grasps[0]: grasp: expected an object (the grasp file schema)");
}

TEST_CASE("manifest: generated jaw candidates take a jaw width and a patch radius, bad ones are usage errors",
          "[manifest]") {
  const auto m = parse_manifest(
      R"({"objects": ["sphere"], "grasps": [{"candidates": 2, "jaw_width": 0.3, "patch_radius": 0.02}]})", "b.json");
  REQUIRE(m.items.size() == 2);
  CHECK(m.objects[0].grasps[0].jaw_width == 0.3);
  CHECK(m.objects[0].grasps[0].patch_radius == 0.02);
  auto usage = [](const std::string& text) -> std::string {
    try {
      (void)parse_manifest(text, "b.json");
    } catch (const gpis::Error& e) {
      CHECK(e.category() == gpis::ErrorCategory::Usage);
      return e.what();
    }
    return "no error";
  };
  CHECK(usage(R"({"objects": ["sphere"], "grasps": [{"candidates": 2, "jaw_width": 0}]})")
            .find("b.json: grasps[0]: jaw_width: must be > 0") == 0);
  CHECK(usage(R"({"objects": ["sphere"], "grasps": [{"candidates": 2, "patch_radius": -1}]})")
            .find("b.json: grasps[0]: patch_radius: must be >= 0") == 0);
}

TEST_CASE("manifest: the training back end is a setting, by name or with its options", "[manifest]") {
  CHECK(parse_manifest(R"({"objects": ["circle"]})", "m.json").settings.fit.solver.type == "auto");
  CHECK(parse_manifest(R"({"objects": ["circle"], "settings": {"solver": "cg"}})", "m.json").settings.fit.solver.type == "cg");
  CHECK(parse_manifest(R"({"objects": ["circle"], "settings": {"kernel": "wendland4"}})", "m.json").settings.fit.kernel ==
        "wendland4");
  CHECK_THROWS_WITH(parse_manifest(R"({"objects": ["circle"], "settings": {"solver": "sparse", "kernel": "se"}})", "m.json"),
                    Catch::Contains("--kernel se cannot be used with --solver sparse"));
  const auto m = parse_manifest(R"({"objects": ["circle"], "settings": {"solver": {"type": "sor", "inducing": 50,
      "selection": "greedy", "variance": "fitc"}}})", "m.json");
  CHECK(m.settings.fit.solver.type == "sor");
  CHECK(m.settings.fit.solver.inducing == 50);
  CHECK(m.settings.fit.solver.selection == "greedy");
  CHECK(m.settings.fit.solver.variance == "fitc");
  CHECK_THROWS_WITH(parse_manifest(R"({"objects": ["circle"], "settings": {"solver": "qr"}})", "m.json"),
                    Catch::StartsWith("m.json: settings: solver: 'qr' is not one of auto, dense"));
  CHECK_THROWS_WITH(parse_manifest(R"({"objects": ["circle"], "settings": {"solver": {"inducing": 5}}})", "m.json"),
                    "m.json: settings: solver: missing \"type\"");
}

TEST_CASE("manifest: the fit's resolution and views and prior mean and bins are settings checked at parse", "[manifest]") {
  const auto m = parse_manifest(
      R"({"objects": ["sphere"], "settings": {"resolution": 16, "views": 4, "prior_mean": "ellipsoid", "bin": 0.004}})",
      "m.json");
  CHECK(m.settings.fit.resolution == 16);
  CHECK(m.settings.fit.views == 4);
  CHECK(m.settings.fit.prior_mean == "ellipsoid");
  CHECK(m.settings.fit.bin == 0.004);
  const auto d = parse_manifest(R"({"objects": ["sphere"]})", "m.json").settings.fit;  // gpis grasp's defaults
  CHECK(d.resolution == 0);
  CHECK(d.views == kDefaultViews);
  CHECK(d.prior_mean == "auto");
  CHECK(d.bin < 0.0);
  CHECK(parse_manifest(R"({"objects": ["sphere"], "settings": {"bin": "off"}})", "m.json").settings.fit.bin == 0.0);
  CHECK(parse_manifest(R"({"objects": ["sphere"], "settings": {"prior_mean": 0.5}})", "m.json").settings.fit.prior_mean ==
        "0.5");
  const auto fails = [](const char* settings) {
    try {
      parse_manifest(std::string(R"({"objects": ["sphere"], "settings": )") + settings + "}", "m.json");
    } catch (const gpis::Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  CHECK(fails(R"({"views": 65})").find("m.json: settings: views:") == 0);
  CHECK(fails(R"({"resolution": 1})") == "m.json: settings: resolution: expected 0 (the default) or at least 2 nodes per axis");
  CHECK(fails(R"({"prior_mean": "sphere"})") ==
        "m.json: settings: prior_mean: expected auto, max, ellipsoid, zero or a finite number (got 'sphere')");
  CHECK(fails(R"({"bin": -1})") == "m.json: settings: bin: expected \"auto\", \"off\" or a cell side > 0");
  CHECK(fails(R"({"bin": "wide"})") == "m.json: settings: bin: expected \"auto\", \"off\" or a cell side > 0");
  CHECK(d.row_budget == gpis::pipeline::kRowBudget);
  CHECK(parse_manifest(R"({"objects": ["sphere"], "settings": {"row_budget": 0}})", "m.json").settings.fit.row_budget == 0);
  CHECK(fails(R"({"row_budget": -5})") == "m.json: settings: row_budget: expected an integer in [0, 1000000000], got -5");
}
