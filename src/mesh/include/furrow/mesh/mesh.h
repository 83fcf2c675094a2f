#pragma once
// Triangle meshes over the xy-plane, the exact predicates furrow decides them with, and their
// checks: the types every module that holds a mesh shares (the tracks layer's stitched tiles, the
// renderer's uploads, the exporters, ship hulls to come).
//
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
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "furrow/terrain_db/result.h"

namespace furrow::mesh {

struct Point2 {
  double x = 0, y = 0;  // [m], local frame (x east, y north)
};

struct Vec3 {
  double x = 0, y = 0, z = 0;
};

// v rounded to the nearest 32-bit float, as a double: what a file or a GPU buffer of floats holds.
// Through a volatile float, because Debian's g++ 12.2 drops the round trip
// static_cast<double>(static_cast<float>(a - b)) when its vectorizer packs such conversions (seen
// at -O2 and -O3 on loops over vertices), which made float-safety checks pass on doubles.
inline double float_rounded(double v) noexcept {
  volatile float f = static_cast<float>(v);
  return static_cast<double>(f);
}

// Where displacements of a surface overlap (tracks' patches, MODEL.md 2.3), "deeper wins":
// where any of them cuts down, the deepest cut; otherwise the highest rim. Commutative and
// associative, so the order does not matter. The one implementation of the rule (the stitcher,
// the refiner, the trail writer, tread points, the drop loop; tracks::deeper_wins is this).
constexpr double deeper_wins(double a, double b) noexcept { return (a < 0 || b < 0) ? (a < b ? a : b) : (a > b ? a : b); }

// Triangles counter-clockwise seen from above (+z).
struct TriMesh {
  std::vector<Vec3> vertices;
  std::vector<std::array<std::uint32_t, 3>> triangles;
};

// A regular grid of height samples as the usual two triangles per cell (split along the
// south-west to north-east diagonal, as the terrain database interpolates).
TriMesh grid_mesh(std::span<const float> heights, std::uint32_t nx, std::uint32_t ny, double spacing_x, double spacing_y,
                  double origin_x = 0, double origin_y = 0);

// Exact orientation of three points: +1 counter-clockwise, -1 clockwise, 0 collinear
// (Shewchuk's adaptive-precision idea: a floating-point filter, then exact expansions).
int orient2d(double ax, double ay, double bx, double by, double cx, double cy);

struct Segment2 {
  Point2 a, b;
};

// The border of a mesh: edges with a triangle on one side only, oriented with the mesh on their left.
std::vector<Segment2> border_edges(const TriMesh& mesh);
// border_edges(grid_mesh(..., nx, ny, spacing_x, spacing_y, origin_x, origin_y)) without building
// the grid: its 2 (nx - 1) + 2 (ny - 1) border edges, the same points (as grid_mesh computes
// them), counter-clockwise.
std::vector<Segment2> grid_border(std::uint32_t nx, std::uint32_t ny, double spacing_x, double spacing_y, double origin_x = 0, double origin_y = 0);

struct MeshReport {
  bool ok = false;
  std::string message;      // the first failure, one line
  double area_m2 = 0;       // projected area of all triangles
  std::size_t border_loops = 0;
  bool has_where = false;   // where the first failure is (a triangle's centroid, an edge's midpoint)
  double where_x = 0, where_y = 0;
};

MeshReport check_height_field(const TriMesh& mesh, std::span<const Segment2> expected_border);

// The same check of one set of triangles under several sets of positions (a tile's mesh as
// computed and as 32-bit floats in the tile's frame): the edges' topology, (b), is built once;
// (a) and (c) run for each set in turn. The report is the first failure; *failed_version says
// whose. Equal to checking each set alone, in order.
struct HeightFieldPositions {
  std::span<const Vec3> vertices;
  std::span<const Segment2> expected_border;
};
MeshReport check_height_field(std::span<const std::array<std::uint32_t, 3>> triangles, std::span<const HeightFieldPositions> versions,
                              std::size_t* failed_version = nullptr);

// The CGAL check (in its own translation unit). expected_area_m2 < 0 skips the area comparison;
// expected_border_loops 0 skips counting the border's loops (a tile has one).
MeshReport cgal_check(const TriMesh& mesh, double expected_area_m2, std::size_t expected_border_loops = 0);

}  // namespace furrow::mesh
