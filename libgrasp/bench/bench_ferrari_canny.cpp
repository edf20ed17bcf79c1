// Ferrari–Canny quality per grasp: 2-D with 2 contacts (target <= 5 µs), 3-D with 4
// contacts, l = 8 (target <= 50 µs) and 3-D soft-finger parallel-jaw grasps (2 contacts with
// torsion, l = 8, 32 wrenches; target <= 50 µs), on seeded random grasps; force-closure and other grasps
// are timed separately because the latter need no hull (Wolfe distance only). Prints JSON.
// Usage: bench_ferrari_canny [grasps_per_case]
#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdlib>
#include <iostream>
#include <random>
#include <vector>

#include "gpis/grasp/ferrari_canny.h"

using gpis::grasp::FerrariCannyOptions;
using gpis::grasp::Grasp;
using gpis::grasp::HullMethod;

namespace {

Eigen::VectorXd random_unit(std::mt19937_64& rng, int dim) {
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::VectorXd v(dim);
  for (int c = 0; c < dim; ++c) v(c) = normal(rng);
  return v.normalized();
}

Grasp random_grasp(std::mt19937_64& rng, int dim, int contacts) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Grasp g;
  g.dim = dim;
  g.center_of_mass = Eigen::VectorXd::Zero(dim);
  for (int i = 0; i < contacts; ++i) {
    const Eigen::VectorXd c = random_unit(rng, dim);
    g.contacts.push_back(c);
    g.normals.push_back((-c + 0.5 * random_unit(rng, dim)).normalized());
  }
  g.friction = 0.3 + 0.7 * unit(rng);
  return g;
}

// A roughly antipodal soft-finger pair (a parallel-jaw grasp), torsion gamma in [0.02, 0.2].
Grasp random_jaw_grasp(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Grasp g = random_grasp(rng, 3, 2);
  g.contacts[1] = (-g.contacts[0] + 0.3 * random_unit(rng, 3)).normalized();
  g.normals[0] = (-g.contacts[0] + 0.3 * random_unit(rng, 3)).normalized();
  g.normals[1] = (-g.contacts[1] + 0.3 * random_unit(rng, 3)).normalized();
  g.torsion = 0.02 + 0.18 * unit(rng);
  return g;
}

// Mean seconds per call over the grasps, best of three passes.
double seconds_per_grasp(const std::vector<Grasp>& grasps, const FerrariCannyOptions& options) {
  double best = 1e300;
  for (int pass = 0; pass < 3; ++pass) {
    volatile double sink = 0.0;
    const auto start = std::chrono::steady_clock::now();
    for (const Grasp& g : grasps) sink = sink + gpis::grasp::ferrari_canny(g, options).quality;
    const std::chrono::duration<double> elapsed = std::chrono::steady_clock::now() - start;
    best = std::min(best, elapsed.count() / static_cast<double>(grasps.size()));
  }
  return best;
}

}  // namespace

int main(int argc, char** argv) {
  const int per_case = argc > 1 ? std::max(1, std::atoi(argv[1])) : 200;
  nlohmann::json out;
  out["benchmark"] = "ferrari_canny";
  out["note"] = "mean time per grasp, best of 3 passes; seeded random grasps, z at the origin";
  struct Case {
    int dim, contacts, edges;
    bool soft_jaw;
    HullMethod method;
    const char* method_name;
    double target_us;
  };
  const std::vector<Case> cases{{2, 2, 2, false, HullMethod::Automatic, "automatic (enumeration)", 5.0},
                                {2, 2, 2, false, HullMethod::Qhull, "qhull", 5.0},
                                {3, 4, 8, false, HullMethod::Automatic, "automatic (expanding polytope)", 50.0},
                                {3, 4, 8, false, HullMethod::Qhull, "qhull", 50.0},
                                {3, 2, 8, true, HullMethod::Automatic, "automatic (expanding polytope)", 50.0},
                                {3, 2, 8, true, HullMethod::Qhull, "qhull", 50.0}};
  for (const Case& c : cases) {
    std::mt19937_64 rng(2024);
    FerrariCannyOptions options;
    options.cone_edges = c.edges;
    options.hull_method = c.method;
    std::vector<Grasp> closure, other;
    while (static_cast<int>(closure.size()) < per_case || static_cast<int>(other.size()) < per_case) {
      Grasp g = c.soft_jaw ? random_jaw_grasp(rng) : random_grasp(rng, c.dim, c.contacts);
      auto& bucket = gpis::grasp::ferrari_canny(g, options).force_closure ? closure : other;
      if (static_cast<int>(bucket.size()) < per_case) bucket.push_back(std::move(g));
    }
    std::vector<Grasp> mixed(closure.begin(), closure.begin() + per_case / 2);
    mixed.insert(mixed.end(), other.begin(), other.begin() + per_case / 2);
    const double closure_us = 1e6 * seconds_per_grasp(closure, options);
    const double other_us = 1e6 * seconds_per_grasp(other, options);
    nlohmann::json row{{"dim", c.dim},
                       {"contacts", c.contacts},
                       {"cone_edges", c.edges},
                       {"contact_model", c.soft_jaw ? "soft_finger parallel jaw" : "point"},
                       {"hull", c.method_name},
                       {"grasps", per_case},
                       {"force_closure_us_per_grasp", closure_us},
                       {"not_force_closure_us_per_grasp", other_us},
                       {"half_and_half_us_per_grasp", 0.5 * (closure_us + other_us)},
                       {"target_us", c.target_us},
                       {"force_closure_meets_target", closure_us <= c.target_us}};
    out["results"].push_back(row);
    std::cerr << row.dump() << "\n";
  }
  std::cout << out.dump(2) << "\n";
}
