#pragma once
// Shared by `gpis grasp`, `gpis rank` and `gpis batch`: a terminal progress bar, and running
// gnuplot on a script in a temporary directory. (Fitting an object: gpis/pipeline/object_fit.h.)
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
#include "gpis/gp/gaussian_process.h"
#include "gpis/grasp/grasp_file.h"
#include "gpis/pipeline/object_fit.h"

namespace gpis::app::grasping {

using pipeline::FittedObject;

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
