// `gpis rank`: generate (or read) candidate grasps on one 2-D object and rank them by
// Q_l = Q(ḡ) − b, Q(ḡ) − b_loc, E[Q] or P(force closure) (issue 6, item 7), multi-threaded.
#include <chrono>
#include <iomanip>
#include <nlohmann/json.hpp>

#include "command.h"
#include "gpis/gp/atomic_file.h"
#include "gpis/grasp/grasp_candidates.h"
#include "grasp_common.h"
#include "solver_flags.h"

namespace gpis::app {
namespace {

using json = nlohmann::json;

struct RankArgs {
  std::string object, data, candidates_file, out, plot, by = "ql";
  int candidates = 1000, threads = 2, best = 5, restarts = 1, points = 25;
  long samples = 200;
  std::uint64_t seed = 1;
  double friction = 0.5;
  int resolution = 0;  // 0: the object's default
  SolverFlags solver;
};

std::vector<grasp::GraspSpec> read_candidates(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw input_error(path + ": cannot open the candidates file");
  std::ostringstream s;
  s << in.rdbuf();
  json j;
  try {
    j = json::parse(s.str());
  } catch (const json::exception& e) {
    throw input_error(path + ": not valid JSON (" + std::string(e.what()) + ")");
  }
  if (!j.is_array() || j.empty()) throw input_error(path + ": expected a non-empty array of grasps (the grasp file schema)");
  std::vector<grasp::GraspSpec> out;
  for (std::size_t i = 0; i < j.size(); ++i) out.push_back(grasp::parse_grasp_json(j[i].dump(), path + "[" + std::to_string(i) + "]"));
  return out;
}

int run_rank(const RankArgs& a) {
  const auto criterion = grasp::parse_rank_criterion(a.by);
  if (a.threads < 1) throw usage_error("--threads must be >= 1");
  if (a.best < 1) throw usage_error("--best must be >= 1");
  if (a.points < 2) throw usage_error("--points must be >= 2");
  if (!a.plot.empty()) (void)grasping::terminal_for(a.plot);
  std::vector<grasp::GraspSpec> candidates;
  if (!a.candidates_file.empty()) candidates = read_candidates(a.candidates_file);
  grasping::Progress note("", 0);
  note.note("fitting the GPIS ...");
  const auto fo = pipeline::fit_object({a.object, a.data}, {a.seed, a.restarts, 0, checked(a.solver), a.solver.kernel, a.resolution});
  if (fo.workspace.dim() != 2) throw usage_error("gpis rank: 2-D objects only (got a " + std::to_string(fo.workspace.dim()) + "-D one)");
  Eigen::Vector2d lo, hi;
  grasp::object_bounding_box(*fo.gp, fo.workspace, 25, lo, hi);
  if (candidates.empty()) candidates = grasp::antipodal_candidates(fo.workspace, lo, hi, a.candidates, a.friction, a.seed);
  for (auto& c : candidates)
    if (c.points_per_line == 0) c.points_per_line = a.points;

  grasp::RankOptions ro;
  ro.criterion = criterion;
  ro.threads = a.threads;
  ro.evaluation = grasp::ranking_evaluation_options(a.seed);  // lighter than `gpis grasp`'s, for speed
  ro.monte_carlo.samples = a.samples;
  ro.monte_carlo.seed = a.seed;
  grasping::Progress bar("candidates", static_cast<long>(candidates.size()));
  if (grasping::stderr_is_terminal()) ro.progress = [&bar](long done, long) { bar.update(done); };
  const auto t0 = std::chrono::steady_clock::now();
  const auto ranked = grasp::rank_candidates(*fo.gp, candidates, ro);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  json j;
  j["object"] = fo.name;
  j["criterion"] = a.by;
  j["candidates"] = candidates.size();
  j["threads"] = a.threads;
  j["rank_seconds"] = seconds;
  j["fit_seconds"] = fo.fit_seconds;
  j["ranking"] = json::array();
  for (const auto& r : ranked) {
    json c{{"index", r.index}, {"score", r.score}, {"expected_quality", r.expected_quality},
           {"lower_quality", r.lower_quality}, {"local_lower_quality", r.local_lower_quality}, {"bound", r.bound},
           {"local_bound", r.local_bound}, {"p_miss_max", r.p_miss_max}, {"status", r.status}, {"valid", r.valid}};
    if (criterion == grasp::RankCriterion::ExpectedQuality || criterion == grasp::RankCriterion::ForceClosure) {
      c["mc_mean"] = r.mc_mean;
      c["mc_p_force_closure"] = r.mc_p_force_closure;
    }
    c["grasp"] = json::parse(grasp::grasp_to_json(candidates[static_cast<std::size_t>(r.index)]));
    j["ranking"].push_back(c);
  }
  if (!a.plot.empty()) {
    grasping::TempDir tmp;
    std::ostringstream s;
    s << grasping::contour_script(*fo.gp, fo.workspace, tmp.path);
    const int shown = std::min<int>(a.best, static_cast<int>(ranked.size()));
    {
      std::ofstream lines(tmp.path / "best.dat");
      for (int b = 0; b < shown; ++b) {
        const auto& spec = candidates[static_cast<std::size_t>(ranked[static_cast<std::size_t>(b)].index)];
        for (const auto& l : spec.lines) {
          const double len = grasp::exit_distance(spec.workspace, l);
          const Eigen::VectorXd e = l.start + len * l.direction.normalized();
          lines << l.start[0] << " " << l.start[1] << " " << e[0] - l.start[0] << " " << e[1] - l.start[1] << " " << b << "\n";
        }
      }
    }
    const std::string d = tmp.path.string(), term = grasping::terminal_for(a.plot);
    s << "set terminal " << term.substr(0, term.find(" size")) << " size 700,650\nset output '" << a.plot << "'\n"
      << "set title 'gpis rank " << fo.name << ": best " << shown << " of " << candidates.size() << " by " << a.by
      << " (colour = rank)'\nset size ratio -1\nset xrange [" << fo.workspace.lower[0] << ":" << fo.workspace.upper[0]
      << "]\nset yrange [" << fo.workspace.lower[1] << ":" << fo.workspace.upper[1] << "]\n"
      << "plot '" << d << "/cm.dat' w l lc rgb '#aaaaaa' dt 2 t '±2σ', '" << d << "/cp.dat' w l lc rgb '#aaaaaa' dt 2 notitle, '"
      << d << "/c0.dat' w l lc rgb 'black' lw 2 t 'μ = 0', '" << d
      << "/best.dat' u 1:2:3:4:5 w vectors lc palette lw 2 t 'best lines'\n";
    grasping::run_gnuplot(tmp.path, s.str(), a.plot);
  }
  if (!a.out.empty()) gp::write_file_atomically(a.out, j.dump(2) + "\n");
  std::cout << std::setprecision(4) << "gpis rank: " << candidates.size() << " candidates on " << fo.name << " by " << a.by
            << " in " << seconds << " s on " << a.threads << " threads (fit " << fo.fit_seconds << " s)\n";
  for (int b = 0; b < std::min<int>(a.best, static_cast<int>(ranked.size())); ++b) {
    const auto& r = ranked[static_cast<std::size_t>(b)];
    const auto& l0 = candidates[static_cast<std::size_t>(r.index)].lines[0];
    std::cout << "  #" << b + 1 << " candidate " << r.index << ": score " << r.score << ", Q(ḡ) " << r.expected_quality
              << ", b " << r.bound << ", b_loc " << r.local_bound << ", P(miss) <= " << r.p_miss_max << ", direction ("
              << l0.direction.transpose() << ")\n";
  }
  if (!a.out.empty()) std::cout << "  report: " << a.out << "\n";
  if (!a.plot.empty()) std::cout << "  plot: " << a.plot << "\n";
  return 0;
}

CommandRegistration registration{
    "rank", "Rank candidate grasps on a 2-D object by Q_l, Q(ḡ) - b_loc, E[Q] or P(force closure)",
    [](CLI::App& sub) -> Action {
      auto a = std::make_shared<RankArgs>();
      sub.add_option("--object", a->object, "bundled 2-D object (default marker)")->type_name("NAME");
      sub.add_option("--data", a->data, "training CSV instead of a bundled object")->type_name("CSV");
      sub.add_option("--candidates-file", a->candidates_file, "JSON array of grasps (grasp file schema) instead of generated ones")
          ->type_name("FILE.json");
      sub.add_option("--candidates", a->candidates, "antipodal candidates to generate (default 1000)")->type_name("N");
      sub.add_option("--by", a->by, "ql (Q(ḡ) − b, default), qloc (Q(ḡ) − b_loc), eq (E[Q]), pfc (P(force closure))");
      sub.add_option("--samples", a->samples, "Monte Carlo shapes per candidate for eq/pfc (default 200)")->type_name("N");
      sub.add_option("--points", a->points, "points per line of action for generated candidates (default 25)")->type_name("T");
      sub.add_option("--threads", a->threads, "worker threads (default 2)");
      sub.add_option("--best", a->best, "how many of the best to print and plot (default 5)");
      sub.add_option("--seed", a->seed, "seed (default 1)")->type_name("S");
      add_solver_flags(sub, a->solver, true);
      sub.add_option("--resolution", a->resolution,
                     "TSDF nodes per axis of a bundled object's rendering (default 25 in 2-D, 12 in 3-D)")->type_name("N");
      sub.add_option("--restarts", a->restarts, "random optimiser starts besides the initial guess (default 1)");
      sub.add_option("--friction", a->friction, "tau of generated candidates (default 0.5)");
      sub.add_option("--out", a->out, "write the ranking as JSON (atomically)")->type_name("FILE.json");
      sub.add_option("--plot", a->plot, "plot the best candidates to FILE.png or FILE.svg")->type_name("FILE");
      return [a] { return run_rank(*a); };
    }};

}  // namespace
}  // namespace gpis::app
