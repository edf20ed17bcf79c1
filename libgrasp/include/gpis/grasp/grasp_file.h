#pragma once
// A grasp file (JSON): the lines of action of m >= 2 contacts (Sec. V, Fig. 3), the friction
// coefficient tau and the workspace box R. Schema (docs in cmd_grasp's --help and docs/table2.md):
//   {
//     "friction": 0.5,                                   // tau > 0
//     "workspace": {"lower": [1, 1], "upper": [25, 25]}, // the box R; the lines start inside it
//     "points_per_line": 49,                             // optional T >= 2 (else the caller's default)
//     "contacts": [ {"start": [1, 13], "direction": [1, 0]},
//                   {"start": [25, 13], "direction": [-1, 0]} ]
//   }
// Every error is a gpis::Error (Input) "FILE: key: what is wrong".
#include <string>
#include <vector>

#include "gpis/grasp/line_of_action.h"

namespace gpis::grasp {

struct GraspSpec {
  std::vector<LineOfAction> lines;  // one per contact
  double friction = 0.5;
  Workspace workspace;
  Eigen::Index points_per_line = 0;  // 0: not given
  int dim() const { return workspace.dim(); }
  // Throws Input ("source: key: ...") for < 2 lines, tau <= 0 or non-finite, a bad
  // workspace, a line whose start lies outside the workspace or that leaves it at once.
  void validate(const std::string& source = "grasp") const;
};

GraspSpec parse_grasp_json(const std::string& text, const std::string& source = "grasp");
GraspSpec read_grasp_file(const std::string& path);
std::string grasp_to_json(const GraspSpec& spec);  // the same schema, pretty-printed

}  // namespace gpis::grasp
