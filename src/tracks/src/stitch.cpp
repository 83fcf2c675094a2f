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

#include "edge_map.h"
#include "exact.h"
#include "furrow/tracks/stitch.h"

namespace furrow::tracks {
namespace {

using exact::i64;
using exact::LP;
using exact::Param;

constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();

std::uint64_t pair_key(std::uint32_t a, std::uint32_t b) {
  if (a > b) std::swap(a, b);
  return (std::uint64_t{a} << 32) | b;
}

// "Deeper wins" (MODEL.md 2.3): where any covering patch cuts down, the deepest cut; otherwise the
// highest rim. Commutative and associative, so the order of the patches does not matter.
double combine(double a, double b) { return (a < 0 || b < 0) ? std::min(a, b) : std::max(a, b); }

std::uint64_t remove_slivers(TriMesh& m, std::vector<std::uint8_t>& label, std::size_t check_upto, double min_height,
                             const StitchOptions& options);

// What a coordinate becomes when the mesh is written: on the output grid from its origin, or a
// 32-bit float (StitchOptions::output_grid_m).
double round_output(double v, double origin, double grid) {
  return grid > 0 ? origin + std::round((v - origin) / grid) * grid : static_cast<double>(static_cast<float>(v));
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
  void stitch_triangle(std::uint32_t t);
  void append_piece(std::uint32_t s, std::uint32_t k, bool forward, std::vector<std::pair<std::uint32_t, std::uint32_t>>& out);
  void triangulate_loops(const std::vector<std::pair<std::uint32_t, std::uint32_t>>& edges, std::vector<std::array<std::uint32_t, 3>>& out);
  void refine(std::vector<std::array<std::uint32_t, 3>>& tris);
  double plane_z(std::uint32_t t, double x, double y) const;
  // --- predicates on vertices (exact, with combinatorial collinearity)
  bool share_line(std::uint32_t a, std::uint32_t b, std::uint32_t c) const;
  int orient_v(std::uint32_t a, std::uint32_t b, std::uint32_t c) const;
  // Not a sliver: at least eps high, and still counter-clockwise with its corners as 32-bit floats.
  bool well_shaped(std::uint32_t a, std::uint32_t b, std::uint32_t c) const;
  double round_x(double x) const { return round_output(x, options_.output_origin_x, options_.output_grid_m); }
  double round_y(double y) const { return round_output(y, options_.output_origin_y, options_.output_grid_m); }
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

// --------------------------------------------------------------------------------------------
// setup

Status Stitcher::snap() {
  if (terrain_.vertices.empty() || terrain_.triangles.empty())
    return make_error(ErrorCode::kInvalidArgument, "terrain mesh is empty");
  double lo_x = std::numeric_limits<double>::infinity(), lo_y = lo_x, hi_x = -lo_x, hi_y = -lo_x;
  for (const Vec3& v : terrain_.vertices) {
    if (!std::isfinite(v.x) || !std::isfinite(v.y) || !std::isfinite(v.z))
      return make_error(ErrorCode::kInvalidArgument, "terrain mesh has a vertex that is not a finite number");
    lo_x = std::min(lo_x, v.x);
    lo_y = std::min(lo_y, v.y);
    hi_x = std::max(hi_x, v.x);
    hi_y = std::max(hi_y, v.y);
  }
  const double extent = std::max({hi_x - lo_x, hi_y - lo_y, 1e-6});
  // The largest power-of-two step that still puts the extent within 2^28 steps (with a margin).
  unit_ = std::exp2(std::ceil(std::log2(extent)) - (exact::kLatticeBits - 1));
  origin_x_ = std::floor(lo_x / unit_) * unit_;
  origin_y_ = std::floor(lo_y / unit_) * unit_;
  h_ = options_.max_edge_m / unit_;
  // Four 32-bit float steps of the extent (or of the output grid): what survives an export or a
  // quantised store.
  eps_ = options_.merge_distance_m > 0 ? options_.merge_distance_m / unit_
                                       : std::max(4.0, std::max(extent * std::exp2(-22), 4 * options_.output_grid_m) / unit_);
  if (!(options_.max_edge_m > 0) || !std::isfinite(h_))
    return make_error(ErrorCode::kInvalidArgument, "patch resolution must be a positive length");
  if (options_.max_edge_m < extent * 1e-6)
    return make_error(ErrorCode::kInvalidArgument, "patch resolution is absurdly fine for the mesh's extent");
  auto q = [&](double v, double o) { return static_cast<i64>(std::llround((v - o) / unit_)); };
  tv_.reserve(terrain_.vertices.size());
  vertices_.reserve(terrain_.vertices.size() + 1024);
  for (const Vec3& v : terrain_.vertices) {
    tv_.push_back({q(v.x, origin_x_), q(v.y, origin_y_)});
    const std::uint32_t id = new_vertex(static_cast<double>(tv_.back().x), static_cast<double>(tv_.back().y));
    vertices_[id].z = v.z;
    vertices_[id].has_z = true;
  }
  const i64 limit = i64{1} << exact::kLatticeBits;
  pv_.resize(patches_.size());
  patch_box_.resize(patches_.size());
  for (std::size_t p = 0; p < patches_.size(); ++p) {
    auto& bb = patch_box_[p];
    bb = {1e300, 1e300, -1e300, -1e300};
    if (patches_[p].field != nullptr)
      for (const Point2& c : patches_[p].field->quad.corners)
        bb = {std::min(bb[0], c.x), std::min(bb[1], c.y), std::max(bb[2], c.x), std::max(bb[3], c.y)};
    for (const Point2& c : patches_[p].polygon) {
      if (!std::isfinite(c.x) || !std::isfinite(c.y))
        return make_error(ErrorCode::kInvalidArgument, "patch " + std::to_string(p) + " has a corner that is not a finite number");
      const LP l{q(c.x, origin_x_), q(c.y, origin_y_)};
      if (l.x < -limit || l.y < -limit || l.x > 2 * limit || l.y > 2 * limit)
        return make_error(ErrorCode::kInvalidArgument, "patch " + std::to_string(p) + " is outside the mesh");
      if (pv_[p].empty() || !(pv_[p].back() == l)) pv_[p].push_back(l);
    }
    while (pv_[p].size() > 1 && pv_[p].front() == pv_[p].back()) pv_[p].pop_back();
  }
  return Status::Ok();
}

Status Stitcher::check_terrain() {
  const std::size_t nt = terrain_.triangles.size();
  tri_edge_.resize(nt);
  std::unordered_map<std::uint64_t, std::uint32_t> edge_of;
  edge_of.reserve(nt * 2);
  for (std::size_t t = 0; t < nt; ++t) {
    const auto& tri = terrain_.triangles[t];
    for (std::uint32_t v : tri)
      if (v >= tv_.size()) return make_error(ErrorCode::kInvalidArgument, "terrain triangle " + std::to_string(t) + " refers to a missing vertex");
    if (exact::orient(tv_[tri[0]], tv_[tri[1]], tv_[tri[2]]) <= 0)
      return make_error(ErrorCode::kInvalidArgument,
                        "terrain mesh is not a height field over the xy-plane: triangle " + std::to_string(t) +
                            " is clockwise or degenerate seen from above");
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t a = tri[static_cast<std::size_t>(k)], b = tri[static_cast<std::size_t>((k + 1) % 3)];
      const std::uint64_t key = pair_key(a, b);
      auto [it, fresh] = edge_of.try_emplace(key, static_cast<std::uint32_t>(edge_v_.size()));
      if (fresh) {
        edge_v_.push_back({std::min(a, b), std::max(a, b)});
        edge_t_.push_back({kNone, kNone});
      }
      auto& slots = edge_t_[it->second];
      // The triangle on the left of lo -> hi goes in slot 0, the one on its right in slot 1.
      const std::size_t side = a < b ? 0 : 1;
      if (slots[side] != kNone)
        return make_error(ErrorCode::kInvalidArgument,
                          "terrain mesh is not a height field over the xy-plane: an edge has two triangles on one side (overlap or inconsistent orientation)");
      slots[side] = static_cast<std::uint32_t>(t);
      tri_edge_[t][static_cast<std::size_t>(k)] = it->second;
    }
  }
  edge_seg_.assign(edge_v_.size(), kNone);
  // Degree-1 covering: every interior vertex's triangles turn once around it. Sum of the angles.
  std::vector<double> angle(tv_.size(), 0.0);
  std::vector<std::uint8_t> on_border(tv_.size(), 0);
  for (std::size_t e = 0; e < edge_v_.size(); ++e)
    if (edge_t_[e][0] == kNone || edge_t_[e][1] == kNone) on_border[edge_v_[e][0]] = on_border[edge_v_[e][1]] = 1;
  for (const auto& tri : terrain_.triangles)
    for (int k = 0; k < 3; ++k) {
      const LP o = tv_[tri[static_cast<std::size_t>(k)]], a = tv_[tri[static_cast<std::size_t>((k + 1) % 3)]],
               b = tv_[tri[static_cast<std::size_t>((k + 2) % 3)]];
      const double ax = static_cast<double>(a.x - o.x), ay = static_cast<double>(a.y - o.y), bx = static_cast<double>(b.x - o.x),
                   by = static_cast<double>(b.y - o.y);
      angle[tri[static_cast<std::size_t>(k)]] += std::atan2(ax * by - ay * bx, ax * bx + ay * by);
    }
  for (std::size_t v = 0; v < tv_.size(); ++v)
    if (!on_border[v] && angle[v] > 0 && std::abs(angle[v] - 2 * std::numbers::pi) > 1.0)
      return make_error(ErrorCode::kInvalidArgument, "terrain mesh is not a height field over the xy-plane: it folds over itself at vertex " + std::to_string(v));
  return Status::Ok();
}

Status Stitcher::check_patches() {
  for (std::size_t p = 0; p < pv_.size(); ++p) {
    const auto& poly = pv_[p];
    const std::string name = "patch " + std::to_string(p);
    if (poly.size() < 3) return make_error(ErrorCode::kInvalidArgument, name + " has fewer than three distinct corners");
    const std::size_t n = poly.size();
    for (std::size_t k = 0; k < n; ++k) {
      const i64 o = exact::orient(poly[k], poly[(k + 1) % n], poly[(k + 2) % n]);
      if (o < 0) return make_error(ErrorCode::kInvalidArgument, name + " is not convex and counter-clockwise seen from above");
      if (o == 0) return make_error(ErrorCode::kInvalidArgument, name + " has three corners on a line (degenerate)");
    }
    // Convex and counter-clockwise at every corner, and it turns once (no star polygons).
    double turn = 0;
    for (std::size_t k = 0; k < n; ++k) {
      const LP a = poly[k], b = poly[(k + 1) % n], c = poly[(k + 2) % n];
      turn += std::atan2(static_cast<double>(exact::orient(a, b, c)), static_cast<double>(exact::dot(b, c, a)) * -1.0);
    }
    if (std::abs(turn - 2 * std::numbers::pi) > 1e-6) return make_error(ErrorCode::kInvalidArgument, name + " is not convex (it winds more than once)");
  }
  return Status::Ok();
}

void Stitcher::build_grid() {
  i64 hx = 0, hy = 0;
  for (const LP& p : tv_) {
    hx = std::max(hx, p.x);
    hy = std::max(hy, p.y);
  }
  const double cells = std::max<double>(1.0, static_cast<double>(terrain_.triangles.size()) / 2.0);
  cell_ = std::max<i64>(1, static_cast<i64>(std::sqrt(static_cast<double>(std::max<i64>(hx, 1)) * static_cast<double>(std::max<i64>(hy, 1)) / cells) * 2));
  gx_ = hx / cell_ + 1;
  gy_ = hy / cell_ + 1;
  grid_.assign(static_cast<std::size_t>(gx_ * gy_), {});
  for (std::size_t t = 0; t < terrain_.triangles.size(); ++t) {
    const auto& tri = terrain_.triangles[t];
    i64 x0 = tv_[tri[0]].x, x1 = x0, y0 = tv_[tri[0]].y, y1 = y0;
    for (std::uint32_t v : tri) {
      x0 = std::min(x0, tv_[v].x), x1 = std::max(x1, tv_[v].x);
      y0 = std::min(y0, tv_[v].y), y1 = std::max(y1, tv_[v].y);
    }
    for (i64 cy = std::max<i64>(0, y0 / cell_); cy <= std::min(gy_ - 1, y1 / cell_); ++cy)
      for (i64 cx = std::max<i64>(0, x0 / cell_); cx <= std::min(gx_ - 1, x1 / cell_); ++cx)
        grid_[static_cast<std::size_t>(cy * gx_ + cx)].push_back(static_cast<std::uint32_t>(t));
  }
}

// Closed convex polygons a and b meet (touching counts) unless an edge of one has all of the
// other strictly outside.
bool convex_meet(std::span<const LP> a, std::span<const LP> b) {
  auto separates = [](std::span<const LP> p, std::span<const LP> q) {
    for (std::size_t k = 0; k < p.size(); ++k) {
      const LP u = p[k], v = p[(k + 1) % p.size()];
      bool all_out = true;
      for (const LP& w : q)
        if (exact::orient(u, v, w) >= 0) {
          all_out = false;
          break;
        }
      if (all_out) return true;
    }
    return false;
  };
  return !separates(a, b) && !separates(b, a);
}

Status Stitcher::find_contacts() {
  tri_patches_.assign(terrain_.triangles.size(), {});
  patch_tris_.assign(pv_.size(), {});
  patch_patches_.assign(pv_.size(), {});
  std::vector<std::uint32_t> mark(terrain_.triangles.size(), kNone);
  for (std::uint32_t p = 0; p < pv_.size(); ++p) {
    const auto& poly = pv_[p];
    i64 x0 = poly[0].x, x1 = x0, y0 = poly[0].y, y1 = y0;
    for (const LP& c : poly) x0 = std::min(x0, c.x), x1 = std::max(x1, c.x), y0 = std::min(y0, c.y), y1 = std::max(y1, c.y);
    for (i64 cy = std::max<i64>(0, y0 / cell_); cy <= std::min(gy_ - 1, y1 / cell_); ++cy)
      for (i64 cx = std::max<i64>(0, x0 / cell_); cx <= std::min(gx_ - 1, x1 / cell_); ++cx)
        for (std::uint32_t t : grid_[static_cast<std::size_t>(cy * gx_ + cx)]) {
          if (mark[t] == p) continue;
          mark[t] = p;
          const auto& tri = terrain_.triangles[t];
          const LP tl[3] = {tv_[tri[0]], tv_[tri[1]], tv_[tri[2]]};
          if (!convex_meet(tl, poly)) continue;
          tri_patches_[t].push_back(p);
          patch_tris_[p].push_back(t);
        }
    if (patch_tris_[p].empty()) {
      if (options_.clip_to_mesh) continue;
      return make_error(ErrorCode::kInvalidArgument, "patch " + std::to_string(p) + " is outside the mesh");
    }
    if (!options_.clip_to_mesh) {
      // Every corner inside (or on) a triangle, and no patch edge crossing the mesh's border.
      for (const LP& c : poly) {
        bool inside = false;
        for (std::uint32_t t : patch_tris_[p]) {
          const auto& tri = terrain_.triangles[t];
          if (exact::orient(tv_[tri[0]], tv_[tri[1]], c) >= 0 && exact::orient(tv_[tri[1]], tv_[tri[2]], c) >= 0 &&
              exact::orient(tv_[tri[2]], tv_[tri[0]], c) >= 0) {
            inside = true;
            break;
          }
        }
        if (!inside) return make_error(ErrorCode::kInvalidArgument, "patch " + std::to_string(p) + " is outside the mesh (a corner is off it)");
      }
      for (std::uint32_t t : patch_tris_[p])
        for (std::uint32_t e : tri_edge_[t]) {
          if (edge_t_[e][0] != kNone && edge_t_[e][1] != kNone) continue;
          const LP a = tv_[edge_v_[e][0]], b = tv_[edge_v_[e][1]];
          for (std::size_t k = 0; k < poly.size(); ++k) {
            const LP c = poly[k], d = poly[(k + 1) % poly.size()];
            const i64 o1 = exact::orient(a, b, c), o2 = exact::orient(a, b, d), o3 = exact::orient(c, d, a), o4 = exact::orient(c, d, b);
            if (((o1 > 0 && o2 < 0) || (o1 < 0 && o2 > 0)) && ((o3 > 0 && o4 < 0) || (o3 < 0 && o4 > 0)))
              return make_error(ErrorCode::kInvalidArgument, "patch " + std::to_string(p) + " is outside the mesh (it crosses the border)");
          }
        }
    }
  }
  // Patches that meet each other (through a shared triangle, since both lie on the mesh).
  std::vector<std::uint32_t> pmark(pv_.size(), kNone);
  for (std::uint32_t p = 0; p < pv_.size(); ++p)
    for (std::uint32_t t : patch_tris_[p])
      for (std::uint32_t o : tri_patches_[t])
        if (o != p && pmark[o] != p) {
          pmark[o] = p;
          if (convex_meet(pv_[p], pv_[o])) patch_patches_[p].push_back(o);
        }
  for (std::uint32_t t = 0; t < tri_patches_.size(); ++t)
    if (!tri_patches_[t].empty()) affected_.push_back(t);
  // Patch corners: a corner on a terrain vertex is that vertex.
  pvid_.resize(pv_.size());
  std::unordered_map<std::uint64_t, std::uint32_t> corner_id;
  for (std::uint32_t p = 0; p < pv_.size(); ++p) {
    for (const LP& c : pv_[p]) {
      std::uint32_t id = kNone;
      for (std::uint32_t t : patch_tris_[p]) {
        for (std::uint32_t v : terrain_.triangles[t])
          if (tv_[v] == c) id = v;
        if (id != kNone) break;
      }
      if (id == kNone) {
        const std::uint64_t key = (static_cast<std::uint64_t>(c.x) << 32) ^ static_cast<std::uint64_t>(c.y & 0xFFFFFFFF);
        auto [it, fresh] = corner_id.try_emplace(key, 0);
        if (fresh) it->second = new_vertex(static_cast<double>(c.x), static_cast<double>(c.y));
        id = it->second;
      }
      pvid_[p].push_back(id);
    }
  }
  lattice_vertices_ = static_cast<std::uint32_t>(vertices_.size());
  return Status::Ok();
}

// --------------------------------------------------------------------------------------------
// segments

std::uint32_t Stitcher::line_of(LP p, LP q) {
  i64 a = q.y - p.y, b = p.x - q.x;
  const i64 g = std::gcd(a < 0 ? -a : a, b < 0 ? -b : b);
  a /= g, b /= g;
  if (a < 0 || (a == 0 && b < 0)) a = -a, b = -b;
  const i64 c = -(a * p.x + b * p.y);
  auto [it, fresh] = lines_.try_emplace(LineKey{a, b, c}, static_cast<std::uint32_t>(lines_.size()));
  return it->second;
}

std::uint32_t Stitcher::terrain_segment(std::uint32_t e) {
  if (edge_seg_[e] != kNone) return edge_seg_[e];
  Segment s;
  s.va = edge_v_[e][0];
  s.vb = edge_v_[e][1];
  s.a = tv_[s.va];
  s.b = tv_[s.vb];
  s.edge = e;
  s.line = line_of(s.a, s.b);
  segs_.push_back(std::move(s));
  edge_seg_[e] = static_cast<std::uint32_t>(segs_.size() - 1);
  return edge_seg_[e];
}

std::uint32_t Stitcher::find(std::uint32_t v) {
  while (parent_[v] != v) {
    parent_[v] = parent_[parent_[v]];
    v = parent_[v];
  }
  return v;
}
void Stitcher::unite(std::uint32_t a, std::uint32_t b) {
  a = find(a), b = find(b);
  if (a == b) return;
  // The representative: a lattice point (terrain vertex, patch corner) over a point on a terrain
  // edge over any other, then the older; so merged points stay on the terrain's lines.
  auto rank = [&](std::uint32_t v) { return v < lattice_vertices_ ? 0 : (vertices_[v].has_z ? 1 : 2); };
  if (rank(b) < rank(a) || (rank(b) == rank(a) && b < a)) std::swap(a, b);
  parent_[b] = a;
  Vertex &keep = vertices_[a], &gone = vertices_[b];
  if (!keep.has_z && gone.has_z) keep.z = gone.z, keep.has_z = true;
}

void Stitcher::tag(std::uint32_t v, std::uint32_t line) {
  if (tags_.size() <= v) tags_.resize(vertices_.size());
  auto& t = tags_[v];
  auto it = std::lower_bound(t.begin(), t.end(), line);
  if (it == t.end() || *it != line) t.insert(it, line);
}

std::uint32_t Stitcher::crossing_vertex(std::uint32_t s, std::uint32_t o, Param t) {
  const std::uint64_t key = pair_key(s, o);
  auto [it, fresh] = crossing_.try_emplace(key, 0);
  if (!fresh) return it->second;
  const Segment& seg = segs_[s];
  const double f = t.value();
  const std::uint32_t v = new_vertex(static_cast<double>(seg.a.x) + f * static_cast<double>(seg.b.x - seg.a.x),
                                     static_cast<double>(seg.a.y) + f * static_cast<double>(seg.b.y - seg.a.y));
  it->second = v;
  ++stats_.crossings;
  // Heights along a terrain edge are interpolated along it, so both triangles agree.
  const Segment* te = seg.edge != kNone ? &seg : (segs_[o].edge != kNone ? &segs_[o] : nullptr);
  if (te != nullptr) {
    const double g = te == &seg ? f : -1.0;
    double tt = g;
    if (g < 0) {
      // The parameter along the other (terrain) segment: recompute it exactly there.
      const Segment& e = *te;
      const i64 na = exact::orient(seg.a, seg.b, e.a), nb = exact::orient(seg.a, seg.b, e.b);
      tt = exact::make_param(na, na - nb).value();
    }
    vertices_[v].z = vertices_[te->va].z + tt * (vertices_[te->vb].z - vertices_[te->va].z);
    vertices_[v].has_z = true;
  }
  return v;
}

// Lattice vertices lying strictly inside the segment become events on it.
void Stitcher::add_point_events(Segment& seg, std::uint32_t /*sid*/, std::span<const std::uint32_t> ids) {
  const i64 len2 = exact::dot(seg.a, seg.b, seg.b);
  for (std::uint32_t id : ids) {
    const LP p{static_cast<i64>(vertices_[id].x), static_cast<i64>(vertices_[id].y)};
    if (exact::orient(seg.a, seg.b, p) != 0) continue;
    const i64 d = exact::dot(seg.a, seg.b, p);
    if (d <= 0 || d >= len2) continue;
    seg.events.push_back({exact::make_param(d, len2), id});
    if (seg.edge != kNone && !vertices_[id].has_z) {
      const double f = static_cast<double>(d) / static_cast<double>(len2);
      vertices_[id].z = vertices_[seg.va].z + f * (vertices_[seg.vb].z - vertices_[seg.va].z);
      vertices_[id].has_z = true;
    }
  }
}

std::vector<std::uint32_t> Stitcher::candidate_patches(const Segment& seg) const {
  std::vector<std::uint32_t> cand;
  if (seg.edge != kNone) {
    for (std::uint32_t t : edge_t_[seg.edge])
      if (t != kNone) cand.insert(cand.end(), tri_patches_[t].begin(), tri_patches_[t].end());
  } else {
    cand = patch_patches_[seg.patch];
  }
  std::sort(cand.begin(), cand.end());
  cand.erase(std::unique(cand.begin(), cand.end()), cand.end());
  return cand;
}

void Stitcher::build_segment(std::uint32_t s) {
  if (segs_[s].built) return;
  segs_[s].built = true;
  segs_[s].events.push_back({{0, 1}, segs_[s].va});
  segs_[s].events.push_back({{1, 1}, segs_[s].vb});
  const Segment seg{segs_[s].a, segs_[s].b, segs_[s].va, segs_[s].vb, segs_[s].line, segs_[s].patch, segs_[s].edge, {}, {}, {}, {}, true};
  // The other segments and lattice points near this one.
  std::vector<std::uint32_t> others, points;
  const std::vector<std::uint32_t> cand_patches = candidate_patches(seg);
  if (seg.edge == kNone) {
    // Terrain edges of the triangles this patch meets.
    for (std::uint32_t t : patch_tris_[seg.patch])
      for (std::uint32_t e : tri_edge_[t]) others.push_back(terrain_segment(e));
    for (std::uint32_t t : patch_tris_[seg.patch])
      for (std::uint32_t v : terrain_.triangles[t]) points.push_back(v);
  }
  for (std::uint32_t p : cand_patches) {
    if (p == seg.patch) continue;
    for (std::size_t k = 0; k < pv_[p].size(); ++k) others.push_back(patch_seg_[p] + static_cast<std::uint32_t>(k));
    for (std::uint32_t id : pvid_[p]) points.push_back(id);
  }
  std::sort(others.begin(), others.end());
  others.erase(std::unique(others.begin(), others.end()), others.end());
  std::sort(points.begin(), points.end());
  points.erase(std::unique(points.begin(), points.end()), points.end());
  Segment& me = segs_[s];  // terrain_segment() above may have grown segs_
  add_point_events(me, s, points);
  for (std::uint32_t o : others) {
    if (o == s) continue;
    const Segment& ot = segs_[o];
    const i64 o1 = exact::orient(me.a, me.b, ot.a), o2 = exact::orient(me.a, me.b, ot.b);
    const i64 o3 = exact::orient(ot.a, ot.b, me.a), o4 = exact::orient(ot.a, ot.b, me.b);
    if (((o1 > 0 && o2 < 0) || (o1 < 0 && o2 > 0)) && ((o3 > 0 && o4 < 0) || (o3 < 0 && o4 > 0))) {
      const Param t = exact::make_param(o3, o3 - o4);
      me.events.push_back({t, crossing_vertex(s, o, t)});
    }
  }
  std::sort(me.events.begin(), me.events.end(), [](const Event& x, const Event& y) { return exact::less(x.t, y.t); });
  for (std::size_t k = 1; k < me.events.size(); ++k)
    if (exact::compare(me.events[k - 1].t, me.events[k].t) == 0) unite(me.events[k - 1].v, me.events[k].v);
}

// After every segment's events are in: pieces with their covers.
void Stitcher::split_pieces(std::uint32_t s) {
  Segment& seg = segs_[s];
  std::vector<std::uint32_t> ids;
  for (const Event& e : seg.events) {
    const std::uint32_t v = find(e.v);
    if (!ids.empty() && (v == ids.back() || exact::compare(seg.last.back(), e.t) == 0)) {
      seg.last.back() = e.t;
      continue;
    }
    seg.first.push_back(e.t);
    seg.last.push_back(e.t);
    ids.push_back(v);
  }
  for (std::uint32_t v : ids) tag(v, seg.line);
  const std::size_t n = ids.size() - 1;
  seg.pieces.assign(n, {});
  for (std::size_t k = 0; k < n; ++k) {
    seg.pieces[k].v0 = ids[k];
    seg.pieces[k].v1 = ids[k + 1];
  }
  if (seg.patch != kNone)
    for (auto& pc : seg.pieces) pc.cover_left = true;
  auto mark = [&](Param lo, Param hi, auto&& f) {
    for (std::size_t k = 0; k < n; ++k)
      if (exact::compare(lo, seg.last[k]) <= 0 && exact::compare(seg.first[k + 1], hi) <= 0) f(seg.pieces[k]);
  };
  const i64 len2 = exact::dot(seg.a, seg.b, seg.b);
  auto project = [&](LP p) { return exact::make_param(exact::dot(seg.a, seg.b, p), len2); };
  auto overlap = [&](LP c, LP d, Param& lo, Param& hi) {
    Param pc = project(c), pd = project(d);
    if (exact::less(pd, pc)) std::swap(pc, pd);
    lo = exact::less(pc, Param{0, 1}) ? Param{0, 1} : pc;
    hi = exact::less(Param{1, 1}, pd) ? Param{1, 1} : pd;
    return exact::less(lo, hi);
  };
  for (std::uint32_t p : candidate_patches(seg)) {
    if (p == seg.patch) continue;
    const auto& poly = pv_[p];
    Param lo{0, 1}, hi{1, 1};
    bool empty = false;
    for (std::size_t k = 0; k < poly.size() && !empty; ++k) {
      const LP c = poly[k], d = poly[(k + 1) % poly.size()];
      const i64 fa = exact::orient(c, d, seg.a), fb = exact::orient(c, d, seg.b);
      if (fa == 0 && fb == 0) {
        // Along this patch edge: the patch covers the side of the segment it lies on.
        Param olo, ohi;
        if (overlap(c, d, olo, ohi)) {
          const bool same_dir = exact::dot(seg.a, seg.b, LP{seg.a.x + d.x - c.x, seg.a.y + d.y - c.y}) > 0;
          mark(olo, ohi, [&](Piece& pc) {
            if (same_dir) {
              pc.cover_left = true;
              if (seg.patch != kNone && p < seg.patch) pc.suppressed = true;  // the same seam, drawn by the older patch
            } else {
              pc.cover_right = true;
            }
          });
        }
        empty = true;
      } else if (fa <= 0 && fb <= 0) {
        empty = true;
      } else if (fa > 0 && fb <= 0) {
        const Param u = exact::make_param(fa, fa - fb);
        if (exact::less(u, hi)) hi = u;
      } else if (fa <= 0 && fb > 0) {
        const Param u = exact::make_param(-fa, fb - fa);
        if (exact::less(lo, u)) lo = u;
      }
    }
    if (!empty && exact::less(lo, hi))
      mark(lo, hi, [](Piece& pc) { pc.cover_left = pc.cover_right = true; });
  }
  if (seg.patch != kNone) {
    // Pieces along a terrain edge are that edge's business.
    for (std::uint32_t t : patch_tris_[seg.patch])
      for (std::uint32_t e : tri_edge_[t]) {
        const LP a = tv_[edge_v_[e][0]], b = tv_[edge_v_[e][1]];
        if (exact::orient(seg.a, seg.b, a) != 0 || exact::orient(seg.a, seg.b, b) != 0) continue;
        Param olo, ohi;
        if (overlap(a, b, olo, ohi)) mark(olo, ohi, [](Piece& pc) { pc.on_terrain = true; });
      }
  }
  // Seam flags: the ends of pieces with the patches on one side only.
  for (auto& pc : seg.pieces) {
    const bool seam = seg.patch != kNone ? (!pc.cover_right && !pc.suppressed && !pc.on_terrain) : (pc.cover_left != pc.cover_right);
    if (seam) vertices_[pc.v0].seam = vertices_[pc.v1].seam = true;
  }
}

// Splits a piece in the patches into parts no longer than the patch resolution; the new vertices
// lie on the piece (tagged with its line) and are shared by both sides.
void Stitcher::subdivide(std::uint32_t s, std::uint32_t k) {
  Piece& pc = segs_[s].pieces[k];
  if (pc.subdivided) return;
  pc.subdivided = true;
  const Vertex a = vertices_[pc.v0], b = vertices_[pc.v1];
  const double len = std::hypot(b.x - a.x, b.y - a.y);
  const auto n = static_cast<std::uint32_t>(std::min(1e6, std::ceil(len / h_ - 1e-9)));
  pc.sub_begin = static_cast<std::uint32_t>(subdiv_.size());
  const bool seam = segs_[s].patch != kNone ? true : (pc.cover_left != pc.cover_right);
  const bool terrain_edge = segs_[s].edge != kNone;
  const std::uint32_t line = segs_[s].line;
  for (std::uint32_t i = 1; i < n; ++i) {
    const double f = static_cast<double>(i) / n;
    const std::uint32_t v = new_vertex(a.x + f * (b.x - a.x), a.y + f * (b.y - a.y));
    Vertex& nv = vertices_[v];
    nv.seam = seam;
    if (terrain_edge) {
      nv.z = a.z + f * (b.z - a.z);
      nv.has_z = true;
    }
    tag(v, line);
    subdiv_.push_back(v);
  }
  segs_[s].pieces[k].sub_end = static_cast<std::uint32_t>(subdiv_.size());
}

// --------------------------------------------------------------------------------------------
// predicates on vertices

bool Stitcher::share_line(std::uint32_t a, std::uint32_t b, std::uint32_t c) const {
  if (a >= tags_.size() || b >= tags_.size() || c >= tags_.size()) return false;
  const auto &ta = tags_[a], &tb = tags_[b], &tc = tags_[c];
  for (std::uint32_t l : ta)
    if (std::binary_search(tb.begin(), tb.end(), l) && std::binary_search(tc.begin(), tc.end(), l)) return true;
  return false;
}

int Stitcher::orient_v(std::uint32_t a, std::uint32_t b, std::uint32_t c) const {
  if (a == b || b == c || a == c) return 0;
  if (share_line(a, b, c)) return 0;
  const Vertex &p = vertices_[a], &q = vertices_[b], &r = vertices_[c];
  const int o = orient2d(p.x, p.y, q.x, q.y, r.x, r.y);
  // Within eps of a line counts as on it: a corner of 179.99 degrees (two patch edges that
  // nearly continue each other) is straight for ear clipping, so no cap thinner than the
  // precision the mesh is stored in is ever made.
  const double area2 = std::abs((q.x - p.x) * (r.y - p.y) - (q.y - p.y) * (r.x - p.x));
  const double l2 = std::max({(q.x - p.x) * (q.x - p.x) + (q.y - p.y) * (q.y - p.y), (r.x - q.x) * (r.x - q.x) + (r.y - q.y) * (r.y - q.y),
                              (p.x - r.x) * (p.x - r.x) + (p.y - r.y) * (p.y - r.y)});
  if (area2 * area2 < eps_ * eps_ * l2 * 0.25) return 0;
  return o;
}

bool Stitcher::well_shaped(std::uint32_t a, std::uint32_t b, std::uint32_t c) const {
  const Vertex &p = vertices_[a], &q = vertices_[b], &w = vertices_[c];
  const double area2 = (q.x - p.x) * (w.y - p.y) - (q.y - p.y) * (w.x - p.x);
  const double l = std::max({std::hypot(q.x - p.x, q.y - p.y), std::hypot(w.x - q.x, w.y - q.y), std::hypot(p.x - w.x, p.y - w.y)});
  if (!(area2 >= eps_ * l)) return false;
  const Point2 wp = world(p), wq = world(q), ww = world(w);
  return orient2d(round_x(wp.x), round_y(wp.y), round_x(wq.x), round_y(wq.y), round_x(ww.x), round_y(ww.y)) > 0;
}

double Stitcher::plane_z(std::uint32_t t, double x, double y) const {
  const auto& tri = terrain_.triangles[t];
  const Vertex &a = vertices_[tri[0]], &b = vertices_[tri[1]], &c = vertices_[tri[2]];
  const double det = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
  const double l1 = ((x - a.x) * (c.y - a.y) - (y - a.y) * (c.x - a.x)) / det;
  const double l2 = ((b.x - a.x) * (y - a.y) - (b.y - a.y) * (x - a.x)) / det;
  return a.z + l1 * (b.z - a.z) + l2 * (c.z - a.z);
}

// --------------------------------------------------------------------------------------------
// loops and triangulation

void Stitcher::append_piece(std::uint32_t s, std::uint32_t k, bool forward, std::vector<std::pair<std::uint32_t, std::uint32_t>>& out) {
  const Piece& pc = segs_[s].pieces[k];
  std::vector<std::uint32_t> chain;
  chain.push_back(pc.v0);
  for (std::uint32_t i = pc.sub_begin; i < pc.sub_end; ++i) chain.push_back(subdiv_[i]);
  chain.push_back(pc.v1);
  if (!forward) std::reverse(chain.begin(), chain.end());
  for (std::size_t i = 0; i + 1 < chain.size(); ++i)
    if (chain[i] != chain[i + 1]) out.emplace_back(chain[i], chain[i + 1]);
}

namespace {

double loop_area(const std::vector<Vertex>& vs, const std::vector<std::uint32_t>& loop) {
  double a = 0;
  for (std::size_t i = 0; i < loop.size(); ++i) {
    const Vertex &p = vs[loop[i]], &q = vs[loop[(i + 1) % loop.size()]];
    a += p.x * q.y - q.x * p.y;
  }
  return a / 2;
}

}  // namespace

void Stitcher::triangulate_loops(const std::vector<std::pair<std::uint32_t, std::uint32_t>>& edges,
                                 std::vector<std::array<std::uint32_t, 3>>& out) {
  if (edges.empty()) return;
  // Trace loops. At a vertex with several ways out (two regions touching at a point), take the
  // one that turns furthest clockwise from the way back, which keeps each loop simple.
  std::unordered_map<std::uint32_t, std::vector<std::uint32_t>> out_of;  // vertex -> edge indices
  for (std::uint32_t i = 0; i < edges.size(); ++i) out_of[edges[i].first].push_back(i);
  std::vector<std::uint8_t> used(edges.size(), 0);
  std::vector<std::vector<std::uint32_t>> loops;
  for (std::uint32_t start = 0; start < edges.size(); ++start) {
    if (used[start]) continue;
    std::vector<std::uint32_t> loop;
    std::uint32_t e = start;
    while (!used[e]) {
      used[e] = 1;
      loop.push_back(edges[e].first);
      const std::uint32_t from = edges[e].first, at = edges[e].second;
      auto it = out_of.find(at);
      if (it == out_of.end()) break;
      std::uint32_t best = kNone;
      double best_angle = 10;
      const Vertex& pa = vertices_[at];
      const double bx = vertices_[from].x - pa.x, by = vertices_[from].y - pa.y;
      for (std::uint32_t c : it->second) {
        if (used[c]) continue;
        const Vertex& pn = vertices_[edges[c].second];
        const double nx = pn.x - pa.x, ny = pn.y - pa.y;
        // Clockwise angle from the way back to this way out, in (0, 2 pi].
        double ang = std::atan2(bx * ny - by * nx, bx * nx + by * ny);  // counter-clockwise from back
        ang = ang <= 0 ? -ang : 2 * std::numbers::pi - ang;
        if (it->second.size() == 1 || ang < best_angle) best_angle = ang, best = c;
      }
      if (best == kNone) break;
      e = best;
    }
    if (loop.size() >= 3) loops.push_back(std::move(loop));
  }
  // Outer loops (counter-clockwise) and holes (clockwise); each hole goes to the smallest outer
  // loop around it.
  std::vector<std::vector<std::uint32_t>> outer, holes;
  for (auto& l : loops) {
    const double a = loop_area(vertices_, l);
    if (a > 0) outer.push_back(std::move(l));
    else if (a < 0) holes.push_back(std::move(l));
  }
  std::vector<std::vector<std::size_t>> holes_of(outer.size());
  for (std::size_t h = 0; h < holes.size(); ++h) {
    std::size_t best = 0;
    double best_area = std::numeric_limits<double>::infinity();
    const Vertex& p = vertices_[holes[h][0]];
    for (std::size_t o = 0; o < outer.size(); ++o) {
      // Point in polygon by crossing number (the hole's vertex is not on the outer loop).
      bool in = false;
      const auto& l = outer[o];
      for (std::size_t i = 0, j = l.size() - 1; i < l.size(); j = i++) {
        const Vertex &a = vertices_[l[i]], &b = vertices_[l[j]];
        if ((a.y > p.y) != (b.y > p.y) && p.x < (b.x - a.x) * (p.y - a.y) / (b.y - a.y) + a.x) in = !in;
      }
      const double area = loop_area(vertices_, l);
      if ((in || outer.size() == 1) && area < best_area) best = o, best_area = area;
    }
    if (!outer.empty()) holes_of[best].push_back(h);
  }
  for (std::size_t o = 0; o < outer.size(); ++o) {
    std::vector<std::uint32_t> poly = outer[o];
    // Bridge each hole, rightmost first, to a vertex of the polygon it can see.
    std::vector<std::size_t> order = holes_of[o];
    auto max_x = [&](std::size_t h) {
      double m = -std::numeric_limits<double>::infinity();
      for (std::uint32_t v : holes[h]) m = std::max(m, vertices_[v].x);
      return m;
    };
    std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return max_x(a) > max_x(b); });
    for (std::size_t h : order) {
      const auto& hole = holes[h];
      std::size_t mi = 0;
      for (std::size_t i = 1; i < hole.size(); ++i)
        if (vertices_[hole[i]].x > vertices_[hole[mi]].x ||
            (vertices_[hole[i]].x == vertices_[hole[mi]].x && vertices_[hole[i]].y > vertices_[hole[mi]].y))
          mi = i;
      const std::uint32_t m = hole[mi];
      auto in_cone = [&](std::uint32_t prev, std::uint32_t at, std::uint32_t next, std::uint32_t to) {
        if (orient_v(prev, at, next) >= 0) return orient_v(prev, at, to) > 0 && orient_v(at, next, to) > 0;
        return orient_v(prev, at, to) > 0 || orient_v(at, next, to) > 0;
      };
      auto blocked = [&](std::uint32_t a, std::uint32_t b) {
        auto hits = [&](const std::vector<std::uint32_t>& l) {
          for (std::size_t i = 0; i < l.size(); ++i) {
            const std::uint32_t c = l[i], d = l[(i + 1) % l.size()];
            if (c == a || c == b || d == a || d == b) continue;
            const int o1 = orient_v(a, b, c), o2 = orient_v(a, b, d), o3 = orient_v(c, d, a), o4 = orient_v(c, d, b);
            if (o1 * o2 <= 0 && o3 * o4 <= 0 && !(o1 == 0 && o2 == 0 && o3 == 0 && o4 == 0)) return true;
            if (o1 == 0 && o2 == 0) {  // collinear: blocked if they overlap
              const Vertex &pa = vertices_[a], &pb = vertices_[b], &pc = vertices_[c], &pd = vertices_[d];
              const double dx = pb.x - pa.x, dy = pb.y - pa.y;
              const double tc = (pc.x - pa.x) * dx + (pc.y - pa.y) * dy, td = (pd.x - pa.x) * dx + (pd.y - pa.y) * dy, tb = dx * dx + dy * dy;
              if (std::max(tc, td) > 0 && std::min(tc, td) < tb) return true;
            }
          }
          return false;
        };
        if (hits(poly)) return true;
        for (std::size_t other : holes_of[o])
          if (hits(holes[other])) return true;
        return false;
      };
      std::vector<std::size_t> cand(poly.size());
      std::iota(cand.begin(), cand.end(), std::size_t{0});
      const Vertex& pm = vertices_[m];
      std::sort(cand.begin(), cand.end(), [&](std::size_t a, std::size_t b) {
        const Vertex &va = vertices_[poly[a]], &vb = vertices_[poly[b]];
        return std::hypot(va.x - pm.x, va.y - pm.y) < std::hypot(vb.x - pm.x, vb.y - pm.y);
      });
      std::size_t pick = kNone;
      for (std::size_t c : cand) {
        const std::uint32_t v = poly[c];
        if (v == m) {  // the hole touches the outer loop here: join at the shared vertex
          pick = c;
          break;
        }
        const std::uint32_t vp = poly[(c + poly.size() - 1) % poly.size()], vn = poly[(c + 1) % poly.size()];
        const std::uint32_t hp = hole[(mi + hole.size() - 1) % hole.size()], hn = hole[(mi + 1) % hole.size()];
        if (!in_cone(vp, v, vn, m) || !in_cone(hp, m, hn, v)) continue;
        if (blocked(v, m)) continue;
        pick = c;
        break;
      }
      if (pick == kNone) pick = cand.front();  // no visible vertex (rounding): the check will say so
      std::vector<std::uint32_t> merged(poly.begin(), poly.begin() + static_cast<std::ptrdiff_t>(pick) + 1);
      if (poly[pick] != m) {
        for (std::size_t i = 0; i <= hole.size(); ++i) merged.push_back(hole[(mi + i) % hole.size()]);
        merged.push_back(poly[pick]);
      } else {
        for (std::size_t i = 1; i <= hole.size(); ++i) merged.push_back(hole[(mi + i) % hole.size()]);
      }
      merged.insert(merged.end(), poly.begin() + static_cast<std::ptrdiff_t>(pick) + 1, poly.end());
      poly = std::move(merged);
    }
    // Ear clipping. An ear is a strictly convex corner whose triangle holds no other vertex, not
    // even on its border; corners on a straight run (combinatorially collinear) never are.
    std::vector<std::uint32_t> prv(poly.size()), nxt(poly.size());
    for (std::size_t i = 0; i < poly.size(); ++i) {
      prv[i] = static_cast<std::uint32_t>((i + poly.size() - 1) % poly.size());
      nxt[i] = static_cast<std::uint32_t>((i + 1) % poly.size());
    }
    std::size_t left = poly.size();
    std::uint32_t i = 0;
    std::size_t misses = 0;
    // 0: well-shaped ears only; 1: any ear; 2: any ear by the rounded geometry alone (points merged
    // within eps sit slightly off the lines they are counted on); 3: any convex corner.
    int mode = 0;
    auto orient_m = [&](std::uint32_t p, std::uint32_t q, std::uint32_t r) {
      if (mode < 2) return orient_v(p, q, r);
      if (p == q || q == r || p == r) return 0;
      return orient2d(vertices_[p].x, vertices_[p].y, vertices_[q].x, vertices_[q].y, vertices_[r].x, vertices_[r].y);
    };
    while (left > 3) {
      const std::uint32_t a = poly[prv[i]], b = poly[i], c = poly[nxt[i]];
      bool ear = orient_m(a, b, c) > 0;
      if (ear && mode < 3) {
        for (std::uint32_t j = nxt[nxt[i]]; j != prv[i]; j = nxt[j]) {
          const std::uint32_t w = poly[j];
          if (w == a || w == b || w == c) continue;
          if (orient_m(a, b, w) >= 0 && orient_m(b, c, w) >= 0 && orient_m(c, a, w) >= 0) {
            ear = false;
            break;
          }
        }
      }
      if (ear && mode == 0 && !well_shaped(a, b, c)) ear = false;
      // By the geometry alone, still no sliver along a run the lines call straight.
      if (ear && mode == 2 && share_line(a, b, c) && !well_shaped(a, b, c)) ear = false;
      if (ear) {
        out.push_back({a, b, c});
        nxt[prv[i]] = nxt[i];
        prv[nxt[i]] = prv[i];
        i = prv[i];
        --left;
        misses = 0;
        mode = 0;
        continue;
      }
      i = nxt[i];
      if (++misses > left) {
        misses = 0;
        if (++mode > 3) {  // nothing convex left: the check will refuse the mesh
          ++stats_.triangulation_failures;
          break;
        }
      }
    }
    if (left == 3) {
      const std::uint32_t a = poly[prv[i]], b = poly[i], c = poly[nxt[i]];
      const int geometric = orient2d(vertices_[a].x, vertices_[a].y, vertices_[b].x, vertices_[b].y, vertices_[c].x, vertices_[c].y);
      if (geometric > 0) out.push_back({a, b, c});
      else if (geometric < 0) ++stats_.triangulation_failures;
    }
  }
}

// Longest-edge bisection (Rivara) of the patch region until no edge is longer than h. The border
// edges are already short enough, so only interior edges split and the seam is untouched.
void Stitcher::refine(std::vector<std::array<std::uint32_t, 3>>& tris) {
  EdgeMap adj(tris.size() * 3);
  auto len2 = [&](std::uint32_t a, std::uint32_t b) {
    const Vertex &p = vertices_[a], &q = vertices_[b];
    return (p.x - q.x) * (p.x - q.x) + (p.y - q.y) * (p.y - q.y);
  };
  auto add = [&](std::uint32_t t) {
    for (int k = 0; k < 3; ++k) {
      auto [it, fresh] = adj.try_emplace(pair_key(tris[t][static_cast<std::size_t>(k)], tris[t][static_cast<std::size_t>((k + 1) % 3)]));
      (it->second[0] == kNone ? it->second[0] : it->second[1]) = t;
    }
  };
  auto drop = [&](std::uint32_t t, std::uint32_t a, std::uint32_t b) {
    auto* it = adj.find(pair_key(a, b));
    if (it == nullptr) return;
    if (it->second[0] == t) it->second[0] = it->second[1], it->second[1] = kNone;
    else if (it->second[1] == t) it->second[1] = kNone;
    if (it->second[0] == kNone) adj.erase(it);
  };
  // The longest edge of a triangle: index k of edge (k, k+1), ties broken by vertex ids.
  auto longest = [&](std::uint32_t t) {
    int best = 0;
    double bl = -1;
    std::uint64_t bk = 0;
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t a = tris[t][static_cast<std::size_t>(k)], b = tris[t][static_cast<std::size_t>((k + 1) % 3)];
      const double l = len2(a, b);
      const std::uint64_t key = pair_key(a, b);
      if (l > bl || (l == bl && key > bk)) best = k, bl = l, bk = key;
    }
    return std::pair<int, double>{best, bl};
  };
  for (std::uint32_t t = 0; t < tris.size(); ++t) add(t);
  // Lawson flips toward the Delaunay triangulation of the region (interior edges only; the
  // border is the seam and the cut terrain edges): the fans ear clipping leaves would otherwise
  // bisect into many more triangles than the resolution needs.
  auto delaunay = [&](std::vector<std::uint64_t> work) {
    std::size_t budget = 20 * work.size() + 100;
    while (!work.empty() && budget-- > 0) {
      const std::uint64_t key = work.back();
      work.pop_back();
      auto* it = adj.find(key);
      if (it == nullptr || it->second[1] == kNone) continue;
      const std::uint32_t t1 = it->second[0], t2 = it->second[1];
      const auto u = static_cast<std::uint32_t>(key >> 32), w = static_cast<std::uint32_t>(key & 0xFFFFFFFFu);
      // Orient so that t1 holds a -> b.
      std::uint32_t a = u, b = w, c = kNone, d = kNone;
      int k1 = 0;
      while (!(tris[t1][static_cast<std::size_t>(k1)] == a && tris[t1][static_cast<std::size_t>((k1 + 1) % 3)] == b) &&
             !(tris[t1][static_cast<std::size_t>(k1)] == b && tris[t1][static_cast<std::size_t>((k1 + 1) % 3)] == a))
        ++k1;
      a = tris[t1][static_cast<std::size_t>(k1)];
      b = tris[t1][static_cast<std::size_t>((k1 + 1) % 3)];
      c = tris[t1][static_cast<std::size_t>((k1 + 2) % 3)];
      for (std::uint32_t v : tris[t2])
        if (v != a && v != b) d = v;
      const Vertex &pa = vertices_[a], &pb = vertices_[b], &pc = vertices_[c], &pd = vertices_[d];
      // d inside the circumcircle of (a, b, c)?
      const double adx = pa.x - pd.x, ady = pa.y - pd.y, bdx = pb.x - pd.x, bdy = pb.y - pd.y, cdx = pc.x - pd.x, cdy = pc.y - pd.y;
      const double det = (adx * adx + ady * ady) * (bdx * cdy - cdx * bdy) - (bdx * bdx + bdy * bdy) * (adx * cdy - cdx * ady) +
                         (cdx * cdx + cdy * cdy) * (adx * bdy - bdx * ady);
      const double scale = (adx * adx + ady * ady + bdx * bdx + bdy * bdy + cdx * cdx + cdy * cdy);
      if (!(det > 1e-12 * scale * scale)) continue;
      if (orient_v(a, d, c) <= 0 || orient_v(d, b, c) <= 0 || !well_shaped(a, d, c) || !well_shaped(d, b, c)) continue;
      for (std::uint32_t tt : {t1, t2}) {
        const auto tri = tris[tt];
        drop(tt, tri[0], tri[1]);
        drop(tt, tri[1], tri[2]);
        drop(tt, tri[2], tri[0]);
      }
      tris[t1] = {a, d, c};
      tris[t2] = {d, b, c};
      add(t1);
      add(t2);
      for (std::uint64_t e : {pair_key(a, d), pair_key(d, b), pair_key(b, c), pair_key(c, a)}) work.push_back(e);
    }
  };
  auto all_edges = [&] {
    std::vector<std::uint64_t> e;
    e.reserve(adj.size());
    adj.for_each([&e](const EdgeMap::Entry& en) {
      if (en.second[1] != kNone) e.push_back(en.first);
    });
    std::sort(e.begin(), e.end());  // deterministic order
    return e;
  };
  delaunay(all_edges());
  const double h2 = h_ * h_ * (1 + 1e-9);
  for (std::uint32_t t = 0; t < tris.size(); ++t) {
    for (int guard = 0; guard < 100000 && longest(t).second > h2; ++guard) {
      // Walk the longest-edge propagation path to a terminal edge, then split it.
      std::uint32_t cur = t;
      for (int step = 0; step < 1000; ++step) {
        const int k = longest(cur).first;
        const std::uint32_t a = tris[cur][static_cast<std::size_t>(k)], b = tris[cur][static_cast<std::size_t>((k + 1) % 3)];
        const EdgeMap::Entry* entry = adj.find(pair_key(a, b));
        if (entry == nullptr) break;  // cannot happen: every edge of a triangle is in the map
        const auto owners = entry->second;
        const std::uint32_t nb = owners[0] == cur ? owners[1] : owners[0];
        bool terminal = nb == kNone;
        if (!terminal) {
          const int kn = longest(nb).first;
          const std::uint32_t na = tris[nb][static_cast<std::size_t>(kn)], nbb = tris[nb][static_cast<std::size_t>((kn + 1) % 3)];
          terminal = pair_key(na, nbb) == pair_key(a, b);
        }
        if (!terminal) {
          cur = nb;
          continue;
        }
        // Split edge (a, b) in cur and nb.
        const Vertex &pa = vertices_[a], &pb = vertices_[b];
        const std::uint32_t m = new_vertex(0.5 * (pa.x + pb.x), 0.5 * (pa.y + pb.y));
        for (std::uint32_t tt : {cur, nb}) {
          if (tt == kNone) continue;
          auto tri = tris[tt];
          int k2 = 0;
          while (!((tri[static_cast<std::size_t>(k2)] == a && tri[static_cast<std::size_t>((k2 + 1) % 3)] == b) ||
                   (tri[static_cast<std::size_t>(k2)] == b && tri[static_cast<std::size_t>((k2 + 1) % 3)] == a)))
            ++k2;
          const std::uint32_t u = tri[static_cast<std::size_t>(k2)], w = tri[static_cast<std::size_t>((k2 + 1) % 3)],
                              c = tri[static_cast<std::size_t>((k2 + 2) % 3)];
          drop(tt, u, w);
          drop(tt, w, c);
          drop(tt, c, u);
          tris[tt] = {u, m, c};
          tris.push_back({m, w, c});
          add(tt);
          add(static_cast<std::uint32_t>(tris.size() - 1));
        }
        break;
      }
    }
  }
  delaunay(all_edges());
}

// --------------------------------------------------------------------------------------------
// per triangle

void Stitcher::stitch_triangle(std::uint32_t t) {
  const auto& tri = terrain_.triangles[t];
  std::vector<std::pair<std::uint32_t, std::uint32_t>> in_edges, out_edges;
  // The triangle's own edges, counter-clockwise.
  for (int k = 0; k < 3; ++k) {
    const std::uint32_t e = tri_edge_[t][static_cast<std::size_t>(k)];
    const std::uint32_t s = edge_seg_[e];
    const bool forward = tri[static_cast<std::size_t>(k)] == edge_v_[e][0];  // t is on the left of lo -> hi
    const auto& pieces = segs_[s].pieces;
    const std::size_t n = pieces.size();
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t j = forward ? i : n - 1 - i;
      const Piece& pc = pieces[j];
      const bool covered = forward ? pc.cover_left : pc.cover_right;
      if (pc.cover_left || pc.cover_right) subdivide(s, static_cast<std::uint32_t>(j));
      append_piece(s, static_cast<std::uint32_t>(j), forward, covered ? in_edges : out_edges);
    }
  }
  // Seam pieces of patch edges inside the triangle.
  const LP tl[3] = {tv_[tri[0]], tv_[tri[1]], tv_[tri[2]]};
  for (std::uint32_t p : tri_patches_[t]) {
    for (std::size_t k = 0; k < pv_[p].size(); ++k) {
      const std::uint32_t s = patch_seg_[p] + static_cast<std::uint32_t>(k);
      const Segment& seg = segs_[s];
      // The part of the segment inside the closed triangle.
      Param lo{0, 1}, hi{1, 1};
      bool empty = false;
      for (int q = 0; q < 3 && !empty; ++q) {
        const LP c = tl[q], d = tl[(q + 1) % 3];
        const i64 fa = exact::orient(c, d, seg.a), fb = exact::orient(c, d, seg.b);
        if (fa < 0 && fb < 0) empty = true;
        else if (fa >= 0 && fb < 0) {
          const Param u = exact::make_param(fa, fa - fb);
          if (exact::less(u, hi)) hi = u;
        } else if (fa < 0 && fb >= 0) {
          const Param u = exact::make_param(-fa, fb - fa);
          if (exact::less(lo, u)) lo = u;
        }
      }
      if (empty || !exact::less(lo, hi)) continue;
      for (std::size_t piece = 0; piece < seg.pieces.size(); ++piece) {
        if (exact::compare(lo, seg.last[piece]) > 0 || exact::compare(seg.first[piece + 1], hi) > 0) continue;
        const Piece& pc = seg.pieces[piece];
        if (!pc.cover_right && !pc.suppressed && !pc.on_terrain && pc.v0 != pc.v1) {
          subdivide(s, static_cast<std::uint32_t>(piece));
          append_piece(s, static_cast<std::uint32_t>(piece), true, in_edges);
          append_piece(s, static_cast<std::uint32_t>(piece), false, out_edges);
        }
      }
    }
  }
  std::vector<std::array<std::uint32_t, 3>> rem, pat;
  triangulate_loops(out_edges, rem);
  triangulate_loops(in_edges, pat);
  if (!pat.empty()) refine(pat);
  if (rem.empty() && !pat.empty()) ++stats_.triangles_removed;
  ++stats_.triangles_cut;
  // Heights of the new vertices.
  auto settle = [&](std::uint32_t v, bool in_patch) {
    Vertex& x = vertices_[v];
    if (!x.has_z) {
      x.z = plane_z(t, x.x, x.y);
      x.has_z = true;
    }
    if (in_patch && !x.in_patch) {
      x.in_patch = true;
      if (!x.seam) {
        const Point2 w = world(x);
        double d = 0;
        bool any = false;
        for (std::uint32_t p : tri_patches_[t]) {
          const Patch& patch = patches_[p];
          if (patch.field == nullptr) continue;
          const auto& bb = patch_box_[p];
          if (w.x < bb[0] || w.x > bb[2] || w.y < bb[1] || w.y > bb[3]) continue;
          const double f = patch.field->at(w);
          d = any ? combine(d, f) : f;
          any = true;
        }
        x.d = d;
      }
    }
  };
  for (const auto& r : rem) {
    for (std::uint32_t v : r) settle(v, false);
    out_tris_.push_back(r);
    out_patch_.push_back(0);
  }
  for (const auto& r : pat) {
    for (std::uint32_t v : r) settle(v, true);
    out_tris_.push_back(r);
    out_patch_.push_back(1);
  }
  stats_.remainder_triangles += rem.size();
  stats_.patch_triangles += pat.size();
}

Result<StitchResult> Stitcher::run() {
  if (auto st = snap(); !st) return std::move(st).error();
  if (auto st = check_terrain(); !st) return std::move(st).error();
  if (auto st = check_patches(); !st) return std::move(st).error();
  build_grid();
  if (auto st = find_contacts(); !st) return std::move(st).error();
  stats_.patches = patches_.size();
  stats_.triangles_in = terrain_.triangles.size();
  // Patch-edge segments.
  patch_seg_.resize(pv_.size());
  for (std::uint32_t p = 0; p < pv_.size(); ++p) {
    patch_seg_[p] = static_cast<std::uint32_t>(segs_.size());
    const std::size_t n = pv_[p].size();
    for (std::size_t k = 0; k < n; ++k) {
      Segment s;
      s.a = pv_[p][k];
      s.b = pv_[p][(k + 1) % n];
      s.va = pvid_[p][k];
      s.vb = pvid_[p][(k + 1) % n];
      s.patch = p;
      s.line = line_of(s.a, s.b);
      segs_.push_back(std::move(s));
    }
  }
  for (std::uint32_t t : affected_)
    for (std::uint32_t e : tri_edge_[t]) terrain_segment(e);
  for (std::uint32_t s = 0; s < segs_.size(); ++s) build_segment(s);
  // build_segment may add terrain segments for patches' triangles; all are in affected_ already.
  for (std::uint32_t s = 0; s < segs_.size(); ++s)
    if (!segs_[s].built) build_segment(s);
  // Points closer than eps along a segment are one point (three segments nearly through one point,
  // a crossing next to a corner): no triangle thinner than the precision the mesh is stored in.
  const double eps2 = eps_ * eps_;
  for (const Segment& seg : segs_)
    for (std::size_t k = 1; k < seg.events.size(); ++k) {
      const Vertex &a = vertices_[find(seg.events[k - 1].v)], &b = vertices_[find(seg.events[k].v)];
      if ((a.x - b.x) * (a.x - b.x) + (a.y - b.y) * (a.y - b.y) < eps2) unite(seg.events[k - 1].v, seg.events[k].v);
    }
  tags_.resize(vertices_.size());
  for (std::uint32_t s = 0; s < segs_.size(); ++s) split_pieces(s);
  tri_done_.assign(terrain_.triangles.size(), 0);
  out_tris_.reserve(terrain_.triangles.size() + affected_.size() * 64);
  for (std::uint32_t t : affected_) {
    tri_done_[t] = 1;
    stitch_triangle(t);
  }
  const std::size_t cut_triangles = out_tris_.size();
  for (std::uint32_t t = 0; t < terrain_.triangles.size(); ++t)
    if (!tri_done_[t]) {
      out_tris_.push_back(terrain_.triangles[t]);
      out_patch_.push_back(0);
    }
  // Compact: only the vertices in use, in order of first use by the untouched terrain first.
  StitchResult r;
  std::vector<std::uint32_t> remap(vertices_.size(), kNone);
  r.mesh.vertices.reserve(terrain_.vertices.size() + (vertices_.size() - terrain_.vertices.size()));
  for (auto& tri : out_tris_)
    for (std::uint32_t& v : tri) {
      v = find(v);
      if (remap[v] == kNone) {
        remap[v] = static_cast<std::uint32_t>(r.mesh.vertices.size());
        // Snapped positions throughout, so the output is what the predicates decided on (on a
        // tile's grid, the terrain's own positions).
        const Vertex& x = vertices_[v];
        const Point2 w = world(x);
        r.mesh.vertices.push_back({w.x, w.y, x.z + (x.in_patch ? x.d : 0.0)});
        r.input_vertex.push_back(v < terrain_.vertices.size() ? v : kNone);
        if (x.seam) ++stats_.seam_vertices;
      }
      v = remap[v];
    }
  r.mesh.triangles = std::move(out_tris_);
  r.is_patch = std::move(out_patch_);
  stats_.slivers_flipped = remove_slivers(r.mesh, r.is_patch, cut_triangles, eps_ * unit_, options_);
  r.first_untouched = cut_triangles;
  r.cut_triangles = affected_;
  std::sort(r.cut_triangles.begin(), r.cut_triangles.end());
  r.stats = stats_;
  return r;
}

// A triangle thinner than min_height, or one that turns over when its corners are rounded to
// 32-bit floats (a vertex within rounding distance of the opposite edge: a near-incidence the
// exact arithmetic kept apart), is removed by flipping its longest edge with the neighbour
// across it. Returns the flips made.
std::uint64_t remove_slivers(TriMesh& m, std::vector<std::uint8_t>& label, std::size_t check_upto, double min_height,
                             const StitchOptions& options) {
  auto rx = [&](double v) { return round_output(v, options.output_origin_x, options.output_grid_m); };
  auto ry = [&](double v) { return round_output(v, options.output_origin_y, options.output_grid_m); };
  auto good = [&](std::uint32_t a, std::uint32_t b, std::uint32_t c) {
    const Vec3 &p = m.vertices[a], &q = m.vertices[b], &w = m.vertices[c];
    const double area2 = (q.x - p.x) * (w.y - p.y) - (q.y - p.y) * (w.x - p.x);
    const double l2 = std::max({(q.x - p.x) * (q.x - p.x) + (q.y - p.y) * (q.y - p.y), (w.x - q.x) * (w.x - q.x) + (w.y - q.y) * (w.y - q.y),
                                (p.x - w.x) * (p.x - w.x) + (p.y - w.y) * (p.y - w.y)});
    if (!(area2 > 0) || area2 * area2 < min_height * min_height * l2) return false;
    return orient2d(rx(p.x), ry(p.y), rx(q.x), ry(q.y), rx(w.x), ry(w.y)) > 0;
  };
  std::vector<std::uint32_t> bad;
  for (std::uint32_t t = 0; t < check_upto; ++t)
    if (!good(m.triangles[t][0], m.triangles[t][1], m.triangles[t][2])) bad.push_back(t);
  if (bad.empty()) return 0;
  // The neighbourhood: the triangles around the bad triangles' corners (a flip only touches the
  // triangle across an edge, which shares two corners).
  std::vector<std::uint8_t> near(m.vertices.size(), 0);
  for (std::uint32_t t : bad)
    for (std::uint32_t v : m.triangles[t]) near[v] = 1;
  EdgeMap directed(bad.size() * 64);  // (a, b) -> the triangle with edge a -> b
  auto dkey = [](std::uint32_t a, std::uint32_t b) { return (std::uint64_t{a} << 32) | b; };
  auto index = [&](std::uint32_t t) {
    for (int k = 0; k < 3; ++k)
      directed.try_emplace(dkey(m.triangles[t][static_cast<std::size_t>(k)], m.triangles[t][static_cast<std::size_t>((k + 1) % 3)]))
          .first->second[0] = t;
  };
  auto unindex = [&](std::uint32_t t) {
    for (int k = 0; k < 3; ++k)
      if (auto* e = directed.find(dkey(m.triangles[t][static_cast<std::size_t>(k)], m.triangles[t][static_cast<std::size_t>((k + 1) % 3)])))
        directed.erase(e);
  };
  for (std::uint32_t t = 0; t < m.triangles.size(); ++t)
    if (near[m.triangles[t][0]] || near[m.triangles[t][1]] || near[m.triangles[t][2]]) index(t);
  std::uint64_t flips = 0;
  for (int pass = 0; pass < 8 && !bad.empty(); ++pass) {
    std::vector<std::uint32_t> again;
    for (std::uint32_t t : bad) {
      const auto tri = m.triangles[t];
      if (good(tri[0], tri[1], tri[2])) continue;
      // The longest edge (a, b) and the corner c opposite it.
      int k = 0;
      double best = -1;
      for (int e = 0; e < 3; ++e) {
        const Vec3 &p = m.vertices[tri[static_cast<std::size_t>(e)]], &q = m.vertices[tri[static_cast<std::size_t>((e + 1) % 3)]];
        const double l = (q.x - p.x) * (q.x - p.x) + (q.y - p.y) * (q.y - p.y);
        if (l > best) best = l, k = e;
      }
      const std::uint32_t a = tri[static_cast<std::size_t>(k)], b = tri[static_cast<std::size_t>((k + 1) % 3)],
                          c = tri[static_cast<std::size_t>((k + 2) % 3)];
      const auto* it = directed.find(dkey(b, a));
      if (it == nullptr) {
        again.push_back(t);
        continue;
      }
      const std::uint32_t u = it->second[0];
      std::uint32_t d = m.triangles[u][0];
      for (std::uint32_t v : m.triangles[u])
        if (v != a && v != b) d = v;
      // (a, b, c) + (b, a, d) -> (a, d, c) + (d, b, c)
      if (!good(a, d, c) || !good(d, b, c)) {
        again.push_back(t);
        continue;
      }
      unindex(t);
      unindex(u);
      const std::uint8_t lab = label[u];
      m.triangles[t] = {a, d, c};
      m.triangles[u] = {d, b, c};
      label[t] = label[u] = lab;
      index(t);
      index(u);
      ++flips;
    }
    bad.swap(again);
  }
  return flips;
}

}  // namespace

Result<StitchResult> stitch(const TriMesh& terrain, std::span<const Patch> patches, const StitchOptions& options) {
  Stitcher s(terrain, patches, options);
  return s.run();
}

TriMesh grid_mesh(std::span<const float> h, std::uint32_t nx, std::uint32_t ny, double sx, double sy, double ox, double oy) {
  TriMesh m;
  m.vertices.reserve(std::size_t{nx} * ny);
  for (std::uint32_t j = 0; j < ny; ++j)
    for (std::uint32_t i = 0; i < nx; ++i)
      m.vertices.push_back({ox + i * sx, oy + j * sy, static_cast<double>(h[std::size_t{j} * nx + i])});
  m.triangles.reserve(std::size_t{2} * (nx - 1) * (ny - 1));
  for (std::uint32_t j = 0; j + 1 < ny; ++j)
    for (std::uint32_t i = 0; i + 1 < nx; ++i) {
      const std::uint32_t a = j * nx + i, b = a + 1, c = a + nx + 1, d = a + nx;
      m.triangles.push_back({a, b, c});  // south-west to north-east diagonal
      m.triangles.push_back({a, c, d});
    }
  return m;
}

// --------------------------------------------------------------------------------------------
// the seed's classification

std::string QtpCase::name() const {
  char buf[32];
  std::snprintf(buf, sizeof buf, "[%d,%d,%d%s]", q, t, p, (q == 2 && t == 0 && p == 4) ? (adjacent ? "a" : "b") : "");
  return buf;
}

std::span<const char* const> seed_case_names() {
  static constexpr const char* kNames[] = {"[0,3,0]", "[0,0,0]", "[0,0,4]", "[0,0,6]", "[1,0,2]",  "[1,0,4]", "[1,0,6]",
                                           "[2,0,2]", "[2,0,4a]", "[2,0,4b]", "[3,0,2]", "[4,0,0]", "[0,1,2]", "[0,1,4]",
                                           "[1,1,2]", "[2,1,2]", "[2,1,4]", "[3,1,2]", "[0,2,2]", "[1,2,2]"};
  return kNames;
}

QtpCase classify(const std::array<Point2, 3>& tri, const std::array<Point2, 4>& quad) {
  QtpCase c;
  auto o = [](Point2 a, Point2 b, Point2 p) { return orient2d(a.x, a.y, b.x, b.y, p.x, p.y); };
  auto on_segment = [&](Point2 a, Point2 b, Point2 p) {
    return o(a, b, p) == 0 && std::min(a.x, b.x) <= p.x && p.x <= std::max(a.x, b.x) && std::min(a.y, b.y) <= p.y &&
           p.y <= std::max(a.y, b.y);
  };
  int inside_idx[4] = {};
  for (int k = 0; k < 4; ++k) {
    const Point2 p = quad[static_cast<std::size_t>(k)];
    if (o(tri[0], tri[1], p) > 0 && o(tri[1], tri[2], p) > 0 && o(tri[2], tri[0], p) > 0) inside_idx[c.q++] = k;
    for (int e = 0; e < 3; ++e)
      if (on_segment(tri[static_cast<std::size_t>(e)], tri[static_cast<std::size_t>((e + 1) % 3)], p)) c.degenerate = true;
  }
  for (int k = 0; k < 3; ++k) {
    const Point2 p = tri[static_cast<std::size_t>(k)];
    bool in = true;
    for (int e = 0; e < 4; ++e) in = in && o(quad[static_cast<std::size_t>(e)], quad[static_cast<std::size_t>((e + 1) % 4)], p) > 0;
    if (in) ++c.t;
    for (int e = 0; e < 4; ++e)
      if (on_segment(quad[static_cast<std::size_t>(e)], quad[static_cast<std::size_t>((e + 1) % 4)], p)) c.degenerate = true;
  }
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 4; ++j) {
      const Point2 a = tri[static_cast<std::size_t>(i)], b = tri[static_cast<std::size_t>((i + 1) % 3)];
      const Point2 p = quad[static_cast<std::size_t>(j)], q = quad[static_cast<std::size_t>((j + 1) % 4)];
      const int o1 = o(a, b, p), o2 = o(a, b, q), o3 = o(p, q, a), o4 = o(p, q, b);
      if (o1 * o2 < 0 && o3 * o4 < 0) ++c.p;
    }
  if (c.q == 2) c.adjacent = (inside_idx[1] - inside_idx[0]) % 2 == 1;
  return c;
}

std::uint64_t repair_for_output(TriMesh& mesh, std::vector<std::uint8_t>& label, const StitchOptions& options) {
  label.resize(mesh.triangles.size(), 0);
  return remove_slivers(mesh, label, mesh.triangles.size(), 0.0, options);
}

}  // namespace furrow::tracks
