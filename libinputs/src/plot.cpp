// GPIS pictures with gnuplot, and the zero level set as a mesh (plot.h).
#include "gpis/inputs/plot.h"

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "byte_io.h"
#include "gpis/error.h"
#include "gpis/gp/atomic_file.h"
#include "gpis/inputs/marching.h"
#include "gpis/gp/read_file.h"

namespace gpis::inputs {
namespace {

namespace fs = std::filesystem;

// A scratch directory removed when it goes out of scope.
struct ScratchDir {
  fs::path path;
  ScratchDir() {
    const char* tmp = std::getenv("TMPDIR");
    std::string pattern = std::string(tmp != nullptr && *tmp != '\0' ? tmp : "/tmp") + "/gpis-plot-XXXXXX";
    if (::mkdtemp(pattern.data()) == nullptr) throw io_error("plot: cannot create a temporary directory " + pattern);
    path = pattern;
  }
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;
  ~ScratchDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
};

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && detail::lower(s.substr(s.size() - suffix.size())) == suffix;
}

void write_text(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  if (!out) throw io_error("plot: cannot write " + path.string());
}

// Runs gnuplot on the script in `dir`; throws Io with gnuplot's first message line on failure.
void run_gnuplot(const fs::path& dir) {
  const std::string command = "cd '" + dir.string() + "' && gnuplot plot.gp > gnuplot.log 2>&1";
  const int status = std::system(command.c_str());
  if (status == -1) throw io_error("plot: cannot run gnuplot");
  const int code = WIFEXITED(status) ? WEXITSTATUS(status) : 128;
  if (code == 0) return;
  std::ifstream log(dir / "gnuplot.log");
  std::string first, line;
  while (std::getline(log, line)) {
    if (line.find_first_not_of(" \t^") != std::string::npos) {
      first += (first.empty() ? "" : " | ") + line;
      if (first.size() > 200) break;
    }
  }
  if (code == 127) throw io_error("plot: gnuplot not found (install Debian gnuplot-nox)");
  throw io_error("plot: gnuplot failed (exit status " + std::to_string(code) + "): " + first);
}

std::string num(double v) { return detail::format_double(v); }

}  // namespace

void default_plot_box(const gp::GaussianProcess& gp, Eigen::VectorXd* lower, Eigen::VectorXd* upper) {
  const gp::TrainingData& d = gp.data();
  // Block copies, not `all << d.X, d.grad_X`: without gradients grad_X may be 0 x 0 (validate()
  // allows it), and Eigen's comma initializer then fails its size assertion (debug builds).
  Eigen::MatrixXd all(d.dim, d.X.cols() + d.grad_X.cols());
  all.leftCols(d.X.cols()) = d.X;
  if (d.grad_X.cols() > 0) all.rightCols(d.grad_X.cols()) = d.grad_X;
  Eigen::VectorXd lo = all.rowwise().minCoeff(), hi = all.rowwise().maxCoeff();
  const Eigen::VectorXd pad = (0.05 * (hi - lo)).cwiseMax(1e-6 * (1.0 + lo.cwiseAbs().maxCoeff()));
  *lower = lo - pad;
  *upper = hi + pad;
}

PlotSummary plot_gpis(const gp::GaussianProcess& gp, const std::string& out_path, const PlotOptions& options) {
  const int dim = gp.data().dim;
  const bool png = ends_with(out_path, ".png"), svg = ends_with(out_path, ".svg");
  if (!png && !svg) throw usage_error(out_path + ": unknown image extension (expected .png or .svg)");
  if (options.resolution < 2 || options.resolution > 2000) {
    throw usage_error("plot resolution " + std::to_string(options.resolution) + " (expected 2 to 2000)");
  }
  if (!(options.band_sigmas > 0.0)) throw usage_error("plot band must be > 0 standard deviations");
  PlotSummary summary;
  if (options.lower.size() == 0 && options.upper.size() == 0) {
    default_plot_box(gp, &summary.lower, &summary.upper);
  } else {
    if (options.lower.size() != dim || options.upper.size() != dim || !(options.upper.array() > options.lower.array()).all()) {
      throw usage_error("plot box: lower and upper need " + std::to_string(dim) + " coordinates each, lower < upper");
    }
    summary.lower = options.lower;
    summary.upper = options.upper;
  }
  // The two axes drawn and, in 3-D, the fixed one.
  int ax = 0, ay = 1, fixed = -1;
  double fixed_value = 0.0;
  if (dim == 3) {
    if (options.slice_axis < 0 || options.slice_axis > 2) throw usage_error("slice axis must be 0, 1 or 2 (x, y or z)");
    fixed = options.slice_axis;
    ax = fixed == 0 ? 1 : 0;
    ay = fixed == 2 ? 1 : 2;
    fixed_value = std::isnan(options.slice_value) ? 0.5 * (summary.lower(fixed) + summary.upper(fixed)) : options.slice_value;
    if (!std::isfinite(fixed_value)) throw usage_error("slice value must be finite");
  } else if (dim != 2) {
    throw usage_error("plot: a " + std::to_string(dim) + "-D GP (expected 2-D or 3-D)");
  }
  const int n = options.resolution;
  const auto q = static_cast<Eigen::Index>(n) * n;
  Eigen::MatrixXd Q(dim, q);
  const double x0 = summary.lower(ax), x1 = summary.upper(ax), y0 = summary.lower(ay), y1 = summary.upper(ay);
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      const Eigen::Index c = i + static_cast<Eigen::Index>(n) * j;
      Q(ax, c) = x0 + (x1 - x0) * i / (n - 1);
      Q(ay, c) = y0 + (y1 - y0) * j / (n - 1);
      if (fixed >= 0) Q(fixed, c) = fixed_value;
    }
  }
  const gp::Prediction p = gp.predict(Q);
  if (!p.mean.allFinite() || !p.variance.allFinite()) throw numerical_error("plot: the posterior is not finite on the grid");
  const Eigen::VectorXd sd = p.variance.cwiseSqrt();
  summary.grid_points = q;
  summary.max_sd = sd.maxCoeff();

  ScratchDir dir;
  std::string grid;
  grid.reserve(static_cast<std::size_t>(q) * 80);
  const double k = options.band_sigmas;
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      const Eigen::Index c = i + static_cast<Eigen::Index>(n) * j;
      grid += num(Q(ax, c)) + " " + num(Q(ay, c)) + " " + num(p.mean(c)) + " " + num(sd(c)) + " " +
              num(p.mean(c) - k * sd(c)) + " " + num(p.mean(c) + k * sd(c)) + "\n";
    }
    grid += "\n";
  }
  write_text(dir.path / "grid.dat", grid);
  // Samples: inside (f < -t), surface (|f| <= t), outside (f > t), t = 15% of max |f|
  // (the seed objects' surface threshold for a TSDF truncated at 1).
  const gp::TrainingData& d = gp.data();
  const double t = 0.15 * (d.y.size() > 0 ? d.y.cwiseAbs().maxCoeff() : 0.0);
  // 3-D: samples within a slab around the plane, half-width the larger of one
  // picture grid step and half the samples' typical spacing (box volume / count)^(1/3).
  double slab = 0.0;
  if (fixed >= 0) {
    const double volume = (summary.upper - summary.lower).prod();
    const double spacing = std::cbrt(volume / static_cast<double>(std::max<Eigen::Index>(1, d.X.cols())));
    slab = std::max((summary.upper(fixed) - summary.lower(fixed)) / (n - 1), 0.5 * spacing);
  }
  std::string inside, surface, outside;
  for (Eigen::Index c = 0; c < d.X.cols(); ++c) {
    if (fixed >= 0 && std::abs(d.X(fixed, c) - fixed_value) > slab) continue;
    const std::string row = num(d.X(ax, c)) + " " + num(d.X(ay, c)) + "\n";
    (d.y(c) < -t ? inside : d.y(c) > t ? outside : surface) += row;
    ++summary.samples_drawn;
  }
  // gnuplot refuses to plot an empty file; a point far outside the box stands in.
  const std::string nowhere = num(x0 - 10 * (x1 - x0)) + " " + num(y0 - 10 * (y1 - y0)) + "\n";
  write_text(dir.path / "inside.dat", inside.empty() ? nowhere : inside);
  write_text(dir.path / "surface.dat", surface.empty() ? nowhere : surface);
  write_text(dir.path / "outside.dat", outside.empty() ? nowhere : outside);

  const char* axis_names[] = {"x", "y", "z"};
  std::ostringstream title;
  if (!options.title.empty()) {
    title << options.title;
  } else {
    title << "GPIS (" << gp.kernel().name() << " kernel, " << d.num_values() << " values";
    if (d.num_gradients() > 0) title << ", " << d.num_gradients() << " normals";
    title << ")";
    if (fixed >= 0) title << ", slice " << axis_names[fixed] << " = " << fixed_value;
  }
  std::string escaped;
  for (const char ch : title.str()) escaped += ch == '\'' ? std::string("''") : std::string(1, ch);
  const std::string image = png ? "image.png" : "image.svg";
  const std::string ks = num(k);
  std::ostringstream s;
  s << (png ? "set terminal pngcairo enhanced font 'Sans,11' size " : "set terminal svg enhanced font 'Sans,11' size ")
    << options.width << "," << options.height << "\n"
    << "set output '" << image << "'\n"
    << "set contour base\nset cntrparam levels discrete 0\nunset surface\nset view map\n"
    << "set table 'c_mean.dat'\nsplot 'grid.dat' using 1:2:3 with lines\nunset table\n"
    << "set table 'c_outer.dat'\nsplot 'grid.dat' using 1:2:5 with lines\nunset table\n"
    << "set table 'c_inner.dat'\nsplot 'grid.dat' using 1:2:6 with lines\nunset table\n"
    << "unset contour\n"
    << "set title '" << escaped << "'\n"
    << "set xlabel '" << axis_names[ax] << "'\nset ylabel '" << axis_names[ay] << "'\n"
    << "set size ratio -1\n"
    << "set xrange [" << num(x0) << ":" << num(x1) << "]\nset yrange [" << num(y0) << ":" << num(y1) << "]\n"
    << "set cbrange [0:" << num(summary.max_sd > 0 ? summary.max_sd : 1.0) << "]\n"
    << "set cblabel 'posterior standard deviation of f'\n"
    << "set palette defined (0 '#f7fbff', 0.5 '#9ecae1', 1 '#2171b5')\n"
    << "set key outside top center horizontal box opaque\n"
    << "plot 'grid.dat' using 1:2:4 with image notitle, \\\n"
    << "  'c_outer.dat' using 1:2 with lines dt 2 lw 2 lc rgb '#d62728' title 'mean - " << ks << " sd = 0', \\\n"
    << "  'c_inner.dat' using 1:2 with lines dt 2 lw 2 lc rgb '#2ca02c' title 'mean + " << ks << " sd = 0', \\\n"
    << "  'c_mean.dat' using 1:2 with lines lw 3 lc rgb 'black' title 'mean = 0', \\\n"
    << "  'outside.dat' using 1:2 with points pt 6 ps 0.6 lc rgb '#7f7f7f' title 'f > 0 samples', \\\n"
    << "  'surface.dat' using 1:2 with points pt 7 ps 0.8 lc rgb '#ff7f0e' title 'f = 0 samples', \\\n"
    << "  'inside.dat' using 1:2 with points pt 5 ps 0.6 lc rgb '#9467bd' title 'f < 0 samples'\n"
    << "unset output\n";
  write_text(dir.path / "plot.gp", s.str());
  run_gnuplot(dir.path);
  const fs::path produced = dir.path / image;
  std::error_code ec;
  if (!fs::exists(produced, ec) || fs::file_size(produced, ec) == 0) throw io_error("plot: gnuplot produced no image");
  gp::write_file_atomically(out_path, gp::read_file(produced.string()));
  return summary;
}

TriangleMesh zero_level_mesh(const gp::GaussianProcess& gp, const Eigen::VectorXd& lower, const Eigen::VectorXd& upper,
                             int resolution) {
  if (gp.data().dim != 3) throw usage_error("zero_level_mesh: a 3-D GP is needed");
  if (resolution < 2 || resolution > 400) throw usage_error("mesh resolution " + std::to_string(resolution) + " (expected 2 to 400)");
  Grid g = make_grid(lower, upper, resolution);
  g.values = gp.predict_mean(g.points());
  if (!g.values.allFinite()) throw numerical_error("zero_level_mesh: the posterior mean is not finite on the grid");
  TriangleMesh mesh = marching_tetrahedra(g, 0.0);
  if (mesh.num_vertices() > 0) {
    // The posterior sigma at each vertex: where the shape is uncertain.
    const auto at = gp.predict(mesh.vertices, false);
    mesh.quality = at.variance.cwiseMax(0.0).cwiseSqrt();
    if (!mesh.quality.allFinite()) throw numerical_error("zero_level_mesh: the posterior variance is not finite on the mesh");
  }
  return mesh;
}

}  // namespace gpis::inputs
