#pragma once
// The Table I objects of the benchmarks (paper Sec. VII): the paper's four seed objects
// (../shared, when present) and the bundled 2-D analogues (occluded TSDF renderings), each
// with a GPIS of fixed hyperparameters (SE, sigma_f = 1, l = 2 grid cells) in the workspace
// [1, 25]^2. Used by bench_table1 and bench_contact_lines.
#include <Eigen/Core>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "gpis/gp/csv_reader.h"
#include "gpis/gp/gaussian_process.h"
#include "gpis/grasp/line_of_action.h"
#include "gpis/inputs/objects.h"
#include "gpis/inputs/tsdf.h"

#ifndef GPIS_SHARED_DIR_BENCH
#define GPIS_SHARED_DIR_BENCH "/work/shared"
#endif

namespace gpis::bench {

struct Table1Object {
  std::string name, source;  // source: "seed" or "bundled"
  gp::TrainingData data;
  Eigen::Vector2d centre;
};

inline grasp::Workspace table1_workspace() {
  grasp::Workspace w;
  w.lower = Eigen::Vector2d(1.0, 1.0);
  w.upper = Eigen::Vector2d(25.0, 25.0);
  return w;
}

inline std::vector<Table1Object> table1_objects() {
  const char* env = std::getenv("GPIS_SHARED_DIR");
  const std::string seed_dir = std::string(env ? env : GPIS_SHARED_DIR_BENCH) + "/data/seed-objects";
  std::vector<Table1Object> out;
  for (const std::string n : {"marker", "tape", "loofa", "stapler"}) {
    const std::string path = seed_dir + "/" + n + "_observed.csv";
    if (std::filesystem::exists(path)) out.push_back({n, "seed", gp::read_training_csv(path), Eigen::Vector2d(13.0, 13.0)});
  }
  for (const std::string n : {"marker", "tape", "loofa", "stapler"}) {
    inputs::TsdfOptions t;
    t.occlude = true;
    const auto& info = inputs::find_object(n);
    out.push_back({n, "bundled", inputs::render_tsdf(n, t), Eigen::Vector2d(info.center(0), info.center(1))});
  }
  return out;
}

// The fixed-hyperparameter GPIS of Table I.
inline gp::GaussianProcess table1_fit(const gp::TrainingData& data) {
  gp::GaussianProcess g(gp::Kernel::Create("se", 2), data);
  Eigen::VectorXd theta = g.log_params();
  theta(0) = 0.0;
  for (Eigen::Index p = 1; p < theta.size(); ++p) theta(p) = std::log(2.0);
  g.set_log_params(theta);
  g.fit();
  return g;
}

}  // namespace gpis::bench
