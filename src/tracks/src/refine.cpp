// A tracks tile's whole mesh, and the longest-edge refinement that turns a tile's stored coarse
// patch mesh into the mesh at its resolution (track_tile.h, format v2).
//
// Rivara's longest-edge propagation path (LEPP) bisection, restricted to the patch triangles:
// from a triangle whose longest edge exceeds the resolution, walk to the neighbour across the
// longest edge while that neighbour's longest edge is longer, and bisect the terminal edge
// (splitting both triangles that share it; across the seam the terrain triangle is split too,
// at a point of the seam, so the mesh stays conforming). Tile-border edges are split first, into
// equal parts, so that neighbouring tiles, which share the border's coarse vertices, refine it
// to the same points. Split points are midpoints (a quarter from one end where the midpoint would
// crowd a sliver's corner) and exact in double precision (the stored coordinates lie on a
// 2^-16 m grid well inside the 53-bit range), so each split cuts a counter-clockwise triangle
// into two counter-clockwise triangles exactly: refinement cannot invalidate a mesh that passed
// the check.

#include <algorithm>
#include <cmath>
#include <memory>
#include <unordered_set>

#include "furrow/mesh/detail/edge_map.h"
#include "furrow/tracks/track_tile.h"

namespace furrow::tracks {
namespace {

using mesh::detail::EdgeMap;

constexpr std::uint32_t kNone = EdgeMap::kNoValue;
// No new vertex closer than this to a corner of its triangles, where avoidable [m]: 32-bit floats
// (what assimp writes) hold local tile coordinates to about 8 um.
constexpr double kMinGap_m = 1e-4;

std::uint64_t edge_key(std::uint32_t a, std::uint32_t b) {
  return a < b ? (std::uint64_t{a} << 32) | b : (std::uint64_t{b} << 32) | a;
}

constexpr auto combine = deeper_wins;

class Refiner {
 public:
  Refiner(const TrackTile& tile, std::span<const float> heights, TileMesh& out, bool with_tread) : tile_(tile), heights_(heights), out_(out) {
    for (const auto& p : tile.patches) {
      fields_.push_back(track_field(p));
      if (!with_tread) fields_.back().tread = {};  // edges too long for its lugs: they would only alias
    }
    n_ = tile.cells + 1;
    // Patches by 1 m buckets over the tile, for the displacement at new vertices.
    bucket_m_ = std::max(1.0, tile.spacing_m);
    per_side_ = static_cast<std::uint32_t>(std::ceil(tile.cells * tile.spacing_m / bucket_m_)) + 1;
    buckets_.assign(std::size_t{per_side_} * per_side_, {});
    for (std::uint32_t k = 0; k < fields_.size(); ++k) {
      double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
      for (const auto& c : fields_[k].quad.corners) x0 = std::min(x0, c.x), y0 = std::min(y0, c.y), x1 = std::max(x1, c.x), y1 = std::max(y1, c.y);
      const auto b0 = bucket(x0, y0), b1 = bucket(x1, y1);
      for (std::uint32_t j = b0.second; j <= b1.second; ++j)
        for (std::uint32_t i = b0.first; i <= b1.first; ++i) buckets_[std::size_t{j} * per_side_ + i].push_back(k);
    }
    // Adjacency only across the patch triangles' edges: refinement splits no other edge and asks
    // for no other edge's neighbour (the longest-edge path walks through patch triangles; a
    // split's new edges are attached as they are made; a split seam triangle's far edge may get
    // an entry with one side only, never looked up), and the whole tile's edges would cost more
    // than the refinement near a camera.
    const auto& tris = out_.mesh.triangles;
    std::size_t patch = 0;
    for (std::uint8_t l : out_.label) patch += l == 2;
    adj_ = std::make_unique<EdgeMap>(patch * 3 + 16);
    for (std::uint32_t t = 0; t < tris.size(); ++t)
      if (out_.label[t] == 2)
        for (int k = 0; k < 3; ++k) attach(edge(t, k), t);
    // The others only where both ends are a patch triangle's corners (a look-up in a map of
    // megabytes misses the cache; the tile's grid triangles are most of the mesh).
    std::vector<std::uint8_t> corner(out_.mesh.vertices.size(), 0);
    for (std::uint32_t t = 0; t < tris.size(); ++t)
      if (out_.label[t] == 2)
        for (std::uint32_t v : tris[t]) corner[v] = 1;
    for (std::uint32_t t = 0; t < tris.size(); ++t) {
      if (out_.label[t] == 2) continue;
      for (int k = 0; k < 3; ++k) {
        const std::uint32_t a = tris[t][static_cast<std::size_t>(k)], b = tris[t][static_cast<std::size_t>((k + 1) % 3)];
        if (corner[a] && corner[b] && adj_->find(edge(t, k))) attach(edge(t, k), t);
      }
    }
  }

  // Refines to edges of at most h everywhere, or (field) of at most the field's edge at each
  // triangle's centroid (at each border piece's midpoint), clamped to [h, kCoarseEdge_m].
  void run(double h, const EdgeField* field = nullptr) {
    h2_ = h * h;
    field_ = field;
    auto& tris = out_.mesh.triangles;
    // 1. Tile-border edges of the patch region: halved until short enough.
    for (std::uint32_t t = 0; t < tris.size(); ++t) {
      if (out_.label[t] != 2) continue;
      for (int k = 0; k < 3; ++k) {
        const std::uint64_t e = edge(t, k);
        if (neighbour(e, t) == kNone) split_border(t, e);
      }
    }
    // 2. LEPP bisection of the patch triangles.
    std::vector<std::uint32_t> work;
    for (std::uint32_t t = 0; t < tris.size(); ++t)
      if (out_.label[t] == 2) work.push_back(t);
    for (std::size_t w = 0; w < work.size(); ++w) {
      const std::uint32_t t = work[w];
      if (out_.label[t] != 2) continue;
      while (longest(t).second > wanted2(t)) {
        std::uint32_t cur = t;
        for (int steps = 0; steps < 1 << 20; ++steps) {
          const std::uint64_t e = edge(cur, longest(cur).first);
          const std::uint32_t nb = neighbour(e, cur);
          if (nb != kNone && out_.label[nb] == 2 && edge(nb, longest(nb).first) != e) {
            cur = nb;  // on along the longest-edge path
            continue;
          }
          const double f = split_point(e, cur, nb);
          if (!(f > 0)) {  // no split keeps the mesh float-safe: leave the edge as it is
            left_long_.insert(e);
            ++out_.edges_left_long;
            break;
          }
          const auto made = bisect(cur, e, f);
          for (std::uint32_t x : {cur, made[0], nb, made[1]})
            if (x != kNone && out_.label[x] == 2) work.push_back(x);
          break;
        }
      }
    }
  }

 private:
  std::pair<std::uint32_t, std::uint32_t> bucket(double x, double y) const {
    auto c = [&](double v, double o) {
      return static_cast<std::uint32_t>(std::clamp(std::floor((v - o) / bucket_m_), 0.0, static_cast<double>(per_side_ - 1)));
    };
    return {c(x, tile_.origin_x), c(y, tile_.origin_y)};
  }
  std::uint64_t edge(std::uint32_t t, int k) const {
    const auto& tri = out_.mesh.triangles[t];
    return edge_key(tri[static_cast<std::size_t>(k)], tri[static_cast<std::size_t>((k + 1) % 3)]);
  }
  void attach(std::uint64_t e, std::uint32_t t) {
    auto [it, fresh] = adj_->try_emplace(e);
    (it->second[0] == kNone ? it->second[0] : it->second[1]) = t;
  }
  void detach(std::uint64_t e, std::uint32_t t) {
    auto* it = adj_->find(e);
    if (!it) return;
    if (it->second[0] == t) it->second[0] = it->second[1], it->second[1] = kNone;
    else if (it->second[1] == t) it->second[1] = kNone;
    if (it->second[0] == kNone) adj_->erase(it);
  }
  std::uint32_t neighbour(std::uint64_t e, std::uint32_t t) {
    auto* it = adj_->find(e);
    if (!it) return kNone;
    return it->second[0] == t ? it->second[1] : it->second[0];
  }
  double len2(std::uint64_t e) const {
    const Vec3 &p = out_.mesh.vertices[e >> 32], &q = out_.mesh.vertices[e & 0xFFFFFFFFu];
    return (p.x - q.x) * (p.x - q.x) + (p.y - q.y) * (p.y - q.y);
  }
  // The longest edge (ties broken by the edge key, so the walk is deterministic) and its square;
  // an edge left long (no float-safe split point) counts as 0.
  std::pair<int, double> longest(std::uint32_t t) const {
    int best = 0;
    double bl = -1;
    std::uint64_t bk = 0;
    for (int k = 0; k < 3; ++k) {
      const std::uint64_t e = edge(t, k);
      const double l = left_long_.contains(e) ? 0.0 : len2(e);
      if (l > bl || (l == bl && e > bk)) best = k, bl = l, bk = e;
    }
    return {best, bl};
  }
  // The square of the longest edge wanted for a triangle (at its centroid) or a border edge (at
  // its midpoint).
  double wanted2_at(double x, double y) const {
    if (!field_) return h2_;
    const double f = (*field_)(x, y);
    const double e = std::isfinite(f) ? std::clamp(f, std::sqrt(h2_), kCoarseEdge_m) : kCoarseEdge_m;  // (NaN: as stored)
    return e * e;
  }
  double wanted2(std::uint32_t t) const {
    if (!field_) return h2_;
    const auto& c = out_.mesh.triangles[t];
    const auto& v = out_.mesh.vertices;
    return wanted2_at((v[c[0]].x + v[c[1]].x + v[c[2]].x) / 3, (v[c[0]].y + v[c[1]].y + v[c[2]].y) / 3);
  }
  double wanted2(std::uint64_t e) const {
    if (!field_) return h2_;
    const Vec3 &p = out_.mesh.vertices[e >> 32], &q = out_.mesh.vertices[e & 0xFFFFFFFFu];
    return wanted2_at((p.x + q.x) / 2, (p.y + q.y) / 2);
  }
  double terrain_z(double x, double y) const {
    const double fx = (x - tile_.origin_x) / tile_.spacing_m, fy = (y - tile_.origin_y) / tile_.spacing_m;
    const auto i = static_cast<std::uint32_t>(std::clamp(std::floor(fx), 0.0, static_cast<double>(tile_.cells - 1)));
    const auto j = static_cast<std::uint32_t>(std::clamp(std::floor(fy), 0.0, static_cast<double>(tile_.cells - 1)));
    const double u = fx - i, v = fy - j;
    auto z = [&](std::uint32_t a, std::uint32_t b) { return static_cast<double>(heights_[std::size_t{b} * n_ + a]); };
    return tdb::cell_height(z(i, j), z(i + 1, j), z(i, j + 1), z(i + 1, j + 1), u, v);
  }
  double displacement(double x, double y) const {
    const auto [bi, bj] = bucket(x, y);
    double d = 0;
    bool any = false;
    for (std::uint32_t k : buckets_[std::size_t{bj} * per_side_ + bi]) {
      const double f = fields_[k].at({x, y});
      d = any ? combine(d, f) : f;
      any = true;
    }
    return d;
  }
  // Splits edge e (of t, and of its neighbour if any) at the point a fraction f along it from its
  // end with the smaller id; returns the two new triangles (the second kNone without a neighbour).
  std::array<std::uint32_t, 2> bisect(std::uint32_t t, std::uint64_t e, double f) {
    auto& verts = out_.mesh.vertices;
    const std::uint32_t nb = neighbour(e, t);
    const Vec3 &p0 = verts[e >> 32], &p1 = verts[e & 0xFFFFFFFFu];
    const double mx = p0.x + f * (p1.x - p0.x), my = p0.y + f * (p1.y - p0.y);
    // On the seam (a terrain triangle across) the surface is the terrain's; elsewhere the patches'.
    const bool seam = nb != kNone && out_.label[nb] != out_.label[t];
    const double z = terrain_z(mx, my) + (seam ? 0.0 : displacement(mx, my));
    const auto m = static_cast<std::uint32_t>(verts.size());
    verts.push_back({mx, my, z});
    const std::uint32_t t2 = split_side(t, e, m);
    return {t2, nb != kNone ? split_side(nb, e, m) : kNone};
  }
  // One side of a split: t = (a, b, c) with e = (a, b) becomes (a, m, c), and a new triangle
  // (m, b, c) is returned; the edge map follows.
  std::uint32_t split_side(std::uint32_t t, std::uint64_t e, std::uint32_t m) {
    auto& tris = out_.mesh.triangles;
    int k = 0;
    while (edge(t, k) != e) ++k;
    const std::uint32_t a = tris[t][static_cast<std::size_t>(k)], b = tris[t][static_cast<std::size_t>((k + 1) % 3)],
                        c = tris[t][static_cast<std::size_t>((k + 2) % 3)];
    detach(e, t);
    detach(edge_key(b, c), t);
    tris[t] = {a, m, c};
    const auto t2 = static_cast<std::uint32_t>(tris.size());
    tris.push_back({m, b, c});
    out_.label.push_back(out_.label[t]);
    attach(edge_key(a, m), t);
    attach(edge_key(m, c), t);
    attach(edge_key(m, c), t2);
    attach(edge_key(m, b), t2);
    attach(edge_key(b, c), t2);
    return t2;
  }
  // Where to split e (shared by t and nb): at its midpoint, else at a quarter from one end, the
  // first that leaves all four new triangles counter-clockwise both as they are and with their
  // corners as 32-bit floats relative to the tile's south-west corner (the tile is float-safe:
  // what an exporter or a renderer writes stays a height field), preferring a point no closer
  // than kMinGap to a corner opposite e. Dyadic, so exact; measured from the end with the smaller
  // id, so both sides agree. 0 when no such point exists (a sliver of the stitched mesh along e):
  // e is left as it is.
  double split_point(std::uint64_t e, std::uint32_t t, std::uint32_t nb) const {
    const auto& verts = out_.mesh.vertices;
    const auto ia = static_cast<std::uint32_t>(e >> 32), ib = static_cast<std::uint32_t>(e & 0xFFFFFFFFu);
    const Vec3 &p = verts[ia], &q = verts[ib];
    auto fx = [&](double x) { return float_rounded(x - tile_.origin_x); };
    auto fy = [&](double y) { return float_rounded(y - tile_.origin_y); };
    auto safe = [&](double mx, double my) {
      for (std::uint32_t tri : {t, nb}) {
        if (tri == kNone) continue;
        const auto& c = out_.mesh.triangles[tri];
        int k = 0;
        while (!((c[static_cast<std::size_t>(k)] == ia || c[static_cast<std::size_t>(k)] == ib) &&
                 (c[static_cast<std::size_t>((k + 1) % 3)] == ia || c[static_cast<std::size_t>((k + 1) % 3)] == ib)))
          ++k;
        const Vec3 &a = verts[c[static_cast<std::size_t>(k)]], &b = verts[c[static_cast<std::size_t>((k + 1) % 3)]],
                   &o = verts[c[static_cast<std::size_t>((k + 2) % 3)]];
        // (a, b, o) becomes (a, m, o) and (m, b, o).
        if (orient2d(a.x, a.y, mx, my, o.x, o.y) <= 0 || orient2d(mx, my, b.x, b.y, o.x, o.y) <= 0) return false;
        if (orient2d(fx(a.x), fy(a.y), fx(mx), fy(my), fx(o.x), fy(o.y)) <= 0 ||
            orient2d(fx(mx), fy(my), fx(b.x), fy(b.y), fx(o.x), fy(o.y)) <= 0)
          return false;
      }
      return true;
    };
    double fallback = 0;
    for (double f : {0.5, 0.25, 0.75, 0.375, 0.625, 0.125, 0.875}) {
      const double mx = p.x + f * (q.x - p.x), my = p.y + f * (q.y - p.y);
      if (!safe(mx, my)) continue;
      bool clear = true;
      for (std::uint32_t tri : {t, nb}) {
        if (tri == kNone) continue;
        for (std::uint32_t v : out_.mesh.triangles[tri]) {
          if (v == ia || v == ib) continue;
          const double dx = verts[v].x - mx, dy = verts[v].y - my;
          clear = clear && dx * dx + dy * dy >= kMinGap_m * kMinGap_m;
        }
      }
      if (clear) return f;
      if (fallback == 0) fallback = f;
    }
    return fallback;
  }
  // Halves a border edge of t until its pieces are no longer than h: the same points whatever
  // the triangles, as the neighbouring tile computes them.
  void split_border(std::uint32_t t, std::uint64_t e) {
    if (len2(e) <= wanted2(e)) return;
    const auto a = static_cast<std::uint32_t>(e >> 32), b = static_cast<std::uint32_t>(e & 0xFFFFFFFFu);
    const auto m = static_cast<std::uint32_t>(out_.mesh.vertices.size());
    const auto made = bisect(t, e, 0.5);
    // The two halves: (a, m) and (m, b); each lies in t or in the new triangle.
    static_cast<void>(made);
    for (std::uint64_t half : {edge_key(a, m), edge_key(m, b)}) split_border(neighbour(half, kNone), half);  // its one triangle
  }

  const TrackTile& tile_;
  std::span<const float> heights_;
  TileMesh& out_;
  std::vector<PatchField> fields_;
  std::vector<std::vector<std::uint32_t>> buckets_;
  double bucket_m_ = 1;
  std::uint32_t per_side_ = 1, n_ = 0;
  std::unique_ptr<EdgeMap> adj_;
  std::unordered_set<std::uint64_t> left_long_;  // edges no split point keeps float-safe
  double h2_ = 0;
  const EdgeField* field_ = nullptr;
};

}  // namespace

TileMesh tile_mesh(const TrackTile& t, std::span<const float> heights, bool refine, double refine_edge_m) {
  TileMesh out;
  const std::uint32_t n = t.cells + 1;
  if (heights.size() != std::size_t{n} * n) return out;  // not this tile's heights: nothing to build
  TriMesh& m = out.mesh;
  m = grid_mesh(heights, n, n, t.spacing_m, t.spacing_m, t.origin_x, t.origin_y);
  std::vector<std::uint8_t> cut(m.triangles.size(), 0);
  for (std::uint32_t r : t.replaced)
    if (r < cut.size()) cut[r] = 1;
  std::vector<std::array<std::uint32_t, 3>> tris;
  tris.reserve(m.triangles.size() + t.mesh.triangles.size());
  for (std::size_t k = 0; k < m.triangles.size(); ++k)
    if (!cut[k]) tris.push_back(m.triangles[k]);
  out.label.assign(tris.size(), 0);
  // Stored vertices on the grid are the grid's vertices (with the stored height where displaced).
  std::vector<std::uint32_t> id(t.mesh.vertices.size());
  for (std::size_t v = 0; v < t.mesh.vertices.size(); ++v) {
    const Vec3& p = t.mesh.vertices[v];
    std::uint32_t i = 0, j = 0;
    if (grid_point(t, p.x, p.y, i, j)) {
      id[v] = j * n + i;
      m.vertices[id[v]].z = p.z;
    } else {
      id[v] = static_cast<std::uint32_t>(m.vertices.size());
      m.vertices.push_back(p);
    }
  }
  for (std::size_t k = 0; k < t.mesh.triangles.size(); ++k) {
    const auto& tri = t.mesh.triangles[k];
    tris.push_back({id[tri[0]], id[tri[1]], id[tri[2]]});
    out.label.push_back(k < t.is_patch.size() && t.is_patch[k] ? 2 : 1);
  }
  m.triangles = std::move(tris);
  if (refine && t.refine_m > 0 && !t.mesh.triangles.empty()) {
    const double edge = std::max(t.refine_m, refine_edge_m);
    if (edge < kCoarseEdge_m) {  // (the stored mesh is already that coarse)
      Refiner r(t, heights, out, edge <= kTreadEdge_m);
      r.run(edge);
    }
  }
  return out;
}

TileMesh graded_tile_mesh(const TrackTile& t, std::span<const float> heights, const EdgeField& edge_at) {
  TileMesh out = tile_mesh(t, heights, false);
  if (t.refine_m > 0 && t.refine_m < kCoarseEdge_m && !t.mesh.triangles.empty() && !out.mesh.triangles.empty() && edge_at) {
    Refiner r(t, heights, out, false);
    r.run(t.refine_m, &edge_at);
  }
  return out;
}

TriMesh full_tile_mesh(const TrackTile& t, std::span<const float> heights) { return tile_mesh(t, heights).mesh; }

}  // namespace furrow::tracks
