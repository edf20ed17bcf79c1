// Grasp files (JSON), see grasp_file.h.
#include "gpis/grasp/grasp_file.h"

#include <cmath>
#include <nlohmann/json.hpp>

#include "gpis/error.h"
#include "gpis/gp/read_file.h"

namespace gpis::grasp {
namespace {

using json = nlohmann::json;

Error bad(const std::string& source, const std::string& key, const std::string& what) {
  return input_error(source + ": " + key + ": " + what);
}

Eigen::VectorXd read_vector(const json& j, const std::string& source, const std::string& key) {
  if (!j.is_array()) throw bad(source, key, "expected an array of 2 or 3 numbers");
  if (j.size() < 2 || j.size() > 3) throw bad(source, key, "expected 2 or 3 numbers, got " + std::to_string(j.size()));
  Eigen::VectorXd v(static_cast<Eigen::Index>(j.size()));
  for (std::size_t i = 0; i < j.size(); ++i) {
    // JSON has no NaN; nlohmann maps NaN/inf written by other tools to null.
    if (!j[i].is_number()) throw bad(source, key, "entry " + std::to_string(i) + " is not a finite number");
    v[static_cast<Eigen::Index>(i)] = j[i].get<double>();
    if (!std::isfinite(v[static_cast<Eigen::Index>(i)])) throw bad(source, key, "entry " + std::to_string(i) + " is not finite");
  }
  return v;
}

}  // namespace

void GraspSpec::validate(const std::string& source) const {
  if (!std::isfinite(friction) || friction <= 0.0)
    throw bad(source, "friction", "must be finite and > 0 (got " + std::to_string(friction) + ")");
  try {
    workspace.validate();
  } catch (const Error& e) {
    throw bad(source, "workspace", e.what());
  }
  if (lines.size() < 2)
    throw bad(source, "contacts", "at least 2 contacts are needed (got " + std::to_string(lines.size()) + ")");
  if (points_per_line != 0 && (points_per_line < 2 || points_per_line > kMaxLinePoints))
    throw bad(source, "points_per_line", "must be in 2.." + std::to_string(kMaxLinePoints));
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const std::string key = "contacts[" + std::to_string(i) + "]";
    const auto& line = lines[i];
    if (line.start.size() != dim() || line.direction.size() != dim())
      throw bad(source, key, "start and direction need " + std::to_string(dim()) + " coordinates (the workspace's)");
    if (!line.start.allFinite() || !line.direction.allFinite()) throw bad(source, key, "not finite");
    if (!workspace.contains(line.start)) throw bad(source, key + ".start", "lies outside the workspace");
    if (line.direction.norm() == 0.0) throw bad(source, key + ".direction", "is zero");
    try {
      (void)exit_distance(workspace, line);
    } catch (const Error& e) {
      throw bad(source, key, e.what());
    }
  }
}

GraspSpec parse_grasp_json(const std::string& text, const std::string& source) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {
    throw input_error(source + ": not valid JSON (" + std::string(e.what()) + ")");
  }
  if (!j.is_object()) throw input_error(source + ": expected a JSON object");
  GraspSpec spec;
  if (!j.contains("friction")) throw bad(source, "friction", "missing");
  if (!j["friction"].is_number()) throw bad(source, "friction", "not a number");
  spec.friction = j["friction"].get<double>();
  if (!j.contains("workspace") || !j["workspace"].is_object())
    throw bad(source, "workspace", "missing (expected {\"lower\": [...], \"upper\": [...]})");
  for (const char* k : {"lower", "upper"})
    if (!j["workspace"].contains(k)) throw bad(source, std::string("workspace.") + k, "missing");
  spec.workspace.lower = read_vector(j["workspace"]["lower"], source, "workspace.lower");
  spec.workspace.upper = read_vector(j["workspace"]["upper"], source, "workspace.upper");
  if (j.contains("points_per_line")) {
    if (!j["points_per_line"].is_number_integer()) throw bad(source, "points_per_line", "not an integer");
    spec.points_per_line = j["points_per_line"].get<Eigen::Index>();
    if (spec.points_per_line == 0) throw bad(source, "points_per_line", "must be in 2.." + std::to_string(kMaxLinePoints));
  }
  if (!j.contains("contacts") || !j["contacts"].is_array()) throw bad(source, "contacts", "missing (expected an array)");
  for (std::size_t i = 0; i < j["contacts"].size(); ++i) {
    const auto& c = j["contacts"][i];
    const std::string key = "contacts[" + std::to_string(i) + "]";
    if (!c.is_object() || !c.contains("start") || !c.contains("direction"))
      throw bad(source, key, "expected {\"start\": [...], \"direction\": [...]}");
    spec.lines.push_back({read_vector(c["start"], source, key + ".start"),
                          read_vector(c["direction"], source, key + ".direction")});
  }
  spec.validate(source);
  return spec;
}

GraspSpec read_grasp_file(const std::string& path) {
  return parse_grasp_json(gp::read_file(path, "grasp file"), path);
}

std::string grasp_to_json(const GraspSpec& spec) {
  auto vec = [](const Eigen::VectorXd& v) { return std::vector<double>(v.data(), v.data() + v.size()); };
  json j;
  j["friction"] = spec.friction;
  j["workspace"] = {{"lower", vec(spec.workspace.lower)}, {"upper", vec(spec.workspace.upper)}};
  if (spec.points_per_line > 0) j["points_per_line"] = spec.points_per_line;
  j["contacts"] = json::array();
  for (const auto& l : spec.lines) j["contacts"].push_back({{"start", vec(l.start)}, {"direction", vec(l.direction)}});
  return j.dump(2) + "\n";
}

}  // namespace gpis::grasp
