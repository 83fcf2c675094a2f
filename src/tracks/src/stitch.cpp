// The stitcher, steps 5-6 per terrain triangle, its run, and the public entry points (stitch.h).

#include "stitcher.h"

namespace furrow::tracks {
namespace detail {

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
  if (auto st = check_size(); !st) return std::move(st).error();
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
    if (grew_past_cap_)
      return make_error(ErrorCode::kInvalidArgument, "the patch mesh grew past " + std::to_string(triangle_cap_) +
                                                         " triangles, 8 times what its area needs (long thin patches across a large terrain "
                                                         "triangle at a fine resolution): use a finer terrain mesh or a coarser resolution");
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
  // Points closer than eps that lie on different segments (near-parallel patch edges a
  // millimetre apart) are not merged above; where the flips cannot part them, one moves onto the
  // other, and the flips run again.
  std::size_t cut = cut_triangles;
  std::vector<std::uint8_t> fixed(r.mesh.vertices.size(), 0);  // collapses move no vertex of the input
  for (std::size_t v = 0; v < fixed.size(); ++v) fixed[v] = r.input_vertex[v] != kNone ? 1 : 0;
  for (int round = 0; round < 4; ++round) {
    const std::uint64_t c = collapse_slivers(r.mesh, r.is_patch, cut, eps_ * unit_, fixed, options_);
    if (c == 0) break;
    stats_.slivers_collapsed += c;
    stats_.slivers_flipped += remove_slivers(r.mesh, r.is_patch, cut, eps_ * unit_, options_);
  }
  if (stats_.slivers_collapsed > 0) {
    // The vertices moved away are in no triangle now: drop them.
    std::vector<std::uint32_t> keep(r.mesh.vertices.size(), kNone);
    for (const auto& tri : r.mesh.triangles)
      for (std::uint32_t v : tri) keep[v] = 0;
    std::uint32_t n = 0;
    for (std::size_t v = 0; v < keep.size(); ++v)
      if (keep[v] != kNone) {
        keep[v] = n;
        r.mesh.vertices[n] = r.mesh.vertices[v];
        r.input_vertex[n] = r.input_vertex[v];
        ++n;
      }
    r.mesh.vertices.resize(n);
    r.input_vertex.resize(n);
    for (auto& tri : r.mesh.triangles)
      for (std::uint32_t& v : tri) v = keep[v];
  }
  r.first_untouched = cut;
  r.cut_triangles = affected_;
  std::sort(r.cut_triangles.begin(), r.cut_triangles.end());
  r.stats = stats_;
  return r;
}

}  // namespace detail

using namespace detail;

Result<StitchResult> stitch(const TriMesh& terrain, std::span<const Patch> patches, const StitchOptions& options) {
  Stitcher s(terrain, patches, options);
  return s.run();
}


}  // namespace furrow::tracks
