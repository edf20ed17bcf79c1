// `gpis rank`: generate (or read) candidate grasps on one object and rank them by
// Q_l = Q(ḡ) − b, Q(ḡ) − b_loc, E[Q] or P(force closure) (issue 6, item 7), multi-threaded.
// 2-D: antipodal line pairs across the bounding box. 3-D: parallel-jaw candidates from the
// antipodal sampler on the mean surface (issue 17; pipeline/jaw_candidates.h), soft fingers.
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <iomanip>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "command.h"
#include "gpis/gp/atomic_file.h"
#include "gpis/grasp/grasp.h"
#include "gpis/grasp/grasp_candidates.h"
#include "gpis/grasp/grasp_evaluation.h"
#include "gpis/pipeline/grasp_job.h"
#include "gpis/pipeline/jaw_candidates.h"
#include "grasp_common.h"
#include "solver_flags.h"
#include "gpis/gp/read_file.h"

namespace gpis::app {
namespace {

using json = nlohmann::json;

struct RankArgs {
  std::string object, data, candidates_file, out, plot, ply, by = "auto", normals = "first-crossing";
  int candidates = 1000, threads = 2, best = 5, restarts = 1, points = 0, reports = 0, approaches = 1;
  int screen = -1;  // evaluate only the best `screen` by the screen fully (0: all; -1: grasp::default_screen)
  long samples = 200;
  int shared = grasp::kDefaultShared;
  long shared_samples = grasp::kDefaultSharedSamples;
  std::uint64_t seed = 1;
  double friction = 0.5;
  double max_miss = grasp::RankOptions{}.max_miss;
  double jaw_width = 0.0;      // 3-D: unless given, half the workspace's largest extent
  double patch_radius = 0.0;   // 3-D: unless given, pipeline::default_patch_radius
  bool jaw_width_given = false, patch_radius_given = false;
  int resolution = 0;  // 0: the object's default
  int views = pipeline::kDefaultViews;  // 0: the TSDF grid; default: pipeline::default_views
  std::string prior_mean = "auto";
  SolverFlags solver;
};

std::vector<grasp::GraspSpec> read_candidates(const std::string& path) {
  json j;
  try {
    j = json::parse(gp::read_file(path, "candidates file"));
  } catch (const json::exception& e) {
    throw input_error(path + ": not valid JSON (" + std::string(e.what()) + ")");
  }
  if (!j.is_array() || j.empty()) throw input_error(path + ": expected a non-empty array of grasps (the grasp file schema)");
  std::vector<grasp::GraspSpec> out;
  for (std::size_t i = 0; i < j.size(); ++i) out.push_back(grasp::parse_grasp_json(j[i].dump(), path + "[" + std::to_string(i) + "]"));
  return out;
}

// One drawn jaw: its finger starts, and per touching line c̄ and the inward n̄.
struct JawPicture {
  Eigen::VectorXd finger_a, finger_b;
  std::vector<Eigen::VectorXd> contacts, normals;
};

// A thin triangular prism from a to b (radius r) in colour rgb, appended to the PLY lists.
void add_prism(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double r, const std::array<int, 3>& rgb,
               std::vector<std::pair<Eigen::Vector3d, std::array<int, 3>>>& vertices, std::vector<std::array<int, 3>>& faces) {
  const Eigen::Vector3d d = (b - a).normalized();
  const grasp::TangentFrame frame = grasp::tangent_frame(d);
  const Eigen::Vector3d &u = frame.t1, &v = frame.t2;
  const int base = static_cast<int>(vertices.size());
  for (const Eigen::Vector3d& end : {a, b})
    for (int k = 0; k < 3; ++k) {
      const double t = 2.0 * 3.14159265358979323846 * k / 3.0;
      vertices.push_back({end + r * (std::cos(t) * u + std::sin(t) * v), rgb});
    }
  for (int k = 0; k < 3; ++k) {
    const int k1 = (k + 1) % 3;
    faces.push_back({base + k, base + k1, base + 3 + k1});
    faces.push_back({base + k, base + 3 + k1, base + 3 + k});
  }
  faces.push_back({base + 0, base + 2, base + 1});
  faces.push_back({base + 3, base + 4, base + 5});
}

// Rank 1 red, then orange to yellow.
std::array<int, 3> rank_colour(std::size_t b, std::size_t shown) {
  const int g = shown > 1 ? static_cast<int>(200.0 * static_cast<double>(b) / static_cast<double>(shown - 1)) : 0;
  return {230, g, 20};
}

void write_jaw_ply(const std::string& path, const inputs::TriangleMesh& mesh, const std::vector<JawPicture>& jaws,
                   double extent) {
  std::vector<std::pair<Eigen::Vector3d, std::array<int, 3>>> vertices;
  std::vector<std::array<int, 3>> faces;
  for (Eigen::Index v = 0; v < mesh.num_vertices(); ++v) vertices.push_back({mesh.vertices.col(v), {180, 180, 180}});
  for (Eigen::Index f = 0; f < mesh.num_faces(); ++f) faces.push_back({mesh.faces(0, f), mesh.faces(1, f), mesh.faces(2, f)});
  const double r = 0.003 * extent, normal_length = 0.08 * extent;
  for (std::size_t b = 0; b < jaws.size(); ++b) {
    const auto& jaw = jaws[b];
    add_prism(jaw.finger_a, jaw.finger_b, r, rank_colour(b, jaws.size()), vertices, faces);
    for (std::size_t i = 0; i < jaw.contacts.size(); ++i)  // n̄ drawn outward from c̄ (it points inward)
      add_prism(jaw.contacts[i], Eigen::Vector3d(jaw.contacts[i] - normal_length * jaw.normals[i]), 1.5 * r, {30, 60, 230},
                vertices, faces);
  }
  std::ostringstream s;
  s << "ply\nformat ascii 1.0\ncomment gpis rank: mean surface (grey), best jaws (red = rank 1), n-bar at c-bar (blue)\n"
    << "element vertex " << vertices.size() << "\nproperty float x\nproperty float y\nproperty float z\n"
    << "property uchar red\nproperty uchar green\nproperty uchar blue\nelement face " << faces.size()
    << "\nproperty list uchar int vertex_indices\nend_header\n";
  for (const auto& [p, c] : vertices) s << p.x() << " " << p.y() << " " << p.z() << " " << c[0] << " " << c[1] << " " << c[2] << "\n";
  for (const auto& f : faces) s << "3 " << f[0] << " " << f[1] << " " << f[2] << "\n";
  gp::write_file_atomically(path, s.str());
}

void plot_jaws(const std::string& output, const inputs::TriangleMesh& mesh, const std::vector<JawPicture>& jaws,
               double extent, const std::string& title) {
  grasping::TempDir tmp;
  const std::string d = tmp.path.string();
  {
    std::ofstream surface(tmp.path / "surface.dat"), axes(tmp.path / "axes.dat"), normals(tmp.path / "normals.dat");
    for (Eigen::Index v = 0; v < mesh.num_vertices(); ++v)
      surface << mesh.vertices(0, v) << " " << mesh.vertices(1, v) << " " << mesh.vertices(2, v) << "\n";
    for (std::size_t b = 0; b < jaws.size(); ++b) {
      const Eigen::VectorXd e = jaws[b].finger_b - jaws[b].finger_a;
      axes << jaws[b].finger_a.transpose() << " " << e.transpose() << " " << b + 1 << "\n";
      for (std::size_t i = 0; i < jaws[b].contacts.size(); ++i)
        normals << jaws[b].contacts[i].transpose() << " " << (-0.08 * extent * jaws[b].normals[i]).transpose() << "\n";
    }
  }
  const std::string term = grasping::terminal_for(output);
  std::ostringstream s;
  s << "set terminal " << term.substr(0, term.find(" size")) << " size 800,700\nset output '" << output << "'\n"
    << "set title 'gpis rank " << title << " (colour = rank; blue: n̄ at c̄, drawn outward)'\nset view equal xyz\n"
    << "set xlabel 'x'\nset ylabel 'y'\nset zlabel 'z'\nset palette defined (0 'red', 1 'orange', 2 'yellow')\n"
    << "set cbrange [1:" << std::max<std::size_t>(2, jaws.size()) << "]\nset cblabel 'rank'\n"
    << "splot '" << d << "/surface.dat' w dots lc rgb '#999999' t 'μ = 0 (mesh vertices)', '" << d
    << "/axes.dat' u 1:2:3:4:5:6:7 w vectors nohead lw 3 lc palette t 'jaw axes', '" << d
    << "/normals.dat' u 1:2:3:4:5:6 w vectors lw 2 lc rgb 'blue' t 'c̄, n̄'\n";
  grasping::run_gnuplot(tmp.path, s.str(), output);
}

int run_rank(const RankArgs& a) {
  // --by auto: grasp::default_rank_criterion once the data's dimension is known (after the fit).
  const std::optional<grasp::RankCriterion> parsed = grasp::parse_rank_criterion_or_auto(a.by);
  const bool by_auto = !parsed;
  const grasp::RankCriterion given_criterion = parsed.value_or(grasp::RankCriterion::LowerQuality);
  const grasp::NormalModel normals = grasp::parse_normal_model(a.normals);
  if (a.threads < 1) throw usage_error("--threads must be >= 1");
  if (a.best < 1) throw usage_error("--best must be >= 1");
  if (a.points < 0 || a.points == 1) throw usage_error("--points must be 0 (the default) or >= 2");
  if (a.reports < 0) throw usage_error("--reports must be >= 0");
  if (a.approaches < 1) throw usage_error("--approaches must be >= 1");
  if (!(a.max_miss >= 0.0 && a.max_miss <= 1.0)) throw usage_error("--max-miss must be in [0, 1]");
  if (a.screen < -1) throw usage_error("--screen must be >= 0, got " + std::to_string(a.screen));
  if (a.screen > 0 && !by_auto && given_criterion == grasp::RankCriterion::ExpectedQuality)
    throw usage_error("--screen applies to --by pfc, ql and qloc, not eq");
  if (a.jaw_width_given && !(std::isfinite(a.jaw_width) && a.jaw_width > 0.0))
    throw usage_error("--jaw-width must be finite and > 0");
  if (a.patch_radius_given && !(std::isfinite(a.patch_radius) && a.patch_radius >= 0.0))
    throw usage_error("--patch-radius must be finite and >= 0");
  if (!a.plot.empty()) (void)grasping::terminal_for(a.plot);
  if (!a.ply.empty() && std::filesystem::path(a.ply).extension() != ".ply") throw usage_error("--ply: " + a.ply + " must end in .ply");
  std::vector<grasp::GraspSpec> candidates;
  if (!a.candidates_file.empty()) candidates = read_candidates(a.candidates_file);
  grasping::Progress note("", 0);
  note.note("fitting the GPIS ...");
  const auto fo = pipeline::fit_object({a.object, a.data}, [&] {
    pipeline::FitSettings fs{a.seed, a.restarts, 0, checked(a.solver), a.solver.kernel, a.resolution, a.views, a.prior_mean};
    apply_bin_flags(a.solver, fs);
    return fs;
  }());
  const bool solid = fo.workspace.dim() == 3;
  const auto criterion = by_auto ? grasp::default_rank_criterion(fo.workspace.dim()) : given_criterion;
  const std::string by = grasp::rank_criterion_name(criterion);
  const int screen = a.screen == -1 ? grasp::default_screen(criterion, fo.workspace.dim()) : a.screen;
  json generation;
  inputs::TriangleMesh mesh;  // 3-D: the mean's zero level set (for the pictures)
  if (candidates.empty() && !solid) {
    Eigen::Vector2d lo, hi;
    grasp::object_bounding_box(*fo.gp, fo.workspace, 25, lo, hi);
    candidates = grasp::antipodal_candidates(fo.workspace, lo, hi, a.candidates, a.friction, a.seed);
  } else if (candidates.empty()) {
    pipeline::JawCandidateOptions jo;
    jo.sampler.count = a.candidates;
    jo.sampler.max_width = a.jaw_width_given ? a.jaw_width : 0.0;  // 0: the default
    jo.sampler.friction = a.friction;
    jo.sampler.torsion = grasp::soft_finger_torsion(
        a.friction, a.patch_radius_given ? a.patch_radius : pipeline::default_patch_radius(fo.workspace));
    jo.sampler.approach_samples = a.approaches;
    jo.sampler.seed = a.seed;
    note.note("sampling antipodal jaw candidates on the mean surface ...");
    auto jc = pipeline::jaw_candidates(fo, jo);
    candidates = jc.result.candidates;
    mesh = std::move(jc.mesh);
    generation = {{"sampler", "antipodal (mean surface, marching tetrahedra)"}, {"mesh_faces", mesh.num_faces()},
                  {"attempts", jc.result.attempts}, {"no_crossing", jc.result.no_crossing},
                  {"too_wide", jc.result.too_wide}, {"outside_cone", jc.result.outside_cone},
                  {"max_width", jo.sampler.max_width != 0.0 ? jo.sampler.max_width
                                                            : 0.5 * (fo.workspace.upper - fo.workspace.lower).maxCoeff()},
                  {"torsion", jo.sampler.torsion}, {"contact_model", grasp::contact_model_name(jo.sampler.torsion)}};
    if (candidates.empty()) {
      // Not an error: the jaw cannot hold the object anywhere (or the mean has no surface).
      json j{{"object", fo.name}, {"criterion", by}, {"candidates", 0}, {"generation", generation},
             {"ranking", json::array()}, {"status", "no candidates"}, {"fit_seconds", fo.fit_seconds},
             {"fit", pipeline::fit_report(fo)}};
      if (!a.out.empty()) gp::write_file_atomically(a.out, j.dump(2) + "\n");
      std::cout << "gpis rank: no candidates on " << fo.name << ": no antipodal pair within the friction cone fits a jaw width of "
                << generation["max_width"].get<double>() << " (" << jc.result.attempts << " surface draws)\n";
      return 0;
    }
  }
  grasp::set_candidate_points(candidates, a.points);

  grasp::RankOptions ro;
  ro.criterion = criterion;
  ro.threads = a.threads;
  ro.evaluation = grasp::ranking_evaluation_options(a.seed);  // lighter than `gpis grasp`'s, for speed
  ro.evaluation.normal_model_2d = ro.evaluation.normal_model_3d = normals;
  if (solid) ro.evaluation.com_resolution = 10;  // as `gpis grasp` in 3-D: the joint Monte Carlo stays small
  ro.monte_carlo.samples = a.samples;
  ro.monte_carlo.seed = a.seed;
  ro.screen = screen;
  ro.shared = a.shared;
  ro.shared_samples = a.shared_samples;
  ro.max_miss = a.max_miss;
  const bool screened = grasp::runs_screen(ro, static_cast<long>(candidates.size()));
  const long screen_steps = screened ? std::min<long>(screen, static_cast<long>(candidates.size())) : 0;
  grasping::Progress bar(screened ? "candidates (screen, then the best)" : "candidates",
                         static_cast<long>(candidates.size()) + screen_steps);
  if (grasping::stderr_is_terminal()) ro.progress = [&bar](long done, long) { bar.update(done); };
  const auto t0 = std::chrono::steady_clock::now();
  grasp::RankSummary rank_summary;
  const auto ranked = grasp::rank_candidates(*fo.gp, candidates, ro, rank_summary);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  // Failed candidates (a numerical failure of their own) are ranked last: not reported, drawn or printed.
  const auto failed = std::count_if(ranked.begin(), ranked.end(), [](const grasp::RankedCandidate& r) { return r.failed; });
  const auto screened_out = std::count_if(ranked.begin(), ranked.end(), [](const grasp::RankedCandidate& r) { return r.screened_out; });
  const int ranked_ok = static_cast<int>(ranked.size() - static_cast<std::size_t>(failed + screened_out));

  json j;
  j["object"] = fo.name;
  j["criterion"] = by;
  j["candidates"] = candidates.size();
  j["threads"] = a.threads;
  j["rank_seconds"] = seconds;
  j["fit_seconds"] = fo.fit_seconds;
  j["fit"] = pipeline::fit_report(fo);
  if (!generation.is_null()) j["generation"] = generation;
  j["failed"] = failed;
  const bool by_bound = criterion == grasp::RankCriterion::LowerQuality || criterion == grasp::RankCriterion::LocalLowerQuality;
  if (by_bound) j["max_miss"] = a.max_miss;
  const bool screen_by_pfc = criterion == grasp::RankCriterion::ForceClosure;
  if (screen_by_pfc) {
    json shapes{{"shared_by", rank_summary.shared}, {"samples", a.shared_samples}, {"seed", a.seed}};
    if (!rank_summary.shapes_note.empty()) shapes["note"] = rank_summary.shapes_note;
    if (rank_summary.shared > 0) {
      const auto& js = rank_summary.shapes;
      shapes["method"] = "Matheron's rule with an exact sparse prior draw over the observations and the candidates' line entries";
      shapes["entries"] = rank_summary.shape_entries;
      shapes["jitter"] = js.jitter;
      shapes["jitter_meaning"] = "added to the prior's diagonal over the line entries, relative to each entry's prior variance";
      shapes["prior_size"] = js.prior_size;
      shapes["prior_entries"] = js.prior_entries;
      shapes["factor_entries"] = js.factor_entries;
      shapes["seconds"] = {{"assemble", js.assemble_seconds}, {"factor", js.factor_seconds}, {"draw", js.draw_seconds}};
    }
    j["shared_shapes"] = shapes;
  }
  if (screened)
    j["screen"] = {{"fully_evaluated", screen_steps},
                   {"method", screen_by_pfc ? "P(force closure) with the contacts where the mean crosses 0, normals given f = 0 there, --samples draws"
                                            : "each candidate's evaluation at the screen's budget: one round of 8 x 32 lattice points for the "
                                              "contacts, 4 x 8 for the 2-D first-crossing normals, b_loc only by qloc"}};
  j["ranking"] = json::array();
  for (const auto& r : ranked) {
    json c{{"index", r.index}, {"score", r.score}, {"expected_quality", r.expected_quality},
           {"lower_quality", r.lower_quality}, {"local_lower_quality", r.local_lower_quality}, {"bound", r.bound},
           {"local_bound", r.local_bound}, {"p_miss_max", r.p_miss_max},
           {"p_miss_union_bound", r.p_miss_union}, {"status", r.status}, {"valid", r.valid},
           {"failed", r.failed}};
    if (r.failed) c["error"] = r.error;
    if (by_bound) c["may_miss"] = r.may_miss;
    if (screened) {
      if (screen_by_pfc) c["screen_p_force_closure"] = r.screen_p_force_closure;
      else c["screen_score"] = r.screen_quality;
      c["screened_out"] = r.screened_out;
    }
    if (criterion == grasp::RankCriterion::ExpectedQuality || criterion == grasp::RankCriterion::ForceClosure) {
      c["mc_mean"] = r.mc_mean;
      c["mc_p_force_closure"] = r.mc_p_force_closure;
    }
    if (screen_by_pfc) {
      c["shared_shapes"] = r.shared_shapes;
      if (r.shared_shapes) {
        c["own_mc_mean"] = r.own_mc_mean;
        c["own_p_force_closure"] = r.own_p_force_closure;
      }
    }
    c["grasp"] = json::parse(grasp::grasp_to_json(candidates[static_cast<std::size_t>(r.index)]));
    j["ranking"].push_back(c);
  }
  // The best K with their full `gpis grasp` reports (default evaluation settings, --samples shapes).
  if (a.reports > 0) {
    pipeline::GraspJobOptions gjo;
    gjo.samples = a.samples;
    gjo.seed = a.seed;
    j["reports"] = json::array();
    for (int b = 0; b < std::min<int>(a.reports, ranked_ok); ++b) {
      const auto& spec = candidates[static_cast<std::size_t>(ranked[static_cast<std::size_t>(b)].index)];
      const auto job = pipeline::run_grasp_job(fo, spec, gjo, "candidate " + std::to_string(ranked[static_cast<std::size_t>(b)].index));
      json report = pipeline::grasp_report(fo, spec, job, gjo);
      report["rank"] = b + 1;
      report["index"] = ranked[static_cast<std::size_t>(b)].index;
      j["reports"].push_back(report);
    }
  }
  if ((!a.plot.empty() || !a.ply.empty()) && solid) {
    if (mesh.num_faces() == 0) mesh = pipeline::mean_surface_mesh(*fo.gp, fo.workspace, 30);
    const int shown = std::min<int>(a.best, ranked_ok);
    std::vector<JawPicture> jaws;
    for (int b = 0; b < shown; ++b) {
      const auto& spec = candidates[static_cast<std::size_t>(ranked[static_cast<std::size_t>(b)].index)];
      const auto ev = grasp::evaluate_grasp(*fo.gp, spec, ro.evaluation);
      JawPicture jaw;
      jaw.finger_a = spec.lines[0].start;
      jaw.finger_b = spec.lines[1].start;
      for (const auto& l : ev.lines) {
        if (l.missed || l.normal_undefined) continue;
        jaw.contacts.push_back(l.contact_parameters.mean);
        jaw.normals.push_back(l.normal_parameters.mean_direction);
      }
      jaws.push_back(jaw);
    }
    const double extent = (fo.workspace.upper - fo.workspace.lower).maxCoeff();
    if (!a.ply.empty()) write_jaw_ply(a.ply, mesh, jaws, extent);
    if (!a.plot.empty()) plot_jaws(a.plot, mesh, jaws, extent, fo.name + ": best " + std::to_string(shown) + " of " +
                                                                  std::to_string(candidates.size()) + " by " + by);
  } else if (!a.plot.empty()) {
    grasping::TempDir tmp;
    std::ostringstream s;
    s << grasping::contour_script(*fo.gp, fo.workspace, tmp.path);
    const int shown = std::min<int>(a.best, ranked_ok);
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
      << "set title 'gpis rank " << fo.name << ": best " << shown << " of " << candidates.size() << " by " << by
      << " (colour = rank)'\nset size ratio -1\nset xrange [" << fo.workspace.lower[0] << ":" << fo.workspace.upper[0]
      << "]\nset yrange [" << fo.workspace.lower[1] << ":" << fo.workspace.upper[1] << "]\n"
      << "plot '" << d << "/cm.dat' w l lc rgb '#aaaaaa' dt 2 t '±2σ', '" << d << "/cp.dat' w l lc rgb '#aaaaaa' dt 2 notitle, '"
      << d << "/c0.dat' w l lc rgb 'black' lw 2 t 'μ = 0', '" << d
      << "/best.dat' u 1:2:3:4:5 w vectors lc palette lw 2 t 'best lines'\n";
    grasping::run_gnuplot(tmp.path, s.str(), a.plot);
  }
  if (!a.out.empty()) gp::write_file_atomically(a.out, j.dump(2) + "\n");
  std::cout << std::setprecision(4) << "gpis rank: " << candidates.size() << " candidates on " << fo.name << " by " << by
            << " in " << seconds << " s on " << a.threads << " threads (fit " << fo.fit_seconds << " s)\n";
  if (screened)
    std::cout << "  screened " << candidates.size() << (screen_by_pfc ? " by the mean-surface P(force closure)" : " at the screen's budget")
              << "; fully evaluated the best " << screen_steps << "\n";
  if (screen_by_pfc && rank_summary.shared > 0)
    std::cout << "  the best " << rank_summary.shared << " counted again on " << a.shared_samples << " posterior shapes they share ("
              << rank_summary.shape_entries << " line entries, drawn in "
              << rank_summary.shapes.assemble_seconds + rank_summary.shapes.factor_seconds + rank_summary.shapes.draw_seconds
              << " s, jitter " << rank_summary.shapes.jitter << " x prior variance)\n";
  else if (screen_by_pfc && a.shared > 0)
    std::cout << "  no shared shapes: " << rank_summary.shapes_note << "\n";
  if (failed > 0) {
    const auto& first = *std::find_if(ranked.begin(), ranked.end(), [](const grasp::RankedCandidate& r) { return r.failed; });
    std::cout << "  " << failed << " candidate(s) failed and are ranked last (the first, candidate " << first.index << ": "
              << first.error << ")\n";
  }
  for (int b = 0; b < std::min<int>(a.best, ranked_ok); ++b) {
    const auto& r = ranked[static_cast<std::size_t>(b)];
    const auto& l0 = candidates[static_cast<std::size_t>(r.index)].lines[0];
    std::cout << "  #" << b + 1 << " candidate " << r.index << ": score " << r.score << ", Q(ḡ) " << r.expected_quality
              << ", b " << r.bound << ", b_loc " << r.local_bound << ", P(miss) <= " << r.p_miss_union
              << (r.may_miss ? " (may miss: after every candidate within --max-miss)" : "") << ", direction (" << l0.direction.transpose()
              << ")\n";
  }
  if (!a.out.empty()) std::cout << "  report: " << a.out << "\n";
  if (!a.plot.empty()) std::cout << "  plot: " << a.plot << "\n";
  if (!a.ply.empty()) std::cout << "  mesh with jaws: " << a.ply << "\n";
  return 0;
}

CommandRegistration rank_registration{
    "rank", "Rank candidate grasps (2-D line pairs, 3-D parallel jaws) by Q_l, Q(ḡ) - b_loc, E[Q] or P(force closure)",
    [](CLI::App& sub) -> Action {
      auto a = std::make_shared<RankArgs>();
      sub.add_option("--object", a->object, "bundled object (default marker; 3-D objects get parallel-jaw candidates)")->type_name("NAME");
      sub.add_option("--data", a->data, "training CSV instead of a bundled object")->type_name("CSV");
      sub.add_option("--candidates-file", a->candidates_file, "JSON array of grasps (grasp file schema) instead of generated ones")
          ->type_name("FILE.json");
      sub.add_option("--candidates", a->candidates, "antipodal candidates to generate (default 1000)")->type_name("N");
      sub.add_option("--by", a->by,
                     "ql (Q(ḡ) − b), qloc (Q(ḡ) − b_loc), eq (E[Q]), pfc (P(force closure)), or auto (default: ql in 2-D, "
                     "pfc in 3-D, where a jaw's Q_l costs a full evaluation per candidate)");
      sub.add_option("--samples", a->samples, "Monte Carlo shapes per candidate for eq/pfc (default 200)")->type_name("N");
      sub.add_option("--shared", a->shared,
                     "by pfc: count the best N again on posterior shapes they all share, and rank them first by that "
                     "(default 20; 0: off; needs a compact kernel on the dense or sparse back end)")
          ->type_name("N");
      sub.add_option("--shared-samples", a->shared_samples, "shapes shared by the best --shared candidates (default 1000)")
          ->type_name("N");
      sub.add_option("--points", a->points,
                     "points per line of action of candidates that do not set it (default 0: 25 evenly in 2-D, refined lines in 3-D as gpis grasp)")
          ->type_name("T");
      sub.add_option("--threads", a->threads, "worker threads (default 2)");
      sub.add_option("--best", a->best, "how many of the best to print and plot (default 5)");
      sub.add_option("--seed", a->seed, "seed (default 1)")->type_name("S");
      add_fit_object_flags(sub, a->solver, a->resolution, a->views, a->prior_mean, a->restarts);
      sub.add_option("--friction", a->friction, "tau of generated candidates (default 0.5)");
      auto* jaw_width = sub.add_option("--jaw-width", a->jaw_width, "3-D: the jaw's maximum opening (default half the workspace's largest extent)")
          ->type_name("W");
      auto* patch_radius = sub.add_option("--patch-radius", a->patch_radius,
                     "3-D: soft-finger patch radius a, gamma = (2/3) tau a (default 1% of the workspace extent; 0: point contacts)")
          ->type_name("A");
      sub.add_option("--screen", a->screen,
                     "screen every candidate cheaply and evaluate only the best M fully: by pfc a P(force closure) with "
                     "the contacts where the mean crosses 0 (default 50), by ql and qloc each candidate's evaluation at a "
                     "quarter of the budget (default 100 in 2-D, 0 in 3-D; the best M get the scores of an unscreened ranking); 0: "
                     "evaluate all; not by eq")
          ->type_name("M");
      sub.add_option("--max-miss", a->max_miss,
                     "by ql and qloc: a candidate whose lines may miss the object with probability above P (the union bound "
                     "of their P(miss)) ranks after every valid one within it; Q_l and b_loc hold given contact (default 0.01; "
                     "1: by the score alone)")
          ->type_name("P");
      sub.add_option("--normals", a->normals,
                     "each line's normals, first-crossing (default: the normal at the first crossing, one round of "
                     "8 x 32 lattice points) or eq13 (eq. 13 given f = 0: faster, E[n] up to 35 degrees off on "
                     "Table I's lines, 12 on one depth view of the box)")
          ->type_name("MODEL");
      sub.add_option("--approaches", a->approaches, "3-D: approach angles about the axis per antipodal pair (default 1)");
      sub.add_option("--reports", a->reports, "write the full `gpis grasp` reports of the best K into --out (default 0)")
          ->type_name("K");
      sub.add_option("--out", a->out, "write the ranking as JSON (atomically)")->type_name("FILE.json");
      sub.add_option("--plot", a->plot, "plot the best candidates to FILE.png or FILE.svg (3-D: jaw axes, c̄ and n̄ on the mean surface)")
          ->type_name("FILE");
      sub.add_option("--ply", a->ply, "3-D: the mean surface with the best jaws (axes, c̄, n̄) as a coloured PLY mesh (MeshLab)")
          ->type_name("FILE.ply");
      return [a, jaw_width, patch_radius] {
        a->jaw_width_given = jaw_width->count() > 0;
        a->patch_radius_given = patch_radius->count() > 0;
        return run_rank(*a);
      };
    }};

}  // namespace
}  // namespace gpis::app
