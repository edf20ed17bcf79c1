// Table I report (paper Sec. VII): for the seed objects (../shared, when
// present) and the bundled 2-D analogues, lines of action from outside towards
// the object's centre (horizontal from the left edge, vertical from the top
// edge), a GPIS with fixed hyperparameters (SE, sigma_f = 1, l = 2 grid cells),
// 3b and its first-crossing normals, 3a, all against N joint Monte Carlo samples.
// Usage: bench_table1 [N=100000] [docs/table1.md] [T=100] [line|conditional] [normal points
// per shift = 32768, conditional only]. JSON to stdout.
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "gpis/gp/csv_reader.h"
#include "gpis/gp/gaussian_process.h"
#include "gpis/grasp/line_distributions.h"
#include "gpis/inputs/objects.h"
#include "gpis/inputs/tsdf.h"

using namespace gpis;

namespace {
#ifndef GPIS_SHARED_DIR_BENCH
#define GPIS_SHARED_DIR_BENCH "/work/shared"
#endif
gp::GaussianProcess fit(const gp::TrainingData& data) {
  gp::GaussianProcess g(gp::Kernel::Create("se", 2), data);
  Eigen::VectorXd theta = g.log_params();
  theta(0) = 0.0;
  for (Eigen::Index p = 1; p < theta.size(); ++p) theta(p) = std::log(2.0);
  g.set_log_params(theta);
  g.fit();
  return g;
}
}  // namespace

int main(int argc, char** argv) {
  const Eigen::Index N = argc > 1 ? std::atol(argv[1]) : 100000;
  const std::string md = argc > 2 ? argv[2] : "";
  const Eigen::Index T = argc > 3 ? std::atol(argv[3]) : 100;
  // 3b's estimator: line (line-order separation of variables) or conditional.
  const std::string method = argc > 4 ? argv[4] : "line";
  if (method != "line" && method != "conditional") {
    std::cerr << "bench_table1: method must be line or conditional (got '" << method << "')\n";
    return 2;
  }
  const char* env = std::getenv("GPIS_SHARED_DIR");
  const std::string seed_dir = std::string(env ? env : GPIS_SHARED_DIR_BENCH) + "/data/seed-objects";
  grasp::Workspace w;
  w.lower = Eigen::Vector2d(1.0, 1.0);
  w.upper = Eigen::Vector2d(25.0, 25.0);
  struct Case { std::string name, source; gp::TrainingData data; Eigen::Vector2d centre; };
  std::vector<Case> cases;
  for (const std::string n : {"marker", "tape", "loofa", "stapler"}) {
    const std::string path = seed_dir + "/" + n + "_observed.csv";
    if (std::filesystem::exists(path)) {
      Case c{n, "seed", gp::read_training_csv(path), Eigen::Vector2d(13.0, 13.0)};
      cases.push_back(c);
    }
  }
  for (const std::string n : {"marker", "tape", "loofa", "stapler"}) {
    inputs::TsdfOptions t;
    t.occlude = true;
    const auto& info = inputs::find_object(n);
    cases.push_back({n, "bundled", inputs::render_tsdf(n, t), Eigen::Vector2d(info.center(0), info.center(1))});
  }
  nlohmann::json out = nlohmann::json::array();
  std::ostringstream rows;
  grasp::LineDistributionOptions o;
  o.T = T;
  o.contact.points_per_shift = 4096;
  o.contact.threads = 2;
  o.normal_points_per_shift = argc > 5 ? std::atol(argv[5]) : 32768;
  o.contact.method = method == "conditional" ? grasp::ContactMethod::Conditional : grasp::ContactMethod::LineOrder;
  o.paper_formula = true;
  for (const auto& c : cases) {
    const gp::GaussianProcess g = fit(c.data);
    const struct { const char* name; Eigen::Vector2d start, dir; } lines[] = {
        {"horizontal", Eigen::Vector2d(1.0, c.centre(1)), Eigen::Vector2d(1.0, 0.0)},
        {"vertical", Eigen::Vector2d(c.centre(0), 25.0), Eigen::Vector2d(0.0, -1.0)}};
    for (const auto& l : lines) {
      const auto t0 = std::chrono::steady_clock::now();
      const grasp::LineDistributions d = g.fitted() ? grasp::line_distributions(g, {l.start, l.dir}, w, o)
                                                    : grasp::LineDistributions{};
      const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const grasp::LineValidation v = grasp::validate_line_distributions(d, N, 7);
      auto num = [](double x) -> nlohmann::json { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json("inf"); };
      nlohmann::json r = {{"object", c.name}, {"source", c.source}, {"line", l.name}, {"T", T}, {"samples", N},
                          {"p_miss", d.contact.p_miss}, {"analytic_seconds", sec},
                          {"contact_3b", {{"paper_kl", v.contact_exact.paper_kl}, {"kl_mc_to_analytic", num(v.contact_exact.kl_qp)},
                                          {"tv", v.contact_exact.total_variation}}},
                          {"contact_3a", {{"paper_kl", v.contact_paper.paper_kl}, {"kl_mc_to_analytic", num(v.contact_paper.kl_qp)},
                                          {"tv", v.contact_paper.total_variation}}}};
      if (v.has_normals)
        r["normals"] = {{"paper_kl", v.normals.paper_kl}, {"kl_mc_to_analytic", num(v.normals.kl_qp)},
                        {"tv", v.normals.total_variation}};
      out.push_back(r);
      char buf[512];
      std::snprintf(buf, sizeof buf, "| %s (%s) | %s | %.4f | %.4f | %.4f | %.4f | %.4f | %.4f | %s | %s | %s |\n",
                    c.name.c_str(), c.source.c_str(), l.name, d.contact.p_miss, v.contact_exact.paper_kl,
                    v.contact_exact.kl_qp, v.contact_exact.total_variation, v.contact_paper.paper_kl,
                    v.contact_paper.total_variation,
                    v.has_normals ? std::to_string(v.normals.paper_kl).c_str() : "-",
                    v.has_normals ? std::to_string(v.normals.kl_qp).c_str() : "-",
                    v.has_normals ? std::to_string(v.normals.total_variation).c_str() : "-");
      rows << buf;
    }
  }
  std::cout << out.dump(2) << std::endl;
  if (!md.empty()) {
    std::ofstream f(md);
    f << "# Table I: contact and normal distributions vs Monte Carlo\n\n"
      << "Generated by `bench_table1 " << N << " " << md << " " << T << " " << method
      << "` (libgrasp/bench/bench_table1.cpp).\n"
      << "GPIS: SE kernel, fixed sigma_f = 1, l = 2 grid cells; T = " << T << " line points; 3b ("
      << (method == "conditional" ? "conditional Monte Carlo on the low-rank factor" : "line-order separation of variables")
      << ") with 8 x 4096 lattice\n"
      << (method == "conditional"
              ? "points; normals: the exact bin probabilities of the conditional pass over (f, grad f) (first_contact_normals.h), 8 x " +
                    std::to_string(o.normal_points_per_shift) + " lattice points"
              : std::string("points; normals from the first-crossing moments (eq. 13 over the line-order pass)"))
      << ", 72 angle bins; N = " << N << " joint\n"
      << "Monte Carlo samples (seed 7). Contact bins: the T points plus a miss bin.\n"
      << "paper KL = 1/2 (KL(p||q) + KL(q||p)) over bins where both are non-zero (the authors' definition);\n"
      << "KL = KL(MC || analytic), plain; TV = total variation.\n\n"
      << "Paper's Table I (KL, their definition, 5000 samples): contact 0.14 / 0.08 / 0.02, normals 0.35 / 0.12 / 0.16\n"
      << "for marker / tape / loofa.\n\n"
      << "| object | line | P(miss) | 3b paper KL | 3b KL | 3b TV | 3a paper KL | 3a TV | normal paper KL | normal KL | normal TV |\n"
      << "|---|---|---|---|---|---|---|---|---|---|---|\n"
      << rows.str();
  }
  return 0;
}
