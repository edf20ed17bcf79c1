// Seed-object fit benchmark (issue 4 target <= 0.2 s): load a 2-D seed object
// (../shared/data/seed-objects/<name>_observed.csv) and fit it with the dense
// back end at fixed hyperparameters (SE kernel, sigma_f = 1, l = 2 grid cells),
// load + fit timed together, best and median of the repeats. Prints JSON;
// {"skipped": ...} when the seed objects are absent.
//   bench_seed_fit [repeats] [seed-objects dir]   (or set GPIS_SHARED_DIR)
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>

#include "gpis/gp/csv_reader.h"
#include "gpis/gp/gaussian_process.h"
#include "gpis/gp/kernel.h"

using Clock = std::chrono::steady_clock;

int main(int argc, char** argv) {
  const int repeats = argc > 1 ? std::stoi(argv[1]) : 5;
  // Default: $GPIS_SHARED_DIR, else <repo>/../shared found from this file's path.
  const char* env = std::getenv("GPIS_SHARED_DIR");
  const std::string shared = env != nullptr && *env != '\0'
                                 ? std::string(env)
                                 : (std::filesystem::path(__FILE__).parent_path() / "../../../shared").lexically_normal().string();
  const std::string dir = argc > 2 ? argv[2] : shared + "/data/seed-objects";
  nlohmann::json objects = nlohmann::json::array();
  for (const char* name : {"marker", "tape", "loofa", "stapler"}) {
    const std::string path = dir + "/" + name + "_observed.csv";
    if (!std::filesystem::exists(path)) {
      std::cout << nlohmann::json{{"benchmark", "seed_fit"}, {"skipped", path + " is absent"}}.dump(2) << "\n";
      return 0;
    }
    std::vector<double> load, fit, total;
    Eigen::Index n = 0;
    for (int r = 0; r < repeats; ++r) {
      const auto t0 = Clock::now();
      gpis::gp::TrainingData d = gpis::gp::read_training_csv(path);
      const auto t1 = Clock::now();
      auto k = gpis::gp::Kernel::Create("se", 2, false);
      k->set_log_params((Eigen::VectorXd(2) << 0.0, std::log(2.0)).finished());
      gpis::gp::GpOptions o;
      o.solver.type = "dense";
      gpis::gp::GaussianProcess g(std::move(k), std::move(d), o);
      g.fit();
      const auto t2 = Clock::now();
      n = g.data().num_observations();
      load.push_back(std::chrono::duration<double>(t1 - t0).count());
      fit.push_back(std::chrono::duration<double>(t2 - t1).count());
      total.push_back(std::chrono::duration<double>(t2 - t0).count());
    }
    std::vector<double> sorted = total;
    std::sort(sorted.begin(), sorted.end());
    objects.push_back({{"object", name}, {"observations", n}, {"load_seconds", load}, {"fit_seconds", fit},
                       {"total_best_seconds", sorted.front()}, {"total_median_seconds", sorted[sorted.size() / 2]}});
  }
  std::cout << nlohmann::json{{"benchmark", "seed_fit"}, {"back_end", "dense"}, {"kernel", "se sigma_f=1 l=2"},
                              {"target_seconds", 0.2}, {"objects", objects}}.dump(2)
            << "\n";
  return 0;
}
