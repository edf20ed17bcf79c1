// Grasp files (JSON), see grasp_file.h.
#include "gpis/grasp/grasp_file.h"

#include <cmath>
#include <nlohmann/json.hpp>

#include "gpis/error.h"
#include "gpis/gp/read_file.h"
#include "gpis/grasp/grasp.h"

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

Error bad_value(const std::string& source, const std::string& key, const std::string& what) {
  return usage_error(source + ": " + key + ": " + what);
}

double read_number(const json& j, const std::string& source, const std::string& key) {
  if (!j.is_number()) throw bad(source, key, "not a number");
  return j.get<double>();
}

}  // namespace

GraspSpec parallel_jaw_grasp(const Workspace& workspace, const ParallelJaw& jaw, double friction, double torsion,
                             const std::string& source) {
  try {
    workspace.validate();
  } catch (const Error& e) {
    throw bad(source, "workspace", e.what());
  }
  if (workspace.dim() != 3) throw bad(source, "jaw", "a parallel jaw needs a 3-D workspace");
  if (jaw.center.size() != 3 || !jaw.center.allFinite()) throw bad(source, "jaw.center", "expected 3 finite numbers");
  if (jaw.axis.size() != 3 || !jaw.axis.allFinite()) throw bad(source, "jaw.axis", "expected 3 finite numbers");
  if (!(jaw.axis.norm() > 0.0)) throw bad_value(source, "jaw.axis", "has length zero");
  if (!std::isfinite(jaw.width) || !(jaw.width > 0.0))
    throw bad_value(source, "jaw.width", "must be finite and > 0 (got " + std::to_string(jaw.width) + ")");
  if (!std::isfinite(jaw.approach)) throw bad(source, "jaw.approach", "not finite");
  if (!workspace.contains(jaw.center)) throw bad(source, "jaw.center", "lies outside the workspace");
  GraspSpec spec;
  spec.friction = friction;
  spec.torsion = torsion;
  spec.workspace = workspace;
  spec.jaw = jaw;
  const Eigen::VectorXd u = jaw.axis.normalized();
  for (const double sign : {-1.0, 1.0}) {
    // The finger on the `sign` side starts at center + sign (w/2) u (or where the axis leaves
    // the workspace, 1e-9 of that distance inside) and closes along -sign u.
    const Eigen::VectorXd out = sign * u;
    double reach = 0.5 * jaw.width;
    try {
      reach = std::min(reach, (1.0 - 1e-9) * exit_distance(workspace, {jaw.center, out}));
    } catch (const Error&) {
      throw bad(source, "jaw.center", "lies on the workspace boundary with the axis pointing out");
    }
    if (!(reach > 0.0)) throw bad(source, "jaw.center", "lies on the workspace boundary with the axis pointing out");
    spec.lines.push_back({Eigen::VectorXd(jaw.center + reach * out), Eigen::VectorXd(-out)});
  }
  spec.validate(source);
  return spec;
}

void GraspSpec::validate(const std::string& source) const {
  if (!std::isfinite(friction) || friction <= 0.0)
    throw bad(source, "friction", "must be finite and > 0 (got " + std::to_string(friction) + ")");
  if (!std::isfinite(torsion) || torsion < 0.0)
    throw bad_value(source, "torsion", "must be finite and >= 0 (got " + std::to_string(torsion) + ")");
  if (torsion > 0.0 && workspace.dim() != 3) throw bad(source, "torsion", "soft-finger contacts need a 3-D grasp");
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
  if (j.contains("torsion") && j.contains("patch_radius"))
    throw bad(source, "torsion", "give torsion or patch_radius, not both");
  if (j.contains("torsion")) spec.torsion = read_number(j["torsion"], source, "torsion");
  if (j.contains("patch_radius")) {
    const double a = read_number(j["patch_radius"], source, "patch_radius");
    if (!std::isfinite(a) || a < 0.0)
      throw bad_value(source, "patch_radius", "must be finite and >= 0 (got " + std::to_string(a) + ")");
    spec.torsion = soft_finger_torsion(spec.friction, a);
  }
  if (j.contains("jaw")) {
    if (j.contains("contacts"))
      throw bad(source, "jaw", "a grasp is either point contacts (\"contacts\") or a parallel jaw (\"jaw\"), not both");
    const auto& jj = j["jaw"];
    if (!jj.is_object()) throw bad(source, "jaw", "expected {\"center\": [...], \"axis\": [...], \"width\": w}");
    for (const char* k : {"center", "axis", "width"})
      if (!jj.contains(k)) throw bad(source, std::string("jaw.") + k, "missing");
    ParallelJaw jaw;
    jaw.center = read_vector(jj["center"], source, "jaw.center");
    jaw.axis = read_vector(jj["axis"], source, "jaw.axis");
    jaw.width = read_number(jj["width"], source, "jaw.width");
    if (jj.contains("approach")) jaw.approach = read_number(jj["approach"], source, "jaw.approach");
    GraspSpec out = parallel_jaw_grasp(spec.workspace, jaw, spec.friction, spec.torsion, source);
    out.points_per_line = spec.points_per_line;
    out.validate(source);
    return out;
  }
  if (!j.contains("contacts") || !j["contacts"].is_array()) throw bad(source, "contacts", "missing (expected an array, or a \"jaw\")");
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
  if (spec.torsion > 0.0) j["torsion"] = spec.torsion;
  if (spec.points_per_line > 0) j["points_per_line"] = spec.points_per_line;
  if (spec.jaw) {
    j["jaw"] = {{"center", vec(spec.jaw->center)}, {"axis", vec(spec.jaw->axis)}, {"width", spec.jaw->width},
                {"approach", spec.jaw->approach}};
    return j.dump(2) + "\n";
  }
  j["contacts"] = json::array();
  for (const auto& l : spec.lines) j["contacts"].push_back({{"start", vec(l.start)}, {"direction", vec(l.direction)}});
  return j.dump(2) + "\n";
}

}  // namespace gpis::grasp
