#pragma once
// Polygon stitching of track patches into a terrain mesh (seed 3.4, MODEL.md 2.2 and 2.3).
//
// The terrain is any triangle mesh that is a height field over the xy-plane (a tile's grid, or
// a mesh read from a file). Patches are convex polygons (a patch quad, or its part inside one
// tile), each with the displacement field of its rut. The stitcher cuts the union of the patches
// out of the terrain triangles, re-triangulates what is left of each triangle so that it shares
// every seam vertex, and fills the union with a fine mesh whose heights are the terrain's plus the
// deepest displacement of the patches covering each vertex ("the deeper rut wins"). The seam has
// displacement 0, so the result is one watertight height-field mesh with the input's outer border.
//
// Robustness: xy coordinates are snapped to a lattice of at most 2^28 steps across the mesh
// (1 um on a 256 m tile); every topological decision (inside, outside, on an edge, the order
// of crossings along a segment) is made with exact integer arithmetic on lattice points, so
// degenerate contacts (a vertex on an edge, shared vertices, collinear edges, a quad laid again
// on itself) are decided, not guessed. Only the positions of crossing points are rounded.

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "furrow/terrain_db/result.h"
#include "furrow/mesh/mesh.h"
#include "furrow/tracks/patch.h"

namespace furrow::tracks {

// The mesh types and predicates (furrow/mesh/mesh.h), as the tracks module names them.
using mesh::float_rounded;
using mesh::grid_mesh;
using mesh::orient2d;
using mesh::TriMesh;
using mesh::Vec3;

struct Patch {
  std::vector<Point2> polygon;       // convex, counter-clockwise: the region cut out
  const PatchField* field = nullptr; // its displacement (nullptr: a flat cut, displacement 0)
};

// The most patch triangles a stitch may make (about 100 bytes each while it runs): finer
// resolutions over larger patches are refused before anything is built.
inline constexpr std::size_t kMaxPatchTriangles = 20'000'000;

struct StitchOptions {
  double max_edge_m = 0.05;      // the patch mesh's resolution: no patch edge longer
  bool clip_to_mesh = false;     // ignore the parts of patches outside the mesh instead of failing
  // What the mesh will be rounded to when it is written: 0 for 32-bit floats (assimp), else a grid
  // step [m] from (output_origin_x, output_origin_y) (the tracks layer, which stores that grid
  // and is exported and drawn as 32-bit floats relative to the same origin: both roundings are
  // applied). No triangle turns over when rounded so, and points closer than merge_distance_m (0:
  // four rounding steps) are one.
  double output_grid_m = 0;
  double output_origin_x = 0, output_origin_y = 0;
  double merge_distance_m = 0;
  // The box (x0, y0, x1, y1) [m] whose extent sets the lattice the points snap to (its step and
  // origin) and the default merge distance; none: the terrain mesh's bounding box. Given the box
  // of a larger mesh, a stitch of the part of it that the patches lie on (with the triangles
  // around them, in the larger mesh's order) makes the points and triangles the whole mesh's
  // stitch makes. It must hold every terrain vertex.
  std::optional<std::array<double, 4>> frame_m = std::nullopt;
};

struct StitchStats {
  std::uint64_t patches = 0;
  std::uint64_t triangles_in = 0;
  std::uint64_t triangles_cut = 0;        // terrain triangles that met a patch
  std::uint64_t triangles_removed = 0;    // terrain triangles wholly under patches
  std::uint64_t remainder_triangles = 0;  // what the cut triangles became outside the patches
  std::uint64_t patch_triangles = 0;
  std::uint64_t seam_vertices = 0;
  std::uint64_t crossings = 0;            // segment crossings computed
  std::uint64_t slivers_flipped = 0;      // near-incidences below float precision, flipped away
  std::uint64_t slivers_collapsed = 0;    // points within the merge distance on different segments, made one
  std::uint64_t triangulation_failures = 0;  // loops ear clipping could not finish (the check then fails)
};

struct StitchResult {
  TriMesh mesh;
  std::vector<std::uint8_t> is_patch;  // per output triangle: 1 inside the patches
  // The output's triangles [0, first_untouched) are new; the rest are the input triangles the
  // patches did not reach, in input order. cut_triangles: the input triangles replaced (sorted).
  std::size_t first_untouched = 0;
  std::vector<std::uint32_t> cut_triangles;
  std::vector<std::uint32_t> input_vertex;  // per output vertex: the input vertex, or UINT32_MAX for a new one
  StitchStats stats;
};

// Fails (kInvalidArgument) on a mesh that is not a height field, a patch that is not convex and
// counter-clockwise, or a patch outside the mesh (unless clip_to_mesh).
Result<StitchResult> stitch(const TriMesh& terrain, std::span<const Patch> patches, const StitchOptions& options = {});

// The seed's [Q, T, P] classification of one triangle against one quad: Q quad corners strictly
// inside the triangle, T triangle corners strictly inside the quad, P proper crossings of their
// edges; `adjacent` tells [2,0,4a] (the two quad corners inside are neighbours) from [2,0,4b].
// `degenerate` is set for contacts outside the seed's table: a corner on an edge, shared corners,
// collinear overlapping edges. Exact.
struct QtpCase {
  int q = 0, t = 0, p = 0;
  bool adjacent = false;
  bool degenerate = false;
  std::string name() const;  // "[2,0,4a]"
};
QtpCase classify(const std::array<Point2, 3>& triangle, const std::array<Point2, 4>& quad);

// The 20 cases of the seed's table, by name.
std::span<const char* const> seed_case_names();

}  // namespace furrow::tracks

namespace furrow::tracks {

// The seed's per-triangle step on its own, as its geometry shader does it (shaders/stitch.geom):
// one triangle against one quad in general position, the remainder outside the quad built by
// walking the two boundaries and ear-clipped from the start. Floating point, no exact
// predicates: the GL tests compare the shader with this, and this with stitch().
struct QuadCut {
  QtpCase qtp;
  std::vector<std::array<Vec3, 3>> remainder;  // counter-clockwise, heights on the triangle's plane
};
QuadCut cut_triangle_by_quad(const std::array<Vec3, 3>& triangle, const std::array<Point2, 4>& quad);

// Flips the triangles that rounding the positions to the output (options.output_grid_m and its
// origin, or 0: 32-bit floats, as assimp writes) would turn over, with a neighbour, as stitch()
// does for its own output; labels follow their triangles. Returns the flips made.
std::uint64_t repair_for_output(TriMesh& mesh, std::vector<std::uint8_t>& label, const StitchOptions& options);

}  // namespace furrow::tracks
