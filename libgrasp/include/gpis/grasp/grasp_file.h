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
//
// Parallel-jaw form (3-D): instead of "contacts", a jaw axis and opening width,
//     "jaw": {"center": [x, y, z], "axis": [ax, ay, az], "width": w, "approach": 0.0}
// gives the two lines of action of the fingers closing along the axis from both sides: from
// center ∓ (w/2) u along ±u (u = axis / |axis|; a finger start outside the workspace is moved
// onto its boundary along the axis). "approach" (radians, optional) is the gripper's rotation
// about the axis; it does not change the lines (recorded for the gripper). A file giving both
// "contacts" and "jaw" is refused.
// Soft fingers (3-D): "torsion": gamma >= 0, or "patch_radius": a >= 0 with gamma = (2/3) tau a
// (grasp.h); not both. Without either, point contacts (gamma = 0).
// Every error is a gpis::Error "FILE: key: what is wrong": Usage (exit 2) for a negative
// torsion or patch radius, a jaw width <= 0 and a zero jaw axis; Input (exit 3) otherwise.
#include <optional>
#include <string>
#include <vector>

#include "gpis/grasp/line_of_action.h"

namespace gpis::grasp {

// A parallel-jaw gripper: axis through `center` along `axis`, fingers `width` apart.
struct ParallelJaw {
  Eigen::VectorXd center, axis;
  double width = 0.0;
  double approach = 0.0;  // rotation about the axis (radians); does not change the lines
};

struct GraspSpec {
  std::vector<LineOfAction> lines;  // one per contact (for a jaw: its two finger lines)
  double friction = 0.5;
  double torsion = 0.0;             // soft-finger gamma (grasp.h); 0: point contacts
  std::optional<ParallelJaw> jaw;   // set when the lines come from a jaw
  Workspace workspace;
  Eigen::Index points_per_line = 0;  // 0: not given
  int dim() const { return workspace.dim(); }
  // Throws Input ("source: key: ...") for < 2 lines, tau <= 0 or non-finite, a bad
  // workspace, a line whose start lies outside the workspace or that leaves it at once.
  void validate(const std::string& source = "grasp") const;
};

// The two finger lines of a jaw (see above), validated; Usage "source: jaw.width: ..." etc.
GraspSpec parallel_jaw_grasp(const Workspace& workspace, const ParallelJaw& jaw, double friction,
                             double torsion, const std::string& source = "grasp");

GraspSpec parse_grasp_json(const std::string& text, const std::string& source = "grasp");
GraspSpec read_grasp_file(const std::string& path);
std::string grasp_to_json(const GraspSpec& spec);  // the same schema, pretty-printed

}  // namespace gpis::grasp
