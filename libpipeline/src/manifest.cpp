#include "gpis/pipeline/manifest.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <set>

#include <nlohmann/json.hpp>

#include "gpis/error.h"
#include "gpis/gp/read_file.h"
#include "gpis/gp/kernel.h"

namespace gpis::pipeline {
namespace {

using json = nlohmann::json;
namespace fs = std::filesystem;

struct Context {
  std::string source;
  fs::path folder;
  [[noreturn]] void fail(const std::string& where, const std::string& what) const {
    throw input_error(source + ": " + where + ": " + what);
  }
  std::string resolve(const std::string& p) const {
    const fs::path path(p);
    return path.is_absolute() || folder.empty() ? p : (folder / path).lexically_normal().string();
  }
};

void check_keys(const Context& c, const std::string& where, const json& j, const std::set<std::string>& allowed) {
  for (auto it = j.begin(); it != j.end(); ++it)
    if (!allowed.count(it.key())) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      c.fail(where, "unknown key '" + it.key() + "' (expected " + list + ")");
    }
}

std::string text_of(const Context& c, const std::string& where, const json& j) {
  if (!j.is_string() || j.get<std::string>().empty()) c.fail(where, "expected a non-empty string");
  return j.get<std::string>();
}

double number_of(const Context& c, const std::string& where, const json& j) {
  if (!j.is_number()) c.fail(where, "expected a number");
  const double v = j.get<double>();
  if (!std::isfinite(v)) c.fail(where, "expected a finite number");
  return v;
}

long long integer_of(const Context& c, const std::string& where, const json& j, long long lo, long long hi) {
  const double v = number_of(c, where, j);
  if (v != std::floor(v) || v < static_cast<double>(lo) || v > static_cast<double>(hi))
    c.fail(where, "expected an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " + j.dump());
  return static_cast<long long>(v);
}

std::string stem(const std::string& path) { return fs::path(path).stem().string(); }

GraspEntry parse_grasp(const Context& c, const std::string& where, const json& j, std::size_t index,
                       const BatchSettings& settings) {
  GraspEntry g;
  if (j.is_string()) {
    if (j.get<std::string>() != "default") c.fail(where, "'" + j.get<std::string>() + "': the only named grasp is \"default\"");
    g.id = "default";
    return g;
  }
  if (!j.is_object()) c.fail(where, "expected \"default\" or an object with file, grasp or candidates");
  check_keys(c, where, j, {"file", "grasp", "candidates", "seed", "points", "id", "jaw_width", "patch_radius"});
  const int kinds = static_cast<int>(j.contains("file")) + j.contains("grasp") + j.contains("candidates");
  if (kinds != 1) c.fail(where, "give exactly one of file, grasp and candidates");
  if ((j.contains("seed") || j.contains("points") || j.contains("jaw_width") || j.contains("patch_radius")) &&
      !j.contains("candidates"))
    c.fail(where, "seed, points, jaw_width and patch_radius belong to candidates");
  if (j.contains("file")) {
    g.kind = GraspEntry::Kind::File;
    g.path = c.resolve(text_of(c, where + ": file", j["file"]));
    g.id = stem(g.path);
  } else if (j.contains("grasp")) {
    g.kind = GraspEntry::Kind::Inline;
    if (!j["grasp"].is_object()) c.fail(where + ": grasp", "expected an object (the grasp file schema)");
    g.text = j["grasp"].dump();
    g.id = "g" + std::to_string(index);
  } else {
    g.kind = GraspEntry::Kind::Candidates;
    g.count = static_cast<int>(integer_of(c, where + ": candidates", j["candidates"], 1, 1000000));
    g.seed = j.contains("seed") ? static_cast<std::uint64_t>(integer_of(c, where + ": seed", j["seed"], 0,
                                                                        std::numeric_limits<int>::max()))
                                : settings.job.seed;
    if (j.contains("points")) g.points = static_cast<int>(integer_of(c, where + ": points", j["points"], 2, 100000));
    // Bad jaw values are usage errors (exit 2), as in a grasp file.
    if (j.contains("jaw_width")) {
      g.jaw_width = number_of(c, where + ": jaw_width", j["jaw_width"]);
      if (!(g.jaw_width > 0.0)) throw usage_error(c.source + ": " + where + ": jaw_width: must be > 0 (got " + j["jaw_width"].dump() + ")");
    }
    if (j.contains("patch_radius")) {
      g.patch_radius = number_of(c, where + ": patch_radius", j["patch_radius"]);
      if (g.patch_radius < 0.0)
        throw usage_error(c.source + ": " + where + ": patch_radius: must be >= 0 (got " + j["patch_radius"].dump() + ")");
    }
    g.id = "candidates";
  }
  if (j.contains("id")) g.id = text_of(c, where + ": id", j["id"]);
  return g;
}

std::vector<GraspEntry> parse_grasps(const Context& c, const std::string& where, const json& j,
                                     const BatchSettings& settings) {
  if (!j.is_array() || j.empty()) c.fail(where, "expected a non-empty array of grasps");
  std::vector<GraspEntry> out;
  std::set<std::string> ids;
  for (std::size_t i = 0; i < j.size(); ++i) {
    const std::string w = where + "[" + std::to_string(i) + "]";
    out.push_back(parse_grasp(c, w, j[i], i, settings));
    if (!ids.insert(out.back().id).second) c.fail(w, "grasp id '" + out.back().id + "' repeats (give \"id\")");
  }
  return out;
}

std::string choice_of(const Context& c, const std::string& where, const json& j, const std::vector<std::string>& allowed) {
  const std::string v = text_of(c, where, j);
  if (std::find(allowed.begin(), allowed.end(), v) == allowed.end()) {
    std::string list;
    for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
    c.fail(where, "'" + v + "' is not one of " + list);
  }
  return v;
}

std::vector<std::string> solver_choices() {
  auto names = solvers::SolverNames();
  names.insert(names.begin(), "auto");
  return names;
}

solvers::SolverOptions parse_solver(const Context& c, const json& j) {
  solvers::SolverOptions o = FitSettings::auto_solver();
  const std::string w = "settings: solver";
  if (j.is_string()) {
    o.type = choice_of(c, w, j, solver_choices());
    return o;
  }
  if (!j.is_object()) c.fail(w, "expected a back end's name or an object with \"type\"");
  check_keys(c, w, j, {"type", "inducing", "selection", "variance", "tolerance", "max_iterations", "preconditioner",
                       "preconditioner_rank", "probes"});
  if (!j.contains("type")) c.fail(w, "missing \"type\"");
  o.type = choice_of(c, w + ": type", j["type"], solver_choices());
  if (j.contains("inducing")) o.inducing = static_cast<int>(integer_of(c, w + ": inducing", j["inducing"], 1, 100000000));
  if (j.contains("selection")) o.selection = choice_of(c, w + ": selection", j["selection"], {"random", "farthest", "greedy"});
  if (j.contains("variance")) o.variance = choice_of(c, w + ": variance", j["variance"], {"sor", "dtc", "fitc"});
  if (j.contains("tolerance")) {
    o.tolerance = number_of(c, w + ": tolerance", j["tolerance"]);
    if (!(o.tolerance > 0)) c.fail(w + ": tolerance", "expected a tolerance > 0");
  }
  if (j.contains("max_iterations"))
    o.max_iterations = static_cast<int>(integer_of(c, w + ": max_iterations", j["max_iterations"], 1, 100000000));
  if (j.contains("preconditioner"))
    o.preconditioner = choice_of(c, w + ": preconditioner", j["preconditioner"], {"none", "jacobi", "pivchol"});
  if (j.contains("preconditioner_rank"))
    o.preconditioner_rank = static_cast<int>(integer_of(c, w + ": preconditioner_rank", j["preconditioner_rank"], 0, 100000));
  if (j.contains("probes")) o.probe_vectors = static_cast<int>(integer_of(c, w + ": probes", j["probes"], 1, 100000));
  return o;
}

BatchSettings parse_settings(const Context& c, const json& j) {
  BatchSettings s;
  if (!j.is_object()) c.fail("settings", "expected an object");
  check_keys(c, "settings", j,
             {"samples", "seed", "restarts", "friction", "miss_quality", "confidence", "solver", "kernel", "resolution",
              "views", "prior_mean", "bin", "row_budget"});
  FitSettings& fit = s.fit;
  if (j.contains("solver")) fit.solver = parse_solver(c, j["solver"]);
  if (j.contains("kernel")) {
    auto kernels = gp::Kernel::Names();
    kernels.insert(kernels.begin(), "auto");
    fit.kernel = choice_of(c, "settings: kernel", j["kernel"], kernels);
  }
  try {
    check_fit_names(fit.solver.type, fit.kernel);
  } catch (const Error& e) {
    c.fail("settings", e.what());
  }
  if (j.contains("resolution")) {
    fit.resolution = static_cast<int>(integer_of(c, "settings: resolution", j["resolution"], 0, 4096));
    if (fit.resolution == 1) c.fail("settings: resolution", "expected 0 (the default) or at least 2 nodes per axis");
  }
  if (j.contains("views")) fit.views = static_cast<int>(integer_of(c, "settings: views", j["views"], 0, 64));
  if (j.contains("row_budget"))
    fit.row_budget = static_cast<long>(integer_of(c, "settings: row_budget", j["row_budget"], 0, 1000000000));
  if (j.contains("prior_mean")) {
    const json& v = j["prior_mean"];
    if (!v.is_string() && !v.is_number()) c.fail("settings: prior_mean", "expected auto, max, ellipsoid, zero or a number");
    fit.prior_mean = v.is_string() ? v.get<std::string>() : v.dump();
    try {
      FitSettings::check_prior_mean(fit.prior_mean, "settings: prior_mean");
    } catch (const Error& e) {
      throw input_error(c.source + ": " + e.what());  // "<manifest>: settings: prior_mean: expected ..."
    }
  }
  if (j.contains("bin")) {
    const json& v = j["bin"];
    if (v.is_number()) {
      fit.bin = number_of(c, "settings: bin", v);
      if (!(fit.bin > 0.0)) c.fail("settings: bin", "expected \"auto\", \"off\" or a cell side > 0");
    } else if (v.is_string()) {
      try {
        fit.bin = FitSettings::parse_bin(v.get<std::string>(), "settings: bin");
      } catch (const Error&) {
        c.fail("settings: bin", "expected \"auto\", \"off\" or a cell side > 0");
      }
    } else {
      c.fail("settings: bin", "expected \"auto\", \"off\" or a cell side > 0");
    }
  }
  if (j.contains("samples")) s.job.samples = static_cast<long>(integer_of(c, "settings: samples", j["samples"], 0, 100000000));
  if (j.contains("seed"))
    s.job.seed = static_cast<std::uint64_t>(integer_of(c, "settings: seed", j["seed"], 0, std::numeric_limits<int>::max()));
  if (j.contains("restarts")) fit.restarts = static_cast<int>(integer_of(c, "settings: restarts", j["restarts"], 0, 1000));
  if (j.contains("friction")) {
    s.friction = number_of(c, "settings: friction", j["friction"]);
    if (!(s.friction > 0)) c.fail("settings: friction", "expected tau > 0");
  }
  if (j.contains("miss_quality")) s.job.miss_quality = number_of(c, "settings: miss_quality", j["miss_quality"]);
  if (j.contains("confidence")) {
    s.job.confidence = number_of(c, "settings: confidence", j["confidence"]);
    if (!(s.job.confidence > 0 && s.job.confidence < 1)) c.fail("settings: confidence", "expected a value in (0, 1)");
  }
  return s;
}

}  // namespace

Manifest parse_manifest(const std::string& text, const std::string& source) {
  Context c{source, fs::path(source).parent_path()};
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {
    throw input_error(source + ": not valid JSON (" + std::string(e.what()) + ")");
  }
  if (!j.is_object()) c.fail("top level", "expected an object with \"objects\"");
  check_keys(c, "top level", j, {"settings", "objects", "grasps"});
  Manifest m;
  m.path = source;
  if (j.contains("settings")) m.settings = parse_settings(c, j["settings"]);
  if (!j.contains("objects")) c.fail("objects", "missing (a non-empty array of objects)");
  const json& objects = j["objects"];
  if (!objects.is_array() || objects.empty()) c.fail("objects", "expected a non-empty array");
  const std::vector<GraspEntry> common =
      j.contains("grasps") ? parse_grasps(c, "grasps", j["grasps"], m.settings) : std::vector<GraspEntry>{GraspEntry{}};
  m.objects.reserve(objects.size());
  std::set<std::string> ids;
  for (std::size_t i = 0; i < objects.size(); ++i) {
    const std::string w = "objects[" + std::to_string(i) + "]";
    const json& o = objects[i];
    ObjectEntry e;
    if (o.is_string()) {
      e.source.bundled = text_of(c, w, o);
      e.id = e.source.bundled;
      e.grasps = common;
    } else {
      if (!o.is_object()) c.fail(w, "expected a bundled object's name or an object with name or data");
      check_keys(c, w, o, {"name", "data", "id", "grasps"});
      if (o.contains("name") == o.contains("data")) c.fail(w, "give exactly one of name and data");
      if (o.contains("name")) {
        e.source.bundled = text_of(c, w + ": name", o["name"]);
        e.id = e.source.bundled;
      } else {
        e.source.csv = c.resolve(text_of(c, w + ": data", o["data"]));
        e.id = stem(e.source.csv);
      }
      if (o.contains("id")) e.id = text_of(c, w + ": id", o["id"]);
      e.grasps = o.contains("grasps") ? parse_grasps(c, w + ": grasps", o["grasps"], m.settings) : common;
    }
    if (e.id.find('/') != std::string::npos) c.fail(w, "object id '" + e.id + "' contains '/' (give \"id\")");
    if (!ids.insert(e.id).second) c.fail(w, "object id '" + e.id + "' repeats (give \"id\")");
    m.objects.push_back(std::move(e));
  }
  m.object_items.resize(m.objects.size());
  for (std::size_t o = 0; o < m.objects.size(); ++o) {
    const auto& obj = m.objects[o];
    for (std::size_t g = 0; g < obj.grasps.size(); ++g) {
      const auto& entry = obj.grasps[g];
      const int n = entry.kind == GraspEntry::Kind::Candidates ? entry.count : 1;
      for (int k = 0; k < n; ++k) {
        Item item;
        item.object = o;
        item.grasp = g;
        item.candidate = entry.kind == GraspEntry::Kind::Candidates ? k : -1;
        item.key = obj.id + "/" + entry.id + (item.candidate >= 0 ? "#" + std::to_string(k) : "");
        m.object_items[o].push_back(m.items.size());
        m.items.push_back(std::move(item));
      }
    }
  }
  return m;
}

Manifest read_manifest(const std::string& path) {
  return parse_manifest(gp::read_file(path, "manifest"), path);
}

}  // namespace gpis::pipeline
