// `gpis contact`: the grasp-parameter distributions along one line of action
// (paper Sec. V, issue 5): the contact distribution (3b exact discrete, 3a the
// paper's formula) with P(miss), the inward normal distribution (eq. 13), c_bar,
// n_bar, E||c - c_bar||, E||n - n_bar||, the expected centre of mass (eq. 14),
// and their Monte Carlo validation (plain KL, the paper's KL, TV). JSON out,
// written atomically; optional plot in the style of the paper's Figs. 4-8.
// 2-D and 3-D: in 3-D the normals live on S^2 (equal-area bins), the centre-of-mass
// grid defaults to 20 cells per axis, and there is no figure (--plot is refused;
// the JSON's "figure" says so).
#if defined(GPIS_HAVE_GRASP) && defined(GPIS_HAVE_INPUTS)

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "command.h"
#include "solver_flags.h"
#include "gpis/error.h"
#include "gpis/gp/atomic_file.h"
#include "gpis/gp/csv_reader.h"
#include "gpis/gp/gaussian_process.h"
#include "gpis/gp/hyperparameter_optimizer.h"
#include "gpis/grasp/center_of_mass.h"
#include "gpis/grasp/line_distributions.h"
#include "gpis/grasp/mvn_cdf.h"
#include "gpis/inputs/objects.h"
#include "gpis/inputs/tsdf.h"
#include "gpis/pipeline/grasp_job.h"
#include "gpis/pipeline/object_fit.h"

namespace gpis::app {
namespace {

struct ContactArgs {
  std::string object, data, start, direction, out, plot;
  std::string method = "conditional";  // 3b estimator: conditional | line
  SolverFlags solver;
  int points = 100;
  int resolution = 0;  // --object: TSDF nodes per axis (pipeline::default_resolution unless given)
  bool resolution_given = false;
  int views = 0;  // --object: depth cameras instead of the TSDF grid
  std::string prior_mean = "auto";
  long samples = 100000;
  std::uint64_t seed = 1;
  // In grid cells unless given: 2 and 1 cells (a cell: the rendering's node spacing for
  // --object, 1 for 2-D --data, the data's largest bounding-box side / 24 for 3-D --data).
  double length_scale = 2.0, signal_std = 1.0;
  bool length_scale_given = false, signal_std_given = false;
  int restarts = -1;  // -1: fixed hyperparameters
  int com_resolution = 100;  // 3-D: 20 unless given
  bool com_resolution_given = false;
  bool paper = true;
  int threads = 0;  // --method conditional: threads for its random shifts (0: one per core)
};

grasp::ContactMethod parse_method(const std::string& text) {
  if (text == "line") return grasp::ContactMethod::LineOrder;
  if (text == "conditional") return grasp::ContactMethod::Conditional;
  throw usage_error("--method: unknown method '" + text + "' (expected line or conditional)");
}

Eigen::VectorXd parse_vector(const std::string& text, const char* option) {
  std::vector<double> v;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const double x = std::strtod(item.c_str(), &end);
    if (item.empty() || end == item.c_str() || *end != '\0' || !std::isfinite(x))
      throw usage_error(std::string(option) + ": '" + text + "' is not a comma-separated list of numbers (expected x,y or x,y,z)");
    v.push_back(x);
  }
  if (v.size() != 2 && v.size() != 3)
    throw usage_error(std::string(option) + ": expected 2 or 3 numbers (x,y or x,y,z), got " + std::to_string(v.size()));
  return Eigen::Map<Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}


nlohmann::json divergence_json(const grasp::Divergence& d) {
  auto num = [](double x) -> nlohmann::json { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json("inf"); };
  return {{"kl_analytic_to_mc", num(d.kl_pq)}, {"kl_mc_to_analytic", num(d.kl_qp)},
          {"paper_kl", d.paper_kl}, {"total_variation", d.total_variation}, {"common_bins", d.common_bins}};
}

// Writes data files and a gnuplot script into a temp dir, runs gnuplot, moves the picture onto `path`.
void make_plot(const std::string& path, const gp::GaussianProcess& gp, const grasp::Workspace& w,
               const grasp::LineDistributions& d, const grasp::LineValidation& v) {
  namespace fs = std::filesystem;
  const std::string ext = fs::path(path).extension().string();
  std::string terminal;
  if (ext == ".png") terminal = "pngcairo size 900,1200";
  else if (ext == ".svg") terminal = "svg size 900,1200";
  else throw usage_error("--plot: '" + path + "' must end in .png or .svg");
  char tmpl[] = "/tmp/gpis_contact_XXXXXX";
  if (!mkdtemp(tmpl)) throw io_error("--plot: cannot create a temporary directory");
  const fs::path dir(tmpl);
  struct Cleanup { fs::path p; ~Cleanup() { std::error_code ec; fs::remove_all(p, ec); } } cleanup{dir};
  // GPIS mean and +-2 sigma on a 100 x 100 grid (gnuplot grid format: blank line between rows).
  const int R = 100;
  const Eigen::MatrixXd cells = grasp::workspace_cells(w, R);
  const gp::Prediction p = gp.predict(cells, false);
  {
    std::ofstream g(dir / "grid.dat");
    for (int j = 0; j < R; ++j) {
      for (int i = 0; i < R; ++i) {
        const Eigen::Index c = static_cast<Eigen::Index>(j) * R + i;
        const double s = std::sqrt(p.variance(c));
        g << cells(0, c) << ' ' << cells(1, c) << ' ' << p.mean(c) << ' ' << p.mean(c) - 2 * s << ' '
          << p.mean(c) + 2 * s << '\n';
      }
      g << '\n';
    }
    std::ofstream l(dir / "line.dat");
    l << d.line.a(0) << ' ' << d.line.a(1) << '\n' << d.line.b(0) << ' ' << d.line.b(1) << '\n';
    std::ofstream c(dir / "contact.dat");
    const Eigen::Index T = d.line.size();
    for (Eigen::Index k = 0; k < T; ++k)
      c << d.line.t(k) << ' ' << d.contact.probability(k) << ' ' << v.contact_histogram(k) << ' '
        << (d.has_paper ? d.paper.probability_with_miss(k) : 0.0) << '\n';
    std::ofstream n(dir / "normals.dat");
    for (Eigen::Index b = 0; b < d.bins.size(); ++b) {
      const Eigen::VectorXd u = d.bins.centre(b);
      n << std::atan2(u(1), u(0)) * 180.0 / M_PI << ' ' << (d.has_contact ? d.normals.probability(b) : 0.0) << ' '
        << (v.has_contact ? v.normal_histogram(b) : 0.0) << '\n';
    }
  }
  const double dt = d.line.step, da = 360.0 / static_cast<double>(d.bins.size());
  std::ofstream s(dir / "plot.gp");
  s << "set contour base\nset cntrparam levels discrete 0\nunset surface\nset view map\n"
    << "set table 'c0.dat'\nsplot 'grid.dat' u 1:2:3 w l\nset table 'cm.dat'\nsplot 'grid.dat' u 1:2:4 w l\n"
    << "set table 'cp.dat'\nsplot 'grid.dat' u 1:2:5 w l\nunset table\nunset contour\n"
    << "set terminal " << terminal << "\nset output 'plot.out'\nset multiplot layout 3,1\n"
    << "set title 'GPIS zero level set (mean) with the 2-sigma band, and the line of action'\n"
    << "set size ratio -1\nset xrange [" << w.lower(0) << ":" << w.upper(0) << "]\nset yrange [" << w.lower(1) << ":"
    << w.upper(1) << "]\n"
    << "plot 'c0.dat' w l lw 2 lc rgb 'black' t 'mean f = 0', 'cm.dat' w l dt 2 lc rgb 'red' t 'mean - 2 sd = 0', "
    << "'cp.dat' w l dt 2 lc rgb 'blue' t 'mean + 2 sd = 0', 'line.dat' w lp lw 2 pt 7 lc rgb 'dark-green' t 'line of action'\n"
    << "set size noratio\nset autoscale\nset title sprintf('Contact along the line (P(miss): analytic %.4f, MC %.4f)', "
    << d.contact.p_miss << ", " << v.contact_histogram(v.contact_histogram.size() - 1) << ")\n"
    << "set xlabel 'arc length t'\nset ylabel 'probability'\nset style fill solid 0.6\nset boxwidth " << 0.4 * dt << "\n"
    << "plot 'contact.dat' u ($1-" << 0.2 * dt << "):2 w boxes lc rgb 'blue' t 'analytic (3b)', "
    << "'contact.dat' u ($1+" << 0.2 * dt << "):3 w boxes lc rgb 'red' t 'Monte Carlo', "
    << "'contact.dat' u 1:4 w l lw 2 lc rgb 'black' t 'paper formula (3a)'\n"
    << "set title 'Inward contact normal (angle)'\nset xlabel 'angle of n (degrees)'\nset boxwidth " << 0.4 * da << "\n"
    << "plot 'normals.dat' u ($1-" << 0.2 * da << "):2 w boxes lc rgb 'blue' t 'analytic (eq. 13)', "
    << "'normals.dat' u ($1+" << 0.2 * da << "):3 w boxes lc rgb 'red' t 'Monte Carlo'\n"
    << "unset multiplot\nset output\n";
  s.close();
  const std::string cmd = "cd '" + dir.string() + "' && gnuplot plot.gp > gnuplot.log 2>&1";
  const int rc = std::system(cmd.c_str());
  if (rc != 0 || !fs::exists(dir / "plot.out"))
    throw io_error("--plot: gnuplot failed (exit status " + std::to_string(rc) + ")");
  std::ifstream in(dir / "plot.out", std::ios::binary);
  std::stringstream buf;
  buf << in.rdbuf();
  gp::write_file_atomically(path, buf.str());
}

int run_contact(const ContactArgs& a) {
  if (a.object.empty() == a.data.empty())
    throw usage_error("give exactly one of --object NAME or --data CSV");
  if (a.start.empty() || a.direction.empty()) throw usage_error("--start and --direction are required");
  if (a.out.empty()) throw usage_error("--out is required (expected --out FILE.json)");
  if (a.points < 2) throw usage_error("--points must be >= 2, got " + std::to_string(a.points));
  if (a.samples < 1) throw usage_error("--samples must be >= 1");
  if (!(a.length_scale > 0.0) || !(a.signal_std > 0.0))
    throw usage_error("--length-scale and --signal-std must be > 0");
  if (!a.plot.empty()) {
    const std::string ext = std::filesystem::path(a.plot).extension().string();
    if (ext != ".png" && ext != ".svg") throw usage_error("--plot: '" + a.plot + "' must end in .png or .svg");
  }
  const grasp::ContactMethod method = parse_method(a.method);
  if (a.resolution_given && a.object.empty())
    throw usage_error("--resolution: applies to --object only (a --data CSV is used as it is)");
  if (a.com_resolution_given && a.com_resolution < 1)
    throw usage_error("--com-resolution must be >= 1, got " + std::to_string(a.com_resolution));
  const Eigen::VectorXd start = parse_vector(a.start, "--start");
  const Eigen::VectorXd direction = parse_vector(a.direction, "--direction");
  if (!a.object.empty()) {
    const auto& info = inputs::find_object(a.object);
    const int max_resolution = info.dim == 2 ? 400 : 40;
    if (a.resolution_given && (a.resolution < 4 || a.resolution > max_resolution))
      throw usage_error("--resolution: " + std::to_string(a.resolution) + " is out of range (4.." +
                        std::to_string(max_resolution) + " for a " + std::to_string(info.dim) + "-D object)");
  }
  // One fit path with `gpis grasp` (pipeline::fit_object): the same rendering, workspace and
  // spacing; the SE kernel on the chosen back end, fixed hyperparameters unless --restarts.
  pipeline::FitSettings fs;
  fs.seed = a.seed;
  fs.resolution = a.resolution_given ? a.resolution : 0;
  fs.views = a.views;
  fs.prior_mean = a.prior_mean;
  fs.solver = checked(a.solver);
  fs.kernel = "se";
  fs.restarts = std::max(0, a.restarts);
  fs.optimize = a.restarts >= 0;
  pipeline::ObjectData object = pipeline::load_object({a.object, a.data}, fs);
  const grasp::Workspace w = object.workspace;
  const int dim = w.dim();
  const double cell = object.spacing;  // grid cell: the unit of the default hyperparameters
  if (start.size() != dim) throw usage_error("--start: the data are " + std::to_string(dim) + "-D");
  if (direction.size() != dim) throw usage_error("--direction: the data are " + std::to_string(dim) + "-D");
  if (dim == 3 && !a.plot.empty())
    throw usage_error("--plot: the figure is 2-D only (level-set contours, normal angles); not available for 3-D data");
  grasp::LineOfAction line{start, direction};
  (void)grasp::exit_distance(w, line);  // the bad-line errors before any fitting
  const double length_scale = a.length_scale_given ? a.length_scale : a.length_scale * cell;
  const double signal_std = a.signal_std_given ? a.signal_std : a.signal_std * cell;
  fs.initial_log_params = gp::Kernel::Create("se", dim)->log_params();
  fs.initial_log_params(0) = std::log(signal_std);
  for (Eigen::Index p = 1; p < fs.initial_log_params.size(); ++p) fs.initial_log_params(p) = std::log(length_scale);
  const pipeline::FittedObject fitted = pipeline::fit_object(std::move(object), fs);
  const gp::GaussianProcess& gp = *fitted.gp;
  grasp::LineDistributionOptions o;
  o.T = a.points;
  o.contact.seed = a.seed;
  o.contact.method = method;
  // 3b: the library's adaptive default (ContactOptions); the normals: LineDistributionOptions'.
  if (a.threads < 0) throw usage_error("--threads must be >= 0 (0: one per core)");
  o.contact.threads = a.threads;
  o.paper_formula = a.paper;
  const grasp::LineDistributions d = grasp::line_distributions(gp, line, w, o);
  const grasp::LineValidation v = grasp::validate_line_distributions(d, a.samples, a.seed + 1);
  grasp::CenterOfMassOptions co;
  co.resolution = a.com_resolution_given || dim == 2 ? a.com_resolution : 20;
  const grasp::FieldCenterOfMass com = grasp::expected_center_of_mass(gp, w, co);

  nlohmann::json j;
  j["input"] = a.object.empty() ? nlohmann::json{{"data", a.data}}
                                 : nlohmann::json{{"object", a.object}, {"resolution", a.resolution_given ? a.resolution : pipeline::default_resolution(dim)}, {"views", a.views}};
  j["dimension"] = dim;
  j["workspace"] = {{"lower", to_std(w.lower)}, {"upper", to_std(w.upper)}};
  j["hyperparameters"] = {{"names", gp.param_names()}, {"log_values", to_std(gp.log_params())},
                          {"grid_cell", cell}, {"fixed", a.restarts < 0}, {"method", fitted.hyperparameter_method}};
  j["fit"] = pipeline::fit_report(fitted);
  j["line"] = {{"a", to_std(d.line.a)}, {"b", to_std(d.line.b)}, {"T", d.line.size()}, {"step", d.line.step},
               {"t", to_std(d.line.t)}};
  j["joint"] = {{"min_f_variance", d.min_f_variance}, {"max_f_variance", d.max_f_variance},
                {"contact_jitter_added", d.contact.jitter_added}, {"mc_jitter_added", v.mc_jitter}};
  j["contact"] = {{"method", a.method},
                  {"method_description", method == grasp::ContactMethod::LineOrder
                                             ? "line-order separation of variables (Genz-Bretz, randomised QMC)"
                                             : "conditional Monte Carlo on the low-rank factor (randomised QMC), "
                                               "with the bivariate crossing probabilities as control variates"},
                  {"control_bins", d.contact.control_bins},
                  {"shifts", d.contact.shifts}, {"points_per_shift", d.contact.points_per_shift},
                  {"tv_tolerance", o.contact.tv_tolerance}, {"tolerance_met", d.contact.tolerance_met},
                  {"unreached_bins", d.contact.unreached_bins}, {"unreached_mass", d.contact.unreached_mass},
                  {"threads", a.threads},
                  {"exact_3b", to_std(d.contact.probability)}, {"exact_3b_std_error", to_std(d.contact.std_error)},
                  {"p_miss", d.contact.p_miss}, {"p_miss_std_error", d.contact.p_miss_std_error},
                  {"starts_inside_likely", d.contact.starts_inside_likely},
                  {"monte_carlo", to_std(v.contact_histogram.head(d.line.size()))},
                  {"monte_carlo_p_miss", v.contact_histogram(d.line.size())}};
  if (method == grasp::ContactMethod::Conditional) {
    j["contact"]["factor_rank"] = d.contact.factor_rank;
    j["contact"]["factor_covariance_error"] = d.contact.covariance_error;
  }
  if (d.has_paper)
    j["contact"]["paper_3a"] = {{"probability", to_std(d.paper.probability)},
                                {"probability_with_miss", to_std(d.paper.probability_with_miss)},
                                {"normaliser", d.paper.normaliser}, {"all_converged", d.paper.all_converged}, {"mvn_work", d.paper.work}};
  j["normals"] = {{"sign_convention", "inward, n = -grad f / |grad f|"},
                  {"model", method != grasp::ContactMethod::Conditional
                                ? "first-crossing moments (eq. 13 over 3b)"
                                : dim == 2 ? "conditional pass over f with the gradient given f in closed form: exact angle-bin "
                                             "masses given each lattice point and s node (eq. 13 over 3b)"
                                           : "exact bin probabilities given each lattice point, conditional pass over (f, grad f) "
                                             "(eq. 13 over 3b)"},
                  {"weights", method == grasp::ContactMethod::Conditional ? "the same conditional pass"
                                                                          : "the line-order first-crossing pass"},
                  {"bins", d.bins.size()}};
  if (d.normal_pass.ran) {
    j["normals"]["pass"] = pipeline::normal_pass_json(d.normal_pass);
    j["normals"]["pass"]["tv_tolerance"] = grasp::normal_pass_options(o, dim).tv_tolerance;
  }
  if (dim == 3)
    j["normals"]["binning"] = {{"sphere", "S^2, equal-area: polar bands equal in z = cos(theta), azimuth sectors in phi"},
                               {"polar_bins", d.bins.n_polar}, {"azimuth_bins", d.bins.n_azimuth}};
  if (d.has_contact) {
    if (dim == 2) {
      std::vector<double> ang;
      for (Eigen::Index b = 0; b < d.bins.size(); ++b) {
        const Eigen::VectorXd u = d.bins.centre(b);
        ang.push_back(std::atan2(u(1), u(0)));
      }
      j["normals"]["bin_centre_angle"] = ang;
    } else {
      nlohmann::json centres = nlohmann::json::array();
      for (Eigen::Index b = 0; b < d.bins.size(); ++b) centres.push_back(to_std(d.bins.centre(b)));
      j["normals"]["bin_centre"] = centres;
    }
    j["normals"]["analytic"] = to_std(d.normals.probability);
    j["grasp_parameters"] = {{"c_bar", to_std(d.contact_parameters.mean)},
                             {"expected_contact_deviation", d.contact_parameters.expected_deviation}};
    if (d.has_normal_parameters) {
      j["grasp_parameters"]["n_bar"] = to_std(d.normal_parameters.mean_direction);
      j["grasp_parameters"]["expected_normal_deviation"] = d.normal_parameters.expected_deviation;
      j["grasp_parameters"]["mean_resultant_length"] = d.normal_parameters.mean_resultant_length;
    }
  }
  if (v.has_contact) j["normals"]["monte_carlo"] = to_std(v.normal_histogram);
  j["validation"] = {{"samples", a.samples}, {"seed", a.seed + 1}, {"contact_3b", divergence_json(v.contact_exact)}};
  if (d.has_paper) j["validation"]["contact_3a"] = divergence_json(v.contact_paper);
  if (v.has_normals) j["validation"]["normals"] = divergence_json(v.normals);
  j["validation"]["paper_kl_definition"] =
      "1/2 (KL(p||q) + KL(q||p)) over the bins where both are non-zero (the authors' code)";
  j["center_of_mass"] = {{"resolution", com.resolution}, {"degenerate", com.degenerate},
                         {dim == 2 ? "expected_area" : "expected_volume", com.expected_size}};
  if (!com.degenerate) j["center_of_mass"]["mean"] = to_std(com.mean);
  if (dim == 2)
    j["figure"] = {{"available", true}, {"written", a.plot.empty() ? nlohmann::json(nullptr) : nlohmann::json(a.plot)}};
  else
    j["figure"] = {{"available", false}, {"written", nullptr},
                   {"reason", "the figure is 2-D only (level-set contours, normal angles)"}};
  if (!a.plot.empty()) make_plot(a.plot, gp, w, d, v);
  gp::write_file_atomically(a.out, j.dump(2) + "\n");
  std::cout << "gpis contact: P(miss) " << d.contact.p_miss << ", contact TV vs MC " << v.contact_exact.total_variation
            << (v.has_normals ? ", normal TV " + std::to_string(v.normals.total_variation) : std::string())
            << "; wrote " << a.out << (a.plot.empty() ? "" : " and " + a.plot) << "\n";
  return 0;
}

const gpis::app::CommandRegistration contact_registration{
    "contact", "Contact and normal distributions along a line of action, with Monte Carlo validation",
    [](CLI::App& sub) -> gpis::app::Action {
      auto a = std::make_shared<ContactArgs>();
      sub.footer(
          "Fits a GPIS (SE kernel; fixed hyperparameters unless --restarts) to a bundled object's occluded\n"
          "TSDF view (--object) or a CSV of observations (--data; the workspace is the data's bounding box\n"
          "widened by 10% of its largest side), through the same fit as `gpis grasp` (its rendering and\n"
          "workspace; JSON \"fit\"),\n"
          "discretises the line from --start along --direction to the workspace boundary into --points\n"
          "points, and reports the exact first-contact distribution (3b), the paper's formula (3a), P(miss),\n"
          "the inward normal distribution, c_bar, n_bar, E|c - c_bar|, E|n - n_bar|, the expected centre of\n"
          "mass (eq. 14) and their Monte Carlo validation (plain KL, the paper's symmetrised KL, TV).\n"
          "--method picks the 3b estimator: conditional (default; conditional Monte Carlo on the low-rank\n"
          "factor, lattice points doubling until the standard errors imply a total variation <= 1e-3) or\n"
          "line (line-order separation of variables); the JSON records it (contact.method, the points\n"
          "used and whether the tolerance was met). The normals follow it: with conditional, a conditional\n"
          "pass over f, with the gradient given f integrated (in 2-D in closed form, in 3-D by strata),\n"
          "256 lattice points per shift doubling until its standard errors imply a total variation <= 3e-3\n"
          "(in 3-D <= 1e-2, over 648 bins; JSON normals.pass); moment-matched over the line-order pass\n"
          "with line.\n"
          "3-D (x,y,z,f[,noise] CSVs, or a bundled 3-D object such as sphere): --start X,Y,Z and\n"
          "--direction DX,DY,DZ; normals on S^2 (equal-area bins: 18 polar bands x 36 sectors); the\n"
          "centre-of-mass grid defaults to 20 cells per axis; there is no figure in 3-D (--plot is\n"
          "refused, the JSON's figure.available is false). Default hyperparameters are in grid cells\n"
          "(length scale 2, signal std 1): a cell is the rendering's node spacing for --object (1 for a\n"
          "2-D object at the default 25 nodes, 1/11 m for a 3-D one at the default 12), and the data's\n"
          "largest bounding-box side / 24 for --data (reported as hyperparameters.grid_cell).");
      sub.add_option("--object", a->object, "bundled object, 2-D or 3-D (see `gpis objects`)")->type_name("NAME");
      auto* resolution = sub.add_option("--resolution", a->resolution,
                     "--object: TSDF nodes per axis (default 25 in 2-D, 12 in 3-D, as gpis grasp; a 3-D object's"
                     " 25^3 view is ~14000 observations: ~70 s and 1.6 GB with the dense solver on 2 cores)")
          ->type_name("N");
      sub.add_option("--data", a->data, "CSV of observations (x,y,f[,noise] or x,y,z,f[,noise])")->type_name("CSV");
      sub.add_option("--start", a->start, "start of the line, x,y or x,y,z (inside the workspace; required)")
          ->type_name("X,Y[,Z]");
      sub.add_option("--direction", a->direction, "direction, dx,dy or dx,dy,dz (non-zero; required)")
          ->type_name("DX,DY[,DZ]");
      sub.add_option("--method", a->method,
                     "3b contact estimator: conditional (conditional MC, default) or line (line-order)")
          ->type_name("conditional|line");
      sub.add_option("--points", a->points, "line points T (>= 2, default 100)")->type_name("T");
      sub.add_option("--threads", a->threads,
                     "threads for --method conditional's random shifts (0: one per core, the default; the "
                     "result does not depend on it)")
          ->type_name("N");
      sub.add_option("--samples", a->samples, "Monte Carlo samples (default 100000)")->type_name("N");
      sub.add_option("--seed", a->seed, "seed (rendering, QMC shifts, Monte Carlo; default 1)")->type_name("S");
      auto* length_scale = sub.add_option("--length-scale", a->length_scale, "SE length scale (default 2 grid cells)")
                               ->type_name("L");
      auto* signal_std = sub.add_option("--signal-std", a->signal_std,
                                        "SE signal standard deviation (default 1 grid cell)")->type_name("S");
      add_solver_flags(sub, a->solver);
      add_views_flag(sub, a->views, true);  // the grid: the SE kernel's Table I setting, dense
      add_prior_mean_flag(sub, a->prior_mean);
      sub.add_option("--restarts", a->restarts, "optimise the hyperparameters with this many random starts (default: fixed)")->type_name("N");
      auto* com = sub.add_option("--com-resolution", a->com_resolution,
                                 "centre-of-mass grid cells per axis (default 100 in 2-D, 20 in 3-D)")->type_name("R");
      sub.add_flag("!--no-paper", a->paper, "skip the paper's formula (3a; one MVN CDF per point, slow)");
      sub.add_option("--out", a->out, "JSON file to write (required; written atomically)")->type_name("FILE.json");
      sub.add_option("--plot", a->plot, "picture in the style of the paper's Figs. 4-8 (.png or .svg, gnuplot; 2-D only)")
          ->type_name("FILE");
      return [a, resolution, length_scale, signal_std, com]() {
        a->resolution_given = resolution->count() > 0;
        a->length_scale_given = length_scale->count() > 0;
        a->signal_std_given = signal_std->count() > 0;
        a->com_resolution_given = com->count() > 0;
        return run_contact(*a);
      };
    }};

}  // namespace
}  // namespace gpis::app

#endif
