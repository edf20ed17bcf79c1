// Table I report (paper Sec. VII): for the seed objects (../shared, when
// present) and the bundled 2-D analogues, lines of action from outside towards
// the object's centre (horizontal from the left edge, vertical from the top
// edge), a GPIS with fixed hyperparameters (SE, sigma_f = 1, l = 2 grid cells),
// 3b and its first-crossing normals, 3a, all against N joint Monte Carlo samples.
// Usage: bench_table1 [N=100000] [docs/table1.md] [T=100] [conditional|line] [normal points
// per shift, conditional only]; otherwise the library's defaults (LineDistributionOptions).
// JSON to stdout.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "gpis/grasp/divergence.h"
#include "gpis/grasp/line_distributions.h"
#include "gpis/grasp/normal_distribution.h"
#include "table1_objects.h"

using namespace gpis;

int main(int argc, char** argv) {
  const Eigen::Index N = argc > 1 ? std::atol(argv[1]) : 100000;
  const std::string md = argc > 2 ? argv[2] : "";
  const Eigen::Index T = argc > 3 ? std::atol(argv[3]) : 100;
  // 3b's estimator: line (line-order separation of variables) or conditional.
  const std::string method = argc > 4 ? argv[4] : "conditional";
  if (method != "line" && method != "conditional") {
    std::cerr << "bench_table1: method must be line or conditional (got '" << method << "')\n";
    return 2;
  }
  const grasp::Workspace w = bench::table1_workspace();
  const std::vector<bench::Table1Object> cases = bench::table1_objects();
  nlohmann::json out = nlohmann::json::array();
  std::ostringstream rows;
  grasp::LineDistributionOptions o;  // the library's defaults but for T, the method and the normals' points
  o.T = T;
  if (argc > 5) o.normal_points_per_shift = std::atol(argv[5]);
  o.contact.method = method == "conditional" ? grasp::ContactMethod::Conditional : grasp::ContactMethod::LineOrder;
  o.paper_formula = true;
  for (const auto& c : cases) {
    const gp::GaussianProcess g = bench::table1_fit(c.data);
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
      // Eq. 13 given f_k = 0 on the same line and bins (what gpis grasp used before session 26), and
      // the angle of each E[n] from the Monte Carlo normals' mean, in degrees.
      double tv13 = -1.0, angle = -1.0, angle13 = -1.0;
      if (v.has_normals && d.has_normal_parameters) {
        const grasp::NormalDistribution eq13 = grasp::marginal_normal_distribution(
            d.joint, d.contact.resolved_probability(), d.bins, grasp::GradientConditioning::OnZeroValue);
        tv13 = grasp::compare_distributions(eq13.probability, v.normal_histogram).total_variation;
        auto degrees = [&](const Eigen::VectorXd& m) {
          return std::acos(std::clamp(m.normalized().dot(v.normal_mean.normalized()), -1.0, 1.0)) * 180.0 / M_PI;
        };
        angle = degrees(d.normals.bin_mean.rowwise().sum());
        angle13 = degrees(eq13.bin_mean.rowwise().sum());
        r["normals"] = {{"paper_kl", v.normals.paper_kl}, {"kl_mc_to_analytic", num(v.normals.kl_qp)},
                        {"tv", v.normals.total_variation}, {"mean_angle_to_mc_degrees", angle},
                        {"eq13_f0_tv", tv13}, {"eq13_f0_mean_angle_to_mc_degrees", angle13}};
      }
      out.push_back(r);
      auto cell = [](double x, int digits) {
        char b[32];
        std::snprintf(b, sizeof b, "%.*f", digits, x);
        return x >= 0.0 ? std::string(b) : std::string("-");
      };
      char buf[640];
      std::snprintf(buf, sizeof buf, "| %s (%s) | %s | %.4f | %.4f | %.4f | %.4f | %.4f | %.4f | %s | %s | %s | %s | %s | %s |\n",
                    c.name.c_str(), c.source.c_str(), l.name, d.contact.p_miss, v.contact_exact.paper_kl,
                    v.contact_exact.kl_qp, v.contact_exact.total_variation, v.contact_paper.paper_kl,
                    v.contact_paper.total_variation,
                    v.has_normals ? std::to_string(v.normals.paper_kl).c_str() : "-",
                    v.has_normals ? std::to_string(v.normals.kl_qp).c_str() : "-",
                    v.has_normals ? std::to_string(v.normals.total_variation).c_str() : "-", cell(angle, 3).c_str(),
                    cell(tv13, 4).c_str(), cell(angle13, 2).c_str());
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
      << ") with the library's default budget (" << o.contact.shifts << " shifts, lattice points doubling from "
      << o.contact.points_per_shift << " until the standard errors imply TV <= " << o.contact.tv_tolerance
      << ", with the bivariate crossing probabilities as control variates);\n"
      << (method == "conditional"
              ? "normals: the conditional pass over f with the gradient given f integrated in closed form (first_contact_normals.h, "
                "the 2-D default), " +
                    std::to_string(o.contact.shifts) + " shifts, lattice points doubling from " +
                    std::to_string(o.normal_points_per_shift) + " until the standard errors imply TV <= " +
                    nlohmann::json(o.normal_tv_tolerance).dump()
              : std::string("normals from the first-crossing moments (eq. 13 over the line-order pass)"))
      << ", 72 angle bins; N = " << N << " joint\n"
      << "Monte Carlo samples (seed 7). Contact bins: the T points plus a miss bin.\n"
      << "paper KL = 1/2 (KL(p||q) + KL(q||p)) over bins where both are non-zero (the authors' definition);\n"
      << "KL = KL(MC || analytic), plain; TV = total variation. E[n] angle: degrees between the normals' mean\n"
      << "and the Monte Carlo normals' mean. Eq. 13 (f = 0): the normals as the mixture over 3b of grad f given\n"
      << "f_k = 0 alone, which gpis grasp and gpis rank used before session 26 (NormalModel::OnZeroValue).\n\n"
      << "Paper's Table I (KL, their definition, 5000 samples): contact 0.14 / 0.08 / 0.02, normals 0.35 / 0.12 / 0.16\n"
      << "for marker / tape / loofa.\n\n"
      << "| object | line | P(miss) | 3b paper KL | 3b KL | 3b TV | 3a paper KL | 3a TV | normal paper KL | normal KL | normal TV "
         "| E[n] angle | eq. 13 (f = 0) normal TV | its E[n] angle |\n"
      << "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
      << rows.str();
  }
  return 0;
}
