#pragma once
// The stitcher's internals (stitch.h is the interface), shared by its translation units:
//   stitch_arrangement.cpp  steps 1-4: snapping, contacts, segments, their points and pieces
//   stitch_triangulate.cpp  step 5: loops, ear clipping, Lawson flips, longest-edge refinement
//   stitch.cpp              steps 5-6 per triangle, heights, the run, stitch() and grid_mesh()
//   output_repair.cpp       sliver flips for rounded output (remove_slivers, repair_for_output)
//   classify.cpp            the seed's [Q,T,P] classification
// The stitcher (stitch.h). Outline:
//  1. Snap xy to the lattice; check the terrain (positive triangles, manifold edges) and the
//     patches (convex, counter-clockwise).
//  2. Find the terrain triangles that meet a patch (closed overlap, exact separating axes).
//  3. For every segment involved (edges of those triangles, patch edges) collect the points on
//     it: its ends, lattice points lying on it, proper crossings with other segments. A crossing
//     is one vertex for both segments; equal parameters along a segment are one point (three
//     segments through one point), merged with union-find. All decisions are exact.
//  4. Split each segment into pieces at its points and decide, per piece, whether the patches
//     cover its left and right sides (strictly inside a patch, or along a patch's own edge).
//     Patch-edge pieces with nothing on their right are the seam; duplicates (a patch laid twice,
//     an edge along a terrain edge) are kept once.
//  5. Per cut triangle: the pieces covered on its side and the seam pieces inside it bound the
//     patch region; the rest bound the remainder. Both become loops (with holes), bridged and
//     ear-clipped; the patch region is refined by longest-edge bisection to the patch resolution.
//  6. Heights: the terrain's (its plane, or along its edges) plus, inside the patches, the
//     combined displacement of the patches covering the vertex; 0 on the seam.


#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <numbers>
#include <numeric>
#include <string>
#include <unordered_map>
#include <utility>

#include "furrow/mesh/detail/edge_map.h"
#include "exact.h"
#include "furrow/tracks/stitch.h"


namespace furrow::tracks::detail {

using mesh::detail::EdgeMap;

using exact::i64;
using exact::LP;
using exact::Param;

constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();

inline std::uint64_t pair_key(std::uint32_t a, std::uint32_t b) {
  if (a > b) std::swap(a, b);
  return (std::uint64_t{a} << 32) | b;
}

inline constexpr auto combine = deeper_wins;

std::uint64_t remove_slivers(TriMesh& m, std::vector<std::uint8_t>& label, std::size_t check_upto, double min_height,
                             const StitchOptions& options);
std::uint64_t collapse_slivers(TriMesh& m, std::vector<std::uint8_t>& label, std::size_t& check_upto, double max_edge,
                               const std::vector<std::uint8_t>& fixed, const StitchOptions& options);

// What a coordinate becomes when the mesh is stored and then written (StitchOptions::output_grid_m):
// on the output grid from its origin, and that grid point relative to the origin as a 32-bit
// float (what an exporter or a renderer writes of a tile in its local frame); or, without a grid,
// a 32-bit float.
inline double round_output(double v, double origin, double grid) {
  if (grid > 0) return origin + float_rounded(std::round((v - origin) / grid) * grid);
  return float_rounded(v);
}

// Whether a triangle stays counter-clockwise as it is kept: on the output grid (the positions
// stored, as doubles: what a reader of the tracks layer computes with) and as the 32-bit floats
// of those (round_output).
inline bool rounded_ccw(double px, double py, double qx, double qy, double wx, double wy, const StitchOptions& o) {
  if (o.output_grid_m > 0) {
    auto gx = [&](double v) { return o.output_origin_x + std::round((v - o.output_origin_x) / o.output_grid_m) * o.output_grid_m; };
    auto gy = [&](double v) { return o.output_origin_y + std::round((v - o.output_origin_y) / o.output_grid_m) * o.output_grid_m; };
    if (orient2d(gx(px), gy(py), gx(qx), gy(qy), gx(wx), gy(wy)) <= 0) return false;
  }
  auto rx = [&](double v) { return round_output(v, o.output_origin_x, o.output_grid_m); };
  auto ry = [&](double v) { return round_output(v, o.output_origin_y, o.output_grid_m); };
  return orient2d(rx(px), ry(py), rx(qx), ry(qy), rx(wx), ry(wy)) > 0;
}

struct Event {
  Param t;
  std::uint32_t v;
};

struct Piece {
  std::uint32_t v0 = 0, v1 = 0;   // ends, in the segment's direction (final vertex ids)
  bool cover_left = false, cover_right = false;
  bool suppressed = false;        // a patch-edge piece drawn elsewhere (a duplicate, or along a terrain edge)
  bool on_terrain = false;
  std::uint32_t sub_begin = 0, sub_end = 0;  // subdivision vertices, in direction, in `subdiv_`
  bool subdivided = false;
};

struct Segment {
  LP a, b;
  std::uint32_t va = 0, vb = 0;   // vertex ids of the ends
  std::uint32_t line = 0;         // canonical supporting line
  std::uint32_t patch = kNone;    // owner patch (patch edges); kNone for terrain edges
  std::uint32_t edge = kNone;     // terrain edge index
  std::vector<Event> events;
  std::vector<Param> first, last;  // the points on the segment as clusters of events (merged), by parameter
  std::vector<Piece> pieces;       // piece k runs from cluster k to cluster k + 1
  bool built = false;
};

struct Vertex {
  double x = 0, y = 0;            // lattice units (local)
  double z = 0;
  bool has_z = false;
  bool seam = false;
  bool in_patch = false;
  double d = 0;
};

struct LineKey {
  i64 a, b, c;
  bool operator==(const LineKey&) const = default;
};
struct LineHash {
  std::size_t operator()(const LineKey& k) const {
    std::uint64_t h = static_cast<std::uint64_t>(k.a) * 0x9E3779B97F4A7C15ull;
    h ^= static_cast<std::uint64_t>(k.b) + 0x7F4A7C159E3779B9ull + (h << 6) + (h >> 2);
    h ^= static_cast<std::uint64_t>(k.c) + 0x94D049BB133111EBull + (h << 6) + (h >> 2);
    return static_cast<std::size_t>(h);
  }
};

class Stitcher {
 public:
  Stitcher(const TriMesh& terrain, std::span<const Patch> patches, const StitchOptions& options)
      : terrain_(terrain), patches_(patches), options_(options) {}

  Result<StitchResult> run();

 private:
  // --- setup
  Status snap();
  Status check_terrain();
  Status check_patches();
  void build_grid();
  Status find_contacts();
  // --- segments
  std::uint32_t line_of(LP a, LP b);
  std::uint32_t terrain_segment(std::uint32_t e);
  void build_segment(std::uint32_t s);
  // The patches that can meet a segment: those of the triangles beside a terrain edge, or those
  // meeting a patch edge's own patch. Sorted, unique.
  std::vector<std::uint32_t> candidate_patches(const Segment& seg) const;
  void add_point_events(Segment& seg, std::uint32_t sid, std::span<const std::uint32_t> lattice_vertices);
  std::uint32_t crossing_vertex(std::uint32_t s, std::uint32_t o, Param t_on_s);
  std::uint32_t find(std::uint32_t v);
  void unite(std::uint32_t a, std::uint32_t b);
  void split_pieces(std::uint32_t s);
  void subdivide(std::uint32_t s, std::uint32_t k);
  // --- per triangle
  Status check_size();  // what the resolution would make fits in memory; sets triangle_cap_
  void stitch_triangle(std::uint32_t t);
  void append_piece(std::uint32_t s, std::uint32_t k, bool forward, std::vector<std::pair<std::uint32_t, std::uint32_t>>& out);
  void triangulate_loops(const std::vector<std::pair<std::uint32_t, std::uint32_t>>& edges, std::vector<std::array<std::uint32_t, 3>>& out);
  void refine(std::vector<std::array<std::uint32_t, 3>>& tris);
  double plane_z(std::uint32_t t, double x, double y) const;
  // --- predicates on vertices (exact, with combinatorial collinearity)
  bool share_line(std::uint32_t a, std::uint32_t b, std::uint32_t c) const;
  int orient_v(std::uint32_t a, std::uint32_t b, std::uint32_t c) const;
  // Not a sliver: at least eps high, and still counter-clockwise as stored (rounded_ccw).
  bool well_shaped(std::uint32_t a, std::uint32_t b, std::uint32_t c) const;
  void tag(std::uint32_t v, std::uint32_t line);

  std::uint32_t new_vertex(double x, double y) {
    vertices_.push_back({x, y});
    parent_.push_back(static_cast<std::uint32_t>(vertices_.size() - 1));
    return static_cast<std::uint32_t>(vertices_.size() - 1);
  }
  Point2 world(const Vertex& v) const { return {origin_x_ + v.x * unit_, origin_y_ + v.y * unit_}; }

  const TriMesh& terrain_;
  std::span<const Patch> patches_;
  StitchOptions options_;
  StitchStats stats_;
  // Refinement stops past this many patch triangles (8 times check_size's estimate, at most
  // kMaxPatchTriangles), and run() refuses the stitch.
  std::size_t triangle_cap_ = kMaxPatchTriangles;
  bool grew_past_cap_ = false;

  double unit_ = 1, origin_x_ = 0, origin_y_ = 0;
  double h_ = 0;    // max edge, lattice units
  double eps_ = 0;  // points closer than this along a segment merge, lattice units
  std::uint32_t lattice_vertices_ = 0;  // ids below: terrain vertices and patch corners
  std::vector<LP> tv_;                                   // terrain vertices, lattice
  std::vector<std::vector<LP>> pv_;                      // patch polygons, lattice
  std::vector<std::vector<std::uint32_t>> pvid_;         // their vertex ids
  std::vector<std::array<std::uint32_t, 3>> tri_edge_;   // terrain triangle -> edge ids
  std::vector<std::array<std::uint32_t, 2>> edge_v_;     // edge -> (lo, hi) vertex
  std::vector<std::array<std::uint32_t, 2>> edge_t_;     // edge -> triangles (kNone if border)
  std::vector<std::uint32_t> edge_seg_;                  // edge -> segment id (kNone until used)
  std::vector<std::uint32_t> patch_seg_;                 // first segment of each patch
  std::vector<std::array<double, 4>> patch_box_;         // world bounding boxes of the patches' quads
  std::vector<Segment> segs_;
  std::vector<Vertex> vertices_;
  std::vector<std::uint32_t> parent_;
  std::vector<std::uint32_t> subdiv_;
  std::unordered_map<std::uint64_t, std::uint32_t> crossing_;
  std::unordered_map<LineKey, std::uint32_t, LineHash> lines_;
  std::vector<std::vector<std::uint32_t>> tags_;         // per vertex: supporting lines (sorted)
  // Contacts: per triangle, the patches that meet it; per patch, the triangles.
  std::vector<std::vector<std::uint32_t>> tri_patches_;
  std::vector<std::vector<std::uint32_t>> patch_tris_;
  std::vector<std::vector<std::uint32_t>> patch_patches_;
  std::vector<std::uint32_t> affected_;
  // Grid of terrain triangles (by bounding box) over the lattice.
  i64 cell_ = 1;
  std::int64_t gx_ = 1, gy_ = 1;
  std::vector<std::vector<std::uint32_t>> grid_;
  // Output
  std::vector<std::array<std::uint32_t, 3>> out_tris_;
  std::vector<std::uint8_t> out_patch_;
  std::vector<std::uint8_t> tri_done_;
};

}  // namespace furrow::tracks::detail
