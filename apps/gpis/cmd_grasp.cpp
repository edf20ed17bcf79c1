// `gpis grasp`: the main job (issue 6). Fit a GPIS to an object, evaluate one grasp on it —
// contact and normal distributions per line of action, the expected centre of mass (eq. 14),
// Q(ḡ) by Ferrari–Canny, the Lipschitz bound b (Theorem 3 / eq. 22), the local bound b_loc
// (Sec. VI.C), Q_l — and the Monte Carlo quality over joint posterior shapes (Table II).
#include <chrono>
#include <cmath>
#include <iomanip>
#include <nlohmann/json.hpp>

#include "command.h"
#include "gpis/gp/atomic_file.h"
#include "gpis/inputs/plot.h"
#include "gpis/pipeline/grasp_job.h"
#include "grasp_common.h"
#include "solver_flags.h"

namespace gpis::app {
namespace {

using json = nlohmann::json;
using grasping::FittedObject;

struct GraspArgs {
  std::string object, data, grasp_file, out, plot;
  long samples = 1000;
  std::uint64_t seed = 1;
  int threads = 0;  // 0: one per core
  int restarts = 1;
  int resolution = 0;  // 0: the object's default
  int views = pipeline::kDefaultViews;  // 0: the TSDF grid; default: pipeline::default_views
  std::string prior_mean = "auto";
  double friction = 0.5;
  double patch_radius = 0.0;  // unless given, pipeline::default_patch_radius
  bool patch_radius_given = false;
  SolverFlags solver;
  double miss_quality = -1.0;
  double confidence = 0.99;
  bool json_out = false;
};

void plot_report(const std::string& output, const FittedObject& fo, const grasp::GraspEvaluation& ev,
                 const grasp::QualityMonteCarlo* mc) {
  const std::string term = grasping::terminal_for(output);
  grasping::TempDir tmp;
  const std::string d = tmp.path.string();
  std::ostringstream s;
  const auto& ws = ev.spec.workspace;
  const int dim = ev.spec.dim();
  const bool planar = dim == 2;
  if (planar) s << grasping::contour_script(*fo.gp, ws, tmp.path);
  // n̄ is drawn with length 2 grid units in 2-D, a tenth of the workspace in 3-D.
  const double arrow = planar ? 2.0 : 0.1 * (ws.upper - ws.lower).maxCoeff();
  Eigen::Index mesh_faces = 0;
  int contact_rows = 0;
  {
    std::ofstream lines(tmp.path / "lines.dat"), contacts(tmp.path / "contacts.dat"), dist(tmp.path / "dist.dat");
    for (std::size_t i = 0; i < ev.lines.size(); ++i) {
      const auto& l = ev.lines[i].line;
      for (int c = 0; c < dim; ++c) lines << l.a[c] << " ";
      for (int c = 0; c < dim; ++c) lines << l.b[c] - l.a[c] << (c + 1 < dim ? " " : "\n");
      if (!ev.lines[i].missed && !ev.lines[i].normal_undefined) {
        const auto& c = ev.lines[i].contact_parameters.mean;
        const auto& n = ev.lines[i].normal_parameters.mean_direction;
        for (int k = 0; k < dim; ++k) contacts << c[k] << " ";
        for (int k = 0; k < dim; ++k) contacts << arrow * n[k] << (k + 1 < dim ? " " : "\n");
        ++contact_rows;
      }
      for (Eigen::Index k = 0; k < l.size(); ++k) dist << l.t[k] << " " << ev.lines[i].contact.probability[k] << "\n";
      dist << "\n\n";
    }
    std::ofstream com(tmp.path / "com.dat");
    for (int k = 0; k < dim; ++k) com << ev.com.mean[k] << (k + 1 < dim ? " " : "\n");
    if (!planar) {
      // The mean's zero level set over the workspace (24 nodes per axis), as triangle outlines.
      const inputs::TriangleMesh m = inputs::zero_level_mesh(*fo.gp, ws.lower, ws.upper, 24);
      mesh_faces = m.num_faces();
      std::ofstream mesh(tmp.path / "mesh.dat");
      for (Eigen::Index f = 0; f < m.num_faces(); ++f) {
        for (int k = 0; k <= 3; ++k) {
          const auto v = m.vertices.col(m.faces(k % 3, f));
          mesh << v[0] << " " << v[1] << " " << v[2] << "\n";
        }
        mesh << "\n\n";
      }
    }
  }
  s << "set terminal " << term << "\nset output '" << output << "'\nset multiplot layout 1,3\n";
  if (planar) {
    s << "set title 'GPIS " << fo.name << ": zero level set, ±2σ band, lines, E[c], n̄, z̄'\nset size ratio -1\n"
      << "set xrange [" << ev.spec.workspace.lower[0] << ":" << ev.spec.workspace.upper[0] << "]\nset yrange ["
      << ev.spec.workspace.lower[1] << ":" << ev.spec.workspace.upper[1] << "]\n"
      << "plot '" << d << "/cm.dat' w l lc rgb '#aaaaaa' dt 2 t 'μ−2σ = 0', '" << d
      << "/cp.dat' w l lc rgb '#aaaaaa' dt 2 t 'μ+2σ = 0', '" << d << "/c0.dat' w l lc rgb 'black' lw 2 t 'μ = 0', '"
      << d << "/lines.dat' u 1:2:3:4 w vectors lc rgb 'blue' t 'lines of action', '" << d
      << "/contacts.dat' u 1:2:3:4 w vectors lc rgb 'red' lw 2 t 'c̄, n̄', '" << d
      << "/com.dat' w p pt 7 ps 1.5 lc rgb 'dark-green' t 'z̄'\nset size noratio\nunset xrange\nunset yrange\n";
  }
  if (!planar) {
    s << "set title 'GPIS " << fo.name << ": mean zero level set, lines, c̄, n̄, z̄'\nset view equal xyz\n"
      << "set xrange [" << ws.lower[0] << ":" << ws.upper[0] << "]\nset yrange [" << ws.lower[1] << ":" << ws.upper[1]
      << "]\nset zrange [" << ws.lower[2] << ":" << ws.upper[2] << "]\nset xyplane at " << ws.lower[2] << "\nset xlabel 'x'\nset ylabel 'y'\nset zlabel 'z'\nsplot ";
    if (mesh_faces > 0) s << "'" << d << "/mesh.dat' w l lc rgb '#bbbbbb' t 'μ = 0', ";
    s << "'" << d << "/lines.dat' u 1:2:3:4:5:6 w vectors lc rgb 'blue' t 'lines of action', ";
    if (contact_rows > 0)
      s << "'" << d << "/contacts.dat' u 1:2:3:4:5:6 w vectors lc rgb 'red' lw 2 t 'c̄, n̄', ";
    s << "'" << d << "/com.dat' w p pt 7 ps 1.5 lc rgb 'dark-green' t 'z̄'\n"
      << "unset xrange\nunset yrange\nunset zrange\nunset zlabel\nset view noequal\n";
  }
  s << "set title 'Contact distributions (exact, P(first = k))'\nset xlabel 'arc length t'\nset ylabel 'probability'\n"
    << "plot for [i=0:" << ev.lines.size() - 1 << "] '" << d << "/dist.dat' index i w lp t sprintf('line %d', i)\n";
  if (mc) {
    std::ofstream h(tmp.path / "hist.dat");
    for (std::size_t b = 0; b < mc->histogram_counts.size(); ++b)
      h << 0.5 * (mc->histogram_edges[b] + mc->histogram_edges[b + 1]) << " " << mc->histogram_counts[b] << "\n";
    s << "set title 'Monte Carlo quality (" << mc->samples << " shapes)'\n"
      << "set xlabel 'Q'\nset ylabel 'count'\nset style fill solid 0.5\nplot '" << d << "/hist.dat' w boxes t 'Q'\n";
  } else {
    s << "set title 'no Monte Carlo (--samples 0)'\nunset xlabel\nunset ylabel\nplot 0 notitle\n";
  }
  s << "unset multiplot\n";
  // Written to a temporary name in the target's folder, then renamed (whole or not at all).
  grasping::run_gnuplot(tmp.path, s.str(), output);
}

int run_grasp(const GraspArgs& a) {
  pipeline::GraspJobOptions jo;
  jo.samples = a.samples;
  jo.seed = a.seed;
  jo.miss_quality = a.miss_quality;
  jo.confidence = a.confidence;
  jo.threads = a.threads;
  jo.validate();
  if (a.patch_radius_given && !(std::isfinite(a.patch_radius) && a.patch_radius >= 0.0))
    throw usage_error("--patch-radius must be finite and >= 0");
  if (!a.plot.empty()) (void)grasping::terminal_for(a.plot);
  std::optional<grasp::GraspSpec> file_spec;
  if (!a.grasp_file.empty()) file_spec = grasp::read_grasp_file(a.grasp_file);  // before the slow fit
  grasping::Progress progress("", 0);
  progress.note("fitting the GPIS ...");
  const FittedObject fo = pipeline::fit_object({a.object, a.data}, [&] {
    pipeline::FitSettings fs{a.seed, a.restarts, a.threads, checked(a.solver), a.solver.kernel, a.resolution, a.views, a.prior_mean};
    apply_bin_flags(a.solver, fs);
    return fs;
  }());
  const grasp::GraspSpec spec = file_spec ? *file_spec : pipeline::default_grasp(fo, a.friction, a.patch_radius_given ? a.patch_radius : -1.0);
  const auto job = pipeline::run_grasp_job(fo, spec, jo, a.grasp_file, [&] {
    progress.note("Monte Carlo over " + std::to_string(a.samples) + " posterior shapes ...");
  });
  const auto& ev = job.evaluation;
  const auto& mc = job.monte_carlo;
  const double analytic_seconds = job.analytic_seconds, mc_seconds = job.monte_carlo_seconds;
  const json j = pipeline::grasp_report(fo, spec, job, jo);
  if (!a.plot.empty()) plot_report(a.plot, fo, ev, mc ? &*mc : nullptr);
  if (!a.out.empty()) gp::write_file_atomically(a.out, j.dump(2) + "\n");
  if (a.json_out) {
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  std::cout << std::setprecision(4) << "gpis grasp: " << fo.name << ", " << spec.lines.size()
            << (spec.jaw ? " contacts (parallel jaw)" : " contacts") << ", tau " << spec.friction << ", "
            << (spec.torsion > 0.0 ? "soft fingers, gamma " + std::to_string(spec.torsion) : std::string("point contacts"))
            << " (fit " << fo.fit_seconds << " s)\n";
  for (std::size_t i = 0; i < ev.lines.size(); ++i) {
    const auto& l = ev.lines[i];
    std::cout << "  line " << i << ": P(miss) " << l.contact.p_miss;
    if (!l.missed)
      std::cout << ", E[c] (" << l.contact_parameters.mean.transpose() << "), E|c-c̄| " << l.contact_parameters.expected_deviation;
    if (!l.missed && !l.normal_undefined)
      std::cout << ", n̄ (" << l.normal_parameters.mean_direction.transpose() << "), E|n-n̄| " << l.normal_parameters.expected_deviation
                << " (" << grasp::to_string(l.normal_model) << (l.normal_fallback() ? ": the first-crossing pass reached no contact" : "")
                << ")";
    std::cout << "; " << l.line.size() << " points";
    if (!l.missed && l.normal_points < l.line.size())
      std::cout << (l.normal_model == grasp::NormalModel::FirstCrossing ? " (normals from the first " : " (normals from the ")
                << l.normal_points << (l.normal_model == grasp::NormalModel::FirstCrossing ? ")" : " with contact mass)");
    if (l.refinement.refined && !l.refinement.windows.empty())
      std::cout << ", step " << l.refinement.fine_step << " where the contact can be";
    std::cout << "\n";
  }
  std::cout << "  centre of mass z̄ (" << ev.com.mean.transpose() << "), P(inside) " << ev.com.inside_probability
            << ", E|z-z̄| " << ev.com.expected_deviation << "\n";
  if (!ev.expected_valid) {
    std::cout << "  no expected grasp: " << ev.status << "; Q(ḡ) counted as " << a.miss_quality << "\n";
  } else {
    std::cout << "  Q(ḡ) " << ev.expected_quality << (ev.lipschitz.expected_quality.force_closure ? " (force closure)" : " (not force closure)")
              << ", b " << ev.lipschitz.bound << " (paper eq. 22: " << ev.lipschitz_paper.bound << "), Q_l " << ev.lower_quality
              << ", normalised Q_l " << ev.lipschitz.normalised_lower_quality << "\n";
    if (ev.local.available)
      std::cout << "  local bound b_loc " << ev.local.bound << " at " << 100 * ev.local.confidence << "% (b / b_loc = "
                << (ev.local.bound > 0 ? ev.lipschitz.bound / ev.local.bound : 0.0) << "), Q(ḡ) - b_loc "
                << ev.local_lower_quality << "; one-sided (largest decrease) " << ev.local.lower_bound << "\n";
  }
  std::cout << "  analytic part " << analytic_seconds << " s\n";
  if (mc) {
    std::cout << "  Monte Carlo (" << mc->samples << " shapes, seed " << a.seed << "): E[Q] " << mc->mean << ", var Q "
              << mc->variance << ", P(force closure) " << mc->p_force_closure << ", P(miss) " << mc->p_miss;
    if (ev.expected_valid && ev.local.available)
      std::cout << ", |Q-Q(ḡ)| > b_loc in " << 100 * grasp::bound_violation_fraction(*mc, ev.expected_quality, ev.local.bound) << "%";
    std::cout << " (" << mc_seconds << " s)\n";
  }
  if (!a.out.empty()) std::cout << "  report: " << a.out << "\n";
  if (!a.plot.empty()) std::cout << "  plot: " << a.plot << "\n";
  return 0;
}

CommandRegistration grasp_registration{
    "grasp", "Evaluate a grasp under shape uncertainty: distributions, Q(ḡ), bounds, Monte Carlo quality",
    [](CLI::App& sub) -> Action {
      auto a = std::make_shared<GraspArgs>();
      sub.add_option("--object", a->object, "bundled object (see `gpis objects`; default marker)")->type_name("NAME");
      sub.add_option("--data", a->data, "training CSV instead of a bundled object")->type_name("CSV");
      sub.add_option("--grasp", a->grasp_file, "grasp file (JSON: friction, workspace, contacts[start, direction] or "
                                                 "jaw{center, axis, width}, optional torsion or patch_radius); default: "
                                                 "2-D two antipodal lines along x through the object's centre, 3-D one "
                                                 "parallel jaw along x with soft fingers")
          ->type_name("FILE.json");
      sub.add_option("--samples", a->samples, "Monte Carlo shapes (0: none; default 1000)")->type_name("N");
      sub.add_option("--seed", a->seed, "seed of the rendering, the fit starts and the sampling (default 1)")->type_name("S");
      sub.add_option("--threads", a->threads,
                     "threads of the fit's starts, the evaluation and the Monte Carlo (default 0: one per core; the "
                     "evaluation does not depend on it, the Monte Carlo's moments only by BLAS round-off)")
          ->type_name("N");
      add_fit_object_flags(sub, a->solver, a->resolution, a->views, a->prior_mean, a->restarts);
      sub.add_option("--friction", a->friction, "tau of the default grasp (default 0.5)");
      auto* patch_radius = sub.add_option("--patch-radius", a->patch_radius,
                     "3-D default grasp: soft-finger contact patch radius a, gamma = (2/3) tau a "
                     "(default 1% of the workspace extent; 0: point contacts)")
          ->type_name("A");
      sub.add_option("--miss-quality", a->miss_quality, "quality counted for a shape a line misses (default -1)");
      sub.add_option("--confidence", a->confidence, "confidence of the local bound b_loc (default 0.99)");
      sub.add_option("--out", a->out, "write the JSON report to FILE (atomically)")->type_name("REPORT.json");
      sub.add_option("--plot", a->plot, "plot to FILE.png or FILE.svg (gnuplot)")->type_name("FILE");
      sub.add_flag("--json", a->json_out, "print the report as JSON instead of the summary");
      return [a, patch_radius] {
        a->patch_radius_given = patch_radius->count() > 0;
        return run_grasp(*a);
      };
    }};

}  // namespace
}  // namespace gpis::app
