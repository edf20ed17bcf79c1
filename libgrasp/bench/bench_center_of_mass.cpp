// Benchmark of the expected centre of mass (eq. 14, issue 5 target: 100 x 100
// grid <= 50 ms) for a GP fitted to an occluded 25 x 25 TSDF of a bundled
// object (fixed hyperparameters: SE, sigma_f = 1, l = 2 grid cells). Times the
// prediction of 10^4 points with variance separately. Prints JSON.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "gpis/gp/allocator.h"
#include "gpis/gp/gaussian_process.h"
#include "gpis/grasp/center_of_mass.h"
#include "gpis/inputs/tsdf.h"

using Clock = std::chrono::steady_clock;

int main(int argc, char** argv) {
  gpis::gp::keep_freed_memory_for_reuse();  // what the gpis binary does first (gpis/gp/allocator.h)
  const std::string object = argc > 1 ? argv[1] : "marker";
  gpis::inputs::TsdfOptions t;
  t.occlude = true;
  const auto r = gpis::inputs::render_tsdf_full(object, t);
  gpis::gp::GaussianProcess gp(gpis::gp::Kernel::Create("se", 2), r.data);
  Eigen::VectorXd theta = gp.log_params();
  theta(0) = 0.0;
  for (Eigen::Index p = 1; p < theta.size(); ++p) theta(p) = std::log(2.0);
  gp.set_log_params(theta);
  gp.fit();
  gpis::grasp::Workspace w;
  w.lower = Eigen::Vector2d(1.0, 1.0);
  w.upper = Eigen::Vector2d(25.0, 25.0);
  nlohmann::json out;
  out["object"] = object;
  out["observations"] = r.data.num_values();
  const Eigen::MatrixXd cells = gpis::grasp::workspace_cells(w, 100);
  const int reps = 10;
  auto t0 = Clock::now();
  std::clock_t c0 = std::clock();
  for (int i = 0; i < reps; ++i) (void)gp.predict(cells, false);
  out["predict_1e4_with_variance_ms"] = 1e3 * std::chrono::duration<double>(Clock::now() - t0).count() / reps;
  out["predict_1e4_with_variance_cpu_ms"] = 1e3 * static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC / reps;
  // Eq. 14 alone from a given field (Phi(-m/s) per cell and the weighted sum).
  {
    const gpis::gp::Prediction p = gp.predict(cells, false);
    t0 = Clock::now();
    for (int i = 0; i < reps; ++i) (void)gpis::grasp::center_of_mass_from_field(cells, p.mean, p.variance, 0.0576);
    out["com_from_field_1e4_ms"] = 1e3 * std::chrono::duration<double>(Clock::now() - t0).count() / reps;
  }
  // The centre of mass at the library's default chunking and at chunk 1000 (the
  // previous default): median and minimum wall time over reps, and process CPU time
  // (all threads; includes BLAS/OpenMP threads spinning while they wait).
  gpis::grasp::FieldCenterOfMass c;
  nlohmann::json runs = nlohmann::json::array();
  for (const Eigen::Index chunk : {gpis::grasp::CenterOfMassOptions{}.chunk, Eigen::Index{1000}}) {
    gpis::grasp::CenterOfMassOptions o;
    o.resolution = 100;
    o.chunk = chunk;
    std::vector<double> wall;
    c0 = std::clock();
    for (int i = 0; i < reps; ++i) {
      t0 = Clock::now();
      c = gpis::grasp::expected_center_of_mass(gp, w, o);
      wall.push_back(1e3 * std::chrono::duration<double>(Clock::now() - t0).count());
    }
    std::sort(wall.begin(), wall.end());
    runs.push_back({{"chunk", chunk},
                    {"median_ms", wall[wall.size() / 2]},
                    {"min_ms", wall.front()},
                    {"cpu_ms", 1e3 * static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC / reps},
                    {"com", {c.mean(0), c.mean(1)}}});
  }
  out["com_100x100"] = runs;
  out["com"] = {c.mean(0), c.mean(1)};
  out["expected_area"] = c.expected_size;
  out["degenerate"] = c.degenerate;
  std::cout << out.dump(2) << std::endl;
  return 0;
}
