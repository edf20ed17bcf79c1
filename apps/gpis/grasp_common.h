#pragma once
// Shared by `gpis grasp` and `gpis rank`: fit a GPIS to a bundled object (an occluded TSDF
// view, as `gpis demo`) or to a CSV file, the default grasp, a terminal progress bar, and
// running gnuplot on a script in a temporary directory.
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <string>

#include "gpis/error.h"
#include "gpis/gp/csv_reader.h"
#include "gpis/gp/gaussian_process.h"
#include "gpis/gp/hyperparameter_optimizer.h"
#include "gpis/grasp/grasp_file.h"
#include "gpis/inputs/objects.h"
#include "gpis/inputs/tsdf.h"

namespace gpis::app::grasping {

struct FittedObject {
  std::string name;  // object name or CSV path
  std::unique_ptr<gp::GaussianProcess> gp;
  grasp::Workspace workspace;
  Eigen::VectorXd center;  // a point inside the object's bounding box
  double spacing = 1.0;
  double fit_seconds = 0.0;
};

inline bool stderr_is_terminal() { return ::isatty(2) == 1; }

// "[#####     ] 50% label" on stderr, only on a terminal.
class Progress {
 public:
  Progress(std::string label, long total) : label_(std::move(label)), total_(total), on_(stderr_is_terminal()) {}
  void update(long done) {
    if (!on_ || total_ <= 0) return;
    const int width = 30, filled = static_cast<int>(width * done / total_);
    std::fprintf(stderr, "\r[%s%s] %3ld%% %s", std::string(static_cast<std::size_t>(filled), '#').c_str(),
                 std::string(static_cast<std::size_t>(width - filled), ' ').c_str(), 100 * done / total_, label_.c_str());
    if (done >= total_) std::fprintf(stderr, "\n");
    std::fflush(stderr);
  }
  void note(const std::string& what) {
    if (on_) std::fprintf(stderr, "%s\n", what.c_str());
  }

 private:
  std::string label_;
  long total_;
  bool on_;
};

// Fit as `gpis demo` does: SE kernel, length scales started at 2 grid cells, multi-start LML.
inline FittedObject fit_object(const std::string& object, const std::string& csv, std::uint64_t seed, int restarts) {
  const auto t0 = std::chrono::steady_clock::now();
  FittedObject fo;
  gp::TrainingData data;
  if (!csv.empty()) {
    if (!object.empty()) throw usage_error("give --object or --data, not both");
    data = gp::read_training_csv(csv);
    fo.name = csv;
    const Eigen::MatrixXd& X = data.X;
    fo.workspace.lower = X.rowwise().minCoeff();
    fo.workspace.upper = X.rowwise().maxCoeff();
    try {
      fo.workspace.validate();
    } catch (const Error&) {
      throw input_error(csv + ": the observations do not span a box (the workspace is their bounding box)");
    }
    // Centre: the bounding box of the observed points inside (f < 0), else the workspace's centre.
    Eigen::VectorXd lo = fo.workspace.upper, hi = fo.workspace.lower;
    bool any = false;
    for (Eigen::Index k = 0; k < X.cols(); ++k)
      if (data.y[k] < 0) {
        lo = lo.cwiseMin(X.col(k));
        hi = hi.cwiseMax(X.col(k));
        any = true;
      }
    fo.center = any ? Eigen::VectorXd(0.5 * (lo + hi)) : Eigen::VectorXd(0.5 * (fo.workspace.lower + fo.workspace.upper));
    fo.spacing = (fo.workspace.upper - fo.workspace.lower).maxCoeff() / 24.0;
  } else {
    const std::string name = object.empty() ? "marker" : object;
    const auto& info = inputs::find_object(name);
    inputs::TsdfOptions tsdf;
    tsdf.seed = seed;
    tsdf.occlude = true;
    const auto rendering = inputs::render_tsdf_full(name, tsdf);
    data = rendering.data;
    fo.name = name;
    fo.workspace.lower = info.workspace_lower;
    fo.workspace.upper = info.workspace_upper;
    fo.center = info.center;
    fo.spacing = rendering.spacing;
  }
  fo.gp = std::make_unique<gp::GaussianProcess>(gp::Kernel::Create("se", data.dim), data);
  Eigen::VectorXd theta = fo.gp->log_params();
  for (int p = 1; p < theta.size(); ++p) theta[p] = std::log(2.0 * fo.spacing);
  fo.gp->set_log_params(theta);
  gp::OptimizerOptions opt;
  opt.restarts = restarts;
  opt.seed = seed;
  (void)gp::optimize_hyperparameters(*fo.gp, opt);
  if (!fo.gp->fitted()) fo.gp->fit();
  fo.fit_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return fo;
}

// Two antipodal lines through the object's centre from outside, along x (2-D and 3-D).
inline grasp::GraspSpec default_grasp(const FittedObject& fo, double friction) {
  grasp::GraspSpec spec;
  spec.friction = friction;
  spec.workspace = fo.workspace;
  const int d = fo.workspace.dim();
  Eigen::VectorXd a = fo.center, b = fo.center, dir = Eigen::VectorXd::Zero(d);
  a[0] = fo.workspace.lower[0];
  b[0] = fo.workspace.upper[0];
  dir[0] = 1.0;
  spec.lines.push_back({a, dir});
  spec.lines.push_back({b, -dir});
  spec.validate("default grasp");
  return spec;
}

// Runs gnuplot on `script` (written to dir/plot.gp). Throws Io naming the output on failure.
inline void run_gnuplot(const std::filesystem::path& dir, const std::string& script, const std::string& output) {
  const auto path = dir / "plot.gp";
  std::ofstream(path) << script;
  const std::string cmd = "gnuplot '" + path.string() + "' >'" + (dir / "gnuplot.log").string() + "' 2>&1";
  if (std::system(cmd.c_str()) != 0) {
    std::ifstream log(dir / "gnuplot.log");
    std::string first;
    std::getline(log, first);
    throw io_error(output + ": gnuplot failed (" + first + ")");
  }
}

// A fresh temporary directory removed on destruction.
struct TempDir {
  std::filesystem::path path;
  TempDir() {
    path = std::filesystem::temp_directory_path() / ("gpis_plot_" + std::to_string(::getpid()) + "_" +
                                                     std::to_string(reinterpret_cast<std::uintptr_t>(this)));
    std::filesystem::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
};

inline std::string terminal_for(const std::string& output) {
  const auto ext = std::filesystem::path(output).extension().string();
  if (ext == ".svg") return "svg size 1500,500";
  if (ext == ".png") return "pngcairo size 1500,500";
  throw usage_error("--plot: " + output + " must end in .png or .svg");
}

// Writes the GPIS mean and band on a fine grid (gnuplot grid format) and the contour script
// lines that extract the zero level set and the +-2 sigma band into dir/c0, cm, cp.
inline std::string contour_script(const gp::GaussianProcess& gp, const grasp::Workspace& ws,
                                  const std::filesystem::path& dir) {
  const int n = 80;
  Eigen::MatrixXd Q(2, n * n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      Q.col(i * n + j) << ws.lower[0] + (ws.upper[0] - ws.lower[0]) * i / (n - 1),
          ws.lower[1] + (ws.upper[1] - ws.lower[1]) * j / (n - 1);
  const auto p = gp.predict(Q, false);
  std::ofstream f(dir / "field.dat");
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      const int k = i * n + j;
      const double s = std::sqrt(p.variance[k]);
      f << Q(0, k) << " " << Q(1, k) << " " << p.mean[k] << " " << p.mean[k] - 2 * s << " " << p.mean[k] + 2 * s << "\n";
    }
    f << "\n";
  }
  const std::string d = dir.string();
  return "set contour base\nset cntrparam levels discrete 0\nunset surface\nset view map\n"
         "set table '" + d + "/c0.dat'\nsplot '" + d + "/field.dat' u 1:2:3 w l\nunset table\n"
         "set table '" + d + "/cm.dat'\nsplot '" + d + "/field.dat' u 1:2:4 w l\nunset table\n"
         "set table '" + d + "/cp.dat'\nsplot '" + d + "/field.dat' u 1:2:5 w l\nunset table\n"
         "unset contour\nset surface\n";
}

}  // namespace gpis::app::grasping
