// The expanding-polytope search in wrench dimension 5 (expanding_polytope_search.h).
#include "expanding_polytope_search.h"

namespace gpis::grasp::expanding_polytope_detail {
template std::optional<ExpandingPolytopeResult> run<5>(const Eigen::MatrixXd&, double);
}  // namespace gpis::grasp::expanding_polytope_detail
