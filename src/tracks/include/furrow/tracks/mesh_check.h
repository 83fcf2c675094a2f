#pragma once
// Validity of a stitched mesh (MODEL.md 2.4), two ways.
//
// check_height_field: the check run on every tile before it is stored. It proves what the CGAL
// check proves, for meshes whose triangles all face up: (a) every triangle is strictly
// counter-clockwise seen from above (exact orientation), so none is degenerate; (b) every edge has
// one triangle on each side, or one on the inside of the border; (c) the border edges lie on the
// expected outer border and cover it exactly. Then the projection onto the xy-plane has degree 1
// everywhere inside the border (the degree equals the winding number of the border, 1, and every
// triangle counts +1), so it is one-to-one: no two triangles overlap or intersect, the mesh is
// watertight and covers the region exactly once. O(n log n); no CGAL.
//
// cgal_check: CGAL's own tests on a Surface_mesh (is_valid_polygon_mesh, no degenerate faces,
// PMP::does_self_intersect, one border loop with the expected projected area). Slower; in tests,
// `furrow stitch --check cgal` and whenever the cheap check and CGAL are compared.

#include <array>
#include <span>
#include <string>
#include <vector>

#include "furrow/terrain_db/result.h"
#include "furrow/tracks/stitch.h"

namespace furrow::tracks {

struct Segment2 {
  Point2 a, b;
};

// The border of a mesh: edges with a triangle on one side only, oriented with the mesh on their left.
std::vector<Segment2> border_edges(const TriMesh& mesh);

struct MeshReport {
  bool ok = false;
  std::string message;      // the first failure, one line
  double area_m2 = 0;       // projected area of all triangles
  std::size_t border_loops = 0;
  bool has_where = false;   // where the first failure is (a triangle's centroid, an edge's midpoint)
  double where_x = 0, where_y = 0;
};

MeshReport check_height_field(const TriMesh& mesh, std::span<const Segment2> expected_border);

// The CGAL check (in its own translation unit). expected_area_m2 < 0 skips the area comparison;
// expected_border_loops 0 skips counting the border's loops (a tile has one).
MeshReport cgal_check(const TriMesh& mesh, double expected_area_m2, std::size_t expected_border_loops = 0);

}  // namespace furrow::tracks
