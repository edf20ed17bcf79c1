// The grasp stages (libgrasp) and the `gpis grasp` report (libpipeline's grasp_report).
#include <chrono>

#include "common.h"
#include "gpis/grasp/ferrari_canny.h"
#include "gpis/grasp/grasp_candidates.h"
#include "gpis/grasp/grasp_evaluation.h"
#include "gpis/grasp/grasp_file.h"
#include "gpis/grasp/line_distributions.h"
#include "gpis/grasp/lipschitz_bound.h"
#include "gpis/pipeline/grasp_job.h"

namespace gpis::python {

namespace {

const char* method_name(grasp::ContactMethod m) {
  return m == grasp::ContactMethod::Conditional ? "conditional" : "line";
}
grasp::ContactMethod parse_method(const std::string& s) {
  if (s == "line") return grasp::ContactMethod::LineOrder;
  if (s == "conditional") return grasp::ContactMethod::Conditional;
  throw usage_error("method: unknown method '" + s + "' (expected line or conditional)");
}
grasp::HullMethod parse_hull(const std::string& s) {
  if (s == "automatic") return grasp::HullMethod::Automatic;
  if (s == "qhull") return grasp::HullMethod::Qhull;
  if (s == "enumerate") return grasp::HullMethod::Enumerate;
  if (s == "expanding") return grasp::HullMethod::Expanding;
  throw usage_error("hull: unknown method '" + s + "' (expected automatic, qhull, enumerate or expanding)");
}
const char* hull_name(grasp::HullMethod h) {
  switch (h) {
    case grasp::HullMethod::Automatic: return "automatic";
    case grasp::HullMethod::Qhull: return "qhull";
    case grasp::HullMethod::Enumerate: return "enumerate";
    case grasp::HullMethod::Expanding: return "expanding";
  }
  return "automatic";
}

grasp::Workspace workspace_in(Model& m, const py::object& w) {
  if (w.is_none()) return m.fo.workspace;
  grasp::Workspace ws;
  const int d = m.gp().data().dim;
  if (py::isinstance<py::dict>(w)) {
    const py::dict dict = w.cast<py::dict>();
    if (!dict.contains("lower") || !dict.contains("upper"))
      throw usage_error("workspace: expected {'lower': (d,), 'upper': (d,)} or (lower, upper)");
    ws.lower = vector_in(dict["lower"], "workspace lower", d);
    ws.upper = vector_in(dict["upper"], "workspace upper", d);
  } else {
    const py::sequence seq = w.cast<py::sequence>();
    if (seq.size() != 2) throw usage_error("workspace: expected (lower, upper) or {'lower': ..., 'upper': ...}");
    ws.lower = vector_in(seq[0], "workspace lower", d);
    ws.upper = vector_in(seq[1], "workspace upper", d);
  }
  ws.validate();
  return ws;
}

// A grasp: a dict in the grasp file schema (grasp_file.h) or the path of a grasp file.
grasp::GraspSpec spec_in(const py::handle& g, const std::string& name) {
  if (py::isinstance<py::str>(g)) return grasp::read_grasp_file(g.cast<std::string>());
  return grasp::parse_grasp_json(python_to_json(g, name).dump(), name);
}
py::object spec_out(const grasp::GraspSpec& s) { return json_to_python(nlohmann::json::parse(grasp::grasp_to_json(s))); }

grasp::Grasp grasp_in(const py::object& contacts, const py::object& normals, const py::object& com, double friction) {
  const Eigen::MatrixXd C = points_in(contacts, "contacts");
  const int d = static_cast<int>(C.rows());
  const Eigen::MatrixXd N = points_in(normals, "normals", d);
  grasp::Grasp g;
  g.dim = d;
  for (Eigen::Index i = 0; i < C.cols(); ++i) g.contacts.emplace_back(C.col(i));
  for (Eigen::Index i = 0; i < N.cols(); ++i) g.normals.emplace_back(N.col(i));
  g.center_of_mass = vector_in(com, "center_of_mass", d);
  g.friction = friction;
  return g;
}

py::dict quality_dict(const grasp::QualityResult& q) {
  py::dict d;
  d["quality"] = q.quality;
  d["force_closure"] = q.force_closure;
  d["status"] = q.status;
  return d;
}

py::dict contact_dict(const grasp::ContactDistribution& c, grasp::ContactMethod method) {
  py::dict d;
  d["method"] = method_name(method);
  d["probability"] = vector_out(c.probability);
  d["std_error"] = vector_out(c.std_error);
  d["prefix"] = vector_out(c.prefix);
  d["p_miss"] = c.p_miss;
  d["p_miss_std_error"] = c.p_miss_std_error;
  d["starts_inside_likely"] = c.starts_inside_likely;
  d["degenerate"] = c.degenerate;
  d["deterministic_steps"] = c.deterministic_steps;
  d["jitter_added"] = c.jitter_added;
  d["covariance_error"] = c.covariance_error;
  d["factor_rank"] = c.factor_rank;
  d["shifts"] = c.shifts;
  d["points_per_shift"] = c.points_per_shift;
  d["tolerance_met"] = c.tolerance_met;
  d["unreached_bins"] = c.unreached_bins;
  d["unreached_mass"] = c.unreached_mass;
  return d;
}

py::dict lipschitz_dict(const grasp::LipschitzBoundResult& r) {
  py::dict d;
  d["expected_quality"] = quality_dict(r.expected_quality);
  d["bound"] = r.bound;
  d["contact_bounds"] = vector_out(Eigen::Map<const Eigen::VectorXd>(r.contact_bounds.data(), static_cast<Eigen::Index>(r.contact_bounds.size())));
  d["lower_quality"] = r.lower_quality;
  d["quality_scale"] = r.quality_scale;
  d["bound_scale"] = r.bound_scale;
  d["normalised_quality"] = r.normalised_quality;
  d["normalised_bound"] = r.normalised_bound;
  d["normalised_lower_quality"] = r.normalised_lower_quality;
  return d;
}

}  // namespace

void bind_grasp(py::module_& m) {
  const grasp::LineDistributionOptions lo{};
  m.def("contact_distribution", [](Model& s, const py::object& start, const py::object& direction,
                                   const py::object& workspace, Eigen::Index T, const std::string& method,
                                   std::uint64_t seed, int shifts, std::int64_t points_per_shift, double tv_tolerance,
                                   int threads, bool paper_formula, int angle_bins, int polar_bins, int azimuth_bins) {
    const int d = s.gp().data().dim;
    const grasp::LineOfAction line{vector_in(start, "start", d), vector_in(direction, "direction", d)};
    const grasp::Workspace w = workspace_in(s, workspace);
    grasp::LineDistributionOptions o;
    o.T = T;
    o.contact.method = parse_method(method);
    o.contact.seed = seed;
    o.contact.shifts = shifts;
    o.contact.points_per_shift = points_per_shift;
    o.contact.tv_tolerance = tv_tolerance;
    o.contact.threads = threads;
    o.paper_formula = paper_formula;
    o.angle_bins = angle_bins;
    o.polar_bins = polar_bins;
    o.azimuth_bins = azimuth_bins;
    auto r = without_gil(&s, [&] { return grasp::line_distributions(s.gp(), line, w, o); });
    py::dict out;
    py::dict l;
    l["a"] = vector_out(r.line.a);
    l["b"] = vector_out(r.line.b);
    l["length"] = r.line.length;
    l["step"] = r.line.step;
    l["t"] = vector_out(r.line.t);
    l["points"] = points_out(r.line.points);
    out["line"] = l;
    out["min_f_variance"] = r.min_f_variance;
    out["max_f_variance"] = r.max_f_variance;
    out["contact"] = contact_dict(r.contact, o.contact.method);
    if (r.has_paper) {
      py::dict p;
      p["probability"] = vector_out(r.paper.probability);
      p["probability_with_miss"] = vector_out(r.paper.probability_with_miss);
      p["normaliser"] = r.paper.normaliser;
      p["all_converged"] = r.paper.all_converged;
      out["paper"] = p;
    }
    out["has_contact"] = r.has_contact;
    if (r.has_contact) {
      out["contact_parameters"] = py::dict(py::arg("mean") = vector_out(r.contact_parameters.mean),
                                           py::arg("expected_deviation") = r.contact_parameters.expected_deviation);
      Eigen::MatrixXd centres(d, r.bins.size());
      for (Eigen::Index b = 0; b < r.bins.size(); ++b) centres.col(b) = r.bins.centre(b);
      py::dict n;
      n["bin_centres"] = points_out(std::move(centres));
      n["probability"] = vector_out(r.normals.probability);
      n["bin_mean"] = points_out(r.normals.bin_mean);
      n["point_masses"] = r.normals.point_masses;
      if (r.normal_pass.ran) n["pass"] = json_to_python(pipeline::normal_pass_json(r.normal_pass));
      out["normals"] = n;
      if (r.has_normal_parameters)
        out["normal_parameters"] = py::dict(py::arg("mean_direction") = vector_out(r.normal_parameters.mean_direction),
                                            py::arg("expected_deviation") = r.normal_parameters.expected_deviation,
                                            py::arg("mean_resultant_length") = r.normal_parameters.mean_resultant_length);
    }
    return out;
  }, R"doc(The grasp parameters along one line of action (paper Sec. V; libgrasp's line_distributions):
the line from `start` along `direction` to the workspace boundary in T points; the exact discrete
first-contact distribution (3b) with P(miss) by `method` ('line': line-order separation of
variables, 'conditional': conditional Monte Carlo; the default is the library's,
ContactOptions{}.method); its lattice points per shift double from `points_per_shift` until the
standard errors imply a total variation <= tv_tolerance (0: one round; contact.tolerance_met says
whether it was reached); the paper's formula (3a) when paper_formula; the inward normal
distribution (eq. 13) over 3b (conditional: normals.pass reports its integration, lattice points
per shift, implied TV, whether it met its tolerance and its fill of unreached bins); c_bar,
E|c - c_bar|, n_bar, E|n - n_bar|. `threads` runs the
conditional method's shifts (0: one per core); the result does not depend on it. Returns a dict:
line, contact, paper, has_contact, contact_parameters, normals, normal_parameters.)doc",
     py::arg("gp"), py::arg("start"), py::arg("direction"), py::arg("workspace") = py::none(), py::kw_only(),
     py::arg("T") = lo.T, py::arg("method") = method_name(lo.contact.method), py::arg("seed") = lo.contact.seed,
     py::arg("shifts") = lo.contact.shifts, py::arg("points_per_shift") = lo.contact.points_per_shift,
     py::arg("tv_tolerance") = lo.contact.tv_tolerance, py::arg("threads") = lo.contact.threads, py::arg("paper_formula") = lo.paper_formula,
     py::arg("angle_bins") = lo.angle_bins, py::arg("polar_bins") = lo.polar_bins, py::arg("azimuth_bins") = lo.azimuth_bins);

  const grasp::EvaluationOptions eo{};
  m.def("expected_center_of_mass", [](Model& s, const py::object& workspace, int resolution, int samples,
                                      std::uint64_t seed) {
    const grasp::Workspace w = workspace_in(s, workspace);
    grasp::EvaluationOptions o;
    o.com_resolution = resolution;
    o.com_samples = samples;
    o.seed = seed;
    auto c = without_gil(&s, [&] { return grasp::expected_center_of_mass(s.gp(), w, o); });
    py::dict out;
    out["mean"] = vector_out(c.mean);
    out["grid"] = points_out(std::move(c.grid));
    out["occupancy"] = vector_out(std::move(c.occupancy));
    out["expected_area"] = c.expected_area;
    out["inside_probability"] = c.inside_probability;
    out["outside_likely"] = c.outside_likely;
    out["expected_deviation"] = c.expected_deviation;
    out["empty_samples"] = c.empty_samples;
    out["jitter_added"] = c.jitter_added;
    out["sampled_distance"] = vector_out(Eigen::Map<const Eigen::VectorXd>(c.sampled_distance.data(), static_cast<Eigen::Index>(c.sampled_distance.size())));
    return out;
  }, "The expected centre of mass z_bar (eq. 14) on a resolution^d grid of the workspace, with\n"
     "D(x) = P(f(x) < 0), and E|z - z_bar| from `samples` joint posterior draws (the grasp\n"
     "evaluation's; libgrasp grasp_evaluation.h).",
     py::arg("gp"), py::arg("workspace") = py::none(), py::kw_only(), py::arg("resolution") = eo.com_resolution,
     py::arg("samples") = eo.com_samples, py::arg("seed") = eo.seed);

  const grasp::FerrariCannyOptions fco{};
  m.def("ferrari_canny", [](const py::object& contacts, const py::object& normals, const py::object& com,
                            double friction, int cone_edges, double torque_scale, const std::string& hull) {
    const grasp::Grasp g = grasp_in(contacts, normals, com, friction);
    grasp::FerrariCannyOptions o;
    o.cone_edges = cone_edges;
    o.torque_scale = torque_scale;
    o.hull_method = parse_hull(hull);
    return quality_dict(without_gil(nullptr, [&] { return grasp::ferrari_canny(g, o); }));
  }, "The signed Ferrari-Canny L1 quality Q of a grasp (Sec. VI.A, eqs. 15-21): contacts (m, d),\n"
     "INWARD unit normals (m, d), the centre of mass (d,), friction tau. q > 0 is force closure.\n"
     "Returns {'quality', 'force_closure', 'status'}.",
     py::arg("contacts"), py::arg("normals"), py::arg("center_of_mass"), py::arg("friction"), py::kw_only(),
     py::arg("cone_edges") = fco.cone_edges, py::arg("torque_scale") = fco.torque_scale,
     py::arg("hull") = hull_name(fco.hull_method));

  const grasp::LipschitzBoundOptions lbo{};
  m.def("lipschitz_bound", [](const py::object& contacts, const py::object& normals, const py::object& com,
                              double friction, const py::object& contact_deviation, const py::object& normal_deviation,
                              const std::string& form, int cone_edges, double torque_scale) {
    const grasp::Grasp g = grasp_in(contacts, normals, com, friction);
    const auto m_contacts = static_cast<Eigen::Index>(g.contacts.size());
    const Eigen::VectorXd dc = scalar_or_vector_in(contact_deviation, "contact_deviation", m_contacts);
    const Eigen::VectorXd dn = scalar_or_vector_in(normal_deviation, "normal_deviation", m_contacts);
    std::vector<grasp::ContactDeviation> dev;
    for (Eigen::Index i = 0; i < m_contacts; ++i) dev.push_back({dc[i], dn[i]});
    grasp::LipschitzBoundOptions o;
    if (form == "derived") o.form = grasp::ContactBoundForm::Derived;
    else if (form == "paper") o.form = grasp::ContactBoundForm::PaperEq22;
    else throw usage_error("form: '" + form + "' (expected derived or paper)");
    o.quality.cone_edges = cone_edges;
    o.quality.torque_scale = torque_scale;
    return lipschitz_dict(without_gil(nullptr, [&] { return grasp::lipschitz_bound(g, dev, o); }));
  }, "The Lipschitz bound b on the quality under shape uncertainty (Sec. VI, Theorem 3, eq. 22) for\n"
     "the expected grasp (contacts, normals, centre of mass, friction) and the expected deviations\n"
     "of each contact E|(c_i - z) - (c_bar_i - z_bar)| and normal E|n_i - n_bar_i| (floats or (m,)).\n"
     "form 'derived' (default) or 'paper' (the draft's eq. 22). Returns Q(g_bar), b, Q_l = Q - b and\n"
     "the normalised variant.",
     py::arg("contacts"), py::arg("normals"), py::arg("center_of_mass"), py::arg("friction"),
     py::arg("contact_deviation"), py::arg("normal_deviation"), py::kw_only(),
     py::arg("form") = lbo.form == grasp::ContactBoundForm::Derived ? "derived" : "paper",
     py::arg("cone_edges") = lbo.quality.cone_edges, py::arg("torque_scale") = lbo.quality.torque_scale);

  const grasp::GraspSpec gs{};
  m.def("default_grasp", [](Model& s, double friction) {
    return spec_out(without_gil(&s, [&] { return pipeline::default_grasp(s.fo, friction); }));
  }, "The grasp `gpis grasp` evaluates without --grasp: in 2-D two antipodal lines along x through the\n"
     "object's centre from outside; in 3-D one parallel jaw along x through the centre with soft fingers\n"
     "(torsion from a patch radius of 1% of the workspace). A dict in the grasp file schema.",
     py::arg("gp"), py::arg("friction") = gs.friction);

  const pipeline::GraspJobOptions jo{};
  m.def("evaluate_grasp", [](Model& s, const py::object& g, long samples, std::uint64_t seed, double miss_quality,
                             double confidence, int threads) {
    const grasp::GraspSpec spec = spec_in(g, "grasp");
    pipeline::GraspJobOptions o;
    o.samples = samples;
    o.seed = seed;
    o.miss_quality = miss_quality;
    o.confidence = confidence;
    o.threads = threads;
    const nlohmann::json report = interruptible<nlohmann::json>(&s, [&](const std::function<bool()>& cancelled) {
      o.cancelled = cancelled;
      const auto job = pipeline::run_grasp_job(s.fo, spec, o);
      return pipeline::grasp_report(s.fo, spec, job, o);
    });
    return json_to_python(report);
  }, "Evaluate one grasp (a dict in the grasp file schema, or a grasp file's path) on the model:\n"
     "per line the contact and normal distributions, z_bar, Q(g_bar), b, b_loc, Q_l, and the Monte\n"
     "Carlo quality over `samples` joint posterior shapes (0: none). Returns the report of\n"
     "`gpis grasp --json` as a dict (the same code builds it; numeric lists are numpy arrays;\n"
     "fields ending in _seconds are timings). threads: of the evaluation and the Monte Carlo (0: one\n"
     "per core, `gpis grasp --threads`; the evaluation does not depend on it, the Monte Carlo's\n"
     "moments only by BLAS round-off). Ctrl-C raises\n"
     "KeyboardInterrupt before the next line or the next chunk of Monte Carlo shapes.",
     py::arg("gp"), py::arg("grasp"), py::kw_only(), py::arg("samples") = jo.samples, py::arg("seed") = jo.seed,
     py::arg("miss_quality") = jo.miss_quality, py::arg("confidence") = jo.confidence, py::arg("threads") = jo.threads);

  m.def("antipodal_candidates", [](Model& s, int count, double friction, std::uint64_t seed, int resolution,
                                   const py::object& workspace) {
    const grasp::Workspace w = workspace_in(s, workspace);
    const auto specs = without_gil(&s, [&] {
      Eigen::Vector2d lo2, hi2;
      if (w.dim() != 2) throw usage_error("antipodal_candidates: 2-D models only");
      grasp::object_bounding_box(s.gp(), w, resolution, lo2, hi2);
      return grasp::antipodal_candidates(w, lo2, hi2, count, friction, seed);
    });
    py::list out;
    for (const auto& c : specs) out.append(spec_out(c));
    return out;
  }, "`count` seeded antipodal candidate grasps (2-D) across the bounding box of the GPIS mean's\n"
     "interior on a resolution^2 grid, as `gpis rank` generates them: a list of grasp dicts.",
     py::arg("gp"), py::arg("count"), py::kw_only(), py::arg("friction") = gs.friction, py::arg("seed") = 1,
     py::arg("resolution") = eo.com_resolution, py::arg("workspace") = py::none());

  const grasp::RankOptions ro{};
  const grasp::QualityMonteCarloOptions mco{};
  m.def("rank", [](Model& s, const py::object& candidates, const py::object& by, int threads, std::uint64_t seed,
                   long samples, const py::object& points, double friction, const py::object& screen_arg,
                   const std::string& normals, double max_miss, int shared, long shared_samples) {
    std::vector<grasp::GraspSpec> specs;
    if (py::isinstance<py::int_>(candidates)) {
      // As `gpis rank` generates them (apps/gpis/cmd_rank.cpp).
      const int count = candidates.cast<int>();
      const grasp::Workspace w = s.fo.workspace;
      specs = without_gil(&s, [&] {
        if (w.dim() != 2) throw usage_error("rank: generated candidates are 2-D only (give a list of grasps)");
        Eigen::Vector2d lo2, hi2;
        grasp::object_bounding_box(s.gp(), w, grasp::EvaluationOptions{}.com_resolution, lo2, hi2);
        return grasp::antipodal_candidates(w, lo2, hi2, count, friction, seed);
      });
    } else {
      std::size_t i = 0;
      for (const auto& c : candidates) specs.push_back(spec_in(c, "candidates[" + std::to_string(i++) + "]"));
      if (specs.empty()) throw usage_error("candidates: an empty list (expected grasps or a count)");
    }
    int given = 0;  // None: as `gpis rank --points 0` (25 even points in 2-D, refined lines in 3-D)
    if (!points.is_none()) {
      const auto T = points.cast<Eigen::Index>();
      if (T < 2 || T > 100000) throw usage_error("points: must be in [2, 100000]");
      given = static_cast<int>(T);
    }
    grasp::set_candidate_points(specs, given);
    grasp::RankOptions o;
    const auto given_by = by.is_none() ? std::nullopt : grasp::parse_rank_criterion_or_auto(by.cast<std::string>());
    o.criterion = given_by.value_or(grasp::default_rank_criterion(s.gp().data().dim));
    const int screen = screen_arg.is_none() ? grasp::default_screen(o.criterion, s.gp().data().dim) : screen_arg.cast<int>();
    o.threads = threads;
    o.evaluation = grasp::ranking_evaluation_options(seed);
    o.evaluation.normal_model_2d = o.evaluation.normal_model_3d = grasp::parse_normal_model(normals, "normals");
    o.monte_carlo.samples = samples;
    o.monte_carlo.seed = seed;
    o.screen = screen;
    o.max_miss = max_miss;
    o.shared = shared;
    o.shared_samples = shared_samples;
    const auto ranked = interruptible<std::vector<grasp::RankedCandidate>>(
        &s, [&](const std::function<bool()>& cancelled) {
          o.cancelled = cancelled;
          return grasp::rank_candidates(s.gp(), specs, o);
        });
    const bool mc = o.criterion == grasp::RankCriterion::ExpectedQuality || o.criterion == grasp::RankCriterion::ForceClosure;
    py::list out;  // the fields of `gpis rank`'s JSON entries (apps/gpis/cmd_rank.cpp)
    for (const auto& r : ranked) {
      py::dict d;
      d["index"] = r.index;
      d["score"] = r.score;
      d["expected_quality"] = r.expected_quality;
      d["lower_quality"] = r.lower_quality;
      d["local_lower_quality"] = r.local_lower_quality;
      d["bound"] = r.bound;
      d["local_bound"] = r.local_bound;
      d["p_miss_max"] = r.p_miss_max;
      d["p_miss_union_bound"] = r.p_miss_union;
      d["status"] = r.status;
      d["valid"] = r.valid;
      d["failed"] = r.failed;
      if (r.failed) d["error"] = r.error;
      if (!mc) d["may_miss"] = r.may_miss;
      if (grasp::runs_screen(o, static_cast<long>(specs.size()))) {
        if (o.criterion == grasp::RankCriterion::ForceClosure) d["screen_p_force_closure"] = r.screen_p_force_closure;
        else d["screen_score"] = r.screen_quality;
        d["screened_out"] = r.screened_out;
      }
      if (mc) {
        d["mc_mean"] = r.mc_mean;
        d["mc_p_force_closure"] = r.mc_p_force_closure;
      }
      if (o.criterion == grasp::RankCriterion::ForceClosure) {
        d["shared_shapes"] = r.shared_shapes;
        if (r.shared_shapes) {
          d["own_mc_mean"] = r.own_mc_mean;
          d["own_p_force_closure"] = r.own_p_force_closure;
        }
      }
      d["grasp"] = spec_out(specs[static_cast<std::size_t>(r.index)]);
      out.append(d);
    }
    return out;
  }, "Rank candidate grasps (a list of grasp dicts, or a count: that many antipodal candidates as\n"
     "`gpis rank` generates them, 2-D) by `by`: ql (Q(g_bar) - b), qloc (Q(g_bar) - b_loc), eq\n"
     "(E[Q], `samples` Monte Carlo shapes each) or pfc (P(force closure)); None or 'auto': as `gpis rank\n"
     "--by auto`, ql in 2-D and pfc in 3-D. With `gpis rank`'s lighter\n"
     "evaluation settings, on `threads` threads (the order does not depend on it). points sets T for\n"
     "candidates without one (None: as `gpis rank`, 25 even points in 2-D, refined lines in 3-D).\n"
     "Best first: the entries of\n"
     "`gpis rank`'s JSON ranking; a candidate whose own evaluation failed numerically has failed=True\n"
     "and its error, and is ranked last. screen=M screens every candidate cheaply and evaluates only\n"
     "the best M fully; the rest follow with screened_out=True (`gpis rank --screen`): by 'pfc' a\n"
     "P(force closure) with the contacts where the mean crosses 0 (screen_p_force_closure; None: 50),\n"
     "by 'ql' and 'qloc' each candidate's evaluation at a quarter of the budget (screen_score; None:\n"
     "100 in 2-D, 0 in 3-D; the best M get the scores of an unscreened ranking); not by 'eq'; 0 evaluates all.\n"
     "normals: each line's normals,\n"
     "'first-crossing' (the normal at the first crossing) or 'eq13' (eq. 13 given f = 0: faster, rougher),\n"
     "as `gpis rank --normals`. max_miss: by 'ql' and 'qloc' a candidate whose lines may miss with\n"
     "probability above it (the union bound p_miss_union_bound) has may_miss=True and ranks after every\n"
     "valid one within it (`gpis rank --max-miss`; Q_l and b_loc hold given contact; 1: the score alone).\n"
     "shared: by 'pfc' the best `shared` fully evaluated candidates are counted again on\n"
     "`shared_samples` posterior shapes they all share and ranked first by that (shared_shapes=True;\n"
     "own_p_force_closure keeps their own draws' count), as `gpis rank --shared`; it needs a compact\n"
     "kernel on the dense or sparse back end, else none are (0: off).\n"
     "Ctrl-C stops it within one candidate (KeyboardInterrupt).",
     py::arg("gp"), py::arg("candidates"), py::kw_only(), py::arg("by") = py::none(),
     py::arg("threads") = ro.threads, py::arg("seed") = ro.evaluation.seed, py::arg("samples") = mco.samples,
     py::arg("points") = py::none(), py::arg("friction") = gs.friction, py::arg("screen") = py::none(),
     py::arg("normals") = "first-crossing", py::arg("max_miss") = ro.max_miss, py::arg("shared") = ro.shared,
     py::arg("shared_samples") = ro.shared_samples);

  // Times n Ferrari-Canny calls in C++ (the benchmark's reference for the per-call overhead).
  m.def("_ferrari_canny_seconds_in_cpp", [](const py::object& contacts, const py::object& normals, const py::object& com,
                                            double friction, int n) {
    const grasp::Grasp g = grasp_in(contacts, normals, com, friction);
    return without_gil(nullptr, [&] {
      double sink = 0;
      const auto t0 = std::chrono::steady_clock::now();
      for (int i = 0; i < n; ++i) sink += grasp::ferrari_canny(g).quality;
      const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      return sink == sink ? t : t;  // uses the results
    });
  });
}

}  // namespace gpis::python
