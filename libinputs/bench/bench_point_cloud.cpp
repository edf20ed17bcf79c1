// Point-cloud input benchmark (issue 4 targets): load a binary little-endian
// PLY of 10^6 points with normals (target <= 1 s), and build a Carr et al.
// training set from it with 5 mm voxel-grid downsampling (target <= 2 s).
// The cloud: 10^6 points uniform on a sphere of radius 0.15 m (float32 PLY,
// 24 MB), written to a temporary file first (not timed). Prints JSON.
//   bench_point_cloud [points] [repeats]
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <thread>

#include "gpis/inputs/point_cloud.h"

using namespace gpis::inputs;
using Clock = std::chrono::steady_clock;

int main(int argc, char** argv) {
  const Eigen::Index n = argc > 1 ? std::stol(argv[1]) : 1000000;
  const int repeats = argc > 2 ? std::stoi(argv[2]) : 3;
  std::mt19937_64 rng(1);
  std::normal_distribution<double> g(0.0, 1.0);
  PointCloud cloud;
  cloud.dim = 3;
  cloud.points.resize(3, n);
  cloud.normals.resize(3, n);
  for (Eigen::Index j = 0; j < n; ++j) {
    Eigen::Vector3d v(g(rng), g(rng), g(rng));
    v.normalize();
    cloud.normals.col(j) = v;
    cloud.points.col(j) = Eigen::Vector3d(0.5, 0.5, 0.5) + 0.15 * v;
  }
  const std::string path = (std::filesystem::temp_directory_path() / ("gpis_bench_cloud_" + std::to_string(::getpid()) + ".ply")).string();
  write_point_cloud(path, cloud, {BinaryEncoding::LittleEndian, true});
  const auto bytes = std::filesystem::file_size(path);

  std::vector<double> load, train;
  Eigen::Index values = 0, used = 0;
  std::string summary;
  for (int r = 0; r < repeats; ++r) {
    auto t0 = Clock::now();
    const PointCloud c = read_point_cloud(path);
    auto t1 = Clock::now();
    CloudTrainingOptions o;
    o.voxel_size = 0.005;
    CloudTrainingReport report;
    const auto data = cloud_to_training(c, o, &report);
    auto t2 = Clock::now();
    load.push_back(std::chrono::duration<double>(t1 - t0).count());
    train.push_back(std::chrono::duration<double>(t2 - t1).count());
    values = data.num_values();
    used = report.used_points;
    summary = report.summary();
  }
  std::filesystem::remove(path);
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  nlohmann::json out = {{"benchmark", "point_cloud"},
                        {"points", n},
                        {"file_bytes", bytes},
                        {"format", "PLY binary_little_endian float32, x y z nx ny nz"},
                        {"load_seconds", load},
                        {"load_median_seconds", median(load)},
                        {"load_target_seconds", 1.0},
                        {"training_voxel_size", 0.005},
                        {"training_seconds", train},
                        {"training_median_seconds", median(train)},
                        {"training_target_seconds", 2.0},
                        {"voxels", used},
                        {"training_values", values},
                        {"report", summary},
                        {"hardware_threads", std::thread::hardware_concurrency()}};
  std::cout << out.dump(2) << "\n";
  return 0;
}
