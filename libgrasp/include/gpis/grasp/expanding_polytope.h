#pragma once
// Distance from an interior origin to the boundary of a convex hull, by an expanding-polytope
// search (the EPA of collision detection, van den Bergen 2001, in any dimension 3..6): the
// Ferrari–Canny quality of a force-closure grasp (eq. 16) without building the whole hull.
//
// The search keeps a simplicial polytope P_k ⊂ W = conv(points). It repeatedly takes the facet
// of P_k with the smallest offset and asks for W's support point in that facet's normal. If no
// point lies beyond the facet, its plane supports W and, with the origin inside P_k ⊂ W, the
// offset is the distance (d(0, ∂P_k) <= d(0, ∂W) <= offset). Otherwise the point is added
// (beneath-beyond: the facets it sees are removed, and the horizon ridges, those on exactly one
// seen facet, are joined to it). While the origin is still outside P_k the smallest offset is
// negative and the support point is beyond it, unless no point is on the far side of the
// origin either: then that normal separates the origin from the hull, and the search stops
// (a grasp not in force closure). So the first phase needs no separate simplex search.
//
// The result is certified before it is returned: every ridge lies on exactly two facets (a
// closed surface) and every vertex of P_k lies on the inner side of every facet (within
// 1e-11 of the point scale), so the facets are exactly the boundary of conv(vertices of P_k).
// Anything else (a flat set, a broken horizon under rounding, no interior origin) returns
// nullopt, and the caller falls back to a full hull (Qhull).
#include <optional>

#include <Eigen/Core>

namespace gpis::grasp {

struct ExpandingPolytopeResult {
  // d(0, ∂conv(points)) when the origin is inside (> 0), else <= 0; when origin_separated, the
  // offset of the facet whose normal separates (not the distance: see distance_to_hull).
  double min_offset = 0.0;
  bool origin_separated = false;  // a facet normal u with max_i <u, p_i> < 0 was found
  int points_added = 0;     // support points added to the starting simplex
  int facets_built = 0;     // facets created in total
  int facets_final = 0;     // facets of the certified polytope
};

// Columns of `points` are the wrenches; rows = dimension, 3..6. nullopt: not certified (see
// above), or a dimension outside 3..6. `scale` is the largest column norm of points when the
// caller has it (the quality divides the set by it, so passes 1); 0: computed here.
std::optional<ExpandingPolytopeResult> expanding_polytope_min_offset(const Eigen::MatrixXd& points,
                                                                     double scale = 0.0);

}  // namespace gpis::grasp
