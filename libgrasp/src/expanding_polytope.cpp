// Expanding-polytope distance from an interior origin to a hull boundary (see the header): the
// dispatch on the dimension; the search is expanding_polytope_search.h.
#include "gpis/grasp/expanding_polytope.h"

#include <cmath>

#include "expanding_polytope_search.h"

namespace gpis::grasp {

std::optional<ExpandingPolytopeResult> expanding_polytope_min_offset(const Eigen::MatrixXd& points, double scale) {
  if (!points.allFinite() || !std::isfinite(scale) || scale < 0.0) return std::nullopt;
  if (scale == 0.0 && points.cols() > 0) scale = points.colwise().norm().maxCoeff();
  namespace detail = expanding_polytope_detail;
  switch (points.rows()) {
    case 3: return detail::run<3>(points, scale);
    case 4: return detail::run<4>(points, scale);
    case 5: return detail::run<5>(points, scale);
    case 6: return detail::run<6>(points, scale);
    default: return std::nullopt;
  }
}

}  // namespace gpis::grasp
